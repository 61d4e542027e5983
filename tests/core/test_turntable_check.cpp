// test_turntable_check.cpp — the turntable angle from the terminator: recovered on synthetic images of known β, refused
// where the image cannot tell.
#include <cmath>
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
NoisyImage render(const RigGeometry& rig, double trueBetaDeg, double peakRate, std::uint32_t seed,
                  double exposureS = 0.5) {
  RigGeometry truth = rig;
  truth.betaDeg = trueBetaDeg;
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
