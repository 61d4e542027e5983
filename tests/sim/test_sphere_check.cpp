// test_sphere_check.cpp — where the sphere is, from the simulator's images of real materials:
// found where the config has it on a clean rig, found off by what was injected (a sphere off the
// turntable axis, a wrong principal point), and no answer where the limb is in shadow.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <numeric>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "brrdf/core/error.hpp"
#include "brrdf/core/sphere_check.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"

using namespace brrdf;
using namespace brrdf::sim;

namespace {

const std::filesystem::path kMaterials = BRRDF_MATERIALS_DIR;

/// The merged image the pipeline would see: an HDR bracket gives every pixel the longest
/// exposure it does not clip, so each holds up to 60 % of a 16 000 e⁻ well (SNR ~100) unless it
/// is dimmer than 1/20 of the sphere's median at the longest exposure; shot and read noise.
struct NoisyImage {
  std::vector<float> rate, variance;
};

NoisyImage noisy(const std::vector<float>& rate, std::mt19937_64& rng) {
  std::vector<float> positive;
  for (float r : rate)
    if (r > 0.0f) positive.push_back(r);
  std::nth_element(positive.begin(), positive.begin() + static_cast<std::ptrdiff_t>(positive.size() / 2), positive.end());
  const double median = positive.empty() ? 1.0 : static_cast<double>(positive[positive.size() / 2]);
  const double well = 0.6 * 16000.0, longest = 20.0 * well / median;
  const double read = 5.0;  // e⁻
  NoisyImage out;
  out.rate.resize(rate.size());
  out.variance.resize(rate.size());
  std::normal_distribution<double> unit(0.0, 1.0);
  for (std::size_t i = 0; i < rate.size(); ++i) {
    const double r = std::max(0.0, static_cast<double>(rate[i]));
    const double t = r * longest > well ? well / r : longest;
    const double var = r * t + read * read;
    out.rate[i] = static_cast<float>((r * t + std::sqrt(var) * unit(rng)) / t);
    out.variance[i] = static_cast<float>(var / (t * t));
  }
  return out;
}

FrameState stateAt(double betaDeg, const Eigen::Vector3d& displacementMm = Eigen::Vector3d::Zero()) {
  FrameState s;
  s.betaDeg = betaDeg;
  s.illuminationNm = 600;
  s.detectionNm = 600;
  s.sphereDisplacementMm = displacementMm;
  return s;
}

RigGeometry nominalAt(const SimRigConfig& config, double betaDeg) {
  RigGeometry rig = config.geometry;
  rig.betaDeg = betaDeg;
  return rig;
}

/// The lateral tilt of the normals a displacement causes at β: its part across the line of sight
/// in the camera frame, over the sphere radius.
double expectedTiltDeg(const RigGeometry& nominal, double betaDeg, const Eigen::Vector3d& displacementMm) {
  const RigGeometry moved = displacedSphereRig(nominal, betaDeg, displacementMm);
  const Eigen::Vector3d d = moved.sphereCentreMm - nominal.sphereCentreMm;
  const Eigen::Vector3d sight = nominal.sphereCentreMm.normalized();
  return (d - d.dot(sight) * sight).norm() / nominal.sphereRadiusMm * 180.0 / std::numbers::pi;
}

}  // namespace

TEST_CASE("a displaced sphere's rig keeps the light where it is about the axis", "[sim][sphere]") {
  const RigGeometry nominal = SimRigConfig::defaults().geometry;
  for (const double beta : {0.0, 40.0, 90.0, 150.0}) {
    const Eigen::Vector3d d(0.5, -0.2, 0.3);
    RigGeometry at = nominal;
    at.betaDeg = beta;
    const RigGeometry moved = displacedSphereRig(nominal, beta, d);
    CHECK((moved.lightPositionMm() - at.lightPositionMm()).norm() < 1e-9);
    // The displacement turns with the arm: its length is kept, y (the axis) is unchanged.
    CHECK((moved.sphereCentreMm - at.sphereCentreMm).norm() == Approx(d.norm()));
    CHECK(moved.sphereCentreMm.y() - at.sphereCentreMm.y() == Approx(d.y()));
  }
  const RigGeometry same = displacedSphereRig(nominal, 30.0, Eigen::Vector3d::Zero());
  CHECK(same.betaDeg == 30.0);
  CHECK(same.sphereCentreMm == nominal.sphereCentreMm);
}

TEST_CASE("the outline puts a clean sphere where the config has it, on every material", "[sim][sphere]") {
  std::mt19937_64 rng(2026);
  int estimates = 0;
  for (const auto& [w, h] : {std::pair{64, 48}, std::pair{170, 128}, std::pair{255, 192}}) {
    const SimRigConfig config = SimRigConfig::defaults().withResolution(w, h);
    for (const std::string name : {"spectralon", "fluorescent-orange", "glossy-paint", "speckled", "white-cloth"}) {
      const Renderer renderer(config, loadMaterialFile(kMaterials / (name + ".toml")), 7);
      for (const double beta : {30.0, 60.0, 90.0, 120.0, 150.0}) {
        const NoisyImage img = noisy(renderer.signalRate(stateAt(beta)), rng);
        const auto e = estimateSpherePosition(nominalAt(config, beta), img.rate, img.variance);
        INFO(name << " at " << beta << "°, " << w << "×" << h);
        if (!e) {  // at 150° the lit limb is a ±60° arc: a glossy coat's may be too thin to tell
          CHECK(beta >= 150.0);
          continue;
        }
        ++estimates;
        INFO("tilt " << e->tiltDeg << "° ± " << e->sigmaTiltDeg << ", " << e->edgePoints << " points, arc " << e->arcDeg
                     << "°, rms " << e->rmsResidualPx << " px, depth " << e->depthOffsetMm << " ± " << e->sigmaDepthMm);
        // Within 3σ (σ with the grid floor) of zero, so never a false alarm at the 0.1° tolerance.
        CHECK(e->tiltDeg <= 3.0 * e->sigmaTiltDeg);
        CHECK(e->tiltDeg - 3.0 * e->sigmaTiltDeg < 0.1);
        CHECK(e->rmsResidualPx < 0.6);  // point sampling: the edge is uniform within ±½ px
        CHECK(std::abs(e->depthOffsetMm) < 4.0 * e->sigmaDepthMm + 0.5);
      }
    }
  }
  CHECK(estimates >= 46);
}

TEST_CASE("the outline finds a sphere off the turntable axis by what it is off", "[sim][sphere]") {
  // Random displacements up to ±0.6 mm across and along the line of sight at random angles: the
  // error of the measured lateral offset against the injected one, in units of the reported σ
  // (with the grid floor), stays within 3 in at least 95 % of cases — σ is honest. These seeds
  // are not the tuning trials' (the figures case below, seeds 1000 + width).
  const SimRigConfig config = SimRigConfig::defaults().withResolution(170, 128);
  const Renderer renderer(config, loadMaterialFile(kMaterials / "fluorescent-orange.toml"), 3);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> mm(-0.6, 0.6), angle(30.0, 150.0);
  int within = 0, trials = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Vector3d d(mm(rng), mm(rng), mm(rng));
    const double beta = angle(rng);
    const NoisyImage img = noisy(renderer.signalRate(stateAt(beta, d)), rng);
    const RigGeometry nominal = nominalAt(config, beta);
    const auto e = estimateSpherePosition(nominal, img.rate, img.variance);
    INFO("trial " << trial << " at " << beta << "°, displaced " << d.transpose());
    REQUIRE(e.has_value());
    ++trials;
    const RigGeometry moved = displacedSphereRig(config.geometry, beta, d);
    const Eigen::Vector3d truth = moved.sphereCentreMm - nominal.sphereCentreMm;
    // x and y are across the line of sight (the sphere is on the optical axis).
    const double sigmaMm = e->sigmaTiltDeg * std::numbers::pi / 180.0 * nominal.sphereRadiusMm;
    const double errorMm = std::hypot(e->offsetMm.x() - truth.x(), e->offsetMm.y() - truth.y());
    INFO("trial " << trial << " at " << beta << "°: injected " << truth.transpose() << " mm, measured "
                  << e->offsetMm.transpose() << ", σ " << sigmaMm << " mm");
    CHECK(errorMm < 0.15);  // ≈ 0.2 px at this size
    if (errorMm <= 3.0 * sigmaMm) ++within;
  }
  INFO(within << " of " << trials << " within 3σ");
  CHECK(within >= 38);
}

TEST_CASE("a sphere 0.6 mm off the axis is beyond a 0.1° tolerance where it is across the view", "[sim][sphere]") {
  for (const auto& [w, h] : {std::pair{170, 128}, std::pair{255, 192}}) {
    const SimRigConfig config = SimRigConfig::defaults().withResolution(w, h);
    const Renderer renderer(config, loadMaterialFile(kMaterials / "spectralon.toml"), 5);
    std::mt19937_64 rng(5);
    const Eigen::Vector3d d(0.6, 0.0, 0.0);  // across the view by 0.6 cos β, along it by 0.6 sin β
    for (const double beta : {30.0, 45.0, 60.0}) {
      const NoisyImage img = noisy(renderer.signalRate(stateAt(beta, d)), rng);
      const RigGeometry nominal = nominalAt(config, beta);
      const auto e = estimateSpherePosition(nominal, img.rate, img.variance);
      REQUIRE(e.has_value());
      const double expected = expectedTiltDeg(config.geometry, beta, d);
      INFO(w << "×" << h << " at " << beta << "°: tilt " << e->tiltDeg << " ± " << e->sigmaTiltDeg << ", expected " << expected);
      CHECK(std::abs(e->tiltDeg - expected) < 3.0 * e->sigmaTiltDeg);
      CHECK(e->tiltDeg - 3.0 * e->sigmaTiltDeg > 0.1);  // the engine's "off"
    }
  }
}

TEST_CASE("a principal point half a pixel off shows as the sphere off by half a pixel", "[sim][sphere]") {
  const SimRigConfig config = SimRigConfig::defaults().withResolution(255, 192);
  const Renderer renderer(config, loadMaterialFile(kMaterials / "white-paper.toml"), 9);
  std::mt19937_64 rng(9);
  const NoisyImage img = noisy(renderer.signalRate(stateAt(60.0)), rng);
  RigGeometry believed = nominalAt(config, 60.0);
  believed.camera.principalXPx -= 0.5;  // the config's principal point, half a pixel left of the truth
  const auto e = estimateSpherePosition(believed, img.rate, img.variance);
  REQUIRE(e.has_value());
  // The image shows the sphere 0.5 px right of where this camera would put it.
  CHECK(e->lateralOffsetPx == Approx(0.5).margin(0.1));
  CHECK(e->offsetMm.x() > 0.0);
  const double radiusPx = believed.camera.focalPx * believed.sphereRadiusMm / believed.sphereCentreMm.z();
  CHECK(e->tiltDeg == Approx(0.5 / radiusPx * 180.0 / std::numbers::pi).margin(0.08));
}

TEST_CASE("no outline estimate where the limb is in shadow or the image is dark", "[sim][sphere]") {
  const SimRigConfig config = SimRigConfig::defaults().withResolution(170, 128);
  const Renderer renderer(config, loadMaterialFile(kMaterials / "spectralon.toml"), 1);
  std::mt19937_64 rng(1);
  // β = 5°: the light is behind the camera, the whole outline is the rim's shadow line.
  const NoisyImage front = noisy(renderer.signalRate(stateAt(5.0)), rng);
  CHECK_FALSE(estimateSpherePosition(nominalAt(config, 5.0), front.rate, front.variance).has_value());
  const std::vector<float> black(front.rate.size(), 0.0f), unit(front.rate.size(), 1.0f);
  CHECK_FALSE(estimateSpherePosition(nominalAt(config, 60.0), black, unit).has_value());
  // A sphere far outside the search annulus (12 mm off: 15 px at this size, the margin is 5 px).
  const NoisyImage far = noisy(renderer.signalRate(stateAt(60.0, Eigen::Vector3d(12.0, 0.0, 0.0))), rng);
  const auto e = estimateSpherePosition(nominalAt(config, 60.0), far.rate, far.variance);
  CHECK((!e || e->tiltDeg > 5.0));  // if part of it is found, it is never called where it should be
  // A noisy image (a short probe: SNR ~20 on the body) is no evidence either way.
  {
    NoisyImage probe = noisy(renderer.signalRate(stateAt(60.0)), rng);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (std::size_t i = 0; i < probe.rate.size(); ++i) {
      probe.variance[i] = std::max(probe.variance[i], std::pow(0.05f * probe.rate[i], 2.0f)) + 1e-6f;
      probe.rate[i] += static_cast<float>(std::sqrt(static_cast<double>(probe.variance[i])) * gauss(rng));
    }
    CHECK_FALSE(estimateSpherePosition(nominalAt(config, 60.0), probe.rate, probe.variance).has_value());
  }
  const std::vector<float> wrongSize(10, 0.0f);
  CHECK_THROWS_AS(estimateSpherePosition(nominalAt(config, 60.0), wrongSize, wrongSize), InvalidInput);
}

// Not a check: prints the figures docs/calibration.md quotes (the tuning trials of the grid
// floor): `build/tests/sim/brrdf_sim_tests "[.figures]"`.
TEST_CASE("figures: the outline's error over random displacements", "[.figures]") {
  for (const auto& [w, h] : {std::pair{170, 128}, std::pair{255, 192}, std::pair{680, 512}}) {
    const SimRigConfig config = SimRigConfig::defaults().withResolution(w, h);
    for (const std::string name : {"spectralon", "fluorescent-orange", "glossy-paint"}) {
      const Renderer renderer(config, loadMaterialFile(kMaterials / (name + ".toml")), 5);
      std::mt19937_64 rng(1000 + w);
      std::uniform_real_distribution<double> mm(-0.6, 0.6), angle(30.0, 150.0);
      std::vector<double> ex, ey, zx;
      for (int t = 0; t < (w > 300 ? 8 : 30); ++t) {
        const Eigen::Vector3d d(mm(rng), mm(rng), mm(rng));
        const double beta = angle(rng);
        const NoisyImage img = noisy(renderer.signalRate(stateAt(beta, d)), rng);
        const RigGeometry nominal = nominalAt(config, beta);
        const auto e = estimateSpherePosition(nominal, img.rate, img.variance);
        if (!e) { std::printf("%d %s beta %.1f none\n", w, name.c_str(), beta); continue; }
        const RigGeometry moved = displacedSphereRig(config.geometry, beta, d);
        const Eigen::Vector3d truth = moved.sphereCentreMm - nominal.sphereCentreMm;
        const double pxPerMm = nominal.camera.focalPx / nominal.sphereCentreMm.z();
        ex.push_back((e->offsetMm.x() - truth.x()) * pxPerMm);
        ey.push_back((e->offsetMm.y() - truth.y()) * pxPerMm);
        zx.push_back(e->sigmaTiltDeg);
      }
      auto rms = [](const std::vector<double>& v) { double s = 0; for (double x : v) s += x * x; return std::sqrt(s / static_cast<double>(v.size())); };
      auto worst = [](const std::vector<double>& v) { double s = 0; for (double x : v) s = std::max(s, std::abs(x)); return s; };
      std::printf("%d %s: n %zu err px x rms %.3f worst %.3f, y rms %.3f worst %.3f; sigma tilt mean %.4f deg\n", w, name.c_str(), ex.size(), rms(ex), worst(ex), rms(ey), worst(ey),
                  std::accumulate(zx.begin(), zx.end(), 0.0) / static_cast<double>(zx.size()));
    }
  }
}
