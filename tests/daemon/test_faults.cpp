// test_faults.cpp — brrdfd against brrdf-sim with the simulator's faults injected into a capture
// in progress: each fault is either recovered (DONE, a warning naming the device, every planned
// frame exactly once) or pauses the session with a reason naming the device, after which a
// resume completes the plan. Every wait has a timeout. What each case measures is the table in
// docs/daemon.md "Faults".
//
// The disconnect cases free UDP 127.0.0.1:3956 for a while: a GigE camera served by another
// process on this host in that window (outside ctest's "gige" resource lock, e.g. a bench) takes
// the address, and the reconnect then fails with "Address already in use" — not a daemon fault.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <sys/statvfs.h>

#include <set>

#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }
bool stopped(const v1::Session& s) { return terminal(s) || s.state() == v1::PAUSED; }

/// The notices of a session as lines, for INFO.
std::string noticesOf(const v1::Session& s) {
  std::string out;
  for (const v1::Notice& n : s.notices())
    out += "  [" + std::to_string(n.severity()) + "] " + n.device() + ": " + n.message() + "\n";
  return out;
}

int countNotices(const v1::Session& s, v1::Notice::Severity severity, const std::string& device) {
  int n = 0;
  for (const v1::Notice& x : s.notices())
    if (x.severity() == severity && x.device() == device) ++n;
  return n;
}

/// The file holds exactly the plan: steps 0…n−1 once each, in order, and every (step, exposure)
/// of /frames/index once — none duplicated, none missing.
void checkCompleteFile(const std::filesystem::path& file, std::size_t steps = 13, std::size_t exposures = 3) {
  store::SessionReader reader = store::SessionReader::open(file);
  const store::SessionSummary summary = reader.summary();
  // The daemon config the merge ran with is in the file, verbatim (docs/file-format.md).
  CHECK_THAT(summary.metadata.daemonConfigToml, Catch::Matchers::Contains("[storage]"));
  CHECK(summary.metadata.daemonConfigToml.find("[rig]") != std::string::npos);
  CHECK(summary.frameCount == steps * exposures);
  REQUIRE(summary.steps.size() == steps);
  for (std::size_t i = 0; i < summary.steps.size(); ++i) CHECK(summary.steps[i].step == i);
  std::set<std::pair<std::uint64_t, double>> seen;
  std::set<std::uint64_t> stepsWithFrames;
  for (const store::FrameRecord& r : reader.frameRecords()) {
    INFO("frame of step " << r.step << " at " << r.exposureUs << " µs");
    CHECK(seen.insert({r.step, r.exposureUs}).second);
    stepsWithFrames.insert(r.step);
  }
  CHECK(seen.size() == steps * exposures);
  CHECK(stepsWithFrames.size() == steps);
}

/// Starts the small plan, waits until `stepsBefore` steps are done, then injects `fault`.
v1::Session startAndInject(DaemonFixture& f, const std::string& fault, std::uint64_t stepsBefore = 2,
                           const v1::Plan& plan = smallFullPlan()) {
  Clients& c = *f.clients;
  grpc::Status status;
  const v1::Session s = c.create(plan, "fault", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  if (stepsBefore > 0) {
    const v1::Session at = c.waitFor(s.id(), [&](const v1::Session& x) { return x.progress().steps_done() >= stepsBefore || stopped(x); }, 60);
    INFO(at.state_reason());
    REQUIRE(at.state() == v1::RUNNING);
    REQUIRE(at.progress().steps_done() >= stepsBefore);
  }
  if (!fault.empty()) {
    const std::string reply = f.sim.control(fault);
    INFO(fault << " → " << reply);
    REQUIRE(reply.rfind("ok", 0) == 0);
  }
  return s;
}

/// Expects the session to pause naming `device` with an ERROR notice from it; then clears the
/// faults, resumes and expects DONE with every planned frame exactly once.
void expectPauseThenResume(DaemonFixture& f, const std::string& id, const std::string& device, double timeoutS = 120,
                           const std::string& clear = "fault clear") {
  Clients& c = *f.clients;
  const v1::Session paused = c.waitFor(id, stopped, timeoutS);
  INFO("state " << paused.state() << " reason \"" << paused.state_reason() << "\"\n" << noticesOf(paused));
  REQUIRE(paused.state() == v1::PAUSED);
  CHECK_THAT(paused.state_reason(), Contains(device));
  CHECK(countNotices(paused, v1::Notice::ERROR, device) >= 1);
  const auto stepsAtPause = paused.progress().steps_done();
  CHECK(stepsAtPause < 13);
  {
    // Paused, the file holds the done steps as a prefix of the plan, each once.
    const store::SessionSummary summary = store::SessionReader::open(paused.file_path()).summary();
    CHECK(summary.steps.size() == stepsAtPause);
    for (std::size_t i = 0; i < summary.steps.size(); ++i) CHECK(summary.steps[i].step == i);
  }
  REQUIRE(f.sim.control(clear).rfind("ok", 0) == 0);
  const grpc::Status resumed = c.call(&v1::Sessions::Stub::ResumeSession, id);
  INFO(resumed.error_message());
  REQUIRE(resumed.ok());
  // ResumeSession returns once the session is running again: a second pause ends the wait too.
  const v1::Session done = c.waitFor(id, stopped, timeoutS);
  INFO("after resume: " << done.state() << " \"" << done.state_reason() << "\"\n" << noticesOf(done));
  REQUIRE(done.state() == v1::DONE);
  CHECK(done.progress().steps_done() == 13);
  checkCompleteFile(done.file_path());
}

/// Expects the session to end DONE by itself; returns it (the caller checks the notices).
v1::Session expectRecovered(DaemonFixture& f, const std::string& id, double timeoutS = 120) {
  const v1::Session done = f.clients->waitFor(id, stopped, timeoutS);
  INFO("state " << done.state() << " reason \"" << done.state_reason() << "\"\n" << noticesOf(done));
  REQUIRE(done.state() == v1::DONE);
  CHECK(done.progress().steps_done() == 13);
  checkCompleteFile(done.file_path());
  return done;
}

}  // namespace

TEST_CASE("fault: camera drop 1 - the HAL re-triggers the lost frame and the session completes", "[daemon][faults][gige]") {
  DaemonFixture f("fault-drop1", "", 20);
  const v1::Session s = startAndInject(f, "fault camera drop 1");
  const v1::Session done = expectRecovered(f, s.id());
  // The HAL's camera driver re-triggers a lost frame once itself: the engine never sees a failure,
  // so no warning reaches the session (the hal log has it).
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::ERROR, "camera") == 0);
  CHECK(countNotices(done, v1::Notice::WARNING, "camera") == 0);
}

TEST_CASE("fault: camera drop 2 - the engine retries the snap with a warning", "[daemon][faults][gige]") {
  DaemonFixture f("fault-drop2", "", 20);
  const v1::Session s = startAndInject(f, "fault camera drop 2");
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::WARNING, "camera") == 1);
  CHECK(countNotices(done, v1::Notice::ERROR, "camera") == 0);
}

TEST_CASE("fault: camera drop 6 - the session pauses naming the camera and a resume completes it", "[daemon][faults][gige]") {
  // Each snap is 2 triggers (the HAL re-triggers once) and the engine tries 1 + retries (2) snaps:
  // 6 lost frames exhaust it (5 would not: the third snap's re-trigger gets through).
  DaemonFixture f("fault-drop6", "", 20);
  const v1::Session s = startAndInject(f, "fault camera drop 6");
  v1::Session paused = f.clients->waitFor(s.id(), stopped, 120);
  CHECK(countNotices(paused, v1::Notice::WARNING, "camera") == 2);
  CHECK_THAT(paused.state_reason(), Contains("frame lost"));
  expectPauseThenResume(f, s.id(), "camera");
}

TEST_CASE("fault: camera disconnect - the session pauses naming the camera and after reconnect a resume completes it", "[daemon][faults][gige]") {
  DaemonFixture f("fault-disconnect", "", 20);
  const v1::Session s = startAndInject(f, "fault camera disconnect");
  const v1::Session paused = f.clients->waitFor(s.id(), stopped, 120);
  INFO(paused.state_reason() << "\n" << noticesOf(paused));
  // 2 when the camera stays away; more if a re-open got through and a later call failed (each
  // device call has its own retries).
  CHECK(countNotices(paused, v1::Notice::WARNING, "camera") >= 2);
  expectPauseThenResume(f, s.id(), "camera", 120, "fault camera reconnect");
}

TEST_CASE("fault: camera disconnect then reconnect during the retries - the session recovers", "[daemon][faults][gige]") {
  DaemonFixture f("fault-reconnect", "", 20);
  const v1::Session s = startAndInject(f, "fault camera disconnect");
  // The first failed call (a GVCP timeout, ~12 s) gives the first warning; the camera is back
  // before the engine's next retry, which re-opens it (the HAL re-opens on the next call).
  const v1::Session warned = f.clients->waitFor(
      s.id(), [](const v1::Session& x) { return countNotices(x, v1::Notice::WARNING, "camera") >= 1 || stopped(x); }, 60);
  INFO(warned.state_reason() << "\n" << noticesOf(warned));
  REQUIRE(warned.state() == v1::RUNNING);
  REQUIRE(f.sim.control("fault camera reconnect").rfind("ok", 0) == 0);
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::WARNING, "camera") >= 1);
  CHECK(countNotices(done, v1::Notice::ERROR, "camera") == 0);
}

TEST_CASE("fault: modbus drop 2 mid-capture - absorbed and the session completes", "[daemon][faults][gige]") {
  DaemonFixture f("fault-modbus-mid", "", 20);
  const v1::Session s = startAndInject(f, "fault modbus drop 2");
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::ERROR, "turntable") == 0);
}

TEST_CASE("fault: modbus drop 2 at the start - retried and the session completes", "[daemon][faults][gige]") {
  DaemonFixture f("fault-modbus", "", 20);
  // Injected before the start, so the drops hit the homing and the first move.
  const v1::Session s = startAndInject(f, "fault modbus drop 2", 0);
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  // Which request the drops hit is a race with the status poller: a dropped homing is retried by
  // the engine with a warning, a dropped status read is re-issued once by the HAL itself. Either
  // way nothing fails and the file is complete (expectRecovered).
  CHECK(countNotices(done, v1::Notice::WARNING, "turntable") <= 2);
  CHECK(countNotices(done, v1::Notice::ERROR, "turntable") == 0);
}

TEST_CASE("fault: turntable alarm 67 - the alarm is reset and the move retried with a warning", "[daemon][faults][gige]") {
  DaemonFixture f("fault-alarm", "", 20);
  // After the darks and the first pairs at 30°: the next move (to 60°) meets the alarm.
  const v1::Session s = startAndInject(f, "fault turntable alarm 67");
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::WARNING, "turntable") >= 1);
  CHECK(countNotices(done, v1::Notice::ERROR, "turntable") == 0);
}

/// The turntable-angle cases run at 170×128, the sensor's 85:64 aspect, where the figures of
/// docs/calibration.md were taken.
sim::SimRigOptions angleCheckOptions() {
  sim::SimRigOptions options = smallSimOptions(20);
  options.config = sim::SimRigConfig::defaults().withResolution(170, 128);
  return options;
}

TEST_CASE("fault: turntable slip 0.3 at 60 - the images find it, the turntable is re-homed and the angle measured again", "[daemon][faults][gige]") {
  DaemonFixture f("fault-slip", angleCheckOptions(), "spectralon");
  // Set before the start: the move to 60° (after the darks and the pairs at 30°) slips.
  const v1::Session s = startAndInject(f, "fault turntable slip 0.3 at 60", 0);
  const v1::Session done = expectRecovered(f, s.id());  // every planned frame once: the slipped ones dropped
  INFO(noticesOf(done));
  REQUIRE(countNotices(done, v1::Notice::WARNING, "turntable") == 1);
  for (const v1::Notice& n : done.notices())
    if (n.device() == "turntable") CHECK_THAT(n.message(), Contains("at 60.00°") && Contains("re-homed"));
  CHECK(countNotices(done, v1::Notice::ERROR, "turntable") == 0);
  // The file's /checks: at 60° the fit that found the slip (off, by the injected 0.3°), then the
  // one after re-homing (within).
  using Check = store::GeometricCheck;
  std::vector<Check> at60;
  for (const Check& c : store::SessionReader::open(done.file_path()).checks())
    if (c.kind == Check::Kind::kTurntableAngle && c.turntableDeg == 60.0) at60.push_back(c);
  REQUIRE(at60.size() >= 2);
  CHECK(at60.front().verdict == Check::Verdict::kOff);
  CHECK(std::abs(at60.front().errorDeg) == Approx(0.3).margin(0.05));
  CHECK(at60.front().toleranceDeg == 0.1);
  CHECK(at60.back().verdict == Check::Verdict::kWithin);
  CHECK(std::abs(at60.back().errorDeg) < 0.05);
}

TEST_CASE("fault: turntable offset 0.3 - the session pauses naming the turntable and a resume completes it", "[daemon][faults][gige]") {
  DaemonFixture f("fault-offset", angleCheckOptions(), "spectralon");
  const v1::Session s = startAndInject(f, "fault turntable offset 0.3", 0);
  expectPauseThenResume(f, s.id(), "turntable");
}

TEST_CASE("fault: sphere displaced 0.6 mm - the outline finds it, the session pauses naming the sample and a resume completes it", "[daemon][faults][gige]") {
  // 0.6 mm off the axis: at 30° 0.52 mm across the line of sight, normals turned by 0.74° — far
  // beyond geometry.sphere_tolerance_deg = 0.1 even at this size (3σ ≈ 0.2°). Re-homing cannot
  // cure it, so it pauses at once, before the step is stored.
  DaemonFixture f("fault-sphere", angleCheckOptions(), "spectralon");
  const v1::Session s = startAndInject(f, "fault sphere displaced 0.6 0 0", 0);
  {
    const v1::Session paused = f.clients->waitFor(s.id(), stopped, 120);
    INFO("state " << paused.state() << " reason \"" << paused.state_reason() << "\"\n" << noticesOf(paused));
    REQUIRE(paused.state() == v1::PAUSED);
    CHECK_THAT(paused.state_reason(), Contains("sphere_tolerance_deg"));
    CHECK_THAT(paused.state_reason(), Contains("at 30.00°"));
    CHECK(paused.progress().steps_done() == 1);  // the darks only: nothing measured at the wrong place was stored
    CHECK(countNotices(paused, v1::Notice::WARNING, "turntable") == 0);  // not mistaken for an angle error
  }
  expectPauseThenResume(f, s.id(), "sample");
  const v1::Session done = f.clients->waitFor(s.id(), stopped, 10);
  bool verified = false;
  for (const std::string& d : done.decisions()) {
    verified |= d.rfind("sphere at ", 0) == 0;
    if (std::getenv("BRRDF_TEST_VERBOSE")) std::printf("decision: %s\n", d.c_str());
  }
  CHECK(verified);  // each angle's verdict (within, or not verified) is in the record
  // The fit that paused it is in the file's /checks, off by about the 0.74° expected.
  bool off = false;
  for (const store::GeometricCheck& c : store::SessionReader::open(done.file_path()).checks())
    if (c.kind == store::GeometricCheck::Kind::kSpherePosition && c.verdict == store::GeometricCheck::Verdict::kOff) {
      off = true;
      CHECK(c.turntableDeg == 30.0);
      CHECK(c.measuredDeg == Approx(0.74).margin(0.2));
      CHECK(c.points >= 24);
      CHECK(std::isfinite(c.lateralOffsetPx));
    }
  CHECK(off);
}

TEST_CASE("fault: filter detection fail 1 - the tune is retried with a warning", "[daemon][faults][gige]") {
  DaemonFixture f("fault-filter1", "", 20);
  const v1::Session s = startAndInject(f, "fault filter detection fail 1");
  const v1::Session done = expectRecovered(f, s.id());
  INFO(noticesOf(done));
  CHECK(countNotices(done, v1::Notice::WARNING, "detection_filter") == 1);
  CHECK(countNotices(done, v1::Notice::ERROR, "detection_filter") == 0);
}

TEST_CASE("fault: filter detection fail 10 - the session pauses naming the filter and a resume completes it", "[daemon][faults][gige]") {
  DaemonFixture f("fault-filter10", "", 20);
  const v1::Session s = startAndInject(f, "fault filter detection fail 10");
  expectPauseThenResume(f, s.id(), "detection_filter");
}

TEST_CASE("fault: wheel stall on - the session pauses naming led_wheel and stall off + resume completes it", "[daemon][faults][gige]") {
  DaemonFixture f("fault-wheel", "", 20);
  // The plan's pairs all use the open slot: the wheel moves only for the darks (step 0) and back,
  // so the stall is set before the start.
  const v1::Session s = startAndInject(f, "fault wheel stall on", 0);
  expectPauseThenResume(f, s.id(), "led_wheel", 120, "fault wheel stall off");
}

TEST_CASE("fault: disk below storage.min_free_mb - the session pauses naming the store and a restart with a lower limit resumes it", "[daemon][faults][gige]") {
  DaemonFixture f("fault-disk", "", 20);
  struct statvfs fs{};
  REQUIRE(statvfs(f.dir.c_str(), &fs) == 0);
  const std::uint64_t freeMb = (static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize) >> 20;
  f.stopDaemon();
  f.writeDaemonConfig("", freeMb + 1024);
  f.startDaemon();
  Clients* c = f.clients.get();
  grpc::Status status;
  const v1::Session s = c->create(smallFullPlan(), "disk", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c->call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  const v1::Session paused = c->waitFor(s.id(), stopped, 60);
  INFO("state " << paused.state() << " reason \"" << paused.state_reason() << "\"\n" << noticesOf(paused));
  REQUIRE(paused.state() == v1::PAUSED);
  CHECK_THAT(paused.state_reason(), Contains("store"));
  CHECK_THAT(paused.state_reason(), Contains("MiB free"));
  CHECK_THAT(paused.state_reason(), Contains("min_free_mb = " + std::to_string(freeMb + 1024)));
  CHECK(countNotices(paused, v1::Notice::ERROR, "store") == 1);
  CHECK(paused.progress().steps_done() == 0);  // checked before each step: nothing half-written
  {
    const store::SessionSummary summary = store::SessionReader::open(paused.file_path()).summary();
    CHECK(summary.frameCount == 0);
    CHECK(summary.steps.empty());
  }
  // A resume under the same limit pauses again, for the same reason.
  REQUIRE(c->call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
  const v1::Session again = c->waitFor(s.id(), [](const v1::Session& x) { return x.state() != v1::RUNNING; }, 60);
  CHECK(again.state() == v1::PAUSED);
  CHECK_THAT(again.state_reason(), Contains("store"));

  f.stopDaemon();
  f.writeDaemonConfig("", 1);
  f.startDaemon();
  c = f.clients.get();
  v1::Session found;
  REQUIRE(c->getSession(s.id(), found).ok());
  CHECK(found.state() == v1::PAUSED);
  CHECK_THAT(found.state_reason(), Contains("store"));
  const grpc::Status resumed = c->call(&v1::Sessions::Stub::ResumeSession, s.id());
  INFO(resumed.error_message());
  REQUIRE(resumed.ok());
  const v1::Session done = c->waitFor(s.id(), stopped, 120);
  INFO("after resume: " << done.state() << " \"" << done.state_reason() << "\"\n" << noticesOf(done));
  REQUIRE(done.state() == v1::DONE);
  CHECK(done.progress().steps_done() == 13);
  checkCompleteFile(done.file_path());
}

TEST_CASE("rig status: a device that stops answering reads disconnected with its error, and connected again after", "[daemon][faults][gige]") {
  DaemonFixture f("status-disconnect");
  Clients& c = *f.clients;
  const auto turntable = [&] {
    grpc::ClientContext context;
    v1::RigStatus status;
    REQUIRE(c.rig->GetStatus(&context, v1::GetStatusRequest(), &status).ok());
    for (const v1::DeviceStatus& d : status.devices())
      if (d.name() == "turntable") return d;
    FAIL("no turntable in the rig status");
    return v1::DeviceStatus();
  };
  const auto waitFor = [&](const std::function<bool(const v1::DeviceStatus&)>& done) {
    v1::DeviceStatus d = turntable();
    for (int i = 0; i < 150 && !done(d); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      d = turntable();
    }
    return d;
  };
  CHECK(turntable().connected());
  REQUIRE(f.sim.control("fault modbus drop 1000").rfind("ok", 0) == 0);
  // Connected and an error together was the bug: an error from the live poll means not connected.
  const v1::DeviceStatus down = waitFor([](const v1::DeviceStatus& d) { return !d.error().empty(); });
  INFO("error: " << down.error());
  CHECK_FALSE(down.error().empty());
  CHECK_FALSE(down.connected());
  REQUIRE(f.sim.control("fault clear").rfind("ok", 0) == 0);
  const v1::DeviceStatus up = waitFor([](const v1::DeviceStatus& d) { return d.connected() && d.error().empty(); });
  CHECK(up.connected());
  CHECK(up.error().empty());
}

TEST_CASE("a daemon started while the camera is away refuses an estimate and a session naming the camera", "[daemon][faults][gige]") {
  // Found by the README's first command on a loaded machine: brrdfd came up before brrdf-sim,
  // and EstimatePlan answered UNKNOWN ("Unexpected error in RPC handling": an exception from a
  // frame size of 0).
  DaemonFixture f("camera-away", "", 20);
  f.stopDaemon();
  REQUIRE(f.sim.control("fault camera disconnect").rfind("ok", 0) == 0);
  f.startDaemon();
  const v1::Plan plan = smallFullPlan({30, 60});
  grpc::ClientContext context;
  v1::PlanEstimate estimate;
  const grpc::Status s = f.clients->plans->EstimatePlan(&context, plan, &estimate);
  INFO(s.error_message());
  CHECK(s.error_code() == grpc::StatusCode::UNAVAILABLE);
  CHECK_THAT(s.error_message(), Contains("camera") && Contains("frame size"));
  grpc::Status created;
  f.clients->create(plan, "camera away", &created);
  CHECK(created.error_code() == grpc::StatusCode::UNAVAILABLE);
  CHECK_THAT(created.error_message(), Contains("camera"));
}
