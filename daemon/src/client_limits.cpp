// client_limits.cpp — watch slots and the plan-call token bucket, per client address.
#include "brrdf/daemon/client_limits.hpp"

#include <algorithm>

namespace brrdf::daemon {

std::string clientOf(std::string_view peer) {
  if (peer.starts_with("unix:")) return "unix";
  const std::size_t colon = peer.rfind(':');
  const std::size_t scheme = peer.find(':');
  if (colon == std::string_view::npos || colon == scheme) return std::string(peer);
  return std::string(peer.substr(0, colon));  // drop the port
}

ClientLimits::WatchSlot::~WatchSlot() {
  if (!owner_) return;
  std::lock_guard lock(owner_->mutex_);
  auto it = owner_->watches_.find(client_);
  if (it != owner_->watches_.end() && --it->second <= 0) owner_->watches_.erase(it);
}

std::variant<ClientLimits::WatchSlot, ApiError> ClientLimits::watch(std::string_view peer) {
  std::string client = clientOf(peer);
  std::lock_guard lock(mutex_);
  int& open = watches_[client];
  if (open >= limits_.watchersPerClient)
    return ApiError{ApiCode::kResourceExhausted, "this client (" + client + ") has " + std::to_string(open) +
                                                     " watch streams open, the most [limits] watchers_per_client allows; "
                                                     "close one (a watcher that stops reading still holds its slot)"};
  ++open;
  return WatchSlot(*this, std::move(client));
}

std::optional<ApiError> ClientLimits::planCall(std::string_view peer) {
  const std::string client = clientOf(peer);
  const auto now = std::chrono::steady_clock::now();
  const double burst = std::max(1.0, 2.0 * limits_.plansPerSecond);
  std::lock_guard lock(mutex_);
  Bucket& b = buckets_[client];
  if (b.last == std::chrono::steady_clock::time_point{}) b.tokens = burst;
  else b.tokens = std::min(burst, b.tokens + std::chrono::duration<double>(now - b.last).count() * limits_.plansPerSecond);
  b.last = now;
  if (b.tokens < 1.0)
    return ApiError{ApiCode::kResourceExhausted, "this client (" + client + ") asks for plans or sessions faster than [limits] "
                                                     "plans_per_second = " + std::to_string(limits_.plansPerSecond) +
                                                     " allows; try again in a second"};
  b.tokens -= 1.0;
  return std::nullopt;
}

int ClientLimits::openWatches(std::string_view peer) {
  std::lock_guard lock(mutex_);
  auto it = watches_.find(clientOf(peer));
  return it == watches_.end() ? 0 : it->second;
}

}  // namespace brrdf::daemon
