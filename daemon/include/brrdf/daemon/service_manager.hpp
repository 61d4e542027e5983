// service_manager.hpp — what brrdfd tells systemd (readiness, status, watchdog, stopping) and
// its log lines as journal entries with fields. Outside systemd every call is a no-op.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <string_view>

#include <spdlog/sinks/sink.h>

namespace brrdf::daemon {

/// sd_notify(3) for a Type=notify service. NOTIFY_SOCKET unset (not started by systemd, or
/// Type=simple): nothing is sent and every call returns at once.
class ServiceManager {
public:
  ServiceManager();

  /// READY=1 with a STATUS line: the addresses are bound and the storage folder is loaded.
  void ready(std::string_view status) const;
  void status(std::string_view status) const;
  /// RELOADING=1 (SIGHUP): systemd waits for the next ready().
  void reloading() const;
  /// STOPPING=1: systemd then waits for the exit instead of counting it as a crash.
  void stopping(std::string_view status) const;
  /// WATCHDOG=1 when half the watchdog interval has passed since the last ping (call often).
  void keepAlive();

  /// The service's WatchdogSec (0: no watchdog).
  [[nodiscard]] std::chrono::microseconds watchdogInterval() const { return watchdog_; }

private:
  std::chrono::microseconds watchdog_{0};
  std::chrono::steady_clock::time_point lastPing_{};
};

/// A sink writing each log line as a journal entry (sd_journal_send): MESSAGE, PRIORITY,
/// SYSLOG_IDENTIFIER, CODE_FILE/CODE_LINE, and BRRDF_SESSION=<id> when the line names a session
/// (so `journalctl BRRDF_SESSION=20261218-042530-5936` shows one session's story).
std::shared_ptr<spdlog::sinks::sink> makeJournalSink(std::string identifier);

/// True when stderr is connected to the journal (systemd's JOURNAL_STREAM names its device and
/// inode): then brrdfd logs through makeJournalSink instead of formatted text.
bool stderrIsJournal();

/// The session id a log line names ("session 20261218-042530-5936: …"), or empty.
std::string sessionIdIn(std::string_view line);

}  // namespace brrdf::daemon
