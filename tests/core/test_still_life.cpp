// test_still_life.cpp — spheres on a ground plane: the ground's Lambertian radiometry, hard and
// soft shadows, area lights against their point-light limit, a sphere that matches renderSphere.
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/render.hpp"
#include "brrdf/core/representation.hpp"
#include "brrdf/core/still_life.hpp"

using namespace brrdf;

namespace {

constexpr int kResolution = 16;

std::vector<std::vector<float>> whiteLambertian(const PairSet& pairs) {
  const std::size_t bins = AngularBinning(kResolution).binCount();
  std::vector<std::vector<float>> means(pairs.size());
  for (std::size_t p = 0; p < pairs.size(); ++p)
    means[p].assign(bins, pairs[p].isDiagonal() ? static_cast<float>(1.0 / std::numbers::pi) : 0.0f);
  return means;
}

struct Fixture {
  PairSet pairs;
  PairWeights weights = pairWeights(pairs, cieD65());
  std::vector<std::vector<XyzTable>> materials;
  std::vector<Eigen::Vector3d> whites{weights.whiteXyz};
  Fixture() {
    materials.push_back({XyzTable(weights, whiteLambertian(pairs), std::vector<std::uint8_t>(AngularBinning(kResolution).binCount(), 1),
                                  kResolution)});
  }
};

/// A camera straight above the origin looking down at the ground (no spheres unless added).
StillLife topView(int px) {
  StillLife s;
  s.eye = {0.0, 20.0, 0.0};
  s.lookAt = {0.0, 0.0, 0.001};  // a hair off vertical: the camera's up is defined
  s.fovDeg = 40;
  s.widthPx = s.heightPx = px;
  s.groundAlbedo = 0.5;
  return s;
}

std::size_t centreIndex(const StillLifeImage& img) {
  return static_cast<std::size_t>(img.heightPx / 2) * static_cast<std::size_t>(img.widthPx) + static_cast<std::size_t>(img.widthPx / 2);
}

}  // namespace

TEST_CASE("still life: the ground is Lambertian, albedo · white · cosθi", "[render][still-life]") {
  Fixture f;
  StillLife s = topView(33);
  const double theta = 50.0 * std::numbers::pi / 180;
  s.lights.push_back({Eigen::Vector3d(std::sin(theta), std::cos(theta), 0.0), 0, 2.0});
  const StillLifeImage img = renderStillLife(s, f.materials, f.whites);
  REQUIRE(img.object[centreIndex(img)] == 1);
  const Eigen::Vector3d expected = 0.5 * 2.0 * std::cos(theta) * f.weights.whiteXyz;
  for (std::size_t i = 0; i < img.xyz.size(); ++i) {
    REQUIRE(img.object[i] == 1);  // the whole view is ground
    REQUIRE(img.xyz[i].cast<double>().isApprox(expected, 1e-6));
  }
}

TEST_CASE("still life: a sphere casts a hard shadow under a distant light, a soft one under an area light", "[render][still-life]") {
  Fixture f;
  StillLife s = topView(129);
  // A sphere floating at height 3, lit from 45° in the x–y plane: its shadow lies 3 to the −x side,
  // under a camera straight above it.
  s.spheres.push_back({{6.0, 3.0, 0.0}, 1.0, 0});
  s.eye = {3.0, 30.0, 0.0};
  s.lookAt = {3.0, 0.0, 0.001};
  const Eigen::Vector3d towards = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
  // Per ground pixel against the same scene without the sphere: dark (umbra), partial (penumbra), lit.
  const auto classify = [&](const StillLife& scene) {
    StillLife empty = scene;
    empty.spheres.clear();
    const StillLifeImage img = renderStillLife(scene, f.materials, f.whites), ref = renderStillLife(empty, f.materials, f.whites);
    std::array<std::size_t, 3> n{};
    for (std::size_t i = 0; i < img.xyz.size(); ++i) {
      if (img.object[i] != 1) continue;
      const double y = img.xyz[i].y(), full = ref.xyz[i].y();
      REQUIRE(full > 0);
      REQUIRE(y <= full * (1 + 1e-6));  // a shadow only takes light away
      ++n[y < 1e-9 * full ? 0 : y < full * (1 - 1e-6) ? 1 : 2];
    }
    return n;
  };
  s.lights.push_back({towards, 0, 1.0});
  const auto hard = classify(s);
  INFO("hard: dark " << hard[0] << ", partial " << hard[1] << ", lit " << hard[2]);
  CHECK(hard[0] > 60);    // the umbra (about 150 px: an ellipse of 1 × √2 at 0.17 per px)
  CHECK(hard[1] == 0);    // a distant point light has no penumbra
  CHECK(hard[2] > 1000);

  s.lights.clear();
  s.areaLights.push_back(AreaLight{Eigen::Vector3d(6.0, 3.0, 0.0) + 9.0 * towards, 2.0, 0, 1.0, 64});
  const auto soft = classify(s);
  INFO("soft: dark " << soft[0] << ", partial " << soft[1] << ", lit " << soft[2]);
  CHECK(soft[1] > 200);        // a penumbra
  CHECK(soft[0] < hard[0]);    // a smaller umbra than the point light's
}

TEST_CASE("still life: an area light of radius 0 is a point light with 1/d² falloff", "[render][still-life]") {
  Fixture f;
  StillLife s = topView(33);
  s.areaLights.push_back(AreaLight{{0.0, 4.0, 0.0}, 0.0, 0, 3.0, 5});
  const StillLifeImage img = renderStillLife(s, f.materials, f.whites);
  // At the origin (the image centre, to half a pixel): irradiance = scale, straight down.
  const std::size_t c = centreIndex(img);
  CHECK(img.xyz[c].y() == Approx(0.5 * 3.0 * f.weights.whiteXyz.y()).epsilon(2e-3));
  // Everywhere: scale · (d0/d)² · cosθi, the disc facing straight down (cosθ at the light = cosθi).
  std::size_t checked = 0;
  for (int y = 0; y < img.heightPx; y += 4)
    for (int x = 0; x < img.widthPx; x += 4) {
      const std::size_t i = static_cast<std::size_t>(y * img.widthPx + x);
      // Where this pixel's ray meets the ground: recompute it as the renderer does.
      const double tanHalf = std::tan(20.0 * std::numbers::pi / 180);
      const double u = ((x + 0.5) / img.widthPx * 2 - 1) * tanHalf, v = (1 - (y + 0.5) / img.heightPx * 2) * tanHalf;
      const Eigen::Vector3d forward = (s.lookAt - s.eye).normalized();
      const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized(), up = forward.cross(right);
      const Eigen::Vector3d d = (forward + u * right + v * up).normalized();
      const Eigen::Vector3d p = s.eye - s.eye.y() / d.y() * d;
      const Eigen::Vector3d toLight = Eigen::Vector3d(0, 4, 0) - p;
      const double cosI = toLight.normalized().y();
      const double expected = 0.5 * 3.0 * f.weights.whiteXyz.y() * 16.0 / toLight.squaredNorm() * cosI * cosI;
      REQUIRE(img.xyz[i].y() == Approx(expected).epsilon(1e-6));
      ++checked;
    }
  CHECK(checked > 50);
  // The same light seen by a lone sphere at the origin: one sample, scale 3, straight up.
  const std::vector<DirectionalLight> distant = distantLights(AreaLight{{0.0, 4.0, 0.0}, 0.0, 0, 3.0, 5});
  REQUIRE(distant.size() == 5);
  double total = 0;
  for (const DirectionalLight& l : distant) {
    total += l.scale;
    CHECK(l.towardsLight.isApprox(Eigen::Vector3d::UnitY()));
  }
  CHECK(total == Approx(3.0));
}

TEST_CASE("still life: a white sphere seen from afar matches renderSphere", "[render][still-life]") {
  Fixture f;
  StillLife s;
  s.spheres.push_back({{0.0, 0.0, 0.0}, 1.0, 0});
  s.eye = {0.0, 0.0, -2000.0};  // nearly orthographic, as renderSphere's camera
  s.lookAt = {0.0, 0.0, 0.0};
  s.fovDeg = 2 * std::atan(1.0 / 0.96 / 2000.0) * 180 / std::numbers::pi;  // the sphere fills 0.96 of the half image
  s.widthPx = s.heightPx = 65;
  s.groundAlbedo = 0;
  const DirectionalLight light = rigLight(35.0);
  s.lights.push_back(light);
  // The ground plane y = 0 cuts the sphere's view in half: lift the sphere clear of it.
  s.spheres[0].centre.y() = 1e4;
  s.eye.y() = s.lookAt.y() = 1e4;
  const StillLifeImage life = renderStillLife(s, f.materials, f.whites);
  const std::vector<XyzTable> tables{f.materials[0][0]};
  const std::vector<DirectionalLight> lights{light};
  const SphereImage sphere = renderSphere(tables, lights, 65);
  std::size_t compared = 0;
  for (std::size_t i = 0; i < sphere.xyz.size(); ++i) {
    // Off the limb, where a pinhole 2000 radii away and an orthographic camera see the same normal.
    if (!sphere.onSphere[i] || life.object[i] != 2 || sphere.xyz[i].y() < 0.05f) continue;
    REQUIRE(life.xyz[i].y() == Approx(sphere.xyz[i].y()).margin(5e-3));
    ++compared;
  }
  CHECK(compared > 2000);
  CHECK(stillLifeExposure(life) == Approx(displayExposure(sphere)).epsilon(0.02));
}

TEST_CASE("still life: bad scenes are refused naming what is wrong", "[render][still-life]") {
  Fixture f;
  StillLife s = sphereRow(2, 64);
  s.lights.push_back(rigLight(30.0));
  CHECK_THROWS_WITH(renderStillLife(s, f.materials, f.whites), Catch::Contains("material 1"));  // two spheres, one material
  s.spheres.pop_back();
  s.widthPx = 4;
  CHECK_THROWS_WITH(renderStillLife(s, f.materials, f.whites), Catch::Contains("8…8192"));
  s.widthPx = 64;
  s.lights.back().illuminant = 3;
  CHECK_THROWS_WITH(renderStillLife(s, f.materials, f.whites), Catch::Contains("illuminant 3"));
  s.lights.back().illuminant = 0;
  s.areaLights.push_back(AreaLight{{0.0, 0.0, 0.0}, 1.0, 0, 1.0, 8});
  CHECK_THROWS_WITH(renderStillLife(s, f.materials, f.whites), Catch::Contains("area light"));
  s.areaLights.clear();
  s.eye = s.lookAt;
  CHECK_THROWS_WITH(renderStillLife(s, f.materials, f.whites), Catch::Contains("camera"));
  // A scene's area lights reach the sphere renderer's choice as distant lights.
  RenderScene scene;
  scene.lights.push_back(rigLight(10.0));
  scene.areaLights.push_back(AreaLight{{0.0, 5.0, -5.0}, 1.0, 0, 1.0, 6});
  CHECK(scene.sphereLights().size() == 7);
}
