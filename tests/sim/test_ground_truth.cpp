// test_ground_truth.cpp — band-integrated truth: Spectralon's diagonal is 0.99/π everywhere,
// non-fluorescent materials show only crosstalk off the diagonal, fluorescence shows up where
// its dyes absorb and emit, and the table API agrees with the pointwise one.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "brrdf/core/band.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"

using namespace brrdf::sim;
using brrdf::AngularBinning;
using brrdf::BinState;
using brrdf::PairSet;

namespace {

constexpr double kPi = std::numbers::pi;
const std::filesystem::path kLibrary = BRRDF_MATERIALS_DIR;

Eigen::Vector3d direction(double thetaRad, double phiRad) {
  return {std::sin(thetaRad) * std::cos(phiRad), std::sin(thetaRad) * std::sin(phiRad),
          std::cos(thetaRad)};
}

BandModel modelWith(double leakage, double fwhmNm = 15.0, double ledFwhmNm = 12.0) {
  BandModel m;
  m.illuminationFilter.leakage = leakage;
  m.illuminationFilter.fwhmNm = fwhmNm;
  m.detectionFilter.leakage = leakage;
  m.detectionFilter.fwhmNm = fwhmNm;
  m.ledFwhmNm = ledFwhmNm;
  return m;
}

/// Largest |off-diagonal| relative to the mean diagonal over pairs at least `minShiftNm` apart.
double maxOffDiagonal(const Eigen::VectorXd& s, const PairSet& pairs, double minShiftNm) {
  double diag = 0.0;
  for (const std::size_t p : pairs.diagonalIndices()) diag += s(static_cast<Eigen::Index>(p));
  diag /= static_cast<double>(pairs.diagonalIndices().size());
  double worst = 0.0;
  for (const std::size_t p : pairs.offDiagonalIndices())
    if (pairs[p].emissionNm - pairs[p].excitationNm >= minShiftNm)
      worst = std::max(worst, std::abs(s(static_cast<Eigen::Index>(p))) / diag);
  return worst;
}

}  // namespace

TEST_CASE("Spectralon truth: the diagonal is 0.99/pi at every bin", "[sim][truth]") {
  const Material spectralon = loadMaterial("spectralon", kLibrary);
  const PairSet pairs;
  const AngularBinning binning(32);
  // Realistic bands: leakage floor, a sloped source and QE — the diagonal must not care.
  BandModel model = modelWith(2e-3);
  model.source = brrdf::SampledSpectrum({300.0, 830.0}, {0.3, 1.0});
  model.cameraQe = brrdf::SampledSpectrum({300.0, 550.0, 830.0}, {0.2, 0.6, 0.1});
  const brrdf::BinnedTable table = truthTable(spectralon, pairs, binning, makeBandSet(pairs, model));
  std::size_t measured = 0;
  for (std::size_t bin = 0; bin < binning.binCount(); ++bin) {
    const Dirs d = Dirs::fromHalfDiff(binning.binCentre(bin));
    if (!d.aboveSurface()) {
      REQUIRE(table.state(0, bin) == BinState::kEmpty);
      continue;
    }
    ++measured;
    for (const std::size_t p : pairs.diagonalIndices()) {
      REQUIRE(table.state(p, bin) == BinState::kMeasured);
      REQUIRE(table.stats(p, bin).mean == Approx(0.99 / kPi).epsilon(1e-6));
    }
  }
  CHECK(measured > binning.binCount() / 2);
  CHECK(measured < binning.binCount());  // grazing θh/θd combinations fall below the horizon
}

TEST_CASE("non-fluorescent truth: off-diagonal is crosstalk only, growing with leakage",
          "[sim][truth]") {
  const PairSet pairs;
  const Dirs d = Dirs::fromLocal(direction(0.3, 0.0), direction(0.5, 2.0));
  for (const std::string name : {"spectralon", "glossy-paint"}) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    // No leakage: bands ≥ 100 nm apart share nothing, so neither do their entries.
    const Eigen::VectorXd clean = truthSample(m, d, pairs, makeBandSet(pairs, modelWith(0.0)));
    CHECK(maxOffDiagonal(clean, pairs, 100.0) < 1e-20);
    // Narrow bands without leakage: nothing anywhere off the diagonal.
    const Eigen::VectorXd narrow =
        truthSample(m, d, pairs, makeBandSet(pairs, modelWith(0.0, 2.0, 2.0)));
    CHECK(maxOffDiagonal(narrow, pairs, 20.0) < 1e-15);
    // The floor's crosstalk grows in proportion to the leakage.
    const Eigen::VectorXd low = truthSample(m, d, pairs, makeBandSet(pairs, modelWith(1e-3)));
    const Eigen::VectorXd high = truthSample(m, d, pairs, makeBandSet(pairs, modelWith(1e-2)));
    const double lowFar = maxOffDiagonal(low, pairs, 100.0);
    const double highFar = maxOffDiagonal(high, pairs, 100.0);
    CHECK(lowFar > 1e-5);
    CHECK(highFar > 5.0 * lowFar);
    CHECK(highFar < 0.2);
    // The diagonal itself is unaffected by leakage for Spectralon (exactly ρ/π).
    if (name == std::string("spectralon"))
      for (const std::size_t p : pairs.diagonalIndices())
        CHECK(high(static_cast<Eigen::Index>(p)) == Approx(0.99 / kPi).epsilon(1e-9));
  }
}

TEST_CASE("Spectralon's neighbour crosstalk is core's band overlap", "[sim][truth]") {
  const Material spectralon = loadMaterial("spectralon", kLibrary);
  const PairSet pairs;
  const BandModel model = modelWith(1e-3);
  const Eigen::VectorXd s = truthSample(spectralon, Dirs{}, pairs, makeBandSet(pairs, model));
  brrdf::FilterBand a = model.illuminationFilter;
  brrdf::FilterBand b = model.detectionFilter;
  a.centreNm = 500.0;
  b.centreNm = 520.0;
  const auto p = *pairs.indexOf(500.0, 520.0);
  CHECK(s(static_cast<Eigen::Index>(p)) / (0.99 / kPi) == Approx(brrdf::bandOverlap(a, b)).epsilon(0.01));
  CHECK(brrdf::bandOverlap(a, b) > 0.05);  // a real effect, not rounding
}

TEST_CASE("fluorescent truth: reradiation where the dye absorbs and emits", "[sim][truth]") {
  const PairSet pairs;
  const BandSet bands = makeBandSet(pairs);
  const Dirs d = Dirs::fromLocal(direction(0.3, 0.0), direction(0.5, 2.0));
  const Eigen::VectorXd yellow = truthSample(loadMaterial("fluorescent-yellow", kLibrary), d, pairs, bands);
  const Eigen::VectorXd glossy = truthSample(loadMaterial("glossy-paint", kLibrary), d, pairs, bands);
  const auto at = [&](const Eigen::VectorXd& s, double li, double lo) {
    return s(static_cast<Eigen::Index>(*pairs.indexOf(li, lo)));
  };
  // Blue in, yellow-green out: far above any crosstalk, and above the diagonal there.
  CHECK(at(yellow, 460.0, 540.0) > 100.0 * at(glossy, 460.0, 540.0));
  CHECK(at(yellow, 460.0, 540.0) > 0.05);
  // Red in, nothing out: the dye does not absorb at 640 nm. (Leakage-free bands, so the bright
  // body's crosstalk does not hide the answer.)
  const BandSet clean = makeBandSet(pairs, modelWith(0.0));
  const Eigen::VectorXd yellowClean =
      truthSample(loadMaterial("fluorescent-yellow", kLibrary), d, pairs, clean);
  CHECK(at(yellowClean, 640.0, 700.0) < 1e-3 * at(yellowClean, 460.0, 540.0));
  // Paper's brightener only shows under the UV LED.
  const Eigen::VectorXd paper = truthSample(loadMaterial("white-paper", kLibrary), d, pairs, clean);
  CHECK(at(paper, 380.0, 440.0) > 0.01);
  CHECK(at(paper, 500.0, 560.0) < 1e-3 * at(paper, 380.0, 440.0));
}

TEST_CASE("the diagonal of a coated paint follows the Fresnel-weighted body", "[sim][truth]") {
  // The Lambertian body of the first slice (the shipped glossy paint is a scattering medium
  // now, whose diagonal tests/sim/test_medium.cpp checks against the exact solution).
  MaterialComponent lambertian = loadMaterial("glossy-paint", kLibrary).component(0);
  lambertian.scattering = BodyScattering::kLambertian;
  lambertian.coat->dispersionNm2 = 0.0;
  const Material glossy(lambertian);
  const PairSet pairs;
  const BandSet bands = makeBandSet(pairs, modelWith(0.0));
  // Off the highlight: θi = 30°, θo = 40° on the far side of the normal, well away from mirror.
  const Dirs d = Dirs::fromLocal(direction(0.52, 0.0), direction(0.70, 0.0));
  const Eigen::VectorXd s = truthSample(glossy, d, pairs, bands);
  const double t = (1 - fresnelDielectric(d.cosThetaI, 1.5)) * (1 - fresnelDielectric(d.cosThetaO, 1.5));
  for (const double l : {420.0, 680.0}) {
    const double expected = glossy.component(0).reflectance(l) * t / kPi;
    CHECK(s(static_cast<Eigen::Index>(*pairs.indexOf(l, l))) == Approx(expected).epsilon(0.02));
  }
}

TEST_CASE("pointwise, sample and table truth agree", "[sim][truth]") {
  const Material m = loadMaterial("speckled", kLibrary);
  const PairSet pairs;
  const BandSet bands = makeBandSet(pairs);
  const GroundTruth truth(m, pairs, bands);
  const AngularBinning binning(8);
  const brrdf::BinnedTable table = truth.table(binning);
  for (const std::size_t bin : {0u, 77u, 300u, 511u}) {
    const Dirs d = Dirs::fromHalfDiff(binning.binCentre(bin));
    if (!d.aboveSurface()) continue;
    const Eigen::VectorXd s = truthSample(m, d, pairs, bands);
    for (const std::size_t p : {0u, 17u, 60u, 169u}) {
      const auto& pair = pairs[p];
      const auto i = *pairs.excitationGrid().indexOf(pair.excitationNm);
      const auto o = *pairs.emissionGrid().indexOf(pair.emissionNm);
      const double direct = truthEntry(m, d, bands.illumination[i], bands.detection[o],
                                       pair.emissionNm - pair.excitationNm);
      CHECK(s(static_cast<Eigen::Index>(p)) == Approx(direct).epsilon(1e-12));
      CHECK(truth.entry(p, d) == Approx(direct).epsilon(1e-12));
      CHECK(table.stats(p, bin).mean == Approx(direct).epsilon(1e-6));
    }
  }
  CHECK(truth.sample(Dirs{-0.1, 0.5, 0.5, 0.5}).isZero());
  BandSet wrong = bands;
  wrong.detection.pop_back();
  CHECK_THROWS_AS(GroundTruth(m, pairs, wrong), brrdf::InvalidInput);
}

TEST_CASE("speckled truth turns redder towards grazing view", "[sim][truth]") {
  const Material m = loadMaterial("speckled", kLibrary);
  const PairSet pairs;
  const GroundTruth truth(m, pairs, makeBandSet(pairs));
  const auto ratio = [&](double thetaO) {
    const Dirs d = Dirs::fromLocal(direction(0.2, 0.0), direction(thetaO, 2.5));
    // red dye (540 → 620) against yellow dye (460 → 540)
    return truth.entry(*pairs.indexOf(540.0, 620.0), d) / truth.entry(*pairs.indexOf(460.0, 540.0), d);
  };
  CHECK(ratio(1.3) > 1.3 * ratio(0.0));
}

TEST_CASE("crosstalk-removed truth: a non-fluorescent material is 0 off the diagonal, fluorescence keeps its band integral",
          "[sim][truth]") {
  const PairSet pairs;
  const Dirs d = Dirs::fromLocal(direction(0.3, 0.0), direction(0.5, 2.0));
  const brrdf::BandSet bands = makeBandSet(pairs, modelWith(1e-2));
  for (const std::string name : {"spectralon", "glossy-paint", "fluorescent-orange"}) {
    INFO(name);
    const Material m = loadMaterial(name, kLibrary);
    const GroundTruth asMeasured(m, pairs, bands), removed(m, pairs, bands, TruthCrosstalk::kCrosstalkRemoved);
    const Eigen::VectorXd a = asMeasured.sample(d), r = removed.sample(d);
    for (const std::size_t p : pairs.diagonalIndices()) CHECK(r(static_cast<Eigen::Index>(p)) == a(static_cast<Eigen::Index>(p)));
    double reradiated = 0.0;
    for (const std::size_t p : pairs.offDiagonalIndices()) {
      const auto row = static_cast<Eigen::Index>(p);
      CHECK(r(row) >= 0.0);
      CHECK(r(row) < a(row) + 1e-15);  // only the leaked reflection is gone
      reradiated = std::max(reradiated, r(row));
    }
    if (m.isFluorescent()) CHECK(reradiated > 0.01);
    else CHECK(reradiated == 0.0);
  }
}

TEST_CASE("sampledTruth averages the truth over the pixels the pipeline bins", "[sim][truth]") {
  const Material spectralon = loadMaterial("spectralon", kLibrary);
  const PairSet pairs;
  const GroundTruth gt(spectralon, pairs, makeBandSet(pairs, modelWith(1e-3)));
  brrdf::RigGeometry rig = brrdf::RigGeometry::defaultRig(0.0);
  rig.camera = rig.camera.resizedTo(85, 64);
  const std::vector<double> angles{30, 90};
  const SampledTruth t = sampledTruth(gt, rig, angles, AngularBinning(16));
  std::size_t bins = 0, pixels = 0;
  for (std::size_t b = 0; b < t.count.size(); ++b) {
    if (t.count[b] == 0) {
      CHECK(t.value[*pairs.indexOf(560, 560)][b] == 0.0f);
      continue;
    }
    ++bins, pixels += t.count[b];
    CHECK(t.value[*pairs.indexOf(560, 560)][b] == Approx(0.99 / kPi).epsilon(1e-6));  // Lambertian: ρ/π at every bin
  }
  CHECK(bins > 50);
  // The pixels binned at both angles (the lit, seen sphere inside the rim cut): a few thousand at 85×64.
  CHECK(pixels > 1000);
  CHECK(pixels < 2 * 85 * 64);
}
