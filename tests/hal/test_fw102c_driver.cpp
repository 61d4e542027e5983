// test_fw102c_driver.cpp — the FW102C driver against brrdf-sim's wheel over TCP and a pty, the
// stall fault, and scripted bytes for replies the simulator never sends.
#include <catch2/catch.hpp>

#include <memory>

#include "brrdf/hal/fw102c.hpp"
#include "brrdf/hal/transports.hpp"
#include "brrdf/sim/ascii_server.hpp"
#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "scripted_link.hpp"

using namespace brrdf::hal;
using namespace std::chrono_literals;
using brrdf::hal::test::ScriptedDeviceLink;

namespace {

Fw102cOptions quick() {
  Fw102cOptions o;
  o.replyTimeout = 300ms;
  o.resyncQuiet = 20ms;
  return o;
}

std::unique_ptr<Fw102cWheel> openScripted(ScriptedDeviceLink*& raw) {
  auto link = std::make_unique<ScriptedDeviceLink>();
  raw = link.get();
  raw->script("\rCommand error CMD_NOT_DEFINED\r> ");  // the line flush at open
  raw->script("*idn?\rTHORLABS FW102C/FW212C Filter Wheel version 1.04\r> ");
  raw->script("pcount?\r6\r> ");
  Result<std::unique_ptr<Fw102cWheel>> w = Fw102cWheel::open(std::move(link), quick());
  REQUIRE(w.ok());
  raw->written.clear();
  raw->writes = 0;
  return std::move(w).value();
}

/// Where brrdf-sim's wheel server is, over TCP or its pty.
std::string uriOf(const brrdf::sim::AsciiServer& server, bool pty) {
  return pty ? "tty://" + server.ptySlavePath() + "?baud=115200" : "tcp://127.0.0.1:" + std::to_string(server.tcpPort());
}

/// The driver opened on the byte link at `uri`.
Result<std::unique_ptr<Fw102cWheel>> openOver(const std::string& uri) {
  Result<std::unique_ptr<ByteLink>> link = openByteLink(parseDeviceUri(uri).value());
  REQUIRE(link.ok());
  return Fw102cWheel::open(std::move(link).value(), quick());
}

}  // namespace

TEST_CASE("FW102C driver against the simulator over TCP and a pty", "[hal][fw102c]") {
  const bool pty = GENERATE(false, true);
  CAPTURE(pty);
  brrdf::sim::VirtualClock clock(1000.0);
  brrdf::sim::Fw102c wheel(clock);
  brrdf::sim::AsciiServer server(clock, wheel.engine(), brrdf::sim::AsciiServerOptions{"wheel", !pty, 0, pty, {}});
  const std::string uri = uriOf(server, pty);
  Result<std::unique_ptr<Fw102cWheel>> opened = openOver(uri);
  REQUIRE(opened.ok());
  Fw102cWheel& w = *opened.value();

  CHECK(w.slotCount() == 6);
  const DeviceIdentity id = w.identity().value();
  CHECK(id.model == "THORLABS FW102C/FW212C Filter Wheel");
  CHECK(id.firmware == "1.04");
  CHECK(id.uri == uri);
  CHECK(w.position().value() == 1);

  REQUIRE(w.select(4, 3000ms).ok());  // 3 slots × 0.5 s rig = 1.5 ms of wall
  CHECK(wheel.position() == 4);
  CHECK_FALSE(wheel.moving());
  CHECK(w.position().value() == 4);
  CHECK(w.select(4, 3000ms).ok());  // already there: prompt at once

  const Status out = w.select(7, 3000ms);
  REQUIRE_FALSE(out.ok());
  CHECK(out.error().code == ErrorCode::kOutOfRange);
  CHECK(w.select(0, 3000ms).error().code == ErrorCode::kOutOfRange);

  SECTION("a stalled wheel is a timeout naming the slot, never a hang; the driver recovers") {
    wheel.setStalled(true);
    const Status stalled = w.select(2, 100ms);
    REQUIRE_FALSE(stalled.ok());
    INFO(stalled.error().what());
    CHECK(stalled.error().code == ErrorCode::kTimeout);
    CHECK(stalled.error().message.find("slot 2") != std::string::npos);
    CHECK(stalled.error().message.find("the wheel reports slot 4") != std::string::npos);
    wheel.clearFaults();
    CHECK(w.position().value() == 4);
    REQUIRE(w.select(2, 3000ms).ok());
    CHECK(w.position().value() == 2);
  }
}

TEST_CASE("FW102C: garbage another program left in the wheel's line does not break open", "[hal][fw102c]") {
  const bool pty = GENERATE(false, true);
  CAPTURE(pty);
  brrdf::sim::VirtualClock clock(1000.0);
  brrdf::sim::Fw102c wheel(clock);
  (void)wheel.engine()("\x07xq;pos");  // half a line, no CR: the wheel keeps it
  brrdf::sim::AsciiServer server(clock, wheel.engine(), brrdf::sim::AsciiServerOptions{"wheel", !pty, 0, pty, {}});
  const std::string uri = uriOf(server, pty);
  Result<std::unique_ptr<Fw102cWheel>> opened = openOver(uri);
  INFO((opened.ok() ? std::string() : opened.error().message));
  REQUIRE(opened.ok());
  CHECK(opened.value()->slotCount() == 6);
  CHECK(opened.value()->position().value() == 1);
}

TEST_CASE("FW102C: out-of-range slots never reach the wire", "[hal][fw102c]") {
  ScriptedDeviceLink* link = nullptr;
  auto w = openScripted(link);
  for (const int slot : {0, -1, 7, 12}) CHECK(w->select(slot, 100ms).error().code == ErrorCode::kOutOfRange);
  CHECK(link->written.empty());
}

TEST_CASE("FW102C: command errors, garbage, truncated, wrong-echo and late replies, the next call recovers",
          "[hal][fw102c]") {
  ScriptedDeviceLink* link = nullptr;
  auto w = openScripted(link);

  SECTION("Command error is a device error with the wheel's text") {
    link->script("pos=3\rCommand error CMD_ARG_INVALID\r> ");
    const Status s = w->select(3, 200ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kDeviceError);
    CHECK(s.error().message == "'pos=3': the wheel answered \"Command error CMD_ARG_INVALID\"");
  }
  SECTION("garbage position") {
    link->script("pos?\r9\r> ");
    const Result<int> r = w->position();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::kProtocol);
    CHECK(r.error().message == "'pos?': expected a slot 1…6, got \"9\"");
  }
  SECTION("truncated answer (no prompt)") {
    link->script("pos?\r3\r");
    const Result<int> r = w->position();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::kTimeout);
    CHECK(r.error().message.find("got \"3\\r\"") != std::string::npos);
  }
  SECTION("wrong echo") {
    link->script("pos=5\r> ");
    const Status s = w->select(2, 200ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kProtocol);
    CHECK(s.error().message.find("expected the echo \"pos=2\\r\"") != std::string::npos);
  }
  SECTION("a move that ends after the timeout: its late prompt is skipped before the next echo") {
    link->script("pos=2\r");
    link->script("> pos?\r2\r> ", 0ms);  // the owed prompt arrives first, then the pos? exchange
    const Status s = w->select(2, 50ms);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::kTimeout);
    CHECK(s.error().message.find("the wheel reports slot 2") != std::string::npos);
  }
  link->script("pos?\r1\r> ");
  CHECK(w->position().value() == 1);
}
