// sequencer.cpp — device calls with one retry policy and a device-state cache.
#include "brrdf/acquisition/sequencer.hpp"

namespace brrdf::acquisition {

DeviceSequencer::DeviceSequencer(hal::Rig& rig, const EngineConfig& config,
                                 std::function<void(const std::string&, const std::string&)> warn,
                                 std::function<void()> checkStop)
    : rig_(rig), config_(config), warn_(std::move(warn)), checkStop_(std::move(checkStop)) {}

hal::Turntable& DeviceSequencer::turntable() {
  if (!rig_.turntable()) throw Fault{"turntable", "not connected: " + reportOf("turntable")};
  return *rig_.turntable();
}

hal::TunableFilter& DeviceSequencer::filter(bool illumination) {
  hal::TunableFilter* f = illumination ? rig_.illuminationFilter() : rig_.detectionFilter();
  const char* role = illumination ? "illumination filter" : "detection filter";
  if (!f)
    throw Fault{illumination ? "illumination_filter" : "detection_filter", std::string("not connected: ") + reportOf(role)};
  return *f;
}

hal::LedWheel& DeviceSequencer::wheel() {
  if (!rig_.ledWheel()) throw Fault{"led_wheel", "not connected: " + reportOf("LED wheel")};
  return *rig_.ledWheel();
}

hal::Camera& DeviceSequencer::camera() {
  if (!rig_.camera()) throw Fault{"camera", "not connected: " + reportOf("camera")};
  return *rig_.camera();
}

std::string DeviceSequencer::reportOf(const std::string& role) const {
  for (const hal::DeviceReport& r : rig_.reports())
    if (r.role == role) return r.detail;
  return "not in the rig";
}

void DeviceSequencer::home() {
  const auto timeout = millisecondsOf(config_.rig.turntable.moveTimeoutS);
  (void)call("turntable", "homing", [&] { return turntable().home(); });
  (void)call("turntable", "waiting for the homing to finish", [&] { return turntable().waitUntilInPosition(timeout); });
  atDeg_ = illuminationNm_ = detectionNm_ = exposureUs_ = kUnknown;
  wheelSlot_ = -1;
}

void DeviceSequencer::moveTo(double deg) {
  if (atDeg_ == deg) return;
  atDeg_ = kUnknown;
  const auto timeout = millisecondsOf(config_.rig.turntable.moveTimeoutS);
  (void)call("turntable", "moving to " + std::to_string(deg) + "°", [&] {
    hal::Status s = turntable().moveTo(deg);
    return s.ok() ? turntable().waitUntilInPosition(timeout) : s;
  });
  atDeg_ = deg;
}

void DeviceSequencer::selectSlot(int slot) {
  if (wheelSlot_ == slot) return;
  wheelSlot_ = -1;
  const auto timeout = millisecondsOf(config_.rig.ledWheel.moveTimeoutS);
  (void)call("led_wheel", "selecting slot " + std::to_string(slot), [&] { return wheel().select(slot, timeout); });
  wheelSlot_ = slot;
}

void DeviceSequencer::tune(bool illumination, double nm) {
  double& known = illumination ? illuminationNm_ : detectionNm_;
  if (known == nm) return;
  known = kUnknown;
  const double timeoutS =
      illumination ? config_.rig.illuminationFilter.settleTimeoutS : config_.rig.detectionFilter.settleTimeoutS;
  const auto timeout = millisecondsOf(timeoutS);
  (void)call(illumination ? "illumination_filter" : "detection_filter", "tuning to " + std::to_string(nm) + " nm",
             [&] { return filter(illumination).tune(nm, timeout); });
  known = nm;
}

void DeviceSequencer::selectPair(const WavelengthPair& pair) {
  const double filterMinNm = filter(true).range().minNm;
  hal::Result<int> slot = config_.rig.slotForExcitation(pair.excitationNm, filterMinNm);
  if (!slot.ok()) throw Fault{"led_wheel", slot.error().what()};
  selectSlot(slot.value());
  if (slot.value() == config_.rig.ledWheel.openSlot) tune(true, pair.excitationNm);
  tune(false, pair.emissionNm);
}

DeviceSequencer::ReadBack DeviceSequencer::readBack() {
  ReadBack out;
  if (hal::TunableFilter* f = rig_.illuminationFilter())
    if (hal::Result<double> nm = f->wavelengthNm(); nm.ok()) out.illuminationNm = nm.value();
  if (hal::TunableFilter* f = rig_.detectionFilter())
    if (hal::Result<double> nm = f->wavelengthNm(); nm.ok()) out.detectionNm = nm.value();
  if (hal::LedWheel* w = rig_.ledWheel())
    if (hal::Result<int> slot = w->position(); slot.ok()) out.ledSlot = slot.value();
  return out;
}

double DeviceSequencer::cameraTemperatureC() {
  if (hal::Camera* c = rig_.camera())
    if (hal::Result<std::optional<double>> t = c->temperatureC(); t.ok() && t.value()) return *t.value();
  return kUnknown;
}

hal::SensorInfo DeviceSequencer::sensorInfo() {
  return call("camera", "reading the sensor size", [&] { return camera().sensorInfo(); }).value();
}

hal::Frame DeviceSequencer::snap(double us, int widthPx, int heightPx) {
  if (exposureUs_ != us) {
    exposureUs_ = kUnknown;
    (void)call("camera", "setting the exposure to " + std::to_string(us) + " µs", [&] { return camera().setExposureUs(us); });
    exposureUs_ = us;
  }
  const auto timeout = frameTimeout(config_.rig, us);
  hal::Result<hal::Frame> frame = call("camera", "a frame at " + std::to_string(us) + " µs", [&] { return camera().snap(timeout); });
  if (frame->widthPx != widthPx || frame->heightPx != heightPx)
    throw Fault{"camera", "delivered a " + std::to_string(frame->widthPx) + "×" + std::to_string(frame->heightPx) +
                              " frame; the session is " + std::to_string(widthPx) + "×" + std::to_string(heightPx)};
  return std::move(frame).value();
}

}  // namespace brrdf::acquisition
