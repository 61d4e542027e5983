// auth.hpp — the bearer tokens of [auth] token_file: which brrdf.v1 call may go on. The tokens
// are compared in constant time and never logged nor echoed; grpc.health.v1 and reflection are
// not checked (load balancers and monitoring call them without a token).
#pragma once

#include <array>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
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

  [[nodiscard]] bool enabled() const { return !tokens_.empty(); }

  /// The name of the token in `metadata`'s `authorization: Bearer <token>`, or the
  /// UNAUTHENTICATED error that says what is missing (naming the token file, not the token).
  [[nodiscard]] std::variant<std::string, ApiError> identify(const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const;

  /// identify() for a call of `service`/`method`; a refusal is logged (warn, at most one line a
  /// second, with the peer and the method). nullopt: the call may go on.
  [[nodiscard]] std::optional<ApiError> check(const grpc::ServerContext& context, std::string_view service, std::string_view method);

private:
  struct Entry {
    std::string name;
    std::array<unsigned char, 32> sha256;  ///< the token's digest: compared in constant time whatever the length
  };
  std::vector<Entry> tokens_;
  std::filesystem::path tokenFile_;
  std::mutex logMutex_;
  std::chrono::steady_clock::time_point lastLog_{};
  unsigned long unlogged_ = 0;  ///< refusals since the last warning
};

}  // namespace brrdf::daemon
