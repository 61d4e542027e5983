// test_rusinkiewicz.cpp — half/difference angles, the mirror vs reciprocity fold, the MERL bins.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include <Eigen/Geometry>

#include "brrdf/core/error.hpp"
#include "brrdf/core/rusinkiewicz.hpp"

using namespace brrdf;

namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Vector3d upperHemisphere(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  for (;;) {
    Eigen::Vector3d v(g(rng), g(rng), g(rng));
    v.z() = std::abs(v.z());
    const double n = v.norm();
    if (n > 1e-6 && v.z() / n > 1e-4) return v / n;
  }
}

Eigen::Vector3d fromAngles(double thetaRad, double phiRad) {
  return {std::sin(thetaRad) * std::cos(phiRad), std::sin(thetaRad) * std::sin(phiRad),
          std::cos(thetaRad)};
}

double angleBetween(double a, double b) {  // on the circle
  const double d = std::fmod(std::abs(a - b), 2.0 * kPi);
  return std::min(d, 2.0 * kPi - d);
}

}  // namespace

TEST_CASE("forward then inverse Rusinkiewicz recovers wi and wo", "[rusinkiewicz]") {
  std::mt19937_64 rng(20100725);
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d wi = upperHemisphere(rng);
    const Eigen::Vector3d wo = upperHemisphere(rng);
    const HalfDiff a = toHalfDiff(wi, wo);
    const Eigen::Vector3d h = (wi + wo).normalized();
    const double phiH = std::atan2(h.y(), h.x());
    const auto [wi2, wo2] = fromHalfDiff(a, phiH);
    worst = std::max({worst, (wi2 - wi).norm(), (wo2 - wo).norm()});
    REQUIRE(a.thetaHRad >= 0.0);
    REQUIRE(a.thetaHRad <= kPi / 2);
    REQUIRE(a.thetaDRad >= 0.0);
    REQUIRE(a.thetaDRad <= kPi / 2);
    REQUIRE(a.phiDRad >= 0.0);
    REQUIRE(a.phiDRad < 2.0 * kPi);
  }
  CHECK(worst < 1e-9);
}

TEST_CASE("inverse then forward Rusinkiewicz recovers the angles", "[rusinkiewicz]") {
  std::mt19937_64 rng(1998);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int checked = 0;
  double worst = 0.0;
  while (checked < 20000) {
    // Stay off the poles (θh ≈ 0 leaves φh undefined) and keep both directions above the surface.
    const HalfDiff a{0.001 + u(rng) * (kPi / 2 - 0.002), 0.001 + u(rng) * (kPi / 2 - 0.002),
                     u(rng) * 2.0 * kPi};
    const double phiH = u(rng) * 2.0 * kPi - kPi;
    const auto [wi, wo] = fromHalfDiff(a, phiH);
    if (wi.z() < 1e-3 || wo.z() < 1e-3) continue;
    REQUIRE(std::abs(wi.norm() - 1.0) < 1e-12);
    REQUIRE(std::abs(wo.norm() - 1.0) < 1e-12);
    const HalfDiff b = toHalfDiff(wi, wo);
    worst = std::max({worst, std::abs(b.thetaHRad - a.thetaHRad),
                      std::abs(b.thetaDRad - a.thetaDRad), angleBetween(b.phiDRad, a.phiDRad)});
    ++checked;
  }
  CHECK(worst < 1e-9);
}

TEST_CASE("known configurations: retro-reflection at the normal and the mirror direction",
          "[rusinkiewicz]") {
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  const HalfDiff atNormal = toHalfDiff(n, n);
  CHECK(atNormal.thetaHRad == Approx(0.0).margin(1e-15));
  CHECK(atNormal.thetaDRad == Approx(0.0).margin(1e-15));

  // Mirror direction: h = n whatever the incidence, and θd is then the angle of incidence.
  for (const double thetaI : {0.1, 0.7, 1.3}) {
    const Eigen::Vector3d wi = fromAngles(thetaI, 0.4);
    const Eigen::Vector3d wo = fromAngles(thetaI, 0.4 + kPi);
    const HalfDiff m = toHalfDiff(wi, wo);
    CHECK(m.thetaHRad == Approx(0.0).margin(1e-12));
    CHECK(m.thetaDRad == Approx(thetaI).epsilon(1e-12));
  }

  // Retro-reflection: wi = wo ⇒ h = wi, θh = θi, θd = 0.
  const Eigen::Vector3d retro = fromAngles(0.9, 2.0);
  const HalfDiff r = toHalfDiff(retro, retro);
  CHECK(r.thetaHRad == Approx(0.9).epsilon(1e-12));
  CHECK(r.thetaDRad == Approx(0.0).margin(1e-12));

  // In the plane of incidence, with wi further from the normal than wo on the other side of h:
  // φd = 0 when wi lies on the far side of h from n (the x axis of the d frame), π otherwise.
  const HalfDiff inPlane = toHalfDiff(fromAngles(0.8, 0.0), fromAngles(0.2, 0.0));
  CHECK(inPlane.thetaHRad == Approx(0.5).epsilon(1e-12));
  CHECK(inPlane.thetaDRad == Approx(0.3).epsilon(1e-12));
  CHECK(angleBetween(inPlane.phiDRad, 0.0) < 1e-12);
  const HalfDiff swapped = toHalfDiff(fromAngles(0.2, 0.0), fromAngles(0.8, 0.0));
  CHECK(angleBetween(swapped.phiDRad, kPi) < 1e-12);
}

TEST_CASE("toHalfDiffWorld does not depend on the tangent frame", "[rusinkiewicz]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 2.0 * kPi);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d wiL = upperHemisphere(rng);
    const Eigen::Vector3d woL = upperHemisphere(rng);
    const HalfDiff local = toHalfDiff(wiL, woL);
    // A random world orientation of the local frame, and then several tangent choices (rotations
    // about the normal) for the same world directions.
    const Eigen::Matrix3d world =
        (Eigen::AngleAxisd(u(rng), upperHemisphere(rng))).toRotationMatrix();
    const Eigen::Vector3d n = world * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d wi = world * wiL;
    const Eigen::Vector3d wo = world * woL;
    const HalfDiff w = toHalfDiffWorld(n, wi, wo);
    CHECK(w.thetaHRad == Approx(local.thetaHRad).margin(1e-12));
    CHECK(w.thetaDRad == Approx(local.thetaDRad).margin(1e-12));
    CHECK(angleBetween(w.phiDRad, local.phiDRad) < 1e-10);
    for (int k = 0; k < 4; ++k) {
      const Eigen::Matrix3d frame = world * Eigen::AngleAxisd(u(rng), Eigen::Vector3d::UnitZ());
      const HalfDiff other = toHalfDiff(frame.transpose() * wi, frame.transpose() * wo);
      CHECK(other.thetaHRad == Approx(w.thetaHRad).margin(1e-12));
      CHECK(other.thetaDRad == Approx(w.thetaDRad).margin(1e-12));
      CHECK(angleBetween(other.phiDRad, w.phiDRad) < 1e-10);
    }
    const HalfDiff unchecked = toHalfDiffWorldUnchecked(n, wi, wo);
    CHECK(unchecked.thetaHRad == w.thetaHRad);
    CHECK(unchecked.thetaDRad == w.thetaDRad);
    CHECK(unchecked.phiDRad == w.phiDRad);
  }
}

TEST_CASE("the folds: swapping wi and wo splits bins under the mirror fold only, mirroring never",
          "[rusinkiewicz]") {
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  // A concrete configuration off the plane of incidence.
  const Eigen::Vector3d wi = fromAngles(0.9, 0.3);
  const Eigen::Vector3d wo = fromAngles(0.5, 2.2);
  // The mirrored configuration: both directions reflected through the plane containing n and
  // h (the isotropic symmetry), p' = p − 2 (p·m) m with m the unit normal of that plane.
  const Eigen::Vector3d h = (wi + wo).normalized();
  const Eigen::Vector3d m = n.cross(h).normalized();
  const auto reflect = [&m](const Eigen::Vector3d& p) -> Eigen::Vector3d {
    return p - 2.0 * p.dot(m) * m;
  };

  const HalfDiff a = toHalfDiff(wi, wo);
  const HalfDiff swapped = toHalfDiff(wo, wi);
  const HalfDiff mirrored = toHalfDiff(reflect(wi), reflect(wo));

  // Unfolded: reciprocity adds π, mirroring negates.
  CHECK(angleBetween(swapped.phiDRad, a.phiDRad + kPi) < 1e-12);
  CHECK(angleBetween(mirrored.phiDRad, 2.0 * kPi - a.phiDRad) < 1e-12);
  CHECK(swapped.thetaHRad == Approx(a.thetaHRad).margin(1e-12));
  CHECK(swapped.thetaDRad == Approx(a.thetaDRad).margin(1e-12));
  CHECK(mirrored.thetaHRad == Approx(a.thetaHRad).margin(1e-12));
  CHECK(mirrored.thetaDRad == Approx(a.thetaDRad).margin(1e-12));

  // The binning (mirror fold): the mirrored configuration shares the bin, the swapped one does not.
  const AngularBinning bins(32);
  CHECK(bins.binIndex(mirrored) == bins.binIndex(a));
  CHECK(bins.binIndex(swapped) != bins.binIndex(a));

  // The MERL fold does the opposite on both counts for this configuration.
  const auto reciprocityBin = [&bins](const HalfDiff& x) {
    return bins.indexOf(bins.thetaHIndex(x.thetaHRad), bins.thetaDIndex(x.thetaDRad),
                        bins.phiDFoldedIndex(foldPhiDReciprocity(x.phiDRad)));
  };
  CHECK(reciprocityBin(swapped) == reciprocityBin(a));
  CHECK(reciprocityBin(mirrored) != reciprocityBin(a));

  // Over many random configurations: the mirror fold always identifies mirror images and the
  // reciprocity fold always identifies swaps (values, not just bins).
  std::mt19937_64 rng(42);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p = upperHemisphere(rng), q = upperHemisphere(rng);
    const HalfDiff x = toHalfDiff(p, q);
    const HalfDiff xs = toHalfDiff(q, p);
    const Eigen::Vector3d hx = (p + q).normalized();
    const Eigen::Vector3d mx = n.cross(hx).normalized();
    const HalfDiff xm = toHalfDiff(p - 2.0 * p.dot(mx) * mx, q - 2.0 * q.dot(mx) * mx);
    CHECK(foldPhiDMirror(xm.phiDRad) == Approx(foldPhiDMirror(x.phiDRad)).margin(1e-9));
    CHECK(foldPhiDReciprocity(xs.phiDRad) ==
          Approx(foldPhiDReciprocity(x.phiDRad)).margin(1e-9));
  }
}

TEST_CASE("fold ranges", "[rusinkiewicz]") {
  CHECK(foldPhiDMirror(0.0) == 0.0);
  CHECK(foldPhiDMirror(kPi) == Approx(kPi));
  CHECK(foldPhiDMirror(1.5 * kPi) == Approx(0.5 * kPi));
  CHECK(foldPhiDMirror(-0.25 * kPi) == Approx(0.25 * kPi));
  CHECK(foldPhiDMirror(4.0 * kPi + 0.1) == Approx(0.1));
  CHECK(foldPhiDReciprocity(1.5 * kPi) == Approx(0.5 * kPi));
  CHECK(foldPhiDReciprocity(kPi) == Approx(0.0).margin(1e-15));
  CHECK(foldPhiDReciprocity(-0.25 * kPi) == Approx(0.75 * kPi));
  for (double p = -10.0; p < 10.0; p += 0.01) {
    const double fm = foldPhiDMirror(p), fr = foldPhiDReciprocity(p);
    REQUIRE(fm >= 0.0);
    REQUIRE(fm <= kPi);
    REQUIRE(fr >= 0.0);
    REQUIRE(fr < kPi);
  }
  CHECK_THROWS_AS(foldPhiDMirror(std::nan("")), InvalidInput);
}

TEST_CASE("θh uses the square-root mapping", "[rusinkiewicz]") {
  for (const int n : {32, 64}) {
    const AngularBinning bins(n);
    const double boundary1 = (kPi / 2) / (n * n);  // √(θh / (π/2)) · N = 1
    CHECK(bins.thetaHIndex(boundary1 * (1.0 - 1e-9)) == 0);
    CHECK(bins.thetaHIndex(boundary1 * (1.0 + 1e-9)) == 1);
    CHECK(bins.thetaHIndex(0.0) == 0);
    // Boundary k sits at (k/N)² · π/2: quadratic, not linear, spacing.
    for (int k = 1; k < n; ++k) {
      const double bk = (kPi / 2) * (k * 1.0 / n) * (k * 1.0 / n);
      CHECK(bins.thetaHIndex(bk * (1.0 - 1e-9)) == k - 1);
      CHECK(bins.thetaHIndex(bk * (1.0 + 1e-9)) == k);
    }
    // Linear θd: θd = π/4 is the start of bin N/2; folded φd = π/2 as well.
    CHECK(bins.thetaDIndex(kPi / 4 * (1.0 + 1e-12)) == n / 2);
    CHECK(bins.phiDFoldedIndex(kPi / 2 * (1.0 + 1e-12)) == n / 2);
    // Clamping at the ends of the ranges.
    CHECK(bins.thetaHIndex(kPi / 2) == n - 1);
    CHECK(bins.thetaDIndex(kPi / 2) == n - 1);
    CHECK(bins.phiDFoldedIndex(kPi) == n - 1);
    CHECK(bins.thetaDIndex(-0.1) == 0);
    // Half the θh bins cover only the first quarter of the range: detail near the highlight.
    CHECK(bins.thetaHIndex((kPi / 2) * 0.25 * (1.0 - 1e-9)) == n / 2 - 1);
  }
  // Folding inside binIndex: φd and 2π − φd share a bin, φd and φd + π in general do not.
  const AngularBinning bins(32);
  CHECK(bins.binIndex({0.3, 0.4, 0.5}) == bins.binIndex({0.3, 0.4, 2.0 * kPi - 0.5}));
  CHECK(bins.binIndex({0.3, 0.4, 0.5}) != bins.binIndex({0.3, 0.4, 0.5 + kPi}));
}

TEST_CASE("bin centres map back to their bins, indices and coordinates round-trip",
          "[rusinkiewicz]") {
  for (const int n : {32, 64}) {
    const AngularBinning bins(n);
    REQUIRE(bins.resolution() == n);
    REQUIRE(bins.binCount() == static_cast<std::size_t>(n) * n * n);
    for (std::size_t k = 0; k < bins.binCount(); ++k) {
      const HalfDiff c = bins.binCentre(k);
      REQUIRE(bins.binIndex(c) == k);
      const std::array<int, 3> ijk = bins.binCoords(k);
      REQUIRE(bins.indexOf(ijk[0], ijk[1], ijk[2]) == k);
    }
    CHECK(bins.indexOf(1, 2, 3) == static_cast<std::size_t>((1 * n + 2) * n + 3));
    // Centres of θh bins follow ((i + ½)/N)² · π/2.
    CHECK(bins.binCentre(bins.indexOf(3, 0, 0)).thetaHRad ==
          Approx((3.5 / n) * (3.5 / n) * kPi / 2));
    CHECK_THROWS_AS(bins.binCentre(bins.binCount()), InvalidInput);
    CHECK_THROWS_AS(bins.binCoords(bins.binCount()), InvalidInput);
    CHECK_THROWS_AS(bins.indexOf(n, 0, 0), InvalidInput);
    CHECK_THROWS_AS(bins.indexOf(0, -1, 0), InvalidInput);
  }
}

TEST_CASE("bad Rusinkiewicz input throws", "[rusinkiewicz]") {
  CHECK_THROWS_AS(AngularBinning(1), InvalidInput);
  CHECK_THROWS_AS(AngularBinning(257), InvalidInput);
  CHECK_THROWS_AS(AngularBinning(0), InvalidInput);
  CHECK_NOTHROW(AngularBinning(2));
  CHECK_NOTHROW(AngularBinning(256));
  CHECK_THROWS_WITH(AngularBinning(300), Catch::Matchers::Contains("300"));
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  CHECK_THROWS_AS(toHalfDiff(Eigen::Vector3d(0, 0, 2), z), InvalidInput);
  CHECK_THROWS_AS(toHalfDiff(z, -z), InvalidInput);
  CHECK_THROWS_AS(toHalfDiff(Eigen::Vector3d(std::nan(""), 0, 1), z), InvalidInput);
  CHECK_THROWS_AS(toHalfDiffWorld(Eigen::Vector3d(0, 0.5, 0.5), z, z), InvalidInput);
  CHECK_THROWS_AS(AngularBinning(32).binIndex({std::nan(""), 0.0, 0.0}), InvalidInput);
  CHECK_THROWS_AS(fromHalfDiff({0.1, 0.2, std::nan("")}, 0.0), InvalidInput);
}
