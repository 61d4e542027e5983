// test_turntable.cpp — the stage's trapezoidal kinematics on rig time, limits, homing, stop, alarms.
#include <catch2/catch.hpp>

#include <cmath>
#include <thread>

#include "brrdf/sim/turntable.hpp"

using brrdf::sim::Turntable;
using brrdf::sim::TurntableConfig;
using brrdf::sim::VirtualClock;
namespace ta = brrdf::sim::turntable_alarm;

namespace {

/// Rest-to-rest trapezoid position after tS, written independently of the model.
double trapezoidPosition(double d, double v, double a, double dcl, double tS) {
  double peak = v;
  if (v * v / (2 * a) + v * v / (2 * dcl) > d) peak = std::sqrt(2 * d * a * dcl / (a + dcl));
  const double ta = peak / a;
  const double td = peak / dcl;
  const double tc = (d - peak * peak / (2 * a) - peak * peak / (2 * dcl)) / peak;
  if (tS <= 0) return 0;
  if (tS < ta) return 0.5 * a * tS * tS;
  if (tS < ta + tc) return peak * peak / (2 * a) + peak * (tS - ta);
  const double t3 = tS - ta - tc;
  if (t3 < td) return peak * peak / (2 * a) + peak * tc + peak * t3 - 0.5 * dcl * t3 * t3;
  return d;
}

void waitRigUntil(const VirtualClock& clock, double untilS) {
  while (clock.nowS() < untilS) std::this_thread::sleep_for(clock.wallDurationUntil(untilS));
}

}  // namespace

TEST_CASE("trapezoid duration: cruise and triangular profiles", "[sim][turntable]") {
  // 90° at 10°/s with 20°/s² ramps: 0.5 s up (2.5°), 8.5 s cruise (85°), 0.5 s down (2.5°).
  CHECK(Turntable::trapezoidDurationS(90.0, 10.0, 20.0, 20.0) == Approx(9.5));
  // Asymmetric ramps: 1 s up (5°), 0.25 s down (1.25°), 83.75° cruising.
  CHECK(Turntable::trapezoidDurationS(90.0, 10.0, 10.0, 40.0) == Approx(1.0 + 0.25 + 8.375));
  // 1° never reaches 10°/s: peak √20 °/s, up and down in 2·√20/20 s.
  CHECK(Turntable::trapezoidDurationS(1.0, 10.0, 20.0, 20.0) == Approx(2.0 * std::sqrt(20.0) / 20.0));
  CHECK(Turntable::trapezoidDurationS(0.0, 10.0, 20.0, 20.0) == 0.0);
}

TEST_CASE("a move follows the trapezoid on rig time and ends at the target", "[sim][turntable]") {
  VirtualClock clock(100.0);
  Turntable table(clock, TurntableConfig{});
  const double t0 = clock.nowS();
  REQUIRE(table.moveAbsolute(90.0, 10.0, 20.0, 20.0));
  const double start = table.moveEndS() - 9.5;
  CHECK(start == Approx(t0).margin(0.01));
  CHECK(table.moving());
  CHECK(clock.busyUntilS() == Approx(table.moveEndS()));
  // Sample the position a few times: it lies between the formula at the times around the read.
  for (int i = 0; i < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
    const double before = clock.nowS() - start;
    const double x = table.positionDeg();
    const double after = clock.nowS() - start;
    CHECK(x >= trapezoidPosition(90.0, 10.0, 20.0, 20.0, before) - 1e-6);
    CHECK(x <= trapezoidPosition(90.0, 10.0, 20.0, 20.0, after) + 1e-6);
  }
  waitRigUntil(clock, table.moveEndS());
  CHECK_FALSE(table.moving());
  CHECK(table.positionDeg() == 90.0);
  CHECK(table.velocityDegS() == 0.0);
  CHECK(clock.nowS() - t0 >= 9.5);
}

TEST_CASE("homing goes to 0 at the home speed, ignoring the soft limits", "[sim][turntable]") {
  VirtualClock clock(1000.0);
  TurntableConfig cfg;
  cfg.initialDeg = 45.0;
  cfg.homeSpeedDegS = 15.0;
  cfg.homeAccelDegS2 = 30.0;
  Turntable table(clock, cfg);
  const double before = clock.nowS();
  REQUIRE(table.home());
  const double after = clock.nowS();
  CHECK_FALSE(table.homed());
  // The move starts somewhere in [before, after] of rig time, however slow this machine is.
  const double expected = Turntable::trapezoidDurationS(45.0, 15.0, 30.0, 30.0);
  CHECK(table.moveEndS() >= before + expected - 1e-9);
  CHECK(table.moveEndS() <= after + expected + 1e-9);
  waitRigUntil(clock, table.moveEndS());
  CHECK(table.positionDeg() == 0.0);
  CHECK(table.homed());
  REQUIRE(table.moveAbsolute(10.0, 20.0, 40.0, 40.0));
  CHECK_FALSE(table.homed());
}

TEST_CASE("a target beyond the software limits raises software overtravel", "[sim][turntable]") {
  VirtualClock clock(1000.0);
  Turntable table(clock, TurntableConfig{});
  CHECK_FALSE(table.moveAbsolute(175.0, 10.0, 20.0, 20.0));
  CHECK(table.alarmCode() == ta::kSoftwareOvertravel);
  CHECK_FALSE(table.moving());
  CHECK(table.positionDeg() == 0.0);
  // Refused while the alarm is present, accepted after ALM-RST.
  CHECK_FALSE(table.moveAbsolute(90.0, 10.0, 20.0, 20.0));
  CHECK(table.alarmCode() == ta::kSoftwareOvertravel);
  table.resetAlarm();
  CHECK(table.alarmCode() == ta::kNone);
  CHECK(table.moveAbsolute(90.0, 10.0, 20.0, 20.0));
  CHECK_FALSE(table.moveAbsolute(4.99, 10.0, 20.0, 20.0));  // below 5°
}

TEST_CASE("bad operation data raises an operation data error", "[sim][turntable]") {
  VirtualClock clock(1000.0);
  Turntable table(clock, TurntableConfig{});
  CHECK_FALSE(table.moveAbsolute(90.0, 0.0, 20.0, 20.0));
  CHECK(table.alarmCode() == ta::kOperationDataError);
  table.resetAlarm();
  CHECK_FALSE(table.moveAbsolute(90.0, 10.0, -1.0, 20.0));
  CHECK(table.alarmCode() == ta::kOperationDataError);
  table.resetAlarm();
  CHECK_FALSE(table.moveAbsolute(90.0, 1000.0, 20.0, 20.0));  // over maxSpeedDegS
}

TEST_CASE("stop decelerates short of the target, an alarm freezes the stage", "[sim][turntable]") {
  VirtualClock clock(100.0);
  Turntable table(clock, TurntableConfig{});
  REQUIRE(table.moveAbsolute(160.0, 2.0, 20.0, 5.0));  // 80 s of rig time
  const double plannedEnd = table.moveEndS();
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // ~3 s rig: cruising at 2°/s
  table.stop();
  CHECK(table.moveEndS() < plannedEnd);
  CHECK(table.moveEndS() - clock.nowS() <= 2.0 / 5.0 + 1e-6);  // v/decel at most
  waitRigUntil(clock, table.moveEndS());
  const double stopped = table.positionDeg();
  CHECK(stopped > 1.0);
  CHECK(stopped < 160.0);
  CHECK_FALSE(table.moving());

  REQUIRE(table.moveAbsolute(5.0, 10.0, 20.0, 20.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  table.raiseAlarm(0x30);  // overload, injected
  const double frozen = table.positionDeg();
  CHECK_FALSE(table.moving());
  CHECK(table.alarmCode() == 0x30);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  CHECK(table.positionDeg() == frozen);
}

TEST_CASE("a new move during a move decelerates to rest, then goes", "[sim][turntable]") {
  VirtualClock clock(100.0);
  Turntable table(clock, TurntableConfig{});
  REQUIRE(table.moveAbsolute(100.0, 10.0, 20.0, 20.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  REQUIRE(table.moveAbsolute(20.0, 10.0, 20.0, 20.0));
  waitRigUntil(clock, table.moveEndS());
  CHECK(table.positionDeg() == 20.0);
}

TEST_CASE("mechanical faults: the table stands off its encoder as each fault says", "[sim][turntable]") {
  using brrdf::sim::TurntableFaults;
  VirtualClock clock(1e6);
  Turntable table(clock);
  const auto moveTo = [&](double deg) {
    REQUIRE(table.moveAbsolute(deg, 90.0, 360.0, 360.0));
    waitRigUntil(clock, table.moveEndS());
  };
  const auto home = [&] {
    REQUIRE(table.home());
    waitRigUntil(clock, table.moveEndS());
  };
  SECTION("none: the table is where the encoder is") {
    moveTo(30.0);
    CHECK(table.loadPositionDeg() == table.positionDeg());
  }
  SECTION("offset: everywhere, and homing keeps it") {
    table.setFaults({.offsetDeg = 0.3});
    moveTo(30.0);
    CHECK(table.positionDeg() == 30.0);
    CHECK(table.loadPositionDeg() == Approx(30.3));
    home();
    moveTo(50.0);
    CHECK(table.loadPositionDeg() == Approx(50.3));
  }
  SECTION("slip at an angle: only the move there slips, until the next homing; one-shot") {
    table.setFaults({.slipDeg = 0.3, .slipAtDeg = 50.0});
    moveTo(30.0);
    CHECK(table.loadPositionDeg() == Approx(30.0));
    moveTo(50.0);
    CHECK(table.positionDeg() == 50.0);
    CHECK(table.loadPositionDeg() == Approx(50.3));
    moveTo(70.0);
    CHECK(table.loadPositionDeg() == Approx(70.3));  // lost steps stay lost
    home();
    moveTo(50.0);
    CHECK(table.loadPositionDeg() == Approx(50.0));  // re-referenced, and not armed again
  }
  SECTION("backlash: after a move down the table trails; a move up or a homing takes it up") {
    table.setFaults({.backlashDeg = 0.2});
    moveTo(80.0);
    CHECK(table.loadPositionDeg() == Approx(80.0));
    moveTo(50.0);
    CHECK(table.loadPositionDeg() == Approx(49.8));
    moveTo(60.0);
    CHECK(table.loadPositionDeg() == Approx(60.0));
    moveTo(40.0);
    home();
    moveTo(40.0);
    CHECK(table.loadPositionDeg() == Approx(40.0));
  }
}
