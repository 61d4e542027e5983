// test_rig_time.cpp — the in-process rig-time model against the simulator's own devices on a
// VirtualClock, against independent formulas, and against a whole plan run on a SimRig.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/rig.hpp"
#include "brrdf/sim/rig_time.hpp"
#include "brrdf/sim/turntable.hpp"
#include "brrdf/sim/varispec.hpp"

using namespace brrdf::sim;
using Catch::Matchers::Contains;

namespace {

void waitRigUntil(const VirtualClock& clock, double untilS) {
  while (clock.nowS() < untilS) std::this_thread::sleep_for(clock.wallDurationUntil(untilS));
}

/// VariSpec settle written independently: 50 ms + 150 ms · |Δλ| / 320 nm (defaults), capped.
double settleS(double deltaNm) { return 0.05 + 0.15 * std::min(std::abs(deltaNm) / 320.0, 1.0); }

/// Rest-to-rest trapezoid at 20 °/s, 40 °/s² written independently (ramps take 10° together).
double trapezoidS(double distanceDeg) {
  const double d = std::abs(distanceDeg);
  if (d >= 10.0) return 1.0 + (d - 10.0) / 20.0;
  return 2.0 * std::sqrt(d / 40.0);  // triangular: d = a·(t/2)²
}

/// The paper's bracket: 1 ms … 16.384 s, ×2, 15 exposures.
std::vector<double> paperBracketUs() {
  std::vector<double> us;
  for (int k = 0; k < 15; ++k) us.push_back(1000.0 * std::pow(2.0, k));
  return us;
}

}  // namespace

TEST_CASE("rig time: a move costs what the sim turntable's motion takes", "[sim][rig_time]") {
  const SimRigConfig config = SimRigConfig::defaults();
  VirtualClock clock(1000.0);
  Turntable table(clock, config.turntable);
  RigTimeLedger ledger(config);
  REQUIRE(ledger.angleDeg() == config.turntable.initialDeg);

  double expectedMotionS = 0.0;
  double from = config.turntable.initialDeg;
  for (const double beta : {70.0, 150.0, 145.0, 5.0, 5.0}) {
    waitRigUntil(clock, table.moveEndS());
    double startS = 0.0;
    double endS = 0.0;
    {
      VirtualClock::Freeze freeze(clock);  // start and end read at one rig instant
      startS = clock.nowS();
      REQUIRE(table.moveAbsolute(beta, 20.0, 40.0, 40.0));
      endS = std::max(table.moveEndS(), startS);
    }
    const double before = ledger.totalS();
    ledger.moveTo(beta);
    INFO("move " << from << "° → " << beta << "°");
    CHECK(ledger.totalS() - before == Approx(endS - startS).margin(1e-9));
    CHECK(ledger.totalS() - before == Approx(trapezoidS(beta - from)).margin(1e-9));
    expectedMotionS += trapezoidS(beta - from);
    from = beta;
  }
  CHECK(ledger.angleDeg() == 5.0);
  CHECK(ledger.breakdown().motionS == Approx(expectedMotionS));
  // 0→70: 4 s; 70→150: 4.5 s; 150→145: triangular 2·√(5/40) s; 145→5: 7.5 s; 5→5: nothing.
  CHECK(expectedMotionS == Approx(4.0 + 4.5 + 2.0 * std::sqrt(0.125) + 7.5));
  CHECK(ledger.breakdown().totalS() == ledger.breakdown().motionS);

  // A slower profile takes longer; limits are the drive's.
  RigTimeLedger slow(config, MotionProfile{10.0, 20.0});
  slow.moveTo(70.0);
  CHECK(slow.totalS() == Approx(Turntable::trapezoidDurationS(70.0, 10.0, 20.0, 20.0)));
  CHECK(slow.totalS() == Approx(7.5));
  CHECK_THROWS_AS(ledger.moveTo(171.0), std::invalid_argument);
  CHECK_THROWS_AS(ledger.moveTo(4.0), std::invalid_argument);
  CHECK_THROWS_AS(RigTimeLedger(config, MotionProfile{91.0, 40.0}), std::invalid_argument);
  CHECK_THROWS_AS(RigTimeLedger(config, MotionProfile{20.0, 0.0}), std::invalid_argument);
}

TEST_CASE("rig time: a wheel change costs Fw102c::moveTimeS, the shortest way round", "[sim][rig_time]") {
  // The default wheel's slot 6 is blank (the dark plate); put a 360 nm LED there to reach it.
  SimRigConfig config = SimRigConfig::defaults();
  config.leds.push_back({6, 360.0, 12.0, 3.0});
  config.validate();
  VirtualClock clock(1000.0);
  Fw102cConfig wc;
  wc.positionCount = config.wheel.slotCount;
  wc.initialPosition = config.wheel.openSlot;
  wc.slotTimeFastS = config.wheel.slotMoveSFast;
  wc.slotTimeSlowS = config.wheel.slotMoveSSlow;
  Fw102c wheel(clock, wc);
  RigTimeLedger ledger(config);
  REQUIRE(ledger.wheelSlot() == 1);

  const double oneSlotS = config.wheel.slotMoveSFast;  // speed mode 1: the HAL never changes it
  // 1 → 6 (360 nm LED) is one slot backwards; 6 → 1 (xenon) one slot forwards; 1 → 4 three.
  struct Step { double excitationNm; int slot; int slotsTravelled; };
  int at = 1;
  for (const Step step : {Step{360.0, 6, 1}, Step{500.0, 1, 1}, Step{390.0, 4, 3}, Step{370.0, 3, 1}}) {
    REQUIRE(config.slotForExcitation(step.excitationNm) == step.slot);
    // The sim wheel itself: `pos=N` is prompted when the move ends.
    double simS = 0.0;
    {
      VirtualClock::Freeze freeze(clock);
      const double now = clock.nowS();
      const AsciiReply reply = wheel.feed("pos=" + std::to_string(step.slot) + "\r");
      REQUIRE(reply.later == "> ");
      simS = reply.laterAtS - now;
    }
    waitRigUntil(clock, clock.busyUntilS() + 1e-3);
    REQUIRE(wheel.position() == step.slot);

    const RigTimeBreakdown before = ledger.breakdown();
    ledger.selectPair(step.excitationNm, 600.0);
    const double chargedS = ledger.breakdown().wheelS - before.wheelS;
    INFO("slot " << at << " → " << step.slot);
    CHECK(chargedS == Approx(wheel.moveTimeS(at, step.slot)));
    CHECK(chargedS == Approx(simS).margin(1e-9));
    CHECK(chargedS == Approx(step.slotsTravelled * oneSlotS));
    CHECK(ledger.wheelSlot() == step.slot);
    at = step.slot;
  }
  CHECK(ledger.breakdown().wheelS == Approx(6 * oneSlotS));
}

TEST_CASE("rig time: filter settles are VariSpec::settleTimeS of the change", "[sim][rig_time]") {
  const SimRigConfig config = SimRigConfig::defaults();
  VirtualClock clock(1000.0);
  VariSpecConfig vc;
  vc.minNm = config.illuminationFilter.minNm;
  vc.maxNm = config.illuminationFilter.maxNm;
  vc.settleMinS = config.illuminationFilter.settleMinS;
  vc.settleMaxS = config.illuminationFilter.settleMaxS;
  VariSpec filter(clock, vc);
  filter.feed("I1\r");
  waitRigUntil(clock, filter.busyUntilS());

  RigTimeLedger ledger(config);
  REQUIRE(ledger.illuminationNm() == filter.wavelengthNm());  // both start at the power-up 550 nm
  REQUIRE(ledger.detectionNm() == 550.0);

  SECTION("sequential: illumination then detection") {
    // The real filter's busy interval for 550 → 600 nm.
    double simS = 0.0;
    {
      VirtualClock::Freeze freeze(clock);
      const double now = clock.nowS();
      filter.feed("W 600\r");
      simS = filter.busyUntilS() - now;
    }
    ledger.selectPair(600.0, 650.0);  // Δλi = 50 nm, Δλo = 100 nm
    CHECK(simS == Approx(filter.settleTimeS(50.0)));
    CHECK(ledger.breakdown().filterSettleS == Approx(filter.settleTimeS(50.0) + filter.settleTimeS(100.0)));
    CHECK(ledger.breakdown().filterSettleS == Approx(settleS(50.0) + settleS(100.0)));
    CHECK(ledger.breakdown().wheelS == 0.0);  // xenon: the wheel stays at the open slot

    // Nothing changes: nothing is charged.
    const double before = ledger.totalS();
    ledger.selectPair(600.0, 650.0);
    CHECK(ledger.totalS() == before);
    // Only the detection filter changes.
    ledger.selectPair(600.0, 720.0);
    CHECK(ledger.totalS() - before == Approx(settleS(70.0)));
    // A full-range jump costs settleMaxS.
    const double before2 = ledger.totalS();
    ledger.selectPair(600.0, 400.0);
    ledger.selectPair(720.0, 720.0);
    CHECK(ledger.totalS() - before2 == Approx(settleS(320.0) + settleS(120.0) + settleS(320.0)));
    CHECK(settleS(320.0) == Approx(config.detectionFilter.settleMaxS));
  }

  SECTION("concurrent: the longer of the two") {
    RigTimeLedger both(config, {}, FilterSettling::kConcurrent);
    both.selectPair(600.0, 650.0);
    CHECK(both.breakdown().filterSettleS == Approx(settleS(100.0)));
    both.selectPair(400.0, 660.0);
    CHECK(both.breakdown().filterSettleS == Approx(settleS(100.0) + settleS(200.0)));
  }

  SECTION("an LED pair moves the wheel but does not tune the illumination filter") {
    ledger.selectPair(380.0, 500.0);  // 380 nm: below the filter, the LED in slot 2
    CHECK(ledger.wheelSlot() == 2);
    CHECK(ledger.breakdown().wheelS == Approx(config.wheel.slotMoveSFast));
    CHECK(ledger.breakdown().filterSettleS == Approx(settleS(50.0)));  // detection 550 → 500 only
    CHECK(ledger.illuminationNm() == 550.0);
    CHECK(ledger.detectionNm() == 500.0);
    // Back to xenon at 560 nm: the wheel back, the illumination filter 550 → 560.
    ledger.selectPair(560.0, 600.0);
    CHECK(ledger.wheelSlot() == 1);
    CHECK(ledger.breakdown().wheelS == Approx(2 * config.wheel.slotMoveSFast));
    CHECK(ledger.breakdown().filterSettleS == Approx(settleS(50.0) + settleS(10.0) + settleS(100.0)));
  }

  SECTION("impossible pairs throw, naming the wavelength, and charge nothing") {
    CHECK_THROWS_AS(ledger.selectPair(300.0, 500.0), RigConfigError);
    CHECK_THROWS_WITH(ledger.selectPair(300.0, 500.0), Contains("300 nm"));
    CHECK_THROWS_WITH(ledger.selectPair(375.0, 500.0), Contains("375 nm"));  // between LEDs
    CHECK_THROWS_WITH(ledger.selectPair(500.0, 800.0), Contains("800 nm") && Contains("detection"));
    CHECK(ledger.totalS() == 0.0);
    CHECK(ledger.wheelSlot() == 1);
  }
}

TEST_CASE("rig time: the paper's HDR bracket", "[sim][rig_time]") {
  const SimRigConfig config = SimRigConfig::defaults();
  const std::vector<double> bracket = paperBracketUs();
  REQUIRE(bracket.size() == 15);
  REQUIRE(bracket.back() == 16384000.0);
  const double readoutS = config.sensor.readoutS;
  // 1 ms · (2¹⁵ − 1) = 32.767 s of exposure.
  CHECK(bracketTimeS(config, bracket) == Approx(32.767 + 15 * readoutS).epsilon(1e-12));
  CHECK(bracketTimeS(config, bracket) == Approx(32.767 + 15 * 0.35).epsilon(1e-12));

  RigTimeLedger ledger(config);
  for (const double us : bracket) ledger.expose(us);
  CHECK(ledger.breakdown().exposureS == Approx(32.767).epsilon(1e-12));
  CHECK(ledger.breakdown().readoutS == Approx(15 * readoutS).epsilon(1e-12));
  CHECK(ledger.totalS() == Approx(bracketTimeS(config, bracket)).epsilon(1e-12));
  for (const double us : bracket) ledger.darkFrame(us);
  CHECK(ledger.breakdown().darkS == Approx(bracketTimeS(config, bracket)).epsilon(1e-12));
  CHECK(ledger.breakdown().exposureS == Approx(32.767).epsilon(1e-12));  // darks booked apart

  SimRigConfig slowReadout = config;
  slowReadout.sensor.readoutS = 1.0;
  CHECK(bracketTimeS(slowReadout, bracket) == Approx(32.767 + 15.0).epsilon(1e-12));
  CHECK(bracketTimeS(config, std::vector<double>{}) == 0.0);
  const std::vector<double> bad{1000.0, -1.0};
  CHECK_THROWS_AS(bracketTimeS(config, bad), std::invalid_argument);
  CHECK_THROWS_AS(ledger.expose(0.0), std::invalid_argument);
}

TEST_CASE("rig time: a small plan sums to its components", "[sim][rig_time]") {
  const SimRigConfig config = SimRigConfig::defaults();
  const std::vector<double> angles{5.0, 70.0, 150.0};
  struct Pair { double inNm, outNm; };
  const std::vector<Pair> pairs{{380.0, 500.0}, {450.0, 500.0}, {450.0, 550.0}, {600.0, 650.0}};
  const std::vector<double> bracket{1000.0, 4000.0, 16000.0};

  RigTimeLedger ledger(config);
  for (const double us : bracket) ledger.darkFrame(us);
  for (const double beta : angles) {
    ledger.moveTo(beta);
    for (const Pair& p : pairs) {
      ledger.selectPair(p.inNm, p.outNm);
      for (const double us : bracket) ledger.expose(us);
    }
  }

  // By hand. Motion: 0→5 (triangular), 5→70, 70→150.
  const double motionS = 2.0 * std::sqrt(5.0 / 40.0) + (1.0 + 55.0 / 20.0) + (1.0 + 70.0 / 20.0);
  // Wheel per angle: 1→2 (LED 380), 2→1 (xenon): two single-slot moves.
  const double wheelS = 3 * 2 * config.wheel.slotMoveSFast;
  // Settles. Start: ill 550, det 550.
  // Angle 1: (380,500): det 550→500 | (450,500): ill 550→450 | (450,550): det 500→550 |
  //          (600,650): ill 450→600, det 550→650.
  // Angles 2, 3: (380,500): det 650→500 (ill stays 600) | (450,500): ill 600→450 |
  //          (450,550): det 500→550 | (600,650): ill 450→600, det 550→650.
  const double first = settleS(50) + settleS(100) + settleS(50) + settleS(150) + settleS(100);
  const double later = settleS(150) + settleS(150) + settleS(50) + settleS(150) + settleS(100);
  const double settleTotalS = first + 2 * later;
  const double bracketExposureS = 0.021;
  const double frames = 3.0 * 4.0 * 3.0;

  const RigTimeBreakdown& b = ledger.breakdown();
  CHECK(b.motionS == Approx(motionS));
  CHECK(b.wheelS == Approx(wheelS));
  CHECK(b.filterSettleS == Approx(settleTotalS));
  CHECK(b.exposureS == Approx(3 * 4 * bracketExposureS));
  CHECK(b.readoutS == Approx(frames * config.sensor.readoutS));
  CHECK(b.darkS == Approx(bracketTimeS(config, bracket)));
  CHECK(b.totalS() == Approx(b.motionS + b.wheelS + b.filterSettleS + b.exposureS + b.readoutS + b.darkS));
  CHECK(ledger.totalS() == Approx(motionS + wheelS + settleTotalS + 12 * bracketTimeS(config, bracket) +
                                  bracketTimeS(config, bracket)));

  // Breakdowns add up component by component.
  RigTimeBreakdown twice = b;
  twice += b;
  CHECK(twice.totalS() == Approx(2 * b.totalS()));
  CHECK((b + b).filterSettleS == Approx(2 * b.filterSettleS));
}

TEST_CASE("rig time: the model matches a plan run on the simulator's clock", "[sim][rig_time]") {
  SimRigOptions options;
  options.config = SimRigConfig::defaults().withResolution(68, 52);
  options.timeScale = 1000.0;
  options.serveTcp = false;
  options.servePtys = false;
  options.serveCamera = false;
  SimRig rig(loadMaterial("spectralon", BRRDF_MATERIALS_DIR), options);
  VirtualClock& clock = rig.clock();
  rig.illuminationFilter().feed("I1\r");
  rig.detectionFilter().feed("I1\r");
  waitRigUntil(clock, clock.busyUntilS());

  const std::vector<double> bracket{2000.0, 8000.0, 32000.0, 128000.0};
  struct Pair { double inNm, outNm; };
  const std::vector<Pair> pairs{{380.0, 460.0}, {420.0, 460.0}, {420.0, 540.0}, {700.0, 700.0}};
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(68 * 52));
  std::uint64_t frameIndex = 0;
  RigTimeLedger ledger(options.config);

  // Every step as a run engine does it: command, then wait until the device is done. Each
  // step's busy interval is read on a frozen clock (what the device declared), and the whole
  // plan's rig time on the running clock (which adds the test's own think time at 1×).
  double declaredS = 0.0;
  const auto step = [&](const auto& command) {
    {
      VirtualClock::Freeze freeze(clock);
      const double now = clock.nowS();
      command();
      declaredS += std::max(clock.busyUntilS() - now, 0.0);
    }
    waitRigUntil(clock, clock.busyUntilS());
  };
  const double startS = clock.nowS();
  for (const double beta : {30.0, 100.0, 20.0}) {
    step([&] { REQUIRE(rig.turntable().moveAbsolute(beta, 20.0, 40.0, 40.0)); });
    ledger.moveTo(beta);
    for (const Pair& p : pairs) {
      const int slot = options.config.slotForExcitation(p.inNm);
      if (slot != rig.wheel().position()) step([&] { rig.wheel().feed("pos=" + std::to_string(slot) + "\r"); });
      if (slot == options.config.wheel.openSlot && rig.illuminationFilter().wavelengthNm() != p.inNm)
        step([&] { rig.illuminationFilter().feed("W " + std::to_string(p.inNm) + "\r"); });
      if (rig.detectionFilter().wavelengthNm() != p.outNm)
        step([&] { rig.detectionFilter().feed("W " + std::to_string(p.outNm) + "\r"); });
      ledger.selectPair(p.inNm, p.outNm);
      for (const double us : bracket) {
        step([&] { rig.exposeAndRender(us, frameIndex++, frame); });
        ledger.expose(us);
      }
    }
  }
  const double measuredS = clock.nowS() - startS;
  INFO("simulator: declared " << declaredS << " s, elapsed " << measuredS << " s; model " << ledger.totalS() << " s");
  CHECK(rig.wheel().position() == 1);
  CHECK(rig.turntable().positionDeg() == Approx(20.0));
  CHECK(rig.illuminationFilter().wavelengthNm() == 700.0);
  CHECK(declaredS == Approx(ledger.totalS()).epsilon(1e-9));
  // The running clock adds only the test's think time between steps.
  CHECK(measuredS >= ledger.totalS() - 1e-6);
  CHECK(measuredS - ledger.totalS() < 0.5);
  CHECK(ledger.totalS() > 20.0);  // the plan is not trivial: ~11 s of motion alone
}
