// test_material.cpp — material files load and are validated; the model conserves energy, keeps
// reflection reciprocal, never reradiates to shorter wavelengths, and its lobes add up.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>

#include "brrdf/core/colour.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"

using namespace brrdf::sim;
using brrdf::SampledSpectrum;

namespace {

constexpr double kPi = std::numbers::pi;
const std::filesystem::path kLibrary = BRRDF_MATERIALS_DIR;

/// The message of the MaterialError that parsing `text` as `source` throws ("" if none).
std::string rejection(const std::string& text, const std::string& source = "materials/bad.toml") {
  try {
    (void)parseMaterial(text, source, kLibrary);
  } catch (const MaterialError& e) {
    return e.what();
  }
  return {};
}

const std::string kGoodBody = R"([body]
reflectance = 0.5
)";

Eigen::Vector3d direction(double thetaRad, double phiRad) {
  return {std::sin(thetaRad) * std::cos(phiRad), std::sin(thetaRad) * std::sin(phiRad),
          std::cos(thetaRad)};
}

/// A shipped material as the first slice modelled it — Lambertian body, non-dispersive coat —
/// where body and fluorescence share one angular factor: the tests of that model's exact
/// properties run on it (tests/sim/test_medium.cpp tests the scattering medium).
Material lambertianOf(const std::string& name) {
  MaterialComponent c = loadMaterial(name, kLibrary).component(0);
  c.scattering = BodyScattering::kLambertian;
  if (c.coat) c.coat->dispersionNm2 = 0.0;
  return Material(c);
}

/// Brute-force ∫ g_k cosθo dωo over a (θo, φo) grid, independent of Material::lobeAlbedos.
double bruteForceLobeAlbedo(const Material& m, std::size_t lobe, double thetaIRad, int nTheta,
                            int nPhi) {
  const Eigen::Vector3d wi = direction(thetaIRad, 0.0);
  double sum = 0.0;
  const double dTheta = (kPi / 2) / nTheta;
  const double dPhi = 2 * kPi / nPhi;
  for (int a = 0; a < nTheta; ++a) {
    const double t = (a + 0.5) * dTheta;
    for (int b = 0; b < nPhi; ++b) {
      const Eigen::Vector3d wo = direction(t, (b + 0.5) * dPhi);
      sum += m.angularFactor(lobe, Dirs::fromLocal(wi, wo)) * std::cos(t) * std::sin(t);
    }
  }
  return sum * dTheta * dPhi;
}

std::vector<std::string> shippedNames() {
  return {"dayglo-red",  "fluorescent-orange", "fluorescent-red", "fluorescent-yellow",
          "glossy-paint", "green",             "pink",            "speckled",
          "spectralon",  "white-cloth",        "white-paper"};
}

}  // namespace

TEST_CASE("every shipped material loads and passes validation", "[sim][material]") {
  const std::vector<std::string> names = listMaterials(kLibrary);
  for (const std::string& expected : shippedNames()) {
    INFO(expected);
    CHECK(std::find(names.begin(), names.end(), expected) != names.end());
  }
  for (const std::string& name : names) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    CHECK(m.name() == name);
    CHECK_FALSE(m.description().empty());
  }
  CHECK(loadMaterial("spectralon", kLibrary).isFluorescent() == false);
  CHECK(loadMaterial("glossy-paint", kLibrary).isFluorescent() == false);
  CHECK(loadMaterial("fluorescent-yellow", kLibrary).isFluorescent());
  CHECK(loadMaterial("white-paper", kLibrary).isFluorescent());
  CHECK(loadMaterial("speckled", kLibrary).isMix());
  // A path works as well as a name; an unknown name lists what there is.
  CHECK(loadMaterial((kLibrary / "pink.toml").string()).name() == "pink");
  try {
    (void)loadMaterial("no-such-paint", kLibrary);
    FAIL("an unknown material loaded");
  } catch (const MaterialError& e) {
    CHECK_THAT(e.what(), Catch::Contains("no-such-paint") && Catch::Contains("spectralon"));
  }
}

TEST_CASE("the third-party example of docs/materials.md loads unchanged", "[sim][material]") {
  const auto doc = kLibrary.parent_path().parent_path() / "docs" / "materials.md";
  std::ifstream in(doc);
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  const std::string s = text.str();
  const auto marker = s.find("third-party example");
  REQUIRE(marker != std::string::npos);
  const auto begin = s.find("```toml\n", marker);
  REQUIRE(begin != std::string::npos);
  const auto end = s.find("```", begin + 8);
  REQUIRE(end != std::string::npos);
  const std::string example = s.substr(begin + 8, end - begin - 8);

  const auto dir = std::filesystem::temp_directory_path() / "brrdf-material-test";
  std::filesystem::create_directories(dir);
  const auto file = dir / "my-paint.toml";
  std::ofstream(file) << example;
  const Material m = loadMaterialFile(file);
  CHECK(m.name() == "lime-safety-paint");
  CHECK(m.isFluorescent());
  REQUIRE(m.component(0).coat.has_value());
  CHECK(m.component(0).coat->roughness == Approx(0.12));
  // The table holds its last row beyond 720 nm and interpolates linearly inside.
  CHECK(m.component(0).reflectance(800.0) == Approx(0.84));
  CHECK(m.component(0).reflectance(525.0) == Approx(0.675));
  // The emission is normalised to unit integral whatever its peak says.
  CHECK(m.component(0).fluorophores[0].emission.integral() == Approx(1.0).epsilon(1e-9));

  // … and renders, with no code of its own: a frame of it on a small rig has signal on the sphere.
  const SimRigConfig rig = SimRigConfig::defaults().withResolution(136, 102);
  const Renderer renderer(rig, loadMaterial(file.string()), 3);
  FrameState state;
  state.betaDeg = 30;
  std::vector<std::uint16_t> frame(136 * 102);
  renderer.render(state, frame);
  const auto brightest = *std::max_element(frame.begin(), frame.end());
  CHECK(brightest > rig.sensor.blackLevelDn + 1000);
  std::filesystem::remove_all(dir);
}

TEST_CASE("malformed and unphysical files are rejected with file, field and reason",
          "[sim][material]") {
  SECTION("negative reflectance in a table") {
    const std::string msg = rejection("[body]\nreflectance = [[400, 0.5], [500, -0.1]]\n");
    CHECK_THAT(msg, Catch::Contains("materials/bad.toml:2") &&
                        Catch::Contains("body.reflectance[1] = [500, -0.1]") &&
                        Catch::Contains("must lie in [0, 1]"));
  }
  SECTION("negative reflectance from shapes") {
    const std::string msg = rejection(
        "[body]\nreflectance = [{ shape = \"constant\", value = 0.3 },"
        " { shape = \"gaussian\", centreNm = 500, fwhmNm = 30, peak = -0.5 }]\n");
    CHECK_THAT(msg, Catch::Contains("bad.toml") && Catch::Contains("body.reflectance(") &&
                        Catch::Contains("must lie in [0, 1]"));
  }
  SECTION("reflectance above 1") {
    CHECK_THAT(rejection("[body]\nreflectance = 1.2\n"),
               Catch::Contains("body.reflectance") && Catch::Contains("must lie in [0, 1]"));
  }
  SECTION("quantum yield above 1") {
    const std::string msg = rejection(kGoodBody + R"(
[[fluorophores]]
absorption = { shape = "gaussian", centreNm = 450, fwhmNm = 40, peak = 0.3 }
emission = { shape = "gaussian", centreNm = 540, fwhmNm = 40, peak = 1 }
quantumYield = 1.3
)");
    CHECK_THAT(msg, Catch::Contains("materials/bad.toml:7") &&
                        Catch::Contains("fluorophores[0].quantumYield = 1.3") &&
                        Catch::Contains("must lie in [0, 1]"));
  }
  SECTION("unknown key, with a suggestion") {
    const std::string msg = rejection(kGoodBody + R"(
[[fluorophores]]
absorption = 0.1
emission = { shape = "gaussian", centreNm = 540, fwhmNm = 40, peak = 1 }
quantumYeild = 0.5
)");
    CHECK_THAT(msg, Catch::Contains("bad.toml:7") &&
                        Catch::Contains("fluorophores[0].quantumYeild") &&
                        Catch::Contains("unknown key") && Catch::Contains("'quantumYield'"));
    CHECK_THAT(rejection("[body]\nreflectance = { shape = \"gaussian\", centerNm = 500, fwhmNm = "
                         "10, peak = 0.5 }\n"),
               Catch::Contains("body.reflectance.centerNm") && Catch::Contains("'centreNm'"));
    CHECK_THAT(rejection(kGoodBody + "colour = \"red\"\n"),
               Catch::Contains("colour") && Catch::Contains("unknown key"));
  }
  SECTION("emission below excitation") {
    const std::string msg = rejection(kGoodBody + R"(
[[fluorophores]]
absorption = { shape = "gaussian", centreNm = 550, fwhmNm = 40, peak = 0.3 }
emission = { shape = "gaussian", centreNm = 450, fwhmNm = 40, peak = 1 }
quantumYield = 0.5
)");
    CHECK_THAT(msg, Catch::Contains("bad.toml:6") && Catch::Contains("fluorophores[0].emission") &&
                        Catch::Contains("emission below excitation"));
  }
  SECTION("energy gain: more reflected and absorbed than arrives") {
    const std::string msg = rejection(R"([body]
reflectance = 0.7
[[fluorophores]]
absorption = { shape = "gaussian", centreNm = 480, fwhmNm = 60, peak = 0.5 }
emission = { shape = "gaussian", centreNm = 560, fwhmNm = 40, peak = 1 }
quantumYield = 0.9
)");
    CHECK_THAT(msg, Catch::Contains("bad.toml") && Catch::Contains("body.reflectance") &&
                        Catch::Contains("energy gain"));
  }
  SECTION("TOML syntax error names the line") {
    const std::string msg = rejection("[body]\nreflectance = 0.5\ncoat roughness 0.1\n");
    CHECK_THAT(msg, Catch::Contains("materials/bad.toml:3:") && Catch::Contains("TOML syntax"));
  }
  SECTION("missing required fields") {
    CHECK_THAT(rejection("name = \"x\"\n"), Catch::Contains("body") && Catch::Contains("missing"));
    CHECK_THAT(rejection(kGoodBody + "[coat]\nior = 1.5\n"),
               Catch::Contains("coat.roughness") && Catch::Contains("missing"));
    CHECK_THAT(rejection(kGoodBody + "[[fluorophores]]\nabsorption = 0.1\nquantumYield = 0.5\n"),
               Catch::Contains("fluorophores[0].emission") && Catch::Contains("missing"));
  }
  SECTION("coat parameters") {
    CHECK_THAT(rejection(kGoodBody + "[coat]\nroughness = 0\nior = 1.5\n"),
               Catch::Contains("bad.toml:4") && Catch::Contains("coat.roughness = 0") &&
                   Catch::Contains("> 0"));
    CHECK_THAT(rejection(kGoodBody + "[coat]\nroughness = 0.1\nior = 0.8\n"),
               Catch::Contains("coat.ior = 0.8") && Catch::Contains("≥ 1"));
  }
  SECTION("absorption and emission ranges, wrong types") {
    CHECK_THAT(rejection(kGoodBody + R"([[fluorophores]]
absorption = [[400, 0.2], [450, 1.4]]
emission = { shape = "gaussian", centreNm = 540, fwhmNm = 40, peak = 1 }
quantumYield = 0.5
)"),
               Catch::Contains("fluorophores[0].absorption[1]") && Catch::Contains("[0, 1]"));
    CHECK_THAT(rejection(kGoodBody + R"([[fluorophores]]
absorption = { shape = "gaussian", centreNm = 450, fwhmNm = 40, peak = 0.3 }
emission = [[500, 1], [540, -2]]
quantumYield = 0.5
)"),
               Catch::Contains("fluorophores[0].emission[1]") && Catch::Contains("≥ 0"));
    CHECK_THAT(rejection("[body]\nreflectance = \"white\"\n"),
               Catch::Contains("body.reflectance") && Catch::Contains("must be a number"));
    CHECK_THAT(rejection("[body]\nreflectance = [[500, 0.5], [400, 0.5]]\n"),
               Catch::Contains("body.reflectance[1]") && Catch::Contains("increase"));
  }
  SECTION("mix parameters and components") {
    CHECK_THAT(rejection(kGoodBody + "[mix]\nsecond = \"spectralon\"\nfraction = 1.5\n"
                                     "grazingFraction = 0.5\nexponent = 2\n"),
               Catch::Contains("mix.fraction = 1.5") && Catch::Contains("[0, 1]"));
    CHECK_THAT(rejection(kGoodBody + "[mix]\nsecond = \"speckled\"\nfraction = 0.1\n"
                                     "grazingFraction = 0.5\nexponent = 2\n"),
               Catch::Contains("mix.second") && Catch::Contains("cannot itself be a mix"));
    CHECK_THAT(rejection(kGoodBody + "[mix]\nsecond = { body = { reflectance = -0.2 } }\n"
                                     "fraction = 0.1\ngrazingFraction = 0.5\nexponent = 2\n"),
               Catch::Contains("mix.second.body.reflectance") && Catch::Contains("[0, 1]"));
  }
}

TEST_CASE("an inline mix equals its expectation blend", "[sim][material]") {
  const Material mix = parseMaterial(R"(
[body]
reflectance = 0.2
[mix]
second = { body = { reflectance = 0.8 } }
fraction = 0.1
grazingFraction = 0.7
exponent = 1.5
)", "inline.toml", kLibrary);
  REQUIRE(mix.isMix());
  for (const double thetaO : {0.0, 0.5, 1.0, 1.4}) {
    const Dirs d = Dirs::fromLocal(direction(0.3, 0.0), direction(thetaO, 2.0));
    const double v = 0.1 + 0.6 * std::pow(1.0 - std::cos(thetaO), 1.5);
    CHECK(mix.reflectionDensity(d, 550.0) == Approx(((1 - v) * 0.2 + v * 0.8) / kPi));
  }
}

TEST_CASE("directional albedo is at most 1 for every material, Spectralon's is 0.99",
          "[sim][material]") {
  for (const std::string& name : listMaterials(kLibrary)) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    for (const double thetaDeg : {0.0, 20.0, 45.0, 70.0, 88.0}) {
      const double ci = std::cos(thetaDeg * kPi / 180.0);
      const SampledSpectrum albedo = m.directionalAlbedoSpectrum(ci);
      double worst = 0.0;
      for (const double a : albedo.values()) worst = std::max(worst, a);
      INFO("theta_i = " << thetaDeg);
      // The pointwise function (exact λ, not the grid's trapezoid) agrees with the spectrum.
      for (const double l : {365.0, 450.0, 540.5, 610.0})
        CHECK(m.directionalAlbedo(ci, l) == Approx(albedo(l)).epsilon(2e-3));
      CHECK(worst <= 1.0);
      CHECK(worst > 0.3);  // and nothing absurdly dark
    }
  }
  const Material spectralon = loadMaterial("spectralon", kLibrary);
  CHECK(spectralon.directionalAlbedo(1.0, 550.0) == Approx(0.99).epsilon(1e-4));
  CHECK(spectralon.directionalAlbedo(0.5, 400.0) == Approx(0.99).epsilon(1e-4));
}

TEST_CASE("the albedo quadrature agrees with a brute-force hemisphere integral", "[sim][material]") {
  for (const std::string name : {"glossy-paint", "pink", "dayglo-red"}) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    for (const double thetaDeg : {10.0, 60.0}) {
      const double t = thetaDeg * kPi / 180.0;
      const std::vector<double> albedo = m.lobeAlbedos(std::cos(t));
      for (std::size_t k = 0; k < m.lobes().size(); ++k) {
        const bool specular = m.lobes()[k].kind == LobeKind::kSpecular;
        // The specular lobe of α = 0.04 is ~2° wide: the brute-force grid (0.1° × 0.2°) resolves it.
        const double brute = specular ? bruteForceLobeAlbedo(m, k, t, 900, 1800)
                                      : bruteForceLobeAlbedo(m, k, t, 200, 64);
        INFO("lobe " << k << " theta_i " << thetaDeg);
        CHECK(albedo[k] == Approx(brute).epsilon(specular ? 0.01 : 1e-3));
      }
    }
  }
}

TEST_CASE("fluorescent energy: photon yield, Stokes factor, energy albedo", "[sim][material]") {
  const Material yellow = lambertianOf("fluorescent-yellow");
  const Fluorophore& dye = yellow.component(0).fluorophores.at(0);
  const Dirs d = Dirs::fromLocal(direction(0.2, 0.0), direction(0.4, 2.5));
  const double lambdaI = 450.0;
  // Photons: Σ over λo of (energy density · λo/λi) = g · q · a(λi) · ∫_{λo ≥ λi} e ≤ g q a.
  double photons = 0.0;
  double energy = 0.0;
  for (double lo = lambdaI; lo <= 830.0; lo += 0.25) {
    const double w = (lo == lambdaI || lo == 830.0) ? 0.125 : 0.25;
    photons += w * yellow.reradiationDensity(d, lambdaI, lo) * lo / lambdaI;
    energy += w * yellow.reradiationDensity(d, lambdaI, lo);
  }
  std::size_t fluorLobe = 0;
  while (yellow.lobes()[fluorLobe].kind != LobeKind::kFluorescence) ++fluorLobe;
  const double g = yellow.angularFactor(fluorLobe, d);
  const double qa = dye.quantumYield * dye.absorption(lambdaI);
  CHECK(photons <= g * qa * (1 + 1e-6));
  CHECK(photons > 0.99 * g * qa);  // the 540 nm emission lies almost entirely above 450 nm
  // Energy is lost to the Stokes shift: every photon leaves redder.
  CHECK(energy < photons * lambdaI / 500.0);
  CHECK(energy > photons * lambdaI / 700.0);
}

TEST_CASE("no reradiation to shorter wavelengths, emission shape independent of excitation",
          "[sim][material]") {
  for (const std::string name : {"fluorescent-yellow", "white-paper", "pink", "speckled"}) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    const Dirs d = Dirs::fromLocal(direction(0.5, 0.0), direction(0.3, 1.0));
    for (double li = 300.0; li <= 830.0; li += 7.0)
      for (double lo = 300.0; lo < li; lo += 5.0) REQUIRE(m.reradiationDensity(d, li, lo) == 0.0);
  }
  // Stokes: f · λo/λi / a(λi) — the photon emission per absorbed photon — does not depend on λi
  // where the fluorescence has one angular shape (in a scattering medium the inner filter makes
  // it depend on λi, tests/sim/test_medium.cpp).
  const Material yellow = lambertianOf("fluorescent-yellow");
  const Fluorophore& dye = yellow.component(0).fluorophores.at(0);
  const Dirs d = Dirs::fromLocal(direction(0.1, 0.0), direction(0.6, 3.0));
  for (const double lo : {560.0, 600.0}) {
    const double ref = yellow.reradiationDensity(d, 450.0, lo) * lo / 450.0 / dye.absorption(450.0);
    for (const double li : {400.0, 480.0, 520.0}) {
      const double photon = yellow.reradiationDensity(d, li, lo) * lo / li / dye.absorption(li);
      CHECK(photon == Approx(ref).epsilon(1e-9));
    }
    // In energy the same photons carry λi/λo: shorter excitation gives less energy per photon.
    CHECK(yellow.reradiationDensity(d, 400.0, lo) / dye.absorption(400.0) <
          yellow.reradiationDensity(d, 520.0, lo) / dye.absorption(520.0));
  }
}

TEST_CASE("reflection is reciprocal, fluorescence and the speckle mix are not", "[sim][material]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> theta(0.0, 1.5), phi(0.0, 2 * kPi);
  for (const std::string& name : listMaterials(kLibrary)) {
    const Material m = loadMaterial(name, kLibrary);
    if (m.isMix()) continue;
    INFO(name);
    for (int i = 0; i < 200; ++i) {
      const Dirs d = Dirs::fromLocal(direction(theta(rng), phi(rng)), direction(theta(rng), phi(rng)));
      for (const double l : {420.0, 550.0, 680.0})
        REQUIRE(m.reflectionDensity(d, l) ==
                Approx(m.reflectionDensity(d.swapped(), l)).epsilon(1e-12));
    }
  }
  // Bispectral reciprocity would need f(ωi→ωo, λi→λo) = f(ωo→ωi, λo→λi); the reverse process
  // (emission at a shorter wavelength than absorbed) does not exist.
  const Material yellow = loadMaterial("fluorescent-yellow", kLibrary);
  const Dirs d = Dirs::fromLocal(direction(0.3, 0.0), direction(0.7, 2.0));
  CHECK(yellow.reradiationDensity(d, 450.0, 540.0) > 1e-3);
  CHECK(yellow.reradiationDensity(d.swapped(), 540.0, 450.0) == 0.0);
  // The speckles' visibility follows the view alone, so a mix breaks it even on the diagonal.
  const Material speckled = loadMaterial("speckled", kLibrary);
  const Dirs grazing = Dirs::fromLocal(direction(0.1, 0.0), direction(1.3, 3.0));
  // At 480 nm the red speckles are dark and the yellow ground is not.
  CHECK(std::abs(speckled.reflectionDensity(grazing, 480.0) -
                 speckled.reflectionDensity(grazing.swapped(), 480.0)) >
        0.1 * speckled.reflectionDensity(grazing, 480.0));
}

TEST_CASE("the lobe decomposition reproduces the direct evaluation", "[sim][material]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> theta(0.0, 1.55), phi(0.0, 2 * kPi), nm(300.0, 830.0);
  for (const std::string& name : listMaterials(kLibrary)) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    for (int i = 0; i < 100; ++i) {
      const Dirs d = Dirs::fromLocal(direction(theta(rng), phi(rng)), direction(theta(rng), phi(rng)));
      const double li = nm(rng);
      const double lo = nm(rng);
      double diag = 0.0;
      double off = 0.0;
      for (std::size_t k = 0; k < m.lobes().size(); ++k) {
        diag += m.angularFactor(k, d) * m.lobes()[k].diagonalAt(li);
        off += m.angularFactor(k, d) * m.lobes()[k].kernel(li, lo);
      }
      REQUIRE(diag == Approx(m.reflectionDensity(d, li)).epsilon(1e-12));
      REQUIRE(off == Approx(m.reradiationDensity(d, li, lo)).epsilon(1e-12).margin(1e-300));
    }
  }
}

TEST_CASE("lobe responses equal a brute-force double integral of the densities", "[sim][material]") {
  const Material m = loadMaterial("fluorescent-red", kLibrary);
  // Illumination: a 30 nm wide band at 520 nm; detection: a 30 nm band at 610 nm on a floor.
  auto illum = [](double l) { return std::exp(-0.5 * std::pow((l - 520.0) / 13.0, 2)); };
  auto detect = [](double l) { return 0.02 + std::exp(-0.5 * std::pow((l - 610.0) / 13.0, 2)); };
  std::vector<double> nm, iv, dv;
  for (double l = 300.0; l <= 830.0; l += 1.0) {
    nm.push_back(l);
    iv.push_back(illum(l));
    dv.push_back(detect(l));
  }
  const SampledSpectrum illumination(nm, iv);
  const SampledSpectrum detection(nm, dv);
  const std::vector<double> c = m.lobeResponses(illumination, detection);
  const Dirs d = Dirs::fromLocal(direction(0.4, 0.0), direction(0.5, 2.2));
  double viaLobes = 0.0;
  for (std::size_t k = 0; k < c.size(); ++k) viaLobes += m.angularFactor(k, d) * c[k];
  // Direct: ∫ I f_R D dλ + ∫∫ I f_F D dλi dλo, midpoint rule at 0.5 nm.
  double direct = 0.0;
  const double h = 0.5;
  for (double li = 300.0 + h / 2; li < 830.0; li += h) {
    direct += h * illum(li) * m.reflectionDensity(d, li) * detect(li);
    double inner = 0.0;
    for (double lo = li + h / 2; lo < 830.0; lo += h) inner += h * m.reradiationDensity(d, li, lo) * detect(lo);
    direct += h * illum(li) * inner;
  }
  CHECK(viaLobes == Approx(direct).epsilon(0.01));
  // Crosstalk falls out of the integrals: a non-fluorescent material still responds through the
  // detection floor, in proportion to it.
  const Material glossy = lambertianOf("glossy-paint");
  const std::vector<double> cg = glossy.lobeResponses(illumination, detection);
  double expected = 0.0;
  for (double l = 300.0; l <= 830.0; l += 1.0)
    expected += (l == 300.0 || l == 830.0 ? 0.5 : 1.0) * illum(l) * glossy.component(0).reflectance(l) *
                detect(l);
  CHECK(cg[0] == Approx(expected).epsilon(1e-9));
}

TEST_CASE("a fluorescent paint is brighter than white in its emission band under daylight",
          "[sim][material]") {
  const Material yellow = loadMaterial("fluorescent-yellow", kLibrary);
  const SampledSpectrum& d65 = brrdf::cieD65();
  const MaterialComponent& c = yellow.component(0);
  // Bispectral radiance factor of the body at 540 nm: ρ + ∫ D65(λi) K(λi, 540) dλi / D65(540).
  double reradiated = 0.0;
  for (double li = 300.0; li <= 540.0; li += 1.0) {
    double k = 0.0;
    for (const Fluorophore& f : c.fluorophores)
      k += f.quantumYield * f.absorption(li) * f.emission(540.0) * li / 540.0;
    reradiated += d65(li) * k;
  }
  const double factor = c.reflectance(540.0) + reradiated / d65(540.0);
  CHECK(factor > 1.2);
  CHECK(c.reflectance(540.0) < 1.0);
}

TEST_CASE("the speckle texture is fixed to the sphere and covers the visible fraction",
          "[sim][material]") {
  const Material speckled = loadMaterial("speckled", kLibrary);
  REQUIRE(speckled.mix().has_value());
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (const double cosO : {1.0, 0.5, 0.1}) {
    int shown = 0;
    const int count = 40000;
    for (int i = 0; i < count; ++i) {
      const Eigen::Vector3d p = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      shown += speckled.showsSpeckles(p, cosO) ? 1 : 0;
      REQUIRE(speckled.showsSpeckles(p, cosO) == speckled.showsSpeckles(p, cosO));
    }
    CHECK(static_cast<double>(shown) / count ==
          Approx(speckled.mix()->visibleFraction(cosO)).margin(0.03));
  }
  // A point that shows speckles at normal view still shows them at grazing view.
  const Eigen::Vector3d p(0.6, 0.0, 0.8);
  if (speckled.showsSpeckles(p, 1.0)) CHECK(speckled.showsSpeckles(p, 0.1));
  CHECK_FALSE(loadMaterial("spectralon", kLibrary).showsSpeckles(p, 0.1));
}

TEST_CASE("material files: a mix naming itself, overflowing shapes and deep nesting are MaterialErrors",
          "[sim][material][bad-input]") {
  // A mix whose component names the file itself loaded it again and again (a stack overflow):
  // a named component is refused as a mix before anything it names is loaded.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("brrdf-material-loop-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const auto& [name, first] : {std::pair{"loop", "loop"}, std::pair{"ping", "pong"}, std::pair{"pong", "ping"}}) {
    std::ofstream(dir / (std::string(name) + ".toml"))
        << "[mix]\nfirst = \"" << first << "\"\nsecond = \"spectralon\"\nfraction = 0.1\ngrazingFraction = 0.5\nexponent = 2\n";
  }
  for (const char* name : {"loop.toml", "ping.toml"}) {
    try {
      (void)loadMaterialFile(dir / name);
      FAIL("loaded a mix of itself");
    } catch (const MaterialError& e) {
      CHECK_THAT(e.what(), Catch::Contains("mix.first") && Catch::Contains("cannot itself be a mix"));
    }
  }
  std::filesystem::remove_all(dir);

  // A component name is a file stem: no path out of the library; a name too long for the file
  // system threw std::filesystem::filesystem_error from exists().
  const auto mixOf = [](const std::string& second) {
    return kGoodBody + "[mix]\nsecond = \"" + second + "\"\nfraction = 0.1\ngrazingFraction = 0.5\nexponent = 2\n";
  };
  CHECK_THAT(rejection(mixOf("../materials/spectralon")), Catch::Contains("mix.second") && Catch::Contains("file stem"));
  CHECK_THAT(rejection(mixOf(std::string(5000, 'x'))), Catch::Contains("mix.second") && Catch::Contains("no material of that name"));
  CHECK_THROWS_AS(loadMaterial(std::string(5000, 'x'), kLibrary), MaterialError);

  // Shapes whose numbers overflow threw InvalidInput from the spectrum, not a MaterialError.
  CHECK_THAT(rejection("[body]\nreflectance = [{ shape = \"constant\", value = 1e308 }, { shape = \"constant\", value = 1e308 }]\n"),
             Catch::Contains("body.reflectance") && Catch::Contains("not finite"));
  CHECK_THAT(rejection("[body]\nreflectance = { shape = \"gaussian\", centreNm = 500, fwhmNm = 1e-200, peak = 0.5 }\n"),
             Catch::Contains("body.reflectance") && Catch::Contains("not finite"));
  CHECK_THAT(rejection("[body]\nreflectance = nan\n"), Catch::Contains("materials/bad.toml:2") && Catch::Contains("must be finite"));
  std::string deep;
  for (int i = 0; i < 200000; ++i) deep += "a.";
  CHECK_THAT(rejection(deep + "a = 1\n"), Catch::Contains("TOML syntax") && Catch::Contains("nested more than 128 levels deep"));
  CHECK_THAT(rejection("x = [" + std::string(100000, '[')), Catch::Contains("TOML syntax"));
}
