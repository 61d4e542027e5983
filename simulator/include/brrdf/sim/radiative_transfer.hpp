// radiative_transfer.hpp — Chandrasekhar's H-function for a semi-infinite, isotropically
// scattering medium, and the reflection functions built on it (docs/materials.md §1).
//
// A paint or paper body is a turbid medium: pigment grains scatter, binder and dyes absorb.
// Its diffuse reflection is not Lambertian and its angular shape depends on how much of the
// light survives each scattering (the single-scattering albedo w): a dark medium reflects
// mostly after one scattering (Lommel–Seeliger, brightening towards grazing), a bright one after
// many (flatter, H-function shaped). Chandrasekhar (Radiative Transfer, 1950, ch. IV) gives the
// exact reflection function for isotropic scattering:
//
//     f(μi, μo) = (w / 4π) · H(μi) H(μo) / (μi + μo)        [sr⁻¹]
//
// with H the solution of 1/H(μ) = √(1 − w) + (w/2) ∫₀¹ μ' H(μ') / (μ + μ') dμ'. Its
// directional-hemispherical albedo is exactly 1 − √(1 − w) H(μi).
#pragma once

#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

namespace brrdf::sim {

/// H(μ) for one single-scattering albedo w ∈ [0, 1], solved once by Nyström iteration on a
/// 64-point Gauss–Legendre rule (to 1e-13 between iterations) and tabulated for the renderer's
/// inner loop: on a √μ grid over [0, 1] and a 1/μ grid beyond (linear interpolation, ≤ 1e-5
/// relative to exact() on [0, 1], ≤ 2e-4 up to μ = 40; the node pairs need μ ≤ 17). μ > 1 is
/// not a direction: it is the decay length of an exponential source below the surface (the
/// fluorescence, FluorescenceKernel).
class HFunction {
public:
  explicit HFunction(double albedo);

  [[nodiscard]] double albedo() const { return albedo_; }
  /// H(μ) for μ ≥ 0 from the tables (negative μ reads H(0)).
  [[nodiscard]] double operator()(double mu) const;
  /// H(μ) from the Nyström formula at any μ ≥ 0: the solution itself, not the table.
  [[nodiscard]] double exact(double mu) const;
  /// ∫₀¹ H(μ) μ^k dμ (the moments α_k) on the Gauss rule.
  [[nodiscard]] double moment(int k) const;
  /// Directional-hemispherical albedo 1 − √(1 − w) H(μi) of the bare medium.
  [[nodiscard]] double directionalAlbedo(double cosThetaI) const;
  /// The diffusion exponent k of the medium: deep inside, the diffuse field decays as e^{−kτ},
  /// (w / 2k) ln((1 + k)/(1 − k)) = 1 (1 at w = 0, 0 at w = 1).
  [[nodiscard]] double diffusionExponent() const;
  /// Bihemispherical (white-sky) albedo 2 ∫ (1 − √(1 − w) H(μ)) μ dμ = 1 − 2 √(1 − w) α₁.
  [[nodiscard]] double bihemisphericalAlbedo() const;

private:
  double albedo_;
  std::vector<double> nodes_;    ///< Gauss–Legendre abscissae on [0, 1]
  std::vector<double> weights_;  ///< and weights
  std::vector<double> values_;   ///< H at the abscissae
  std::vector<double> table_;    ///< H at μ = (i / (n − 1))², i = 0 … n − 1
  std::vector<double> beyond_;   ///< u·H(1/u) at u = i / (n − 1): μ = 1/u beyond 1
};

/// The reflection function (w / 4π) H(μi) H(μo) / (μi + μo) of the bare medium, sr⁻¹.
[[nodiscard]] double mediumReflection(const HFunction& h, double cosThetaI, double cosThetaO);

/// Where `position` (in grid units, clamped into [0, points − 1]) falls on a grid of `points`
/// samples: the sample below and the fraction of the way to the next (the last interval holds
/// the last sample, fraction 1). The one interpolation step of every table here.
struct GridCell {
  std::size_t index = 0;
  double fraction = 0.0;
};
[[nodiscard]] GridCell gridCell(double position, std::size_t points);
/// The linear hat weight of grid sample `node` at `position` (grid units): 1 there, 0 from the
/// neighbouring samples on — the basis every node expansion here (albedo, coat index) uses.
[[nodiscard]] double hatWeight(double position, std::size_t node);
/// A row-major square table of size² samples, bilinear between the cells of its rows and columns.
[[nodiscard]] double bilinearAt(const std::vector<double>& table, std::size_t size, GridCell row, GridCell column);

/// Bilinear interpolation in a square table sampled at cosines μ = (index / (size − 1))², i.e. on a
/// uniform grid in √μ (fine at grazing, where the angular functions change fastest); row = μ1.
[[nodiscard]] double bilinearOnRootCosines(const std::vector<double>& table, std::size_t size, double mu1, double mu2);

/// The diffuse fluence Ψ(τ; μ) inside one medium lit by a collimated beam of unit irradiance
/// from the direction cosine μ: the total fluence is e^{−τ/μ}/μ (the direct beam) + Ψ, and Ψ
/// solves Ψ = (w/2) ∫ E1(|τ − t|) (e^{−t/μ}/μ + Ψ(t)) dt over t ≥ 0. Solved once per medium by
/// product-integration Nyström (Ψ piecewise linear on a graded τ grid, the E1 kernel integrated
/// exactly on each piece through E2 and E3) for every μ of muGrid().
class DiffuseField {
public:
  /// The cosines of incidence the field is tabulated at: μ_l = (l / 32)², l = 1 … 32, and μ_0
  /// = 10⁻⁶ for grazing incidence.
  static constexpr std::size_t kMuCount = 33;
  [[nodiscard]] static double muGrid(std::size_t l);

  explicit DiffuseField(const HFunction& medium);

  [[nodiscard]] double albedo() const { return albedo_; }
  /// Ψ(τ; μ_l), τ ≥ 0 (linear between grid depths; beyond the grid 0, or the last value when
  /// w = 1, where the field does not decay).
  [[nodiscard]] double at(double tau, std::size_t l) const;
  [[nodiscard]] const std::vector<double>& depths() const { return tau_; }
  /// Ψ(τ_j; μ_l) at every depth of depths().
  [[nodiscard]] const std::vector<double>& values(std::size_t l) const { return psi_.at(l); }

private:
  double albedo_;
  std::vector<double> tau_;
  std::vector<std::vector<double>> psi_;  ///< [l][j]
};

/// Fluorescence of a dye in a medium, per unit of its kernel q a(λi) e(λo) λi/λo, sr⁻¹, for the
/// medium's single-scattering albedo w_i at λi (`in`) and w_o at λo (`out`). What the medium
/// absorbs at λi, (1 − w_i) times the fluence, the dye re-emits (its share, in the kernel)
/// isotropically; by reciprocity the emergent radiance towards μo per photon emitted at depth
/// is the fluence that a beam from μo would have there, over 4π. With the scattering
/// coefficient the same at λi and λo (extinction ∝ 1/w), depths relate as τo = r τi with
/// r = w_i / w_o, and
///
///     f = (1 − w_i)/(4π) ∫ Φ_i(τ; μi) Φ_o(r τ; μo) dτ,   Φ = e^{−τ/μ}/μ + Ψ.
///
/// Three of the four terms are closed forms in H (the Laplace transform of Φ is the reflection
/// function): H_o(rμi) H_o(μo)/(rμi + μo) + (H_i(μo/r) H_i(μi) − 1)/(μo + rμi); the Ψ_i Ψ_o
/// term is integrated numerically onto a table over (√μi, √μo). Exact transfer up to the
/// discretisation (tests/sim/test_medium.cpp checks it against a random walk). 0 where w_o = 0:
/// a medium black at λo absorbs its own emission.
class FluorescenceKernel {
public:
  FluorescenceKernel(const HFunction& in, const DiffuseField& inField, const HFunction& out,
                     const DiffuseField& outField);
  [[nodiscard]] double operator()(double cosThetaI, double cosThetaO) const;

private:
  const HFunction* in_;
  const HFunction* out_;
  double ratio_ = 0.0;                ///< r = w_i / w_o
  std::vector<double> diffuseTable_;  ///< ∫ Ψ_i Ψ_o dτ at (μ_a, μ_b) of DiffuseField::muGrid
};

/// The albedo nodes on which a medium body's spectral dependence is expanded. A body's
/// single-scattering albedo varies with wavelength; the renderer needs a sum of separable terms,
/// so the reflection function is interpolated linearly in γ = √(1 − w) between nodes
/// γ_m = m / (count − 1) (w_m = 1 − γ_m²), uniformly in γ because H varies as √(1 − w) near
/// w = 1. Each node is one angular lobe; a wavelength's weight on node m is the hat function
/// of γ(λ). The interpolant is the simulator's model; its distance from the exact
/// reflection function at albedos between nodes is what tests/sim/test_medium.cpp measures.
class MediumNodes {
public:
  static constexpr std::size_t kCount = 17;

  [[nodiscard]] static const MediumNodes& instance();

  [[nodiscard]] std::size_t size() const { return functions_.size(); }
  [[nodiscard]] double gamma(std::size_t node) const;
  [[nodiscard]] double albedo(std::size_t node) const { return functions_.at(node).albedo(); }
  [[nodiscard]] const HFunction& h(std::size_t node) const { return functions_.at(node); }
  /// The bihemispherical albedo of the interpolated model at γ (piecewise linear in γ).
  [[nodiscard]] double bihemisphericalAlbedoAt(double gamma) const;
  /// The γ whose interpolated bihemispherical albedo is `albedo` ∈ [0, 1] (the inverse of the
  /// above, exact because both are piecewise linear): how a body's diffuse reflectance ρ(λ)
  /// fixes its single-scattering albedo.
  [[nodiscard]] double gammaForAlbedo(double albedo) const;
  /// Hat weight of `node` at γ: 1 at γ_node, 0 from the neighbours on.
  [[nodiscard]] double weight(std::size_t node, double gamma) const;
  /// The fluorescence kernel of excitation node m and emission node n, computed on first use
  /// (the diffuse fields of both nodes and the pair's table, a few ms) and kept.
  [[nodiscard]] std::shared_ptr<const FluorescenceKernel> fluorescence(std::size_t m, std::size_t n) const;

private:
  MediumNodes();
  const DiffuseField& field(std::size_t node) const;

  std::vector<HFunction> functions_;
  std::vector<double> bihemispherical_;
  mutable std::mutex mutex_;
  mutable std::vector<std::unique_ptr<DiffuseField>> fields_;
  mutable std::map<std::pair<std::size_t, std::size_t>, std::shared_ptr<const FluorescenceKernel>> kernels_;
};

}  // namespace brrdf::sim
