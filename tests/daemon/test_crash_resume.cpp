// test_crash_resume.cpp — kill -9 of a real brrdfd process at random moments, restarted each
// time: the session resumes at its next unmeasured step, and in the end the file holds every
// planned frame exactly once. Between kills the file must open (a crash never corrupts it).
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <map>
#include <random>
#include <set>

#include "brrdf/store/resume_checkpoint.hpp"
#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

extern char** environ;

using namespace brrdf;
using namespace brrdf::test;

namespace {

/// brrdfd as a child process, stdout and stderr appended to a log file.
class DaemonProcess {
public:
  DaemonProcess(const std::filesystem::path& config, const std::filesystem::path& log) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    std::string configArg = config.string();
    char* argv[] = {const_cast<char*>(BRRDF_BRRDFD), const_cast<char*>("--config"), configArg.data(), nullptr};
    const int rc = posix_spawn(&pid_, BRRDF_BRRDFD, &actions, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    REQUIRE(rc == 0);
  }
  ~DaemonProcess() { kill9(); }
  void kill9() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }

private:
  pid_t pid_ = -1;
};

bool waitReady(Clients& c, double timeoutS) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeoutS);
  while (std::chrono::steady_clock::now() < until) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
    v1::GetStatusRequest r;
    v1::RigStatus s;
    if (c.rig->GetStatus(&context, r, &s).ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

}  // namespace

TEST_CASE("kill -9 of brrdfd at random moments: the session resumes, no frame lost or duplicated", "[daemon][crash][gige]") {
  sim::SimRig simulator(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), smallSimOptions(12));
  const std::filesystem::path dir = freshDir("crash");
  writeText(dir / "rig.toml", rigTomlFor(simulator.endpointInfo()));
  // A checkpoint after every step, each resume checked against a replay of the whole file: a
  // kill lands mid-write of a checkpoint too, and the one before must serve.
  writeText(dir / "brrdfd.toml", daemonToml("", 1, "resume_checkpoint_s = 0\nverify_resume = true\n"));
  const std::string address = "unix:" + (dir / "sessions" / "brrdfd.sock").string();
  const std::filesystem::path log = dir / "brrdfd.log";

  auto daemon = std::make_unique<DaemonProcess>(dir / "brrdfd.toml", log);
  auto clients = std::make_unique<Clients>(fastReconnectChannel(address));
  REQUIRE(waitReady(*clients, 20));
  // 15 angles: enough steps that five kill rounds fit before the session ends, however fast
  // the resumed daemon works while its client reconnects (8 angles ended after 2 kills once).
  const v1::Plan plan = smallFullPlan({20, 27, 35, 42, 50, 57, 65, 72, 80, 87, 95, 102, 110, 117, 125});
  grpc::Status status;
  const v1::Session created = clients->create(plan, "crash", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  const std::uint64_t plannedSteps = created.progress().steps_total();
  const std::uint64_t plannedFrames = created.estimate().frames();
  REQUIRE(clients->call(&v1::Sessions::Stub::StartSession, created.id()).ok());

  // Each round lets the (resumed) session complete 1–3 more steps, then kills the daemon a
  // random 0–400 ms later: mid-frame, mid-merge, mid-flush, wherever that lands. Five rounds,
  // then the session must finish. Waiting for progress (not a fixed time) keeps the rounds
  // independent of how long a restart takes (a GigE camera may hold a dead client for seconds).
  std::mt19937 random(20261213);
  std::uniform_int_distribution<int> extraMs(0, 400), moreSteps(1, 3);
  int kills = 0;
  std::uint64_t interruptedFrames = 0;
  v1::Session now;
  REQUIRE(clients->getSession(created.id(), now).ok());
  while (kills < 5 && now.state() == v1::RUNNING) {
    const std::uint64_t target = now.progress().steps_done() + static_cast<std::uint64_t>(moreSteps(random));
    now = clients->waitFor(created.id(), [&](const v1::Session& x) { return x.state() != v1::RUNNING || x.progress().steps_done() >= target; }, 90);
    std::this_thread::sleep_for(std::chrono::milliseconds(extraMs(random)));
    REQUIRE(clients->getSession(created.id(), now).ok());
    if (now.state() != v1::RUNNING) break;
    clients.reset();
    daemon->kill9();
    ++kills;
    // What a power cut leaves must open: HDF5 reads the file with the writer dead.
    {
      store::SessionReader reader = store::SessionReader::open(created.file_path());
      const store::SessionSummary summary = reader.summary();
      CHECK(summary.steps.size() <= plannedSteps);
      const std::uint64_t completed = summary.steps.empty() ? 0 : summary.steps.back().firstFrame + summary.steps.back().frameCount;
      interruptedFrames += summary.frameCount - completed;  // what the restart must drop and say so
    }
    daemon = std::make_unique<DaemonProcess>(dir / "brrdfd.toml", log);
    clients = std::make_unique<Clients>(fastReconnectChannel(address));
    // Startup opens the rig first; a camera whose dead client still holds it takes a while.
    REQUIRE(waitReady(*clients, 90));
    REQUIRE(clients->getSession(created.id(), now).ok());
  }
  now = clients->waitFor(created.id(), [](const v1::Session& s) { return s.state() != v1::RUNNING; }, 120);
  INFO("after " << kills << " kills: " << now.state_reason() << " (log: " << log << ")");
  REQUIRE(now.state() == v1::DONE);
  CHECK(kills >= 3);  // a resumed daemon works on while the client reconnects: some rounds end early
  daemon.reset();

  store::SessionReader reader = store::SessionReader::open(created.file_path());
  const store::SessionSummary summary = reader.summary();
  CHECK(summary.steps.size() == plannedSteps);
  CHECK(summary.frameCount == plannedFrames);
  std::set<std::pair<std::uint64_t, double>> seen;
  for (const store::FrameRecord& r : reader.frameRecords()) CHECK(seen.insert({r.step, r.exposureUs}).second);
  for (std::size_t i = 0; i < summary.steps.size(); ++i) {
    CHECK(summary.steps[i].step == i);
    if (i > 0) CHECK(summary.steps[i].firstFrame == summary.steps[i - 1].firstFrame + summary.steps[i - 1].frameCount);
  }
  // Every frame a kill cost is counted in a notice when the session resumes ("the interruption
  // cost N frames …"). A kill between a frame's pixels and its index row leaves one frame the
  // reader above did not count: at most one more per kill.
  std::uint64_t noticed = 0;
  for (const std::string& notice : reader.notices()) {
    const std::string mark = "the interruption cost ";
    if (const auto at = notice.find(mark); at != std::string::npos) noticed += std::stoull(notice.substr(at + mark.size()));
  }
  INFO("frames interrupted by the kills " << interruptedFrames << ", counted in notices " << noticed);
  CHECK(noticed >= interruptedFrames);
  CHECK(noticed <= interruptedFrames + static_cast<std::uint64_t>(kills));
  // The resumes came from checkpoints (a kill before the first one replays everything), each
  // state equal to a replay of the whole file.
  std::size_t fromCheckpoint = 0, verified = 0, differed = 0;
  for (const std::string& notice : reader.notices()) {
    fromCheckpoint += notice.find("the state from the checkpoint after step") != std::string::npos ? 1 : 0;
    verified += notice.find("resume checkpoint verified") != std::string::npos ? 1 : 0;
    differed += notice.find("differs from a replay") != std::string::npos ? 1 : 0;
  }
  CHECK(fromCheckpoint >= 2);
  CHECK(verified == fromCheckpoint);
  CHECK(differed == 0);
  CHECK_FALSE(std::filesystem::exists(store::checkpointPathFor(created.file_path())));
  // Every restart journals its resumption: created, then running once per (re)start, then done.
  std::size_t runs = 0;
  for (const store::StateRecord& s : summary.states) runs += s.state == 2 ? 1 : 0;
  CHECK(summary.states.front().state == 1);
  CHECK(summary.states.back().state == 4);
  CHECK(runs >= 2);
  std::filesystem::remove_all(dir);
}
