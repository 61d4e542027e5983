// rig_time.cpp — the rig-time ledger: every charge comes from the simulator's own device models
// (Turntable::trapezoidDurationS, VariSpec::settleTimeS, Fw102c::moveTimeS) configured exactly
// as SimRig configures them, and the camera's exposure + readout as SimRig::exposeAndRender
// books it.
#include "brrdf/sim/rig_time.hpp"

#include "brrdf/sim/rig_model.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "brrdf/core/rig_timing.hpp"
#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/turntable.hpp"
#include "brrdf/sim/varispec.hpp"

namespace brrdf::sim {
namespace {

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// Degrees (or °/s, °/s²) as the drive receives them: 0.01° units (hal modbus_turntable.cpp
/// toCenti, sim modbus_server.cpp divides by 100).
double centiRounded(double v) { return std::round(v * 100.0) / 100.0; }

/// One frame's rig time, as SimRig::exposeAndRender books it: exposure·1e-6 + sensor.readoutS
/// (frames expose one after another: the next starts when this readout ends).
double frameS(const SensorConfig& sensor, double exposureUs) {
  if (!(std::isfinite(exposureUs) && exposureUs > 0.0))
    throw std::invalid_argument("rig time: exposure must be finite and > 0 µs, got " + num(exposureUs));
  return timing::frameS(exposureUs, sensor.readoutS);
}

void checkFilterTarget(const TunableFilterConfig& f, const char* which, double nm) {
  if (!(std::isfinite(nm) && nm >= f.minNm - 1e-9 && nm <= f.maxNm + 1e-9))
    throw RigConfigError(std::string(which) + " filter: " + num(nm) + " nm is outside its range " +
                         num(f.minNm) + "–" + num(f.maxNm) + " nm");
}

}  // namespace

/// Device models on a private clock, only for their (const, state-free) timing functions.
struct RigTimeLedger::Devices {
  explicit Devices(const SimRigConfig& config)
      // The devices exactly as the rig configures them (rig_model.hpp): only their timing is used.
      : illumination(clock, variSpecConfigFor(config.illuminationFilter, "")),
        detection(clock, variSpecConfigFor(config.detectionFilter, "")),
        wheel(clock, fw102cConfigFor(config.wheel)) {}

  VirtualClock clock;
  VariSpec illumination;
  VariSpec detection;
  Fw102c wheel;
};

double RigTimeBreakdown::totalS() const {
  return motionS + filterSettleS + wheelS + exposureS + readoutS + darkS;
}

RigTimeBreakdown& RigTimeBreakdown::operator+=(const RigTimeBreakdown& other) {
  motionS += other.motionS;
  filterSettleS += other.filterSettleS;
  wheelS += other.wheelS;
  exposureS += other.exposureS;
  readoutS += other.readoutS;
  darkS += other.darkS;
  return *this;
}

RigTimeBreakdown operator+(RigTimeBreakdown a, const RigTimeBreakdown& b) { return a += b; }

RigTimeLedger::RigTimeLedger(const SimRigConfig& config, MotionProfile motion, FilterSettling settling)
    : config_(config),
      motion_{centiRounded(motion.speedDegS), centiRounded(motion.accelDegS2)},
      settling_(settling),
      devices_(std::make_shared<const Devices>(config)),
      angleDeg_(config.turntable.initialDeg),
      illuminationNm_(devices_->illumination.wavelengthNm()),
      detectionNm_(devices_->detection.wavelengthNm()),
      wheelSlot_(devices_->wheel.position()) {
  if (!(motion_.speedDegS > 0.0) || !(motion_.accelDegS2 > 0.0) || !std::isfinite(motion_.speedDegS) ||
      !std::isfinite(motion_.accelDegS2))
    throw std::invalid_argument("rig time: turntable speed and acceleration must be > 0 (≥ 0.01 units), got " +
                                num(motion.speedDegS) + " °/s, " + num(motion.accelDegS2) + " °/s²");
  if (motion_.speedDegS > config.turntable.maxSpeedDegS)
    throw std::invalid_argument("rig time: turntable speed " + num(motion.speedDegS) +
                                " °/s exceeds the stage's maximum " + num(config.turntable.maxSpeedDegS) +
                                " °/s (the drive would refuse the move)");
}

double RigTimeLedger::moveTimeS(double betaDeg) const {
  const double target = centiRounded(betaDeg);
  const TurntableConfig& t = config_.turntable;
  if (!(std::isfinite(target) && target >= t.minDeg && target <= t.maxDeg))
    throw std::invalid_argument("rig time: β = " + num(betaDeg) + "° is outside the turntable's limits " +
                                num(t.minDeg) + "–" + num(t.maxDeg) + "° (the drive would alarm)");
  return Turntable::trapezoidDurationS(target - angleDeg_, motion_.speedDegS, motion_.accelDegS2,
                                       motion_.accelDegS2);
}

double RigTimeLedger::wheelTimeS(int toSlot) const {
  if (toSlot < 1 || toSlot > config_.wheel.slotCount)
    throw std::invalid_argument("rig time: wheel slot " + std::to_string(toSlot) + " is not on a " +
                                std::to_string(config_.wheel.slotCount) + "-slot wheel");
  return toSlot == wheelSlot_ ? 0.0 : devices_->wheel.moveTimeS(wheelSlot_, toSlot);
}

// VariSpec::tuneLocked charges settleTimeS(target − current) even for a zero change; a driver
// does not send W for the wavelength already tuned, so an unchanged filter costs nothing here.
double RigTimeLedger::illuminationSettleS(double toNm) const {
  return toNm == illuminationNm_ ? 0.0 : devices_->illumination.settleTimeS(toNm - illuminationNm_);
}

double RigTimeLedger::detectionSettleS(double toNm) const {
  return toNm == detectionNm_ ? 0.0 : devices_->detection.settleTimeS(toNm - detectionNm_);
}

double RigTimeLedger::frameTimeS(double exposureUs) const { return frameS(config_.sensor, exposureUs); }

void RigTimeLedger::moveTo(double betaDeg) {
  breakdown_.motionS += moveTimeS(betaDeg);
  angleDeg_ = centiRounded(betaDeg);
}

void RigTimeLedger::selectPair(double excitationNm, double emissionNm) {
  const int slot = config_.slotForExcitation(excitationNm);
  if (slot < 1)
    throw RigConfigError("rig time: no excitation at " + num(excitationNm) +
                         " nm: outside the illumination filter's range " + num(config_.illuminationFilter.minNm) +
                         "–" + num(config_.illuminationFilter.maxNm) + " nm and no LED peaks there");
  const bool xenon = slot == config_.wheel.openSlot;
  if (xenon) checkFilterTarget(config_.illuminationFilter, "illumination", excitationNm);
  checkFilterTarget(config_.detectionFilter, "detection", emissionNm);

  breakdown_.wheelS += wheelTimeS(slot);
  wheelSlot_ = slot;

  const double illumination = xenon ? illuminationSettleS(excitationNm) : 0.0;
  const double detection = detectionSettleS(emissionNm);
  breakdown_.filterSettleS +=
      settling_ == FilterSettling::kConcurrent ? std::max(illumination, detection) : illumination + detection;
  if (xenon) illuminationNm_ = excitationNm;
  detectionNm_ = emissionNm;
}

void RigTimeLedger::expose(double exposureUs) {
  static_cast<void>(frameTimeS(exposureUs));  // validates
  breakdown_.exposureS += exposureUs * 1e-6;
  breakdown_.readoutS += config_.sensor.readoutS;
}

void RigTimeLedger::darkFrame(double exposureUs) { breakdown_.darkS += frameTimeS(exposureUs); }

double bracketTimeS(const SimRigConfig& config, std::span<const double> exposuresUs) {
  double totalS = 0.0;
  for (const double us : exposuresUs) totalS += frameS(config.sensor, us);
  return totalS;
}

}  // namespace brrdf::sim
