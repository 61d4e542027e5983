// client_limits.hpp — what one client may hold or ask of brrdfd at once ([limits]): open watch
// streams per client address, and a token bucket for the calls that cost CPU (plans, session
// creation). The transport's limits (message size, streams per connection, keepalive, idle
// connections, threads) are gRPC server options set where the server is built.
#pragma once

#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "brrdf/daemon/api_error.hpp"
#include "brrdf/daemon/config.hpp"

namespace brrdf::daemon {

/// "ipv4:192.0.2.7:41234" → "ipv4:192.0.2.7"; "ipv6:[::1]:5" → "ipv6:[::1]"; "unix:…" → "unix"
/// (every local client is one: the socket's permissions decide who they are).
[[nodiscard]] std::string clientOf(std::string_view peer);

class ClientLimits {
public:
  explicit ClientLimits(const ServerLimits& limits) : limits_(limits) {}

  /// An open watch stream; releases its slot when destroyed.
  class WatchSlot {
  public:
    WatchSlot(ClientLimits& owner, std::string client) : owner_(&owner), client_(std::move(client)) {}
    WatchSlot(WatchSlot&& other) noexcept : owner_(other.owner_), client_(std::move(other.client_)) { other.owner_ = nullptr; }
    WatchSlot& operator=(WatchSlot&&) = delete;
    WatchSlot(const WatchSlot&) = delete;
    WatchSlot& operator=(const WatchSlot&) = delete;
    ~WatchSlot();

  private:
    ClientLimits* owner_;
    std::string client_;
  };

  /// A slot for one more watch stream of `peer`'s client, or the error naming the limit.
  [[nodiscard]] std::variant<WatchSlot, ApiError> watch(std::string_view peer);
  /// One plan or session-creation call of `peer`'s client now, or the error naming the limit.
  [[nodiscard]] std::optional<ApiError> planCall(std::string_view peer);

  [[nodiscard]] int openWatches(std::string_view peer);

private:
  struct Bucket {
    double tokens = 0;
    std::chrono::steady_clock::time_point last{};
  };
  ServerLimits limits_;
  std::mutex mutex_;
  std::map<std::string, int, std::less<>> watches_;
  std::map<std::string, Bucket, std::less<>> buckets_;
};

}  // namespace brrdf::daemon
