// test_rig_time_model.cpp — the plan estimate and the simulator's clock charge the same rig time:
// random plans walked step by step with acquisition's stepTimeS and with brrdf-sim's
// RigTimeLedger (the simulator's own device models) agree to 1e-9 relative.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "brrdf/acquisition/plan.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_time.hpp"

using namespace brrdf;
using namespace brrdf::acquisition;

namespace {

/// The simulator's rig as a plan sees it.
RigLimits limitsOf(const sim::SimRigConfig& c) {
  RigLimits r;
  r.illuminationMinNm = c.illuminationFilter.minNm, r.illuminationMaxNm = c.illuminationFilter.maxNm;
  r.detectionMinNm = c.detectionFilter.minNm, r.detectionMaxNm = c.detectionFilter.maxNm;
  r.minDeg = c.turntable.minDeg, r.maxDeg = c.turntable.maxDeg;
  r.openSlot = c.wheel.openSlot;
  r.slotCount = c.wheel.slotCount;
  for (const sim::LedConfig& led : c.leds) r.leds.push_back(hal::LedSlot{led.slot, led.peakNm});
  return r;
}

/// Its devices' timing as the estimate's TimingModel (the HAL's motion profile: 20 °/s, 40 °/s²).
TimingModel timingOf(const sim::SimRigConfig& c) {
  TimingModel t;
  t.speedDegPerS = 20.0, t.accelDegPerS2 = 40.0;
  t.filterSettleMinS = c.detectionFilter.settleMinS, t.filterSettleMaxS = c.detectionFilter.settleMaxS;
  t.filterSpanNm = c.detectionFilter.maxNm - c.detectionFilter.minNm;
  t.wheelSlotS = c.wheel.slotMoveSFast;
  t.readoutS = c.sensor.readoutS;
  return t;
}

}  // namespace

TEST_CASE("the plan estimate charges what the simulator's clock charges, on random plans", "[acquisition][rig-time]") {
  const sim::SimRigConfig config = sim::SimRigConfig::defaults();
  REQUIRE(config.illuminationFilter.minNm == config.detectionFilter.minNm);
  REQUIRE(config.illuminationFilter.maxNm == config.detectionFilter.maxNm);
  REQUIRE(config.illuminationFilter.settleMaxS == config.detectionFilter.settleMaxS);
  const RigLimits limits = limitsOf(config);
  const TimingModel timing = timingOf(config);
  const PairSet pairs = pairSetOf(GridSpec{});
  std::mt19937_64 random(20101);
  std::uniform_real_distribution<double> angle(limits.minDeg, std::min(limits.maxDeg, 170.0));
  std::uniform_int_distribution<std::size_t> pairIndex(0, pairs.size() - 1);
  std::uniform_int_distribution<int> count(1, 6);
  const std::vector<double> ladder = paperFixedBracket().exposuresUs;
  std::uniform_int_distribution<std::size_t> rung(0, ladder.size() - 1);

  for (int plan = 0; plan < 40; ++plan) {
    sim::RigTimeLedger ledger(config);
    RigState state;
    state.turntableDeg = ledger.angleDeg();
    state.illuminationNm = ledger.illuminationNm();
    state.detectionNm = ledger.detectionNm();
    state.wheelSlot = ledger.wheelSlot();
    double estimateS = 0.0;
    const int angles = count(random);
    for (int a = 0; a < angles; ++a) {
      // Angles as a user types them (0.01° resolution), and sometimes the same angle twice.
      const double deg = a > 0 && count(random) == 1 ? state.turntableDeg : std::round(angle(random) * 100.0) / 100.0;
      std::vector<std::int32_t> chosen;
      for (int k = count(random) * 3; k > 0; --k) chosen.push_back(static_cast<std::int32_t>(pairIndex(random)));
      std::sort(chosen.begin(), chosen.end());
      BracketSpec bracket{BracketKind::kFixed, {}, 0, 0};
      for (int e = count(random); e > 0; --e) bracket.exposuresUs.push_back(ladder[rung(random)]);
      std::sort(bracket.exposuresUs.begin(), bracket.exposuresUs.end());
      for (const ExecStep& step : stepsForAngle(deg, chosen, bracket, 0)) {
        estimateS += stepTimeS(step, state, pairs, limits, timing);
        const WavelengthPair& p = pairs[static_cast<std::size_t>(step.pairIndex)];
        ledger.moveTo(step.turntableDeg);
        ledger.selectPair(p.excitationNm, p.emissionNm);
        for (double us : step.exposuresUs) ledger.expose(us);
      }
    }
    INFO("plan " << plan << ": estimate " << estimateS << " s, ledger " << ledger.totalS() << " s");
    CHECK(std::abs(estimateS - ledger.totalS()) <= 1e-9 * ledger.totalS());
    CHECK(state.wheelSlot == ledger.wheelSlot());
    CHECK(state.detectionNm == ledger.detectionNm());
  }
}
