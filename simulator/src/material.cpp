// material.cpp — evaluation, lobe decomposition and physical validation of simulator materials.
#include "brrdf/sim/material.hpp"

#include "brrdf/sim/radiative_transfer.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <map>
#include <mutex>
#include <span>
#include <string>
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

/// The medium's γ = √(1 − w) at every knot of materialGrid(), from the body's ρ(λ).
std::vector<double> mediumGamma(const MaterialComponent& c) {
  const MediumNodes& nodes = MediumNodes::instance();
  std::vector<double> gamma(materialGrid().size());
  for (std::size_t j = 0; j < gamma.size(); ++j) gamma[j] = nodes.gammaForAlbedo(c.reflectance.values()[j]);
  return gamma;
}

/// `s` times the hat weight of `node` at every knot's γ.
SampledSpectrum weightedByNode(const SampledSpectrum& s, const std::vector<double>& gamma, std::size_t node) {
  const MediumNodes& nodes = MediumNodes::instance();
  std::vector<double> v(gamma.size());
  for (std::size_t j = 0; j < v.size(); ++j) v[j] = (s.empty() ? 1.0 : s.values()[j]) * nodes.weight(node, gamma[j]);
  return SampledSpectrum::onGrid(materialGrid(), std::move(v));
}

bool anyPositive(const SampledSpectrum& s) {
  return std::any_of(s.values().begin(), s.values().end(), [](double v) { return v > 0.0; });
}

/// Reradiated energy Σ_λi q a(λi) λi ∫ e/λo (the lobe's spectral weight, summed over λi).
double fluorescentWeight(const Fluorophore& f) {
  const std::vector<double> tail = emissionTail(f.emission.values(), {});
  double sum = 0.0;
  for (std::size_t j = 0; j < tail.size(); ++j) sum += f.absorption.values()[j] * materialGrid().at(j) * tail[j];
  return f.quantumYield * sum;
}

/// A medium body: one body lobe per albedo node the body's γ(λ) touches, and one fluorescence
/// lobe per (excitation node, emission node) pair that carries at least kNodePairFloor of a
/// fluorophore's reradiated energy (Gaussian tails would touch every pair).
constexpr double kNodePairFloor = 1e-6;

double unmixedFactor(const Lobe& lobe, const MaterialComponent& c, const Dirs& d);

/// Medium lobes depend on the directions through cosθi and cosθo only (the H-functions, the
/// coat's transmission and refraction): tabulated on a kAngularTable² grid in (√cosθi, √cosθo).
constexpr std::size_t kAngularTable = 65;

double tableCosine(std::size_t index) {
  const double s = static_cast<double>(index) / (kAngularTable - 1);
  return s * s;
}

/// The lobes of one kind of a medium body (one per albedo node or node pair, up to a few
/// hundred) compressed into the few that carry them: g_k weighted by its kernel's size s_k,
/// A = diag(s) G = U Σ Vᵀ over the angular table, and f = Σ_k g_k K_k = Σ_r (σ_r V_r) Q_r with
/// Q_r = Σ_k (U_kr / s_k) K_k. Terms below kCompressionFloor σ₁ are dropped (what
/// tests/sim/test_medium.cpp measures as the compression's error). A compressed lobe's
/// spectra and yields are signed; only their sum is physical.
constexpr double kCompressionFloor = 1e-6;
constexpr std::size_t kMaxCompressedLobes = 24;

std::vector<Lobe> compressed(const std::vector<Lobe>& raw, const MaterialComponent& c,
                             const std::vector<std::vector<std::size_t>>& partDye = {},
                             const std::vector<double>& gamma = {}) {
  if (raw.empty()) return {};
  const auto k = static_cast<Eigen::Index>(raw.size());
  const auto n = static_cast<Eigen::Index>(kAngularTable * kAngularTable);
  Eigen::MatrixXd a(k, n);
  Eigen::VectorXd size(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const Lobe& lobe = raw[static_cast<std::size_t>(i)];
    double weight = 0.0;
    if (lobe.hasDiagonal()) {
      for (const double v : lobe.diagonal.values()) weight += v * v;
      weight = std::sqrt(weight / static_cast<double>(lobe.diagonal.values().size()));
    }
    for (const Fluorophore& f : lobe.fluorophores) weight += fluorescentWeight(f);
    size(i) = weight;
    for (std::size_t p = 0; p < kAngularTable; ++p)
      for (std::size_t q = 0; q < kAngularTable; ++q) {
        Dirs d;
        d.cosThetaI = tableCosine(p);
        d.cosThetaO = tableCosine(q);
        a(i, static_cast<Eigen::Index>(p * kAngularTable + q)) = weight * unmixedFactor(lobe, c, d);
      }
  }
  // The SVD through the k × k Gram matrix A Aᵀ = U Σ² Uᵀ (k ≤ a few hundred, n = 4225): σ V_r =
  // Aᵀ U_r. Squaring costs precision only below 10⁻⁸ σ₁, under kCompressionFloor.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(a * a.transpose());
  const Eigen::VectorXd lambda = eigen.eigenvalues().reverse();
  const Eigen::MatrixXd u = eigen.eigenvectors().rowwise().reverse();
  std::vector<Lobe> out;
  for (Eigen::Index r = 0; r < lambda.size() && out.size() < kMaxCompressedLobes; ++r) {
    if (!(lambda(r) > kCompressionFloor * kCompressionFloor * lambda(0))) break;
    Lobe lobe;
    lobe.kind = raw.front().kind;
    lobe.component = raw.front().component;
    auto table = std::make_shared<std::vector<double>>(static_cast<std::size_t>(n));
    const Eigen::VectorXd scaled = a.transpose() * u.col(r);  // σ_r V_r
    for (Eigen::Index j = 0; j < n; ++j) (*table)[static_cast<std::size_t>(j)] = scaled(j);
    lobe.table = std::move(table);
    std::vector<double> diagonal(materialGrid().size(), 0.0);
    bool anyDiagonal = false;
    for (Eigen::Index i = 0; i < k; ++i) {
      const Lobe& source = raw[static_cast<std::size_t>(i)];
      const double coefficient = u(i, r) / size(i);
      if (source.hasDiagonal()) {
        anyDiagonal = true;
        for (std::size_t j = 0; j < diagonal.size(); ++j) diagonal[j] += coefficient * source.diagonal.values()[j];
      }
      for (Fluorophore f : source.fluorophores) {
        f.quantumYield *= coefficient;
        lobe.fluorophores.push_back(std::move(f));
      }
    }
    if (anyDiagonal) lobe.diagonal = SampledSpectrum::onGrid(materialGrid(), std::move(diagonal));
    if (!partDye.empty()) {
      // The same kernel as the parts, in closed form over the node pairs for kernel().
      const std::size_t nodes = MediumNodes::instance().size();
      auto closed = std::make_shared<NodeKernel>();
      closed->dyes = c.fluorophores;
      closed->gamma = gamma;
      closed->weights.assign(c.fluorophores.size(), std::vector<double>(nodes * nodes, 0.0));
      for (Eigen::Index i = 0; i < k; ++i) {
        const Lobe& source = raw[static_cast<std::size_t>(i)];
        const auto cell = static_cast<std::size_t>(source.nodeIn) * nodes + static_cast<std::size_t>(source.nodeOut);
        for (const std::size_t j : partDye[static_cast<std::size_t>(i)])
          closed->weights[j][cell] += u(i, r) / size(i);
      }
      lobe.nodeKernel = std::move(closed);
    }
    out.push_back(std::move(lobe));
  }
  return out;
}

std::vector<Lobe> buildMediumLobes(const MaterialComponent& c, const std::vector<double>& gamma);

/// A component's compressed medium lobes, kept per content: parsing validates a component, the
/// Material constructor validates it again and builds it, and the three would compress alike.
void appendMediumLobes(const MaterialComponent& c, int component, std::vector<Lobe>& lobes) {
  const std::vector<double> gamma = mediumGamma(c);
  std::string key;
  auto add = [&key](std::span<const double> values) {
    key.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(double));
  };
  add(gamma);
  for (const Fluorophore& f : c.fluorophores) {
    add(f.absorption.values());
    add(f.emission.values());
    add(std::array{f.quantumYield});
  }
  if (c.coat) add(std::array{c.coat->roughness, c.coat->ior, c.coat->dispersionNm2});
  static std::mutex mutex;
  static std::map<std::string, std::vector<Lobe>> cache;
  std::vector<Lobe> built;
  {
    std::lock_guard lock(mutex);
    if (const auto it = cache.find(key); it != cache.end()) built = it->second;
  }
  if (built.empty()) {
    built = buildMediumLobes(c, gamma);
    std::lock_guard lock(mutex);
    if (cache.size() >= 64) cache.clear();  // a bound, not an LRU: materials are few per process
    cache.emplace(key, built);
  }
  for (Lobe& lobe : built) {
    lobe.component = component;
    lobes.push_back(std::move(lobe));
  }
}

std::vector<Lobe> buildMediumLobes(const MaterialComponent& c, const std::vector<double>& gamma) {
  const int component = 0;
  std::vector<Lobe> lobes;
  const std::size_t count = MediumNodes::instance().size();
  std::vector<Lobe> bodies, fluorescences;
  std::vector<std::vector<std::size_t>> partDye;  // which fluorophore each part of a raw lobe is
  std::vector<double> wholeWeight;                // each fluorophore's reradiated energy, once
  for (const Fluorophore& f : c.fluorophores) wholeWeight.push_back(fluorescentWeight(f));
  for (std::size_t m = 0; m < count; ++m) {
    Lobe body;
    body.kind = LobeKind::kBody;
    body.component = component;
    body.diagonal = weightedByNode({}, gamma, m);
    body.nodeIn = body.nodeOut = static_cast<int>(m);
    if (anyPositive(body.diagonal)) bodies.push_back(std::move(body));
  }
  for (std::size_t m = 0; m < count; ++m)
    for (std::size_t n = 0; n < count; ++n) {
      Lobe fluorescence;
      fluorescence.kind = LobeKind::kFluorescence;
      fluorescence.component = component;
      fluorescence.nodeIn = static_cast<int>(m);
      fluorescence.nodeOut = static_cast<int>(n);
      std::vector<std::size_t> dyes;
      for (std::size_t j = 0; j < c.fluorophores.size(); ++j) {
        const Fluorophore& f = c.fluorophores[j];
        Fluorophore part = f;
        part.absorption = weightedByNode(f.absorption, gamma, m);
        part.emission = weightedByNode(f.emission, gamma, n);
        const double whole = wholeWeight[j];
        if (whole > 0.0 && fluorescentWeight(part) >= kNodePairFloor * whole) {
          fluorescence.fluorophores.push_back(std::move(part));
          dyes.push_back(j);
        }
      }
      if (!fluorescence.hasOffDiagonal()) continue;
      fluorescence.medium = MediumNodes::instance().fluorescence(m, n);
      fluorescences.push_back(std::move(fluorescence));
      partDye.push_back(std::move(dyes));
    }
  for (Lobe& lobe : compressed(bodies, c)) lobes.push_back(std::move(lobe));
  for (Lobe& lobe : compressed(fluorescences, c, partDye, gamma)) lobes.push_back(std::move(lobe));
  return lobes;
}

constexpr std::size_t kIorNodes = 3;

void appendLobes(const MaterialComponent& c, int component, std::vector<Lobe>& lobes) {
  if (c.scattering == BodyScattering::kMedium) {
    appendMediumLobes(c, component, lobes);
  } else {
    Lobe body;
    body.kind = LobeKind::kBody;
    body.component = component;
    body.diagonal = c.reflectance;
    lobes.push_back(std::move(body));
    if (c.roughnessDeg > 0.0) {
      Lobe bounce;
      bounce.kind = LobeKind::kInterreflection;
      bounce.component = component;
      std::vector<double> squared(c.reflectance.values().begin(), c.reflectance.values().end());
      for (double& v : squared) v *= v;
      bounce.diagonal = SampledSpectrum::onGrid(materialGrid(), std::move(squared));
      lobes.push_back(std::move(bounce));
    }
    if (!c.fluorophores.empty()) {
      Lobe fluorescence;
      fluorescence.kind = LobeKind::kFluorescence;
      fluorescence.component = component;
      fluorescence.fluorophores = c.fluorophores;
      lobes.push_back(std::move(fluorescence));
    }
  }
  if (c.coat && c.coat->dispersionNm2 == 0.0) {
    Lobe specular;
    specular.kind = LobeKind::kSpecular;
    specular.component = component;
    // A dielectric coat with a constant index reflects every wavelength alike.
    specular.diagonal = SampledSpectrum::onGrid(materialGrid(),
                                                std::vector<double>(materialGrid().size(), 1.0));
    lobes.push_back(std::move(specular));
  } else if (c.coat) {
    // A dispersive coat: F(θd, n(λ)) interpolated linearly in n between kIorNodes indices over
    // the grid's range of n(λ) (F is smooth in n: ≤ 3·10⁻⁴ relative, tests/sim/test_medium.cpp).
    const WavelengthGrid& grid = materialGrid();
    const double lo = c.coat->iorAt(kMaterialLastNm), hi = c.coat->iorAt(kMaterialFirstNm);
    for (std::size_t t = 0; t < kIorNodes; ++t) {
      const double node = lo + (hi - lo) * static_cast<double>(t) / (kIorNodes - 1);
      std::vector<double> weight(grid.size());
      for (std::size_t j = 0; j < grid.size(); ++j)
        weight[j] = hatWeight((c.coat->iorAt(grid.at(j)) - lo) / (hi - lo) * (kIorNodes - 1), t);
      Lobe specular;
      specular.kind = LobeKind::kSpecular;
      specular.component = component;
      specular.specularIor = node;
      specular.diagonal = SampledSpectrum::onGrid(grid, std::move(weight));
      lobes.push_back(std::move(specular));
    }
  }
}

/// Cosine of the refracted direction inside a coat of index n (Snell; azimuth unchanged).
double refractedCosine(double cosTheta, double ior) {
  return std::sqrt(std::max(0.0, 1.0 - (1.0 - cosTheta * cosTheta) / (ior * ior)));
}

/// Oren–Nayar (1994), qualitative model: the first-order factor multiplying ρ/π, and the
/// second-order (interreflection) factor multiplying ρ²/π. σ in radians.
double orenNayarFirst(double ci, double co, double cosPhi, double sigma) {
  const double s2 = sigma * sigma;
  const double a = 1.0 - 0.5 * s2 / (s2 + 0.33);
  const double b = 0.45 * s2 / (s2 + 0.09);
  const double ti = std::acos(std::clamp(ci, -1.0, 1.0)), to = std::acos(std::clamp(co, -1.0, 1.0));
  const double alpha = std::max(ti, to), beta = std::min(ti, to);
  return a + b * std::max(0.0, cosPhi) * std::sin(alpha) * std::tan(beta);
}

double orenNayarSecond(double ci, double co, double cosPhi, double sigma) {
  const double s2 = sigma * sigma;
  const double beta = std::min(std::acos(std::clamp(ci, -1.0, 1.0)), std::acos(std::clamp(co, -1.0, 1.0)));
  const double t = 2.0 * beta / kPi;
  return 0.17 * s2 / (s2 + 0.13) * (1.0 - cosPhi * t * t);
}

/// cos(φi − φo) from the four cosines: ωi·ωo = cos 2θd = cosθi cosθo + sinθi sinθo cos Δφ.
double cosAzimuth(const Dirs& d) {
  const double si = std::sqrt(std::max(0.0, 1.0 - d.cosThetaI * d.cosThetaI));
  const double so = std::sqrt(std::max(0.0, 1.0 - d.cosThetaO * d.cosThetaO));
  if (si * so < 1e-12) return 0.0;
  const double dot = 2.0 * d.cosThetaD * d.cosThetaD - 1.0;
  return std::clamp((dot - d.cosThetaI * d.cosThetaO) / (si * so), -1.0, 1.0);
}

/// g of a lobe of component `c`, without any mix weight.
double unmixedFactor(const Lobe& lobe, const MaterialComponent& c, const Dirs& d) {
  if (!d.aboveSurface()) return 0.0;
  if (lobe.table) return bilinearOnRootCosines(*lobe.table, kAngularTable, d.cosThetaI, d.cosThetaO);
  if (lobe.kind == LobeKind::kSpecular) {
    if (!c.coat || d.cosThetaH <= 0.0 || d.cosThetaD <= 0.0) return 0.0;
    const double alpha = c.coat->roughness;
    const double ior = lobe.specularIor > 0.0 ? lobe.specularIor : c.coat->ior;
    return fresnelDielectric(d.cosThetaD, ior) * ggxDistribution(d.cosThetaH, alpha) *
           smithG(d.cosThetaI, d.cosThetaO, alpha) / (4.0 * d.cosThetaI * d.cosThetaO);
  }
  // Body and fluorescence: what enters through the coat, scattered or re-emitted in the body,
  // and what of it leaves through the coat again, the body seeing the refracted directions.
  // Internal reflection at the coat (which would send some light back into the body) is
  // neglected.
  double transmitted = 1.0;
  double ci = d.cosThetaI, co = d.cosThetaO;
  if (c.coat) {
    transmitted = (1.0 - fresnelDielectric(d.cosThetaI, c.coat->ior)) *
                  (1.0 - fresnelDielectric(d.cosThetaO, c.coat->ior));
    if (c.scattering == BodyScattering::kMedium || c.roughnessDeg > 0.0) {
      ci = refractedCosine(ci, c.coat->ior);
      co = refractedCosine(co, c.coat->ior);
    }
  }
  if (lobe.nodeIn >= 0) {
    const MediumNodes& nodes = MediumNodes::instance();
    if (lobe.kind == LobeKind::kBody)
      return transmitted * mediumReflection(nodes.h(static_cast<std::size_t>(lobe.nodeIn)), ci, co);
    return transmitted * (*lobe.medium)(ci, co);
  }
  const double sigma = c.roughnessDeg * kPi / 180.0;
  if (lobe.kind == LobeKind::kInterreflection)
    return transmitted / kPi * orenNayarSecond(ci, co, cosAzimuth(d), sigma);
  if (c.roughnessDeg > 0.0) return transmitted / kPi * orenNayarFirst(ci, co, cosAzimuth(d), sigma);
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
    if (lobe.kind != LobeKind::kSpecular && c.roughnessDeg > 0.0) {
      // Oren–Nayar depends on the azimuth: midpoint rule in (μo, φ), φ ∈ [0, π] by symmetry.
      constexpr int kMu = 512, kPhi = 128;
      const Eigen::Vector3d wi(si, 0.0, ci);
      double sum = 0.0;
      for (int a = 0; a < kMu; ++a) {
        const double mu = (a + 0.5) / kMu;
        const double so = std::sqrt(1.0 - mu * mu);
        for (int b = 0; b < kPhi; ++b) {
          const double phi = kPi * (b + 0.5) / kPhi;
          const Eigen::Vector3d wo(so * std::cos(phi), so * std::sin(phi), mu);
          sum += unmixedFactor(lobe, c, Dirs::fromLocal(wi, wo)) * mixWeightOf(mix, lobe.component, mu) * mu;
        }
      }
      result[k] = sum * 2.0 * kPi / (kMu * kPhi);  // ∫dμ ∫₀^{2π}dφ = 2 · (1/kMu) · (π/kPhi) · Σ
      continue;
    }
    if (lobe.kind != LobeKind::kSpecular && (lobe.nodeIn >= 0 || lobe.table)) {
      // A medium lobe depends on θi and θo only: 2π ∫ g μo dμo, midpoint rule in μo.
      constexpr int kSteps = 2048;
      double sum = 0.0;
      for (int j = 0; j < kSteps; ++j) {
        const double mu = (j + 0.5) / kSteps;
        Dirs d;
        d.cosThetaI = ci;
        d.cosThetaO = mu;
        sum += unmixedFactor(lobe, c, d) * mixWeightOf(mix, lobe.component, mu) * mu;
      }
      result[k] = 2.0 * kPi * sum / kSteps;
      continue;
    }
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
        sum += fresnelDielectric(cd, lobe.specularIor > 0.0 ? lobe.specularIor : c.coat->ior) *
               smithG(ci, wo.z(), alpha) * cd / (ci * ch) *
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
  if (nodeKernel) {
    const NodeKernel& k = *nodeKernel;
    const std::size_t nodes = MediumNodes::instance().size();
    // γ at λ (linear between knots, like every grid spectrum), then its cell among the nodes.
    auto node = [&](double lambda) {
      const GridCell knot = gridCell((lambda - kMaterialFirstNm) / kMaterialStepNm, k.gamma.size());
      const double g = k.gamma[knot.index] + knot.fraction * (k.gamma[knot.index + 1] - k.gamma[knot.index]);
      return gridCell(g * static_cast<double>(nodes - 1), nodes);
    };
    const GridCell in = node(lambdaINm), out = node(lambdaONm);
    double sum = 0.0;
    for (std::size_t j = 0; j < k.dyes.size(); ++j) {
      const double pairs = bilinearAt(k.weights[j], nodes, in, out);
      if (pairs != 0.0)
        sum += pairs * k.dyes[j].quantumYield * k.dyes[j].absorption(lambdaINm) * k.dyes[j].emission(lambdaONm);
    }
    return sum * lambdaINm / lambdaONm;
  }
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
    if (!(c.coat->dispersionNm2 >= 0.0 && c.coat->dispersionNm2 <= 30000.0))
      throw MaterialError(source, prefix + "coat.ior.cauchyB",
                          "Cauchy B must lie in [0, 30000] nm² (normal dispersion; lacquers 3000–6000)",
                          formatNumber(c.coat->dispersionNm2));
    if (!(c.coat->iorAt(kMaterialLastNm) >= 1.0))
      throw MaterialError(source, prefix + "coat.ior", "the index falls below 1 at 830 nm",
                          formatNumber(c.coat->iorAt(kMaterialLastNm)));
  }

  if (c.scattering == BodyScattering::kMedium && c.roughnessDeg > 0.0)
    throw MaterialError(source, prefix + "body.roughness",
                        "Oren–Nayar roughness applies to a lambertian body; a medium body's angular "
                        "shape comes from its albedo",
                        formatNumber(c.roughnessDeg));
  if (!(c.roughnessDeg >= 0.0 && c.roughnessDeg <= 60.0))
    throw MaterialError(source, prefix + "body.roughness",
                        "the Oren–Nayar facet slope σ must lie in [0°, 60°]", formatNumber(c.roughnessDeg));

  // Photon budget: a photon is reflected by the body or absorbed by a fluorophore, not both.
  // In a medium body a dye's absorption is its share of what the body absorbs, so the shares
  // alone must not exceed 1.
  const MaterialComponent n = normalised(c);
  const WavelengthGrid& grid = materialGrid();
  const bool medium = c.scattering == BodyScattering::kMedium;
  for (std::size_t j = 0; j < grid.size(); ++j) {
    double total = medium ? 0.0 : n.reflectance.values()[j];
    for (const Fluorophore& f : n.fluorophores) total += f.absorption.values()[j];
    if (medium && total > 1.0 + 1e-9)
      throw MaterialError(source, prefix + "fluorophores[*].absorption(" + formatNm(grid.at(j)) + ")",
                          "in a medium body the dyes' shares of the absorbed light must add up to ≤ 1",
                          formatNumber(total));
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
  return unmixedFactor(l, components_[static_cast<std::size_t>(l.component)], dirs);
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
