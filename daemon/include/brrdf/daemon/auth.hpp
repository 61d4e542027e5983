// auth.hpp — the bearer tokens of [auth] token_file: who calls, and whether their role may make
// the call (roles.hpp). The tokens are kept as SHA-256 digests, compared in constant time and
// never logged nor echoed; grpc.health.v1 and reflection are not checked (load balancers and
// monitoring call them without a token). The tokens can be replaced while serving (SIGHUP).
#pragma once

#include <array>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <shared_mutex>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <grpcpp/server_context.h>
#include <grpcpp/support/string_ref.h>

#include "brrdf/daemon/api_error.hpp"
#include "brrdf/daemon/config.hpp"

namespace brrdf::daemon {

class TokenAuth {
public:
  /// `tokens` empty: every call goes on (no [auth] in brrdfd.toml).
  TokenAuth(const std::vector<AuthToken>& tokens, std::filesystem::path tokenFile);

  [[nodiscard]] bool enabled() const;

  /// The token's name and role in `metadata`'s `authorization: Bearer <token>`, or the
  /// UNAUTHENTICATED error that says what is missing (naming the token file, not the token).
  /// The Caller's peer is left empty.
  [[nodiscard]] std::variant<Caller, ApiError> identify(const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const;

  /// identify() and the role check for a call of `service`/`method`: UNAUTHENTICATED without a
  /// known token, PERMISSION_DENIED naming the role needed and the token's. A refusal is logged
  /// (warn, at most one line a second, with the peer and the method). Without [auth] every
  /// caller is an admin named "".
  [[nodiscard]] std::variant<Caller, ApiError> check(const grpc::ServerContext& context, std::string_view service,
                                                     std::string_view method);

  /// New tokens for every later call (SIGHUP); calls under way finish with the old ones.
  /// Turning auth on or off this way is refused by the caller (a restart does that).
  void replace(const std::vector<AuthToken>& tokens, std::filesystem::path tokenFile);

private:
  void logRefusal(const grpc::ServerContext& context, std::string_view service, std::string_view method, const ApiError& error);

  mutable std::shared_mutex tokensMutex_;
  std::vector<AuthToken> tokens_;
  std::filesystem::path tokenFile_;
  std::mutex logMutex_;
  std::chrono::steady_clock::time_point lastLog_{};
  unsigned long unlogged_ = 0;  ///< refusals since the last warning
};

}  // namespace brrdf::daemon
