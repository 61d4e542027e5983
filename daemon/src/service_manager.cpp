// service_manager.cpp — sd_notify and sd_journal_send (libsystemd) for brrdfd.
#include "brrdf/daemon/service_manager.hpp"

#include <sys/stat.h>
#include <syslog.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-journal.h>

#include <cctype>
#include <cstdlib>
#include <mutex>
#include <string>

#include <spdlog/sinks/base_sink.h>

namespace brrdf::daemon {

namespace {

bool notifySocketSet() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  return socket != nullptr && *socket != '\0';
}

/// One line of sd_notify's protocol per field; a status keeps to its first line.
void notify(std::string_view fields, std::string_view status) {
  if (!notifySocketSet()) return;
  std::string message(fields);
  if (!status.empty()) {
    const std::string_view first = status.substr(0, status.find('\n'));
    message += (message.empty() ? "STATUS=" : "\nSTATUS=") + std::string(first);
  }
  (void)sd_notify(0, message.c_str());  // a lost notification must not stop the daemon
}

int priorityOf(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug: return LOG_DEBUG;
    case spdlog::level::info: return LOG_INFO;
    case spdlog::level::warn: return LOG_WARNING;
    case spdlog::level::err: return LOG_ERR;
    case spdlog::level::critical: return LOG_CRIT;
    default: return LOG_INFO;
  }
}

class JournalSink final : public spdlog::sinks::base_sink<std::mutex> {
public:
  explicit JournalSink(std::string identifier) : identifier_(std::move(identifier)) {}

protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    const std::string_view text(msg.payload.data(), msg.payload.size());
    const std::string session = sessionIdIn(text);
    const int length = static_cast<int>(text.size());
    // The journal stamps each entry itself (UTC inside, shown in any zone by journalctl).
    if (session.empty())
      (void)sd_journal_send("MESSAGE=%.*s", length, text.data(), "PRIORITY=%d", priorityOf(msg.level),
                            "SYSLOG_IDENTIFIER=%s", identifier_.c_str(), nullptr);
    else
      (void)sd_journal_send("MESSAGE=%.*s", length, text.data(), "PRIORITY=%d", priorityOf(msg.level),
                            "SYSLOG_IDENTIFIER=%s", identifier_.c_str(), "BRRDF_SESSION=%s", session.c_str(), nullptr);
  }
  void flush_() override {}

private:
  std::string identifier_;
};

bool isDigits(std::string_view s) {
  for (char c : s)
    if (std::isdigit(static_cast<unsigned char>(c)) == 0) return false;
  return !s.empty();
}

}  // namespace

ServiceManager::ServiceManager() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_ = std::chrono::microseconds(usec);
}

void ServiceManager::ready(std::string_view status) const { notify("READY=1", status); }
void ServiceManager::status(std::string_view status) const { notify("", status); }
void ServiceManager::reloading() const { notify("RELOADING=1", "reloading the tokens"); }
void ServiceManager::stopping(std::string_view status) const { notify("STOPPING=1", status); }

void ServiceManager::keepAlive() {
  if (watchdog_.count() == 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - lastPing_ < watchdog_ / 2) return;
  lastPing_ = now;
  notify("WATCHDOG=1", "");
}

std::shared_ptr<spdlog::sinks::sink> makeJournalSink(std::string identifier) {
  return std::make_shared<JournalSink>(std::move(identifier));
}

bool stderrIsJournal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  return std::string(stream) == std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
}

std::string sessionIdIn(std::string_view line) {
  // Ids are "YYYYMMDD-HHMMSS-" + the millisecond (3 digits) + one hex digit (session_manager).
  constexpr std::string_view kWord = "session ";
  for (std::size_t at = line.find(kWord); at != std::string_view::npos; at = line.find(kWord, at + 1)) {
    const std::string_view id = line.substr(at + kWord.size(), 20);
    if (id.size() == 20 && isDigits(id.substr(0, 8)) && id[8] == '-' && isDigits(id.substr(9, 6)) && id[15] == '-' &&
        isDigits(id.substr(16, 3)) && std::isxdigit(static_cast<unsigned char>(id[19])) != 0)
      return std::string(id);
  }
  return {};
}

}  // namespace brrdf::daemon
