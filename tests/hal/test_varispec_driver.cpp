// test_varispec_driver.cpp — the VariSpec driver against brrdf-sim's filter engine over TCP and a
// pty, the simulator's faults, and scripted bytes for what the simulator never sends.
#include <catch2/catch.hpp>

#include <memory>

#include "brrdf/hal/transports.hpp"
#include "brrdf/hal/varispec.hpp"
#include "brrdf/sim/ascii_server.hpp"
#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/varispec.hpp"
#include "scripted_link.hpp"

using namespace brrdf::hal;
using namespace std::chrono_literals;
using brrdf::hal::test::ScriptedDeviceLink;

namespace {

struct SimFilter {
  brrdf::sim::VirtualClock clock{1000.0};
  brrdf::sim::VariSpec filter{clock};
  brrdf::sim::AsciiServer server;
  explicit SimFilter(bool pty)
      : server(clock, filter.engine(), brrdf::sim::AsciiServerOptions{"lctf", !pty, 0, pty, {}}) {}
  std::unique_ptr<ByteLink> link(bool pty) {
    const std::string uri = pty ? "tty://" + server.ptySlavePath() + "?baud=9600"
                                : "tcp://127.0.0.1:" + std::to_string(server.tcpPort());
    Result<std::unique_ptr<ByteLink>> l = openByteLink(parseDeviceUri(uri).value(), 2000ms);
    REQUIRE(l.ok());
    return std::move(l).value();
  }
};

VariSpecOptions quick() {
  VariSpecOptions o;
  o.replyTimeout = 300ms;
  o.initialiseTimeout = 3000ms;
  o.resyncQuiet = 20ms;
  return o;
}

/// The bytes a healthy filter answers at open, in write order.
void scriptOpen(ScriptedDeviceLink& link) {
  link.script("\x1b");
  link.script("R1\r");
  link.script("I1\r");
  link.script("!>");
  link.script("@\x03");
  link.script("V?\rv   100  400.00  720.00 50001\r");
}

std::unique_ptr<VariSpecFilter> openScripted(ScriptedDeviceLink*& raw) {
  auto link = std::make_unique<ScriptedDeviceLink>();
  raw = link.get();
  scriptOpen(*raw);
  Result<std::unique_ptr<VariSpecFilter>> f = VariSpecFilter::open(std::move(link), quick());
  REQUIRE(f.ok());
  raw->written.clear();
  raw->writes = 0;
  return std::move(f).value();
}

}  // namespace

TEST_CASE("VariSpec driver against the simulator over TCP and a pty", "[hal][varispec]") {
  const bool pty = GENERATE(false, true);
  CAPTURE(pty);
  SimFilter sim(pty);
  Result<std::unique_ptr<VariSpecFilter>> opened = VariSpecFilter::open(sim.link(pty), quick());
  REQUIRE(opened.ok());
  VariSpecFilter& f = *opened.value();
  CHECK(sim.filter.initialised());

  CHECK(f.range().minNm == 400.0);
  CHECK(f.range().maxNm == 720.0);
  const DeviceIdentity id = f.identity().value();
  CHECK(id.serial == "50001");
  CHECK(id.firmware == "100");
  CHECK(id.model.find("VariSpec") != std::string::npos);

  CHECK(f.wavelengthNm().value() == 550.0);
  REQUIRE(f.tune(612.5, 2000ms).ok());
  CHECK_FALSE(sim.filter.settling());
  CHECK(sim.filter.wavelengthNm() == 612.5);
  CHECK(f.wavelengthNm().value() == 612.5);
  // The limits V? printed are legal.
  CHECK(f.tune(400.0, 2000ms).ok());
  CHECK(f.tune(720.0, 2000ms).ok());

  const Status out = f.tune(800.0, 2000ms);
  REQUIRE_FALSE(out.ok());
  CHECK(out.error().code == ErrorCode::kOutOfRange);
  CHECK(sim.filter.errorCode() == 0);  // never reached the controller
  CHECK(f.wavelengthNm().value() == 720.0);

  SECTION("an injected tune failure is a device error naming the code, then cleared") {
    sim.filter.failNextTunes(1);
    const Status failed = f.tune(500.0, 2000ms);
    REQUIRE_FALSE(failed.ok());
    CHECK(failed.error().code == ErrorCode::kDeviceError);
    CHECK(failed.error().message.find("error 20") != std::string::npos);
    CHECK(sim.filter.errorCode() == 0);  // R1 cleared it
    CHECK(f.tune(500.0, 2000ms).ok());
    CHECK(f.wavelengthNm().value() == 500.0);
  }
  SECTION("a slow settle still settles within a longer timeout, times out within a short one") {
    // Rig settle 0.05–0.2 s × 100 at time scale 1000 → 5–20 ms of wall per settle.
    sim.filter.setSettleFactor(100);
    const Status slow = f.tune(450.0, 5000ms);
    INFO((slow.ok() ? std::string() : slow.error().what()));
    CHECK(slow.ok());
    sim.filter.setSettleFactor(1e4);  // 0.5–2 s of wall
    const Status late = f.tune(700.0, 30ms);
    REQUIRE_FALSE(late.ok());
    INFO(late.error().what());
    CHECK(late.error().code == ErrorCode::kTimeout);
    CHECK(late.error().message.find("settling to 700.000 nm") != std::string::npos);
    sim.filter.clearFaults();
    // The driver is still in step with the controller.
    CHECK(f.wavelengthNm().value() == 700.0);
  }
}

TEST_CASE("VariSpec: out-of-range requests never reach the wire", "[hal][varispec]") {
  ScriptedDeviceLink* link = nullptr;
  auto f = openScripted(link);
  for (const double nm : {399.999, 720.001, -1.0, std::nan(""), 1e300}) {
    const Status s = f->tune(nm, 100ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kOutOfRange);
  }
  CHECK(link->written.empty());
  CHECK(link->writes == 0);
}

TEST_CASE("VariSpec: garbage, truncated, wrong-echo and late replies are named, the next call recovers", "[hal][varispec]") {
  ScriptedDeviceLink* link = nullptr;
  auto f = openScripted(link);

  SECTION("garbage answer to W?") {
    link->script("W?\rw 55x.000\r");
    const Result<double> r = f->wavelengthNm();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::kProtocol);
    CHECK(r.error().message == "'W?': expected \"w <nm>\", got \"w 55x.000\"");
  }
  SECTION("truncated answer") {
    link->script("W?\rw 55");
    const Result<double> r = f->wavelengthNm();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::kTimeout);
    CHECK(r.error().message.find("got \"w 55\"") != std::string::npos);
  }
  SECTION("wrong echo of a tune") {
    link->script("W 550.00\r");
    const Status s = f->tune(550.0, 200ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kProtocol);
    CHECK(s.error().message == "'W 550.000': expected the echo \"W 550.000\\r\", got \"W 550.00\\r\"");
  }
  SECTION("a busy reply that is neither > nor <") {
    link->script("W 550.000\r");
    link->script("!?");
    const Status s = f->tune(550.0, 200ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kProtocol);
  }
  SECTION("a late reply is a timeout, and its bytes are not mistaken for the next answer") {
    link->script("W?\rw 600.000\r", 80ms);
    const Result<double> r = f->wavelengthNm();  // reply timeout 300 ms > 80 ms: it's only slow
    CHECK(r.value() == 600.0);
    link->script("W?\rw 610.000\r", 400ms);  // later than the 300 ms reply timeout
    const Result<double> late = f->wavelengthNm();
    REQUIRE_FALSE(late.ok());
    INFO(late.error().what());
    CHECK(late.error().code == ErrorCode::kTimeout);
    CHECK(late.error().message.find("no echo of 'W?' within") == 0);
    std::this_thread::sleep_for(150ms);  // the late bytes arrive now, between calls
  }
  SECTION("silence") {
    const Status s = f->tune(550.0, 100ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kTimeout);
  }
  SECTION("the error bit: R? read, R1 sent, device error with its code") {
    link->script("W 550.000\r");
    link->script("!>");
    link->script("@\x23");
    link->script("R?\rr    20\r");
    link->script("R1\r");
    const Status s = f->tune(550.0, 200ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kDeviceError);
    CHECK(s.error().message == "tune 'W 550.000': the filter latched error 20 (R?); cleared with R1");
    CHECK(link->written == "W 550.000\r!@R?\rR1\r");
  }
  // Whatever happened, the next exchange works.
  link->script("W?\rw 550.000\r");
  CHECK(f->wavelengthNm().value() == 550.0);
}

TEST_CASE("VariSpec: open names a filter that does not answer or answers nonsense", "[hal][varispec]") {
  {
    auto link = std::make_unique<ScriptedDeviceLink>();
    Result<std::unique_ptr<VariSpecFilter>> f = VariSpecFilter::open(std::move(link), quick());
    REQUIRE_FALSE(f.ok());
    CHECK(f.error().code == ErrorCode::kTimeout);
    CHECK(f.error().device == "tunable filter (scripted)");
  }
  {
    auto link = std::make_unique<ScriptedDeviceLink>();
    scriptOpen(*link);
    link->replies.back().bytes = "V?\rv 100 720.00 400.00 50001\r";  // min > max
    Result<std::unique_ptr<VariSpecFilter>> f = VariSpecFilter::open(std::move(link), quick());
    REQUIRE_FALSE(f.ok());
    CHECK(f.error().code == ErrorCode::kProtocol);
  }
}
