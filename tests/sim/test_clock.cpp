// test_clock.cpp — rig time runs scaled while busy and 1× while idle, and adds up; a stepped
// clock runs only by declared device activity, each finished when a client waits or looks.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <span>
#include <thread>
#include <vector>

#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/modbus_server.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_model.hpp"
#include "brrdf/sim/rig_time.hpp"
#include "brrdf/sim/turntable.hpp"
#include "brrdf/sim/varispec.hpp"

using brrdf::sim::VirtualClock;
using namespace std::chrono_literals;

TEST_CASE("busy rig time runs at the time scale, idle time at 1x", "[sim][clock]") {
  VirtualClock clock(1000.0);
  const auto wallStart = VirtualClock::WallClock::now();
  const double start = clock.nowS();
  clock.busyUntil(start + 5.0);  // a 5 s move: 5 ms of wall time at 1000×
  const auto wall = clock.wallDurationUntil(start + 5.0);
  CHECK(wall <= 5ms);
  CHECK(wall > 4ms);
  std::this_thread::sleep_for(20ms);
  const double elapsed = clock.nowS() - start;
  const double wallS = std::chrono::duration<double>(VirtualClock::WallClock::now() - wallStart).count();
  // However long the sleep really took: 5 ms of it were busy (→ 5 s), the rest idle at 1×.
  CHECK(elapsed == Approx(5.0 + (wallS - 0.005)).margin(0.02));
  CHECK(clock.busyUntilS() == Approx(start + 5.0));
}

TEST_CASE("overlapping busy intervals do not add up", "[sim][clock]") {
  VirtualClock clock(1e6);
  const double start = clock.nowS();
  clock.busyUntil(start + 2.0);  // filter settle
  clock.busyUntil(start + 1.0);  // shorter, overlapping: no effect
  CHECK(clock.busyUntilS() == Approx(start + 2.0));
  CHECK_THROWS_AS(VirtualClock(0.5), std::invalid_argument);
}

TEST_CASE("frozen wall time is no rig time", "[sim][clock]") {
  VirtualClock clock(1000.0);
  const double start = clock.nowS();
  clock.busyUntil(start + 100.0);
  double during = 0.0;
  {
    VirtualClock::Freeze freeze(clock);
    during = clock.nowS();
    std::this_thread::sleep_for(30ms);  // at 1000× this would be 30 s of busy rig time
    CHECK(clock.nowS() == during);
  }
  CHECK(during - start < 5.0);          // only what passed before the freeze
  CHECK(clock.nowS() - during < 5.0);   // and nothing of the 30 ms inside it
}

// --- stepped --------------------------------------------------------------------------------

namespace {

using namespace brrdf::sim;

void write32(TurntableRegisterMap& drive, std::uint16_t address, std::int32_t value) {
  const auto v = static_cast<std::uint32_t>(value);
  const std::uint16_t regs[2] = {static_cast<std::uint16_t>(v >> 16), static_cast<std::uint16_t>(v & 0xffffu)};
  REQUIRE(drive.write(address, regs) == 0);
}

std::uint32_t read32(const TurntableRegisterMap& drive, std::uint16_t address) {
  std::uint16_t regs[2] = {0, 0};
  REQUIRE(drive.read(address, regs) == 0);
  return (std::uint32_t{regs[0]} << 16) | regs[1];
}

/// A move over the register map as the Modbus driver commands it (one direct-data write, the
/// trigger), then status polls until IN-POS without MOVE; returns how many polls it took.
int moveAndPoll(TurntableRegisterMap& drive, double targetDeg) {
  write32(drive, az_reg::kOperationType, 1);
  write32(drive, az_reg::kTargetPosition, static_cast<std::int32_t>(std::lround(targetDeg * 100.0)));
  write32(drive, az_reg::kSpeed, 2000);  // 20 °/s
  write32(drive, az_reg::kAccel, 4000);  // 40 °/s²
  write32(drive, az_reg::kDecel, 4000);
  write32(drive, az_reg::kTrigger, 1);
  for (int polls = 1; polls <= 1000; ++polls) {
    const std::uint32_t status = read32(drive, az_reg::kOutputStatus);
    if ((status & az_bit::kInPos) && !(status & az_bit::kMove)) return polls;
  }
  FAIL("the move never ended");
  return -1;
}

}  // namespace

TEST_CASE("a stepped clock runs only by declared activity, never by the wall", "[sim][clock]") {
  VirtualClock clock = VirtualClock::stepped();
  CHECK(clock.isStepped());
  CHECK(clock.nowS() == 0.0);
  std::this_thread::sleep_for(5ms);
  CHECK(clock.nowS() == 0.0);  // the wall is no rig time

  clock.busyUntil(2.5);        // a device declares an activity …
  CHECK(clock.nowS() == 0.0);  // … which has not been waited for or looked at yet
  CHECK(clock.wallDurationUntil(1.0) == VirtualClock::WallClock::duration::zero());  // a wait costs no wall
  CHECK(clock.nowS() == 1.0);  // and is done when it returns
  clock.observe(2.5);          // a client looks at the device: it has finished
  CHECK(clock.nowS() == 2.5);
  clock.observe(1.0);          // an activity long over: nothing happens
  CHECK(clock.nowS() == 2.5);
  // Nothing runs past what the devices declared: time nobody was busy for does not pass.
  CHECK(clock.wallDurationUntil(10.0) == VirtualClock::WallClock::duration::zero());
  clock.observe(10.0);
  CHECK(clock.nowS() == 2.5);
  {
    VirtualClock::Freeze freeze(clock);  // nothing to stop
    std::this_thread::sleep_for(2ms);
  }
  CHECK(clock.nowS() == 2.5);

  // A scaled clock ignores observations: there the wall decides what a poll sees.
  VirtualClock scaled(1000.0);
  scaled.busyUntil(scaled.nowS() + 100.0);
  scaled.observe(scaled.busyUntilS());
  CHECK(scaled.nowS() < 50.0);
  CHECK_FALSE(scaled.isStepped());
  CHECK(std::string(toString(ClockMode::kStepped)) == "stepped");
}

TEST_CASE("a stepped clock: activities of different devices overlap, each observation ends only its own",
          "[sim][clock]") {
  VirtualClock clock = VirtualClock::stepped();
  clock.busyUntil(3.0);  // the table moves for 3 s …
  clock.busyUntil(0.2);  // … while a filter settles for 0.2 s, both commanded at 0
  clock.observe(0.2);    // the filter is polled: settled
  CHECK(clock.nowS() == 0.2);
  clock.observe(3.0);    // then the table: in position
  CHECK(clock.nowS() == 3.0);  // 3 s in all, not 3.2
}

TEST_CASE("a stepped clock: a move polled over the register map ends at the first poll, at its planned end",
          "[sim][clock]") {
  VirtualClock clock = VirtualClock::stepped();
  Turntable table(clock, SimRigConfig::defaults().turntable);
  TurntableRegisterMap drive(table);
  CHECK(moveAndPoll(drive, 42.35) == 1);
  // The planned end (the model sums its segments; trapezoidDurationS the same terms in another order).
  CHECK(clock.nowS() == Approx(Turntable::trapezoidDurationS(42.35, 20.0, 40.0, 40.0)).margin(1e-12));
  CHECK(clock.nowS() == table.moveEndS());
  CHECK(table.positionDeg() == 42.35);  // exactly where it was sent: the feedback a frame sees
  CHECK(static_cast<std::int32_t>(read32(drive, az_reg::kFeedbackPosition)) == 4235);
  CHECK(read32(drive, az_reg::kRigTimeMs) == static_cast<std::uint32_t>(std::llround(clock.nowS() * 1000.0)));
  // However long the client takes before the next command, no rig time passes.
  std::this_thread::sleep_for(5ms);
  const double before = clock.nowS();
  CHECK(moveAndPoll(drive, 40.0) == 1);
  CHECK(clock.nowS() - before == Approx(Turntable::trapezoidDurationS(2.35, 20.0, 40.0, 40.0)).margin(1e-12));
}

TEST_CASE("a stepped clock: waited-for operations take exactly what the rig-time ledger charges", "[sim][clock]") {
  const SimRigConfig config = SimRigConfig::defaults();
  VirtualClock clock = VirtualClock::stepped();
  Turntable table(clock, config.turntable);
  TurntableRegisterMap drive(table);
  VariSpec illumination(clock, variSpecConfigFor(config.illuminationFilter, kIlluminationFilterSerial));
  VariSpec detection(clock, variSpecConfigFor(config.detectionFilter, kDetectionFilterSerial));
  Fw102c wheel(clock, fw102cConfigFor(config.wheel));
  // A filter as its server feeds it: observed before every chunk of bytes.
  const auto feed = [&](VariSpec& filter, std::string_view bytes) {
    clock.observe(filter.busyUntilS());
    return filter.feed(bytes);
  };
  const auto tune = [&](VariSpec& filter, double nm) {
    char command[32];
    std::snprintf(command, sizeof command, "W %.3f\r", nm);
    feed(filter, command);
    CHECK(feed(filter, "!") == "!>");  // the first poll finds it settled
  };
  // The wheel as its server pumps it: the prompt due at the move's end is waited for.
  const auto select = [&](int slot) {
    AsciiReply reply = wheel.feed("pos=" + std::to_string(slot) + "\r");
    REQUIRE_FALSE(reply.later.empty());
    CHECK(clock.wallDurationUntil(reply.laterAtS) == VirtualClock::WallClock::duration::zero());
    wheel.feed({});
    CHECK(wheel.position() == slot);
  };
  // A frame as the camera books it (RigModel::exposeAndRender without the pixels).
  const auto expose = [&](double exposureUs) {
    const double readyS = clock.nowS() + exposureUs * 1e-6 + config.sensor.readoutS;
    clock.busyUntil(readyS);
    static_cast<void>(clock.wallDurationUntil(readyS));
  };

  feed(illumination, "I1\r");
  CHECK(feed(illumination, "!") == "!>");
  feed(detection, "I1\r");
  CHECK(feed(detection, "!") == "!>");
  CHECK(clock.nowS() == 2.0);  // the two initialisations, one after the other (not in the ledger)

  RigTimeLedger ledger(config);
  const double startS = clock.nowS();
  CHECK(moveAndPoll(drive, 42.35) == 1);
  ledger.moveTo(42.35);
  select(2);  // the 380 nm LED: no illumination filter
  tune(detection, 480.0);
  ledger.selectPair(380.0, 480.0);
  for (const double us : {2000.0, 20000.0, 200000.0}) {
    expose(us);
    ledger.expose(us);
  }
  select(1);  // xenon through the illumination filter
  tune(illumination, 460.0);
  tune(detection, 540.0);
  ledger.selectPair(460.0, 540.0);
  expose(50000.0);
  ledger.expose(50000.0);
  CHECK(moveAndPoll(drive, 120.0) == 1);
  ledger.moveTo(120.0);
  expose(50000.0);
  ledger.expose(50000.0);
  INFO("stepped clock " << clock.nowS() - startS << " s, ledger " << ledger.totalS() << " s");
  CHECK(std::abs((clock.nowS() - startS) - ledger.totalS()) <= 1e-9);
  CHECK(ledger.totalS() > 7.0);  // ~6.4 s of motion alone: not trivial
}
