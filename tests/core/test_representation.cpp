// test_representation.cpp — the table's smaller models and the scene-driven choice.
#include <cmath>
#include <numbers>

#include <catch2/catch.hpp>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/representation.hpp"

using namespace brrdf;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kResolution = 12;

/// A table of a material with an angular factor: diagonal ρ(λ)/π · a(bin), fluorescence
/// φ(λi, λo) · b(bin) — two angular shapes, so the table has rank 2.
template <class R, class F>
TableData materialTable(const PairSet& pairs, R&& rho, F&& phi, bool secondShape = true) {
  const AngularBinning binning(kResolution);
  TableData t;
  t.resolution = kResolution;
  t.hasData.assign(binning.binCount(), 1);
  t.means.assign(pairs.size(), std::vector<float>(binning.binCount()));
  for (std::size_t b = 0; b < binning.binCount(); ++b) {
    const std::array<int, 3> c = binning.binCoords(b);
    const double a = 1.0 + 0.02 * c[0] - 0.01 * c[1];                        // the body's
    const double g = secondShape ? 1.0 + 0.05 * std::cos(0.4 * c[2]) : a;   // the fluorescence's
    for (std::size_t p = 0; p < pairs.size(); ++p)
      t.means[p][b] = static_cast<float>(pairs[p].isDiagonal() ? rho(pairs[p].emissionNm) / kPi * a
                                                               : phi(pairs[p].excitationNm, pairs[p].emissionNm) * g);
  }
  return t;
}

double yellowReflectance(double nm) { return nm < 480 ? 0.08 : nm < 520 ? 0.3 : 0.85; }
double noFluorescence(double, double) { return 0.0; }
double yellowFluorescence(double exNm, double emNm) {
  // Absorbs 380–460 nm strongly (most at 380), emits around 530 nm.
  return exNm <= 460 ? 0.03 * (480.0 - exNm) / 100.0 * std::exp(-0.5 * std::pow((emNm - 530.0) / 20.0, 2)) : 0.0;
}

RenderScene sceneOf(const char* name, SampledSpectrum light) {
  RenderScene s;
  s.name = name;
  s.illuminants = {std::move(light)};
  s.lights = {rigLight(30.0)};
  s.sizePx = 48;
  return s;
}

}  // namespace

TEST_CASE("representation: a non-fluorescent material renders the same bispectrally and spectrally, under every light", "[render][representation]") {
  const PairSet pairs;
  const TableData t = materialTable(pairs, yellowReflectance, noFluorescence);
  const std::vector<Representation> spectral{spectralRepresentation(pairs, t, cieD65())};
  for (const RenderScene& scene : {sceneOf("D65", cieD65()), sceneOf("A", cieIlluminantA()), sceneOf("F11", cieIlluminantF11()),
                                   sceneOf("450 nm LED", ledIlluminant(450, 20))}) {
    INFO(scene.name);
    const RepresentationChoice c = chooseRepresentation(pairs, t, spectral, scene);
    CHECK(c.scores[0].maxDeltaE < 1e-3);
    CHECK(c.chosen == 0);
  }
  CHECK(spectral[0].bytes == 17 * AngularBinning(kResolution).binCount() * 4);
}

TEST_CASE("representation: under UV-A a fluorescent material needs the bispectral table, and the reported ΔE is recomputed from the images", "[render][representation]") {
  const PairSet pairs;
  const TableData t = materialTable(pairs, yellowReflectance, yellowFluorescence);
  std::vector<Representation> candidates{rgbRepresentation(pairs, t, cieD65()), rgbXrgbRepresentation(pairs, t, cieD65()),
                                         spectralRepresentation(pairs, t, cieD65()), pcaRepresentation(pairs, t, 2)};
  std::vector<SphereImage> images;
  const RepresentationChoice uv = chooseRepresentation(pairs, t, candidates, sceneOf("UV-A", uvaBlackLight()), {}, &images);
  for (const RepresentationScore& s : uv.scores) INFO(s.name << ": mean ΔE " << s.meanDeltaE << ", p99 " << s.p99DeltaE);
  // The spectral and RGB models fold the fluorescence in under D65: under UV-A they are black
  // where the glow is.
  CHECK(uv.scores[0].meanDeltaE > 10.0);
  CHECK(uv.scores[2].meanDeltaE > 10.0);
  // RGB×RGB keeps a reradiation matrix, but averages the excitation over 380–480 nm under D65's
  // weights while UV-A lights only the 380 nm band: the glow's strength is wrong.
  CHECK(uv.scores[1].meanDeltaE > 3.0);
  // The table has rank 2 (two angular shapes), mean included: PCA n = 2 is exact, and small.
  CHECK(uv.scores[3].maxDeltaE < 0.05);
  CHECK(uv.chosenName == "PCA n=2");
  CHECK(candidates[3].residualEnergy < 1e-10);
  // Every reported score recomputed from the renderings, pixel by pixel.
  REQUIRE(images.size() == 5);
  const Eigen::Vector3d white = linearSrgbToXyz(Eigen::Vector3d::Ones());
  const double exposure = displayExposure(images[0]);
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    double sum = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < images[0].xyz.size(); ++i) {
      const Eigen::Vector3d a = images[0].xyz[i].cast<double>() * exposure, b = images[1 + k].xyz[i].cast<double>() * exposure;
      if (!images[0].onSphere[i] || !(a.y() > 0 || b.y() > 0)) continue;
      sum += ciede2000(xyzToLab(a.cwiseMax(0.0), white), xyzToLab(b.cwiseMax(0.0), white));
      ++n;
    }
    REQUIRE(n > 500);
    CHECK(sum / static_cast<double>(n) == Approx(uv.scores[k].meanDeltaE).epsilon(1e-9));
  }
  // Without PCA, nothing smaller is within tolerance: the bispectral table.
  candidates.pop_back();
  CHECK(chooseRepresentation(pairs, t, candidates, sceneOf("UV-A", uvaBlackLight())).chosen == candidates.size());
}

TEST_CASE("representation: folding is exact under the illuminant it was folded under, not under another", "[render][representation]") {
  const PairSet pairs;
  const TableData t = materialTable(pairs, yellowReflectance, yellowFluorescence);
  const std::vector<Representation> spectral{spectralRepresentation(pairs, t, cieD65())};
  const RepresentationChoice d65 = chooseRepresentation(pairs, t, spectral, sceneOf("D65", cieD65()));
  CHECK(d65.scores[0].maxDeltaE < 1e-3);
  const RepresentationChoice a = chooseRepresentation(pairs, t, spectral, sceneOf("A", cieIlluminantA()));
  CHECK(a.scores[0].meanDeltaE > 10 * d65.scores[0].meanDeltaE);
  // RGB×RGB under its own illuminant: exact for light that keeps D65's shape within each channel.
  const std::vector<Representation> rgb9{rgbXrgbRepresentation(pairs, materialTable(pairs, [](double) { return 0.5; }, noFluorescence), cieD65())};
  CHECK(chooseRepresentation(pairs, materialTable(pairs, [](double) { return 0.5; }, noFluorescence), rgb9, sceneOf("D65", cieD65()))
            .scores[0]
            .maxDeltaE < 1e-3);
}

TEST_CASE("representation: PCA and separable models converge to the table, and their sizes are stated", "[render][representation]") {
  const PairSet pairs;
  const TableData t = materialTable(pairs, yellowReflectance, yellowFluorescence);
  const std::size_t bins = AngularBinning(kResolution).binCount(), p = pairs.size();
  const Representation pca1 = pcaRepresentation(pairs, t, 1), pca2 = pcaRepresentation(pairs, t, 2);
  CHECK(pca1.residualEnergy > pca2.residualEnergy);
  CHECK(pca2.bytes == (p * 3 + 2 * bins) * 4);
  const Representation sep1 = separableRepresentation(pairs, t, 1), sep2 = separableRepresentation(pairs, t, 2);
  CHECK(sep2.residualEnergy < 1e-10);  // two separable terms: exactly the construction
  CHECK(sep1.residualEnergy > 1e-6);
  CHECK(sep2.bytes == 2 * (p + bins) * 4);
  // A one-shape material (the fluorescence with the body's angular factor) is one separable term.
  CHECK(separableRepresentation(pairs, materialTable(pairs, yellowReflectance, yellowFluorescence, false), 1).residualEnergy < 1e-10);
  CHECK_THROWS_WITH(pcaRepresentation(pairs, t, 0), Catch::Contains("1 ≤ n"));
  CHECK_THROWS_WITH(spectralRepresentation(pairs, t, ledIlluminant(600, 10)), Catch::Contains("no power at"));
}
