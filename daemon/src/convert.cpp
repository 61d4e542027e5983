// convert.cpp — protobuf ↔ daemon structs; grpc::Status is produced here and nowhere else.
#include "brrdf/daemon/convert.hpp"

#include <google/protobuf/util/json_util.h>

namespace brrdf::daemon {

grpc::Status toStatus(const ApiError& error) {
  switch (error.code) {
    case ApiCode::kInvalidArgument: return {grpc::StatusCode::INVALID_ARGUMENT, error.message};
    case ApiCode::kNotFound: return {grpc::StatusCode::NOT_FOUND, error.message};
    case ApiCode::kFailedPrecondition: return {grpc::StatusCode::FAILED_PRECONDITION, error.message};
    case ApiCode::kAlreadyExists: return {grpc::StatusCode::ALREADY_EXISTS, error.message};
    case ApiCode::kUnavailable: return {grpc::StatusCode::UNAVAILABLE, error.message};
    case ApiCode::kResourceExhausted: return {grpc::StatusCode::RESOURCE_EXHAUSTED, error.message};
    case ApiCode::kUnauthenticated: return {grpc::StatusCode::UNAUTHENTICATED, error.message};
    case ApiCode::kPermissionDenied: return {grpc::StatusCode::PERMISSION_DENIED, error.message};
    case ApiCode::kInternal: break;
  }
  return {grpc::StatusCode::INTERNAL, error.message};
}

grpc::Status toStatus(const FieldError& error) {
  return {grpc::StatusCode::INVALID_ARGUMENT, error.field + ": " + error.message};
}

namespace {

BracketSpec fromProto(const brrdf::v1::Bracket& b) {
  BracketSpec s;
  s.kind = static_cast<BracketKind>(b.kind());
  s.exposuresUs.assign(b.exposures_us().begin(), b.exposures_us().end());
  s.snr = b.snr();
  s.floorFraction = b.floor_fraction();
  return s;
}

void toProto(const BracketSpec& s, brrdf::v1::Bracket& b) {
  b.set_kind(static_cast<brrdf::v1::Bracket::Kind>(s.kind));
  for (double t : s.exposuresUs) b.add_exposures_us(t);
  b.set_snr(s.snr);
  b.set_floor_fraction(s.floorFraction);
}

GridSpec fromProto(const brrdf::v1::PairGrid& g) {
  return {g.excitation_first_nm(), g.excitation_last_nm(), g.excitation_step_nm(),
          g.emission_first_nm(), g.emission_last_nm(), g.emission_step_nm()};
}

void toProto(const GridSpec& g, brrdf::v1::PairGrid& out) {
  out.set_excitation_first_nm(g.excitationFirstNm);
  out.set_excitation_last_nm(g.excitationLastNm);
  out.set_excitation_step_nm(g.excitationStepNm);
  out.set_emission_first_nm(g.emissionFirstNm);
  out.set_emission_last_nm(g.emissionLastNm);
  out.set_emission_step_nm(g.emissionStepNm);
}

}  // namespace

PlanSpec fromProto(const brrdf::v1::Plan& p) {
  PlanSpec s;
  s.strategy = static_cast<Strategy>(p.strategy());
  s.turntableDeg.assign(p.turntable_deg().begin(), p.turntable_deg().end());
  s.basisDeg.assign(p.basis_deg().begin(), p.basis_deg().end());
  s.pairsPerAngle = p.pairs_per_angle();
  if (p.has_bracket()) s.bracket = fromProto(p.bracket());
  for (const brrdf::v1::PlanStep& step : p.steps())
    s.steps.push_back({step.turntable_deg(), {step.pair().excitation_nm(), step.pair().emission_nm()},
                       step.has_bracket() ? fromProto(step.bracket()) : s.bracket});
  s.targetRestDb = p.target_rest_db();
  s.targetHighlightDb = p.target_highlight_db();
  if (p.has_grid()) s.grid = fromProto(p.grid());
  s.tableResolution = p.table_resolution();
  s.uncalibrated = p.uncalibrated();
  return s;
}

BuildRequest fromProto(const brrdf::v1::BuildPlanRequest& r) {
  BuildRequest b;
  b.strategy = static_cast<Strategy>(r.strategy());
  b.firstDeg = r.first_deg();
  b.lastDeg = r.last_deg();
  b.stepDeg = r.step_deg();
  b.basisDeg.assign(r.basis_deg().begin(), r.basis_deg().end());
  b.pairsPerAngle = r.pairs_per_angle();
  if (r.has_bracket()) b.bracket = fromProto(r.bracket());
  if (r.has_grid()) b.grid = fromProto(r.grid());
  b.tableResolution = r.table_resolution();
  b.uncalibrated = r.uncalibrated();
  return b;
}

void toProto(const PlanSpec& s, brrdf::v1::Plan& p) {
  p.set_strategy(static_cast<brrdf::v1::Plan::Strategy>(s.strategy));
  for (double d : s.turntableDeg) p.add_turntable_deg(d);
  for (double d : s.basisDeg) p.add_basis_deg(d);
  p.set_pairs_per_angle(s.pairsPerAngle);
  toProto(s.bracket, *p.mutable_bracket());
  for (const StepSpec& step : s.steps) {
    brrdf::v1::PlanStep* out = p.add_steps();
    out->set_turntable_deg(step.turntableDeg);
    out->mutable_pair()->set_excitation_nm(step.pair.excitationNm);
    out->mutable_pair()->set_emission_nm(step.pair.emissionNm);
    toProto(step.bracket, *out->mutable_bracket());
  }
  p.set_target_rest_db(s.targetRestDb);
  p.set_target_highlight_db(s.targetHighlightDb);
  toProto(s.grid, *p.mutable_grid());
  p.set_table_resolution(s.tableResolution);
  p.set_uncalibrated(s.uncalibrated);
}

void toProto(const PlanEstimate& e, brrdf::v1::PlanEstimate& out) {
  out.set_rig_time_s(e.rigTimeS);
  out.set_exposure_s(e.exposureS);
  out.set_frames(e.frames);
  out.set_bytes(e.bytes);
  out.set_steps(e.steps);
  out.set_adaptive(e.adaptive);
  for (const std::string& w : e.warnings) out.add_warnings(w);
}

void toProto(const ProgressEvent& p, brrdf::v1::Progress& out) {
  out.set_steps_done(p.stepsDone);
  out.set_steps_total(p.stepsTotal);
  out.set_rig_time_spent_s(p.rigTimeSpentS);
  out.set_eta_s(p.etaS);
}

void toProto(const NoticeEvent& n, brrdf::v1::Notice& out) {
  out.set_severity(static_cast<brrdf::v1::Notice::Severity>(n.severity));
  out.set_device(n.device);
  out.set_message(n.message);
  out.mutable_at()->set_seconds(n.rigTimeS);
}

void toProto(const SessionInfo& s, brrdf::v1::Session& out) {
  out.set_id(s.id);
  out.set_name(s.name);
  out.set_material(s.material);
  out.set_state(static_cast<brrdf::v1::SessionState>(s.state));
  out.set_state_reason(s.stateReason);
  toProto(s.plan, *out.mutable_plan());
  toProto(s.estimate, *out.mutable_estimate());
  toProto(s.progress, *out.mutable_progress());
  for (const NoticeEvent& n : s.notices) toProto(n, *out.add_notices());
  for (const std::string& d : s.decisions) out.add_decisions(d);
  out.set_file_path(s.file.string());
  out.mutable_created_at()->set_seconds(s.createdRigTimeS);
}

void toProto(const RigStatusInfo& s, brrdf::v1::RigStatus& out) {
  for (const DeviceStatusInfo& d : s.devices) {
    brrdf::v1::DeviceStatus* o = out.add_devices();
    o->set_name(d.name);
    o->set_identity(d.identity);
    o->set_uri(d.uri);
    o->set_connected(d.connected);
    o->set_error(d.error);
  }
  out.set_turntable_deg(s.turntableDeg);
  out.set_turntable_moving(s.turntableMoving);
  out.set_turntable_homed(s.turntableHomed);
  out.set_illumination_nm(s.illuminationNm);
  out.set_detection_nm(s.detectionNm);
  out.set_led_wheel_slot(s.ledWheelSlot);
  // The lease id is the holder's credential: others see who holds the lock, never the id.
  out.mutable_lock()->set_client_name(s.lock.clientName);
  out.mutable_lock()->set_expires_in_s(s.lock.expiresInS);
  out.set_running_session_id(s.runningSessionId);
  out.mutable_now()->set_seconds(s.rigTimeS);
}

std::string planToJson(const brrdf::v1::Plan& plan) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(plan, &json, options);
  return json;
}

std::optional<PlanSpec> planFromJson(const std::string& json, std::string& error) {
  brrdf::v1::Plan plan;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &plan);
  if (!status.ok()) {
    error = std::string(status.message());
    return std::nullopt;
  }
  return fromProto(plan);
}

}  // namespace brrdf::daemon
