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

TokenAuth::TokenAuth(const std::vector<AuthToken>& tokens, std::filesystem::path tokenFile)
    : tokens_(tokens), tokenFile_(std::move(tokenFile)) {}

bool TokenAuth::enabled() const {
  std::shared_lock lock(tokensMutex_);
  return !tokens_.empty();
}

void TokenAuth::replace(const std::vector<AuthToken>& tokens, std::filesystem::path tokenFile) {
  std::unique_lock lock(tokensMutex_);
  tokens_ = tokens;
  tokenFile_ = std::move(tokenFile);
}

std::variant<Caller, ApiError> TokenAuth::identify(const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const {
  std::shared_lock lock(tokensMutex_);
  bool sentBearer = false;
  const AuthToken* match = nullptr;
  const auto [first, last] = metadata.equal_range("authorization");
  for (auto it = first; it != last; ++it) {
    const std::optional<std::string_view> token = bearerToken(std::string_view(it->second.data(), it->second.size()));
    if (!token) continue;
    sentBearer = true;
    const std::array<unsigned char, 32> digest = sha256(*token);
    for (const AuthToken& e : tokens_)  // every entry, no early exit: the time says nothing about which
      if (CRYPTO_memcmp(e.sha256.data(), digest.data(), digest.size()) == 0 && !match) match = &e;
  }
  if (match) return Caller{match->name, match->role, ""};
  if (!sentBearer)
    return ApiError{ApiCode::kUnauthenticated,
                    "this brrdfd needs a token: send `authorization: Bearer <token>` (brrdfctl --token / BRRDF_TOKEN)"};
  return ApiError{ApiCode::kUnauthenticated, "the token sent is not one of brrdfd's tokens (" + tokenFile_.string() + ")"};
}

std::variant<Caller, ApiError> TokenAuth::check(const grpc::ServerContext& context, std::string_view service,
                                                std::string_view method) {
  const std::string fullMethod = std::string(service) + "/" + std::string(method);
  const std::optional<Role> needed = requiredRole(fullMethod);
  if (!needed) {  // fail closed: a method nobody gave a role
    ApiError error{ApiCode::kPermissionDenied, fullMethod + " has no role in brrdfd's table (daemon/src/roles.cpp)"};
    logRefusal(context, service, method, error);
    return error;
  }
  if (!enabled()) return Caller{"", Role::kAdmin, context.peer()};
  std::variant<Caller, ApiError> who = identify(context.client_metadata());
  if (auto* caller = std::get_if<Caller>(&who)) {
    caller->peer = context.peer();
    if (caller->role < *needed) {
      ApiError error{ApiCode::kPermissionDenied, fullMethod + " needs the role " + std::string(roleName(*needed)) +
                                                     "; the token \"" + caller->tokenName + "\" has the role " +
                                                     std::string(roleName(caller->role))};
      logRefusal(context, service, method, error);
      return error;
    }
    spdlog::debug("{} from {} with the token \"{}\" ({})", fullMethod, context.peer(), caller->tokenName, roleName(caller->role));
    return who;
  }
  logRefusal(context, service, method, std::get<ApiError>(who));
  return who;
}

void TokenAuth::logRefusal(const grpc::ServerContext& context, std::string_view service, std::string_view method,
                           const ApiError& error) {
  // The message names what was missing and the token file, never the token: safe to log.
  std::lock_guard lock(logMutex_);
  const auto now = std::chrono::steady_clock::now();
  if (lastLog_ != std::chrono::steady_clock::time_point{} && now - lastLog_ < std::chrono::seconds(1)) {
    ++unlogged_;
    return;
  }
  if (unlogged_ == 0)
    spdlog::warn("refused {}/{} from {}: {}", service, method, context.peer(), error.message);
  else
    spdlog::warn("refused {}/{} from {}: {} ({} more refused since the last warning)", service, method, context.peer(),
                 error.message, unlogged_);
  lastLog_ = now;
  unlogged_ = 0;
}

}  // namespace brrdf::daemon
