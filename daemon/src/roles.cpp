// roles.cpp — the one table of which role each brrdf.v1 RPC needs.
#include "brrdf/daemon/roles.hpp"

namespace brrdf::daemon {

std::string_view roleName(Role role) {
  switch (role) {
    case Role::kObserver: return "observer";
    case Role::kOperator: return "operator";
    case Role::kAdmin: return "admin";
  }
  return "?";
}

std::optional<Role> roleFromName(std::string_view name) {
  for (Role r : {Role::kObserver, Role::kOperator, Role::kAdmin})
    if (roleName(r) == name) return r;
  return std::nullopt;
}

const std::vector<std::pair<std::string_view, Role>>& roleTable() {
  // Reading is observing; anything that moves a device, takes the rig or costs rig time is
  // operating (plans included: they are how captures are made, and estimating one is work);
  // AcquireLock with break_lock set needs admin (checked in the handler).
  static const std::vector<std::pair<std::string_view, Role>> table{
      {"brrdf.v1.Rig/GetStatus", Role::kObserver},
      {"brrdf.v1.Rig/WatchStatus", Role::kObserver},
      {"brrdf.v1.Rig/AcquireLock", Role::kOperator},
      {"brrdf.v1.Rig/RenewLock", Role::kOperator},
      {"brrdf.v1.Rig/ReleaseLock", Role::kOperator},
      {"brrdf.v1.Rig/Home", Role::kOperator},
      {"brrdf.v1.Rig/Move", Role::kOperator},
      {"brrdf.v1.Rig/TuneFilters", Role::kOperator},
      {"brrdf.v1.Rig/SelectLed", Role::kOperator},
      {"brrdf.v1.Rig/SnapFrame", Role::kOperator},
      {"brrdf.v1.Plans/BuildPlan", Role::kOperator},
      {"brrdf.v1.Plans/ValidatePlan", Role::kOperator},
      {"brrdf.v1.Plans/EstimatePlan", Role::kOperator},
      {"brrdf.v1.Sessions/CreateSession", Role::kOperator},
      {"brrdf.v1.Sessions/StartSession", Role::kOperator},
      {"brrdf.v1.Sessions/PauseSession", Role::kOperator},
      {"brrdf.v1.Sessions/ResumeSession", Role::kOperator},
      {"brrdf.v1.Sessions/CancelSession", Role::kOperator},
      {"brrdf.v1.Sessions/GetSession", Role::kObserver},
      {"brrdf.v1.Sessions/ListSessions", Role::kObserver},
      {"brrdf.v1.Sessions/WatchSession", Role::kObserver},
      {"brrdf.v1.Data/GetTableSlice", Role::kObserver},
      {"brrdf.v1.Data/GetFrame", Role::kObserver},
      {"brrdf.v1.Data/DownloadSessionFile", Role::kObserver},
  };
  return table;
}

std::optional<Role> requiredRole(std::string_view fullMethod) {
  for (const auto& [method, role] : roleTable())
    if (method == fullMethod) return role;
  return std::nullopt;
}

std::string Caller::describe() const {
  const std::string who = tokenName.empty() ? "a client (" + std::string(roleName(role)) + ", no [auth])"
                                            : "\"" + tokenName + "\" (" + std::string(roleName(role)) + ")";
  return who + " from " + peer;
}

}  // namespace brrdf::daemon
