// auth.cpp — bearer tokens: the constant-time check and the rate-limited log of refusals.
#include "brrdf/daemon/auth.hpp"

#include <openssl/crypto.h>

#include <spdlog/spdlog.h>

#include "brrdf/daemon/digest.hpp"

namespace brrdf::daemon {
namespace {

/// "Bearer <token>" → the token; the scheme is case-insensitive (RFC 7235). nullopt: not a
/// bearer credential.
std::optional<std::string_view> bearerToken(std::string_view value) {
  constexpr std::string_view kScheme = "bearer";
  if (value.size() <= kScheme.size() || value[kScheme.size()] != ' ') return std::nullopt;
  for (std::size_t i = 0; i < kScheme.size(); ++i)
    if ((value[i] | 0x20) != kScheme[i]) return std::nullopt;
  value.remove_prefix(kScheme.size());
  while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
  while (!value.empty() && value.back() == ' ') value.remove_suffix(1);
  if (value.empty()) return std::nullopt;
  return value;
}

}  // namespace

TokenAuth::TokenAuth(const std::vector<AuthToken>& tokens, std::filesystem::path tokenFile) : tokenFile_(std::move(tokenFile)) {
  for (const AuthToken& t : tokens) tokens_.push_back({t.name, sha256(t.token)});
}

std::variant<std::string, ApiError> TokenAuth::identify(const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const {
  bool sentBearer = false;
  const Entry* match = nullptr;
  const auto [first, last] = metadata.equal_range("authorization");
  for (auto it = first; it != last; ++it) {
    const std::optional<std::string_view> token = bearerToken(std::string_view(it->second.data(), it->second.size()));
    if (!token) continue;
    sentBearer = true;
    const std::array<unsigned char, 32> digest = sha256(*token);
    for (const Entry& e : tokens_)  // every entry, no early exit: the time says nothing about which
      if (CRYPTO_memcmp(e.sha256.data(), digest.data(), digest.size()) == 0 && !match) match = &e;
  }
  if (match) return match->name;
  if (!sentBearer)
    return ApiError{ApiCode::kUnauthenticated,
                    "this brrdfd needs a token: send `authorization: Bearer <token>` (brrdfctl --token / BRRDF_TOKEN)"};
  return ApiError{ApiCode::kUnauthenticated, "the token sent is not one of brrdfd's tokens (" + tokenFile_.string() + ")"};
}

std::optional<ApiError> TokenAuth::check(const grpc::ServerContext& context, std::string_view service, std::string_view method) {
  if (!enabled()) return std::nullopt;
  std::variant<std::string, ApiError> who = identify(context.client_metadata());
  if (const auto* name = std::get_if<std::string>(&who)) {
    spdlog::debug("{}/{} from {} with the token \"{}\"", service, method, context.peer(), *name);
    return std::nullopt;
  }
  ApiError error = std::get<ApiError>(std::move(who));
  // The message names what was missing and the token file, never the token: safe to log.
  std::lock_guard lock(logMutex_);
  const auto now = std::chrono::steady_clock::now();
  if (lastLog_ != std::chrono::steady_clock::time_point{} && now - lastLog_ < std::chrono::seconds(1)) {
    ++unlogged_;
  } else {
    if (unlogged_ == 0)
      spdlog::warn("refused {}/{} from {}: {}", service, method, context.peer(), error.message);
    else
      spdlog::warn("refused {}/{} from {}: {} ({} more refused since the last warning)", service, method, context.peer(),
                   error.message, unlogged_);
    lastLog_ = now;
    unlogged_ = 0;
  }
  return error;
}

}  // namespace brrdf::daemon
