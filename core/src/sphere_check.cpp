// sphere_check.cpp — the sphere's lit limb found in a merged image and fitted as a cone of rays.
#include "brrdf/core/sphere_check.hpp"

#include <algorithm>
#include <limits>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "brrdf/core/error.hpp"

namespace brrdf {

namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr std::size_t kMinConePoints = 8;

struct ConeSolve {
  Eigen::Vector3d w;
  Eigen::Matrix3d ataInverse;
  Eigen::VectorXd residual;
};

std::optional<ConeSolve> solveCone(const std::vector<Eigen::Vector3d>& rays) {
  if (rays.size() < kMinConePoints) return std::nullopt;
  Eigen::MatrixXd a(static_cast<Eigen::Index>(rays.size()), 3);
  for (std::size_t i = 0; i < rays.size(); ++i) a.row(static_cast<Eigen::Index>(i)) = rays[i].transpose();
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(a.rows());
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 3) return std::nullopt;
  ConeSolve s;
  s.w = qr.solve(ones);
  const double len = s.w.norm();
  if (!s.w.allFinite() || !(len > 1.0) || !(s.w.z() > 0.0)) return std::nullopt;
  const Eigen::Matrix3d ata = a.transpose() * a;
  s.ataInverse = ata.inverse();
  if (!s.ataInverse.allFinite()) return std::nullopt;
  s.residual = ones - a * s.w;
  return s;
}

struct DirectionFit {
  Eigen::Vector3d u;                ///< unit direction to the centre
  Eigen::Matrix<double, 3, 2> basis;  ///< e₁, e₂ across the nominal line of sight
  Eigen::Matrix2d covariance;       ///< of (a, b)
  Eigen::VectorXd residual;         ///< rᵢ·u − cos α₀
};

/// u = normalise(u₀ + a e₁ + b e₂) with every ray at the angular radius α₀ from it: Gauss–Newton
/// on Σ (rᵢ·u − cos α₀)² in (a, b); covariance s² (JᵀJ)⁻¹.
std::optional<DirectionFit> fitDirectionAtRadius(const std::vector<Eigen::Vector3d>& rays, const Eigen::Vector3d& u0,
                                                 double sinAlpha0) {
  if (rays.size() < kMinConePoints) return std::nullopt;
  const double cosAlpha0 = std::sqrt(1.0 - sinAlpha0 * sinAlpha0);
  DirectionFit f;
  const Eigen::Vector3d e1 = (Eigen::Vector3d::UnitX() - u0.x() * u0).normalized();
  const Eigen::Vector3d e2 = u0.cross(e1);
  f.basis << e1, e2;
  const auto n = static_cast<Eigen::Index>(rays.size());
  Eigen::Vector2d ab = Eigen::Vector2d::Zero();
  Eigen::MatrixX2d jac(n, 2);
  f.residual.resize(n);
  for (int iter = 0; iter < 30; ++iter) {
    const Eigen::Vector3d v = u0 + ab(0) * e1 + ab(1) * e2;
    f.u = v.normalized();
    const Eigen::Vector3d du0 = (e1 - e1.dot(f.u) * f.u) / v.norm(), du1 = (e2 - e2.dot(f.u) * f.u) / v.norm();
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d& r = rays[static_cast<std::size_t>(i)];
      f.residual(i) = r.dot(f.u) - cosAlpha0;
      jac(i, 0) = r.dot(du0);
      jac(i, 1) = r.dot(du1);
    }
    if (iter == 29) break;
    const Eigen::Vector2d step = (jac.transpose() * jac).ldlt().solve(-jac.transpose() * f.residual);
    if (!step.allFinite()) return std::nullopt;
    ab += step;
    if (step.norm() < 1e-14) iter = 28;  // one more pass evaluates the residuals at the solution
  }
  const double s2 = f.residual.squaredNorm() / std::max(1.0, static_cast<double>(n) - 2.0);
  f.covariance = s2 * (jac.transpose() * jac).inverse();
  if (!f.covariance.allFinite() || !f.u.allFinite()) return std::nullopt;
  return f;
}

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return static_cast<double>(v[static_cast<std::size_t>(k)]);
}

/// The centre (camera frame, mm) of a sphere of radius radiusMm whose outline is the cone r·w = 1
/// (w = c / cos α); nullopt when w is not a cone in front of the camera.
std::optional<Eigen::Vector3d> coneCentreMm(const Eigen::Vector3d& w, double radiusMm) {
  const double len = w.norm();
  if (!w.allFinite() || !(len > 1.0) || !(w.z() > 0.0)) return std::nullopt;
  const double sinAlpha = std::sqrt(1.0 - 1.0 / (len * len));
  return Eigen::Vector3d((radiusMm / sinAlpha) * (w / len));
}

}  // namespace

std::optional<SpherePositionEstimate> estimateSpherePosition(const RigGeometry& nominal, std::span<const float> rate,
                                                             std::span<const float> variance,
                                                             const SpherePositionOptions& options) {
  nominal.validate();
  const CameraIntrinsics& cam = nominal.camera;
  const auto w = static_cast<std::size_t>(cam.widthPx), h = static_cast<std::size_t>(cam.heightPx);
  if (rate.size() != w * h || variance.size() != w * h)
    throw InvalidInput("estimateSpherePosition: image has " + std::to_string(rate.size()) + " pixels and variance " +
                       std::to_string(variance.size()) + ", expected " + std::to_string(w) + " × " + std::to_string(h));

  // Where the config puts the outline: a circle about the centre's projection (the true outline
  // is an ellipse, but only a hair's breadth from it here: this only places the search annulus).
  const Eigen::Vector3d& c0 = nominal.sphereCentreMm;
  const Eigen::Vector2d pc = cam.project(c0);
  const double r0 = cam.focalPx * std::tan(std::asin(nominal.sphereRadiusMm / c0.norm()));
  const double margin = std::max(4.0, options.searchMarginFraction * r0);
  const Eigen::Vector3d light = nominal.lightPositionMm();

  const auto at = [&](long x, long y) { return static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x); };
  // The sphere's body level: the median over the pixels the config has well lit and in view
  // (cosθi ≥ 0.3, cosθo ≥ 0.1) — a median, so a highlight does not raise it, and over the lit part
  // only, so a thin crescent (β = 150°) is not drowned by the shadowed disc.
  const SphereView view = computeSphereView(nominal);
  std::vector<float> inside, snr;
  for (std::size_t i = 0; i < view.mask.size(); ++i) {
    if (!view.mask[i] || !std::isfinite(rate[i])) continue;
    if (view.cosThetaI[i] >= 0.3f && view.normal[i].dot(view.wo[i]) >= 0.1f) {
      inside.push_back(rate[i]);
      snr.push_back(std::isfinite(variance[i]) && variance[i] > 0.0f ? rate[i] / std::sqrt(variance[i]) : 0.0f);
    }
  }
  const double level = percentile(std::move(inside), 0.5);
  if (!(level > 0.0)) return std::nullopt;
  // A noisy image (a short probe, a faint pair) would have its dim limb pixels below the noise:
  // the first lit pixel then lies inside the outline and the fit reads an offset that is not there.
  if (!(percentile(std::move(snr), 0.5) >= options.minBodySnr)) return std::nullopt;
  const double lit = options.minLevelFraction * level;

  // Scans one line from outside the outline inwards to the first lit pixel.
  std::vector<Eigen::Vector2d> points;
  // Lit: above the fraction of the body level and above the noise (a faint limb under a bright
  // highlight's exposure is dark, not noise mistaken for the outline).
  const auto isLit = [&](std::size_t i) {
    const float v = rate[i], var = variance[i];
    return std::isfinite(v) && std::isfinite(var) && static_cast<double>(v) >= lit &&
           static_cast<double>(v) >= options.minSnr * std::sqrt(static_cast<double>(std::max(0.0f, var)));
  };
  const auto scan = [&](long x0, long y0, long dx, long dy, long steps) {
    const auto inImage = [&](long x, long y) { return x >= 0 && y >= 0 && x < static_cast<long>(w) && y < static_cast<long>(h); };
    for (long k = 2; k + 1 < steps; ++k) {
      const long x = x0 + k * dx, y = y0 + k * dy;
      if (!inImage(x, y) || !inImage(x - dx, y - dy)) continue;
      if (!isLit(at(x, y))) continue;
      // The two pixels outside must be measured (finite) and dark: the scan started outside.
      const std::size_t out = at(x - dx, y - dy);
      if (!std::isfinite(rate[out])) return;
      // A sharp edge, not a dim limb drowned in noise: the pixel outside is background within
      // 3σ, the lit one clear of its own noise by edgeSnr. Otherwise the true limb pixel may be
      // the one outside, and the point would sit a pixel inwards.
      const double sigmaOut = std::sqrt(std::max(0.0, static_cast<double>(variance[out])));
      const double sigmaIn = std::sqrt(std::max(0.0, static_cast<double>(variance[at(x, y)])));
      if (!(std::abs(static_cast<double>(rate[out])) <= 3.0 * sigmaOut) ||
          !(static_cast<double>(rate[at(x, y)]) >= options.edgeSnr * sigmaIn))
        return;
      if (inImage(x - 2 * dx, y - 2 * dy) && (!std::isfinite(rate[at(x - 2 * dx, y - 2 * dy)]) || isLit(at(x - 2 * dx, y - 2 * dy))))
        return;
      // The outline lies between the last dark and the first lit pixel centre: the midpoint is
      // unbiased for a camera that samples and, over the covered fractions along the limb, for
      // one that integrates. Interpolating a level would not be: a coat darkens the limb (Fresnel
      // at grazing view) and would pull the crossing inwards by up to a pixel.
      const double t = static_cast<double>(k) - 0.5;
      points.emplace_back(static_cast<double>(x0) + 0.5 + t * static_cast<double>(dx),
                          static_cast<double>(y0) + 0.5 + t * static_cast<double>(dy));
      return;
    }
  };
  // Every row and column is scanned from beyond the annulus to the centre line: a row meets the
  // outline at any azimuth, not only where it is radial (the annulus test below keeps the rest out).
  const long span = static_cast<long>(std::ceil(r0 + margin)) + 3;
  for (long y = std::lround(pc.y() - r0 - margin); y <= std::lround(pc.y() + r0 + margin); ++y) {
    scan(std::lround(std::floor(pc.x() - r0 - margin)) - 1, y, +1, 0, span);
    scan(std::lround(std::floor(pc.x() + r0 + margin)) + 1, y, -1, 0, span);
  }
  for (long x = std::lround(pc.x() - r0 - margin); x <= std::lround(pc.x() + r0 + margin); ++x) {
    scan(x, std::lround(std::floor(pc.y() - r0 - margin)) - 1, 0, +1, span);
    scan(x, std::lround(std::floor(pc.y() + r0 + margin)) + 1, 0, -1, span);
  }

  // Only the lit limb: the outline point's normal (perpendicular to the ray, away from the centre)
  // must see the light.
  std::vector<Eigen::Vector2d> limb;
  std::vector<double> azimuths;
  for (const Eigen::Vector2d& p : points) {
    const double radial = (p - pc).norm();
    if (std::abs(radial - r0) > margin) continue;
    const Eigen::Vector3d ray = cam.rayDirection(p.x(), p.y());
    const Eigen::Vector3d closest = ray.dot(c0) * ray;
    const Eigen::Vector3d normal = (closest - c0).normalized();
    const Eigen::Vector3d surface = c0 + nominal.sphereRadiusMm * normal;
    if (!((light - surface).normalized().dot(normal) >= options.minLimbCosI)) continue;
    limb.push_back(p);
    azimuths.push_back(std::atan2(p.y() - pc.y(), p.x() - pc.x()));
  }
  if (limb.size() < options.minEdgePoints) return std::nullopt;
  std::sort(azimuths.begin(), azimuths.end());
  double widestGap = azimuths.front() + 2.0 * std::numbers::pi - azimuths.back();
  for (std::size_t i = 1; i < azimuths.size(); ++i) widestGap = std::max(widestGap, azimuths[i] - azimuths[i - 1]);
  const double arcDeg = 360.0 - widestGap * kDegPerRad;
  if (arcDeg < options.minArcDeg) return std::nullopt;

  // The lateral offset: the direction to the centre fitted at the angular radius the config
  // implies. On one side's limb a free cone trades its centre across the arc against its radius
  // (a smaller circle shifted towards the arc fits as well: σ of 0.1–1.6° at 170×128 instead of
  // ~0.05°), so the config's distance and focal length are part of what is checked — an outline
  // of another size reads as an offset too.
  const Eigen::Vector3d sight = c0.normalized();
  const double distance = c0.norm();
  const double sinAlpha0 = nominal.sphereRadiusMm / distance;
  std::vector<Eigen::Vector3d> rays;
  for (const Eigen::Vector2d& p : limb) rays.push_back(cam.rayDirection(p.x(), p.y()));
  std::optional<DirectionFit> fit = fitDirectionAtRadius(rays, sight, sinAlpha0);
  if (!fit) return std::nullopt;
  // Crossings of something else (a speck next to the limb) sit far from the cone compared with
  // the bulk of the points; one refit without them.
  {
    std::vector<double> px(rays.size());
    for (std::size_t i = 0; i < rays.size(); ++i) px[i] = std::abs(cam.focalPx * fit->residual(static_cast<Eigen::Index>(i)) / sinAlpha0);
    std::vector<double> sorted = px;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double limit = std::max(6.0 * sorted[sorted.size() / 2], 0.75);
    std::vector<Eigen::Vector3d> kept;
    for (std::size_t i = 0; i < rays.size(); ++i)
      if (px[i] <= limit) kept.push_back(rays[i]);
    if (kept.size() < options.minEdgePoints) return std::nullopt;
    if (kept.size() != rays.size()) {
      rays = std::move(kept);
      fit = fitDirectionAtRadius(rays, sight, sinAlpha0);
      if (!fit) return std::nullopt;
    }
  }

  SpherePositionEstimate e;
  e.rmsResidualPx = cam.focalPx * std::sqrt(fit->residual.squaredNorm() / static_cast<double>(rays.size())) / sinAlpha0;
  // Midpoints of a sharp edge scatter uniformly within ±½ px (RMS 0.29): much more and the points
  // are not one outline at the config's size.
  if (!(e.rmsResidualPx <= options.maxRmsResidualPx)) return std::nullopt;
  const Eigen::Vector3d lateral = distance * (fit->u - fit->u.dot(sight) * sight);
  // d(lateral)/d(a, b) = distance · [e₁ e₂] to first order.
  const Eigen::Matrix3d lateralCov = distance * distance * fit->basis * fit->covariance * fit->basis.transpose();
  double lateralVariance;
  if (lateral.norm() > 1e-9) {
    const Eigen::Vector3d dir = lateral.normalized();
    lateralVariance = dir.dot(lateralCov * dir);
  } else {
    lateralVariance = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(lateralCov).eigenvalues().maxCoeff();
  }
  e.tiltDeg = lateral.norm() / nominal.sphereRadiusMm * kDegPerRad;
  // The residuals' σ with the pixel grid's floor in quadrature: the edge errors of neighbouring
  // rows are correlated where the outline crosses them at a slowly changing phase.
  const double radiusPx = cam.focalPx * std::tan(std::asin(sinAlpha0));
  e.sigmaTiltDeg = std::hypot(std::sqrt(std::max(0.0, lateralVariance)) / nominal.sphereRadiusMm,
                              options.gridFloorPx / radiusPx) * kDegPerRad;
  e.lateralOffsetPx = lateral.norm() * cam.focalPx / distance;
  e.edgePoints = rays.size();
  e.arcDeg = arcDeg;

  // The depth from the free cone over the same points, where it is determined at all.
  e.depthOffsetMm = std::nan("");
  e.sigmaDepthMm = std::numeric_limits<double>::infinity();
  if (const std::optional<ConeSolve> free = solveCone(rays)) {
    const double s2 = free->residual.squaredNorm() / std::max(1.0, static_cast<double>(rays.size()) - 3.0);
    if (const std::optional<Eigen::Vector3d> c = coneCentreMm(free->w, nominal.sphereRadiusMm)) {
      // σ of the depth by a numerical Jacobian of the centre's depth in w.
      Eigen::RowVector3d jac;
      bool ok = true;
      for (int j = 0; j < 3 && ok; ++j) {
        const double step = 1e-7 * free->w.norm();
        const std::optional<Eigen::Vector3d> cj = coneCentreMm(free->w + step * Eigen::Vector3d::Unit(j), nominal.sphereRadiusMm);
        ok = cj.has_value();
        if (ok) jac(j) = sight.dot(*cj - *c) / step;
      }
      if (ok) {
        e.depthOffsetMm = sight.dot(*c - c0);
        e.sigmaDepthMm = std::sqrt(std::max(0.0, (jac * (s2 * free->ataInverse) * jac.transpose())(0, 0)));
      }
    }
  }
  const double depth = std::isfinite(e.depthOffsetMm) ? e.depthOffsetMm : 0.0;
  e.offsetMm = lateral + depth * sight;
  e.centreMm = c0 + e.offsetMm;
  e.covarianceMm2 = lateralCov + (std::isfinite(e.sigmaDepthMm) ? e.sigmaDepthMm * e.sigmaDepthMm : 0.0) * sight * sight.transpose();
  return e;
}

}  // namespace brrdf
