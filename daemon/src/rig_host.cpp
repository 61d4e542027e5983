// rig_host.cpp — one rig, a status cache, manual control under the lock.
#include "brrdf/daemon/rig_host.hpp"

#include <chrono>
#include <cmath>

#include <spdlog/spdlog.h>

namespace brrdf::daemon {
namespace {

constexpr int kReopenWaitS = 30;
constexpr const char* kRoles[] = {"turntable", "illumination filter", "detection filter", "LED wheel", "camera"};
constexpr const char* kApiNames[] = {"turntable", "illumination_filter", "detection_filter", "led_wheel", "camera"};

ApiError deviceError(const hal::Error& e) {
  const ApiCode code = e.code == hal::ErrorCode::kOutOfRange ? ApiCode::kInvalidArgument : ApiCode::kUnavailable;
  return {code, e.what()};
}

bool devicesChanged(const std::vector<DeviceStatusInfo>& now, const std::vector<DeviceStatusInfo>& before) {
  if (now.size() != before.size()) return true;
  for (std::size_t i = 0; i < now.size(); ++i)
    if (now[i].connected != before[i].connected || now[i].error != before[i].error) return true;
  return false;
}

}  // namespace

RigHost::RigHost(const DaemonConfig& config) : config_(config) {
  rig_ = std::make_unique<hal::Rig>(hal::Rig::open(config.rig));
  for (const hal::DeviceReport& r : rig_->reports())
    if (r.ok) spdlog::info("{} at {}: {}", r.role, r.uri, r.detail);
    else spdlog::warn("{} at {} did not open: {}", r.role, r.uri, r.detail);
  clock_ = std::make_unique<RigClock>(*rig_);
  readIdentities();
  poll();
  poller_ = std::thread([this] { pollLoop(); });
}

RigHost::~RigHost() {
  {
    std::lock_guard lock(statusMutex_);
    stop_ = true;
  }
  statusChanged_.notify_all();
  if (poller_.joinable()) poller_.join();
}

void RigHost::pollLoop() {
  std::unique_lock lock(statusMutex_);
  while (!stop_) {
    statusChanged_.wait_for(lock, std::chrono::milliseconds(500));
    if (stop_) break;
    lock.unlock();
    poll();
    lock.lock();
  }
}

double RigHost::rigTimeS() {
  std::lock_guard lock(clockMutex_);
  return clock_->nowS();
}

void RigHost::readIdentities() {
  auto text = [](auto* device) -> std::string {
    if (device == nullptr) return "";
    hal::Result<hal::DeviceIdentity> id = device->identity();
    if (!id.ok()) return "";
    std::string out = id->model;
    for (const std::string* part : {&id->serial, &id->firmware})
      if (!part->empty()) out += (out.empty() ? "" : ", ") + *part;
    return out;
  };
  identities_ = {text(rig_->turntable()), text(rig_->illuminationFilter()), text(rig_->detectionFilter()),
                 text(rig_->ledWheel()), text(rig_->camera())};
}

void RigHost::poll() {
  std::shared_lock swap(rigSwap_);
  RigStatusInfo s;
  const std::vector<hal::DeviceReport>& reports = rig_->reports();
  for (std::size_t i = 0; i < 5; ++i) {
    DeviceStatusInfo d;
    d.name = kApiNames[i];
    for (const hal::DeviceReport& r : reports)
      if (r.role == kRoles[i]) {
        d.uri = r.uri;
        d.connected = r.ok;
        if (r.ok) d.identity = identities_[i].empty() ? r.detail : identities_[i];
        else d.error = r.detail;
      }
    s.devices.push_back(d);
  }
  if (hal::Turntable* t = rig_->turntable()) {
    hal::Result<hal::TurntableState> st = t->state();
    if (st.ok()) {
      s.turntableDeg = st->positionDeg, s.turntableMoving = st->moving, s.turntableHomed = st->ready;
      if (st->alarmCode != 0) s.devices[0].error = "alarm code 0x" + std::to_string(st->alarmCode);  // it answers: connected
    } else {
      s.devices[0].error = st.error().what();
      s.devices[0].connected = false;  // opened once, but not answering now
    }
  }
  for (int k = 0; k < 2; ++k)
    if (hal::TunableFilter* f = k == 0 ? rig_->illuminationFilter() : rig_->detectionFilter()) {
      hal::Result<double> nm = f->wavelengthNm();
      if (nm.ok()) {
        (k == 0 ? s.illuminationNm : s.detectionNm) = nm.value();
      } else {
        s.devices[static_cast<std::size_t>(1 + k)].error = nm.error().what();
        s.devices[static_cast<std::size_t>(1 + k)].connected = false;
      }
    }
  if (hal::LedWheel* w = rig_->ledWheel()) {
    hal::Result<int> slot = w->position();
    if (slot.ok()) {
      s.ledWheelSlot = slot.value();
    } else {
      s.devices[3].error = slot.error().what();
      s.devices[3].connected = false;
    }
  }
  s.rigTimeS = rigTimeS();
  s.lock = lock_.holder();
  std::lock_guard lock(statusMutex_);
  s.runningSessionId = runningSession_;
  const bool changed = s.turntableDeg != status_.turntableDeg || s.turntableMoving != status_.turntableMoving ||
                       s.illuminationNm != status_.illuminationNm || s.detectionNm != status_.detectionNm ||
                       s.ledWheelSlot != status_.ledWheelSlot || s.lock.leaseId != status_.lock.leaseId ||
                       s.runningSessionId != status_.runningSessionId || s.devices.size() != status_.devices.size() ||
                       devicesChanged(s.devices, status_.devices);  // a watcher sees a device go and come back
  s.version = status_.version + (changed ? 1 : 0);
  status_ = std::move(s);
  if (changed) statusChanged_.notify_all();
}

RigStatusInfo RigHost::status() {
  std::lock_guard lock(statusMutex_);
  RigStatusInfo s = status_;
  s.lock = lock_.holder();  // the lease's time left is always current
  return s;
}

RigStatusInfo RigHost::waitStatus(std::uint64_t afterVersion, double timeoutS) {
  std::unique_lock lock(statusMutex_);
  statusChanged_.wait_for(lock, std::chrono::duration<double>(timeoutS),
                          [&] { return stop_ || status_.version > afterVersion; });
  RigStatusInfo s = status_;
  lock.unlock();
  s.lock = lock_.holder();
  return s;
}

void RigHost::reopenMissing() {
  // A device can be briefly unavailable after a crash (a GigE camera keeps the dead client's
  // control privilege until its heartbeat times out): try for a while before giving up.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(kReopenWaitS);
  for (int attempt = 1; !rig_->allOpen(); ++attempt) {
    // Devices are re-created together: a Rig owns them as one (cheap on loopback, rare on a rig).
    spdlog::info("re-opening the rig (attempt {}): not every device is open", attempt);
    {
      std::unique_lock swap(rigSwap_);
      rig_.reset();  // the old connections go first: a device serves one client at a time
      auto fresh = std::make_unique<hal::Rig>(hal::Rig::open(config_.rig));
      std::lock_guard lock(clockMutex_);
      rig_ = std::move(fresh);
      clock_ = std::make_unique<RigClock>(*rig_);
      readIdentities();
    }
    if (rig_->allOpen() || std::chrono::steady_clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::seconds(2));
  }
}

std::variant<hal::Rig*, ApiError> RigHost::claimForSession(const std::string& sessionId) {
  const LockInfo holder = lock_.holder();
  if (!holder.leaseId.empty())
    return ApiError{ApiCode::kFailedPrecondition, "the rig lock is held by \"" + holder.clientName +
                                                      "\" (manual control); it must be released or expire first"};
  std::unique_lock devices(deviceMutex_, std::try_to_lock);
  if (!devices.owns_lock()) {
    std::lock_guard lock(statusMutex_);
    return ApiError{ApiCode::kFailedPrecondition, runningSession_.empty() ? std::string("the rig is busy with a manual control call")
                                                                           : "session " + runningSession_ + " is running"};
  }
  devices.release();  // held until releaseFromSession()
  {
    std::lock_guard lock(statusMutex_);
    runningSession_ = sessionId;
  }
  reopenMissing();
  return rig_.get();
}

void RigHost::releaseFromSession() {
  {
    std::lock_guard lock(statusMutex_);
    runningSession_.clear();
  }
  deviceMutex_.unlock();
  poll();
}

RigLimits RigHost::limits() { return rigLimitsOf(*rig_, config_); }

std::optional<ApiError> RigHost::checkControl(const std::string& leaseId) {
  if (leaseId.empty()) {
    const LockInfo h = lock_.holder();
    return ApiError{ApiCode::kFailedPrecondition, h.leaseId.empty() ? std::string("the rig lock is needed: AcquireLock first")
                                                                    : "the rig lock is held by \"" + h.clientName + "\""};
  }
  if (!lock_.holds(leaseId)) {
    const LockInfo h = lock_.holder();
    return ApiError{ApiCode::kFailedPrecondition,
                    h.leaseId.empty() ? "lease_id \"" + leaseId + "\" is not the rig lock (expired or released); nobody holds it now"
                                      : "the rig lock is held by \"" + h.clientName + "\", not by lease_id \"" + leaseId + "\""};
  }
  std::lock_guard lock(statusMutex_);
  if (!runningSession_.empty())
    return ApiError{ApiCode::kFailedPrecondition, "session " + runningSession_ + " is running: manual control waits until it pauses or ends"};
  return std::nullopt;
}

#define BRRDF_CONTROL_PREAMBLE(leaseId)                                   \
  if (auto refused = checkControl(leaseId)) return *refused;              \
  std::unique_lock devices(deviceMutex_, std::try_to_lock);               \
  if (!devices.owns_lock()) return ApiError{ApiCode::kFailedPrecondition, "the rig is busy (a session is starting)"};

ApiResult<RigStatusInfo> RigHost::home(const std::string& leaseId) {
  BRRDF_CONTROL_PREAMBLE(leaseId)
  hal::Turntable* t = rig_->turntable();
  if (!t) return ApiError{ApiCode::kUnavailable, "turntable: not connected"};
  const auto timeout = millisecondsOf(config_.rig.turntable.moveTimeoutS);
  hal::Status s = t->home();
  if (s.ok()) s = t->waitUntilInPosition(timeout);
  if (!s.ok()) return deviceError(s.error());
  devices.unlock();
  poll();
  return status();
}

ApiResult<RigStatusInfo> RigHost::move(const std::string& leaseId, double deg) {
  if (!std::isfinite(deg) || deg < config_.rig.turntable.minDeg || deg > config_.rig.turntable.maxDeg)
    return ApiError{ApiCode::kInvalidArgument, "turntable_deg = " + std::to_string(deg) + " lies outside the stage's limits [" +
                                                   std::to_string(config_.rig.turntable.minDeg) + ", " +
                                                   std::to_string(config_.rig.turntable.maxDeg) + "]°"};
  BRRDF_CONTROL_PREAMBLE(leaseId)
  hal::Turntable* t = rig_->turntable();
  if (!t) return ApiError{ApiCode::kUnavailable, "turntable: not connected"};
  const auto timeout = millisecondsOf(config_.rig.turntable.moveTimeoutS);
  hal::Status s = t->moveTo(deg);
  if (s.ok()) s = t->waitUntilInPosition(timeout);
  if (!s.ok()) return deviceError(s.error());
  devices.unlock();
  poll();
  return status();
}

ApiResult<RigStatusInfo> RigHost::tune(const std::string& leaseId, double illuminationNm, double detectionNm) {
  for (auto [nm, field, filter] : {std::tuple{illuminationNm, "illumination_nm", rig_->illuminationFilter()},
                                   std::tuple{detectionNm, "detection_nm", rig_->detectionFilter()}}) {
    if (nm == 0.0) continue;
    if (!filter) return ApiError{ApiCode::kUnavailable, std::string(field) + ": the filter is not connected"};
    const hal::WavelengthRange r = filter->range();
    if (!std::isfinite(nm) || nm < r.minNm || nm > r.maxNm)
      return ApiError{ApiCode::kInvalidArgument, std::string(field) + " = " + std::to_string(nm) + " lies outside the filter's range [" +
                                                     std::to_string(r.minNm) + ", " + std::to_string(r.maxNm) + "] nm"};
  }
  BRRDF_CONTROL_PREAMBLE(leaseId)
  if (illuminationNm != 0.0) {
    hal::Status s = rig_->illuminationFilter()->tune(illuminationNm, millisecondsOf(config_.rig.illuminationFilter.settleTimeoutS));
    if (!s.ok()) return deviceError(s.error());
  }
  if (detectionNm != 0.0) {
    hal::Status s = rig_->detectionFilter()->tune(detectionNm, millisecondsOf(config_.rig.detectionFilter.settleTimeoutS));
    if (!s.ok()) return deviceError(s.error());
  }
  devices.unlock();
  poll();
  return status();
}

ApiResult<RigStatusInfo> RigHost::selectLed(const std::string& leaseId, int slot) {
  hal::LedWheel* w = rig_->ledWheel();
  if (!w) return ApiError{ApiCode::kUnavailable, "led_wheel: not connected"};
  if (slot < 1 || slot > w->slotCount())
    return ApiError{ApiCode::kInvalidArgument, "slot = " + std::to_string(slot) + " is not on the " + std::to_string(w->slotCount()) + "-slot wheel"};
  BRRDF_CONTROL_PREAMBLE(leaseId)
  hal::Status s = w->select(slot, millisecondsOf(config_.rig.ledWheel.moveTimeoutS));
  if (!s.ok()) return deviceError(s.error());
  devices.unlock();
  poll();
  return status();
}

ApiResult<hal::Frame> RigHost::snap(const std::string& leaseId, double exposureUs, bool dark) {
  hal::Camera* c = rig_->camera();
  if (!c) return ApiError{ApiCode::kUnavailable, "camera: not connected"};
  const RigLimits l = limits();
  if (!std::isfinite(exposureUs) || exposureUs < l.minExposureUs || exposureUs > l.maxExposureUs)
    return ApiError{ApiCode::kInvalidArgument, "exposure_us = " + std::to_string(exposureUs) + " lies outside the camera's [" +
                                                   std::to_string(l.minExposureUs) + ", " + std::to_string(l.maxExposureUs) + "] µs"};
  if (dark && (config_.rig.ledWheel.darkSlot == 0 || !rig_->ledWheel()))
    return ApiError{ApiCode::kFailedPrecondition, "dark = true needs a dark slot on the LED wheel (led_wheel.dark_slot) and the wheel connected"};
  BRRDF_CONTROL_PREAMBLE(leaseId)
  int restore = 0;
  if (dark) {
    hal::Result<int> at = rig_->ledWheel()->position();
    if (!at.ok()) return deviceError(at.error());
    restore = at.value();
    hal::Status s = rig_->ledWheel()->select(config_.rig.ledWheel.darkSlot, millisecondsOf(config_.rig.ledWheel.moveTimeoutS));
    if (!s.ok()) return deviceError(s.error());
  }
  hal::Status s = c->setExposureUs(exposureUs);
  if (!s.ok()) return deviceError(s.error());
  hal::Result<hal::Frame> frame = c->snap(frameTimeout(config_.rig, exposureUs));
  if (dark) (void)rig_->ledWheel()->select(restore, millisecondsOf(config_.rig.ledWheel.moveTimeoutS));
  if (!frame.ok()) return deviceError(frame.error());
  return std::move(frame).value();
}

#undef BRRDF_CONTROL_PREAMBLE

}  // namespace brrdf::daemon
