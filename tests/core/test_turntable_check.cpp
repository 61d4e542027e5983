// test_turntable_check.cpp — the turntable angle from the terminator: recovered on synthetic images of known β, refused
// where the image cannot tell.
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "brrdf/core/error.hpp"
#include "brrdf/core/turntable_check.hpp"

using namespace brrdf;

namespace {

RigGeometry reducedRig(double betaDeg) {
  RigGeometry rig = RigGeometry::defaultRig(betaDeg);
  rig.camera = rig.camera.resizedTo(255, 192);
  return rig;
}

struct NoisyImage {
  std::vector<float> rate, variance;
};

/// A sphere of a non-Lambertian material (brighter towards grazing view, not in the fit's model)
/// lit at `trueBetaDeg`, with shot and read noise of one `exposureS` exposure.
NoisyImage renderTruth(const RigGeometry& truth, double peakRate, std::uint32_t seed, double exposureS = 0.5);

NoisyImage render(const RigGeometry& rig, double trueBetaDeg, double peakRate, std::uint32_t seed,
                  double exposureS = 0.5) {
  RigGeometry truth = rig;
  truth.betaDeg = trueBetaDeg;
  return renderTruth(truth, peakRate, seed, exposureS);
}

/// The same of a rig whose light stands at `truth`'s position.
NoisyImage renderTruth(const RigGeometry& truth, double peakRate, std::uint32_t seed, double exposureS) {
  const SphereView view = computeSphereView(truth);
  const std::vector<float> g = computeGeometricFactor(truth, view, 0.0);
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  const double readDn = 5.0;
  NoisyImage out;
  out.rate.resize(g.size());
  out.variance.resize(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    double signal = 0.0;
    if (view.mask[i]) {
      const double cosO = view.normal[i].dot(view.wo[i]);
      signal = peakRate * g[i] * (1.0 + 0.5 * (1.0 - cosO) * (1.0 - cosO));
    }
    const double var = signal / exposureS + readDn * readDn / (exposureS * exposureS);
    out.rate[i] = static_cast<float>(signal + std::sqrt(var) * normal(rng));
    out.variance[i] = static_cast<float>(var);
  }
  return out;
}

}  // namespace

TEST_CASE("turntable angle: a calibrated angle reads as commanded, within its σ", "[turntable_check]") {
  for (const double beta : {20.0, 50.0, 90.0, 150.0}) {
    const RigGeometry rig = reducedRig(beta);
    const NoisyImage img = render(rig, beta, 1e4, static_cast<std::uint32_t>(beta));
    const auto e = estimateTurntableAngle(rig, img.rate, img.variance);
    INFO("β = " << beta);
    REQUIRE(e.has_value());
    CHECK(e->sigmaDeg < 0.03);
    CHECK(e->sigmaDeg > 0.0);
    CHECK(std::abs(e->betaDeg - beta) < 4.0 * e->sigmaDeg);
    CHECK(e->pixels > 200);
    CHECK_FALSE(e->atSearchBound);
  }
}

TEST_CASE("turntable angle: a 0.3° error is measured to 0.05°, either sign", "[turntable_check]") {
  for (const double error : {0.3, -0.3}) {
    const RigGeometry rig = reducedRig(60.0);
    const NoisyImage img = render(rig, 60.0 + error, 1e4, 7);
    const auto e = estimateTurntableAngle(rig, img.rate, img.variance);
    REQUIRE(e.has_value());
    CHECK(std::abs(e->betaDeg - (60.0 + error)) < 0.05);
    CHECK(std::abs(e->betaDeg - 60.0) > 5.0 * e->sigmaDeg);
  }
  SECTION("an error beyond the search is reported as the bound") {
    const RigGeometry rig = reducedRig(60.0);
    const NoisyImage img = render(rig, 63.0, 1e4, 8);
    const auto e = estimateTurntableAngle(rig, img.rate, img.variance);
    REQUIRE(e.has_value());
    CHECK(e->atSearchBound);
    CHECK(e->betaDeg > 61.4);
  }
}

TEST_CASE("turntable angle: no estimate where the image cannot tell", "[turntable_check]") {
  SECTION("β = 5°: the terminator lies behind the rim") {
    const RigGeometry rig = reducedRig(5.0);
    const NoisyImage img = render(rig, 5.0, 1e4, 1);
    CHECK_FALSE(estimateTurntableAngle(rig, img.rate, img.variance).has_value());
  }
  SECTION("no light: read noise only") {
    const RigGeometry rig = reducedRig(50.0);
    const NoisyImage img = render(rig, 50.0, 0.0, 2);
    CHECK_FALSE(estimateTurntableAngle(rig, img.rate, img.variance).has_value());
  }
  SECTION("every pixel clipped") {
    const RigGeometry rig = reducedRig(50.0);
    NoisyImage img = render(rig, 50.0, 1e4, 3);
    img.variance.assign(img.variance.size(), INFINITY);
    CHECK_FALSE(estimateTurntableAngle(rig, img.rate, img.variance).has_value());
  }
  SECTION("an image of another size is refused, naming both") {
    const RigGeometry rig = reducedRig(50.0);
    const std::vector<float> small(100, 0.0f);
    CHECK_THROWS_AS(estimateTurntableAngle(rig, small, small), InvalidInput);
    CHECK_THROWS_WITH(estimateTurntableAngle(rig, small, small), Catch::Contains("48960"));
  }
}

namespace {

RigGeometry withLight(RigGeometry rig, double elevationDeg, double distanceMm) {
  rig.lightElevationDeg = elevationDeg;
  rig.lightDistanceMm = distanceMm;
  return rig;
}

}  // namespace

TEST_CASE("light position: the rig config's light reads as configured, within its σ", "[light_check]") {
  const double cap = terminatorCapDeg(40.0, 1500.0);
  CHECK(cap == Approx(std::asin(40.0 / 1500.0) * 180.0 / std::acos(-1.0)));
  for (const double beta : {50.0, 90.0, 130.0}) {
    const RigGeometry rig = reducedRig(beta);
    const NoisyImage img = render(rig, beta, 1e4, static_cast<std::uint32_t>(beta) + 100);
    const auto e = estimateLightPosition(rig, img.rate, img.variance);
    INFO("β = " << beta);
    REQUIRE(e.has_value());
    CHECK(e->sigmaElevationDeg < 0.02);
    CHECK(e->sigmaCapDeg < 0.15);
    CHECK(std::abs(e->elevationDeg) < 4.0 * e->sigmaElevationDeg);
    CHECK(std::abs(e->capDeg - cap) < 4.0 * e->sigmaCapDeg);
    CHECK(std::abs(e->betaDeg - beta) < 4.0 * e->sigmaBetaDeg);
    CHECK(e->distanceMm == Approx(40.0 / std::sin(e->capDeg * std::acos(-1.0) / 180.0)));
    CHECK(e->reducedChi2 < 1.2);
  }
}

TEST_CASE("light position: a lamp raised by 0.5° is measured to 0.03°", "[light_check]") {
  for (const double beta : {50.0, 110.0}) {
    const RigGeometry rig = reducedRig(beta);
    const NoisyImage img = renderTruth(withLight(rig, 0.5, 1500.0), 1e4, static_cast<std::uint32_t>(beta) + 200);
    const auto e = estimateLightPosition(rig, img.rate, img.variance);
    INFO("β = " << beta);
    REQUIRE(e.has_value());
    CHECK(std::abs(e->elevationDeg - 0.5) < 0.03);
    CHECK(e->elevationDeg > 10.0 * e->sigmaElevationDeg);
  }
}

TEST_CASE("light position: a lamp at 1000 mm instead of 1500 mm is found by combining the angles", "[light_check]") {
  // One image measures the cap angle to ~0.05° (it trades off against β); seven together tell
  // 2.29° (1000 mm) from the config's 1.53°, and put it within their combined σ.
  double weight = 0.0, sum = 0.0;
  for (const double beta : {30.0, 50.0, 70.0, 90.0, 110.0, 130.0, 150.0}) {
    const RigGeometry rig = reducedRig(beta);
    const NoisyImage img = renderTruth(withLight(rig, 0.0, 1000.0), 1e4, static_cast<std::uint32_t>(beta) + 300);
    const auto e = estimateLightPosition(rig, img.rate, img.variance);
    INFO("β = " << beta);
    REQUIRE(e.has_value());
    CHECK(std::abs(e->elevationDeg) < 4.0 * e->sigmaElevationDeg);
    const double w = 1.0 / (e->sigmaCapDeg * e->sigmaCapDeg);
    weight += w, sum += w * e->capDeg;
  }
  const double cap = sum / weight, sigma = 1.0 / std::sqrt(weight);
  CHECK(sigma < 0.03);
  CHECK(std::abs(cap - terminatorCapDeg(40.0, 1000.0)) < 4.0 * sigma);
  CHECK(cap - terminatorCapDeg(40.0, 1500.0) > 10.0 * sigma);
}

TEST_CASE("light position: no estimate where the terminator is not in view", "[light_check]") {
  const RigGeometry rig = reducedRig(5.0);
  const NoisyImage img = render(rig, 5.0, 1e4, 1);
  CHECK_FALSE(estimateLightPosition(rig, img.rate, img.variance).has_value());
  const std::vector<float> small(100, 0.0f);
  CHECK_THROWS_WITH(estimateLightPosition(reducedRig(50.0), small, small), Catch::Contains("light position check"));
}

TEST_CASE("light position: fits combine per angle with the model's floor, and the verdict is by 3σ", "[light_check]") {
  CHECK(verdictOf(0.5, 0.01, 0.1) == CheckVerdict::kOff);
  CHECK(verdictOf(-0.5, 0.01, 0.1) == CheckVerdict::kOff);
  CHECK(verdictOf(0.05, 0.01, 0.1) == CheckVerdict::kWithin);
  CHECK(verdictOf(0.05, 0.03, 0.1) == CheckVerdict::kInconclusive);
  CHECK(verdictOf(0.0, INFINITY, 0.1) == CheckVerdict::kInconclusive);
  CHECK(std::string(verdictName(CheckVerdict::kOff)) == "off");
  LightPositionAccumulator acc(0.0, 1500.0, 40.0, 0.1);
  CHECK_FALSE(acc.result().has_value());
  LightPositionEstimate e;
  e.elevationDeg = 0.2, e.sigmaElevationDeg = 0.01, e.capDeg = 1.6, e.sigmaCapDeg = 0.05;
  // Four images at one angle: their σ shrinks by 2, the floor stays.
  for (int k = 0; k < 4; ++k) acc.add(90.0, e);
  auto r = acc.result();
  REQUIRE(r.has_value());
  CHECK(r->images == 4);
  CHECK(r->angles == 1);
  CHECK(r->elevationDeg == Approx(0.2));
  CHECK(r->sigmaElevationDeg == Approx(std::hypot(0.005, LightPositionAccumulator::kElevationFloorDeg)));
  CHECK(r->sigmaCapDeg == Approx(std::hypot(0.025, LightPositionAccumulator::kCapFloorDeg)));
  CHECK(r->elevation == CheckVerdict::kOff);        // 0.2 ± 0.011 against 0.1
  CHECK(r->distance == CheckVerdict::kInconclusive);  // 0.072 ± 0.039 off in cap angle
  CHECK(r->configuredCapDeg == Approx(terminatorCapDeg(40.0, 1500.0)));
  CHECK(r->distanceMm == Approx(40.0 / std::sin(1.6 * std::acos(-1.0) / 180.0)));
  // A second angle agreeing: the floor averages down across angles.
  for (int k = 0; k < 4; ++k) acc.add(50.0, e);
  r = acc.result();
  CHECK(r->angles == 2);
  CHECK(r->sigmaElevationDeg == Approx(std::hypot(0.005, LightPositionAccumulator::kElevationFloorDeg) / std::sqrt(2.0)));
  CHECK_THROWS_AS(LightPositionAccumulator(0.0, 30.0, 40.0, 0.1), InvalidInput);
}

TEST_CASE("light position: figures", "[.figures][light_check]") {
  for (const double beta : {30.0, 50.0, 70.0, 90.0, 110.0, 130.0, 150.0})
    for (const auto& [elev, dist] : {std::pair{0.0, 1500.0}, std::pair{0.5, 1500.0}, std::pair{0.0, 1000.0}}) {
      const RigGeometry rig = reducedRig(beta);
      RigGeometry truth = rig;
      truth.lightElevationDeg = elev, truth.lightDistanceMm = dist;
      const NoisyImage img = renderTruth(truth, 1e4, static_cast<std::uint32_t>(beta + dist), 0.5);
      const auto e = estimateLightPosition(rig, img.rate, img.variance);
      if (!e) { std::printf("β %5.1f e %.2f L %.0f: none\n", beta, elev, dist); continue; }
      std::printf("β %5.1f e %.2f L %.0f: β %.3f±%.3f e %.3f±%.3f cap %.3f±%.3f (true %.3f) L %.0f±%.0f ρ %.2f χ² %.2f px %zu\n", beta, elev, dist,
                  e->betaDeg, e->sigmaBetaDeg, e->elevationDeg, e->sigmaElevationDeg, e->capDeg, e->sigmaCapDeg,
                  terminatorCapDeg(rig.sphereRadiusMm, dist), e->distanceMm, e->sigmaDistanceMm, e->correlationElevationCap, e->reducedChi2, e->pixels);
    }
}
