// session_manager.cpp — sessions, their state machine, the run thread, the event logs.
#include "brrdf/daemon/session_manager.hpp"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <random>

#include <unistd.h>

#include <spdlog/spdlog.h>

#include "brrdf/acquisition/calibration.hpp"
#include "brrdf_build_info.hpp"
#include "brrdf/daemon/calibrations.hpp"

namespace brrdf::daemon {
namespace {

constexpr std::size_t kMaxNotices = 100;
constexpr std::size_t kMaxLoggedEvents = 2000;

/// The rig time a FULL plan of the same angles, pairs and bracket would take: what an adaptive
/// plan is measured against (a FULL plan's own estimate, for a FULL plan).
double fullPlanOf(PlanSpec plan, const RigLimits& limits, const TimingModel& timing, int widthPx, int heightPx) {
  if (plan.strategy == Strategy::kCustom) return 0.0;  // no angle/pair set to compare with
  plan.strategy = Strategy::kFull;
  plan.basisDeg.clear();
  plan.pairsPerAngle = 0;
  plan.targetRestDb = plan.targetHighlightDb = 0.0;
  try {
    return estimatePlan(plan, limits, timing, widthPx, heightPx).rigTimeS;
  } catch (const std::exception&) {
    return 0.0;  // "not recorded": the report extrapolates instead
  }
}

/// UTC now as "%Y-%m-%dT%H:%M:%SZ".
std::string utcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char text[64];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return text;
}

/// This machine's name, for the session file's `host` ("" if the system will not say).
std::string hostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return {};
  return name;
}

/// "20261213-235931-977a": UTC time, then the millisecond and one random hex digit — ids sort
/// as the sessions were created (ListSessions is newest first), also within one second.
std::string newSessionId() {
  static std::mt19937 random{std::random_device{}()};
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  const std::time_t seconds = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char id[48];
  const std::size_t n = std::strftime(id, sizeof id, "%Y%m%d-%H%M%S-", &tm);
  std::snprintf(id + n, sizeof id - n, "%03d%x", static_cast<int>(ms % 1000), static_cast<unsigned>(random() & 0xf));
  return id;
}

double unixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

ApiError notFound(const std::string& id) { return {ApiCode::kNotFound, "no session with id \"" + id + "\""}; }

ApiError wrongState(const std::string& id, SessionState state, const std::string& wanted) {
  return {ApiCode::kFailedPrecondition, "session " + id + " is " + toString(state) + "; " + wanted};
}

}  // namespace

struct SessionManager::Entry {
  SessionInfo info;
  std::unique_ptr<store::SessionWriter> writer;
  RunControl control;
  std::string cancelReason;
  std::string pauseReason;  ///< what the operator said when pausing (appended to the engine's reason)
  std::deque<SessionEvent> log;
  std::uint64_t nextSequence = 1;
  std::shared_ptr<const RadiometricCalibration> calibration;  ///< what the table is calibrated with (none: uncalibrated)
};

SessionManager::SessionManager(RigHost& rig, const DaemonConfig& config, PlanDecoder decoder)
    : rig_(rig), config_(config), decoder_(std::move(decoder)) {
  std::filesystem::create_directories(config_.storageDir);
}

SessionManager::~SessionManager() { shutdown(); }

void SessionManager::shutdown() {
  {
    std::lock_guard lock(mutex_);
    shuttingDown_ = true;
    if (running_) running_->control.pause = true;
  }
  if (runner_.joinable()) runner_.join();
  std::lock_guard lock(mutex_);
  for (auto& [id, e] : entries_) e->writer.reset();
}

SessionInfo SessionManager::snapshotOf(const Entry& e) const { return e.info; }

void SessionManager::publish(Entry& e, SessionEvent event) {
  event.sequence = e.nextSequence++;
  e.log.push_back(std::move(event));
  while (e.log.size() > kMaxLoggedEvents) e.log.pop_front();
  changed_.notify_all();
}

void SessionManager::openWriter(Entry& e) {
  if (e.writer) return;
  e.writer = std::make_unique<store::SessionWriter>(store::SessionWriter::resume(e.info.file));
  if (const std::uint64_t dropped = e.writer->framesDroppedOnResume()) {
    // What the interruption cost, said once: those frames' step is measured again.
    const std::string what = "the interruption cost " + std::to_string(dropped) + " frame" + (dropped == 1 ? "" : "s") +
                             " of a step that had not completed; it is measured again";
    spdlog::info("session {}: {}", e.info.id, what);
    e.writer->appendNotice("INFO store: " + what);
    addNotice(e, {.severity = Severity::kInfo, .device = "store", .message = what, .rigTimeS = rig_.rigTimeS()});
  }
  const std::string& salvaged = e.writer->salvageNote();
  if (salvaged.empty()) return;
  // A crash left the file damaged and it was rebuilt: the operator must hear of it.
  spdlog::warn("session {}: {}", e.info.id, salvaged);
  e.writer->appendNotice("WARNING store: " + salvaged);
  e.info.progress.stepsDone = e.writer->summary().steps.size();
  addNotice(e, {.severity = Severity::kWarning, .device = "store", .message = salvaged, .rigTimeS = rig_.rigTimeS()});
}

void SessionManager::addNotice(Entry& e, const NoticeEvent& n) {
  e.info.notices.push_back(n);
  while (e.info.notices.size() > kMaxNotices) e.info.notices.pop_front();
  SessionEvent ev;
  ev.kind = SessionEvent::Kind::kNotice;
  ev.notice = n;
  publish(e, std::move(ev));
}

void SessionManager::audit(Entry& e, const Caller& by, const char* action, const std::string& detail) {
  if (by.peer.empty()) return;  // the daemon itself
  spdlog::info("audit: session {}: {} by {}{}{}", e.info.id, action, by.describe(), detail.empty() ? "" : ": ", detail);
  try {
    openWriter(e);
    e.writer->appendAudit({.unixTimeS = unixNow(), .rigTimeS = rig_.rigTimeS(), .tokenName = by.tokenName,
                           .role = std::string(roleName(by.role)), .peer = by.peer, .action = action, .detail = detail});
  } catch (const std::exception& ex) {
    // The call itself goes on: the log above has it, and a store fault shows in the session.
    spdlog::error("session {}: cannot write its /audit row: {}", e.info.id, ex.what());
  }
}

void SessionManager::transition(Entry& e, SessionState to, const std::string& reason) {
  const double rigTime = rig_.rigTimeS();
  openWriter(e);
  e.writer->appendState({.state = static_cast<std::int32_t>(to), .rigTimeS = rigTime, .unixTimeS = unixNow(), .reason = reason});
  spdlog::info("session {}: {} → {}{}{}", e.info.id, toString(e.info.state), toString(to), reason.empty() ? "" : ": ", reason);
  e.info.state = to;
  e.info.stateReason = reason;
  if (isTerminal(to)) e.writer.reset();
  SessionEvent ev;
  ev.kind = SessionEvent::Kind::kSnapshot;
  ev.snapshot = std::make_shared<const SessionInfo>(snapshotOf(e));
  publish(e, std::move(ev));
  // An ended session's watchers need only its end: keep the tail, so a daemon that runs many
  // sessions does not hold every one's whole event log.
  if (isTerminal(to))
    while (e.log.size() > 64) e.log.pop_front();
}

ApiResult<SessionManager::Entry*> SessionManager::find(const std::string& id) {
  auto it = entries_.find(id);
  if (it == entries_.end()) return notFound(id);
  return it->second.get();
}

void SessionManager::loadExisting() {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(config_.storageDir))
    if (entry.is_regular_file() && entry.path().extension() == ".h5") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  Entry* interrupted = nullptr;
  std::lock_guard lock(mutex_);
  for (const auto& file : files) {
    try {
      store::SessionReader reader = store::SessionReader::open(file);
      store::SessionSummary summary = reader.summary();
      auto e = std::make_unique<Entry>();
      SessionInfo& info = e->info;
      info.id = summary.metadata.sessionId;
      info.name = summary.metadata.name;
      info.material = summary.metadata.material;
      info.planJson = summary.metadata.planJson;
      info.file = file;
      info.decisions = reader.decisions();
      std::string calibrationError;
      if (!summary.metadata.calibrationFile.empty()) {
        try {
          e->calibration = calibrationFromBytes(summary.metadata.calibrationFile, summary.metadata.calibrationPath).calibration;
        } catch (const std::exception& ex) {
          calibrationError = ex.what();
        }
      }
      std::string error;
      std::optional<PlanSpec> plan = decoder_(info.planJson, error);
      if (!plan) {
        spdlog::error("{}: the stored plan cannot be read ({}); the session is listed as failed", file.string(), error);
        info.state = SessionState::kFailed;
        info.stateReason = "the stored plan cannot be read: " + error;
      } else {
        info.plan = *plan;
        if (!summary.states.empty()) {
          info.state = static_cast<SessionState>(summary.states.back().state);
          info.stateReason = summary.states.back().reason;
          info.createdRigTimeS = summary.states.front().rigTimeS;
        }
        if (!calibrationError.empty() && !isTerminal(info.state)) {
          // Measuring on without the calibration the session started with would mix two units.
          spdlog::error("{}: its copy of the calibration cannot be read ({}); the session is listed as failed", file.string(), calibrationError);
          info.state = SessionState::kFailed;
          info.stateReason = "the session's copy of its calibration cannot be read: " + calibrationError;
        }
        const PairSet pairs = pairSetOf(info.plan.grid);
        info.progress.stepsTotal = expandPlan(info.plan, pairs).size();
        info.progress.stepsDone = summary.steps.size();
        for (const store::StepRecord& s : summary.steps) info.progress.rigTimeSpentS += s.rigTimeEndS - s.rigTimeStartS;
      }
      spdlog::info("session {} ({}): {}, {} of {} steps done", info.id, file.filename().string(), toString(info.state),
                   info.progress.stepsDone, info.progress.stepsTotal);
      Entry* raw = e.get();
      entries_[info.id] = std::move(e);
      if (raw->info.state == SessionState::kRunning && !interrupted) interrupted = raw;
      else if (raw->info.state == SessionState::kRunning) {
        // Only one session runs at a time: any other interrupted one waits, paused, for a resume.
        transition(*raw, SessionState::kPaused, "interrupted by a daemon restart while another session was resumed");
      }
    } catch (const std::exception& ex) {
      spdlog::error("{}: not a readable session file: {}", file.string(), ex.what());
    }
  }
  if (interrupted) {
    if (!config_.autoResume) {
      transition(*interrupted, SessionState::kPaused, "interrupted (daemon restart); capture.auto_resume is off");
      return;
    }
    spdlog::info("session {} was running when the daemon stopped: resuming", interrupted->info.id);
    auto claimed = rig_.claimForSession(interrupted->info.id);
    if (auto* error = std::get_if<ApiError>(&claimed)) {
      transition(*interrupted, SessionState::kPaused, "could not resume after a restart: " + error->message);
      return;
    }
    try {
      // Journalled as running → running: the file shows every restart the session survived.
      transition(*interrupted, SessionState::kRunning, "resumed after a daemon restart");
    } catch (const std::exception& ex) {
      // Not even a salvage could open the file for writing: the daemon serves on (the other
      // sessions, the rig), and the session is listed as failed, its file left as it is.
      rig_.releaseFromSession();
      spdlog::error("session {}: cannot resume: {}", interrupted->info.id, ex.what());
      interrupted->writer.reset();
      interrupted->info.state = SessionState::kFailed;
      interrupted->info.stateReason = std::string("the session file cannot be resumed: ") + ex.what();
      return;
    }
    launch(*interrupted, true);
  }
}

ApiResult<SessionInfo> SessionManager::create(const std::string& name, const std::string& material, const PlanSpec& plan,
                                              const std::string& planJson, const Caller& by) {
  hal::Rig& rig = rig_.rigUnsafe();
  if (!rig.camera()) return ApiError{ApiCode::kUnavailable, "camera: not connected; a session needs its frame size"};
  hal::Result<hal::SensorInfo> sensor = rig.camera()->sensorInfo();
  if (!sensor.ok()) return ApiError{ApiCode::kUnavailable, sensor.error().what()};
  const RigLimits limits = rig_.limits();

  store::SessionMetadata meta;
  meta.sessionId = newSessionId();
  meta.name = name;
  meta.material = material;
  meta.softwareVersion = BRRDF_VERSION;
  meta.softwareCommit = BRRDF_COMMIT;
  meta.host = hostName();
  meta.createdUtc = utcNow();
  meta.planJson = planJson;
  meta.rigConfigToml = config_.rigConfigToml;
  meta.daemonConfigToml = config_.daemonConfigToml;
  const auto identify = [&](const char* role, auto* device) {
    store::DeviceRecord d;
    d.role = role;
    if (device) {
      hal::Result<hal::DeviceIdentity> id = device->identity();
      if (id.ok()) d.model = id->model, d.serial = id->serial, d.firmware = id->firmware, d.uri = id->uri;
    }
    meta.devices.push_back(d);
  };
  identify("turntable", rig.turntable());
  identify("illumination_filter", rig.illuminationFilter());
  identify("detection_filter", rig.detectionFilter());
  identify("led_wheel", rig.ledWheel());
  identify("camera", rig.camera());
  const PairSet pairs = pairSetOf(plan.grid);
  for (const WavelengthPair& p : pairs.pairs()) meta.excitationNm.push_back(p.excitationNm), meta.emissionNm.push_back(p.emissionNm);
  meta.anglesDeg = plan.turntableDeg;
  meta.tableResolution = static_cast<int>(plan.tableResolution != 0 ? plan.tableResolution : config_.tableResolution);
  meta.frameWidthPx = sensor->widthPx;
  meta.frameHeightPx = sensor->heightPx;

  // The calibration the table will be in sr⁻¹ with: the newest of the daemon's (a CALIBRATION
  // plan measures the target uncalibrated, by definition).
  std::optional<LoadedCalibration> calibration;
  std::vector<NoticeEvent> calibrationNotices;
  if (plan.strategy != Strategy::kCalibration && plan.uncalibrated) {
    calibrationNotices.push_back({Severity::kWarning, "",
                                  "uncalibrated: the plan says so — no calibration is applied; the table is in DN/s per unit of "
                                  "the geometric factor"});
  } else if (plan.strategy != Strategy::kCalibration) {
    try {
      calibration = newestCalibration(calibrationDir(config_.storageDir));
    } catch (const std::exception& ex) {
      return ApiError{ApiCode::kFailedPrecondition, std::string("calibration: ") + ex.what()};
    }
    if (calibration) {
      meta.calibrationPath = calibration->path.string();
      meta.calibrationSha256 = calibration->sha256;
      meta.calibrationFile = calibration->bytes;
      calibrationNotices.push_back({Severity::kInfo, "", "calibration " + calibration->path.string() + " (SHA-256 " + calibration->sha256 +
                                                             "), made " + calibration->record.createdUtc + " on " + calibration->record.targetName});
      for (const std::string& w : calibrationWarnings(calibration->record, config_.rigConfigToml, meta.devices, config_.calibrationMaxAgeDays, meta.createdUtc))
        calibrationNotices.push_back({Severity::kWarning, "", w});
    } else {
      return ApiError{ApiCode::kFailedPrecondition,
                      "plan.uncalibrated: no calibration in " + calibrationDir(config_.storageDir).string() +
                          " — run a CALIBRATION plan on the Spectralon first (brrdfctl capture --sample spectralon --plan "
                          "calibration …), or measure uncalibrated on purpose (brrdfctl … --uncalibrated; plan.uncalibrated)"};
    }
  }

  auto e = std::make_unique<Entry>();
  if (calibration) e->calibration = calibration->calibration;
  SessionInfo& info = e->info;
  info.id = meta.sessionId;
  info.name = name;
  info.material = material;
  info.planJson = planJson;
  info.plan = plan;
  info.plan.tableResolution = static_cast<unsigned>(meta.tableResolution);
  info.estimate = estimatePlan(info.plan, limits, config_.timing, sensor->widthPx, sensor->heightPx);
  meta.estimatedRigTimeS = info.estimate.rigTimeS;
  meta.fullPlanRigTimeS = fullPlanOf(info.plan, limits, config_.timing, sensor->widthPx, sensor->heightPx);
  info.file = config_.storageDir / (info.id + ".h5");
  info.progress.stepsTotal = expandPlan(info.plan, pairs).size();
  info.progress.etaS = info.estimate.rigTimeS;
  info.createdRigTimeS = rig_.rigTimeS();
  try {
    e->writer = std::make_unique<store::SessionWriter>(
        store::SessionWriter::create(info.file, meta, {.frameCompression = config_.frameCompression}));
    e->writer->appendState({.state = static_cast<std::int32_t>(SessionState::kCreated), .rigTimeS = info.createdRigTimeS,
                            .unixTimeS = unixNow(), .reason = ""});
  } catch (const store::StoreError& ex) {
    return ApiError{ApiCode::kUnavailable, std::string("store: ") + ex.what()};
  }
  spdlog::info("session {} created: \"{}\", {} steps, estimated {:.1f} h of rig time, {} → {}", info.id, name,
               info.progress.stepsTotal, info.estimate.rigTimeS / 3600, info.file.string(), info.estimate.bytes);
  std::lock_guard lock(mutex_);
  Entry* raw = e.get();
  entries_[info.id] = std::move(e);
  audit(*raw, by, "CreateSession", "\"" + name + "\", material \"" + material + "\", " + std::to_string(raw->info.progress.stepsTotal) + " steps");
  SessionEvent ev;
  ev.kind = SessionEvent::Kind::kSnapshot;
  ev.snapshot = std::make_shared<const SessionInfo>(raw->info);
  publish(*raw, ev);
  for (const NoticeEvent& n : calibrationNotices) addNotice(*raw, n);
  return raw->info;
}

void SessionManager::launch(Entry& e, bool resuming) {
  if (runner_.joinable()) runner_.join();  // the previous run has finished (running_ was cleared)
  running_ = &e;
  e.control.pause = false;
  e.control.cancel = false;
  if (e.info.state != SessionState::kRunning) transition(e, SessionState::kRunning, resuming ? "resumed" : "");
  runner_ = std::thread([this, entry = &e, resuming] { runThread(entry, resuming); });
}

void SessionManager::runThread(Entry* e, bool resuming) {
  (void)resuming;
  RunResult result;
  {
    hal::Rig* rig = nullptr;
    std::variant<hal::Rig*, ApiError> claimed = &rig_.rigUnsafe();  // claimed by the caller already
    rig = std::get<hal::Rig*>(claimed);
    EngineConfig engineConfig = config_;
    engineConfig.radiometric = e->calibration;
    RunEngine engine(*rig, engineConfig);
    EngineListener listener;
    listener.progress = [this, e](const ProgressEvent& p) {
      std::lock_guard lock(mutex_);
      e->info.progress = p;
      SessionEvent ev;
      ev.kind = SessionEvent::Kind::kProgress;
      ev.progress = p;
      publish(*e, ev);
    };
    listener.notice = [this, e](const NoticeEvent& n) {
      std::lock_guard lock(mutex_);
      addNotice(*e, n);
    };
    listener.decision = [this, e](const std::string& d) {
      std::lock_guard lock(mutex_);
      e->info.decisions.push_back(d);
      SessionEvent ev;
      ev.kind = SessionEvent::Kind::kDecision;
      ev.decision = d;
      publish(*e, ev);
    };
    try {
      {
        std::lock_guard lock(mutex_);
        openWriter(*e);
      }
      result = engine.run(*e->writer, e->info.plan, e->control, listener);
    } catch (const std::exception& ex) {
      result = {RunOutcome::kPaused, std::string("store: ") + ex.what()};
    }
  }
  std::lock_guard lock(mutex_);
  running_ = nullptr;
  rig_.releaseFromSession();
  if (shuttingDown_) {
    // Left "running" in the file on purpose: the next start resumes it, as after a crash.
    e->writer.reset();
    return;
  }
  try {
    switch (result.outcome) {
      case RunOutcome::kDone:
        if (result.calibration) keepCalibration(*e, *result.calibration);
        transition(*e, SessionState::kDone, result.reason);
        break;
      case RunOutcome::kPaused:
        transition(*e, SessionState::kPaused,
                   result.requested && !e->pauseReason.empty() ? result.reason + ": " + e->pauseReason : result.reason);
        e->pauseReason.clear();
        break;
      case RunOutcome::kFailed: transition(*e, SessionState::kFailed, result.reason); break;
      case RunOutcome::kCancelled: transition(*e, SessionState::kCancelled, e->cancelReason); break;
    }
  } catch (const std::exception& ex) {
    spdlog::error("session {}: cannot journal the end of its run: {}", e->info.id, ex.what());
    e->info.state = SessionState::kPaused;
    e->info.stateReason = std::string("store: ") + ex.what();
  }
}

void SessionManager::keepCalibration(Entry& e, const RadiometricCalibration& calibration) {
  store::CalibrationRecord record = acquisition::recordOf(calibration, config_.rig.calibrationTarget);
  record.createdUtc = utcNow();
  record.sessionId = e.info.id;
  record.softwareVersion = BRRDF_VERSION;
  record.rigConfigSha256 = sha256Hex(config_.rigConfigToml);
  if (e.writer) record.devices = e.writer->summary().metadata.devices;
  const std::filesystem::path dir = calibrationDir(config_.storageDir);
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / (e.info.id + ".h5");
  store::writeCalibrationFile(file, record);
  addNotice(e, {Severity::kInfo, "", "calibration written to " + file.string() + "; sessions created from now on use it"});
  spdlog::info("session {}: calibration written to {}", e.info.id, file.string());
}

ApiResult<SessionInfo> SessionManager::start(const std::string& id, const Caller& by) {
  std::lock_guard lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  if (e.info.state != SessionState::kCreated) return wrongState(id, e.info.state, "only a created session can be started (a paused one is resumed)");
  auto claimed = rig_.claimForSession(id);
  if (auto* err = std::get_if<ApiError>(&claimed)) return *err;
  audit(e, by, "StartSession", "");
  launch(e, false);
  return e.info;
}

ApiResult<SessionInfo> SessionManager::resume(const std::string& id, const Caller& by) {
  std::lock_guard lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  if (e.info.state != SessionState::kPaused) return wrongState(id, e.info.state, "only a paused session can be resumed");
  auto claimed = rig_.claimForSession(id);
  if (auto* err = std::get_if<ApiError>(&claimed)) return *err;
  audit(e, by, "ResumeSession", "");
  launch(e, true);
  return e.info;
}

ApiResult<SessionInfo> SessionManager::pause(const std::string& id, const std::string& reason, const Caller& by) {
  std::unique_lock lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  if (e.info.state != SessionState::kRunning) return wrongState(id, e.info.state, "only a running session can be paused");
  audit(e, by, "PauseSession", reason);
  e.pauseReason = reason;
  e.control.pause = true;
  // The engine stops before its next frame; wait a little so the answer usually says "paused".
  changed_.wait_for(lock, std::chrono::seconds(5), [&] { return e.info.state != SessionState::kRunning; });
  return e.info;
}

ApiResult<SessionInfo> SessionManager::cancel(const std::string& id, const std::string& reason, const Caller& by) {
  std::unique_lock lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  if (isTerminal(e.info.state)) return wrongState(id, e.info.state, "it has already ended");
  audit(e, by, "CancelSession", reason);
  if (e.info.state == SessionState::kRunning && running_ == &e) {
    e.cancelReason = reason;
    e.control.cancel = true;
    changed_.wait_for(lock, std::chrono::seconds(5), [&] { return e.info.state != SessionState::kRunning; });
    return e.info;
  }
  try {
    transition(e, SessionState::kCancelled, reason);
  } catch (const std::exception& ex) {
    return ApiError{ApiCode::kUnavailable, std::string("store: ") + ex.what()};
  }
  return e.info;
}

ApiResult<SessionInfo> SessionManager::get(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  return std::get<Entry*>(found)->info;
}

std::vector<SessionInfo> SessionManager::list(const std::vector<SessionState>& states) {
  std::lock_guard lock(mutex_);
  std::vector<SessionInfo> out;
  for (const auto& [id, e] : entries_) {
    if (!states.empty() && std::find(states.begin(), states.end(), e->info.state) == states.end()) continue;
    SessionInfo s = e->info;
    s.notices.clear();
    s.decisions.clear();
    out.push_back(std::move(s));
  }
  // Ids begin with the creation time: newest first.
  std::sort(out.begin(), out.end(), [](const SessionInfo& a, const SessionInfo& b) { return a.id > b.id; });
  return out;
}

ApiResult<std::vector<SessionEvent>> SessionManager::events(const std::string& id, std::uint64_t afterSequence,
                                                            double timeoutS, bool& ended) {
  std::unique_lock lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  const auto pending = [&] { return e.nextSequence - 1 > afterSequence; };
  if (!pending() && !isTerminal(e.info.state))
    changed_.wait_for(lock, std::chrono::duration<double>(timeoutS), [&] { return pending() || isTerminal(e.info.state) || shuttingDown_; });
  std::vector<SessionEvent> out;
  // Only the tail is new: search from the back (the log holds up to kMaxLoggedEvents).
  auto first = e.log.end();
  while (first != e.log.begin() && std::prev(first)->sequence > afterSequence) --first;
  out.assign(first, e.log.end());
  ended = isTerminal(e.info.state) && (out.empty() ? true : out.back().sequence == e.nextSequence - 1);
  return out;
}

ApiResult<std::uint64_t> SessionManager::lastSequence(const std::string& id, bool& ended) {
  std::lock_guard lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  Entry& e = *std::get<Entry*>(found);
  ended = isTerminal(e.info.state);
  return e.nextSequence - 1;
}

ApiResult<std::filesystem::path> SessionManager::fileOf(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto found = find(id);
  if (auto* err = std::get_if<ApiError>(&found)) return *err;
  return std::get<Entry*>(found)->info.file;
}

}  // namespace brrdf::daemon
