// test_plan.cpp — plan validation, building, expansion and the rig-time estimate.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include "brrdf/core/error.hpp"
#include "brrdf/acquisition/plan.hpp"

using namespace brrdf;
using namespace brrdf::acquisition;

namespace {

/// The simulator's rig: xenon through a 400–720 nm filter, a 380 nm LED on slot 2, an opaque
/// slot 6.
RigLimits simRig() {
  RigLimits r;
  r.leds = {hal::LedSlot{2, 380.0}};
  r.darkSlot = 6;
  return r;
}

PlanSpec fullPlan() {
  PlanSpec p;
  p.strategy = Strategy::kFull;
  p.turntableDeg = {10.0, 20.0};
  p.bracket = paperFixedBracket();
  return p;
}

PlanSpec pcaPlan() {
  PlanSpec p = fullPlan();
  p.strategy = Strategy::kPcaSteered;
  p.turntableDeg = {10.0, 20.0, 30.0};
  p.basisDeg = {10.0, 30.0};
  p.pairsPerAngle = 5;
  return p;
}

PlanSpec customPlan() {
  PlanSpec p;
  p.strategy = Strategy::kCustom;
  p.steps = {StepSpec{30.0, {400.0, 500.0}, BracketSpec{BracketKind::kFixed, {1000.0, 4000.0}, 0, 0}},
             StepSpec{10.0, {380.0, 400.0}, BracketSpec{BracketKind::kFixed, {2000.0, 4000.0}, 0, 0}}};
  return p;
}

struct BadCase {
  const char* name;
  std::function<PlanSpec()> plan;
  std::function<void(RigLimits&)> rig;
  std::string field;
  std::string valueText;
};

}  // namespace

TEST_CASE("the reference plans are valid", "[acquisition][plan]") {
  const RigLimits rig = simRig();
  CHECK_FALSE(validatePlan(fullPlan(), rig).has_value());
  CHECK_FALSE(validatePlan(pcaPlan(), rig).has_value());
  CHECK_FALSE(validatePlan(customPlan(), rig).has_value());
  PlanSpec ours = pcaPlan();
  ours.strategy = Strategy::kOurs;
  ours.pairsPerAngle = 0;
  ours.bracket = defaultMeteredBracket();
  CHECK_FALSE(validatePlan(ours, rig).has_value());
}

TEST_CASE("every validation rule names its field and the bad value", "[acquisition][plan]") {
  const auto noRig = [](RigLimits&) {};
  const auto with = [](std::function<void(PlanSpec&)> f, std::function<PlanSpec()> base = fullPlan) {
    return [f, base] {
      PlanSpec p = base();
      f(p);
      return p;
    };
  };
  const std::vector<BadCase> cases = {
      {"strategy unset", with([](PlanSpec& p) { p.strategy = Strategy::kUnspecified; }), noRig, "plan.strategy", "0"},
      {"no angles", with([](PlanSpec& p) { p.turntableDeg.clear(); }), noRig, "plan.turntable_deg", "0"},
      {"angle out of range", with([](PlanSpec& p) { p.turntableDeg = {10.0, 171.0}; }), noRig,
       "plan.turntable_deg[1]", "171"},
      {"angle below range", with([](PlanSpec& p) { p.turntableDeg = {4.5, 10.0}; }), noRig, "plan.turntable_deg[0]",
       "4.5"},
      {"angle not finite", with([](PlanSpec& p) { p.turntableDeg = {std::numeric_limits<double>::quiet_NaN()}; }),
       noRig, "plan.turntable_deg[0]", "nan"},
      {"angles not ascending", with([](PlanSpec& p) { p.turntableDeg = {20.0, 12.5}; }), noRig,
       "plan.turntable_deg[1]", "12.5"},
      {"angles repeated", with([](PlanSpec& p) { p.turntableDeg = {20.0, 20.0}; }), noRig, "plan.turntable_deg[1]",
       "20"},
      {"too many angles",
       with([](PlanSpec& p) {
         p.turntableDeg.clear();
         for (int i = 0; i < 10001; ++i) p.turntableDeg.push_back(5.0 + 0.01 * i);
       }),
       noRig, "plan.turntable_deg", "10001"},
      {"FULL with basis", with([](PlanSpec& p) { p.basisDeg = {10.0}; }), noRig, "plan.basis_deg", "10"},
      {"PCA without basis", with([](PlanSpec& p) { p.basisDeg.clear(); }, pcaPlan), noRig, "plan.basis_deg", "0"},
      {"basis not a plan angle", with([](PlanSpec& p) { p.basisDeg = {10.0, 15.5}; }, pcaPlan), noRig,
       "plan.basis_deg[1]", "15.5"},
      {"basis repeated", with([](PlanSpec& p) { p.basisDeg = {30.0, 30.0}; }, pcaPlan), noRig, "plan.basis_deg[1]",
       "30"},
      {"PCA k = 0", with([](PlanSpec& p) { p.pairsPerAngle = 0; }, pcaPlan), noRig, "plan.pairs_per_angle", "0"},
      {"PCA k > pairs", with([](PlanSpec& p) { p.pairsPerAngle = 171; }, pcaPlan), noRig, "plan.pairs_per_angle",
       "171"},
      {"OURS k > pairs",
       with([](PlanSpec& p) {
         p.strategy = Strategy::kOurs;
         p.pairsPerAngle = 200;
       }, pcaPlan),
       noRig, "plan.pairs_per_angle", "200"},
      {"PCA_STEERED_METERED k > pairs",
       with([](PlanSpec& p) {
         p.strategy = Strategy::kPcaSteeredMetered;
         p.bracket = defaultMeteredBracket();
         p.pairsPerAngle = 171;
       }, pcaPlan),
       noRig, "plan.pairs_per_angle", "171"},
      {"PCA_STEERED_METERED k = 0",
       with([](PlanSpec& p) {
         p.strategy = Strategy::kPcaSteeredMetered;
         p.bracket = defaultMeteredBracket();
         p.pairsPerAngle = 0;
       }, pcaPlan),
       noRig, "plan.pairs_per_angle", "0"},
      {"PCA_STEERED_METERED with a FIXED bracket",
       with([](PlanSpec& p) { p.strategy = Strategy::kPcaSteeredMetered; }, pcaPlan), noRig, "plan.bracket.kind",
       "FIXED"},
      {"unknown strategy", with([](PlanSpec& p) { p.strategy = static_cast<Strategy>(9); }), noRig, "plan.strategy", "9"},
      {"FULL k != 0", with([](PlanSpec& p) { p.pairsPerAngle = 3; }), noRig, "plan.pairs_per_angle", "3"},
      {"bracket kind unset", with([](PlanSpec& p) { p.bracket.kind = BracketKind::kUnspecified; }), noRig,
       "plan.bracket.kind", "0"},
      {"bracket empty", with([](PlanSpec& p) { p.bracket.exposuresUs.clear(); }), noRig, "plan.bracket.exposures_us",
       "0"},
      {"bracket too long",
       with([](PlanSpec& p) {
         p.bracket.exposuresUs.clear();
         for (int i = 1; i <= 65; ++i) p.bracket.exposuresUs.push_back(1000.0 * i);
       }),
       noRig, "plan.bracket.exposures_us", "65"},
      {"exposure not positive", with([](PlanSpec& p) { p.bracket.exposuresUs = {-5.0, 1000.0}; }), noRig,
       "plan.bracket.exposures_us[0]", "-5"},
      {"exposure above the camera", with([](PlanSpec& p) { p.bracket.exposuresUs = {1000.0, 2e7}; }), noRig,
       "plan.bracket.exposures_us[1]", "20000000"},
      {"exposure below the camera", with([](PlanSpec& p) { p.bracket.exposuresUs = {50.0}; }),
       [](RigLimits& r) { r.minExposureUs = 100.0; }, "plan.bracket.exposures_us[0]", "50"},
      {"exposures not ascending", with([](PlanSpec& p) { p.bracket.exposuresUs = {1000.0, 500.0}; }), noRig,
       "plan.bracket.exposures_us[1]", "500"},
      {"metered snr", with([](PlanSpec& p) { p.bracket = defaultMeteredBracket(); p.bracket.snr = -2.0; }), noRig,
       "plan.bracket.snr", "-2"},
      {"metered floor", with([](PlanSpec& p) { p.bracket = defaultMeteredBracket(); p.bracket.floorFraction = 1.5; }),
       noRig, "plan.bracket.floor_fraction", "1.5"},
      {"metered floor zero", with([](PlanSpec& p) { p.bracket = defaultMeteredBracket(); p.bracket.floorFraction = 0; }),
       noRig, "plan.bracket.floor_fraction", "0"},
      {"grid step", with([](PlanSpec& p) { p.grid.excitationStepNm = -20.0; }), noRig, "plan.grid.excitation_step_nm",
       "-20"},
      {"grid not whole steps", with([](PlanSpec& p) { p.grid.excitationLastNm = 710.0; }), noRig,
       "plan.grid.excitation_last_nm", "710"},
      {"emission grid last < first", with([](PlanSpec& p) { p.grid.emissionLastNm = 390.0; }), noRig,
       "plan.grid.emission_last_nm", "390"},
      {"grid without pairs",
       with([](PlanSpec& p) {
         p.grid.excitationFirstNm = 420.0;
         p.grid.emissionLastNm = 400.0;
       }),
       noRig, "plan.grid", "420"},
      {"excitation unreachable", with([](PlanSpec& p) { p.grid.excitationFirstNm = 360.0; }), noRig,
       "plan.grid.excitation_first_nm", "360"},
      {"excitation unreachable without the LED", fullPlan, [](RigLimits& r) { r.leds.clear(); },
       "plan.grid.excitation_first_nm", "380"},
      {"excitation above the filter",
       with([](PlanSpec& p) {
         p.grid.excitationLastNm = 740.0;
         p.grid.emissionLastNm = 740.0;
       }),
       [](RigLimits& r) { r.detectionMaxNm = 760.0; }, "plan.grid.excitation_last_nm", "740"},
      {"emission beyond detection", with([](PlanSpec& p) { p.grid.emissionLastNm = 740.0; }), noRig,
       "plan.grid.emission_last_nm", "740"},
      {"table resolution 1", with([](PlanSpec& p) { p.tableResolution = 1; }), noRig, "plan.table_resolution", "1"},
      {"table resolution too big", with([](PlanSpec& p) { p.tableResolution = 129; }), noRig,
       "plan.table_resolution", "129"},
      {"target not finite", with([](PlanSpec& p) { p.targetRestDb = std::numeric_limits<double>::infinity(); }), noRig,
       "plan.target_rest_db", "inf"},
      {"highlight target negative", with([](PlanSpec& p) { p.targetHighlightDb = -3.0; }), noRig,
       "plan.target_highlight_db", "-3"},
      {"CUSTOM without steps", with([](PlanSpec& p) { p.steps.clear(); }, customPlan), noRig, "plan.steps", "0"},
      {"CUSTOM too many steps", customPlan, [](RigLimits& r) { r.maxSteps = 1; }, "plan.steps", "2"},
      {"step angle", with([](PlanSpec& p) { p.steps[1].turntableDeg = 200.0; }, customPlan), noRig,
       "plan.steps[1].turntable_deg", "200"},
      {"step excitation off grid", with([](PlanSpec& p) { p.steps[0].pair.excitationNm = 390.0; }, customPlan), noRig,
       "plan.steps[0].pair.excitation_nm", "390"},
      {"step emission off grid", with([](PlanSpec& p) { p.steps[1].pair.emissionNm = 410.0; }, customPlan), noRig,
       "plan.steps[1].pair.emission_nm", "410"},
      {"step anti-Stokes", with([](PlanSpec& p) { p.steps[0].pair = {500.0, 440.0}; }, customPlan), noRig,
       "plan.steps[0].pair.emission_nm", "440"},
      {"step bracket", with([](PlanSpec& p) { p.steps[1].bracket.exposuresUs = {2000.0, 1500.0}; }, customPlan), noRig,
       "plan.steps[1].bracket.exposures_us[1]", "1500"},
      {"step bracket kind", with([](PlanSpec& p) { p.steps[0].bracket.kind = BracketKind::kUnspecified; }, customPlan),
       noRig, "plan.steps[0].bracket.kind", "0"},
      {"CUSTOM with pairs_per_angle", with([](PlanSpec& p) { p.pairsPerAngle = 7; }, customPlan), noRig,
       "plan.pairs_per_angle", "7"},
      {"steps in a FULL plan", with([](PlanSpec& p) { p.steps = customPlan().steps; }), noRig, "plan.steps", "2"},
      // 2 angles × 170 pairs = 340 steps > 339: refused before the plan is expanded.
      {"too many steps", fullPlan, [](RigLimits& r) { r.maxSteps = 339; }, "plan.turntable_deg", "340 steps"},
      // 64 darks + 2 steps × 64 exposures = 192 frames > 2 × 64.
      {"too many frames",
       with([](PlanSpec& p) {
         for (StepSpec& step : p.steps) {
           step.bracket.exposuresUs.clear();
           for (int i = 1; i <= 64; ++i) step.bracket.exposuresUs.push_back(1000.0 * i);
         }
       }, customPlan),
       [](RigLimits& r) { r.maxSteps = 2; }, "plan.steps", "192 frames"},
      {"no dark slot", fullPlan, [](RigLimits& r) { r.darkSlot = 0; }, "rig.led_wheel.dark_slot", "no dark slot"},
      {"dark slot off the wheel", fullPlan, [](RigLimits& r) { r.darkSlot = 7; }, "rig.led_wheel.dark_slot", "7"},
      // First error wins, in field order: the angle before the bracket and the grid.
      {"field order",
       with([](PlanSpec& p) {
         p.turntableDeg = {10.0, 300.0};
         p.bracket.exposuresUs = {-1.0};
         p.grid.emissionLastNm = 740.0;
       }),
       noRig, "plan.turntable_deg[1]", "300"},
  };
  for (const BadCase& c : cases) {
    INFO(c.name);
    RigLimits rig = simRig();
    c.rig(rig);
    const std::optional<FieldError> e = validatePlan(c.plan(), rig);
    REQUIRE(e.has_value());
    CHECK(e->field == c.field);
    INFO(e->message);
    CHECK(e->message.find(c.valueText) != std::string::npos);
  }
}

TEST_CASE("the excitation slot: xenon in the filter's range, else an LED within 0.5 nm", "[acquisition][plan]") {
  const RigLimits rig = simRig();
  CHECK(slotForExcitation(400.0, rig) == 1);
  CHECK(slotForExcitation(720.0, rig) == 1);
  CHECK(slotForExcitation(380.4, rig) == 2);
  CHECK(slotForExcitation(379.6, rig) == 2);
  CHECK_FALSE(slotForExcitation(380.6, rig).has_value());
  CHECK_FALSE(slotForExcitation(740.0, rig).has_value());
}

TEST_CASE("buildPlan: the request's own fields", "[acquisition][plan]") {
  const RigLimits rig = simRig();
  BuildRequest base;
  base.strategy = Strategy::kFull;
  base.firstDeg = 10.0;
  base.lastDeg = 30.0;
  base.stepDeg = 10.0;
  struct Case {
    const char* name;
    std::function<void(BuildRequest&)> change;
    std::string field, valueText;
  };
  const std::vector<Case> cases = {
      {"strategy", [](BuildRequest& r) { r.strategy = Strategy::kUnspecified; }, "request.strategy", "0"},
      {"custom", [](BuildRequest& r) { r.strategy = Strategy::kCustom; }, "request.strategy", "CUSTOM"},
      {"first below", [](BuildRequest& r) { r.firstDeg = 2.0; }, "request.first_deg", "2"},
      {"last below first", [](BuildRequest& r) { r.lastDeg = 7.5; }, "request.last_deg", "7.5"},
      {"last above", [](BuildRequest& r) { r.lastDeg = 180.0; }, "request.last_deg", "180"},
      {"step zero", [](BuildRequest& r) { r.stepDeg = 0.0; }, "request.step_deg", "0"},
      {"too many angles", [](BuildRequest& r) { r.stepDeg = 0.001; }, "request.step_deg", "0.001"},
      {"basis not an angle",
       [](BuildRequest& r) {
         r.strategy = Strategy::kPcaSteered;
         r.basisDeg = {10.0, 25.0};
       },
       "request.basis_deg[1]", "25"},
      {"bracket",
       [](BuildRequest& r) { r.bracket = BracketSpec{BracketKind::kFixed, {-1.0}, 0, 0}; },
       "request.bracket.exposures_us[0]", "-1"},
      {"grid", [](BuildRequest& r) { r.grid = GridSpec{}; r.grid->emissionLastNm = 760.0; },
       "request.grid.emission_last_nm", "760"},
      {"pairs_per_angle on FULL", [](BuildRequest& r) { r.pairsPerAngle = 4; }, "request.pairs_per_angle", "4"},
      {"table resolution", [](BuildRequest& r) { r.tableResolution = 1000; }, "request.table_resolution", "1000"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    BuildRequest r = base;
    c.change(r);
    const PlanResult result = buildPlan(r, rig);
    REQUIRE(std::holds_alternative<FieldError>(result));
    const auto& e = std::get<FieldError>(result);
    CHECK(e.field == c.field);
    INFO(e.message);
    CHECK(e.message.find(c.valueText) != std::string::npos);
  }

  SECTION("a default the rig cannot take stays a plan field and says it is the default") {
    RigLimits small = rig;
    small.maxExposureUs = 1e6;
    const PlanResult result = buildPlan(base, small);
    REQUIRE(std::holds_alternative<FieldError>(result));
    CHECK(std::get<FieldError>(result).field == "plan.bracket.exposures_us[10]");
    CHECK(std::get<FieldError>(result).message.find("default") != std::string::npos);
  }
}

TEST_CASE("buildPlan: angles and defaults", "[acquisition][plan]") {
  const RigLimits rig = simRig();
  BuildRequest r;
  r.strategy = Strategy::kFull;
  r.firstDeg = 5.0;
  r.lastDeg = 170.0;
  r.stepDeg = 5.0;

  SECTION("FULL: first, first + step, … ≤ last; the paper's fixed bracket and grid") {
    const PlanResult result = buildPlan(r, rig);
    REQUIRE(std::holds_alternative<PlanSpec>(result));
    const auto& p = std::get<PlanSpec>(result);
    REQUIRE(p.turntableDeg.size() == 34);
    CHECK(p.turntableDeg.front() == 5.0);
    CHECK(p.turntableDeg.back() == Approx(170.0));
    CHECK(p.bracket == paperFixedBracket());
    CHECK(p.bracket.exposuresUs.size() == 15);
    CHECK(p.grid == GridSpec{});
    CHECK(p.basisDeg.empty());
    CHECK(p.pairsPerAngle == 0);
  }
  SECTION("an end off the step grid is not reached") {
    r.lastDeg = 19.0;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.turntableDeg == std::vector<double>{5.0, 10.0, 15.0});
  }
  SECTION("an end reached by accumulated rounding is kept (+1e-9)") {
    r.firstDeg = 10.0;
    r.lastDeg = 10.3;
    r.stepDeg = 0.1;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.turntableDeg.size() == 4);
  }
  SECTION("PCA_STEERED: basis nearest 0/70/150 (clamped), k = 5") {
    r.strategy = Strategy::kPcaSteered;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.basisDeg == std::vector<double>{5.0, 70.0, 150.0});
    CHECK(p.pairsPerAngle == 5);
    CHECK(p.bracket == paperFixedBracket());
  }
  SECTION("PCA_STEERED: the default basis is deduplicated") {
    r.strategy = Strategy::kPcaSteered;
    r.firstDeg = 100.0;
    r.lastDeg = 110.0;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.basisDeg == std::vector<double>{100.0, 110.0});
  }
  SECTION("OURS: METERED snr 350, floor 0.01 on the paper ladder; k stays 0") {
    r.strategy = Strategy::kOurs;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.bracket.kind == BracketKind::kMetered);
    CHECK(p.bracket.snr == 350.0);
    CHECK(p.bracket.floorFraction == 0.01);
    CHECK(p.bracket.exposuresUs == paperFixedBracket().exposuresUs);
    CHECK(p.pairsPerAngle == 0);
    CHECK_FALSE(p.basisDeg.empty());
  }
  SECTION("the request's own basis, k, bracket and grid are kept") {
    r.strategy = Strategy::kPcaSteered;
    r.basisDeg = {20.0};
    r.pairsPerAngle = 3;
    r.bracket = BracketSpec{BracketKind::kFixed, {1000.0, 8000.0}, 0, 0};
    r.grid = GridSpec{400, 500, 50, 400, 500, 50};
    r.tableResolution = 16;
    const PlanSpec p = std::get<PlanSpec>(buildPlan(r, rig));
    CHECK(p.basisDeg == std::vector<double>{20.0});
    CHECK(p.pairsPerAngle == 3);
    CHECK(p.bracket.exposuresUs == std::vector<double>{1000.0, 8000.0});
    CHECK(p.grid == GridSpec{400, 500, 50, 400, 500, 50});
    CHECK(p.tableResolution == 16);
  }
}

TEST_CASE("expandPlan: FULL on the paper grid", "[acquisition][plan]") {
  const PlanSpec plan = fullPlan();
  const PairSet pairs = pairSetOf(plan.grid);
  REQUIRE(pairs.size() == 170);
  const std::vector<ExecStep> steps = expandPlan(plan, pairs);
  REQUIRE(steps.size() == 1 + 340);
  CHECK(steps[0].kind == StepKind::kDarkSeries);
  CHECK(steps[0].pairIndex == -1);
  CHECK(steps[0].turntableDeg == 10.0);
  CHECK(steps[0].exposuresUs == paperFixedBracket().exposuresUs);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    INFO(i);
    REQUIRE(steps[i].index == i);
    if (i == 0) continue;
    CHECK(steps[i].kind == StepKind::kMeasure);
    CHECK(steps[i].pairIndex == static_cast<std::int32_t>((i - 1) % 170));
    CHECK(steps[i].turntableDeg == (i <= 170 ? 10.0 : 20.0));
    CHECK(steps[i].exposuresUs.size() == 15);
    CHECK_FALSE(steps[i].basis);
  }
}

TEST_CASE("expandPlan: the dark series is the union of every bracket, ascending", "[acquisition][plan]") {
  const PlanSpec plan = customPlan();
  const std::vector<ExecStep> steps = expandPlan(plan, pairSetOf(plan.grid));
  REQUIRE(steps.size() == 3);
  CHECK(steps[0].kind == StepKind::kDarkSeries);
  CHECK(steps[0].exposuresUs == std::vector<double>{1000.0, 2000.0, 4000.0});
  CHECK(steps[0].turntableDeg == 30.0);
  CHECK(darkExposuresUs(plan) == std::vector<double>{1000.0, 2000.0, 4000.0});
}

TEST_CASE("expandPlan: CUSTOM keeps the order", "[acquisition][plan]") {
  const PlanSpec plan = customPlan();
  const PairSet pairs = pairSetOf(plan.grid);
  const std::vector<ExecStep> steps = expandPlan(plan, pairs);
  REQUIRE(steps.size() == 3);
  CHECK(steps[1].turntableDeg == 30.0);
  CHECK(steps[1].pairIndex == static_cast<std::int32_t>(*pairs.indexOf(400.0, 500.0)));
  CHECK(steps[1].exposuresUs == std::vector<double>{1000.0, 4000.0});
  CHECK(steps[2].turntableDeg == 10.0);
  CHECK(steps[2].pairIndex == 0);  // (380, 400)
  CHECK(steps[2].exposuresUs == std::vector<double>{2000.0, 4000.0});
  CHECK(steps[2].index == 2);
}

TEST_CASE("expandPlan: PCA_STEERED only the basis angles, all pairs", "[acquisition][plan]") {
  PlanSpec plan = pcaPlan();
  plan.basisDeg = {30.0, 10.0};  // any order; the steps follow the angles
  const std::vector<ExecStep> steps = expandPlan(plan, pairSetOf(plan.grid));
  REQUIRE(steps.size() == 1 + 2 * 170);
  for (std::size_t i = 1; i < steps.size(); ++i) {
    CHECK(steps[i].basis);
    CHECK(steps[i].turntableDeg == (i <= 170 ? 10.0 : 30.0));
  }
  const std::vector<std::int32_t> some{3, 7};
  const std::vector<ExecStep> more = stepsForAngle(20.0, some, plan.bracket, steps.size());
  REQUIRE(more.size() == 2);
  CHECK(more[0].index == 341);
  CHECK(more[1].index == 342);
  CHECK(more[1].pairIndex == 7);
  CHECK(more[1].turntableDeg == 20.0);
  CHECK_FALSE(more[1].basis);
}

TEST_CASE("expandPlan: a METERED plan surveys every pair with one probe at the first angle it measures", "[acquisition][plan]") {
  PlanSpec plan = pcaPlan();
  plan.strategy = Strategy::kOurs;
  plan.pairsPerAngle = 0;
  plan.bracket = defaultMeteredBracket();
  plan.turntableDeg = {5.0, 10.0, 20.0, 30.0};
  plan.basisDeg = {30.0, 10.0};  // the first angle measured is 10°, not the plan's first
  const PairSet pairs = pairSetOf(plan.grid);
  const std::vector<ExecStep> steps = expandPlan(plan, pairs);
  REQUIRE(steps.size() == 1 + 170 + 2 * 170);
  CHECK(steps[0].kind == StepKind::kDarkSeries);
  std::set<std::int32_t> surveyed;
  for (std::size_t i = 1; i <= 170; ++i) {
    CHECK(steps[i].kind == StepKind::kSurvey);
    CHECK(steps[i].turntableDeg == 10.0);
    CHECK_FALSE(steps[i].basis);
    CHECK(steps[i].exposuresUs == std::vector<double>{16000.0});  // the paper ladder's 16 ms rung
    surveyed.insert(steps[i].pairIndex);
  }
  CHECK(surveyed.size() == 170);
  // The survey follows the first angle's order (diagonal pairs first), then the measure steps.
  CHECK(pairs[static_cast<std::size_t>(steps[1].pairIndex)].isDiagonal());
  for (std::size_t i = 171; i < steps.size(); ++i) CHECK(steps[i].kind == StepKind::kMeasure);
  CHECK(steps[171].pairIndex == steps[1].pairIndex);
  // The dark series covers the probe (it is a rung of the ladder).
  CHECK(std::find(steps[0].exposuresUs.begin(), steps[0].exposuresUs.end(), 16000.0) != steps[0].exposuresUs.end());
  // A FIXED bracket has no survey.
  plan.strategy = Strategy::kPcaSteered;
  plan.pairsPerAngle = 5;
  plan.bracket = pcaPlan().bracket;
  for (const ExecStep& e : expandPlan(plan, pairs)) CHECK(e.kind != StepKind::kSurvey);
  // The probe: the ladder's rung nearest 16 ms in log; an empty ladder is an error.
  CHECK(probeExposureUs(std::vector<double>{1000.0, 10000.0, 100000.0}) == 10000.0);
  CHECK(probeExposureUs(std::vector<double>{20000.0}) == 20000.0);
  CHECK_THROWS_AS(probeExposureUs(std::vector<double>{}), InvalidInput);
}

TEST_CASE("timing primitives", "[acquisition][plan]") {
  const TimingModel t;
  // Trapezoid: the ramps take v/a = 0.5 s each and cover v²/a = 10°.
  CHECK(moveTimeS(0.0, t) == 0.0);
  CHECK(moveTimeS(10.0, t) == Approx(1.0));
  CHECK(moveTimeS(-90.0, t) == Approx(1.0 + 80.0 / 20.0));
  // Triangular: d = a·(T/2)², T = 2·sqrt(d/a).
  CHECK(moveTimeS(5.0, t) == Approx(2.0 * std::sqrt(5.0 / 40.0)));
  CHECK(filterSettleS(0.0, t) == 0.0);
  CHECK(filterSettleS(-20.0, t) == Approx(0.05 + 0.15 * 20.0 / 320.0));
  CHECK(filterSettleS(500.0, t) == Approx(0.2));
  CHECK(wheelMoveS(1, 6, 6, t) == Approx(0.25));
  CHECK(wheelMoveS(1, 4, 6, t) == Approx(0.75));
  CHECK(wheelMoveS(2, 2, 6, t) == 0.0);
}

TEST_CASE("estimatePlan: a tiny plan against a hand computation", "[acquisition][plan]") {
  RigLimits rig = simRig();
  rig.darkSlot = 4;
  PlanSpec plan;
  plan.strategy = Strategy::kFull;
  plan.turntableDeg = {10.0, 100.0};
  plan.bracket = BracketSpec{BracketKind::kFixed, {1000.0, 2000.0}, 0, 0};
  plan.grid = GridSpec{380, 400, 20, 420, 420, 20};  // (380, 420) by the LED, (400, 420) by xenon
  plan.tableResolution = 2;
  const RigState start{0.0, 720.0, 400.0, 1};
  const PlanEstimate e = estimatePlan(plan, rig, TimingModel{}, 4, 3, start);

  const double bracket = (0.001 + 0.35) + (0.002 + 0.35);
  // dark series: move 0 → 10° (exactly the two ramps: 1 s), wheel 1 → 4 → 1, two darks
  const double dark = 1.0 + 0.75 + bracket + 0.75;
  // 10°, (380, 420): wheel 1 → 2 (LED: no illumination re-tune), detection 400 → 420
  const double s1 = 0.25 + (0.05 + 0.15 * 20.0 / 320.0) + bracket;
  // 10°, (400, 420): wheel 2 → 1, illumination 720 → 400 (full span: 0.2 s)
  const double s2 = 0.25 + 0.2 + bracket;
  // 100°, (380, 420): move 90° (1 s of ramps + 80° at 20 °/s), wheel 1 → 2
  const double s3 = 1.0 + 4.0 + 0.25 + bracket;
  // 100°, (400, 420): wheel 2 → 1; both filters already there
  const double s4 = 0.25 + bracket;
  CHECK(e.rigTimeS == Approx(dark + s1 + s2 + s3 + s4).epsilon(1e-12));
  CHECK(e.rigTimeS == Approx(12.274375).epsilon(1e-12));
  CHECK(e.exposureS == Approx(5 * 0.003).epsilon(1e-12));
  CHECK(e.frames == 10);
  CHECK(e.steps == 5);
  CHECK(e.bytes == 10u * 4u * 3u * 2u + 2u * 8u * 13u + 65536u);
  CHECK_FALSE(e.adaptive);
  CHECK(e.warnings.empty());

  SECTION("stepTimeS walks the same state") {
    const PairSet pairs = pairSetOf(plan.grid);
    RigState st = start;
    double sum = 0.0;
    for (const ExecStep& s : expandPlan(plan, pairs)) sum += stepTimeS(s, st, pairs, rig, TimingModel{});
    CHECK(sum == Approx(e.rigTimeS));
    CHECK(st.turntableDeg == 100.0);
    CHECK(st.wheelSlot == 1);
    CHECK(st.illuminationNm == 400.0);
    CHECK(st.detectionNm == 420.0);
    ExecStep bad{9, StepKind::kMeasure, 100.0, 2, {1000.0}, false};
    CHECK_THROWS_AS(stepTimeS(bad, st, pairs, rig, TimingModel{}), InvalidInput);
  }
}

TEST_CASE("estimatePlan: FULL frames and exposure on the paper bracket", "[acquisition][plan]") {
  PlanSpec plan = fullPlan();
  plan.turntableDeg = {10.0, 20.0, 30.0};
  const PlanEstimate e = estimatePlan(plan, simRig(), TimingModel{}, 100, 100);
  const std::uint64_t measured = 3 * 170;
  CHECK(e.steps == 1 + measured);
  CHECK(e.frames == 15 + measured * 15);
  CHECK(e.exposureS == Approx(static_cast<double>(1 + measured) * 32.767).epsilon(1e-12));
  // At least every bracket with its readouts (38.017 s each, the simulator's figure).
  CHECK(e.rigTimeS > static_cast<double>(1 + measured) * 38.017);
  CHECK(e.rigTimeS < static_cast<double>(1 + measured) * 38.017 + 600.0);
  CHECK(e.bytes == e.frames * 100u * 100u * 2u + 170u * 32u * 32u * 32u * 13u + 65536u);
  CHECK(e.warnings.empty());
  CHECK_THROWS_AS(estimatePlan(plan, simRig(), TimingModel{}, 0, 100), InvalidInput);
  plan.turntableDeg = {300.0};
  CHECK_THROWS_AS(estimatePlan(plan, simRig(), TimingModel{}, 100, 100), InvalidInput);
}

TEST_CASE("estimatePlan: adaptive plans and warnings", "[acquisition][plan]") {
  const RigLimits rig = simRig();
  const auto has = [](const PlanEstimate& e, const std::string& text) {
    for (const std::string& w : e.warnings)
      if (w.find(text) != std::string::npos) return true;
    return false;
  };
  SECTION("PCA_STEERED: basis × all pairs + the others × k") {
    const PlanEstimate e = estimatePlan(pcaPlan(), rig, TimingModel{}, 10, 10);
    CHECK(e.adaptive);
    CHECK(e.steps == 1 + 2 * 170 + 5);
    CHECK(e.frames == 15 * (1 + 2 * 170 + 5));
    CHECK(has(e, "first 5 pairs"));
    CHECK_FALSE(has(e, "no interior angle"));
  }
  SECTION("basis angles with no interior angle") {
    PlanSpec p = pcaPlan();
    p.basisDeg = {10.0, 20.0};
    const PlanEstimate e = estimatePlan(p, rig, TimingModel{}, 10, 10);
    CHECK(has(e, "basis angles 10/20: no interior angle"));
  }
  SECTION("OURS with k = 0: an estimated 10 pairs, data-driven, METERED upper bound") {
    PlanSpec p = pcaPlan();
    p.strategy = Strategy::kOurs;
    p.pairsPerAngle = 0;
    p.bracket = defaultMeteredBracket();
    const PlanEstimate e = estimatePlan(p, rig, TimingModel{}, 10, 10);
    CHECK(e.adaptive);
    CHECK(e.steps == 1 + 170 + 2 * 170 + 10);  // darks, the probe survey, two basis angles, 10 steered pairs
    CHECK(has(e, "data-driven"));
    CHECK(has(e, "upper bound"));
  }
  SECTION("more than 48 h") {
    PlanSpec p = fullPlan();
    p.turntableDeg.clear();
    for (int i = 1; i <= 34; ++i) p.turntableDeg.push_back(5.0 * i);
    const PlanEstimate e = estimatePlan(p, rig, TimingModel{}, 10, 10);
    CHECK(e.rigTimeS > 48 * 3600.0);
    CHECK(has(e, "48 h"));
    p.turntableDeg.resize(20);  // 20 × 170 × 38 s ≈ 36 h
    CHECK_FALSE(has(estimatePlan(p, rig, TimingModel{}, 10, 10), "48 h"));
  }
}

TEST_CASE("a CALIBRATION plan is every pair at every angle, as FULL, and takes no pairs_per_angle", "[plan]") {
  PlanSpec cal = fullPlan();
  cal.strategy = Strategy::kCalibration;
  CHECK_FALSE(validatePlan(cal, simRig()).has_value());
  CHECK(everyPairEveryAngle(Strategy::kCalibration));
  CHECK_FALSE(adaptiveStrategy(Strategy::kCalibration));
  const PairSet pairs = pairSetOf(cal.grid);
  const std::vector<ExecStep> calSteps = expandPlan(cal, pairs), fullSteps = expandPlan(fullPlan(), pairs);
  REQUIRE(calSteps.size() == fullSteps.size());
  CHECK(calSteps.size() == 1 + 2 * pairs.size());  // the dark series, then every pair at both angles
  CHECK(estimatePlan(cal, simRig(), TimingModel{}, 100, 100).rigTimeS ==
        estimatePlan(fullPlan(), simRig(), TimingModel{}, 100, 100).rigTimeS);
  cal.pairsPerAngle = 5;
  const std::optional<FieldError> e = validatePlan(cal, simRig());
  REQUIRE(e.has_value());
  CHECK(e->field == "plan.pairs_per_angle");
  CHECK_THAT(e->message, Catch::Matchers::Contains("a CALIBRATION plan takes no pairs_per_angle"));
}
