// test_medium.cpp — the scattering-medium body (docs/materials.md §1): the H-function against
// Chandrasekhar's tables and its own moment identity, the reflection function against a Monte
// Carlo random walk, the fluorescence-at-depth approximation against the same walk (its error
// stated), energy and reciprocity, the node expansion against the exact model, and the rank
// the new physics gives the shipped coated paints.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <utility>

#include <Eigen/SVD>

#include "brrdf/core/band.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/radiative_transfer.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"

using namespace brrdf::sim;

namespace {

constexpr double kPi = std::numbers::pi;
const std::filesystem::path kLibrary = BRRDF_MATERIALS_DIR;

Eigen::Vector3d direction(double thetaRad, double phiRad) {
  return {std::sin(thetaRad) * std::cos(phiRad), std::sin(thetaRad) * std::sin(phiRad), std::cos(thetaRad)};
}

Dirs dirsAt(double thetaIDeg, double thetaODeg, double phiDeg = 180.0) {
  return Dirs::fromLocal(direction(thetaIDeg * kPi / 180, 0.0), direction(thetaODeg * kPi / 180, phiDeg * kPi / 180));
}

/// The single-scattering albedo whose exact bihemispherical albedo is ρ (bisection).
double exactAlbedoFor(double rho) {
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (HFunction(mid).bihemisphericalAlbedo() < rho ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// Monte Carlo radiative transfer in a semi-infinite medium of isotropic scatterers, scattering
/// coefficient 1 at every wavelength (extinction 1/w): light enters at cosθi; what the medium
/// absorbs at λi is re-emitted isotropically at λo (the dye's share and yield 1). Next-event
/// estimates of the emergent radiance per unit irradiance at cosθo, for the light reflected at λi
/// and the light re-emitted at λo: the BRDF and the fluorescence per unit kernel, sr⁻¹.
struct WalkResult {
  double reflection = 0.0, fluorescence = 0.0;
};

WalkResult randomWalk(double wIn, double wOut, double cosThetaI, double cosThetaO, int photons, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  auto freePath = [&](double w) { return -std::log(1.0 - uniform(rng)) * w; };  // extinction 1/w
  auto isotropic = [&] { return 2.0 * uniform(rng) - 1.0; };                        // cos to the inward normal
  // Radiance at the surface towards cosθo from an isotropic event at depth z in a medium of
  // extinction 1/w: (1/4π) e^{−z/(w μo)} / μo per unit area.
  auto towardsViewer = [&](double z, double w) { return std::exp(-z / (w * cosThetaO)) / (4.0 * kPi * cosThetaO); };
  double reflection = 0.0, fluorescence = 0.0;
  for (int p = 0; p < photons; ++p) {
    double z = 0.0, mu = cosThetaI;  // mu > 0 points into the medium
    while (true) {
      z += freePath(wIn) * mu;
      if (z < 0.0) break;
      if (uniform(rng) < wIn) {
        reflection += towardsViewer(z, wIn);  // this scattering's share towards the viewer
        mu = isotropic();
        continue;
      }
      // Absorbed at λi: the dye re-emits at λo, and the emission walks on at λo.
      fluorescence += towardsViewer(z, wOut);
      double muOut = isotropic();
      while (wOut > 0.0) {
        z += freePath(wOut) * muOut;
        if (z < 0.0) break;
        fluorescence += wOut * towardsViewer(z, wOut);
        if (uniform(rng) >= wOut) break;
        muOut = isotropic();
      }
      break;
    }
  }
  return {reflection / photons, fluorescence / photons};
}

/// Residual energy about the mean after n components, for n = 0 … maxN: rows are samples.
std::vector<double> residualEnergy(const Eigen::MatrixXd& samples, std::size_t maxN) {
  const Eigen::MatrixXd centred = samples.rowwise() - samples.colwise().mean();
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(centred);
  const Eigen::VectorXd s2 = svd.singularValues().array().square();
  std::vector<double> r(maxN + 1, 0.0);
  for (std::size_t n = 0; n <= maxN; ++n) r[n] = s2.tail(s2.size() - std::min<Eigen::Index>(n, s2.size())).sum() / s2.sum();
  return r;
}

std::size_t componentsFor(const std::vector<double>& r, double level) {
  for (std::size_t n = 0; n < r.size(); ++n)
    if (r[n] <= level) return n;
  return r.size();
}

/// The noise-free truth of every lit, visible pixel at the study's basis angles (5°, 70°, 150°)
/// on an 85 × 64 sensor: pixels × 170 pairs.
Eigen::MatrixXd basisAngleTruth(const Material& material, double minThetaHDeg = 0.0) {
  const SimRigConfig config = SimRigConfig::defaults().withResolution(85, 64);
  const brrdf::PairSet pairs;
  const Renderer renderer(config, material, 1);
  const GroundTruth truth(material, pairs, renderer.bandSet(pairs));
  std::vector<Eigen::VectorXd> rows;
  for (const double beta : {5.0, 70.0, 150.0}) {
    brrdf::RigGeometry g = config.geometry;
    g.betaDeg = beta;
    const brrdf::SphereView view = brrdf::computeSphereView(g);
    for (std::size_t i = 0; i < view.mask.size(); ++i) {
      if (!view.mask[i]) continue;
      const Eigen::Vector3d n = view.normal[i].cast<double>(), wi = view.wi[i].cast<double>(), wo = view.wo[i].cast<double>();
      const Eigen::Vector3d h = (wi + wo).normalized();
      const Dirs d{n.dot(wi), n.dot(wo), n.dot(h), wi.dot(h)};
      if (d.aboveSurface() && std::acos(std::min(1.0, d.cosThetaH)) >= minThetaHDeg * kPi / 180) rows.push_back(truth.sample(d));
    }
  }
  Eigen::MatrixXd m(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) m.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  return m;
}

const std::string kMediumPaint = R"(
name = "medium-paint"
[body]
scattering = "medium"
reflectance = { shape = "logistic", midNm = 560, widthNm = 15, low = 0.05, high = 0.85 }
[[fluorophores]]
absorption = { shape = "gaussian", centreNm = 480, fwhmNm = 90, peak = 0.9 }
emission = { shape = "gaussian", centreNm = 580, fwhmNm = 45, peak = 1 }
quantumYield = 0.8
)";

}  // namespace

TEST_CASE("H-function: Chandrasekhar's values and the zeroth-moment identity", "[medium]") {
  // Chandrasekhar (1950), Table XIII, conservative isotropic scattering: H(0.5) = 2.0127,
  // H(1) = 2.9078.
  const HFunction conservative(1.0);
  CHECK(conservative.exact(0.5) == Approx(2.0127).margin(2e-4));
  CHECK(conservative.exact(1.0) == Approx(2.9078).margin(2e-4));
  CHECK(conservative.exact(0.0) == Approx(1.0).margin(1e-9));
  for (const double w : {0.0, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0}) {
    INFO("w = " << w);
    const HFunction h(w);
    // α₀ = ∫ H dμ = 2 (1 − √(1 − w)) / w, a consequence of the H-equation not used to solve it.
    const double alpha0 = w > 0 ? 2.0 * (1.0 - std::sqrt(1.0 - w)) / w : 1.0;
    CHECK(h.moment(0) == Approx(alpha0).epsilon(1e-9));
    for (const double mu : {0.0, 1e-4, 0.013, 0.2, 0.5, 0.77, 1.0}) CHECK(h(mu) == Approx(h.exact(mu)).epsilon(1e-5));
    for (const double mu : {1.7, 6.0, 17.0, 40.0}) CHECK(h(mu) == Approx(h.exact(mu)).epsilon(2e-4));
    CHECK(h.bihemisphericalAlbedo() <= 1.0 + 1e-12);
  }
}

TEST_CASE("medium: the reflection function agrees with a Monte Carlo random walk", "[medium]") {
  // Independent of the H-function: photons walk through the medium; the estimate's standard
  // error at 4·10⁵ photons is below 0.5 %.
  for (const double w : {0.5, 0.9, 0.98})
    for (const auto& [ti, to] : {std::pair{0.0, 0.0}, std::pair{60.0, 20.0}, std::pair{30.0, 75.0}}) {
      const double ci = std::cos(ti * kPi / 180), co = std::cos(to * kPi / 180);
      const WalkResult walk = randomWalk(w, w, ci, co, 400000, 7);
      const double model = mediumReflection(HFunction(w), ci, co);
      INFO("w = " << w << ", θi = " << ti << "°, θo = " << to << "°: walk " << walk.reflection << ", model " << model);
      CHECK(model == Approx(walk.reflection).epsilon(0.02));
    }
}

TEST_CASE("medium: fluorescence at depth against the random walk, and never more energy than absorbed", "[medium]") {
  // The model takes the diffusely scattered excitation to be absorbed where the direct beam is;
  // the walk does not. The deviation is the approximation's error, stated in docs/materials.md:
  // within 12 % where the excitation band is dark (w_i ≤ 0.5, a dye's absorption band), within
  // 40 % for a bright excitation band (w_i = 0.9, where a dye absorbs little).
  struct Case {
    double wIn, wOut, tolerance;
  };
  double worstDark = 0.0, worstBright = 0.0;
  for (const Case c : {Case{0.1, 0.9, 0.12}, Case{0.3, 0.95, 0.12}, Case{0.5, 0.5, 0.12}, Case{0.5, 0.2, 0.12},
                       Case{0.9, 0.9, 0.40}, Case{0.9, 0.5, 0.40}})
    for (const auto& [ti, to] : {std::pair{0.0, 0.0}, std::pair{60.0, 20.0}, std::pair{20.0, 70.0}}) {
      const double ci = std::cos(ti * kPi / 180), co = std::cos(to * kPi / 180);
      const WalkResult walk = randomWalk(c.wIn, c.wOut, ci, co, 300000, 11);
      const HFunction in(c.wIn), out(c.wOut);
      const DiffuseField inField(in), outField(out);
      const double model = FluorescenceKernel(in, inField, out, outField)(ci, co);
      const double deviation = std::abs(model / walk.fluorescence - 1.0);
      (c.wIn <= 0.5 ? worstDark : worstBright) = std::max(c.wIn <= 0.5 ? worstDark : worstBright, deviation);
      INFO("w_i = " << c.wIn << ", w_o = " << c.wOut << ", θi = " << ti << "°, θo = " << to << "°: walk "
                    << walk.fluorescence << ", model " << model);
      CHECK(deviation < c.tolerance);
    }
  std::printf("fluorescence at depth vs random walk: worst %.1f %% (w_i ≤ 0.5), %.1f %% (w_i = 0.9)\n",
              100 * worstDark, 100 * worstBright);
  // Energy: what leaves at λo is at most what the medium absorbed at λi (all of it when the
  // medium does not absorb at λo, w_o = 1; the discretisation adds up to 0.2 % there).
  for (const double wi : {0.0, 0.3, 0.9, 1.0})
    for (const double wo : {0.05, 0.5, 0.99, 1.0})
      for (const double ti : {0.0, 45.0, 85.0}) {
        const HFunction in(wi), out(wo);
        const DiffuseField inField(in), outField(out);
        const FluorescenceKernel kernel(in, inField, out, outField);
        const double ci = std::cos(ti * kPi / 180);
        double escaped = 0.0;
        constexpr int kSteps = 4000;
        for (int j = 0; j < kSteps; ++j) {
          const double mu = (j + 0.5) / kSteps;
          escaped += 2 * kPi * kernel(ci, mu) * mu / kSteps;
        }
        const double absorbed = std::sqrt(1.0 - wi) * in(ci);
        INFO("w_i = " << wi << ", w_o = " << wo << ", θi = " << ti);
        CHECK(escaped <= absorbed * (1.0 + 3e-3));
        if (wo == 1.0) CHECK(escaped == Approx(absorbed).epsilon(3e-3));
      }
}

TEST_CASE("medium: energy, reciprocity and the albedo the file gives", "[medium]") {
  const Material m = parseMaterial(R"(
[body]
scattering = "medium"
reflectance = [[400, 0.05], [550, 0.5], [700, 0.95]]
)", "medium.toml", kLibrary);
  // The directional albedo is 1 − γ H(μi) per node, interpolated: ≤ 1, and its average over the
  // hemisphere of incidence (2 ∫ A μ dμ) is the file's ρ exactly.
  for (const double lambda : {400.0, 480.0, 550.0, 640.0, 700.0}) {
    INFO(lambda << " nm");
    double white = 0.0;
    constexpr int kSteps = 64;
    for (int j = 0; j < kSteps; ++j) {
      const double mu = (j + 0.5) / kSteps;
      const double a = m.directionalAlbedo(mu, lambda);
      CHECK(a <= 1.0);
      white += 2.0 * a * mu / kSteps;
    }
    const double rho = lambda <= 550 ? 0.05 + (lambda - 400) / 150 * 0.45 : 0.5 + (lambda - 550) / 150 * 0.45;
    CHECK(white == Approx(rho).epsilon(2e-3));
  }
  // Reciprocal: f(ωi, ωo) = f(ωo, ωi) at every wavelength.
  for (const auto& [ti, to, phi] : {std::tuple{10.0, 70.0, 40.0}, std::tuple{55.0, 5.0, 170.0}, std::tuple{80.0, 30.0, 90.0}})
    for (const double lambda : {420.0, 600.0}) {
      const double forward = m.reflectionDensity(dirsAt(ti, to, phi), lambda);
      const double back = m.reflectionDensity(dirsAt(to, ti, phi), lambda);
      CHECK(forward == Approx(back).epsilon(1e-6));
    }
}

TEST_CASE("medium: the node expansion against the exact model between nodes", "[medium]") {
  // The renderer and the truth use the hat expansion in γ = √(1 − w); the exact reflection
  // function at the same bihemispherical albedo differs by at most 1.5 % (dark, near-grazing)
  // and 0.5 % where ρ ≥ 0.3.
  double worst = 0.0, worstBright = 0.0;
  for (const double rho : {0.03, 0.11, 0.3, 0.47, 0.73, 0.9, 0.985}) {
    const Material m = parseMaterial("[body]\nscattering = \"medium\"\nreflectance = " + std::to_string(rho) + "\n",
                                     "flat.toml", kLibrary);
    const HFunction exact(exactAlbedoFor(rho));
    for (const double ti : {0.0, 30.0, 60.0, 80.0})
      for (const double to : {0.0, 45.0, 75.0, 85.0}) {
        const Dirs d = dirsAt(ti, to);
        const double e = mediumReflection(exact, d.cosThetaI, d.cosThetaO);
        const double deviation = std::abs(m.reflectionDensity(d, 550.0) / e - 1.0);
        worst = std::max(worst, deviation);
        if (rho >= 0.3) worstBright = std::max(worstBright, deviation);
      }
  }
  std::printf("node expansion vs exact reflection: worst %.2f %% (ρ ≥ 0.3: %.2f %%)\n", 100 * worst, 100 * worstBright);
  CHECK(worst < 0.015);
  CHECK(worstBright < 0.005);
}

TEST_CASE("medium: the angular shape depends on the wavelength, so the material is not separable", "[medium]") {
  const Material m = parseMaterial(kMediumPaint, "medium-paint.toml", kLibrary);
  // Grazing-to-normal ratio of the diagonal: Lommel–Seeliger-like in the dark blue, flatter
  // in the bright red.
  auto shape = [&](double lambda) {
    return m.reflectionDensity(dirsAt(70, 70, 180), lambda) / m.reflectionDensity(dirsAt(0, 0), lambda);
  };
  CHECK(shape(440.0) > 1.3 * shape(650.0));
  // The fluorescence's angular shape depends on (λi, λo): the inner filter.
  auto fshape = [&](double li, double lo) {
    return m.reradiationDensity(dirsAt(70, 10, 180), li, lo) / m.reradiationDensity(dirsAt(10, 70, 180), li, lo);
  };
  CHECK(std::abs(fshape(450.0, 560.0) / fshape(450.0, 620.0) - 1.0) > 0.02);
  // Never reradiates to shorter wavelengths.
  CHECK(m.reradiationDensity(dirsAt(20, 20), 560.0, 500.0) == 0.0);
}

TEST_CASE("medium: the compressed fluorescence lobes reproduce the node pair's kernel", "[medium]") {
  // ρ at node 8's albedo puts every wavelength on that node alone: the material's reradiation
  // is then q a e λi/λo times FluorescenceKernel(8, 8), through compression and the 65² table.
  const MediumNodes& nodes = MediumNodes::instance();
  const double rho = nodes.bihemisphericalAlbedoAt(nodes.gamma(8));
  const Material m = parseMaterial("[body]\nscattering = \"medium\"\nreflectance = " + std::to_string(rho) +
                                       "\n[[fluorophores]]\nabsorption = 0.5\nemission = { shape = \"gaussian\", centreNm = 560, "
                                       "fwhmNm = 40, peak = 1 }\nquantumYield = 0.8\n",
                                   "node.toml", kLibrary);
  const auto kernel = nodes.fluorescence(8, 8);
  const Fluorophore& dye = m.component(0).fluorophores.front();
  double worst = 0.0;
  for (const double ti : {0.0, 25.0, 50.0, 70.0, 80.0})
    for (const double to : {5.0, 35.0, 60.0, 75.0}) {
      const Dirs d = dirsAt(ti, to);
      const double expected = 0.8 * 0.5 * dye.emission(560.0) * 450.0 / 560.0 * (*kernel)(d.cosThetaI, d.cosThetaO);
      worst = std::max(worst, std::abs(m.reradiationDensity(d, 450.0, 560.0) / expected - 1.0));
    }
  std::printf("compressed fluorescence vs the node pair's kernel: worst %.3f %%\n", 100 * worst);
  CHECK(worst < 2e-3);
}

TEST_CASE("medium: a compressed lobe's closed-form kernel equals the sum of its node-pair parts", "[medium]") {
  // kernel() evaluates the node pairs' weights in closed form (four terms per dye); the parts
  // in `fluorophores` are what lobeResponses integrates. At the grid's knots they are equal.
  const Material m = loadMaterial("fluorescent-red");
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> knot(300, 830);
  int checked = 0;
  for (const Lobe& lobe : m.lobes()) {
    if (!lobe.nodeKernel) continue;
    for (int i = 0; i < 400; ++i) {
      double li = knot(rng), lo = knot(rng);
      if (lo < li) std::swap(li, lo);
      double parts = 0.0;
      for (const Fluorophore& f : lobe.fluorophores) parts += f.quantumYield * f.absorption(li) * f.emission(lo);
      parts *= li / lo;
      REQUIRE(lobe.kernel(li, lo) == Approx(parts).epsilon(1e-9).margin(1e-15));
      ++checked;
    }
  }
  CHECK(checked >= 2000);
}

TEST_CASE("rough body: Oren–Nayar retro-reflects, stays reciprocal and conserves energy", "[medium]") {
  const Material rough = parseMaterial("[body]\nroughness = 25\nreflectance = 0.8\n", "rough.toml", kLibrary);
  const Material smooth = parseMaterial("[body]\nreflectance = 0.8\n", "smooth.toml", kLibrary);
  // Back towards the light (Δφ = 0) brighter than to the mirror side (Δφ = 180°) at 60°/60°.
  CHECK(rough.reflectionDensity(dirsAt(60, 60, 0), 550) > 1.15 * rough.reflectionDensity(dirsAt(60, 60, 180), 550));
  CHECK(smooth.reflectionDensity(dirsAt(60, 60, 0), 550) == Approx(smooth.reflectionDensity(dirsAt(60, 60, 180), 550)));
  CHECK(smooth.reflectionDensity(dirsAt(60, 60, 0), 550) == Approx(0.8 / kPi));
  for (const auto& [ti, to, phi] : {std::tuple{10.0, 70.0, 40.0}, std::tuple{55.0, 5.0, 170.0}, std::tuple{80.0, 30.0, 0.0}})
    CHECK(rough.reflectionDensity(dirsAt(ti, to, phi), 550) == Approx(rough.reflectionDensity(dirsAt(to, ti, phi), 550)));
  // The interreflection term goes as ρ²: the shape differs between a dark and a bright body.
  const Material dark = parseMaterial("[body]\nroughness = 25\nreflectance = 0.1\n", "dark.toml", kLibrary);
  const double brightShape = rough.reflectionDensity(dirsAt(70, 70, 180), 550) / rough.reflectionDensity(dirsAt(0, 0), 550);
  const double darkShape = dark.reflectionDensity(dirsAt(70, 70, 180), 550) / dark.reflectionDensity(dirsAt(0, 0), 550);
  CHECK(std::abs(brightShape / darkShape - 1.0) > 0.01);
  // Energy: the directional albedo (quadrature) ≤ 1, and a brute-force hemisphere sum agrees.
  for (const double ti : {0.0, 40.0, 75.0}) {
    const double albedo = rough.directionalAlbedo(std::cos(ti * kPi / 180), 550);
    CHECK(albedo <= 1.0);
    double brute = 0.0;
    constexpr int kT = 200, kP = 200;
    for (int a = 0; a < kT; ++a)
      for (int b = 0; b < kP; ++b) {
        const double t = (a + 0.5) * (kPi / 2) / kT, p = (b + 0.5) * 2 * kPi / kP;
        const Dirs d = Dirs::fromLocal(direction(ti * kPi / 180, 0.0), direction(t, p));
        brute += rough.reflectionDensity(d, 550) * std::cos(t) * std::sin(t) * (kPi / 2 / kT) * (2 * kPi / kP);
      }
    CHECK(albedo == Approx(brute).epsilon(5e-3));
  }
}

TEST_CASE("dispersive coat: the highlight's colour follows n(λ) and changes with the angle", "[medium]") {
  // A black body under a dispersive lacquer: what is reflected is the highlight alone.
  const Material m = parseMaterial("[body]\nreflectance = 0\n[coat]\nroughness = 0.1\nior = { cauchyA = 1.482, cauchyB = 5200 }\n",
                                   "lacquer.toml", kLibrary);
  REQUIRE(m.component(0).coat->ior == Approx(1.482 + 5200 / (550.0 * 550.0)));
  auto n = [](double nm) { return 1.482 + 5200 / (nm * nm); };
  for (const double td : {0.0, 40.0, 70.0, 85.0}) {
    // Mirror geometry at θi = θo = θd: θh = 0.
    const Dirs d = dirsAt(td, td, 180);
    const double exact = fresnelDielectric(d.cosThetaD, n(400)) / fresnelDielectric(d.cosThetaD, n(700));
    CHECK(m.reflectionDensity(d, 400) / m.reflectionDensity(d, 700) == Approx(exact).epsilon(3e-4));
  }
  const double faceOn = m.reflectionDensity(dirsAt(0, 0), 400) / m.reflectionDensity(dirsAt(0, 0), 700);
  const double grazing = m.reflectionDensity(dirsAt(85, 85, 180), 400) / m.reflectionDensity(dirsAt(85, 85, 180), 700);
  CHECK(faceOn > 1.05);
  CHECK(grazing < 1.0 + 0.3 * (faceOn - 1.0));
}

TEST_CASE("medium and coat fields: malformed values are refused with the field named", "[medium]") {
  auto rejection = [](const std::string& text) {
    try {
      (void)parseMaterial(text, "bad.toml", kLibrary);
    } catch (const MaterialError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK_THAT(rejection("[body]\nscattering = \"hapke\"\nreflectance = 0.5\n"),
             Catch::Contains("body.scattering") && Catch::Contains("\"lambertian\" or \"medium\""));
  CHECK_THAT(rejection("[body]\nscattering = \"medium\"\nroughness = 10\nreflectance = 0.5\n"),
             Catch::Contains("body.roughness") && Catch::Contains("lambertian body"));
  CHECK_THAT(rejection("[body]\nroughness = 75\nreflectance = 0.5\n"), Catch::Contains("[0°, 60°]"));
  CHECK_THAT(rejection("[body]\nreflectance = 0.5\n[coat]\nroughness = 0.1\nior = { cauchyA = 1.5, cauchyB = -40 }\n"),
             Catch::Contains("coat.ior.cauchyB = -40"));
  CHECK_THAT(rejection("[body]\nreflectance = 0.5\n[coat]\nroughness = 0.1\nior = { cauchyA = 1.5, cauchyC = 4 }\n"),
             Catch::Contains("cauchyC") && Catch::Contains("unknown key"));
  CHECK_THAT(rejection("[body]\nscattering = \"medium\"\nreflectance = 0.5\n[[fluorophores]]\nabsorption = 0.7\n"
                       "emission = { shape = \"gaussian\", centreNm = 560, fwhmNm = 40, peak = 1 }\nquantumYield = 0.5\n"
                       "[[fluorophores]]\nabsorption = 0.6\nemission = { shape = \"gaussian\", centreNm = 600, fwhmNm = 40, peak = 1 }\n"
                       "quantumYield = 0.5\n"),
             Catch::Contains("shares of the absorbed light"));
}

TEST_CASE("medium: the new physics raises the rank of the shipped paints", "[medium]") {
  // Noise-free truth at the study's basis angles, standard domain: residual energy about the
  // mean after n components. The same paints as Lambertian bodies under a non-dispersive coat
  // (the first slice's model) are exactly body + highlight: rank 2 (1 without a coat). The
  // medium and the dispersive coat add components — strongly on the matte day-glo red, whose
  // body sees every angle; under a coat, where the body sees internal angles ≤ 41.8° and the
  // flat highlight carries 99.8 % of the variance, at the 10⁻⁶ level (docs/materials.md).
  for (const char* name : {"fluorescent-orange", "fluorescent-red", "fluorescent-yellow", "dayglo-red", "pink", "green"}) {
    const Material m = loadMaterial(name);
    MaterialComponent separable = m.component(0);
    separable.scattering = BodyScattering::kLambertian;
    if (separable.coat) separable.coat->dispersionNm2 = 0.0;
    const Material lambertian(separable);
    const std::vector<double> now = residualEnergy(basisAngleTruth(m), 12);
    const std::vector<double> before = residualEnergy(basisAngleTruth(lambertian), 12);
    std::printf("%s: %zu / %zu components for 1 %% / 0.1 %% (Lambertian %zu / %zu); residual at n = 1, 2, 3: %.2e %.2e %.2e "
                "(Lambertian %.2e %.2e %.2e)\n",
                name, componentsFor(now, 0.01), componentsFor(now, 0.001), componentsFor(before, 0.01),
                componentsFor(before, 0.001), now[1], now[2], now[3], before[1], before[2], before[3]);
    const std::size_t separableRank = m.component(0).coat ? 2 : 1;
    INFO(name << ": residual after " << separableRank << ": " << now[separableRank] << ", Lambertian " << before[separableRank]);
    CHECK(before[separableRank] < 1e-20);
    CHECK(now[separableRank] > 1e-7);
    CHECK(now[separableRank + 1] > 1e-9);
    if (!m.component(0).coat) {
      CHECK(componentsFor(now, 0.01) >= 2);
      CHECK(componentsFor(now, 0.001) >= 3);
    }
  }
}
