// rig_lock.hpp — the rig lock: one holder at a time, a lease renewed by heartbeat, expiry.
// Locking is not access control: it only stops two operators driving the rig at once.
#pragma once

#include <chrono>
#include <mutex>
#include <optional>
#include <string>

namespace brrdf::daemon {

struct LockInfo {
  std::string clientName;
  std::string leaseId;   ///< empty: nobody holds it
  double expiresInS = 0.0;
};

class RigLock {
public:
  using Clock = std::chrono::steady_clock;

  /// The lease id, or nullopt when someone else holds an unexpired lease (see holder()).
  /// With `broken` given, a lock someone else holds is taken from them and their name put there.
  std::optional<std::string> acquire(const std::string& clientName, double leaseS, std::string* broken = nullptr);
  /// False when `leaseId` is not the current lease (expired, released or never issued).
  bool renew(const std::string& leaseId, double leaseS);
  bool release(const std::string& leaseId);
  /// Whether `leaseId` holds the lock now.
  [[nodiscard]] bool holds(const std::string& leaseId);
  [[nodiscard]] LockInfo holder();

private:
  void expireLocked(Clock::time_point now);
  std::mutex mutex_;
  std::string clientName_;
  std::string leaseId_;
  Clock::time_point expires_{};
  std::uint64_t issued_ = 0;
};

}  // namespace brrdf::daemon
