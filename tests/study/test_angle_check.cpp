// test_angle_check.cpp — the run engine's turntable-angle check on the in-process rig with the
// stage's mechanical faults: a slipped angle is found, re-homed and measured again; a persistent
// offset pauses naming the turntable; a clean rig raises no alarm. (`brrdf-study --angle-check`
// runs the same over 20 seeds for docs/calibration.md.)
#include <catch2/catch.hpp>

#include <cmath>

#include "angle_check.hpp"
#include "brrdf/sim/material_file.hpp"

using namespace brrdf;
using namespace brrdf::study;
using Catch::Matchers::Contains;

namespace {

std::vector<TurntableAngleEstimate> at(const AngleCheckRun& r, double deg) {
  std::vector<TurntableAngleEstimate> out;
  for (const auto& [d, e] : r.measurements)
    if (d == deg) out.push_back(e);
  return out;
}

}  // namespace

TEST_CASE("angle check: clean, slipped and offset stage on the Spectralon", "[engine][angle_check]") {
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const sim::SimRigConfig rig = angleCheckRig();

  SECTION("clean: every angle verified, no warning") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 11, {});
    INFO(r.reason);
    REQUIRE(r.outcome == acquisition::RunOutcome::kDone);
    CHECK(r.turntableWarnings.empty());
    CHECK(r.measurements.size() == AngleCheckPlan{}.anglesDeg.size());
    for (const auto& [deg, e] : r.measurements) CHECK(std::abs(e.betaDeg - deg) < 0.02);
  }
  SECTION("a 0.3° slip at 50°: found to 0.05°, re-homed, measured again, DONE") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 12, {.slipDeg = 0.3, .slipAtDeg = 50.0});
    INFO(r.reason);
    REQUIRE(r.outcome == acquisition::RunOutcome::kDone);
    REQUIRE(r.turntableWarnings.size() == 1);
    CHECK_THAT(r.turntableWarnings[0], Contains("at 50.00°") && Contains("re-homed"));
    const std::vector<TurntableAngleEstimate> fifty = at(r, 50.0);
    REQUIRE(fifty.size() == 2);
    CHECK(std::abs(fifty[0].betaDeg - 50.3) < 0.05);
    CHECK(std::abs(fifty[1].betaDeg - 50.0) < 0.02);
    bool reported = false;
    for (const std::string& d : r.decisions) reported |= d.find("turntable at 50.00°") != std::string::npos && d.find("after re-homing") != std::string::npos;
    CHECK(reported);
  }
  SECTION("a persistent 0.3° offset: paused at the first angle, naming the turntable") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 13, {.offsetDeg = 0.3});
    CHECK(r.outcome == acquisition::RunOutcome::kPaused);
    CHECK_THAT(r.reason, Contains("turntable") && Contains("again after re-homing") && Contains("at 20.00°"));
    CHECK(r.turntableWarnings.size() == 1);
  }
}
