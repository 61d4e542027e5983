// test_material_generator.cpp — seeded random materials: every kind loads and validates, keeps the
// photon budget and a positive Stokes shift by an independent computation, conserves energy by a
// Monte Carlo estimate of its hemispherical albedo, has its kind's character, and is reproducible.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <set>

#include <catch2/catch.hpp>

#include "brrdf/sim/material.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/material_generator.hpp"

using namespace brrdf::sim;
namespace fs = std::filesystem;

namespace {

const fs::path kLibrary = BRRDF_MATERIALS_DIR;

double argmax(const brrdf::SampledSpectrum& s) {
  double best = -1, at = 0;
  for (double nm = 300; nm <= 830; nm += 1)
    if (s(nm) > best) best = s(nm), at = nm;
  return at;
}

/// The directional-hemispherical albedo in energy at θi for light at λi: reflected plus re-emitted
/// (each photon at λo carries λi/λo of the energy), a Monte Carlo estimate over cosine-weighted ωo.
std::pair<double, double> albedo(const Material& m, double thetaIDeg, double lambdaINm, int samples, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double ti = thetaIDeg * std::numbers::pi / 180;
  const Eigen::Vector3d wi(std::sin(ti), 0.0, std::cos(ti));
  double sum = 0, sumSq = 0;
  for (int k = 0; k < samples; ++k) {
    const double r = std::sqrt(u(rng)), phi = 2 * std::numbers::pi * u(rng);
    const Eigen::Vector3d wo(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0, 1 - r * r)));
    const Dirs d = Dirs::fromLocal(wi, wo);
    double f = m.reflectionDensity(d, lambdaINm);
    for (double lo = lambdaINm; lo <= 830; lo += 2) f += 2 * m.reradiationDensity(d, lambdaINm, lo) * lambdaINm / lo;
    const double x = f * std::numbers::pi;  // cosine-weighted: ∫ f cosθo dω = π E[f]
    sum += x, sumSq += x * x;
  }
  const double mean = sum / samples;
  return {mean, std::sqrt(std::max(0.0, sumSq / samples - mean * mean) / samples)};
}

}  // namespace

TEST_CASE("material generator: every kind loads, keeps the photon budget and a positive Stokes shift", "[material][generator]") {
  for (const GeneratedKind kind : {GeneratedKind::kPaint, GeneratedKind::kPaint2, GeneratedKind::kPaper, GeneratedKind::kCloth,
                                   GeneratedKind::kPlain, GeneratedKind::kMix}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {  // 24 materials: each validation integrates hemispheres
      const GeneratedMaterial g = generateMaterial(kind, seed);
      INFO(g.name << " (" << g.attempts << " draws)");
      CHECK(g.name == "gen-" + kindName(kind) + "-" + std::to_string(seed));
      const Material m = parseMaterial(g.toml, g.name + ".toml", kLibrary);
      CHECK(m.name() == g.name);
      for (int c = 0; c < (m.isMix() ? 2 : 1); ++c) {
        const MaterialComponent& comp = m.component(c);
        for (double nm = 300; nm <= 830; nm += 1) {
          double budget = comp.reflectance(nm);
          for (const Fluorophore& f : comp.fluorophores) budget += f.absorption(nm);
          REQUIRE(budget <= 1.0 + 1e-9);
          REQUIRE(comp.reflectance(nm) >= 0.0);
        }
        for (const Fluorophore& f : comp.fluorophores) CHECK(argmax(f.emission) > argmax(f.absorption));
      }
      // The kind's character.
      switch (kind) {
        case GeneratedKind::kPaint: CHECK(m.component(0).fluorophores.size() == 1); break;
        case GeneratedKind::kPaint2: CHECK(m.component(0).fluorophores.size() == 2); break;
        case GeneratedKind::kPaper:
        case GeneratedKind::kCloth:
          REQUIRE(m.component(0).fluorophores.size() == 1);
          CHECK(argmax(m.component(0).fluorophores[0].absorption) < 380);  // a brightener: UV in,
          CHECK(argmax(m.component(0).fluorophores[0].emission) >= 420);   // blue out
          CHECK(argmax(m.component(0).fluorophores[0].emission) <= 455);
          break;
        case GeneratedKind::kPlain:
          CHECK_FALSE(m.isFluorescent());
          CHECK(m.component(0).coat.has_value());
          break;
        case GeneratedKind::kMix:
          CHECK(m.isMix());
          CHECK(m.mix()->grazingFraction > m.mix()->fraction);
          break;
      }
    }
  }
}

TEST_CASE("material generator: a Monte Carlo albedo of every kind stays at or below 1", "[material][generator]") {
  std::mt19937_64 rng(7);
  for (const GeneratedKind kind : {GeneratedKind::kPaint, GeneratedKind::kPaint2, GeneratedKind::kPaper, GeneratedKind::kCloth,
                                   GeneratedKind::kPlain, GeneratedKind::kMix}) {
    const GeneratedMaterial g = generateMaterial(kind, 3);
    const Material m = parseMaterial(g.toml, g.name + ".toml", kLibrary);
    for (const double thetaI : {0.0, 60.0})
      for (const double lambdaI : {370.0, 460.0, 560.0}) {
        const auto [mean, sigma] = albedo(m, thetaI, lambdaI, 3000, rng);
        INFO(g.name << " at θi = " << thetaI << "°, λi = " << lambdaI << " nm: albedo " << mean << " ± " << sigma);
        CHECK(mean <= 1.0 + 4 * sigma);
        CHECK(mean > 0.0);
      }
  }
}

TEST_CASE("material generator: the same seed gives the same file, and a library is written and reloads", "[material][generator]") {
  CHECK(generateMaterial(GeneratedKind::kPaint2, 42).toml == generateMaterial(GeneratedKind::kPaint2, 42).toml);
  CHECK(generateMaterial(GeneratedKind::kPaint2, 42).toml != generateMaterial(GeneratedKind::kPaint2, 43).toml);
  const fs::path dir = fs::temp_directory_path() / ("brrdf-generated-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::vector<GeneratedMaterial> library = generateMaterials(6, 100, {}, dir);
  REQUIRE(library.size() == 6);
  std::set<std::string> names;
  for (const GeneratedMaterial& g : library) {
    names.insert(g.name);
    const Material m = loadMaterialFile(dir / (g.name + ".toml"));
    CHECK(m.name() == g.name);
  }
  CHECK(names.size() == 6);  // one of every kind
  CHECK(listMaterials(dir).size() == 6);
  CHECK_THROWS_WITH(kindByName("lacquer"), Catch::Contains("paint, paint2, paper, cloth, plain, mix"));
  fs::remove_all(dir);
}
