// turntable_check.cpp — β from the terminator: a profile-χ² fit over the pixels about the shadow line.
#include "brrdf/core/turntable_check.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "brrdf/core/error.hpp"
#include "brrdf/core/fresnel.hpp"
#include "brrdf/core/golden_section.hpp"

namespace brrdf {
namespace {

// The shading about the terminator, G(c) · A(c) · B(cosθo): A in the span of 1, c and the
// transmission 1 − F(c; n) of a clear coat of index n (a coated body goes to zero with
// c·(1 − F(c)) ∝ c², an uncoated one with c); B in the span of 1, cosθo and 1 − F(cosθo; n) (the
// coat on the way out). Products of the two spans, plus a constant b (a dark residual). n is
// fitted too (profiled out of χ² over kCoatMin…kCoatMax).
// One more term: the far tail of the coat's highlight, which at large β (grazing Fresnel) is as
// bright near the terminator as the vanishing body: F(θd) G₁(θi) G₁(θo) / (4 cosθo sin⁴θh), the
// GGX tail for a small roughness (kTailAlpha shapes only the masking at grazing).
constexpr int kIncidence = 3, kView = 3, kBody = kIncidence * kView, kTail = kBody, kLinear = kBody + 2;
constexpr double kTailAlpha = 0.05;

/// Smith's G₁ for GGX.
double smithG1(double cosTheta, double alpha) {
  const double c2 = cosTheta * cosTheta;
  return 2.0 * cosTheta / (cosTheta + std::sqrt(alpha * alpha + (1.0 - alpha * alpha) * c2));
}
constexpr double kCoatMin = 1.2, kCoatMax = 2.0;

/// A pixel of the band: its sphere point and what the fit needs of it.
struct BandPixel {
  Eigen::Vector3d point, normal, wo;
  double cosO, rate, weight;
};

struct Fit {
  double chi2 = std::numeric_limits<double>::infinity();
  Eigen::Matrix<double, kLinear, 1> a = Eigen::Matrix<double, kLinear, 1>::Zero();
  Eigen::Matrix<double, kLinear, kLinear> normal = Eigen::Matrix<double, kLinear, kLinear>::Zero();
  double coat = 1.5;
};

/// A Gauss–Newton step in the light's pose and the pose's covariance (TerminatorModel::poseNormal).
struct PoseNormal {
  bool ok = false;
  Eigen::Vector3d step = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
};

class TerminatorModel {
public:
  TerminatorModel(const RigGeometry& rig, std::vector<BandPixel> pixels) : rig_(rig), pixels_(std::move(pixels)) {}

  /// With or without the highlight-tail term (without: its coefficient is held at 0).
  void useTail(bool on) { tail_ = on; }
  [[nodiscard]] bool tail() const { return tail_; }

  [[nodiscard]] Eigen::Matrix<double, kLinear, 1> basis(const BandPixel& p, const Eigen::Vector3d& light,
                                                       double d0Squared, double coat) const {
    const Eigen::Vector3d v = light - p.point;
    const double d2 = v.squaredNorm();
    const double c = p.normal.dot(v) / std::sqrt(d2);
    Eigen::Matrix<double, kLinear, 1> out = Eigen::Matrix<double, kLinear, 1>::Zero();
    out[kLinear - 1] = 1.0;
    if (!(c > 0.0)) return out;
    const double g = c * d0Squared / d2;
    const std::array<double, kIncidence> incidence{1.0, c, 1.0 - fresnelDielectric(c, coat)};
    const std::array<double, kView> view{1.0, p.cosO, 1.0 - fresnelDielectric(p.cosO, coat)};
    for (std::size_t a = 0; a < kIncidence; ++a)
      for (std::size_t b = 0; b < kView; ++b) out[static_cast<Eigen::Index>(a * kView + b)] = g * incidence[a] * view[b];
    const Eigen::Vector3d wi = v / std::sqrt(d2), h = (wi + p.wo).normalized();
    const double cosH = std::clamp(p.normal.dot(h), 0.0, 1.0), sin2H = std::max(1e-6, 1.0 - cosH * cosH);
    if (tail_) out[kTail] = g * fresnelDielectric(wi.dot(h), coat) * smithG1(c, kTailAlpha) * smithG1(p.cosO, kTailAlpha) /
                 (4.0 * c * p.cosO * sin2H * sin2H);
    return out;
  }

  /// The light where the rig config has it, turned to β.
  [[nodiscard]] Eigen::Vector3d lightAtBeta(double betaDeg) const {
    RigGeometry rig = rig_;
    rig.betaDeg = betaDeg;
    return rig.lightPositionMm();
  }
  /// The light at pose (β, elevation, cap angle asin(r / distance)), degrees.
  [[nodiscard]] Eigen::Vector3d lightAtPose(const Eigen::Vector3d& pose) const {
    RigGeometry rig = rig_;
    rig.betaDeg = pose[0];
    rig.lightElevationDeg = pose[1];
    rig.lightDistanceMm = rig.sphereRadiusMm / std::sin(pose[2] * std::numbers::pi / 180.0);
    return rig.lightPositionMm();
  }

  /// The model at β with the coat index profiled out (golden section over kCoatMin…kCoatMax).
  [[nodiscard]] Fit at(double betaDeg) const {
    double coat = 1.5;
    Fit best = atCoat(betaDeg, coat);
    const double n = goldenSectionMinimum([&](double c) { return atCoat(betaDeg, c).chi2; }, kCoatMin, kCoatMax, 1e-3).x;
    if (Fit fit = atCoat(betaDeg, n); fit.chi2 < best.chi2) best = fit, coat = n;
    best.coat = coat;
    return best;
  }

  /// Linear least squares of the model at β and coat index n; χ² and the coefficients.
  [[nodiscard]] Fit atCoat(double betaDeg, double coat) const { return atLight(lightAtBeta(betaDeg), coat); }

  /// The same with the light at `light` (camera frame, mm).
  [[nodiscard]] Fit atLight(const Eigen::Vector3d& light, double coat) const {
    // d₀ is the config's: a constant factor, which the linear coefficients take up.
    const double d0Squared = rig_.lightDistanceMm * rig_.lightDistanceMm;
    Fit fit;
    Eigen::Matrix<double, kLinear, 1> rhs = Eigen::Matrix<double, kLinear, 1>::Zero();
    double yy = 0.0;
    for (const BandPixel& p : pixels_) {
      const Eigen::Matrix<double, kLinear, 1> g = basis(p, light, d0Squared, coat);
      fit.normal.noalias() += p.weight * g * g.transpose();
      rhs.noalias() += p.weight * p.rate * g;
      yy += p.weight * p.rate * p.rate;
    }
    if (!tail_) fit.normal(kTail, kTail) = 1.0;  // the unused term: a unit pivot, coefficient 0
    const Eigen::LDLT<Eigen::Matrix<double, kLinear, kLinear>> ldlt(fit.normal);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return fit;
    fit.a = ldlt.solve(rhs);
    // χ² = yᵀWy − 2aᵀGᵀWy + aᵀGᵀWGa, with a the solution: yᵀWy − aᵀ rhs.
    fit.chi2 = std::max(0.0, yy - fit.a.dot(rhs));
    return fit;
  }

  /// The Gauss–Newton step in the pose at `pose` (the coefficients solved with it, then
  /// eliminated) and the pose's covariance (the inverse of the Schur complement).
  [[nodiscard]] PoseNormal poseNormal(const Eigen::Vector3d& pose, double coat) const {
    constexpr int kPose = 3, kAll = kLinear + kPose;
    const double h = 0.01;  // deg, the central differences' step
    const Fit fit = atLight(lightAtPose(pose), coat);
    const double d0Squared = rig_.lightDistanceMm * rig_.lightDistanceMm;
    std::array<Eigen::Vector3d, 2 * kPose> shifted;
    for (int j = 0; j < kPose; ++j) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      e[j] = h;
      shifted[static_cast<std::size_t>(2 * j)] = lightAtPose(pose + e);
      shifted[static_cast<std::size_t>(2 * j + 1)] = lightAtPose(pose - e);
    }
    const Eigen::Vector3d light = lightAtPose(pose);
    Eigen::Matrix<double, kAll, kAll> m = Eigen::Matrix<double, kAll, kAll>::Zero();
    Eigen::Matrix<double, kAll, 1> rhs = Eigen::Matrix<double, kAll, 1>::Zero();
    Eigen::Matrix<double, kAll, 1> row;
    for (const BandPixel& p : pixels_) {
      row.head<kLinear>() = basis(p, light, d0Squared, coat);
      for (int j = 0; j < kPose; ++j)
        row[kLinear + j] = (basis(p, shifted[static_cast<std::size_t>(2 * j)], d0Squared, coat) -
                            basis(p, shifted[static_cast<std::size_t>(2 * j + 1)], d0Squared, coat)).dot(fit.a) / (2.0 * h);
      const double r = p.rate - row.head<kLinear>().dot(fit.a);
      m.noalias() += p.weight * row * row.transpose();
      rhs.noalias() += p.weight * r * row;
    }
    if (!tail_) m(kTail, kTail) = 1.0;  // the unused term, as in atLight
    PoseNormal out;
    const Eigen::LDLT<Eigen::Matrix<double, kAll, kAll>> ldlt(m);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return out;
    out.step = ldlt.solve(rhs).tail<kPose>();
    out.covariance = ldlt.solve(Eigen::Matrix<double, kAll, kAll>::Identity()).bottomRightCorner<kPose, kPose>();
    out.ok = out.step.allFinite() && out.covariance.allFinite() && out.covariance.diagonal().minCoeff() > 0.0;
    return out;
  }

  /// Normalised residuals at β with coefficients a.
  [[nodiscard]] std::vector<double> residuals(double betaDeg, const Fit& fit) const {
    const Eigen::Vector3d light = lightAtBeta(betaDeg);
    const double d0Squared = rig_.lightDistanceMm * rig_.lightDistanceMm;
    std::vector<double> z;
    z.reserve(pixels_.size());
    for (const BandPixel& p : pixels_)
      z.push_back((p.rate - basis(p, light, d0Squared, fit.coat).dot(fit.a)) * std::sqrt(p.weight));
    return z;
  }

  [[nodiscard]] std::vector<BandPixel>& pixels() { return pixels_; }

private:
  RigGeometry rig_;
  std::vector<BandPixel> pixels_;
  bool tail_ = true;
};

/// The band about the terminator at the nominal angle: every usable pixel whose centre sees the
/// sphere with cosθo ≥ minCosO and |cosθi| ≤ bandCos. Counts the lit and the unlit side.
std::vector<BandPixel> bandPixels(const RigGeometry& rig, std::span<const float> rate, std::span<const float> variance,
                                  const TurntableAngleOptions& options, std::size_t& lit, std::size_t& unlit) {
  const CameraIntrinsics& cam = rig.camera;
  const Eigen::Vector3d c = rig.sphereCentreMm, light = rig.lightPositionMm();
  const double r2 = rig.sphereRadiusMm * rig.sphereRadiusMm;
  // The outline's bounding box, generously: the projected centre ± the angular radius in px.
  const Eigen::Vector2d centrePx = cam.project(c);
  const double radiusPx = cam.focalPx * rig.sphereRadiusMm / std::sqrt(std::max(1e-9, c.squaredNorm() - r2)) *
                              (1.0 + c.head<2>().norm() / c.z()) + 3.0;
  const int x0 = std::max(0, static_cast<int>(std::floor(centrePx.x() - radiusPx)));
  const int x1 = std::min(cam.widthPx, static_cast<int>(std::ceil(centrePx.x() + radiusPx)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centrePx.y() - radiusPx)));
  const int y1 = std::min(cam.heightPx, static_cast<int>(std::ceil(centrePx.y() + radiusPx)));
  const double cosHighlight = std::cos(options.highlightExclusionDeg * std::numbers::pi / 180.0);
  std::vector<BandPixel> out;
  lit = unlit = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(cam.widthPx) + static_cast<std::size_t>(x);
      const double v = variance[i], value = rate[i];
      if (!std::isfinite(v) || !(v > 0.0) || !std::isfinite(value)) continue;
      const Eigen::Vector3d d = cam.rayDirection(x + 0.5, y + 0.5);
      const double b = d.dot(c), disc = b * b - (c.squaredNorm() - r2);
      if (disc <= 0.0) continue;
      const Eigen::Vector3d point = (b - std::sqrt(disc)) * d;
      const Eigen::Vector3d n = (point - c).normalized();
      const double cosO = -n.dot(d);
      if (cosO < options.minCosO) continue;
      const Eigen::Vector3d wi = (light - point).normalized();
      const double cosI = n.dot(wi);
      if (std::abs(cosI) > options.bandCos) continue;
      if (n.dot((wi - d).normalized()) > cosHighlight) continue;  // ωo = −d
      (cosI > 0.0 ? lit : unlit) += 1;
      out.push_back({point, n, -d, cosO, value, 1.0 / v});
    }
  if (out.size() > options.maxPixels && options.maxPixels > 0) {  // an even stride through the band
    const double stride = static_cast<double>(out.size()) / static_cast<double>(options.maxPixels);
    std::vector<BandPixel> kept;
    kept.reserve(options.maxPixels);
    for (std::size_t k = 0; k < options.maxPixels; ++k) kept.push_back(out[static_cast<std::size_t>(static_cast<double>(k) * stride)]);
    const double keep = static_cast<double>(options.maxPixels) / static_cast<double>(out.size());
    lit = static_cast<std::size_t>(static_cast<double>(lit) * keep), unlit = static_cast<std::size_t>(static_cast<double>(unlit) * keep);
    out = std::move(kept);
  }
  return out;
}

std::optional<TurntableAngleEstimate> fitOnce(TerminatorModel& model, const RigGeometry& rig,
                                              const TurntableAngleOptions& options, double& betaHat) {
  const double nominal = rig.betaDeg, half = options.searchHalfWidthDeg, step = 0.05;  // scan step, deg
  const auto chi2 = [&](double beta) { return model.at(beta).chi2; };
  const int n = std::max(2, static_cast<int>(std::ceil(half / step)));
  int best = -n;
  double bestChi2 = std::numeric_limits<double>::infinity();
  // The scan only brackets the minimum: at the coat index of the nominal angle's fit (profiling
  // n at every scan point would cost 20× as much); the refinement below profiles it.
  const double scanCoat = model.at(nominal).coat;
  for (int k = -n; k <= n; ++k) {
    const double value = model.atCoat(nominal + k * half / n, scanCoat).chi2;
    if (value < bestChi2) bestChi2 = value, best = k;
  }
  if (!std::isfinite(bestChi2)) return std::nullopt;
  const auto used = model.pixels().size();
  const double dof = static_cast<double>(used) - (kLinear + 1);
  if (dof <= 0.0) return std::nullopt;
  // The shading must explain the band far better than a flat image does (Δχ² ≥ 100: 10σ).
  double sw = 0.0, swy = 0.0, swyy = 0.0;
  for (const BandPixel& p : model.pixels()) sw += p.weight, swy += p.weight * p.rate, swyy += p.weight * p.rate * p.rate;
  const double flatChi2 = swyy - swy * swy / sw;
  const auto significant = [flatChi2](const Fit& fit) { return flatChi2 - fit.chi2 >= 100.0; };
  TurntableAngleEstimate e;
  e.pixels = used;
  if (std::abs(best) == n) {  // the minimum lies at or beyond the bound: no curvature to read
    betaHat = nominal + best * half / n;
    const Fit fit = model.at(betaHat);
    if (!significant(fit)) return std::nullopt;
    e.betaDeg = betaHat;
    e.reducedChi2 = fit.chi2 / dof;
    e.sigmaDeg = std::numeric_limits<double>::infinity();
    e.atSearchBound = true;
    e.chi2RiseAtNominal = chi2(nominal) - fit.chi2;
    return e;
  }
  betaHat = goldenSectionMinimum(chi2, nominal + (best - 1) * half / n, nominal + (best + 1) * half / n, 1e-5).x;
  const Fit fit = model.at(betaHat);
  if (!significant(fit)) return std::nullopt;
  const double h = 0.02;
  const double curvature = (chi2(betaHat + h) + chi2(betaHat - h) - 2.0 * fit.chi2) / (h * h);  // per deg²
  if (!(curvature > 0.0)) return std::nullopt;
  e.betaDeg = betaHat;
  e.reducedChi2 = fit.chi2 / dof;
  e.sigmaDeg = std::sqrt(2.0 / curvature) * std::sqrt(std::max(1.0, e.reducedChi2));
  e.chi2RiseAtNominal = chi2(nominal) - fit.chi2;
  if (!std::isfinite(e.sigmaDeg)) return std::nullopt;
  return e;
}

/// β fitted to an image as the turntable check does it, and the model it was fitted with (its
/// pixels without the outliers, the tail term decided): the start of the light-position fit.
struct BetaFit {
  TerminatorModel model;
  std::optional<TurntableAngleEstimate> estimate;
  double betaHat = 0.0;
};

BetaFit fitBeta(const RigGeometry& nominal, std::span<const float> rate, std::span<const float> variance,
                const TurntableAngleOptions& options, const char* what) {
  nominal.validate();
  const std::size_t size = static_cast<std::size_t>(nominal.camera.widthPx) * static_cast<std::size_t>(nominal.camera.heightPx);
  if (rate.size() != size || variance.size() != size)
    throw InvalidInput(std::string(what) + ": image has " + std::to_string(rate.size()) + " pixels and variance " +
                       std::to_string(variance.size()) + ", the camera " + std::to_string(size));
  if (!(options.searchHalfWidthDeg > 0.0) || !(options.bandCos > 0.0) || options.bandCos >= 1.0)
    throw InvalidInput(std::string(what) + ": search half-width and band must be positive (band < 1)");
  std::size_t lit = 0, unlit = 0;
  BetaFit out{TerminatorModel(nominal, bandPixels(nominal, rate, variance, options, lit, unlit)), std::nullopt, nominal.betaDeg};
  if (lit < options.minPixelsPerSide || unlit < options.minPixelsPerSide) return out;
  TerminatorModel& model = out.model;
  // Model no more than the image needs: the highlight's tail term only when it explains the band
  // better by Δχ² > 25 (5σ), scaled by the misfit that remains with it — a free term the image does
  // not need only trades off against β.
  double betaHat = nominal.betaDeg, betaTail = nominal.betaDeg;
  model.useTail(false);
  std::optional<TurntableAngleEstimate> first = fitOnce(model, nominal, options, betaHat);
  model.useTail(true);
  std::optional<TurntableAngleEstimate> tailed = fitOnce(model, nominal, options, betaTail);
  const double dof = static_cast<double>(model.pixels().size()) - (kLinear + 1);
  const bool tailNeeded = tailed && (!first || (first->reducedChi2 - tailed->reducedChi2) * dof >
                                                   25.0 * std::max(1.0, tailed->reducedChi2));
  if (tailNeeded) first = tailed, betaHat = betaTail;
  model.useTail(tailNeeded);
  if (!first) return out;
  first->highlightTail = tailNeeded;
  out.betaHat = betaHat;
  // Once more without outliers: a speck of another material, a highlight reaching into the band.
  const std::vector<double> z = model.residuals(betaHat, model.at(betaHat));
  const double cut = 6.0 * std::sqrt(std::max(1.0, first->reducedChi2));
  std::vector<BandPixel>& pixels = model.pixels();
  std::size_t kept = 0;
  for (std::size_t i = 0; i < pixels.size(); ++i)
    if (std::abs(z[i]) <= cut) pixels[kept++] = pixels[i];
  if (kept == pixels.size()) {
    out.estimate = first;
    return out;
  }
  pixels.resize(kept);
  out.estimate = fitOnce(model, nominal, options, out.betaHat);
  if (out.estimate) out.estimate->highlightTail = tailNeeded;
  return out;
}

constexpr double kDegToRad = std::numbers::pi / 180.0;

}  // namespace

std::optional<TurntableAngleEstimate> estimateTurntableAngle(const RigGeometry& nominal, std::span<const float> rate,
                                                             std::span<const float> variance,
                                                             const TurntableAngleOptions& options) {
  return fitBeta(nominal, rate, variance, options, "turntable angle check").estimate;
}

double terminatorCapDeg(double sphereRadiusMm, double lightDistanceMm) {
  return std::asin(sphereRadiusMm / lightDistanceMm) / kDegToRad;
}

std::optional<LightPositionEstimate> estimateLightPosition(const RigGeometry& nominal, std::span<const float> rate,
                                                           std::span<const float> variance, const TurntableAngleOptions& options) {
  BetaFit start = fitBeta(nominal, rate, variance, options, "light position check");
  if (!start.estimate || start.estimate->atSearchBound) return std::nullopt;
  TerminatorModel& model = start.model;
  // The coat index as the β fit profiled it: it shapes the shading, not where the shadow line is.
  const double coat = model.at(start.betaHat).coat;
  const auto chi2 = [&](const Eigen::Vector3d& pose) { return model.atLight(model.lightAtPose(pose), coat).chi2; };
  const double capNominal = terminatorCapDeg(nominal.sphereRadiusMm, nominal.lightDistanceMm);
  Eigen::Vector3d pose(start.betaHat, nominal.lightElevationDeg, capNominal);
  // Gauss–Newton over the pose and the linear coefficients together (the model's derivatives in
  // the pose by central differences per pixel), the pose's step and covariance from the Schur
  // complement of the coefficients: β and the cap angle both move the shadow line sideways, so χ²
  // has a long valley along which a Hessian from differences of χ² is mostly noise.
  PoseNormal normal;
  double value = chi2(pose);
  bool converged = false;
  for (int iteration = 0; iteration < 20 && !converged; ++iteration) {
    normal = model.poseNormal(pose, coat);
    if (!normal.ok) return std::nullopt;
    Eigen::Vector3d step = normal.step;
    const double longest = step.cwiseAbs().maxCoeff();
    if (longest > 0.5) step *= 0.5 / longest;  // a trust region: the band was chosen at the nominal pose
    double next = chi2(pose + step);
    for (int k = 0; k < 8 && next > value; ++k) step *= 0.5, next = chi2(pose + step);
    if (next > value) {  // no step lowers χ²: at the optimum within the differences' resolution
      converged = step.cwiseAbs().maxCoeff() < 1e-3;
      break;
    }
    pose += step, value = next;
    converged = step.cwiseAbs().maxCoeff() < 1e-4;
    if (std::abs(pose[1] - nominal.lightElevationDeg) > options.searchHalfWidthDeg ||
        std::abs(pose[0] - nominal.betaDeg) > options.searchHalfWidthDeg || pose[2] <= 0.01 || pose[2] >= 30.0)
      return std::nullopt;  // beyond what the band about the nominal terminator can show
  }
  if (!converged) return std::nullopt;
  normal = model.poseNormal(pose, coat);
  if (!normal.ok) return std::nullopt;
  const double dof = static_cast<double>(model.pixels().size()) - (kLinear + 3);
  if (dof <= 0.0) return std::nullopt;
  LightPositionEstimate e;
  e.pixels = model.pixels().size();
  e.reducedChi2 = value / dof;
  e.highlightTail = start.estimate->highlightTail;
  const Eigen::Matrix3d covariance = normal.covariance * std::max(1.0, e.reducedChi2);
  e.betaDeg = pose[0], e.elevationDeg = pose[1], e.capDeg = pose[2];
  e.sigmaBetaDeg = std::sqrt(covariance(0, 0));
  e.sigmaElevationDeg = std::sqrt(covariance(1, 1));
  e.sigmaCapDeg = std::sqrt(covariance(2, 2));
  e.correlationElevationCap = covariance(1, 2) / (e.sigmaElevationDeg * e.sigmaCapDeg);
  const double cap = pose[2] * kDegToRad;
  e.distanceMm = nominal.sphereRadiusMm / std::sin(cap);
  e.sigmaDistanceMm = nominal.sphereRadiusMm * std::cos(cap) / (std::sin(cap) * std::sin(cap)) * e.sigmaCapDeg * kDegToRad;
  if (!std::isfinite(e.sigmaElevationDeg) || !std::isfinite(e.sigmaCapDeg)) return std::nullopt;
  return e;
}

CheckVerdict verdictOf(double errorDeg, double sigmaDeg, double toleranceDeg) {
  const double e = std::abs(errorDeg);
  if (e - 3.0 * sigmaDeg > toleranceDeg) return CheckVerdict::kOff;
  if (e + 3.0 * sigmaDeg > toleranceDeg || !std::isfinite(e + sigmaDeg)) return CheckVerdict::kInconclusive;
  return CheckVerdict::kWithin;
}

const char* verdictName(CheckVerdict v) {
  switch (v) {
    case CheckVerdict::kWithin: return "within";
    case CheckVerdict::kOff: return "off";
    case CheckVerdict::kInconclusive: break;
  }
  return "inconclusive";
}

LightPositionAccumulator::LightPositionAccumulator(double configuredElevationDeg, double configuredDistanceMm, double sphereRadiusMm,
                                                   double toleranceDeg)
    : elevation_(configuredElevationDeg), distance_(configuredDistanceMm), radius_(sphereRadiusMm), tolerance_(toleranceDeg) {
  if (!(sphereRadiusMm > 0.0) || !(configuredDistanceMm > sphereRadiusMm) || !(std::abs(configuredElevationDeg) < 90.0) ||
      !(toleranceDeg >= 0.0))
    throw InvalidInput("light position check: the configured light (elevation " + std::to_string(configuredElevationDeg) + "°, " +
                       std::to_string(configuredDistanceMm) + " mm from a " + std::to_string(sphereRadiusMm) +
                       " mm sphere) or the tolerance " + std::to_string(toleranceDeg) + "° is not physical");
}

void LightPositionAccumulator::add(double turntableDeg, const LightPositionEstimate& e) {
  if (!(e.sigmaElevationDeg > 0.0) || !(e.sigmaCapDeg > 0.0) || !std::isfinite(e.elevationDeg + e.capDeg)) return;
  Sums& s = perAngle_[turntableDeg];
  const double wE = 1.0 / (e.sigmaElevationDeg * e.sigmaElevationDeg), wC = 1.0 / (e.sigmaCapDeg * e.sigmaCapDeg);
  s.wE += wE, s.wEx += wE * e.elevationDeg, s.wC += wC, s.wCx += wC * e.capDeg;
  ++images_;
}

std::optional<LightPositionSummary> LightPositionAccumulator::result() const {
  if (perAngle_.empty()) return std::nullopt;
  double wE = 0, wEx = 0, wC = 0, wCx = 0;
  for (const auto& [deg, s] : perAngle_) {
    const double vE = 1.0 / s.wE + kElevationFloorDeg * kElevationFloorDeg, vC = 1.0 / s.wC + kCapFloorDeg * kCapFloorDeg;
    wE += 1.0 / vE, wEx += s.wEx / s.wE / vE, wC += 1.0 / vC, wCx += s.wCx / s.wC / vC;
  }
  LightPositionSummary r;
  r.images = images_, r.angles = perAngle_.size();
  r.elevationDeg = wEx / wE, r.sigmaElevationDeg = 1.0 / std::sqrt(wE);
  r.capDeg = wCx / wC, r.sigmaCapDeg = 1.0 / std::sqrt(wC);
  const double cap = r.capDeg * kDegToRad;
  r.distanceMm = cap > 0.0 ? radius_ / std::sin(cap) : std::numeric_limits<double>::infinity();
  r.sigmaDistanceMm = radius_ * std::cos(cap) / (std::sin(cap) * std::sin(cap)) * r.sigmaCapDeg * kDegToRad;
  r.configuredElevationDeg = elevation_, r.configuredDistanceMm = distance_;
  r.configuredCapDeg = terminatorCapDeg(radius_, distance_);
  r.toleranceDeg = tolerance_;
  r.elevation = verdictOf(r.elevationDeg - elevation_, r.sigmaElevationDeg, tolerance_);
  r.distance = verdictOf(r.capDeg - r.configuredCapDeg, r.sigmaCapDeg, tolerance_);
  return r;
}

}  // namespace brrdf
