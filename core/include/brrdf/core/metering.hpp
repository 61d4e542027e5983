// metering.hpp — metered HDR brackets: per (angle, wavelength pair) only the exposures needed.
#pragma once

#include <cstddef>
#include <span>
#include <utility>
#include <vector>

#include "brrdf/core/hdr.hpp"

namespace brrdf {

/// The exposures the camera may use, strictly ascending, in µs.
struct ExposureLadder {
  std::vector<double> exposuresUs;

  /// The paper's bracket: 1 ms, 2 ms, … 16.384 s (×2 steps, 15 exposures).
  [[nodiscard]] static ExposureLadder paper();
  /// minUs, minUs·ratio, minUs·ratio², … up to maxUs (inclusive to 1e-9 relative).
  /// Throws InvalidInput unless 0 < minUs ≤ maxUs (finite) and ratio > 1 (finite).
  [[nodiscard]] static ExposureLadder geometric(double minUs, double maxUs, double ratio);
};

/// What a metered bracket must deliver.
struct MeteringTarget {
  /// r/σ_r required of the merged rate on every relevant pixel …
  double snr = 100.0;
  /// … except that pixels dimmer than this need only σ_r ≤ floorRateDnPerS/snr: an absolute
  /// noise floor (dim pixels matter relative to the scene's signal, not to their own).
  /// With 0, a pixel of rate 0 (or an ignored ≤ 0 / non-finite rate) imposes nothing.
  double floorRateDnPerS = 0.0;
  /// Per pixel, a factor on floorRateDnPerS (in the order of the rates metered; empty: 1). The
  /// floor is an absolute noise level of what the pixels measure: a pipeline that divides the
  /// rate by a per-pixel factor g (the geometric factor) needs σ_r ≤ g·floor_f/snr for a floor
  /// floor_f on r/g, i.e. a floor scaled by g/g_ref — stricter where g is small (the rim).
  std::span<const float> floorScale;
  /// How the required noise grows with the rate above the floor: σ_r ≤ ref·(r/ref)^p / snr with
  /// p = toneExponent and ref = toneReferenceDnPerS. p = 1 (the default) is a constant SNR; p < 1
  /// asks a pixel below ref for less than its own SNR but more than the floor alone would —
  /// display-referred accuracy: an sRGB-encoded value v ∝ r^(1/2.4) moves by
  /// dv ∝ r^(−0.583)·dr, so σ_r ∝ r^0.583 (p = 1 − 1/2.4) makes every pixel's display error
  /// the same, and costs every pixel about the same exposure time (photons ∝ r^(2−2p)).
  double toneExponent = 1.0;
  double toneReferenceDnPerS = 0.0;  ///< > 0 when toneExponent < 1
  /// No exposure longer than this is used.
  double maxExposureUs = 16.384e6;
  /// Predicted rates may be wrong: a frame counts as unsaturated for metering only if the
  /// predicted signal (r + dark)·t stays below headroom × (saturationDn − black). In (0, 1].
  double headroom = 0.7;
  /// Dark current in DN/s (the simulated sensor: 2 e⁻/s × K = 0.5 DN/s).
  double darkRateDnPerS = 0.5;
  /// Per-frame overhead (readout) the cost includes: cost = Σ (t + readoutS).
  double readoutS = 0.35;
};

/// σ_r (DN/s) a pixel of rate r must reach: its floor (floorRateDnPerS × floorScale[pixel])
/// applied, then the tone curve — max(r, floor)/snr, or ref·(max(r, floor)/ref)^p/snr. Throws
/// InvalidInput for an invalid target or a pixel beyond floorScale.
[[nodiscard]] double requiredSigma(const MeteringTarget& target, double rateDnPerS, std::size_t pixel = 0);

/// A chosen exposure set.
struct Bracket {
  std::vector<double> exposuresUs;  ///< ascending
  double costS = 0.0;               ///< Σ (t + readout) over the exposures
  /// Pixels whose target no single allowed exposure meets: too dim even at the longest
  /// unsaturated exposure ≤ the cap, or too bright (saturating with headroom) even at the
  /// shortest. They get a best-effort exposure (the longest unsaturated one, or the shortest).
  /// fixedBracket() evaluates no pixels and reports 0.
  std::size_t pixelsUnmet = 0;
};

/// Variance (DN²/s²) of the merged rate of a pixel of signal rate r (DN/s above black and dark)
/// over a bracket, exactly as HdrMerger weights it: per frame of t seconds the raw value
/// above black is e = (r + dark)·t; the frame is saturated (excluded) if black + e ≥
/// saturationDn; otherwise var(v − d) = K·e + K·dark·t/n + σ_read²(1 + 1/n) (n =
/// darkFramesAveraged: the dark frame's shot and read noise) and the weight is t²/var(v − d).
/// Returns 1/Σ weights, +inf if every frame saturates (or the bracket is empty). A negative or
/// non-finite rate counts as 0. Throws InvalidInput for a non-finite or non-positive exposure,
/// a negative dark rate or a non-physical noise model.
[[nodiscard]] double predictedMergedVariance(double rateDnPerS, std::span<const double> exposuresUs,
                                             const SensorNoiseModel& noise, double darkRateDnPerS);

/// The cheapest subset of ladder exposures (cost Σ (t + readout)) such that every pixel of
/// predictedRatesDnPerS meets its requirement σ_r ≤ max(r, floorRate)/snr in the merged rate.
/// Rates ≤ 0 or non-finite count as 0 (they need only the floor).
///
/// Algorithm. Only ladder exposures ≤ the cap are candidates, indices 0..m−1. For a pixel of
/// rate r, the single-frame variance (K(r + dark(1 + 1/n))·t + σ²(1 + 1/n))/t² falls with t,
/// so the exposures that alone meet the requirement form a suffix [a, m−1], and those that do
/// not saturate (with headroom) form a prefix [0, b]; both ends come from closed-form
/// thresholds and a binary search (O(log m) per pixel). The pixel is satisfied by any chosen
/// exposure in [a, b] (one exposure is conservative: merging more unsaturated frames only
/// lowers the variance). If a > b the pixel is unmet and gets [b, b] (best effort: its longest
/// unsaturated exposure); if even the shortest saturates it is unmet and gets [0, 0]. Pixels
/// reduce to the distinct intervals, in fact to minB[a] = the tightest right end per left end.
/// The minimum-cost set of points stabbing every interval is then solved exactly by a DP over
/// ladder points: f[k] = c_k + min f[j] over earlier chosen points j (or none) such that no
/// interval lies strictly between j and k; the last point must have no interval to its right.
/// O(pixels·log m + m²). If no pixel imposes anything, the bracket is the shortest exposure.
///
/// Throws InvalidInput (naming the field) for an empty, unsorted or non-positive ladder, a
/// cap below the shortest exposure, snr ≤ 0, headroom outside (0, 1], a negative floor, dark
/// rate or readout, or a non-physical noise model.
[[nodiscard]] Bracket meterBracket(std::span<const float> predictedRatesDnPerS,
                                   const ExposureLadder& ladder, const SensorNoiseModel& noise,
                                   const MeteringTarget& target);

/// Where one frame's well cannot bring pixels to their target (SNR ≈ √(well·headroom)),
/// repeats of one frame that the merge averages: the longest frame taken (≤ cap/8) that keeps
/// most of the short pixels unsaturated, as often as the 90th percentile of their variance
/// excess asks, at most 16 frames per step. shortRates: the short pixels' rates (DN/s);
/// varianceRatio: merged variance / required for each. Empty when nothing helps.
[[nodiscard]] std::vector<double> repeatFrames(const std::vector<float>& shortRates, std::vector<double> varianceRatio,
                                               const std::vector<double>& taken, const MeteringTarget& target,
                                               const SensorNoiseModel& noise);

/// The closed loop of a metered measurement: given the merge of the exposures `taken` so far
/// (per pixel its rate and variance, +inf where clipped), the exposures to add so that the
/// pixels still short of the target (clipped: rate unknown, at least 4× what saturates the
/// shortest frame; or σ more than 5 % above max(r, floor)/snr) meet it — a new metered bracket
/// from their rates, or, where every exposure it asks for is taken already, repeats
/// (repeatFrames). Empty when nothing is short, or nothing more helps (best effort).
[[nodiscard]] std::vector<double> closedLoopExposures(std::span<const float> ratesDnPerS,
                                                      std::span<const float> variancesDn2PerS2,
                                                      const std::vector<double>& taken, const ExposureLadder& ladder,
                                                      const SensorNoiseModel& noise, const MeteringTarget& target);

/// The highlight pass of a metered measurement whose target is met: the pixels brighter than
/// `thresholdDnPerS` whose σ is more than 5 % above r / target.snr (target.snr being the
/// highlight's, stricter than the step's) get repeats of one frame (repeatFrames) — a highlight
/// bin's error is what a PSNR against the peak counts. Empty when fewer than `minPixels` fall
/// short (one hot pixel costs no repeats) or nothing more helps. Clipped pixels (+inf variance)
/// are the closed loop's, not this pass'. Throws InvalidInput for mismatched sizes.
[[nodiscard]] std::vector<double> highlightExposures(std::span<const float> ratesDnPerS,
                                                     std::span<const float> variancesDn2PerS2,
                                                     const std::vector<double>& taken, double thresholdDnPerS,
                                                     const MeteringTarget& target, const SensorNoiseModel& noise,
                                                     std::size_t minPixels);

/// The paper's fixed bracket: every ladder exposure ≤ the cap, with its cost (pixelsUnmet 0:
/// not evaluated). Throws InvalidInput as meterBracket does for the ladder and cap.
[[nodiscard]] Bracket fixedBracket(const ExposureLadder& ladder, const MeteringTarget& target);

/// The minimum-cost interval-stabbing problem meterBracket solves, exposed for testing: points
/// 0..costs.size()−1 of positive cost, closed intervals [first, second] (first ≤ second <
/// costs.size()); returns the ascending indices of a cheapest set of points such that every
/// interval contains one. Empty intervals give an empty set. Throws InvalidInput for a bad
/// interval or a non-finite or negative cost.
[[nodiscard]] std::vector<std::size_t> minimumCostStabbing(
    std::span<const double> costs, std::span<const std::pair<std::size_t, std::size_t>> intervals);

}  // namespace brrdf
