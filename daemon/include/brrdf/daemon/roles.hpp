// roles.hpp — what a token may do. Every brrdf.v1 RPC needs one role (the table in roles.cpp,
// and in docs/api.md "Roles"); a role includes the ones below it: observer < operator < admin.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace brrdf::daemon {

enum class Role : unsigned char {
  kObserver = 0,  ///< status, watch, sessions, data
  kOperator = 1,  ///< + manual control, plans, captures
  kAdmin = 2,     ///< + breaking another client's rig lock
};

[[nodiscard]] std::string_view roleName(Role role);
[[nodiscard]] std::optional<Role> roleFromName(std::string_view name);

/// The role a call of `fullMethod` ("brrdf.v1.Rig/Move") needs; nullopt for a method the table
/// does not know (refused: a new RPC must be given a role before anyone can call it).
[[nodiscard]] std::optional<Role> requiredRole(std::string_view fullMethod);
/// The whole table, in the order of the protos (for the docs and the tests).
[[nodiscard]] const std::vector<std::pair<std::string_view, Role>>& roleTable();

/// Who made an API call: the token's name and role ([auth]; with no [auth] every caller is an
/// admin named ""), and gRPC's peer address. An empty peer means "not an API call" (the daemon
/// itself): nothing is audited.
struct Caller {
  std::string tokenName;
  Role role = Role::kAdmin;
  std::string peer;

  /// "anna (operator) from ipv4:127.0.0.1:41234", or "a client (admin, no [auth]) from …".
  [[nodiscard]] std::string describe() const;
};

}  // namespace brrdf::daemon
