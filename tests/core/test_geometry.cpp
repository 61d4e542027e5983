// test_geometry.cpp — the rig in the camera frame: per-pixel directions, bin images, outline fits.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include <Eigen/Geometry>

#include "brrdf/core/error.hpp"
#include "brrdf/core/geometry.hpp"

using namespace brrdf;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRadToDeg = 180.0 / kPi;

// Radius in px of an on-axis sphere's outline: f tan α with sin α = r / D.
double onAxisRadiusPx(const RigGeometry& rig) {
  const double d = rig.sphereCentreMm.norm();
  const double r = rig.sphereRadiusMm;
  return rig.camera.focalPx * r / std::sqrt(d * d - r * r);
}

// The exact projection of a sphere (field angle γ, angular radius α) is an ellipse with its
// major axis radial; in normalized image coordinates, K = cos²α − sin²γ, its centre lies at
// sinγ cosγ / K and its semi-axes are sinα cosα / K and sinα / √K. Returns (centre, mean radius)
// in px. Derived independently in docs/geometry.md §5.
std::pair<Eigen::Vector2d, double> exactOutline(const RigGeometry& rig) {
  const Eigen::Vector3d c = rig.sphereCentreMm;
  const double gamma = std::acos(c.z() / c.norm());
  const double alpha = std::asin(rig.sphereRadiusMm / c.norm());
  const double k = std::cos(alpha) * std::cos(alpha) - std::sin(gamma) * std::sin(gamma);
  const double centreT = std::sin(gamma) * std::cos(gamma) / k;
  const double a = std::sin(alpha) * std::cos(alpha) / k;
  const double b = std::sin(alpha) / std::sqrt(k);
  const Eigen::Vector2d azimuth = Eigen::Vector2d(c.x(), c.y()).normalized();
  const double f = rig.camera.focalPx;
  const Eigen::Vector2d centre(rig.camera.principalXPx + f * centreT * azimuth.x(),
                               rig.camera.principalYPx + f * centreT * azimuth.y());
  return {centre, 0.5 * f * (a + b)};
}

// Box-filtered silhouette of the sphere (1 inside, 0 outside), written independently of the code
// under test: a ray is inside when its angle to the centre direction is below α. Pixels near the
// outline are supersampled s × s.
std::vector<float> renderSilhouette(const RigGeometry& rig, int s = 16) {
  const CameraIntrinsics& cam = rig.camera;
  const Eigen::Vector3d axis = rig.sphereCentreMm.normalized();
  const double cosAlpha =
      std::sqrt(1.0 - std::pow(rig.sphereRadiusMm / rig.sphereCentreMm.norm(), 2));
  const double alpha = std::acos(cosAlpha);
  const double bandRad = 3.0 / cam.focalPx;
  const auto ray = [&cam](double x, double y) {
    return Eigen::Vector3d((x - cam.principalXPx) / cam.focalPx,
                           (y - cam.principalYPx) / cam.focalPx, 1.0)
        .normalized();
  };
  std::vector<float> img(static_cast<std::size_t>(cam.widthPx) * cam.heightPx, 0.0f);
  for (int y = 0; y < cam.heightPx; ++y) {
    for (int x = 0; x < cam.widthPx; ++x) {
      const double ang = std::acos(std::min(1.0, ray(x + 0.5, y + 0.5).dot(axis)));
      float v = 0.0f;
      if (ang < alpha - bandRad) {
        v = 1.0f;
      } else if (ang < alpha + bandRad) {
        int inside = 0;
        for (int j = 0; j < s; ++j)
          for (int i = 0; i < s; ++i)
            if (ray(x + (i + 0.5) / s, y + (j + 0.5) / s).dot(axis) >= cosAlpha) ++inside;
        v = static_cast<float>(inside) / static_cast<float>(s * s);
      }
      img[static_cast<std::size_t>(y) * cam.widthPx + x] = v;
    }
  }
  return img;
}

std::size_t maskCount(const SphereView& v) {
  std::size_t count = 0;
  for (const std::uint8_t m : v.mask) count += m;
  return count;
}

}  // namespace

TEST_CASE("default rig: a ~800 px sphere in a 1360 × 1024 frame", "[geometry]") {
  const RigGeometry rig = RigGeometry::defaultRig(30.0);
  CHECK_NOTHROW(rig.validate());
  CHECK(rig.camera.widthPx == 1360);
  CHECK(rig.camera.heightPx == 1024);
  CHECK(rig.betaDeg == 30.0);
  const double radiusPx = onAxisRadiusPx(rig);
  CHECK(2.0 * radiusPx > 780.0);
  CHECK(2.0 * radiusPx < 820.0);
  CHECK(2.0 * radiusPx < rig.camera.heightPx);  // the whole outline is in the frame
}

TEST_CASE("the light moves on a circle about the turntable axis", "[geometry]") {
  RigGeometry rig = RigGeometry::defaultRig(0.0);
  const Eigen::Vector3d c = rig.sphereCentreMm;
  // β = 0: on the optical axis, behind the camera.
  CHECK((rig.lightPositionMm() - Eigen::Vector3d(0, 0, -500)).norm() < 1e-9);
  for (const double beta : {5.0, 70.0, 150.0}) {
    rig.betaDeg = beta;
    const Eigen::Vector3d l = rig.lightPositionMm();
    CHECK((l - c).norm() == Approx(rig.lightDistanceMm));
    CHECK(l.y() == Approx(0.0).margin(1e-9));  // stays in the turntable plane
    // β is the angle light–sphere–camera.
    const double angle = std::acos((l - c).normalized().dot((-c).normalized())) * kRadToDeg;
    CHECK(angle == Approx(beta).epsilon(1e-12));
  }
  rig.betaDeg = 90.0;
  rig.lightElevationDeg = 30.0;
  const Eigen::Vector3d l = rig.lightPositionMm();
  CHECK(l.y() == Approx(-750.0));  // raised: image up is −y
  CHECK((l - c).norm() == Approx(rig.lightDistanceMm));
}

TEST_CASE("intersectPixel: front pole, misses, directions", "[geometry]") {
  const RigGeometry rig = RigGeometry::defaultRig(0.0);
  // The principal point sees the sphere's front pole: normal −z, 960 mm away, ωi = ωo at β = 0.
  const auto pole = intersectPixel(rig, 680.0, 512.0);
  REQUIRE(pole.has_value());
  CHECK((pole->normal - Eigen::Vector3d(0, 0, -1)).norm() < 1e-12);
  CHECK(pole->positionMm.z() == Approx(960.0));
  CHECK((pole->wi - pole->wo).norm() < 1e-12);
  CHECK((pole->wo - Eigen::Vector3d(0, 0, -1)).norm() < 1e-12);
  // Just inside and just outside the outline along the image x axis.
  const double radiusPx = onAxisRadiusPx(rig);
  const auto inside = intersectPixel(rig, 680.0 + radiusPx - 0.01, 512.0);
  REQUIRE(inside.has_value());
  CHECK(inside->normal.dot(inside->wo) >= 0.0);
  CHECK(inside->normal.dot(inside->wo) < 0.02);  // grazing
  CHECK(inside->normal.x() > 0.99);
  CHECK_FALSE(intersectPixel(rig, 680.0 + radiusPx + 0.01, 512.0).has_value());
  CHECK_FALSE(intersectPixel(rig, 5.0, 5.0).has_value());
  // The hit is on the sphere, on the ray, and wi points at the light.
  const auto p = intersectPixel(rig, 900.25, 300.75);
  REQUIRE(p.has_value());
  CHECK((p->positionMm - rig.sphereCentreMm).norm() == Approx(rig.sphereRadiusMm).epsilon(1e-12));
  CHECK(p->wo.cross(rig.camera.rayDirection(900.25, 300.75)).norm() < 1e-12);
  CHECK(p->wi.cross((rig.lightPositionMm() - p->positionMm).normalized()).norm() < 1e-12);
  const Eigen::Vector2d back = rig.camera.project(p->positionMm);
  CHECK(back.x() == Approx(900.25));
  CHECK(back.y() == Approx(300.75));
}

TEST_CASE("sphere view: unit normals facing the camera, mask area π r²", "[geometry]") {
  const RigGeometry rig = RigGeometry::defaultRig(0.0);
  const SphereView view = computeSphereView(rig);
  const std::size_t pixels = static_cast<std::size_t>(rig.camera.widthPx) * rig.camera.heightPx;
  REQUIRE(view.widthPx == rig.camera.widthPx);
  REQUIRE(view.heightPx == rig.camera.heightPx);
  REQUIRE(view.mask.size() == pixels);
  REQUIRE(view.normal.size() == pixels);
  REQUIRE(view.cosThetaI.size() == pixels);
  std::size_t bad = 0;
  for (std::size_t k = 0; k < pixels; ++k) {
    if (!view.mask[k]) continue;
    const Eigen::Vector3d n = view.normal[k].cast<double>();
    const Eigen::Vector3d wi = view.wi[k].cast<double>();
    const Eigen::Vector3d wo = view.wo[k].cast<double>();
    if (std::abs(n.norm() - 1.0) > 1e-6 || std::abs(wi.norm() - 1.0) > 1e-6 ||
        std::abs(wo.norm() - 1.0) > 1e-6 || !(n.dot(wo) > 0.0) || !(n.dot(wi) > 0.0) ||
        std::abs(static_cast<double>(view.cosThetaI[k]) - n.dot(wi)) > 1e-6)
      ++bad;
  }
  CHECK(bad == 0);
  // At β = 0 the lit cap (seen from 1500 mm) contains the visible one (seen from 1000 mm): the
  // mask is the whole disc, π r² pixel centres to within the rim's pixel count.
  const double r = onAxisRadiusPx(rig);
  const double area = kPi * r * r;
  CHECK(static_cast<double>(maskCount(view)) == Approx(area).epsilon(0.002));
  // The pixel whose centre is nearest the projected centre looks straight at the front pole.
  const std::size_t centre = 511 * static_cast<std::size_t>(view.widthPx) + 679;
  REQUIRE(view.mask[centre] == 1);
  CHECK(static_cast<double>(view.normal[centre].z()) < -0.9999);
  CHECK(static_cast<double>(view.wi[centre].dot(view.wo[centre])) > std::cos(0.1 / kRadToDeg));
  // Outside the outline nothing is marked and the vectors stay zero.
  CHECK(view.mask[0] == 0);
  CHECK(view.normal[0].isZero());
}

TEST_CASE("sphere view: small β keeps ωi ≈ ωo at the centre, β = 90° lights half the disc",
          "[geometry]") {
  const RigGeometry rig0 = RigGeometry::defaultRig(0.0);
  const double full = static_cast<double>(maskCount(computeSphereView(rig0)));
  const std::size_t centre = 511 * static_cast<std::size_t>(rig0.camera.widthPx) + 679;
  for (const double beta : {2.0, 5.0}) {
    const SphereView view = computeSphereView(RigGeometry::defaultRig(beta));
    REQUIRE(view.mask[centre] == 1);
    // The angle between ωi and ωo at the front pole is β seen from a point 40 mm closer: ≤ β·1.03.
    const double angle =
        std::acos(static_cast<double>(view.wi[centre].dot(view.wo[centre]))) * kRadToDeg;
    CHECK(angle > beta);
    CHECK(angle < beta * 1.03);
    CHECK(static_cast<double>(maskCount(view)) > 0.95 * full);
  }
  const SphereView side = computeSphereView(RigGeometry::defaultRig(90.0));
  const double litFraction = static_cast<double>(maskCount(side)) / full;
  CHECK(litFraction > 0.45);
  CHECK(litFraction < 0.55);
  // The light is on +x: every lit pixel's normal leans that way or faces the camera.
  for (std::size_t k = 0; k < side.mask.size(); ++k)
    if (side.mask[k]) REQUIRE(static_cast<double>(side.normal[k].x()) > -0.1);
}

TEST_CASE("bin index image agrees with per-pixel binning and with the sphere view",
          "[geometry]") {
  const AngularBinning bins(32);
  for (const double beta : {5.0, 70.0}) {
    const RigGeometry rig = RigGeometry::defaultRig(beta);
    const BinIndexImage image = computeBinIndexImage(rig, bins);
    const SphereView view = computeSphereView(rig);
    REQUIRE(image.widthPx == rig.camera.widthPx);
    REQUIRE(image.heightPx == rig.camera.heightPx);
    REQUIRE(image.resolution == 32);
    REQUIRE(image.bin.size() == view.mask.size());
    std::size_t maskMismatch = 0, outOfRange = 0, binMismatch = 0, compared = 0;
    for (std::size_t k = 0; k < image.bin.size(); ++k) {
      if ((image.bin[k] >= 0) != (view.mask[k] == 1)) ++maskMismatch;
      if (image.bin[k] >= static_cast<std::int32_t>(bins.binCount())) ++outOfRange;
    }
    // The bin image runs in float; the mask may differ only at grazing rim pixels (n·wo ≈ 0).
    CHECK(maskMismatch <= 5);
    CHECK(outOfRange == 0);
    for (int y = 0; y < image.heightPx; y += 3) {
      for (int x = 0; x < image.widthPx; x += 2) {
        const std::int32_t b = image.bin[static_cast<std::size_t>(y) * image.widthPx + x];
        if (b < 0) continue;
        const auto p = intersectPixel(rig, x + 0.5, y + 0.5);
        REQUIRE(p.has_value());
        const std::size_t expected = bins.binIndex(toHalfDiffWorld(p->normal, p->wi, p->wo));
        ++compared;
        if (static_cast<std::size_t>(b) == expected) continue;
        ++binMismatch;
        // A float/double disagreement is a pixel on a bin boundary: the neighbouring bin.
        const auto got = bins.binCoords(static_cast<std::size_t>(b));
        const auto want = bins.binCoords(expected);
        for (int axis = 0; axis < 3; ++axis) CHECK(std::abs(got[axis] - want[axis]) <= 1);
      }
    }
    CHECK(compared > 50000);
    CHECK(static_cast<double>(binMismatch) < 1e-3 * static_cast<double>(compared));
  }
}

TEST_CASE("bin index image: θd ≈ β/2 across the sphere, the highlight at the bisector",
          "[geometry]") {
  const AngularBinning bins(32);
  const double halfBinDeg = 90.0 / 32 / 2;
  for (const double beta : {10.0, 70.0, 150.0}) {
    const RigGeometry rig = RigGeometry::defaultRig(beta);
    const BinIndexImage image = computeBinIndexImage(rig, bins);
    // Camera (1000 mm) and light (1500 mm) see the 40 mm sphere under at most 2.3° and 1.5°, so
    // the angle between ωi and ωo is β ± 3.8° and θd = β/2 ± 1.9°, plus half a bin.
    std::set<int> thetaHBins;
    std::size_t valid = 0;
    for (const std::int32_t b : image.bin) {
      if (b < 0) continue;
      ++valid;
      const HalfDiff c = bins.binCentre(static_cast<std::size_t>(b));
      REQUIRE(std::abs(c.thetaDRad * kRadToDeg - beta / 2) <= 1.9 + halfBinDeg + 0.05);
      thetaHBins.insert(bins.binCoords(static_cast<std::size_t>(b))[0]);
    }
    CHECK(valid > 10000);
    // The surface normal sweeps through the bisector of ωi and ωo somewhere on the visible, lit
    // sphere, so the highlight (θh bins 0–2, θh < 9/N² · 90° = 0.8°) is sampled at every β; the
    // mirror point itself rarely falls on a pixel centre (θh bin 0 is only 0.09° wide at N = 32).
    INFO("beta " << beta << ", lowest theta_h bin " << *thetaHBins.begin());
    CHECK(*thetaHBins.begin() <= 2);
    CHECK(thetaHBins.size() > 16);
  }
}

TEST_CASE("bin index image of the full frame covers the visible, lit sphere", "[geometry]") {
  // Speed is the benchmark's business (bench/core_bench.cpp, docs/performance.md), not a test's.
  const RigGeometry rig = RigGeometry::defaultRig(45.0);
  const AngularBinning bins(64);
  const BinIndexImage image = computeBinIndexImage(rig, bins);
  std::size_t valid = 0;
  for (const std::int32_t b : image.bin) valid += b >= 0 ? 1u : 0u;
  CHECK(valid > 200000);
}

TEST_CASE("outline fit recovers an antialiased sphere to 0.05 px", "[geometry]") {
  SECTION("on the axis, principal point off the pixel grid: a true circle") {
    RigGeometry rig = RigGeometry::defaultRig(0.0);
    rig.camera.principalXPx = 680.3;
    rig.camera.principalYPx = 511.7;
    const std::vector<float> img = renderSilhouette(rig);
    const auto fit = fitSphereCircle(img, rig.camera.widthPx, rig.camera.heightPx, 0.5f);
    REQUIRE(fit.has_value());
    CHECK(std::abs(fit->centreXPx - 680.3) < 0.05);
    CHECK(std::abs(fit->centreYPx - 511.7) < 0.05);
    CHECK(std::abs(fit->radiusPx - onAxisRadiusPx(rig)) < 0.05);
    CHECK(fit->rmsResidualPx < 0.1);
    CHECK(fit->edgePoints > 3000);
  }
  SECTION("off the axis: the outline is the ellipse of the exact projection") {
    RigGeometry rig = RigGeometry::defaultRig(0.0);
    rig.sphereCentreMm = Eigen::Vector3d(12.0, -7.0, 1000.0);
    const auto [centre, radius] = exactOutline(rig);
    const std::vector<float> img = renderSilhouette(rig);
    const auto fit = fitSphereCircle(img, rig.camera.widthPx, rig.camera.heightPx, 0.5f);
    REQUIRE(fit.has_value());
    CHECK(std::abs(fit->centreXPx - centre.x()) < 0.05);
    CHECK(std::abs(fit->centreYPx - centre.y()) < 0.05);
    CHECK(std::abs(fit->radiusPx - radius) < 0.05);
    // The ellipse is not the projection of the centre: that lies ~0.3 px closer to the axis here.
    const Eigen::Vector2d projected = rig.camera.project(rig.sphereCentreMm);
    CHECK((centre - projected).norm() > 0.15);
  }
}

TEST_CASE("outline fit tolerates noise and stray bright specks to 0.2 px", "[geometry]") {
  RigGeometry rig = RigGeometry::defaultRig(0.0);
  rig.sphereCentreMm = Eigen::Vector3d(-5.0, 4.0, 1000.0);
  const auto [centre, radius] = exactOutline(rig);
  std::vector<float> img = renderSilhouette(rig, 8);
  std::mt19937_64 rng(2010);
  std::normal_distribution<float> noise(0.0f, 0.08f);
  for (float& v : img) v += noise(rng);
  // Dust: two bright 3 × 3 specks well outside the sphere.
  for (const auto& [sx, sy] : {std::pair{60, 70}, std::pair{1250, 950}})
    for (int dy = 0; dy < 3; ++dy)
      for (int dx = 0; dx < 3; ++dx)
        img[static_cast<std::size_t>(sy + dy) * rig.camera.widthPx + sx + dx] = 1.0f;
  const auto fit = fitSphereCircle(img, rig.camera.widthPx, rig.camera.heightPx, 0.5f);
  REQUIRE(fit.has_value());
  CHECK(std::abs(fit->centreXPx - centre.x()) < 0.2);
  CHECK(std::abs(fit->centreYPx - centre.y()) < 0.2);
  CHECK(std::abs(fit->radiusPx - radius) < 0.2);
}

TEST_CASE("outline fit reports failure instead of inventing a circle", "[geometry]") {
  const int w = 64, h = 48;
  std::vector<float> img(static_cast<std::size_t>(w) * h, 0.0f);
  CHECK_FALSE(fitSphereCircle(img, w, h, 0.5f).has_value());  // no edge at all
  img[20 * w + 30] = 1.0f;                                      // 4 crossings: too few
  CHECK(findEdgePoints(img, w, h, 0.5f).size() == 4);
  CHECK_FALSE(fitSphereCircle(img, w, h, 0.5f).has_value());
  // A straight edge: plenty of points, all collinear — no circle.
  std::vector<float> half(static_cast<std::size_t>(w) * h, 0.0f);
  for (int y = 0; y < h; ++y)
    for (int x = 32; x < w; ++x) half[static_cast<std::size_t>(y) * w + x] = 1.0f;
  CHECK(findEdgePoints(half, w, h, 0.5f).size() == static_cast<std::size_t>(h));
  CHECK_FALSE(fitSphereCircle(half, w, h, 0.5f).has_value());
}

TEST_CASE("edge points are interpolated threshold crossings", "[geometry]") {
  const int w = 4, h = 1;
  const std::vector<float> ramp{0.0f, 0.2f, 0.8f, 1.0f};
  const auto pts = findEdgePoints(ramp, w, h, 0.5f);
  REQUIRE(pts.size() == 1);
  CHECK(pts[0].x() == Approx(2.0));  // halfway between centres 1.5 and 2.5
  CHECK(pts[0].y() == Approx(0.5));
}

TEST_CASE("sphere centre from the fitted outline", "[geometry]") {
  for (const Eigen::Vector3d& centreMm :
       {Eigen::Vector3d(0.0, 0.0, 1000.0), Eigen::Vector3d(12.0, -7.0, 1000.0),
        Eigen::Vector3d(-20.0, 15.0, 900.0)}) {
    RigGeometry rig = RigGeometry::defaultRig(0.0);
    rig.sphereCentreMm = centreMm;
    const std::vector<float> img = renderSilhouette(rig);
    const auto fit = fitSphereCircle(img, rig.camera.widthPx, rig.camera.heightPx, 0.5f);
    REQUIRE(fit.has_value());
    // Tolerance (docs/geometry.md §5): a 0.05 px radius error is 0.05/400 of the distance,
    // 0.125 mm at 1000 mm; laterally the same error is ~100× smaller.
    const auto fromCircle = sphereCentreFromCircle(*fit, rig.camera, rig.sphereRadiusMm);
    REQUIRE(fromCircle.has_value());
    const Eigen::Vector3d e = *fromCircle - centreMm;
    CHECK(std::abs(e.z()) < 0.15);
    CHECK(Eigen::Vector2d(e.x(), e.y()).norm() < 0.01);

    const std::vector<Eigen::Vector2d> edges =
        findEdgePoints(img, rig.camera.widthPx, rig.camera.heightPx, 0.5f);
    const auto fromCone = sphereCentreFromEdgePoints(edges, rig.camera, rig.sphereRadiusMm);
    REQUIRE(fromCone.has_value());
    const Eigen::Vector3d ec = *fromCone - centreMm;
    CHECK(std::abs(ec.z()) < 0.15);
    CHECK(Eigen::Vector2d(ec.x(), ec.y()).norm() < 0.01);
  }
  // The naive reading (distance from f·tan α = radius, direction through the circle centre) is
  // measurably worse off axis; the model in sphereCentreFromCircle is what closes the gap.
  RigGeometry far = RigGeometry::defaultRig(0.0);
  far.camera.widthPx = 4000;
  far.camera.principalXPx = 2000.0;
  far.sphereCentreMm = Eigen::Vector3d(120.0, 0.0, 1000.0);
  const auto [centre, radius] = exactOutline(far);
  const ImageCircle exact{centre.x(), centre.y(), radius, 0.0, 1000};
  const auto corrected = sphereCentreFromCircle(exact, far.camera, far.sphereRadiusMm);
  REQUIRE(corrected.has_value());
  CHECK((*corrected - far.sphereCentreMm).norm() < 1e-6);
  const double naiveDistance = far.sphereRadiusMm / std::sin(std::atan(radius / far.camera.focalPx));
  CHECK(std::abs(naiveDistance - far.sphereCentreMm.norm()) > 5.0);
}

TEST_CASE("bad geometry input throws", "[geometry]") {
  const RigGeometry good = RigGeometry::defaultRig(10.0);
  const auto throwsWith = [](RigGeometry rig, const char* word) {
    CHECK_THROWS_WITH(rig.validate(), Catch::Matchers::Contains(word));
    CHECK_THROWS_AS(computeSphereView(rig), InvalidInput);
    CHECK_THROWS_AS(computeBinIndexImage(rig, AngularBinning(32)), InvalidInput);
    CHECK_THROWS_AS(intersectPixel(rig, 100.0, 100.0), InvalidInput);
  };
  RigGeometry r = good;
  r.sphereRadiusMm = 0.0;
  throwsWith(r, "sphereRadiusMm");
  r = good;
  r.sphereRadiusMm = -3.0;
  throwsWith(r, "sphereRadiusMm");
  r = good;
  r.sphereCentreMm = Eigen::Vector3d(0, 0, 20.0);  // camera inside the sphere
  throwsWith(r, "sphereCentreMm");
  r = good;
  r.lightDistanceMm = 30.0;  // light inside the sphere
  throwsWith(r, "lightDistanceMm");
  r = good;
  r.camera.focalPx = 0.0;
  throwsWith(r, "focalPx");
  r = good;
  r.camera.widthPx = 0;
  throwsWith(r, "image size");
  r = good;
  r.lightElevationDeg = 90.0;
  throwsWith(r, "lightElevationDeg");
  r = good;
  r.betaDeg = std::nan("");
  throwsWith(r, "betaDeg");
  CHECK_THROWS_AS(intersectPixel(good, std::nan(""), 1.0), InvalidInput);

  const std::vector<float> img(100, 0.0f);
  CHECK_THROWS_WITH(fitSphereCircle(img, 10, 11, 0.5f), Catch::Matchers::Contains("100"));
  CHECK_THROWS_AS(fitSphereCircle(img, 0, 100, 0.5f), InvalidInput);
  CHECK_THROWS_AS(findEdgePoints(img, 10, 10, std::nanf("")), InvalidInput);
  const ImageCircle circle{680.0, 512.0, 400.0, 0.0, 100};
  CHECK_THROWS_AS(sphereCentreFromCircle(circle, good.camera, 0.0), InvalidInput);
  CHECK_THROWS_AS(sphereCentreFromCircle(circle, good.camera, -1.0), InvalidInput);
  CHECK_FALSE(
      sphereCentreFromCircle({680.0, 512.0, -4.0, 0.0, 100}, good.camera, 40.0).has_value());
  const std::vector<Eigen::Vector2d> few(3, Eigen::Vector2d(1.0, 2.0));
  CHECK_FALSE(sphereCentreFromEdgePoints(few, good.camera, 40.0).has_value());
  CHECK_THROWS_AS(sphereCentreFromEdgePoints(few, good.camera, 0.0), InvalidInput);
}

TEST_CASE("geometric factor: cosθi (d₀/d)² with its analytic values, the rim cut, one computation", "[geometry]") {
  const RigGeometry rig = RigGeometry::defaultRig(30.0);
  const Eigen::Vector3d centre = rig.sphereCentreMm, light = rig.lightPositionMm();
  const double d0 = (light - centre).norm();
  // Facing the light: cosθi = 1 at distance d₀ − r.
  const Eigen::Vector3d towardsLight = (light - centre).normalized();
  CHECK(pointSourceFactor(rig, towardsLight) ==
        Approx(d0 * d0 / ((d0 - rig.sphereRadiusMm) * (d0 - rig.sphereRadiusMm))).epsilon(1e-12));
  CHECK(pointSourceFactor(rig, -towardsLight) == 0.0);  // the far side is unlit

  const SphereView view = computeSphereView(rig);
  const std::vector<float> factor = computeGeometricFactor(rig, view);
  const std::vector<float> uncut = computeGeometricFactor(rig, view, 0.0);
  std::size_t samples = 0, rim = 0;
  for (std::size_t i = 0; i < view.mask.size(); ++i) {
    if (!view.mask[i]) {
      REQUIRE(factor[i] == 0.0f);
      continue;
    }
    const Eigen::Vector3d n = view.normal[i].cast<double>();
    const double cosO = n.dot(view.wo[i].cast<double>()), cosI = n.dot(view.wi[i].cast<double>());
    REQUIRE(uncut[i] == Approx(pointSourceFactor(rig, n)).epsilon(1e-5).margin(1e-5));  // the view's ωi is float
    if (cosI < kRimCutCos || cosO < kRimCutCos) {
      REQUIRE(factor[i] == 0.0f);
      ++rim;
    } else {
      REQUIRE(factor[i] == uncut[i]);
      ++samples;
    }
  }
  CHECK(samples > 1000);
  CHECK(rim > 0);
}
