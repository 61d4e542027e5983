// rig_lock.cpp — lease bookkeeping on the host's monotonic clock.
#include "brrdf/daemon/rig_lock.hpp"

#include <random>

namespace brrdf::daemon {
namespace {

std::string randomLeaseId(std::uint64_t serial) {
  static std::mt19937_64 random{std::random_device{}()};
  char text[40];
  std::snprintf(text, sizeof text, "lease-%llu-%016llx", static_cast<unsigned long long>(serial),
                static_cast<unsigned long long>(random()));
  return text;
}

std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

void RigLock::expireLocked(Clock::time_point now) {
  if (!leaseId_.empty() && now >= expires_) {
    leaseId_.clear();
    clientName_.clear();
  }
}

std::optional<std::string> RigLock::acquire(const std::string& clientName, double leaseS, std::string* broken) {
  std::lock_guard lock(mutex_);
  const Clock::time_point now = Clock::now();
  expireLocked(now);
  if (!leaseId_.empty() && broken == nullptr) return std::nullopt;
  if (!leaseId_.empty()) *broken = clientName_;
  leaseId_ = randomLeaseId(++issued_);
  clientName_ = clientName;
  expires_ = now + seconds(leaseS);
  return leaseId_;
}

bool RigLock::renew(const std::string& leaseId, double leaseS) {
  std::lock_guard lock(mutex_);
  const Clock::time_point now = Clock::now();
  expireLocked(now);
  if (leaseId_.empty() || leaseId != leaseId_) return false;
  expires_ = now + seconds(leaseS);
  return true;
}

bool RigLock::release(const std::string& leaseId) {
  std::lock_guard lock(mutex_);
  expireLocked(Clock::now());
  if (leaseId_.empty() || leaseId != leaseId_) return false;
  leaseId_.clear();
  clientName_.clear();
  return true;
}

bool RigLock::holds(const std::string& leaseId) {
  std::lock_guard lock(mutex_);
  expireLocked(Clock::now());
  return !leaseId_.empty() && leaseId == leaseId_;
}

LockInfo RigLock::holder() {
  std::lock_guard lock(mutex_);
  const Clock::time_point now = Clock::now();
  expireLocked(now);
  if (leaseId_.empty()) return {};
  return {clientName_, leaseId_, std::chrono::duration<double>(expires_ - now).count()};
}

}  // namespace brrdf::daemon
