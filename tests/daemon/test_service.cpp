// test_service.cpp — brrdfd as a systemd service: sd_notify's readiness, status, watchdog and
// stopping messages on a NOTIFY_SOCKET the test binds (as systemd does), the journal's session
// field, UTC log stamps, and the storage path outside any build tree ("~/…").
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include "brrdf/daemon/service_manager.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

/// A datagram socket bound where NOTIFY_SOCKET points, as systemd holds one for a service.
struct NotifySocket {
  explicit NotifySocket(const std::filesystem::path& dir) : path(dir / "notify.sock") {
    fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    REQUIRE(fd >= 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    REQUIRE(path.string().size() < sizeof address.sun_path);
    std::strncpy(address.sun_path, path.c_str(), sizeof address.sun_path - 1);
    REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0);
  }
  ~NotifySocket() { ::close(fd); }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  /// The next message, or "" when none comes within `timeoutS`.
  [[nodiscard]] std::string next(double timeoutS) const {
    timeval tv{static_cast<time_t>(timeoutS), static_cast<suseconds_t>((timeoutS - static_cast<double>(static_cast<time_t>(timeoutS))) * 1e6)};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buffer[4096];
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    return n > 0 ? std::string(buffer, static_cast<std::size_t>(n)) : std::string();
  }

  std::filesystem::path path;
  int fd = -1;
};

/// Sets an environment variable for one scope.
struct ScopedEnv {
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) ::setenv(name_, old_->c_str(), 1);
    else ::unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

private:
  const char* name_;
  std::optional<std::string> old_;
};

std::string readFile(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("service: a log line's session id is found for the journal's BRRDF_SESSION field", "[daemon][service]") {
  CHECK(daemon::sessionIdIn("session 20261218-042530-5936: RUNNING → DONE") == "20261218-042530-5936");
  CHECK(daemon::sessionIdIn("resuming: session 20261218-042530-593f was running") == "20261218-042530-593f");
  CHECK(daemon::sessionIdIn("session created: 3 steps").empty());
  CHECK(daemon::sessionIdIn("session 2026121-042530-5936: short date").empty());
  CHECK(daemon::sessionIdIn("session 20261218-042530-593").empty());  // cut off
  CHECK(daemon::sessionIdIn("").empty());
}

TEST_CASE("service: ready, status, stopping and the watchdog reach NOTIFY_SOCKET as sd_notify lines", "[daemon][service]") {
  const auto dir = freshDir("notify");
  NotifySocket socket(dir);
  SECTION("without NOTIFY_SOCKET nothing is sent") {
    ::unsetenv("NOTIFY_SOCKET");
    daemon::ServiceManager manager;
    manager.ready("listening");
    CHECK(socket.next(0.2).empty());
  }
  SECTION("with it") {
    ScopedEnv notify("NOTIFY_SOCKET", socket.path.string());
    ScopedEnv watchdog("WATCHDOG_USEC", "400000");
    ScopedEnv watchdogPid("WATCHDOG_PID", std::to_string(::getpid()));
    daemon::ServiceManager manager;
    CHECK(manager.watchdogInterval() == std::chrono::microseconds(400000));
    manager.ready("listening on 127.0.0.1:1\nsecond line");
    CHECK(socket.next(2) == "READY=1\nSTATUS=listening on 127.0.0.1:1");
    manager.keepAlive();
    CHECK(socket.next(2) == "WATCHDOG=1");
    manager.keepAlive();  // within half the interval: nothing
    CHECK(socket.next(0.1).empty());
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    manager.keepAlive();
    CHECK(socket.next(2) == "WATCHDOG=1");
    manager.stopping("stopping");
    CHECK(socket.next(2) == "STOPPING=1\nSTATUS=stopping");
  }
  SECTION("a watchdog meant for another process is not ours") {
    ScopedEnv watchdog("WATCHDOG_USEC", "400000");
    ScopedEnv watchdogPid("WATCHDOG_PID", std::to_string(::getpid() + 1));
    CHECK(daemon::ServiceManager().watchdogInterval().count() == 0);
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("service: brrdfd started as systemd would says READY once it listens, reloads on SIGHUP, STOPPING on SIGTERM, logs in UTC",
          "[daemon][service]") {
  const auto dir = freshDir("brrdfd-notify");
  NotifySocket socket(dir);
  sim::SimRigEndpoints nowhere;  // no devices answer: brrdfd still serves (and says so in status)
  nowhere.modbusTcp = 1, nowhere.illuminationFilterTcp = 2, nowhere.detectionFilterTcp = 3, nowhere.wheelTcp = 4;
  writeText(dir / "rig.toml", rigTomlFor(nowhere));
  writeText(dir / "brrdfd.toml", daemonToml());
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::setenv("NOTIFY_SOCKET", socket.path.c_str(), 1);
    const std::string log = (dir / "brrdfd.log").string();
    std::freopen(log.c_str(), "w", stderr);
    std::freopen(log.c_str(), "a", stdout);
    ::execl(BRRDF_BRRDFD, BRRDF_BRRDFD, "--config", (dir / "brrdfd.toml").c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // First a STATUS while the rig opens, then READY naming the addresses.
  std::string ready;
  for (int i = 0; i < 10 && ready.find("READY=1") == std::string::npos; ++i) ready = socket.next(30);
  CHECK_THAT(ready, Contains("READY=1\nSTATUS=listening on 127.0.0.1:"));
  CHECK_THAT(ready, Contains("unix:" + (dir / "sessions" / "brrdfd.sock").string()));
  // SIGHUP (systemctl reload) re-reads the tokens and keeps serving: RELOADING, then READY again.
  REQUIRE(::kill(pid, SIGHUP) == 0);
  CHECK(socket.next(30) == "RELOADING=1\nSTATUS=reloading the tokens");
  CHECK_THAT(socket.next(30), Contains("READY=1\nSTATUS=listening on 127.0.0.1:"));
  CHECK(::waitpid(pid, nullptr, WNOHANG) == 0);  // still running
  REQUIRE(::kill(pid, SIGTERM) == 0);
  std::string stopping;
  for (int i = 0; i < 10 && stopping.find("STOPPING=1") == std::string::npos; ++i) stopping = socket.next(30);
  CHECK_THAT(stopping, Contains("STOPPING=1"));
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  const std::string log = readFile(dir / "brrdfd.log");
  INFO(log);
  // Every log line: 2026-12-18T06:45:57.123Z info …
  CHECK(std::regex_search(log, std::regex(R"(^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z info listening on)", std::regex::multiline)));
  std::filesystem::remove_all(dir);
}

TEST_CASE("service: a storage dir \"~/…\" is under HOME, so sessions live outside any build tree", "[daemon][service]") {
  const auto dir = freshDir("home");
  sim::SimRigEndpoints nowhere;
  nowhere.modbusTcp = 1, nowhere.illuminationFilterTcp = 2, nowhere.detectionFilterTcp = 3, nowhere.wheelTcp = 4;
  writeText(dir / "rig.toml", rigTomlFor(nowhere));
  const std::string rig = "[rig]\nconfig = \"rig.toml\"\n";
  const std::filesystem::path file = dir / "brrdfd.toml";
  {
    ScopedEnv home("HOME", "/home/lab");
    const daemon::DaemonConfig c = daemon::parseDaemonConfig(rig + "[storage]\ndir = \"~/.local/share/brrdf/sessions\"\n", file);
    CHECK(c.storageDir == "/home/lab/.local/share/brrdf/sessions");
    CHECK(c.rigConfigPath == dir / "rig.toml");
    CHECK(daemon::parseDaemonConfig(rig + "[storage]\ndir = \"sessions\"\n", file).storageDir == dir / "sessions");
  }
  {
    ScopedEnv home("HOME", "");  // restores HOME at the end of the scope
    ::unsetenv("HOME");
    CHECK_THROWS_WITH(daemon::parseDaemonConfig(rig + "[storage]\ndir = \"~/x\"\n", file),
                      Contains("\"~/x\" starts with ~ but HOME is not set"));
  }
  // The shipped desk config keeps them there.
  const daemon::DaemonConfig shipped = daemon::loadDaemonConfig(BRRDF_SOURCE_DIR "/deploy/brrdfd-sim.toml");
  CHECK(shipped.storageDir.string().find("/build") == std::string::npos);
  CHECK(shipped.storageDir.string().starts_with(std::getenv("HOME")));
  std::filesystem::remove_all(dir);
}
