// clock.cpp — rig time that runs timeScale× while a device is busy and 1× while all are idle, or
// that steps from one declared device activity to the next.
#include "brrdf/sim/clock.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace brrdf::sim {

const char* toString(ClockMode mode) {
  switch (mode) {
    case ClockMode::kScaled: return "scaled";
    case ClockMode::kStepped: return "stepped";
  }
  return "unknown";
}

VirtualClock::VirtualClock(double timeScale) : VirtualClock(ClockMode::kScaled, timeScale) {}

VirtualClock::VirtualClock(ClockMode mode, double timeScale)
    : mode_(mode), timeScale_(timeScale), lastWall_(WallClock::now()) {
  if (!(timeScale >= 1.0))
    throw std::invalid_argument("time scale must be ≥ 1, got " + std::to_string(timeScale));
}

VirtualClock VirtualClock::stepped() { return VirtualClock(ClockMode::kStepped, 1.0); }

void VirtualClock::advanceLocked(WallClock::time_point wallNow) const {
  if (mode_ == ClockMode::kStepped) return;  // the wall is no rig time
  double wallS = std::chrono::duration<double>(wallNow - lastWall_).count();
  lastWall_ = wallNow;
  if (wallS <= 0.0 || frozen_ > 0) return;
  if (lastRigS_ < busyUntilS_) {
    // Busy stretch: scaled, up to the moment the last device frees.
    const double busyWallS = (busyUntilS_ - lastRigS_) / timeScale_;
    const double used = std::min(wallS, busyWallS);
    lastRigS_ += used * timeScale_;
    wallS -= used;
  }
  lastRigS_ += wallS;  // idle: the client's own time, unscaled
}

void VirtualClock::stepToLocked(double toS) const {
  // Never past what the devices declared: time nobody was busy for does not pass.
  lastRigS_ = std::max(lastRigS_, std::min(toS, busyUntilS_));
}

double VirtualClock::nowS() const {
  std::lock_guard lock(mutex_);
  advanceLocked(WallClock::now());
  return lastRigS_;
}

void VirtualClock::busyUntil(double untilS) {
  std::lock_guard lock(mutex_);
  advanceLocked(WallClock::now());
  busyUntilS_ = std::max(busyUntilS_, untilS);
}

double VirtualClock::busyUntilS() const {
  std::lock_guard lock(mutex_);
  return busyUntilS_;
}

VirtualClock::WallClock::duration VirtualClock::wallDurationUntil(double untilS) const {
  std::lock_guard lock(mutex_);
  if (mode_ == ClockMode::kStepped) {
    stepToLocked(untilS);  // the wait the caller is about to do, done
    return WallClock::duration::zero();
  }
  advanceLocked(WallClock::now());
  const double rigS = untilS - lastRigS_;
  if (rigS <= 0.0) return WallClock::duration::zero();
  // The interval is busy up to busyUntilS_ (scaled) and idle after it (1×).
  const double busyPart = std::clamp(busyUntilS_ - lastRigS_, 0.0, rigS);
  const double wallS = busyPart / timeScale_ + (rigS - busyPart);
  return std::chrono::duration_cast<WallClock::duration>(std::chrono::duration<double>(wallS));
}

void VirtualClock::observe(double deviceBusyUntilS) {
  std::lock_guard lock(mutex_);
  if (mode_ == ClockMode::kStepped) stepToLocked(deviceBusyUntilS);
}

VirtualClock::Freeze::Freeze(VirtualClock& clock) : clock_(clock) {
  std::lock_guard lock(clock_.mutex_);
  clock_.advanceLocked(WallClock::now());
  ++clock_.frozen_;
}

VirtualClock::Freeze::~Freeze() {
  std::lock_guard lock(clock_.mutex_);
  clock_.advanceLocked(WallClock::now());  // discards the frozen stretch
  --clock_.frozen_;
}

}  // namespace brrdf::sim
