// services.cpp — the brrdf.v1 services. Every request is validated here (INVALID_ARGUMENT names
// the field); the work is RigHost's and SessionManager's; statuses come from convert.cpp.
#include "brrdf/daemon/services.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/resource_quota.h>
#include <grpcpp/server_builder.h>
#include <spdlog/spdlog.h>

#include "brrdf/daemon/auth.hpp"
#include "brrdf/daemon/client_limits.hpp"
#include "brrdf/daemon/convert.hpp"
#include "brrdf/daemon/parse_errors.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/store/session_file.hpp"
#include "brrdf/v1/data.grpc.pb.h"
#include "brrdf/v1/plan.grpc.pb.h"
#include "brrdf/v1/rig.grpc.pb.h"
#include "brrdf/v1/session.grpc.pb.h"

namespace brrdf::daemon {
namespace {

namespace v1 = brrdf::v1;
using grpc::ServerContext;
using grpc::Status;

constexpr std::size_t kChunkBytes = 1 << 20;  // under gRPC's 4 MiB default receive limit

Status invalid(const std::string& field, const std::string& why) {
  return toStatus(ApiError{ApiCode::kInvalidArgument, field + ": " + why});
}

bool printable(const std::string& s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return static_cast<unsigned char>(c) >= 0x20 && c != 0x7f; });
}

template <typename T, typename Out, typename Convert>
Status answer(const ApiResult<T>& result, Out* out, Convert&& convert) {
  if (const auto* error = std::get_if<ApiError>(&result)) return toStatus(*error);
  convert(std::get<T>(result), *out);
  return Status::OK;
}

Status checkSessionId(const std::string& id) {
  if (id.empty()) return invalid("id", "is empty");
  if (id.size() > 64 || !printable(id)) return invalid("id", "is not a session id");
  return Status::OK;
}

Status writeFrame(const hal::Frame& frame, grpc::ServerWriter<v1::FrameChunk>* writer) {
  const auto* bytes = reinterpret_cast<const char*>(frame.pixels.data());
  const std::size_t total = frame.pixels.size() * 2;
  for (std::size_t offset = 0; offset < total || offset == 0; offset += kChunkBytes) {
    v1::FrameChunk chunk;
    if (offset == 0) {
      chunk.set_width_px(static_cast<std::uint32_t>(frame.widthPx));
      chunk.set_height_px(static_cast<std::uint32_t>(frame.heightPx));
      chunk.set_exposure_us(frame.exposureUs);
    }
    chunk.set_offset_bytes(offset);
    chunk.set_total_bytes(total);
    chunk.set_data(bytes + offset, std::min(kChunkBytes, total - offset));
    if (!writer->Write(chunk)) return {grpc::StatusCode::CANCELLED, "the client went away"};
    if (total == 0) break;
  }
  return Status::OK;
}

}  // namespace

struct Daemon::Services {
  Services(RigHost& r, SessionManager& s, const DaemonConfig& c)
      : rig(r), sessions(s), config(c), auth(c.authTokens, c.authTokenFile), limits(c.limits) {}
  Services(const Services&) = delete;
  Services& operator=(const Services&) = delete;
  RigHost& rig;
  SessionManager& sessions;
  const DaemonConfig& config;
  TokenAuth auth;
  ClientLimits limits;

  /// RESOURCE_EXHAUSTED when this client asks for plans or sessions too fast ([limits]).
  Status planCall(const ServerContext* context) {
    if (std::optional<ApiError> refused = limits.planCall(context->peer())) return toStatus(*refused);
    return Status::OK;
  }

  /// The first line of every brrdf.v1 handler: refused (UNAUTHENTICATED) without one of the
  /// [auth] tokens, PERMISSION_DENIED when the token's role is below the method's (roles.cpp);
  /// without [auth] every caller is an admin. Health and reflection are not checked. `caller`
  /// (when given) is who called, for the audit.
  template <typename Grpc>
  Status authorize(const ServerContext* context, const char* method, Caller* caller = nullptr) {
    std::variant<Caller, ApiError> who = auth.check(*context, Grpc::service_full_name(), method);
    if (const auto* refused = std::get_if<ApiError>(&who)) return toStatus(*refused);
    if (caller) *caller = std::get<Caller>(std::move(who));
    return Status::OK;
  }
  /// A state-changing call on the rig, in the log with who made it (sessions also in their file).
  static void audit(const Caller& caller, const std::string& what) { spdlog::info("audit: {} by {}", what, caller.describe()); }

  // --- Rig ---------------------------------------------------------------------------------------
  class RigService final : public v1::Rig::Service {
  public:
    explicit RigService(Services& s) : s_(s) {}
    Status GetStatus(ServerContext* context, const v1::GetStatusRequest*, v1::RigStatus* out) override {
      if (Status s = s_.authorize<v1::Rig>(context, __func__); !s.ok()) return s;
      toProto(s_.rig.status(), *out);
      return Status::OK;
    }
    Status WatchStatus(ServerContext* context, const v1::WatchStatusRequest* request,
                       grpc::ServerWriter<v1::RigStatus>* writer) override {
      if (Status s = s_.authorize<v1::Rig>(context, __func__); !s.ok()) return s;
      auto slot = s_.limits.watch(context->peer());
      if (const auto* refused = std::get_if<ApiError>(&slot)) return toStatus(*refused);
      const double heartbeat = request->heartbeat_s() == 0 ? 5.0 : request->heartbeat_s();
      if (!std::isfinite(heartbeat) || heartbeat < 0.1 || heartbeat > 3600)
        return invalid("heartbeat_s", "= " + std::to_string(request->heartbeat_s()) + " must be 0 (default) or in [0.1, 3600]");
      RigStatusInfo status = s_.rig.status();
      while (!context->IsCancelled()) {
        v1::RigStatus message;
        toProto(status, message);
        if (!writer->Write(message)) break;
        // Wake at least every 0.25 s to notice a client that went away.
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(heartbeat);
        const std::uint64_t seen = status.version;
        while (!context->IsCancelled() && std::chrono::steady_clock::now() < until) {
          status = s_.rig.waitStatus(seen, 0.25);
          if (status.version > seen) break;
        }
      }
      return Status::OK;
    }
    Status AcquireLock(ServerContext* context, const v1::AcquireLockRequest* r, v1::AcquireLockResponse* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      if (r->client_name().empty() || r->client_name().size() > 64 || !printable(r->client_name()))
        return invalid("client_name", "must be 1…64 printable characters");
      if (Status s = checkLease(r->lease_s()); !s.ok()) return s;
      if (r->break_lock() && caller.role < Role::kAdmin)
        return toStatus(ApiError{ApiCode::kPermissionDenied, "brrdf.v1.Rig/AcquireLock with break_lock needs the role admin; the token \"" +
                                                                 caller.tokenName + "\" has the role " + std::string(roleName(caller.role))});
      std::string broken;
      std::optional<std::string> lease = s_.rig.lock().acquire(r->client_name(), r->lease_s(), r->break_lock() ? &broken : nullptr);
      if (!lease) {
        const LockInfo h = s_.rig.lock().holder();
        return toStatus(ApiError{ApiCode::kFailedPrecondition, "the rig lock is held by \"" + h.clientName + "\" for another " +
                                                                   std::to_string(h.expiresInS) + " s unless renewed"});
      }
      if (!broken.empty())
        spdlog::warn("audit: the rig lock of \"{}\" broken by {}", broken, caller.describe());
      audit(caller, "rig lock acquired as \"" + r->client_name() + "\" for " + std::to_string(r->lease_s()) + " s");
      out->set_lease_id(*lease);
      out->set_lease_s(r->lease_s());
      return Status::OK;
    }
    Status RenewLock(ServerContext* context, const v1::RenewLockRequest* r, v1::RenewLockResponse* out) override {
      if (Status s = s_.authorize<v1::Rig>(context, __func__); !s.ok()) return s;
      if (r->lease_id().empty()) return invalid("lease_id", "is empty");
      if (Status s = checkLease(r->lease_s()); !s.ok()) return s;
      if (!s_.rig.lock().renew(r->lease_id(), r->lease_s())) return notHolder(r->lease_id());
      out->set_lease_s(r->lease_s());
      return Status::OK;
    }
    Status ReleaseLock(ServerContext* context, const v1::ReleaseLockRequest* r, v1::ReleaseLockResponse*) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      if (r->lease_id().empty()) return invalid("lease_id", "is empty");
      if (!s_.rig.lock().release(r->lease_id())) return notHolder(r->lease_id());
      audit(caller, "rig lock released");
      return Status::OK;
    }
    Status Home(ServerContext* context, const v1::HomeRequest* r, v1::RigStatus* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      audit(caller, "Home");
      return answer(s_.rig.home(r->lease_id()), out, [](const RigStatusInfo& s, v1::RigStatus& o) { toProto(s, o); });
    }
    Status Move(ServerContext* context, const v1::MoveRequest* r, v1::RigStatus* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      audit(caller, "Move to " + std::to_string(r->turntable_deg()) + "°");
      return answer(s_.rig.move(r->lease_id(), r->turntable_deg()), out, [](const RigStatusInfo& s, v1::RigStatus& o) { toProto(s, o); });
    }
    Status TuneFilters(ServerContext* context, const v1::TuneFiltersRequest* r, v1::RigStatus* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      if (r->illumination_nm() == 0 && r->detection_nm() == 0)
        return invalid("illumination_nm", "and detection_nm are both 0: nothing to tune");
      audit(caller, "TuneFilters " + std::to_string(r->illumination_nm()) + " / " + std::to_string(r->detection_nm()) + " nm");
      return answer(s_.rig.tune(r->lease_id(), r->illumination_nm(), r->detection_nm()), out,
                    [](const RigStatusInfo& s, v1::RigStatus& o) { toProto(s, o); });
    }
    Status SelectLed(ServerContext* context, const v1::SelectLedRequest* r, v1::RigStatus* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      audit(caller, "SelectLed slot " + std::to_string(r->slot()));
      return answer(s_.rig.selectLed(r->lease_id(), r->slot()), out, [](const RigStatusInfo& s, v1::RigStatus& o) { toProto(s, o); });
    }
    Status SnapFrame(ServerContext* context, const v1::SnapFrameRequest* r, grpc::ServerWriter<v1::FrameChunk>* writer) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Rig>(context, __func__, &caller); !s.ok()) return s;
      audit(caller, "SnapFrame");
      ApiResult<hal::Frame> frame = s_.rig.snap(r->lease_id(), r->exposure_us(), r->dark());
      if (const auto* error = std::get_if<ApiError>(&frame)) return toStatus(*error);
      return writeFrame(std::get<hal::Frame>(frame), writer);
    }

  private:
    static Status checkLease(double leaseS) {
      if (!std::isfinite(leaseS) || leaseS < 1 || leaseS > 600)
        return invalid("lease_s", "= " + std::to_string(leaseS) + " must lie in [1, 600]");
      return Status::OK;
    }
    Status notHolder(const std::string& leaseId) {
      const LockInfo h = s_.rig.lock().holder();
      return toStatus(ApiError{ApiCode::kFailedPrecondition,
                               h.leaseId.empty() ? "lease_id \"" + leaseId + "\" is not the rig lock (expired or released)"
                                                 : "the rig lock is held by \"" + h.clientName + "\", not by lease_id \"" + leaseId + "\""});
    }
    Services& s_;
  };

  // --- Plans -------------------------------------------------------------------------------------
  class PlanService final : public v1::Plans::Service {
  public:
    explicit PlanService(Services& s) : s_(s) {}
    Status BuildPlan(ServerContext* context, const v1::BuildPlanRequest* r, v1::Plan* out) override {
      if (Status s = s_.authorize<v1::Plans>(context, __func__); !s.ok()) return s;
      if (Status s = s_.planCall(context); !s.ok()) return s;
      PlanResult plan = buildPlan(fromProto(*r), s_.rig.limits());
      if (const auto* error = std::get_if<FieldError>(&plan)) return toStatus(*error);
      toProto(std::get<PlanSpec>(plan), *out);
      return Status::OK;
    }
    Status ValidatePlan(ServerContext* context, const v1::Plan* r, v1::PlanEstimate* out) override {
      if (Status s = s_.authorize<v1::Plans>(context, __func__); !s.ok()) return s;
      if (Status s = s_.planCall(context); !s.ok()) return s;
      return estimate(*r, out);
    }
    Status EstimatePlan(ServerContext* context, const v1::Plan* r, v1::PlanEstimate* out) override {
      if (Status s = s_.authorize<v1::Plans>(context, __func__); !s.ok()) return s;
      if (Status s = s_.planCall(context); !s.ok()) return s;
      return estimate(*r, out);
    }

  private:
    Status estimate(const v1::Plan& r, v1::PlanEstimate* out) {
      const PlanSpec plan = fromProto(r);
      const RigLimits limits = s_.rig.limits();
      if (std::optional<FieldError> error = validatePlan(plan, limits)) return toStatus(*error);
      int w = 0, h = 0;
      std::string why = "camera: not connected";
      if (hal::Camera* camera = s_.rig.rigUnsafe().camera()) {
        hal::Result<hal::SensorInfo> info = camera->sensorInfo();
        if (info.ok()) w = info->widthPx, h = info->heightPx;
        else why = info.error().what();
      }
      // The frames' size sets the file's bytes: without the camera there is no estimate to give,
      // as CreateSession gives no session (brrdfd opens the rig at its start).
      if (w <= 0 || h <= 0)
        return toStatus(ApiError{ApiCode::kUnavailable, why + "; an estimate needs the camera's frame size (brrdfd opens the rig "
                                                              "when it starts: bring the rig up, then restart brrdfd)"});
      try {
        toProto(estimatePlan(plan, limits, s_.config.timing, w, h), *out);
      } catch (const InvalidInput& e) {
        return toStatus(ApiError{ApiCode::kInvalidArgument, e.what()});
      }
      return Status::OK;
    }
    Services& s_;
  };

  // --- Sessions ----------------------------------------------------------------------------------
  class SessionService final : public v1::Sessions::Service {
  public:
    explicit SessionService(Services& s) : s_(s) {}
    Status CreateSession(ServerContext* context, const v1::CreateSessionRequest* r, v1::Session* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Sessions>(context, __func__, &caller); !s.ok()) return s;
      if (Status s = s_.planCall(context); !s.ok()) return s;
      if (r->name().empty() || r->name().size() > 128 || !printable(r->name())) return invalid("name", "must be 1…128 printable characters");
      if (r->material().size() > 128 || !printable(r->material())) return invalid("material", "must be 0…128 printable characters");
      if (!r->has_plan()) return invalid("plan", "is missing");
      PlanSpec plan = fromProto(r->plan());
      if (std::optional<FieldError> error = validatePlan(plan, s_.rig.limits())) return toStatus(*error);
      if (plan.tableResolution == 0) plan.tableResolution = s_.config.tableResolution;
      v1::Plan stored;
      toProto(plan, stored);
      return answer(s_.sessions.create(r->name(), r->material(), plan, planToJson(stored), caller), out,
                    [](const SessionInfo& s, v1::Session& o) { toProto(s, o); });
    }
    Status StartSession(ServerContext* context, const v1::SessionRequest* r, v1::Session* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Sessions>(context, __func__, &caller); !s.ok()) return s;
      return call(r->id(), out, [&] { return s_.sessions.start(r->id(), caller); });
    }
    Status PauseSession(ServerContext* context, const v1::SessionRequest* r, v1::Session* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Sessions>(context, __func__, &caller); !s.ok()) return s;
      if (r->reason().size() > 512) return invalid("reason", "must be at most 512 characters (it is recorded in the file)");
      return call(r->id(), out, [&] { return s_.sessions.pause(r->id(), r->reason(), caller); });
    }
    Status ResumeSession(ServerContext* context, const v1::SessionRequest* r, v1::Session* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Sessions>(context, __func__, &caller); !s.ok()) return s;
      return call(r->id(), out, [&] { return s_.sessions.resume(r->id(), caller); });
    }
    Status CancelSession(ServerContext* context, const v1::CancelSessionRequest* r, v1::Session* out) override {
      Caller caller;
      if (Status s = s_.authorize<v1::Sessions>(context, __func__, &caller); !s.ok()) return s;
      if (r->reason().empty() || r->reason().size() > 512) return invalid("reason", "must be 1…512 characters (it is recorded in the file)");
      return call(r->id(), out, [&] { return s_.sessions.cancel(r->id(), r->reason(), caller); });
    }
    Status GetSession(ServerContext* context, const v1::SessionRequest* r, v1::Session* out) override {
      if (Status s = s_.authorize<v1::Sessions>(context, __func__); !s.ok()) return s;
      return call(r->id(), out, [&] { return s_.sessions.get(r->id()); });
    }
    Status ListSessions(ServerContext* context, const v1::ListSessionsRequest* r, v1::ListSessionsResponse* out) override {
      if (Status s = s_.authorize<v1::Sessions>(context, __func__); !s.ok()) return s;
      std::vector<SessionState> states;
      for (int i = 0; i < r->states_size(); ++i) {
        const int s = r->states(i);
        if (s < 1 || s > 6) return invalid("states[" + std::to_string(i) + "]", "= " + std::to_string(s) + " is not a session state");
        states.push_back(static_cast<SessionState>(s));
      }
      for (const SessionInfo& s : s_.sessions.list(states)) toProto(s, *out->add_sessions());
      return Status::OK;
    }
    Status WatchSession(ServerContext* context, const v1::SessionRequest* r, grpc::ServerWriter<v1::SessionEvent>* writer) override {
      if (Status s = s_.authorize<v1::Sessions>(context, __func__); !s.ok()) return s;
      if (Status s = checkSessionId(r->id()); !s.ok()) return s;
      auto slot = s_.limits.watch(context->peer());
      if (const auto* refused = std::get_if<ApiError>(&slot)) return toStatus(*refused);
      // The sequence before the snapshot, not after: an event between the two (a pause) is then
      // sent again after a snapshot that already shows it, rather than lost — a watcher that
      // missed its session's pause would wait for events that never come.
      std::uint64_t after = 0;
      bool endedBefore = false;
      {
        auto last = s_.sessions.lastSequence(r->id(), endedBefore);
        if (const auto* error = std::get_if<ApiError>(&last)) return toStatus(*error);
        after = std::get<std::uint64_t>(last);
      }
      ApiResult<SessionInfo> first = s_.sessions.get(r->id());
      if (const auto* error = std::get_if<ApiError>(&first)) return toStatus(*error);
      v1::SessionEvent snapshot;
      toProto(std::get<SessionInfo>(first), *snapshot.mutable_snapshot());
      if (!writer->Write(snapshot)) return Status::OK;
      if (endedBefore) return Status::OK;
      while (!context->IsCancelled()) {
        bool ended = false;
        auto batch = s_.sessions.events(r->id(), after, 0.25, ended);
        if (const auto* error = std::get_if<ApiError>(&batch)) return toStatus(*error);
        for (const SessionEvent& ev : std::get<std::vector<SessionEvent>>(batch)) {
          after = ev.sequence;
          v1::SessionEvent message;
          switch (ev.kind) {
            case SessionEvent::Kind::kSnapshot: toProto(*ev.snapshot, *message.mutable_snapshot()); break;
            case SessionEvent::Kind::kProgress: toProto(ev.progress, *message.mutable_progress()); break;
            case SessionEvent::Kind::kNotice: toProto(ev.notice, *message.mutable_notice()); break;
            case SessionEvent::Kind::kDecision: message.set_decision(ev.decision); break;
          }
          if (!writer->Write(message)) return Status::OK;
        }
        if (ended) break;
      }
      return Status::OK;
    }

  private:
    template <typename F>
    Status call(const std::string& id, v1::Session* out, F&& f) {
      if (Status s = checkSessionId(id); !s.ok()) return s;
      return answer(f(), out, [](const SessionInfo& s, v1::Session& o) { toProto(s, o); });
    }
    Services& s_;
  };

  // --- Data --------------------------------------------------------------------------------------
  class DataService final : public v1::Data::Service {
  public:
    explicit DataService(Services& s) : s_(s) {}
    Status GetTableSlice(ServerContext* context, const v1::TableSliceRequest* r, v1::TableSlice* out) override {
      if (Status s = s_.authorize<v1::Data>(context, __func__); !s.ok()) return s;
      if (Status s = checkSessionId(r->session_id()); !s.ok()) return s;
      ApiResult<SessionInfo> session = s_.sessions.get(r->session_id());
      if (const auto* error = std::get_if<ApiError>(&session)) return toStatus(*error);
      const SessionInfo& info = std::get<SessionInfo>(session);
      const PairSet pairs = pairSetOf(info.plan.grid);
      if (!std::isfinite(r->pair().excitation_nm()) || !std::isfinite(r->pair().emission_nm()))
        return invalid("pair", "(" + std::to_string(r->pair().excitation_nm()) + ", " + std::to_string(r->pair().emission_nm()) +
                                   ") nm: both wavelengths must be finite");
      const std::optional<std::size_t> pair = pairs.indexOf(r->pair().excitation_nm(), r->pair().emission_nm());
      if (!pair) return invalid("pair", "(" + std::to_string(r->pair().excitation_nm()) + ", " + std::to_string(r->pair().emission_nm()) +
                                            ") nm is not a pair of the session's grid");
      if (r->fixed_axis() > 2) return invalid("fixed_axis", "= " + std::to_string(r->fixed_axis()) + " must be 0 (θh), 1 (θd) or 2 (φd)");
      const unsigned n = info.plan.tableResolution != 0 ? info.plan.tableResolution : s_.config.tableResolution;
      if (r->fixed_index() >= n) return invalid("fixed_index", "= " + std::to_string(r->fixed_index()) + " must be < " + std::to_string(n));
      try {
        store::TableSlab slab = store::SessionReader::open(info.file).tableSlab(*pair);
        out->set_rows(n);
        out->set_cols(n);
        for (unsigned a = 0; a < n; ++a)
          for (unsigned b = 0; b < n; ++b) {
            unsigned idx[3];
            const unsigned f = r->fixed_axis();
            idx[f] = r->fixed_index();
            idx[f == 0 ? 1 : 0] = a;
            idx[f == 2 ? 1 : 2] = b;
            const std::size_t bin = (static_cast<std::size_t>(idx[0]) * n + idx[1]) * n + idx[2];
            out->add_mean_sr_inv(slab.mean.at(bin));
            out->add_count(slab.count.at(bin));
            out->add_state(slab.state.at(bin));
          }
      } catch (const std::exception& e) {
        return toStatus(ApiError{ApiCode::kUnavailable, std::string("store: ") + e.what()});
      }
      return Status::OK;
    }
    Status GetFrame(ServerContext* context, const v1::FrameRequest* r, grpc::ServerWriter<v1::FrameChunk>* writer) override {
      if (Status s = s_.authorize<v1::Data>(context, __func__); !s.ok()) return s;
      if (Status s = checkSessionId(r->session_id()); !s.ok()) return s;
      ApiResult<std::filesystem::path> file = s_.sessions.fileOf(r->session_id());
      if (const auto* error = std::get_if<ApiError>(&file)) return toStatus(*error);
      hal::Frame frame;
      try {
        store::SessionReader reader = store::SessionReader::open(std::get<std::filesystem::path>(file));
        const store::SessionSummary summary = reader.summary();
        if (r->frame_index() >= summary.frameCount)
          return invalid("frame_index", "= " + std::to_string(r->frame_index()) + " but the session has " + std::to_string(summary.frameCount) + " frames");
        const std::vector<store::FrameRecord> records = reader.frameRecords();
        frame.pixels = reader.framePixels(r->frame_index());
        frame.widthPx = summary.metadata.frameWidthPx;
        frame.heightPx = summary.metadata.frameHeightPx;
        frame.exposureUs = records.at(r->frame_index()).exposureUs;
      } catch (const std::exception& e) {
        return toStatus(ApiError{ApiCode::kUnavailable, std::string("store: ") + e.what()});
      }
      return writeFrame(frame, writer);
    }
    Status DownloadSessionFile(ServerContext* context, const v1::DownloadRequest* r, grpc::ServerWriter<v1::FileChunk>* writer) override {
      if (Status s = s_.authorize<v1::Data>(context, __func__); !s.ok()) return s;
      if (Status s = checkSessionId(r->session_id()); !s.ok()) return s;
      ApiResult<std::filesystem::path> file = s_.sessions.fileOf(r->session_id());
      if (const auto* error = std::get_if<ApiError>(&file)) return toStatus(*error);
      const std::filesystem::path path = std::get<std::filesystem::path>(file);
      std::ifstream in(path, std::ios::binary);
      if (!in) return toStatus(ApiError{ApiCode::kUnavailable, path.string() + ": cannot be read"});
      const std::uint64_t total = std::filesystem::file_size(path);
      if (r->offset_bytes() > total)
        return invalid("offset_bytes", "= " + std::to_string(r->offset_bytes()) + " is beyond the file's " + std::to_string(total) + " bytes");
      // The digest covers the whole file, so a resumed download is checked end to end.
      std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> sha(EVP_MD_CTX_new(), EVP_MD_CTX_free);
      EVP_DigestInit_ex(sha.get(), EVP_sha256(), nullptr);
      std::vector<char> buffer(kChunkBytes);
      std::uint64_t offset = 0;
      while (offset < total || total == 0) {
        if (context->IsCancelled()) return {grpc::StatusCode::CANCELLED, "the client went away"};
        const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(kChunkBytes, total - offset));
        in.read(buffer.data(), static_cast<std::streamsize>(n));
        if (static_cast<std::size_t>(in.gcount()) != n) return toStatus(ApiError{ApiCode::kUnavailable, path.string() + ": short read"});
        EVP_DigestUpdate(sha.get(), buffer.data(), n);
        const bool last = offset + n >= total;
        if (offset + n > r->offset_bytes() || last) {
          v1::FileChunk chunk;
          const std::uint64_t skip = offset < r->offset_bytes() ? r->offset_bytes() - offset : 0;
          chunk.set_offset_bytes(offset + skip);
          chunk.set_data(buffer.data() + skip, n - skip);
          chunk.set_total_bytes(total);
          if (last) {
            unsigned char digest[EVP_MAX_MD_SIZE];
            unsigned length = 0;
            EVP_DigestFinal_ex(sha.get(), digest, &length);
            chunk.set_sha256(digest, length);
          }
          if (!writer->Write(chunk)) return {grpc::StatusCode::CANCELLED, "the client went away"};
        }
        offset += n;
        if (total == 0) break;
      }
      return Status::OK;
    }

  private:
    Services& s_;
  };

  RigService rigService{*this};
  PlanService planService{*this};
  SessionService sessionService{*this};
  DataService dataService{*this};
};

Daemon::Daemon(const DaemonConfig& config) : config_(config) {
  std::filesystem::create_directories(config_.storageDir);
  rig_ = std::make_unique<RigHost>(config_);
  sessions_ = std::make_unique<SessionManager>(*rig_, config_, planFromJson);
  services_ = std::make_unique<Services>(*rig_, *sessions_, config_);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int tcpPort = 0;
  if (!config_.listenTcp.empty()) {
    // TLS on the TCP port only: the unix socket is local and guarded by its file's permissions.
    std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
    if (config_.tls()) {
      grpc::SslServerCredentialsOptions tls;  // no client certificate is asked for: clients send a token
      tls.pem_key_cert_pairs.push_back({config_.tlsKeyPem, config_.tlsCertPem});
      credentials = grpc::SslServerCredentials(tls);
    }
    builder.AddListeningPort(config_.listenTcp, credentials, &tcpPort);
  }
  if (!config_.listenUnix.empty() && config_.listenUnix != "none") {
    std::filesystem::remove(config_.listenUnix);  // a socket left by a killed daemon
    builder.AddListeningPort("unix:" + config_.listenUnix, grpc::InsecureServerCredentials());
  }
  // [limits]: the transport's part (docs/api.md "Limits"). A request above the message size is
  // refused from its length prefix (RESOURCE_EXHAUSTED) before it is read into memory.
  const ServerLimits& limits = config_.limits;
  builder.SetMaxReceiveMessageSize(static_cast<int>(limits.maxMessageMb * 1024 * 1024));
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, static_cast<int>(limits.streamsPerConnection));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, static_cast<int>(limits.keepaliveS * 1000));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, static_cast<int>(limits.keepaliveTimeoutS * 1000));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);  // clients may ping every 10 s
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, static_cast<int>(limits.idleTimeoutS * 1000));
  grpc::ResourceQuota quota("brrdfd");
  quota.SetMaxThreads(static_cast<int>(limits.maxThreads));
  builder.SetResourceQuota(quota);
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
  interceptors.push_back(makeParseErrorInterceptorFactory());
  builder.experimental().SetInterceptorCreators(std::move(interceptors));
  builder.RegisterService(&services_->rigService);
  builder.RegisterService(&services_->planService);
  builder.RegisterService(&services_->sessionService);
  builder.RegisterService(&services_->dataService);
  server_ = builder.BuildAndStart();
  if (!server_) throw std::runtime_error("cannot listen on " + config_.listenTcp + " / unix:" + config_.listenUnix + " (in use?)");
  if (!config_.listenTcp.empty()) {
    if (tcpPort == 0) throw std::runtime_error("cannot listen on " + config_.listenTcp);
    const std::string host = config_.listenTcp.substr(0, config_.listenTcp.rfind(':'));
    addresses_.push_back(host + ":" + std::to_string(tcpPort));
  }
  if (!config_.listenUnix.empty() && config_.listenUnix != "none") addresses_.push_back("unix:" + config_.listenUnix);
  spdlog::info("auth: {}; TLS: {}",
               config_.auth() ? std::to_string(config_.authTokens.size()) + " token(s) from " + config_.authTokenFile.string()
                              : std::string("off (no [auth])"),
               config_.tls() ? "on for tcp (" + config_.tlsCertPath.string() + ")" : std::string("off"));
  if (!config_.listenTcp.empty() && !config_.tls()) {
    const std::string host = config_.listenTcp.substr(0, config_.listenTcp.rfind(':'));
    if (host != "127.0.0.1" && host != "localhost" && host != "[::1]")
      spdlog::warn("listening on {} without TLS: tokens and data cross the network in the clear ([listen] tls_cert / tls_key)",
                   config_.listenTcp);
  }
  server_->GetHealthCheckService()->SetServingStatus(true);
  sessions_->loadExisting();
}

Daemon::~Daemon() { shutdown(); }

void Daemon::wait() {
  if (server_) server_->Wait();
}

void Daemon::reloadTokens(const std::vector<AuthToken>& tokens, const std::filesystem::path& tokenFile) {
  if (tokens.empty() != !config_.auth())
    throw ConfigError(std::string("[auth] was ") + (config_.auth() ? "on" : "off") + " at start and would be " +
                      (tokens.empty() ? "off" : "on") + ": turning auth on or off needs a restart (the tokens stay as they were)");
  services_->auth.replace(tokens, tokenFile);
  std::size_t byRole[3] = {0, 0, 0};
  for (const AuthToken& t : tokens) ++byRole[static_cast<int>(t.role)];
  spdlog::info("tokens reloaded from {}: {} ({} observer, {} operator, {} admin)", tokenFile.string(), tokens.size(), byRole[0],
               byRole[1], byRole[2]);
}

void Daemon::shutdown() {
  if (sessions_) sessions_->shutdown();
  if (server_) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  }
}

}  // namespace brrdf::daemon
