// convert.hpp — the daemon's edge: brrdf.v1 protobuf messages ↔ the daemon's own structs, and
// the one place an ApiError / FieldError becomes a grpc::Status.
#pragma once

#include <optional>
#include <string>

#include <grpcpp/support/status.h>

#include "brrdf/daemon/api_error.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/daemon/rig_host.hpp"
#include "brrdf/daemon/session_manager.hpp"
#include "brrdf/v1/plan.pb.h"
#include "brrdf/v1/rig.pb.h"
#include "brrdf/v1/session.pb.h"

namespace brrdf::daemon {

[[nodiscard]] grpc::Status toStatus(const ApiError& error);
[[nodiscard]] grpc::Status toStatus(const FieldError& error);

[[nodiscard]] PlanSpec fromProto(const brrdf::v1::Plan& plan);
[[nodiscard]] BuildRequest fromProto(const brrdf::v1::BuildPlanRequest& request);
void toProto(const PlanSpec& plan, brrdf::v1::Plan& out);
void toProto(const PlanEstimate& estimate, brrdf::v1::PlanEstimate& out);
void toProto(const SessionInfo& session, brrdf::v1::Session& out);
void toProto(const ProgressEvent& progress, brrdf::v1::Progress& out);
void toProto(const NoticeEvent& notice, brrdf::v1::Notice& out);
void toProto(const RigStatusInfo& status, brrdf::v1::RigStatus& out);

/// The plan as protobuf JSON (what the session file stores) and back.
[[nodiscard]] std::string planToJson(const brrdf::v1::Plan& plan);
[[nodiscard]] std::optional<PlanSpec> planFromJson(const std::string& json, std::string& error);

}  // namespace brrdf::daemon
