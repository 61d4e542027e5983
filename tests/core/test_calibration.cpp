// test_calibration.cpp — radiometric calibration maths: N and the crosstalk matrix from band
// spectra, the fit from a reference, the correction of a coloured non-fluorescent material.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

#include <Eigen/LU>

#include "brrdf/core/band.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/core/error.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

/// Gaussian filter bands with a floor on both branches, a blue-weak source and a red-weak QE:
/// N differs from pair to pair, as on a rig.
BandSet gaussianBands(const PairSet& pairs, const BandShape& shape, double fwhmNm = 15.0) {
  BandSet b;
  auto source = [](double nm) { return 0.3 + 0.7 * (nm - 360.0) / 470.0; };
  auto qe = [](double nm) { return 0.9 - 0.6 * (nm - 360.0) / 470.0; };
  auto sampled = [](const FilterBand& band, auto&& weight) {
    std::vector<double> x, v;
    for (double nm = 360.0; nm <= 830.0; nm += 1.0) x.push_back(nm), v.push_back(band.transmission(nm) * weight(nm));
    return SampledSpectrum(std::move(x), std::move(v));
  };
  for (const double li : pairs.excitationGrid().wavelengthsNm())
    b.illumination.push_back(sampled(FilterBand{.centreNm = li, .fwhmNm = fwhmNm, .peakTransmission = 0.35, .leakage = shape.leakage,
                                                .sideLobeLevel = shape.sideLobeLevel, .sideLobeOffsetFwhm = shape.sideLobeOffsetFwhm},
                                     source));
  for (const double lo : pairs.emissionGrid().wavelengthsNm())
    b.detection.push_back(sampled(FilterBand{.centreNm = lo, .fwhmNm = fwhmNm, .peakTransmission = 0.35, .leakage = shape.leakage,
                                             .sideLobeLevel = shape.sideLobeLevel, .sideLobeOffsetFwhm = shape.sideLobeOffsetFwhm},
                                  qe));
  return b;
}

BandSet gaussianBands(const PairSet& pairs, double leakage, double fwhmNm = 15.0) {
  return gaussianBands(pairs, BandShape{leakage}, fwhmNm);
}

SampledSpectrum flat(double v) { return SampledSpectrum({360.0, 830.0}, {v, v}); }

/// What a wavelength-preserving material of reflectance ρ gives in every pair, calibrated
/// (rate / (A N_p)): ∫ I_i D_o ρ/π / N_p, integrated directly (not through W).
Eigen::VectorXd reflectedEntries(const PairSet& pairs, const BandSet& bands, const SampledSpectrum& rho) {
  const PairResponseModel m = pairResponseModel(pairs, bands);
  Eigen::VectorXd f(static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const auto i = *pairs.excitationGrid().indexOf(pairs[p].excitationNm);
    const auto o = *pairs.emissionGrid().indexOf(pairs[p].emissionNm);
    double sum = 0.0;  // trapezoid on the bands' 1 nm knots, as the simulator integrates
    for (double nm = 360.0; nm <= 830.0; nm += 1.0)
      sum += (nm == 360.0 || nm == 830.0 ? 0.5 : 1.0) * bands.illumination[i](nm) * bands.detection[o](nm) * rho(nm) / std::numbers::pi;
    f(static_cast<Eigen::Index>(p)) = sum / m.normalisation(static_cast<Eigen::Index>(p));
  }
  return f;
}

}  // namespace

TEST_CASE("pairResponseModel: a diagonal row averages its own band, leak-free distant pairs see nothing", "[calibration]") {
  const PairSet pairs;
  const PairResponseModel m = pairResponseModel(pairs, gaussianBands(pairs, 0.0));
  REQUIRE(m.diagonalNm.size() == 17);
  CHECK(m.diagonalNm.front() == 400.0);
  CHECK(m.diagonalNm.back() == 720.0);
  for (const std::size_t d : m.diagonalPairs) CHECK(m.reflected.row(static_cast<Eigen::Index>(d)).sum() == Approx(1.0).epsilon(1e-9));
  // Neighbours 20 nm apart, 15 nm FWHM: ∫G_i G_o / ∫G_i G_i(shifted) = exp(−2 ln2 (20/15)²) ≈ 0.085,
  // shaded by the source and QE slopes.
  const auto near = static_cast<Eigen::Index>(*pairs.indexOf(500, 520));
  CHECK(m.reflected.row(near).sum() == Approx(std::exp(-2 * std::log(2.0) * (20.0 / 15) * (20.0 / 15))).epsilon(0.05));
  const auto far = static_cast<Eigen::Index>(*pairs.indexOf(420, 600));
  CHECK(m.reflected.row(far).sum() < 1e-20);
  // The floor puts every wavelength into every pair: about leakage × (range / band width).
  const PairResponseModel leaky = pairResponseModel(pairs, gaussianBands(pairs, 1e-2));
  CHECK(leaky.reflected.row(far).sum() > 1e-2);
  CHECK(leaky.reflected.row(far).sum() < 1.0);
}

TEST_CASE("fitRadiometricCalibration recovers the scale, the leakage and a crosstalk that removes a coloured material's leak", "[calibration]") {
  const PairSet pairs;
  const double trueLeakage = 0.02, A = 1234.5;
  const BandSet rig = gaussianBands(pairs, trueLeakage);
  const PairResponseModel truth = pairResponseModel(pairs, rig);
  // A 99 % Spectralon through the rig: rate = A · N_p · its entry.
  const Eigen::VectorXd spectralon = reflectedEntries(pairs, rig, flat(0.99));
  ReferenceMeasurement ref;
  ref.mean = (A * truth.normalisation.array() * spectralon.array()).matrix();
  ref.varianceOfMean = (1e-6 * ref.mean.array().square()).matrix();  // 0.1 % of each mean
  const RadiometricCalibration cal =
      fitRadiometricCalibration(pairs, ref, flat(0.99), [&](const BandShape& b) { return gaussianBands(pairs, b); }, BandShape{1e-4});
  CHECK(cal.leakage == Approx(trueLeakage).epsilon(0.01));
  CHECK(cal.nominalLeakage == 1e-4);
  for (std::size_t p = 0; p < pairs.size(); ++p)
    CHECK(cal.scale(static_cast<Eigen::Index>(p)) == Approx(A * truth.normalisation(static_cast<Eigen::Index>(p))).epsilon(1e-3));
  CHECK(cal.crosstalkResidualSigma < 1.0);
  CHECK(cal.crosstalkPairsUsed == pairs.size() - 17);
  for (const std::size_t d : cal.diagonalPairs) CHECK(cal.crosstalk.row(static_cast<Eigen::Index>(d)).isZero());

  // A green paint, reflectance smooth in λ (a 100 nm wide bump on 0.1): its off-diagonal
  // entries are all leak.
  std::vector<double> nm, rho;
  for (double l = 360; l <= 830; l += 5) nm.push_back(l), rho.push_back(0.1 + 0.5 * std::exp(-std::pow((l - 530) / 50, 2)));
  const SampledSpectrum green(nm, rho);
  Eigen::VectorXd f = reflectedEntries(pairs, rig, green);
  std::vector<float> values(f.data(), f.data() + f.size());
  std::vector<float> variances(values.size(), 1e-8f);
  double before = 0, after = 0, diagonal = 0;
  for (const std::size_t p : pairs.offDiagonalIndices()) before = std::max(before, double{values[p]});
  const std::size_t uncorrected = correctCrosstalk(cal, values, variances);
  CHECK(uncorrected == 0);
  for (const std::size_t p : pairs.offDiagonalIndices()) after = std::max(after, std::abs(double{values[p]}));
  for (const std::size_t d : pairs.diagonalIndices()) {
    diagonal = std::max(diagonal, double{values[d]});
    CHECK(values[d] == Approx(f(static_cast<Eigen::Index>(d))));  // the diagonal is left alone
    CHECK(variances[d] == 1e-8f);
  }
  INFO("largest off-diagonal entry before " << before << ", after " << after << ", diagonal " << diagonal);
  CHECK(before > 0.05 * diagonal);  // the neighbours' overlap: ~8 % of the diagonal
  CHECK(after < 0.01 * before);     // what is left: ρ's curvature between the diagonal knots
  // The correction's noise: the diagonal's variance through X².
  const auto p = *pairs.indexOf(500, 520);
  CHECK(variances[p] > 1e-8f);
  CHECK(variances[p] == Approx(1e-8 * (1.0 + cal.crosstalk.row(static_cast<Eigen::Index>(p)).squaredNorm())).epsilon(1e-5));
}

TEST_CASE("fitRadiometricCalibration finds side lobes the rig config does not state, and says when nothing explains the filters", "[calibration]") {
  // The filters pass 3 % side lobes 2.5 FWHM from the centre (a Lyot stack's secondary maxima)
  // and leak 1e-3; the rig config states neither. With the floor alone the reference's
  // off-diagonal entries stand far from the model; with the side lobes fitted they are explained
  // and a coloured material's reflected light is removed from its off-diagonal pairs.
  const PairSet pairs;
  const BandShape truth{1e-3, 0.03, 2.5};
  const BandSet rig = gaussianBands(pairs, truth);
  const PairResponseModel response = pairResponseModel(pairs, rig);
  ReferenceMeasurement ref;
  ref.mean = (response.normalisation.array() * reflectedEntries(pairs, rig, flat(0.99)).array()).matrix();
  ref.varianceOfMean = (1e-6 * ref.mean.array().square()).matrix();
  const auto bands = [&](const BandShape& b) { return gaussianBands(pairs, b); };
  const RadiometricCalibration cal = fitRadiometricCalibration(pairs, ref, flat(0.99), bands, BandShape{1e-4});
  INFO("fitted leakage " << cal.leakage << ", side lobes " << cal.sideLobeLevel << " at " << cal.sideLobeOffsetFwhm
                         << " FWHM, residual " << cal.crosstalkResidualSigma << " σ");
  CHECK(cal.sideLobeLevel == Approx(0.03).epsilon(0.05));
  CHECK(cal.sideLobeOffsetFwhm == 2.5);
  CHECK(cal.leakage == Approx(1e-3).epsilon(0.1));
  CHECK(cal.nominalSideLobeLevel == 0.0);
  CHECK(cal.crosstalkResidualSigma < kCrosstalkExplainedSigma);
  for (std::size_t p = 0; p < pairs.size(); ++p)
    CHECK(cal.scale(static_cast<Eigen::Index>(p)) == Approx(response.normalisation(static_cast<Eigen::Index>(p))).epsilon(2e-3));

  // The floor-only model on the same reference: what the calibration would have been.
  const RadiometricCalibration floorOnly = [&] {
    const auto noLobes = [&](const BandShape& b) { return gaussianBands(pairs, BandShape{b.leakage}); };
    return fitRadiometricCalibration(pairs, ref, flat(0.99), noLobes, BandShape{1e-4});
  }();
  CHECK(floorOnly.sideLobeLevel == 0.0);
  CHECK(floorOnly.crosstalkResidualSigma > 10 * kCrosstalkExplainedSigma);

  std::vector<double> nm, rho;
  for (double l = 360; l <= 830; l += 5) nm.push_back(l), rho.push_back(0.1 + 0.5 * std::exp(-std::pow((l - 530) / 50, 2)));
  const Eigen::VectorXd green = reflectedEntries(pairs, rig, SampledSpectrum(nm, rho));
  const auto worstLeft = [&](const RadiometricCalibration& c) {
    std::vector<float> values(green.data(), green.data() + green.size()), variances(values.size(), 1e-8f);
    (void)correctCrosstalk(c, values, variances);
    double worst = 0;
    for (const std::size_t p : pairs.offDiagonalIndices()) worst = std::max(worst, std::abs(double{values[p]}));
    return worst;
  };
  double before = 0;
  for (const std::size_t p : pairs.offDiagonalIndices()) before = std::max(before, green(static_cast<Eigen::Index>(p)));
  INFO("green's worst off-diagonal entry " << before << " as measured, " << worstLeft(floorOnly) << " floor-only, "
                                           << worstLeft(cal) << " with the side lobes");
  // What is left: ρ's curvature between the diagonal knots, which the side lobes sample farther out.
  CHECK(worstLeft(cal) < 0.02 * before);
  CHECK(worstLeft(floorOnly) > 10 * worstLeft(cal));

  // Off-diagonal entries no filter shape gives (each scaled by 1 ± 0.5 at random: light the
  // enclosure scatters, a filter out of its datasheet): the residual says the model fails.
  ReferenceMeasurement scrambled = ref;
  std::uint32_t state = 12345;
  for (const std::size_t p : pairs.offDiagonalIndices()) {
    state = state * 1664525u + 1013904223u;
    scrambled.mean(static_cast<Eigen::Index>(p)) *= (state >> 31) ? 1.5 : 0.5;
  }
  const RadiometricCalibration unexplained = fitRadiometricCalibration(pairs, scrambled, flat(0.99), bands, BandShape{1e-4});
  INFO("scrambled crosstalk: residual " << unexplained.crosstalkResidualSigma << " σ");
  CHECK(unexplained.crosstalkResidualSigma > kCrosstalkExplainedSigma);
}

TEST_CASE("correctCrosstalk leaves a pair whose diagonal inputs are unknown and counts it", "[calibration]") {
  const PairSet pairs;
  const BandSet rig = gaussianBands(pairs, 1e-3);
  const PairResponseModel m = pairResponseModel(pairs, rig);
  ReferenceMeasurement ref;
  ref.mean = (m.normalisation.array() * reflectedEntries(pairs, rig, flat(0.99)).array()).matrix();
  ref.varianceOfMean = (1e-6 * ref.mean.array().square()).matrix();
  const RadiometricCalibration cal =
      fitRadiometricCalibration(pairs, ref, flat(0.99), [&](const BandShape& b) { return gaussianBands(pairs, b); }, BandShape{1e-3});
  std::vector<float> values(pairs.size(), 0.01f), variances(pairs.size(), 0.0f);
  values[*pairs.indexOf(560, 560)] = std::nanf("");  // an empty bin of one diagonal pair
  // Every off-diagonal pair leaks a little of 560 nm (the floor): none can be corrected.
  CHECK(correctCrosstalk(cal, values, variances) == pairs.offDiagonalIndices().size());
  CHECK(values[*pairs.indexOf(400, 600)] == 0.01f);
  CHECK_THROWS_WITH(correctCrosstalk(cal, std::span(values).first(10), variances), Contains("10 values"));
}

TEST_CASE("fitRadiometricCalibration names what is wrong with its input", "[calibration]") {
  const PairSet pairs;
  const auto bands = [&](const BandShape& b) { return gaussianBands(pairs, b); };
  ReferenceMeasurement ref{Eigen::VectorXd::Ones(static_cast<Eigen::Index>(pairs.size())),
                           Eigen::VectorXd::Ones(static_cast<Eigen::Index>(pairs.size()))};
  CHECK_THROWS_WITH(fitRadiometricCalibration(pairs, ReferenceMeasurement{Eigen::VectorXd::Ones(3), Eigen::VectorXd::Ones(3)}, flat(0.99), bands, BandShape{1e-4}),
                    Contains("3 means"));
  CHECK_THROWS_WITH(fitRadiometricCalibration(pairs, ref, flat(1.5), bands, BandShape{1e-4}), Contains("(0, 1.2]"));
  ref.mean(static_cast<Eigen::Index>(*pairs.indexOf(600, 600))) = 0.0;
  CHECK_THROWS_WITH(fitRadiometricCalibration(pairs, ref, flat(0.99), bands, BandShape{1e-4}), Contains("600.000000 nm measured 0"));
  BandSet wrong = gaussianBands(pairs, 1e-4);
  wrong.detection.pop_back();
  CHECK_THROWS_WITH(pairResponseModel(pairs, wrong), Contains("16 detection spectra"));
}

namespace {

/// A dye's fluorescence through every pair, calibrated: ∫∫ I_i(λ) F(λ, λ') D_o(λ') dλ dλ' / N_p with
/// F = absorption(λ) · emission(λ') for λ' > λ (2 nm trapezoid: the bands are smooth).
Eigen::VectorXd fluorescentEntries(const PairSet& pairs, const BandSet& bands, const std::function<double(double)>& absorption,
                                   const std::function<double(double)>& emission) {
  const PairResponseModel m = pairResponseModel(pairs, bands);
  std::vector<double> nm;
  for (double l = 360.0; l <= 830.0; l += 2.0) nm.push_back(l);
  Eigen::VectorXd f(static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const auto i = *pairs.excitationGrid().indexOf(pairs[p].excitationNm);
    const auto o = *pairs.emissionGrid().indexOf(pairs[p].emissionNm);
    double sum = 0.0;
    for (std::size_t a = 0; a < nm.size(); ++a) {
      const double in = bands.illumination[i](nm[a]) * absorption(nm[a]);
      if (in == 0.0) continue;
      for (std::size_t b = a + 1; b < nm.size(); ++b) sum += in * emission(nm[b]) * bands.detection[o](nm[b]);
    }
    f(static_cast<Eigen::Index>(p)) = sum * 2.0 * 2.0 / m.normalisation(static_cast<Eigen::Index>(p));
  }
  return f;
}

double rms(const Eigen::VectorXd& v) { return std::sqrt(v.squaredNorm() / static_cast<double>(v.size())); }

}  // namespace

TEST_CASE("the joint correction removes a fluorescent paint's reflected leak without taking its fluorescence for reflectance",
          "[calibration]") {
  // 5 % leakage: the illumination floor excites the dye at every wavelength below each diagonal
  // band, so the diagonal pairs carry fluorescence too.
  const PairSet pairs;
  const double leakage = 0.05;
  const BandSet rig = gaussianBands(pairs, leakage);
  const PairResponseModel model = pairResponseModel(pairs, rig);
  ReferenceMeasurement ref;
  ref.mean = (model.normalisation.array() * reflectedEntries(pairs, rig, flat(0.99)).array()).matrix();
  ref.varianceOfMean = (1e-6 * ref.mean.array().square()).matrix();
  const RadiometricCalibration cal =
      fitRadiometricCalibration(pairs, ref, flat(0.99), [&](const BandShape& b) { return gaussianBands(pairs, b); }, BandShape{1e-4});
  REQUIRE(cal.leakage == Approx(leakage).epsilon(0.01));
  REQUIRE(cal.crosstalkInputs.size() == pairs.size());

  // An orange paint: reflectance rising to the red, a dye absorbing at 470 nm and emitting at 590.
  std::vector<double> nm, rho;
  for (double l = 360; l <= 830; l += 5) nm.push_back(l), rho.push_back(0.08 + 0.7 / (1 + std::exp(-(l - 580) / 15)));
  const SampledSpectrum orange(nm, rho);
  const auto absorption = [](double l) { return 0.9 * std::exp(-std::pow((l - 470) / 40, 2)); };
  const auto emission = [](double l) { return std::exp(-std::pow((l - 590) / 30, 2)) / (30 * std::sqrt(std::numbers::pi)); };
  const Eigen::VectorXd reflected = reflectedEntries(pairs, rig, orange);
  const Eigen::VectorXd fluorescent = fluorescentEntries(pairs, rig, absorption, emission);
  const Eigen::VectorXd measured = reflected + fluorescent;

  // The off-diagonal truth of a corrected table is the fluorescence alone (the diagonal keeps
  // what it measured, its fluorescence included).
  const auto offDiagonalError = [&](const Eigen::MatrixXd& X, const std::vector<std::size_t>& inputs) {
    RadiometricCalibration c = cal;
    c.crosstalk = X;
    c.crosstalkInputs = inputs;
    std::vector<float> values(measured.data(), measured.data() + measured.size()), variances(values.size(), 0.0f);
    REQUIRE(correctCrosstalk(c, values, variances) == 0);
    Eigen::VectorXd err(static_cast<Eigen::Index>(pairs.offDiagonalIndices().size()));
    Eigen::Index k = 0;
    for (const std::size_t p : pairs.offDiagonalIndices()) err(k++) = double{values[p]} - fluorescent(static_cast<Eigen::Index>(p));
    for (const std::size_t d : pairs.diagonalIndices()) CHECK(values[d] == static_cast<float>(measured(static_cast<Eigen::Index>(d))));
    return rms(err);
  };
  Eigen::VectorXd offFluorescence(static_cast<Eigen::Index>(pairs.offDiagonalIndices().size()));
  Eigen::Index k = 0;
  for (const std::size_t p : pairs.offDiagonalIndices()) offFluorescence(k++) = fluorescent(static_cast<Eigen::Index>(p));
  const double scale = rms(offFluorescence);

  // The diagonal-only model (format 1 files): ρ from the diagonal alone, X = W B⁻¹.
  const PairResponseModel fitted = pairResponseModel(pairs, gaussianBands(pairs, cal.leakage));
  Eigen::MatrixXd B(static_cast<Eigen::Index>(fitted.diagonalPairs.size()), fitted.reflected.cols());
  for (Eigen::Index j = 0; j < B.rows(); ++j) B.row(j) = fitted.reflected.row(static_cast<Eigen::Index>(fitted.diagonalPairs[static_cast<std::size_t>(j)]));
  Eigen::MatrixXd diagonalOnly = fitted.reflected * B.inverse();
  for (const std::size_t d : fitted.diagonalPairs) diagonalOnly.row(static_cast<Eigen::Index>(d)).setZero();

  const double joint = offDiagonalError(cal.crosstalk, cal.crosstalkInputs) / scale;
  const double legacy = offDiagonalError(diagonalOnly, fitted.diagonalPairs) / scale;
  const double none = offDiagonalError(Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(pairs.size()), 1), {0}) / scale;
  INFO("off-diagonal RMS error / RMS fluorescence: joint " << joint << ", diagonal-only " << legacy << ", uncorrected " << none);
  CHECK(none > 0.3);          // the reflected leak is large at 5 %
  CHECK(legacy > 3 * joint);  // the diagonal's fluorescence, taken for reflectance, is over-subtracted
  CHECK(joint < 0.02);
}

TEST_CASE("the flat field from a Lambertian target's images is the camera's response, the dark model its dark frames",
          "[calibration]") {
  // A 40 × 30 camera whose pixels respond 1 + 0.03 sin(x) cos(y) and fall off to the right; two
  // pairs of their own levels, three angles that each light another part of the sphere.
  const int w = 40, h = 30;
  const auto response = [](int x, int y) { return (1.0 + 0.03 * std::sin(0.7 * x) * std::cos(0.5 * y)) * (1.0 - 0.004 * x); };
  FlatFieldAccumulator flat(w, h);
  std::uint64_t state = 12345;
  const auto noise = [&] {  // uniform in ±0.001
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return (static_cast<double>(state >> 11) * 0x1.0p-53 - 0.5) * 0.002;
  };
  for (int angle = 0; angle < 3; ++angle)
    for (std::size_t pair = 0; pair < 2; ++pair) {
      std::vector<float> f(w * h, 0.0f), var(w * h, std::numeric_limits<float>::infinity());
      const double level = 0.3 + 0.2 * static_cast<double>(pair);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          if (x >= 8 * angle && x < 8 * angle + 22 && y > 2) {  // the lit part moves with the angle
            f[y * w + x] = static_cast<float>(level * response(x, y) * (1.0 + noise()));
            var[y * w + x] = static_cast<float>(std::pow(0.001 * level, 2));
          }
      flat.add(pair, f, var);
    }
  const FlatFieldAccumulator::Result r = flat.result();
  CHECK(r.pixels == static_cast<std::size_t>(38 * (h - 3)));
  CHECK(r.response[0] == 1.0f);  // never lit
  double worst = 0, mean = 0;
  for (int y = 3; y < h; ++y)
    for (int x = 0; x < 38; ++x) mean += response(x, y);
  mean /= static_cast<double>(r.pixels);
  for (int y = 3; y < h; ++y)
    for (int x = 0; x < 38; ++x) worst = std::max(worst, std::abs(r.response[y * w + x] - response(x, y) / mean));
  INFO("worst pixel " << worst << ", rms " << r.rms);
  CHECK(worst < 0.002);  // the falloff across angles kept: one level per pair, not per image
  CHECK(r.rms > 0.03);

  // Dark frames 100 + 0.5 t·(1 + pixel index / 100) DN at 1, 4 and 16 s.
  const std::vector<double> exposures{1e6, 4e6, 16e6};
  std::vector<std::vector<std::uint16_t>> frames;
  for (const double us : exposures) {
    std::vector<std::uint16_t> frame(200);
    for (std::size_t i = 0; i < frame.size(); ++i)
      frame[i] = static_cast<std::uint16_t>(std::lround(100.0 + 0.5 * (1.0 + static_cast<double>(i) / 100.0) * us * 1e-6));
    frames.push_back(frame);
  }
  const DarkModel dark = fitDarkModel(exposures, frames);
  CHECK(dark.offsetDn[150] == Approx(100.0).margin(0.5));
  CHECK(dark.rateDnPerS[150] == Approx(1.25).margin(0.05));
  CHECK(dark.rateDnPerS[0] == Approx(0.5).margin(0.05));
  const std::vector<double> one{1e6};
  CHECK_THROWS_WITH(fitDarkModel(one, frames), Contains("1 exposures for 3 frames"));
}
