// turntable.cpp — trapezoidal motion of the rotary stage, evaluated lazily on rig time.
#include "brrdf/sim/turntable.hpp"

#include <algorithm>
#include <cmath>

#include "brrdf/core/rig_timing.hpp"

namespace brrdf::sim {

Turntable::Turntable(VirtualClock& clock, TurntableConfig config)
    : clock_(clock), config_(config), restDeg_(config.initialDeg) {}

double Turntable::trapezoidDurationS(double distanceDeg, double speedDegS, double accelDegS2,
                                     double decelDegS2) {
  return timing::trapezoidMoveS(distanceDeg, speedDegS, accelDegS2, decelDegS2);
}

Turntable::State Turntable::stateAtLocked(double tS) const {
  if (segments_.empty() || tS >= endS_) return {restDeg_, 0.0};
  auto it = std::upper_bound(segments_.begin(), segments_.end(), tS,
                             [](double t, const Segment& s) { return t < s.t0S; });
  if (it == segments_.begin()) return {segments_.front().x0Deg, segments_.front().v0DegS};
  const Segment& s = *std::prev(it);
  const double dt = tS - s.t0S;
  return {s.x0Deg + s.v0DegS * dt + 0.5 * s.aDegS2 * dt * dt, s.v0DegS + s.aDegS2 * dt};
}

bool Turntable::movingAtLocked(double tS) const { return !segments_.empty() && tS < endS_; }

void Turntable::freezeLocked(double tS) {
  const State s = stateAtLocked(tS);
  segments_.clear();
  restDeg_ = s.xDeg;
  endS_ = tS;
  homing_ = false;
}

double Turntable::planTrapezoidLocked(double tS, double fromDeg, double toDeg, double speedDegS,
                                      double accelDegS2, double decelDegS2) {
  const double d = std::abs(toDeg - fromDeg);
  const double dir = toDeg >= fromDeg ? 1.0 : -1.0;
  if (d <= 0.0) return tS;
  const double rampDeg = speedDegS * speedDegS / (2.0 * accelDegS2) +
                         speedDegS * speedDegS / (2.0 * decelDegS2);
  double peak = speedDegS;
  double cruiseS = 0.0;
  if (rampDeg <= d)
    cruiseS = (d - rampDeg) / speedDegS;
  else
    peak = std::sqrt(2.0 * d * accelDegS2 * decelDegS2 / (accelDegS2 + decelDegS2));
  const double accelS = peak / accelDegS2;
  const double decelS = peak / decelDegS2;
  const double accelDeg = peak * peak / (2.0 * accelDegS2);
  segments_.push_back({tS, fromDeg, 0.0, dir * accelDegS2});
  if (cruiseS > 0.0) segments_.push_back({tS + accelS, fromDeg + dir * accelDeg, dir * peak, 0.0});
  segments_.push_back({tS + accelS + cruiseS, fromDeg + dir * (accelDeg + peak * cruiseS),
                       dir * peak, -dir * decelDegS2});
  return tS + accelS + cruiseS + decelS;
}

bool Turntable::startLocked(double targetDeg, double speedDegS, double accelDegS2,
                            double decelDegS2, bool homing) {
  const double now = clock_.nowS();
  if (alarm_ != turntable_alarm::kNone) return false;
  const bool badData = !(speedDegS > 0.0) || !(accelDegS2 > 0.0) || !(decelDegS2 > 0.0) ||
                       speedDegS > config_.maxSpeedDegS || !std::isfinite(targetDeg);
  const bool overtravel = !homing && (targetDeg < config_.minDeg || targetDeg > config_.maxDeg);
  if (badData || overtravel) {
    // The drive stops and latches the alarm; the move never starts.
    freezeLocked(now);
    alarm_ = badData ? turntable_alarm::kOperationDataError : turntable_alarm::kSoftwareOvertravel;
    return false;
  }
  double startS = now;
  double fromDeg = restDeg_;
  std::vector<Segment> prefix;
  if (movingAtLocked(now)) {
    // A new move during a move: decelerate to rest first, then start from there.
    const State s = stateAtLocked(now);
    const double stopS = std::abs(s.vDegS) / decelDegS2_;
    prefix.push_back({now, s.xDeg, s.vDegS, s.vDegS > 0.0 ? -decelDegS2_ : decelDegS2_});
    startS = now + stopS;
    fromDeg = s.xDeg + 0.5 * s.vDegS * stopS;
  }
  segments_ = std::move(prefix);
  if (homing) {  // the home sensor re-references the table: no slip, no play taken up
    slippedDeg_ = 0.0;
    lastMoveDown_ = false;
  } else if (targetDeg != fromDeg) {
    lastMoveDown_ = targetDeg < fromDeg;
  }
  if (!homing && slipArmed_ && (std::isnan(faults_.slipAtDeg) || std::abs(targetDeg - faults_.slipAtDeg) < 0.005)) {
    slippedDeg_ += faults_.slipDeg;
    slipArmed_ = false;
  }
  endS_ = planTrapezoidLocked(startS, fromDeg, targetDeg, speedDegS, accelDegS2, decelDegS2);
  if (segments_.empty()) endS_ = now;  // already there
  restDeg_ = targetDeg;
  decelDegS2_ = decelDegS2;
  homing_ = homing;
  if (endS_ > now) clock_.busyUntil(endS_);
  return true;
}

bool Turntable::moveAbsolute(double targetDeg, double speedDegS, double accelDegS2,
                             double decelDegS2) {
  std::lock_guard lock(mutex_);
  return startLocked(targetDeg, speedDegS, accelDegS2, decelDegS2, false);
}

bool Turntable::home() {
  std::lock_guard lock(mutex_);
  return startLocked(config_.homeDeg, config_.homeSpeedDegS, config_.homeAccelDegS2,
                     config_.homeAccelDegS2, true);
}

void Turntable::stop() {
  std::lock_guard lock(mutex_);
  const double now = clock_.nowS();
  if (!movingAtLocked(now)) return;
  const State s = stateAtLocked(now);
  const double stopS = std::abs(s.vDegS) / decelDegS2_;
  segments_ = {{now, s.xDeg, s.vDegS, s.vDegS > 0.0 ? -decelDegS2_ : decelDegS2_}};
  restDeg_ = s.xDeg + 0.5 * s.vDegS * stopS;
  endS_ = now + stopS;
  homing_ = false;  // an interrupted return-to-home is not at home
}

void Turntable::raiseAlarm(std::uint16_t code) {
  std::lock_guard lock(mutex_);
  freezeLocked(clock_.nowS());
  alarm_ = code;
}

void Turntable::resetAlarm() {
  std::lock_guard lock(mutex_);
  alarm_ = turntable_alarm::kNone;
}

double Turntable::positionDeg() const {
  std::lock_guard lock(mutex_);
  return stateAtLocked(clock_.nowS()).xDeg;
}

void Turntable::setFaults(const TurntableFaults& faults) {
  std::lock_guard lock(mutex_);
  faults_ = faults;
  slipArmed_ = faults.slipDeg != 0.0;
}

double Turntable::loadPositionDeg() const {
  std::lock_guard lock(mutex_);
  return stateAtLocked(clock_.nowS()).xDeg + faults_.offsetDeg + slippedDeg_ -
         (lastMoveDown_ ? faults_.backlashDeg : 0.0);
}

double Turntable::targetDeg() const {
  std::lock_guard lock(mutex_);
  return restDeg_;
}

double Turntable::velocityDegS() const {
  std::lock_guard lock(mutex_);
  return stateAtLocked(clock_.nowS()).vDegS;
}

bool Turntable::moving() const {
  std::lock_guard lock(mutex_);
  return movingAtLocked(clock_.nowS());
}

bool Turntable::homed() const {
  std::lock_guard lock(mutex_);
  return homing_ && !movingAtLocked(clock_.nowS());
}

std::uint16_t Turntable::alarmCode() const {
  std::lock_guard lock(mutex_);
  return alarm_;
}

double Turntable::moveEndS() const {
  std::lock_guard lock(mutex_);
  return endS_;
}

}  // namespace brrdf::sim
