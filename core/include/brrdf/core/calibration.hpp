// calibration.hpp — radiometric calibration maths: per-pair scale s(λi, λo) from a measurement
// of a wavelength-preserving reference (Spectralon), the filters' crosstalk as a matrix, and the
// correction of a measured table for the reflected light that crosstalk puts off the diagonal.
//
// The model. A pair (λi, λo) sees, per pixel and per unit of the geometric factor,
//     rate = A · ∫∫ I_i(λ) K(λ, λ') D_o(λ') dλ dλ'
// with I_i the light reaching the sample through the illumination band, D_o the detection band ×
// the camera's QE and A the rig's unknown photometric constant. The table's entry is rate / s_p
// with s_p = A · N_p, N_p = ∫ I_i(λ) D_o(λ + λo − λi) dλ: the response to an ideal white that
// moves every photon by the pair's nominal shift (the diagonal: the response to a perfect white).
// A Spectralon of certified reflectance ρ gives A · N_p on the diagonal (its entry is the
// band-averaged ρ/π there); the off-diagonal s_p follow from the diagonal's and the ratio
// N_p / N_diag of the rig's nominal transmission curves — the paper's (§4.2) "along with the
// transmission curves for the illumination and detection branch".
//
// Crosstalk. A wavelength-preserving material of reflectance ρ(λ) puts
//     R_p = ∫ I_i(λ) D_o(λ) ρ(λ)/π dλ / N_p
// into an off-diagonal pair: the bands' main lobes overlap (20 nm apart, ~15 nm wide) and their
// out-of-band floor (the "leakage", a fraction of the peak) passes every other wavelength.
// With ρ/π written as hat-function interpolation between knots at the diagonal wavelengths,
// R_p = Σ_j W_pj (ρ/π)_j (W: pairs × diagonal wavelengths). A table's diagonal holds band
// averages, f_diag = B (ρ/π)_knots with B the diagonal pairs' rows of W, so the leak is
// R = X f_diag with X = W B⁻¹: the crosstalk matrix the calibration stores. The leakage is the
// least known part of a filter; the calibration fits it to the Spectralon's off-diagonal
// entries (which are R_p of a flat ρ) and takes W at the fitted leakage.
//
// Fluorescence in the diagonal. With leaky filters the illumination band's floor excites a dye at
// every shorter wavelength, and its emission inside the detection band lands in the *diagonal*
// pairs: taken for reflectance, it makes X f_diag over-subtract. The correction therefore solves
// for ρ jointly with the fluorescence: K(λ, λ') = ρ(λ)/π δ(λ − λ') + Σ_ab F_ab h_a(λ) h_b(λ'),
// F on hat functions at the grid wavelengths (excitation a, emission b > a: one node per
// off-diagonal pair), so every pair's calibrated entry is m = W r + G F with
// G_p,ab = ∫ I_i h_a · ∫ D_o h_b / N_p. [W | G] is square (J knots + one node per off-diagonal
// pair = P); its inverse's first J rows give r from all of m, and the correction becomes
// f_p −= Σ_q X_pq f_q with X = W [W | G]⁻¹ restricted to those rows — still one matrix, now over
// every pair. Without leakage G hardly reaches the diagonal and X reduces to W B⁻¹.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/band.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/turntable_check.hpp"

namespace brrdf {

/// What a pair set's bands imply for calibration (one evaluation of the nominal curves).
struct PairResponseModel {
  Eigen::VectorXd normalisation;           ///< N_p per pair (PairSet order), relative units
  std::vector<std::size_t> diagonalPairs;  ///< the pair index of each diagonal wavelength j
  std::vector<double> diagonalNm;          ///< λ_j, ascending
  /// W (pairs × diagonal wavelengths): the entry a wavelength-preserving material puts into
  /// pair p, per unit of its diagonal entry at λ_j. A diagonal pair's row holds the weights of
  /// its own band average (sums to 1); an off-diagonal pair's row is the crosstalk.
  Eigen::MatrixXd reflected;
  /// G (pairs × off-diagonal pairs): the entry pair p gets per unit of fluorescence F_ab at the
  /// node (a, b) of off-diagonal pair c = offDiagonalPairs[column] (the header's model).
  Eigen::MatrixXd fluorescent;
  std::vector<std::size_t> offDiagonalPairs;  ///< PairSet order
};

/// X over every pair (pairs × pairs): the reflected light in each off-diagonal pair from the
/// joint solve for ρ and the fluorescence (the header's model); diagonal rows 0. Falls back to
/// W B⁻¹ on the diagonal columns (zero elsewhere) when [W | G] is not square or is singular.
[[nodiscard]] Eigen::MatrixXd jointCrosstalkMatrix(const PairResponseModel& model);

/// Evaluates N and W on the knots of each illumination spectrum (trapezoid rule; the detection
/// spectrum and the hat functions are read at those knots, the detection shifted for N). ρ is
/// interpolated linearly between the diagonal wavelengths and held constant beyond them.
/// Throws InvalidInput when the band set does not match the pair set's grids, the pair set has
/// no diagonal pair or a pair's normalisation is not positive.
[[nodiscard]] PairResponseModel pairResponseModel(const PairSet& pairs, const BandSet& bands);

/// The band-averaged value of `spectrum` in each diagonal pair: ∫ I_j D_j s / ∫ I_j D_j.
[[nodiscard]] Eigen::VectorXd bandAveraged(const PairSet& pairs, const BandSet& bands, const SampledSpectrum& spectrum);

/// A reference measurement, per pair: the mean of rate / geometric factor (DN/s, uncalibrated
/// table entry) over the well-sampled bins and the variance of that mean.
struct ReferenceMeasurement {
  Eigen::VectorXd mean;
  Eigen::VectorXd varianceOfMean;
};

/// One pair's reference figure from its table bins (a Lambertian target has one value at every
/// bin): the count-weighted mean over the bins marked measured (state 1) with ≥ minCount samples,
/// and the variance of that mean from the pooled spread of the samples.
struct PooledMean {
  double mean = 0.0;
  double varianceOfMean = 0.0;
  std::uint64_t samples = 0;
  std::size_t bins = 0;
};
/// Throws InvalidInput on spans of different lengths.
[[nodiscard]] PooledMean pooledMean(std::span<const float> mean, std::span<const float> variance,
                                    std::span<const std::uint32_t> count, std::span<const std::uint8_t> state,
                                    std::uint32_t minCount);

struct RadiometricCalibration {
  std::vector<double> excitationNm, emissionNm;  ///< the pairs, PairSet order
  Eigen::VectorXd scale;          ///< s_p: table entry (DN/s per geometric unit) per sr⁻¹
  Eigen::VectorXd scaleVariance;  ///< variance of s_p from the reference's noise
  std::vector<std::size_t> diagonalPairs;
  std::vector<double> diagonalNm;
  /// X (pairs × inputs), calibrated units: f_p −= Σ_c X_pc f_{crosstalkInputs[c]}. Diagonal
  /// rows 0. The joint model's inputs are every pair; a calibration file of format 1 had the
  /// diagonal pairs only (W B⁻¹).
  Eigen::MatrixXd crosstalk;
  std::vector<std::size_t> crosstalkInputs;  ///< the pair index each column of `crosstalk` reads
  double leakage = 0.0;           ///< the filters' out-of-band floor the crosstalk was fitted with
  double nominalLeakage = 0.0;    ///< the rig config's
  /// The filters' side lobes the crosstalk was fitted with (level 0: none), and the rig config's.
  double sideLobeLevel = 0.0;
  double sideLobeOffsetFwhm = 0.0;
  double nominalSideLobeLevel = 0.0;
  /// The reference's off-diagonal entries against the fitted crosstalk: RMS of the residual in
  /// units of its noise (≈ 1 when the model explains the reference), over the pairs used.
  double crosstalkResidualSigma = 0.0;
  std::size_t crosstalkPairsUsed = 0;

  // The camera's per-pixel response and dark signal, at flatWidthPx × flatHeightPx (empty when
  // the calibration did not measure them):
  int flatWidthPx = 0, flatHeightPx = 0;
  /// Relative response per pixel (mean 1 over the pixels measured; 1 where no sample fell): a
  /// session divides each pixel's rate by it before binning (FlatFieldAccumulator).
  std::vector<float> flatField;
  std::size_t flatPixels = 0;         ///< pixels the flat field was measured at
  double flatRms = 0.0;               ///< RMS of (flat − 1) over them
  /// Dark model: frame = offset + rate · t per pixel (DN, DN/s), fitted to the dark series.
  std::vector<float> darkOffsetDn, darkRateDnPerS;
  /// Where the calibration's images put the light, against the rig config (nullopt: not measured).
  std::optional<LightPositionSummary> lightPosition;

  /// The row of pair (λi, λo) (within 1e-6 nm), or nullopt when the calibration did not measure it.
  [[nodiscard]] std::optional<std::size_t> pairIndex(double excitationNm, double emissionNm) const;
};

/// The nominal band set at a given shape (both filters' out-of-band floor and side lobes):
/// what the rig config's transmission curves give with these fitted.
using NominalBands = std::function<BandSet(const BandShape& shape)>;

/// Above this RMS (in units of the reference's noise) of the reference's off-diagonal entries
/// from the crosstalk model at the stated side lobes, the calibration searches for side lobes;
/// above it after the search, the crosstalk model does not explain the filters (a warning).
inline constexpr double kCrosstalkExplainedSigma = 3.0;

/// What a calibration (named `which`) whose reference's off-diagonal entries stand
/// `residualSigma` RMS from its crosstalk model says to every session that uses it; nullopt when
/// the model explains them (≤ kCrosstalkExplainedSigma).
[[nodiscard]] std::optional<std::string> crosstalkWarning(double residualSigma, std::size_t pairsUsed, const std::string& which);

/// Fits the calibration from a reference of certified reflectance `targetReflectance` (ρ,
/// dimensionless) measured through every pair: s on the diagonal from ρ's band average, the
/// off-diagonal s from N's nominal ratios (the diagonal at λi, or at λo where λi has none), the
/// leakage by least squares of the reference's off-diagonal entries against W(leakage)·ρ/π
/// (log-spaced scan over [1e-7, 0.2], then golden section), and X = W at the fitted leakage.
/// When that leaves the entries more than kCrosstalkExplainedSigma from the model, the filters'
/// side lobes are fitted as well (a grid of levels 0.2–8 % and offsets 1.5–4 FWHM and golden
/// section on the level at the current leakage, then the leakage again, until the shape
/// settles): a neighbour band's light that no floor explains. The least χ² wins; crosstalkResidualSigma says how well it explains the reference.
/// Throws InvalidInput for a measurement that does not match the pairs, a non-positive diagonal
/// or a reflectance outside (0, 1.2].
[[nodiscard]] RadiometricCalibration fitRadiometricCalibration(const PairSet& pairs, const ReferenceMeasurement& reference,
                                                               const SampledSpectrum& targetReflectance,
                                                               const NominalBands& nominalBands, const BandShape& nominal);

/// The flat field from a Lambertian target: a pair's image rate / geometric factor is one value
/// c_p — the same at every angle — times the camera's per-pixel response (PRNU, vignetting, dust)
/// on every pixel the pipeline bins. So each pair's images are divided by one number, the median
/// of its first image (the first angle lights the same pixels for every pair), and every angle
/// then adds the response of the pixels it lights, on one common scale. Over all the steps the
/// inverse-variance mean gives it wherever the sphere is seen; renormalised to mean 1 over those
/// pixels, the calibration's per-pair scale keeps the rest. (Dividing each image by its own
/// median would not do: the median of the response over the lit part differs from angle to
/// angle under vignetting.) Not a diffuser flat field: a target that is not Lambertian at
/// grazing angles puts that into the limb's pixels.
class FlatFieldAccumulator {
public:
  FlatFieldAccumulator(int widthPx, int heightPx);
  /// Adds one step's image of pair `pair` (f per pixel, its variance; non-positive or
  /// non-finite = no sample).
  void add(std::size_t pair, std::span<const float> f, std::span<const float> variance);
  /// The response per pixel (1 where nothing was added), its RMS about 1 and the pixels measured.
  struct Result {
    std::vector<float> response;
    std::size_t pixels = 0;
    double rms = 0.0;
  };
  [[nodiscard]] Result result() const;

  template <class Archive>
  void visitState(Archive& a) {
    a(widthPx_, heightPx_, sumWeighted_, sumWeights_, pairLevel_);
    if constexpr (Archive::kReading) {
      const auto pixels = static_cast<std::size_t>(std::max(0, widthPx_)) * static_cast<std::size_t>(std::max(0, heightPx_));
      if (widthPx_ <= 0 || heightPx_ <= 0 || sumWeighted_.size() != pixels || sumWeights_.size() != pixels)
        throw InvalidInput("checkpoint: a flat-field accumulator of inconsistent shape");
    }
  }

private:
  friend class StateReader;
  FlatFieldAccumulator() : widthPx_(0), heightPx_(0) {}
  int widthPx_, heightPx_;
  std::vector<double> sumWeighted_, sumWeights_;
  std::vector<std::pair<std::size_t, double>> pairLevel_;  ///< c_p up to the first angle's mean response
};

/// Per-pixel least squares of dark frames against their exposure: frame = offset + rate · t. One
/// exposure gives rate 0 and the frame as the offset. Throws InvalidInput on frames of another size.
struct DarkModel {
  std::vector<float> offsetDn, rateDnPerS;
};
[[nodiscard]] DarkModel fitDarkModel(std::span<const double> exposuresUs, std::span<const std::vector<std::uint16_t>> frames);

/// One bin's calibrated values over every pair, corrected in place: off-diagonal f_p −= Σ_c X_pc
/// f_c, variance_p += Σ_c X_pc² variance_c (the inputs' noise carried into the correction).
/// Entries with an input that is not finite (no data) are left as they are and reported in the
/// return value (the number of pairs that could not be corrected).
std::size_t correctCrosstalk(const RadiometricCalibration& calibration, std::span<float> values, std::span<float> variances);

}  // namespace brrdf
