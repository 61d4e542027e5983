// material.cpp — evaluation, lobe decomposition and physical validation of simulator materials.
#include "brrdf/sim/material.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <utility>

namespace brrdf::sim {

namespace {

constexpr double kPi = std::numbers::pi;

std::string formatNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

std::string formatNm(double nm) { return formatNumber(nm) + " nm"; }

/// `s` read at every knot of materialGrid() (0 outside its own range, as SampledSpectrum says).
SampledSpectrum resampled(const SampledSpectrum& s) {
  const WavelengthGrid& grid = materialGrid();
  std::vector<double> values(grid.size(), 0.0);
  if (!s.empty())
    for (std::size_t i = 0; i < grid.size(); ++i) values[i] = s(grid.at(i));
  return SampledSpectrum::onGrid(grid, std::move(values));
}

/// ∫ s over materialGrid() by the trapezoid rule (exact for the grid interpolant).
double gridIntegral(std::span<const double> v) {
  double sum = 0.0;
  for (std::size_t i = 0; i + 1 < v.size(); ++i) sum += 0.5 * (v[i] + v[i + 1]) * kMaterialStepNm;
  return sum;
}

std::size_t argMax(std::span<const double> v) {
  return static_cast<std::size_t>(std::max_element(v.begin(), v.end()) - v.begin());
}

/// For one fluorophore on materialGrid(): R[j] = ∫_{λj}^{830} e(λo) · w(λo) / λo dλo by the
/// trapezoid rule, w = 1 or the detection at the knots. Reverse cumulative, O(grid).
std::vector<double> emissionTail(std::span<const double> emission, std::span<const double> weight) {
  const WavelengthGrid& grid = materialGrid();
  const std::size_t n = grid.size();
  std::vector<double> tail(n, 0.0);
  auto h = [&](std::size_t j) {
    return emission[j] * (weight.empty() ? 1.0 : weight[j]) / grid.at(j);
  };
  for (std::size_t j = n - 1; j-- > 0;) tail[j] = tail[j + 1] + 0.5 * (h(j) + h(j + 1)) * kMaterialStepNm;
  return tail;
}

/// The component with every spectrum on materialGrid() and emission at unit integral.
/// Preconditions (checked by validateComponent): emission integral > 0.
MaterialComponent normalised(MaterialComponent c) {
  c.reflectance = resampled(c.reflectance);
  for (Fluorophore& f : c.fluorophores) {
    f.absorption = resampled(f.absorption);
    const SampledSpectrum e = resampled(f.emission);
    f.emission = e.scaledBy(1.0 / gridIntegral(e.values()));
  }
  return c;
}

void appendLobes(const MaterialComponent& c, int component, std::vector<Lobe>& lobes) {
  Lobe body;
  body.kind = LobeKind::kBody;
  body.component = component;
  body.diagonal = c.reflectance;
  lobes.push_back(std::move(body));
  if (!c.fluorophores.empty()) {
    Lobe fluorescence;
    fluorescence.kind = LobeKind::kFluorescence;
    fluorescence.component = component;
    fluorescence.fluorophores = c.fluorophores;
    lobes.push_back(std::move(fluorescence));
  }
  if (c.coat) {
    Lobe specular;
    specular.kind = LobeKind::kSpecular;
    specular.component = component;
    // A dielectric coat with a constant index reflects every wavelength alike.
    specular.diagonal = SampledSpectrum::onGrid(materialGrid(),
                                                std::vector<double>(materialGrid().size(), 1.0));
    lobes.push_back(std::move(specular));
  }
}

/// g of a lobe of component `c`, without any mix weight.
double unmixedFactor(LobeKind kind, const MaterialComponent& c, const Dirs& d) {
  if (!d.aboveSurface()) return 0.0;
  if (kind == LobeKind::kSpecular) {
    if (!c.coat || d.cosThetaH <= 0.0 || d.cosThetaD <= 0.0) return 0.0;
    const double alpha = c.coat->roughness;
    return fresnelDielectric(d.cosThetaD, c.coat->ior) * ggxDistribution(d.cosThetaH, alpha) *
           smithG(d.cosThetaI, d.cosThetaO, alpha) / (4.0 * d.cosThetaI * d.cosThetaO);
  }
  // Body and fluorescence: what enters through the coat, scattered or re-emitted
  // isotropically in the body, and what of it leaves through the coat again. Internal
  // reflection at the coat (which would send some light back into the body) is neglected.
  double transmitted = 1.0;
  if (c.coat)
    transmitted = (1.0 - fresnelDielectric(d.cosThetaI, c.coat->ior)) *
                  (1.0 - fresnelDielectric(d.cosThetaO, c.coat->ior));
  return transmitted / kPi;
}

double mixWeightOf(const std::optional<SpeckleMix>& mix, int component, double cosThetaO) {
  if (!mix) return 1.0;
  const double v = mix->visibleFraction(cosThetaO);
  return component == 0 ? 1.0 - v : v;
}

/// ∫ g cosθo dωo for each lobe at incidence cosθi, with the mix weights.
std::vector<double> albedosOf(const std::vector<Lobe>& lobes,
                              const std::vector<MaterialComponent>& components,
                              const std::optional<SpeckleMix>& mix, double cosThetaI) {
  std::vector<double> result(lobes.size(), 0.0);
  if (!(cosThetaI > 0.0)) return result;
  const double ci = std::min(cosThetaI, 1.0);
  const double si = std::sqrt(std::max(0.0, 1.0 - ci * ci));
  for (std::size_t k = 0; k < lobes.size(); ++k) {
    const Lobe& lobe = lobes[k];
    const MaterialComponent& c = components[static_cast<std::size_t>(lobe.component)];
    if (lobe.kind != LobeKind::kSpecular) {
      // g depends on θo only through the coat and the mix: 2π ∫ g μ dμ, midpoint rule in μ.
      constexpr int kSteps = 1024;
      double sum = 0.0;
      for (int j = 0; j < kSteps; ++j) {
        const double mu = (j + 0.5) / kSteps;
        const double out = c.coat ? 1.0 - fresnelDielectric(mu, c.coat->ior) : 1.0;
        sum += out * mixWeightOf(mix, lobe.component, mu) * mu;
      }
      const double in = c.coat ? 1.0 - fresnelDielectric(ci, c.coat->ior) : 1.0;
      result[k] = in * 2.0 * sum / kSteps;  // 2π/π · ∫ … dμ
      continue;
    }
    // Specular: sample half vectors in proportion to D cosθh (tan²θh = α² u / (1 − u)), so the
    // integrand F G (ωi·h) / (cosθi cosθh) is smooth; midpoint rule in (u, φ), φ ∈ [0, π] by
    // the symmetry of the plane of incidence.
    const double alpha = c.coat->roughness;
    constexpr int kU = 512;
    constexpr int kPhi = 128;
    double sum = 0.0;
    for (int a = 0; a < kU; ++a) {
      const double u = (a + 0.5) / kU;
      const double tan2 = alpha * alpha * u / (1.0 - u);
      const double ch = 1.0 / std::sqrt(1.0 + tan2);
      const double sh = std::sqrt(std::max(0.0, 1.0 - ch * ch));
      for (int b = 0; b < kPhi; ++b) {
        const double phi = kPi * (b + 0.5) / kPhi;
        const Eigen::Vector3d h(sh * std::cos(phi), sh * std::sin(phi), ch);
        const Eigen::Vector3d wi(si, 0.0, ci);
        const double cd = wi.dot(h);
        if (cd <= 0.0) continue;
        const Eigen::Vector3d wo = 2.0 * cd * h - wi;
        if (wo.z() <= 0.0) continue;
        sum += fresnelDielectric(cd, c.coat->ior) * smithG(ci, wo.z(), alpha) * cd / (ci * ch) *
               mixWeightOf(mix, lobe.component, wo.z());
      }
    }
    result[k] = sum / (kU * kPhi);
  }
  return result;
}

/// Energy carried away per unit incident energy at each knot of materialGrid(), per lobe:
/// diagonal(λ) + Σ q a(λ) λ ∫_{λ} e(λo)/λo dλo.
std::vector<std::vector<double>> lobeSpectralEnergy(const std::vector<Lobe>& lobes) {
  const WavelengthGrid& grid = materialGrid();
  std::vector<std::vector<double>> energy;
  for (const Lobe& lobe : lobes) {
    std::vector<double> e(grid.size(), 0.0);
    if (lobe.hasDiagonal())
      for (std::size_t j = 0; j < grid.size(); ++j) e[j] = lobe.diagonal.values()[j];
    for (const Fluorophore& f : lobe.fluorophores) {
      const std::vector<double> tail = emissionTail(f.emission.values(), {});
      for (std::size_t j = 0; j < grid.size(); ++j)
        e[j] += f.quantumYield * f.absorption.values()[j] * grid.at(j) * tail[j];
    }
    energy.push_back(std::move(e));
  }
  return energy;
}

void checkSpectrumRange(const SampledSpectrum& s, const std::string& source, const std::string& field,
                        double lo, double hi, const char* what) {
  const SampledSpectrum g = resampled(s);
  for (std::size_t j = 0; j < g.values().size(); ++j) {
    const double v = g.values()[j];
    if (!(v >= lo && v <= hi)) {
      const std::string range = std::isinf(hi) ? "must be ≥ " + formatNumber(lo)
                                               : "must lie in [" + formatNumber(lo) + ", " +
                                                     formatNumber(hi) + "]";
      throw MaterialError(source, field + "(" + formatNm(materialGrid().at(j)) + ")",
                          std::string(what) + " " + range, formatNumber(v));
    }
  }
}

}  // namespace

const WavelengthGrid& materialGrid() {
  static const WavelengthGrid grid(kMaterialFirstNm, kMaterialLastNm, kMaterialStepNm);
  return grid;
}

MaterialError::MaterialError(std::string source, std::string field, std::string reason,
                             std::string value)
    : std::runtime_error(source + ": " + field + (value.empty() ? "" : " = " + value) + ": " + reason),
      source_(std::move(source)),
      field_(std::move(field)),
      reason_(std::move(reason)),
      value_(std::move(value)) {}

double SpeckleMix::visibleFraction(double cosThetaO) const {
  const double c = std::clamp(cosThetaO, 0.0, 1.0);
  return fraction + (grazingFraction - fraction) * std::pow(1.0 - c, exponent);
}

Dirs Dirs::fromLocal(const Eigen::Vector3d& wiLocal, const Eigen::Vector3d& woLocal) {
  Dirs d;
  d.cosThetaI = wiLocal.z();
  d.cosThetaO = woLocal.z();
  const Eigen::Vector3d sum = wiLocal + woLocal;
  const double len = sum.norm();
  if (len > 0.0) {
    d.cosThetaH = sum.z() / len;
    d.cosThetaD = wiLocal.dot(sum) / len;
  } else {
    d.cosThetaH = 0.0;
    d.cosThetaD = 0.0;
  }
  return d;
}

Dirs Dirs::fromHalfDiff(const HalfDiff& angles) {
  const auto [wi, wo] = brrdf::fromHalfDiff(angles, 0.0);
  Dirs d = fromLocal(wi, wo);
  // Exact values rather than the round trip through vectors.
  d.cosThetaH = std::cos(angles.thetaHRad);
  d.cosThetaD = std::cos(angles.thetaDRad);
  return d;
}

double ggxDistribution(double cosThetaH, double alpha) {
  if (cosThetaH <= 0.0) return 0.0;
  const double a2 = alpha * alpha;
  const double c2 = cosThetaH * cosThetaH;
  const double denom = (a2 - 1.0) * c2 + 1.0;
  return a2 / (kPi * denom * denom);
}

double smithG(double cosThetaI, double cosThetaO, double alpha) {
  if (cosThetaI <= 0.0 || cosThetaO <= 0.0) return 0.0;
  auto lambda = [alpha](double c) {
    const double tan2 = std::max(0.0, 1.0 - c * c) / (c * c);
    return 0.5 * (std::sqrt(1.0 + alpha * alpha * tan2) - 1.0);
  };
  return 1.0 / (1.0 + lambda(cosThetaI) + lambda(cosThetaO));
}

double speckleHash(const Eigen::Vector3d& pointOnUnitSphere, double cellSize) {
  // splitmix64 over the integer cell coordinates: deterministic across platforms.
  auto cell = [cellSize](double x) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(x / cellSize)));
  };
  std::uint64_t h = 0x9E3779B97F4A7C15ULL;
  for (const std::uint64_t c : {cell(pointOnUnitSphere.x()), cell(pointOnUnitSphere.y()),
                                cell(pointOnUnitSphere.z())}) {
    h ^= c + 0x9E3779B97F4A7C15ULL + (h << 6) + (h >> 2);
    h += 0x9E3779B97F4A7C15ULL;
    h = (h ^ (h >> 30)) * 0xBF58476D1CE4E5B9ULL;
    h = (h ^ (h >> 27)) * 0x94D049BB133111EBULL;
    h ^= h >> 31;
  }
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

double Lobe::diagonalAt(double lambdaNm) const { return hasDiagonal() ? diagonal(lambdaNm) : 0.0; }

double Lobe::kernel(double lambdaINm, double lambdaONm) const {
  if (lambdaONm < lambdaINm || lambdaONm <= 0.0) return 0.0;  // no anti-Stokes emission
  double sum = 0.0;
  for (const Fluorophore& f : fluorophores)
    sum += f.quantumYield * f.absorption(lambdaINm) * f.emission(lambdaONm);
  return sum * lambdaINm / lambdaONm;
}

double Lobe::reradiatedEnergy(double lambdaINm) const {
  if (fluorophores.empty()) return 0.0;
  // ∫_{λi}^{830} e(λo)/λo dλo: the partial first interval, then whole grid intervals.
  double sum = 0.0;
  for (const Fluorophore& f : fluorophores) {
    const double a = f.absorption(lambdaINm);
    if (a == 0.0) continue;
    auto h = [&f](double l) { return f.emission(l) / l; };
    double tail = 0.0;
    double lo = std::max(lambdaINm, kMaterialFirstNm);
    const double firstKnot = std::ceil(lo);
    if (firstKnot > lo) {
      tail += 0.5 * (h(lo) + h(firstKnot)) * (firstKnot - lo);
      lo = firstKnot;
    }
    for (double l = lo; l + kMaterialStepNm <= kMaterialLastNm + 1e-9; l += kMaterialStepNm)
      tail += 0.5 * (h(l) + h(l + kMaterialStepNm)) * kMaterialStepNm;
    sum += f.quantumYield * a * lambdaINm * tail;
  }
  return sum;
}

void validateMix(const SpeckleMix& mix, const std::string& source, const std::string& prefix) {
  auto unit = [&](double v, const char* key) {
    if (!(v >= 0.0 && v <= 1.0))
      throw MaterialError(source, prefix + key, "a visible fraction must lie in [0, 1]",
                          formatNumber(v));
  };
  unit(mix.fraction, "fraction");
  unit(mix.grazingFraction, "grazingFraction");
  if (!(mix.exponent > 0.0 && std::isfinite(mix.exponent)))
    throw MaterialError(source, prefix + "exponent", "must be > 0", formatNumber(mix.exponent));
  if (!(mix.speckleSize > 0.0 && std::isfinite(mix.speckleSize)))
    throw MaterialError(source, prefix + "speckleSize", "must be > 0 (a fraction of the radius)",
                        formatNumber(mix.speckleSize));
}

void validateComponent(const MaterialComponent& c, const std::string& source,
                       const std::string& prefix) {
  if (c.reflectance.empty())
    throw MaterialError(source, prefix + "body.reflectance", "missing (required)");
  checkSpectrumRange(c.reflectance, source, prefix + "body.reflectance", 0.0, 1.0,
                     "a reflectance");
  for (std::size_t k = 0; k < c.fluorophores.size(); ++k) {
    const Fluorophore& f = c.fluorophores[k];
    const std::string path = prefix + "fluorophores[" + std::to_string(k) + "].";
    if (f.absorption.empty()) throw MaterialError(source, path + "absorption", "missing (required)");
    if (f.emission.empty()) throw MaterialError(source, path + "emission", "missing (required)");
    checkSpectrumRange(f.absorption, source, path + "absorption", 0.0, 1.0,
                       "an absorbed fraction");
    checkSpectrumRange(f.emission, source, path + "emission", 0.0, INFINITY,
                       "an emission spectrum");
    if (!(f.quantumYield >= 0.0 && f.quantumYield <= 1.0))
      throw MaterialError(source, path + "quantumYield",
                          "must lie in [0, 1] (photons emitted per photon absorbed)",
                          formatNumber(f.quantumYield));
    const SampledSpectrum a = resampled(f.absorption);
    const SampledSpectrum e = resampled(f.emission);
    if (!(gridIntegral(e.values()) > 0.0))
      throw MaterialError(source, path + "emission",
                          "is zero everywhere in 300–830 nm: there is no emission shape");
    const double absorptionPeak = materialGrid().at(argMax(a.values()));
    const double emissionPeak = materialGrid().at(argMax(e.values()));
    if (!(emissionPeak > absorptionPeak))
      throw MaterialError(source, path + "emission",
                          "emission below excitation: the emission peak (" + formatNm(emissionPeak) +
                              ") must lie above the absorption peak (" + formatNm(absorptionPeak) +
                              "); a fluorophore emits at longer wavelengths than it absorbs");
  }
  if (c.coat) {
    if (!(c.coat->roughness > 0.0 && std::isfinite(c.coat->roughness)))
      throw MaterialError(source, prefix + "coat.roughness", "GGX α must be > 0",
                          formatNumber(c.coat->roughness));
    if (!(c.coat->ior >= 1.0 && std::isfinite(c.coat->ior)))
      throw MaterialError(source, prefix + "coat.ior", "a refractive index must be ≥ 1",
                          formatNumber(c.coat->ior));
  }

  // Photon budget: a photon is reflected by the body or absorbed by a fluorophore, not both.
  const MaterialComponent n = normalised(c);
  const WavelengthGrid& grid = materialGrid();
  for (std::size_t j = 0; j < grid.size(); ++j) {
    double total = n.reflectance.values()[j];
    for (const Fluorophore& f : n.fluorophores) total += f.absorption.values()[j];
    if (total > 1.0 + 1e-9)
      throw MaterialError(source,
                          prefix + "body.reflectance + fluorophores[*].absorption(" +
                              formatNm(grid.at(j)) + ")",
                          "energy gain: more photons reflected and absorbed than arrive (the sum "
                          "must be ≤ 1)",
                          formatNumber(total));
  }

  // Energy: the directional-hemispherical albedo, reflected plus reradiated, at a few angles.
  std::vector<Lobe> lobes;
  appendLobes(n, 0, lobes);
  const std::vector<MaterialComponent> components{n};
  const auto energy = lobeSpectralEnergy(lobes);
  for (const double thetaDeg : {0.0, 30.0, 60.0, 75.0, 85.0}) {
    const auto albedo = albedosOf(lobes, components, std::nullopt, std::cos(thetaDeg * kPi / 180.0));
    for (std::size_t j = 0; j < grid.size(); ++j) {
      double total = 0.0;
      for (std::size_t k = 0; k < lobes.size(); ++k) total += albedo[k] * energy[k][j];
      if (total > 1.0 + 1e-6)
        throw MaterialError(source,
                            prefix + "albedo(θi = " + formatNumber(thetaDeg) + "°, " +
                                formatNm(grid.at(j)) + ")",
                            "energy gain: reflected plus reradiated energy exceeds the incident",
                            formatNumber(total));
    }
  }
}

Material::Material(MaterialComponent component) {
  validateComponent(component, component.name.empty() ? "<material>" : component.name);
  name_ = component.name;
  description_ = component.description;
  std::vector<MaterialComponent> components;
  components.push_back(std::move(component));
  build(std::move(components));
}

Material::Material(MaterialComponent ground, MaterialComponent speckles, SpeckleMix mix) {
  const std::string source = ground.name.empty() ? "<material>" : ground.name;
  validateComponent(ground, source);
  validateComponent(speckles, source, "mix.second.");
  validateMix(mix, source);
  name_ = ground.name;
  description_ = ground.description;
  mix_ = mix;
  std::vector<MaterialComponent> components;
  components.push_back(std::move(ground));
  components.push_back(std::move(speckles));
  build(std::move(components));
  // Each component conserves energy; the view-dependent blend must too.
  const auto energy = lobeSpectralEnergy(lobes_);
  const WavelengthGrid& grid = materialGrid();
  for (const double thetaDeg : {0.0, 30.0, 60.0, 75.0, 85.0}) {
    const auto albedo = lobeAlbedos(std::cos(thetaDeg * kPi / 180.0));
    for (std::size_t j = 0; j < grid.size(); ++j) {
      double total = 0.0;
      for (std::size_t k = 0; k < lobes_.size(); ++k) total += albedo[k] * energy[k][j];
      if (total > 1.0 + 1e-6)
        throw MaterialError(source,
                            "mix: albedo(θi = " + formatNumber(thetaDeg) + "°, " +
                                formatNm(grid.at(j)) + ")",
                            "energy gain: the blend reflects and reradiates more than arrives",
                            formatNumber(total));
    }
  }
}

void Material::build(std::vector<MaterialComponent> components) {
  for (MaterialComponent& c : components) components_.push_back(normalised(std::move(c)));
  for (std::size_t i = 0; i < components_.size(); ++i)
    appendLobes(components_[i], static_cast<int>(i), lobes_);
}

const MaterialComponent& Material::component(int index) const {
  if (index < 0 || static_cast<std::size_t>(index) >= components_.size())
    throw std::out_of_range("material '" + name_ + "' has no component " + std::to_string(index));
  return components_[static_cast<std::size_t>(index)];
}

bool Material::isFluorescent() const {
  for (const Lobe& lobe : lobes_)
    for (const Fluorophore& f : lobe.fluorophores)
      if (f.quantumYield > 0.0 && gridIntegral(f.absorption.values()) > 0.0) return true;
  return false;
}

double Material::mixWeight(int component, double cosThetaO) const {
  return mixWeightOf(mix_, component, cosThetaO);
}

double Material::unmixedAngularFactor(std::size_t lobe, const Dirs& dirs) const {
  const Lobe& l = lobes_.at(lobe);
  return unmixedFactor(l.kind, components_[static_cast<std::size_t>(l.component)], dirs);
}

double Material::angularFactor(std::size_t lobe, const Dirs& dirs) const {
  const double g = unmixedAngularFactor(lobe, dirs);
  return g == 0.0 ? 0.0 : g * mixWeight(lobes_[lobe].component, dirs.cosThetaO);
}

double Material::reflectionDensity(const Dirs& dirs, double lambdaNm) const {
  double sum = 0.0;
  for (std::size_t k = 0; k < lobes_.size(); ++k)
    if (lobes_[k].hasDiagonal()) sum += angularFactor(k, dirs) * lobes_[k].diagonalAt(lambdaNm);
  return sum;
}

double Material::reradiationDensity(const Dirs& dirs, double lambdaINm, double lambdaONm) const {
  if (lambdaONm < lambdaINm) return 0.0;
  double sum = 0.0;
  for (std::size_t k = 0; k < lobes_.size(); ++k)
    if (lobes_[k].hasOffDiagonal())
      sum += angularFactor(k, dirs) * lobes_[k].kernel(lambdaINm, lambdaONm);
  return sum;
}

std::vector<double> Material::lobeResponses(const SampledSpectrum& illumination,
                                            const SampledSpectrum& detection) const {
  const WavelengthGrid& grid = materialGrid();
  const std::size_t n = grid.size();
  std::vector<double> in(n, 0.0);
  std::vector<double> out(n, 0.0);
  for (std::size_t j = 0; j < n; ++j) {
    if (!illumination.empty()) in[j] = illumination(grid.at(j));
    if (!detection.empty()) out[j] = detection(grid.at(j));
  }
  auto weight = [n](std::size_t j) { return (j == 0 || j + 1 == n) ? 0.5 : 1.0; };
  std::vector<double> result;
  result.reserve(lobes_.size());
  for (const Lobe& lobe : lobes_) {
    double c = 0.0;
    if (lobe.hasDiagonal())
      for (std::size_t j = 0; j < n; ++j)
        c += weight(j) * in[j] * lobe.diagonal.values()[j] * out[j] * kMaterialStepNm;
    for (const Fluorophore& f : lobe.fluorophores) {
      // ∫ I(λi) q a(λi) λi [∫_{λo ≥ λi} e(λo) D(λo)/λo dλo] dλi: the inner integral is a
      // reverse cumulative sum, so the double integral costs O(grid), and the step at λo = λi
      // (no anti-Stokes emission) is where the inner integral starts.
      const std::vector<double> tail = emissionTail(f.emission.values(), out);
      double s = 0.0;
      for (std::size_t j = 0; j < n; ++j)
        s += weight(j) * in[j] * f.absorption.values()[j] * grid.at(j) * tail[j] * kMaterialStepNm;
      c += f.quantumYield * s;
    }
    result.push_back(c);
  }
  return result;
}

bool Material::showsSpeckles(const Eigen::Vector3d& pointOnUnitSphere, double cosThetaO) const {
  if (!mix_) return false;
  return speckleHash(pointOnUnitSphere, mix_->speckleSize) < mix_->visibleFraction(cosThetaO);
}

std::vector<double> Material::lobeAlbedos(double cosThetaI) const {
  return albedosOf(lobes_, components_, mix_, cosThetaI);
}

double Material::directionalAlbedo(double cosThetaI, double lambdaINm) const {
  const std::vector<double> albedo = lobeAlbedos(cosThetaI);
  double total = 0.0;
  for (std::size_t k = 0; k < lobes_.size(); ++k)
    total += albedo[k] * (lobes_[k].diagonalAt(lambdaINm) + lobes_[k].reradiatedEnergy(lambdaINm));
  return total;
}

SampledSpectrum Material::directionalAlbedoSpectrum(double cosThetaI) const {
  const std::vector<double> albedo = lobeAlbedos(cosThetaI);
  const auto energy = lobeSpectralEnergy(lobes_);
  std::vector<double> total(materialGrid().size(), 0.0);
  for (std::size_t k = 0; k < lobes_.size(); ++k)
    for (std::size_t j = 0; j < total.size(); ++j) total[j] += albedo[k] * energy[k][j];
  return SampledSpectrum::onGrid(materialGrid(), std::move(total));
}

}  // namespace brrdf::sim
