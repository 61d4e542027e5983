// radiative_transfer.cpp — the H-function by Nyström iteration, its table, the albedo nodes.
#include "brrdf/sim/radiative_transfer.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <numbers>
#include <stdexcept>
#include <string>

namespace brrdf::sim {

namespace {

constexpr int kGaussPoints = 64;
constexpr std::size_t kTablePoints = 1025;

/// Gauss–Legendre abscissae and weights on [0, 1] (Newton on P_n from the Chebyshev guesses).
void gaussLegendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(static_cast<std::size_t>(n), 0.0);
  w.assign(static_cast<std::size_t>(n), 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double derivative = 1.0;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p0 = 1.0, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      derivative = n * (z * p1 - p0) / (z * z - 1.0);
      const double step = p1 / derivative;
      z -= step;
      if (std::abs(step) < 1e-15) break;
    }
    x[static_cast<std::size_t>(i)] = 0.5 * (1.0 - z);
    w[static_cast<std::size_t>(i)] = 1.0 / ((1.0 - z * z) * derivative * derivative);  // 2/(…) · ½
  }
}

}  // namespace

HFunction::HFunction(double albedo) : albedo_(albedo) {
  if (!(albedo >= 0.0 && albedo <= 1.0))
    throw std::invalid_argument("HFunction: the single-scattering albedo must lie in [0, 1], got " +
                                std::to_string(albedo));
  gaussLegendre(kGaussPoints, nodes_, weights_);
  values_.assign(nodes_.size(), 1.0);
  // 1/H(μ) = γ + (w/2) Σ c_k μ_k H_k / (μ + μ_k). At w = 1 the map sends c·H to about H/c, so
  // plain iteration oscillates in scale forever; the geometric mean of an iterate and its image
  // removes that mode, and the iteration then converges for every w ≤ 1 in a few dozen sweeps.
  std::vector<double> next(nodes_.size());
  for (int iteration = 0; iteration < 10000; ++iteration) {
    double change = 0.0;
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      next[i] = std::sqrt(values_[i] * exact(nodes_[i]));
      change = std::max(change, std::abs(next[i] - values_[i]));
    }
    values_.swap(next);
    if (change < 1e-13) break;
  }
  table_.resize(kTablePoints);
  beyond_.resize(kTablePoints);
  for (std::size_t i = 0; i < kTablePoints; ++i) {
    const double s = static_cast<double>(i) / (kTablePoints - 1);
    table_[i] = exact(s * s);
    // u·H(1/u) with u = 1/μ: bounded and smooth where H itself grows like √3 μ (w = 1) or
    // saturates at 1/√(1 − w) over μ ~ 1/√(1 − w) (w near 1). Its limit at u = 0 is 0 for
    // w < 1 and √3 for w = 1.
    beyond_[i] = i == 0 ? (albedo_ >= 1.0 ? std::sqrt(3.0) : 0.0) : s * exact(1.0 / s);
  }
}

double HFunction::exact(double mu) const {
  const double gamma = std::sqrt(1.0 - albedo_);
  double sum = 0.0;
  for (std::size_t k = 0; k < nodes_.size(); ++k) sum += weights_[k] * nodes_[k] * values_[k] / (mu + nodes_[k]);
  return 1.0 / (gamma + 0.5 * albedo_ * sum);
}

double HFunction::operator()(double mu) const {
  const bool inside = mu <= 1.0;
  const std::vector<double>& table = inside ? table_ : beyond_;
  const GridCell cell = gridCell((inside ? std::sqrt(std::max(mu, 0.0)) : 1.0 / mu) * (kTablePoints - 1), kTablePoints);
  const std::size_t i = cell.index;
  const double value = table[i] + cell.fraction * (table[i + 1] - table[i]);
  return inside ? value : value * mu;  // beyond_ holds u·H(1/u)
}

double HFunction::moment(int k) const {
  double sum = 0.0;
  for (std::size_t j = 0; j < nodes_.size(); ++j) sum += weights_[j] * values_[j] * std::pow(nodes_[j], k);
  return sum;
}

double HFunction::directionalAlbedo(double cosThetaI) const {
  return 1.0 - std::sqrt(1.0 - albedo_) * (*this)(cosThetaI);
}

double HFunction::bihemisphericalAlbedo() const { return 1.0 - 2.0 * std::sqrt(1.0 - albedo_) * moment(1); }

double mediumReflection(const HFunction& h, double cosThetaI, double cosThetaO) {
  if (!(cosThetaI > 0.0 && cosThetaO > 0.0)) return 0.0;
  return h.albedo() / (4.0 * std::numbers::pi) * h(cosThetaI) * h(cosThetaO) / (cosThetaI + cosThetaO);
}

double HFunction::diffusionExponent() const {
  // k with (w / 2k) ln((1 + k) / (1 − k)) = 1: the left side rises from w (k → 0) to +∞
  // (k → 1), so it crosses 1 once; bisect.
  if (albedo_ <= 0.0) return 1.0;
  if (albedo_ >= 1.0) return 0.0;
  double lo = 1e-12, hi = 1.0 - 1e-15;
  for (int i = 0; i < 200; ++i) {
    const double k = 0.5 * (lo + hi);
    const double value = albedo_ / (2.0 * k) * std::log((1.0 + k) / (1.0 - k));
    (value > 1.0 ? hi : lo) = k;
  }
  return 0.5 * (lo + hi);
}

namespace {

/// E1, E2, E3 at x ≥ 0 (E1(0) = ∞ is never asked for; E2(0) = 1, E3(0) = 1/2).
struct ExpIntegrals {
  double e2, e3;
};
ExpIntegrals expIntegrals(double x) {
  if (x <= 0.0) return {1.0, 0.5};
  if (x > 700.0) return {0.0, 0.0};
  const double e1 = -std::expint(-x);
  const double ex = std::exp(-x);
  const double e2 = ex - x * e1;
  return {e2, 0.5 * (ex - x * e2)};
}

/// Antiderivatives of E1(x) and x E1(x): P0 = −E2, P1 = −x E2 − E3.
double antiderivative0(double x) { return -expIntegrals(x).e2; }
double antiderivative1(double x) {
  const ExpIntegrals e = expIntegrals(x);
  return -x * e.e2 - e.e3;
}

/// G(τ; μ) = ∫₀^∞ E1(|τ − t|) e^{−t/μ}/μ dt = ∫₀¹ [(e^{−τ/μ} − e^{−τ/x})/(μ − x) + e^{−τ/μ}/(μ + x)] dx
/// (E1(z) = ∫₁^∞ e^{−zy}/y dy, y = 1/x), Gauss–Legendre on [0, μ] and [μ, 1] since the
/// integrand changes over a width μ around x = μ.
double firstScatterFluence(double tau, double mu, const std::vector<double>& x, const std::vector<double>& w) {
  const double a = std::exp(-tau / mu);
  auto integrand = [&](double xi) {
    const double d = mu - xi;
    // (e^{−τ/μ} − e^{−τ/x})/(μ − x) = e^{−τ/μ} (1 − e^{−τ (μ − x)/(x μ)})/(μ − x), stable at x → μ.
    // Near x = μ in that form (no cancellation), elsewhere directly (no overflow of e^{−y}).
    const double y = tau * d / (xi * mu);
    const double quotient = std::abs(y) < 1e-12  ? a * tau / (xi * mu)
                            : std::abs(y) < 0.5 ? a * -std::expm1(-y) / d
                                                : (a - std::exp(-tau / xi)) / d;
    return quotient + a / (mu + xi);
  };
  double sum = 0.0;
  for (const auto& [lo, hi] : {std::pair{0.0, mu}, std::pair{mu, 1.0}})
    for (std::size_t k = 0; k < x.size(); ++k) sum += (hi - lo) * w[k] * integrand(lo + (hi - lo) * x[k]);
  return sum;
}

}  // namespace

GridCell gridCell(double position, std::size_t points) {
  const double x = std::clamp(position, 0.0, static_cast<double>(points - 1));
  const std::size_t index = std::min(static_cast<std::size_t>(x), points - 2);
  return {index, x - static_cast<double>(index)};
}

double hatWeight(double position, std::size_t node) {
  const double d = std::abs(position - static_cast<double>(node));
  return d >= 1.0 ? 0.0 : 1.0 - d;
}

double bilinearAt(const std::vector<double>& table, std::size_t size, GridCell row, GridCell column) {
  const std::size_t a = row.index, b = column.index;
  const double ta = row.fraction, tb = column.fraction;
  const auto at = [&](std::size_t i, std::size_t j) { return table[i * size + j]; };
  return (1 - ta) * ((1 - tb) * at(a, b) + tb * at(a, b + 1)) + ta * ((1 - tb) * at(a + 1, b) + tb * at(a + 1, b + 1));
}

double bilinearOnRootCosines(const std::vector<double>& table, std::size_t size, double mu1, double mu2) {
  const auto cell = [size](double mu) {
    return gridCell(std::sqrt(std::clamp(mu, 0.0, 1.0)) * static_cast<double>(size - 1), size);
  };
  return bilinearAt(table, size, cell(mu1), cell(mu2));
}

double DiffuseField::muGrid(std::size_t l) {
  if (l >= kMuCount) throw std::out_of_range("DiffuseField::muGrid: " + std::to_string(l));
  if (l == 0) return 1e-6;
  const double s = static_cast<double>(l) / (kMuCount - 1);
  return s * s;
}

DiffuseField::DiffuseField(const HFunction& medium) : albedo_(medium.albedo()) {
  const double w = albedo_;
  psi_.assign(kMuCount, {});
  if (w <= 0.0) {
    tau_ = {0.0, 1.0};
    for (auto& p : psi_) p.assign(2, 0.0);
    return;
  }
  // Depths: 0.002 at the surface, growing by 4 % to at most 2, down to where the field has
  // decayed as e^{−kτ} by e^{−30} (a conservative medium does not decay: 300, constant beyond).
  const double k = medium.diffusionExponent();
  const double depth = k > 0.0 ? std::min(30.0 / k, 400.0) : 300.0;
  tau_.push_back(0.0);
  for (double h = 0.002; tau_.back() < depth; h = std::min(2.0, h * 1.04)) tau_.push_back(tau_.back() + h);
  const std::size_t n = tau_.size();

  // A_ij = ∫ E1(|τ_i − t|) φ_j(t) dt for the hat functions φ_j of the grid, exactly.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double t = tau_[i];
    for (std::size_t j = 0; j + 1 < n; ++j) {
      const double lo = tau_[j], hi = tau_[j + 1], h = hi - lo;
      double i0, i1;  // ∫ E1 and ∫ E1 · (t − lo) over [lo, hi]
      if (lo >= t) {
        const double xa = lo - t, xb = hi - t;
        i0 = antiderivative0(xb) - antiderivative0(xa);
        i1 = antiderivative1(xb) - antiderivative1(xa) - xa * i0;
      } else {
        const double xa = t - lo, xb = t - hi;
        i0 = antiderivative0(xa) - antiderivative0(xb);
        i1 = xa * i0 - (antiderivative1(xa) - antiderivative1(xb));
      }
      a(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) += i0 - i1 / h;
      a(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j + 1)) += i1 / h;
    }
    // A conservative field stays at its last value below the grid: ∫_{τN}^∞ E1 = E2(τN − τi).
    if (k == 0.0) a(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(n - 1)) += expIntegrals(tau_.back() - t).e2;
  }
  const Eigen::MatrixXd system = Eigen::MatrixXd::Identity(a.rows(), a.cols()) - 0.5 * w * a;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(system);

  std::vector<double> gx, gw;
  gaussLegendre(48, gx, gw);
  Eigen::MatrixXd rhs(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(kMuCount));
  for (std::size_t l = 0; l < kMuCount; ++l)
    for (std::size_t i = 0; i < n; ++i)
      rhs(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(l)) = 0.5 * w * firstScatterFluence(tau_[i], muGrid(l), gx, gw);
  const Eigen::MatrixXd solution = lu.solve(rhs);
  for (std::size_t l = 0; l < kMuCount; ++l) {
    psi_[l].resize(n);
    for (std::size_t i = 0; i < n; ++i) psi_[l][i] = solution(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(l));
  }
}

double DiffuseField::at(double tau, std::size_t l) const {
  const std::vector<double>& p = psi_.at(l);
  if (!(tau > 0.0)) return p.front();
  if (tau >= tau_.back()) return albedo_ >= 1.0 ? p.back() : 0.0;
  const auto upper = std::upper_bound(tau_.begin(), tau_.end(), tau);
  const auto j = static_cast<std::size_t>(upper - tau_.begin()) - 1;
  const double t = (tau - tau_[j]) / (tau_[j + 1] - tau_[j]);
  return p[j] + t * (p[j + 1] - p[j]);
}

FluorescenceKernel::FluorescenceKernel(const HFunction& in, const DiffuseField& inField, const HFunction& out,
                                       const DiffuseField& outField)
    : in_(&in), out_(&out) {
  constexpr std::size_t m = DiffuseField::kMuCount;
  diffuseTable_.assign(m * m, 0.0);
  if (!(out.albedo() > 0.0)) return;
  ratio_ = in.albedo() / out.albedo();
  if (!(in.albedo() > 0.0) || in.albedo() >= 1.0) return;  // no diffuse field, or nothing absorbed
  // ∫ Ψ_i(τ; μa) Ψ_o(r τ; μb) dτ by the trapezoid rule on the excitation field's depths.
  const std::vector<double>& tau = inField.depths();
  for (std::size_t b = 0; b < m; ++b) {
    std::vector<double> outAt(tau.size());
    for (std::size_t j = 0; j < tau.size(); ++j) outAt[j] = outField.at(ratio_ * tau[j], b);
    for (std::size_t a = 0; a < m; ++a) {
      const std::vector<double>& psi = inField.values(a);  // at the field's own depths
      double sum = 0.0;
      for (std::size_t j = 0; j + 1 < tau.size(); ++j)
        sum += 0.5 * (tau[j + 1] - tau[j]) * (psi[j] * outAt[j] + psi[j + 1] * outAt[j + 1]);
      diffuseTable_[a * m + b] = sum;
    }
  }
}

double FluorescenceKernel::operator()(double cosThetaI, double cosThetaO) const {
  if (!(cosThetaI > 0.0 && cosThetaO > 0.0) || !(out_->albedo() > 0.0)) return 0.0;
  const double r = ratio_, ci = cosThetaI, co = cosThetaO;
  const HFunction& hi = *in_;
  const HFunction& ho = *out_;
  const double direct = ho(r * ci) * ho(co) / (r * ci + co);
  const double diffuseOut = r > 0.0 ? (hi(co / r) * hi(ci) - 1.0) / (co + r * ci) : 0.0;
  // The Ψ_i Ψ_o term on the (√μi, √μo) grid of DiffuseField::muGrid (its μ_0 = 10⁻⁶ read as 0).
  const double both = bilinearOnRootCosines(diffuseTable_, DiffuseField::kMuCount, ci, co);
  return (1.0 - hi.albedo()) / (4.0 * std::numbers::pi) * (direct + diffuseOut + both);
}

MediumNodes::MediumNodes() {
  for (std::size_t m = 0; m < kCount; ++m) {
    const double g = static_cast<double>(m) / (kCount - 1);
    functions_.emplace_back(1.0 - g * g);
    bihemispherical_.push_back(functions_.back().bihemisphericalAlbedo());
  }
}

const DiffuseField& MediumNodes::field(std::size_t node) const {
  // Called with mutex_ held.
  if (fields_.empty()) fields_.resize(kCount);
  if (!fields_.at(node)) fields_[node] = std::make_unique<DiffuseField>(functions_[node]);
  return *fields_[node];
}

std::shared_ptr<const FluorescenceKernel> MediumNodes::fluorescence(std::size_t m, std::size_t n) const {
  std::lock_guard lock(mutex_);
  auto& kernel = kernels_[{m, n}];
  if (!kernel) kernel = std::make_shared<FluorescenceKernel>(functions_.at(m), field(m), functions_.at(n), field(n));
  return kernel;
}

const MediumNodes& MediumNodes::instance() {
  static const MediumNodes nodes;
  return nodes;
}

double MediumNodes::gamma(std::size_t node) const {
  if (node >= kCount) throw std::out_of_range("MediumNodes: node " + std::to_string(node));
  return static_cast<double>(node) / (kCount - 1);
}

double MediumNodes::weight(std::size_t node, double gamma) const { return hatWeight(gamma * (kCount - 1), node); }

double MediumNodes::bihemisphericalAlbedoAt(double gamma) const {
  const GridCell cell = gridCell(std::clamp(gamma, 0.0, 1.0) * (kCount - 1), kCount);
  const std::size_t i = cell.index;
  return bihemispherical_[i] + cell.fraction * (bihemispherical_[i + 1] - bihemispherical_[i]);
}

double MediumNodes::gammaForAlbedo(double albedo) const {
  // The node albedos fall from 1 (γ = 0) to 0 (γ = 1); find the interval and invert linearly.
  const double a = std::clamp(albedo, 0.0, 1.0);
  for (std::size_t i = 0; i + 1 < kCount; ++i) {
    const double hi = bihemispherical_[i], lo = bihemispherical_[i + 1];
    if (a <= hi && a >= lo) {
      const double t = hi > lo ? (hi - a) / (hi - lo) : 0.0;
      return (static_cast<double>(i) + t) / (kCount - 1);
    }
  }
  return a >= bihemispherical_.front() ? 0.0 : 1.0;
}

}  // namespace brrdf::sim
