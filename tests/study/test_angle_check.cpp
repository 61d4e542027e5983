// test_angle_check.cpp — the run engine's turntable-angle check on the in-process rig with the
// stage's mechanical faults: a slipped angle is found, re-homed and measured again; a persistent
// offset pauses naming the turntable; a clean rig raises no alarm. (`brrdf-study --angle-check`
// runs the same over 20 seeds for docs/calibration.md.)
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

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
    CHECK_THAT(r.reason, Contains("confirmed"));
    CHECK(r.turntableWarnings.size() == 1);
  }
}

namespace {

/// The engine's own estimator, with the readings of chosen images (counted from 0 over the run)
/// replaced: `lost` say nothing, `off` put the light `shiftDeg` from where the image has it (the
/// commanded angle rejected, as a real reading that far off would) — what a terminator model that
/// fails on one pair's shading reads (the paper-scale campaign on green, 460/480 nm at 130°:
/// 1.198° off an unperturbed stage at χ²/dof 1.8).
decltype(acquisition::EngineConfig::turntableAngleEstimator) misreading(std::vector<int> lost, std::vector<int> off,
                                                                         double shiftDeg = -1.2) {
  auto calls = std::make_shared<int>(0);
  return [=](const RigGeometry& rig, std::span<const float> rate,
             std::span<const float> variance) -> std::optional<TurntableAngleEstimate> {
    const int call = (*calls)++;
    if (std::find(lost.begin(), lost.end(), call) != lost.end()) return std::nullopt;
    std::optional<TurntableAngleEstimate> e = estimateTurntableAngle(rig, rate, variance);
    if (e && std::find(off.begin(), off.end(), call) != off.end()) {
      e->betaDeg += shiftDeg;
      e->chi2RiseAtNominal = 1e4;
    }
    return e;
  };
}

bool anyContains(const std::vector<std::string>& lines, const std::string& a, const std::string& b) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(a) != std::string::npos && l.find(b) != std::string::npos; });
}

}  // namespace

TEST_CASE("angle check: one misread image is a suspicion, two are evidence", "[engine][angle_check]") {
  // FULL at 20/50/80/120° over five pairs: every angle's first image reads it (the clean run).
  // Image 1 is 50°'s first: lost, so the 50° step is stored unverified; image 2 (50°'s second)
  // misreads.
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const sim::SimRigConfig rig = angleCheckRig();

  SECTION("refuted by the next image at the angle: DONE, no pause, no re-homing, the file says why") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 11, {}, {}, misreading({1}, {2}));
    INFO(r.reason);
    REQUIRE(r.outcome == acquisition::RunOutcome::kDone);
    CHECK(r.turntableWarnings.empty());
    CHECK(anyContains(r.decisions, "turntable at 50.00°", "was not confirmed"));
    const std::vector<TurntableAngleEstimate> fifty = at(r, 50.0);  // the misread one, then the next until one tells
    REQUIRE(fifty.size() >= 2);
    CHECK(std::abs(fifty.front().betaDeg - 48.8) < 0.05);
    CHECK(std::abs(fifty.back().betaDeg - 50.0) < 0.02);
  }
  SECTION("confirmed by the next image: paused, naming both readings and the stored steps") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 11, {}, {}, misreading({1}, {2, 3}));
    CHECK(r.outcome == acquisition::RunOutcome::kPaused);
    CHECK_THAT(r.reason, Contains("turntable") && Contains("at 50.00°") && Contains("confirmed") && Contains("2 steps stored"));
  }
  SECTION("the last image at the angle and no other to tell: paused, the steps named suspect") {
    // 50°'s five images: lost, lost, lost, lost, off (the check's fits there: the off one only).
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 11, {}, {}, misreading({1, 2, 3, 4}, {5}));
    CHECK(r.outcome == acquisition::RunOutcome::kPaused);
    CHECK_THAT(r.reason, Contains("at 50.00°") && Contains("no other image here could confirm") && Contains("5 steps stored"));
  }
  SECTION("an angle's first image misread: re-homed and read again, as a slip is (one warning, DONE)") {
    const AngleCheckRun r = runAngleCheck(spectralon, rig, 11, {}, {}, misreading({}, {1}));
    INFO(r.reason);
    REQUIRE(r.outcome == acquisition::RunOutcome::kDone);
    REQUIRE(r.turntableWarnings.size() == 1);
    CHECK_THAT(r.turntableWarnings[0], Contains("at 50.00°") && Contains("re-homed"));
  }
}
