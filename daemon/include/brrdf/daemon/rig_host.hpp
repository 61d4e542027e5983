// rig_host.hpp — the daemon's one hal::Rig: who may drive it (a running session or the lock
// holder), a status cache refreshed by a poller (so status calls never wait on a device), and
// the manual control calls.
#pragma once

#include <array>
#include <condition_variable>
#include <mutex>
#include <shared_mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "brrdf/daemon/api_error.hpp"
#include "brrdf/daemon/config.hpp"
#include "brrdf/acquisition/engine.hpp"
#include "brrdf/daemon/rig_lock.hpp"
#include "brrdf/hal/rig.hpp"

namespace brrdf::daemon {

struct DeviceStatusInfo {
  std::string name, identity, uri, error;
  bool connected = false;
};

struct RigStatusInfo {
  std::vector<DeviceStatusInfo> devices;
  double turntableDeg = 0.0;
  bool turntableMoving = false, turntableHomed = false;
  double illuminationNm = 0.0, detectionNm = 0.0;
  int ledWheelSlot = 0;
  LockInfo lock;
  std::string runningSessionId;
  double rigTimeS = 0.0;
  std::uint64_t version = 0;  ///< grows with every change
};

template <typename T>
using ApiResult = std::variant<T, ApiError>;

class RigHost {
public:
  explicit RigHost(const DaemonConfig& config);
  ~RigHost();

  /// The cached status (refreshed every 0.5 s and after every control call).
  [[nodiscard]] RigStatusInfo status();
  /// Waits until the status version exceeds `afterVersion` or `timeoutS` passes.
  RigStatusInfo waitStatus(std::uint64_t afterVersion, double timeoutS);

  RigLock& lock() { return lock_; }
  [[nodiscard]] const DaemonConfig& config() const { return config_; }

  /// The rig for a session's run thread, exclusively: nullopt-equivalent error when manual
  /// control or another session has it. Re-opens devices that failed to open before.
  std::variant<hal::Rig*, ApiError> claimForSession(const std::string& sessionId);
  void releaseFromSession();
  /// The rig for read-only use outside a run (identities, limits at creation).
  hal::Rig& rigUnsafe() { return *rig_; }
  [[nodiscard]] RigLimits limits();
  [[nodiscard]] double rigTimeS();

  // Manual control: lease checked, refused while a session runs.
  ApiResult<RigStatusInfo> home(const std::string& leaseId);
  ApiResult<RigStatusInfo> move(const std::string& leaseId, double deg);
  ApiResult<RigStatusInfo> tune(const std::string& leaseId, double illuminationNm, double detectionNm);
  ApiResult<RigStatusInfo> selectLed(const std::string& leaseId, int slot);
  ApiResult<hal::Frame> snap(const std::string& leaseId, double exposureUs, bool dark);

private:
  std::optional<ApiError> checkControl(const std::string& leaseId);
  void poll();
  void pollLoop();
  void reopenMissing();

  const DaemonConfig& config_;
  std::unique_ptr<hal::Rig> rig_;
  std::array<std::string, 5> identities_;  // "model serial firmware" per device, read once per rig open
  void readIdentities();                     // only while nothing else uses the devices
  std::shared_mutex rigSwap_;   // poll() reads rig_ shared; reopenMissing() replaces it exclusively
  RigLock lock_;
  std::mutex deviceMutex_;      // held by a session run (whole run) or one manual call
  std::string runningSession_;  // guarded by statusMutex_
  std::mutex statusMutex_;
  std::condition_variable statusChanged_;
  RigStatusInfo status_;
  bool stop_ = false;
  std::thread poller_;
  std::unique_ptr<RigClock> clock_;
  std::mutex clockMutex_;
};

}  // namespace brrdf::daemon
