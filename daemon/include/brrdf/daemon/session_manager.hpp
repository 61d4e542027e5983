// session_manager.hpp — every session the daemon knows (one HDF5 file each in the storage
// folder), the state machine, the run thread, and the event log watchers read.
//
//   created → running ⇄ paused → done | failed | cancelled
//
// A state change is journalled in the file (/states) before it is announced. At start-up the
// storage folder is scanned: a session whose file says "running" was interrupted (a crash, a
// power cut) and is resumed at its next unmeasured step when capture.auto_resume is set.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "brrdf/daemon/api_error.hpp"
#include "brrdf/acquisition/engine.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/daemon/rig_host.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::daemon {

struct SessionInfo {
  std::string id, name, material;
  SessionState state = SessionState::kCreated;
  std::string stateReason;
  std::string planJson;
  PlanSpec plan;
  PlanEstimate estimate;
  ProgressEvent progress;
  std::deque<NoticeEvent> notices;  ///< the last 100
  std::vector<std::string> decisions;
  std::filesystem::path file;
  double createdRigTimeS = 0.0;
};

struct SessionEvent {
  enum class Kind { kSnapshot, kProgress, kNotice, kDecision };
  std::uint64_t sequence = 0;
  Kind kind = Kind::kSnapshot;
  std::shared_ptr<const SessionInfo> snapshot;  ///< kSnapshot only (shared: events are copied to every watcher)
  ProgressEvent progress;
  NoticeEvent notice;
  std::string decision;
};

/// Turns a session file's stored plan (protobuf JSON) back into a PlanSpec; supplied by the
/// API layer, which owns the protobuf conversions.
using PlanDecoder = std::function<std::optional<PlanSpec>(const std::string& planJson, std::string& error)>;

class SessionManager {
public:
  SessionManager(RigHost& rig, const DaemonConfig& config, PlanDecoder decoder);
  ~SessionManager();  ///< pauses a running session (its state stays "running" in the file only after a crash)

  /// Scans the storage folder; resumes sessions a crash interrupted (auto_resume).
  void loadExisting();

  /// `by`: who asked (an API call), recorded in the session file's /audit and the log once the
  /// request is accepted; the default (no peer) is the daemon itself and is not audited.
  ApiResult<SessionInfo> create(const std::string& name, const std::string& material, const PlanSpec& plan,
                                const std::string& planJson, const Caller& by = {});
  ApiResult<SessionInfo> start(const std::string& id, const Caller& by = {});
  ApiResult<SessionInfo> pause(const std::string& id, const std::string& reason = "", const Caller& by = {});
  ApiResult<SessionInfo> resume(const std::string& id, const Caller& by = {});
  ApiResult<SessionInfo> cancel(const std::string& id, const std::string& reason, const Caller& by = {});
  ApiResult<SessionInfo> get(const std::string& id);
  std::vector<SessionInfo> list(const std::vector<SessionState>& states);

  /// Events after `afterSequence`, waiting up to `timeoutS` for the first one. `ended` is set
  /// when the session is terminal and every event has been returned.
  ApiResult<std::vector<SessionEvent>> events(const std::string& id, std::uint64_t afterSequence, double timeoutS, bool& ended);
  /// The sequence number of the session's latest event (a watcher joining now starts after it).
  ApiResult<std::uint64_t> lastSequence(const std::string& id, bool& ended);

  /// The file of a session (for the Data service).
  ApiResult<std::filesystem::path> fileOf(const std::string& id);

  /// Stops the run thread at the next frame (daemon shutdown): the session stays "running" in
  /// its file and resumes at the next start, exactly as after a crash.
  void shutdown();

private:
  struct Entry;
  ApiResult<Entry*> find(const std::string& id);
  void transition(Entry& e, SessionState to, const std::string& reason);  // journal + event; entry locked by caller
  void openWriter(Entry& e);  // resumes the session's file if it is closed; entry locked by caller
  void audit(Entry& e, const Caller& by, const char* action, const std::string& detail);  // locked by caller
  void addNotice(Entry& e, const NoticeEvent& n);  // kept (the last kMaxNotices) and published; locked by caller
  void publish(Entry& e, SessionEvent event);
  void launch(Entry& e, bool resuming);
  void runThread(Entry* e, bool resuming);
  /// A finished CALIBRATION session's fit into <storage>/calibrations/<id>.h5; locked by caller.
  void keepCalibration(Entry& e, const RadiometricCalibration& calibration);
  SessionInfo snapshotOf(const Entry& e) const;

  RigHost& rig_;
  const DaemonConfig& config_;
  PlanDecoder decoder_;
  std::mutex mutex_;  // guards entries_ and every Entry's fields
  std::condition_variable changed_;
  std::map<std::string, std::unique_ptr<Entry>> entries_;
  std::thread runner_;
  Entry* running_ = nullptr;
  bool shuttingDown_ = false;
};

}  // namespace brrdf::daemon
