// ground_truth.hpp — a material's exact band-integrated BRRDF on core's pairs, bands and bins.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/band.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/sim/material.hpp"

namespace brrdf::sim {

/// The spectra a pair is measured with (core's, calibration.hpp): illumination[i] per excitation-
/// grid wavelength, detection[o] per emission-grid wavelength. Relative units: the truth divides
/// them out (see pairNormalisation).
using brrdf::BandSet;

/// How makeBandSet builds a BandSet: the rig's filters, source, QE and LEDs.
struct BandModel {
  FilterBand illuminationFilter;  ///< shape of every illumination band; centreNm is set per λi
  FilterBand detectionFilter;     ///< shape of every detection band; centreNm is set per λo
  SampledSpectrum source;         ///< lamp spectrum (xenon); empty = flat
  SampledSpectrum cameraQe;       ///< camera quantum efficiency; empty = flat
  double ledBelowNm = 400.0;      ///< λi below this come from the LED wheel, unfiltered
  double ledFwhmNm = 12.0;        ///< near-UV LED emission width (typical 10–15 nm)
};

/// A near-UV LED: a Gaussian of the given FWHM and unit peak, on materialGrid().
[[nodiscard]] SampledSpectrum ledSpectrum(double centreNm, double fwhmNm);

/// One illumination spectrum per excitation wavelength and one detection spectrum per emission
/// wavelength of `pairs`, all sampled on materialGrid(). Throws InvalidInput for invalid filters.
[[nodiscard]] BandSet makeBandSet(const PairSet& pairs, const BandModel& model = {});

/// N = ∫ I(λ) D(λ + shift) dλ: the signal of an ideal white that moves every photon by exactly
/// `shift` nm without loss, per 1/π. Trapezoid on materialGrid(), like Material::lobeResponses.
[[nodiscard]] double pairNormalisation(const SampledSpectrum& illumination,
                                       const SampledSpectrum& detection, double shiftNm);

/// The band-integrated BRRDF entry, sr⁻¹, for one direction pair and one pair of bands whose
/// nominal centres differ by shiftNm = λo − λi:
///     f = Σ_k g_k(ωi, ωo) c_k / N,  c_k = ∫∫ I(λi) K_k(λi, λo) D(λo) dλi dλo,
///     N = ∫ I(λ) D(λ + λo − λi) dλ.
/// For a wavelength-preserving white of reflectance ρ the diagonal (shift 0) is exactly ρ/π,
/// whatever the bands; its off-diagonal entries are ρ/π · ∫ I D / N, the crosstalk.
[[nodiscard]] double truthEntry(const Material& material, const Dirs& dirs,
                                const SampledSpectrum& illumination,
                                const SampledSpectrum& detection, double shiftNm);

/// What the truth of an off-diagonal pair holds of the wavelength-preserving lobes (body
/// reflection, coat): kAsMeasured keeps the light the bands' crosstalk leaks into the pair (what
/// an uncorrected capture sees); kCrosstalkRemoved drops it — the truth a crosstalk-corrected,
/// calibrated table is scored against (a non-fluorescent material is 0 off the diagonal there;
/// fluorescence keeps its band integral, leakage included).
enum class TruthCrosstalk : std::uint8_t { kAsMeasured, kCrosstalkRemoved };

/// A material's truth over a pair set: the band integrals are done once here (pairs × lobes),
/// so each direction pair costs one small matrix–vector product.
class GroundTruth {
public:
  /// Throws InvalidInput when `bands` does not match the grids of `pairs` or a pair's bands do
  /// not overlap at all (N = 0).
  GroundTruth(Material material, PairSet pairs, const BandSet& bands,
              TruthCrosstalk crosstalk = TruthCrosstalk::kAsMeasured);

  [[nodiscard]] const Material& material() const { return material_; }
  [[nodiscard]] const PairSet& pairs() const { return pairs_; }
  /// The bispectral sample (pairs.size() entries, PairSet order), sr⁻¹. Zero below the horizon.
  [[nodiscard]] Eigen::VectorXd sample(const Dirs& dirs) const;
  /// One entry of sample().
  [[nodiscard]] double entry(std::size_t pair, const Dirs& dirs) const;
  /// c_k / N per pair (rows) and lobe (columns): sample = responses · g.
  [[nodiscard]] const Eigen::MatrixXd& responses() const { return responses_; }
  /// N per pair.
  [[nodiscard]] const Eigen::VectorXd& normalisation() const { return normalisation_; }
  /// The truth at every bin centre of `binning`, one sample per bin (count 1, kMeasured). Bins
  /// whose centre puts ωi or ωo on or below the horizon stay kEmpty.
  [[nodiscard]] BinnedTable table(const AngularBinning& binning) const;

private:
  [[nodiscard]] Eigen::VectorXd angularFactors(const Dirs& dirs) const;

  Material material_;
  PairSet pairs_;
  Eigen::MatrixXd responses_;
  Eigen::VectorXd normalisation_;
};

/// The truth averaged over the directions a rig samples each bin with: every pixel of the sphere
/// the pipeline bins (lit, seen, inside the rim cut: core's computeBinIndexImage and
/// computeGeometricFactor) at every angle, as the engine bins them. value[pair][bin] in the
/// GroundTruth's pair order (0 where count is 0).
struct SampledTruth {
  std::vector<std::vector<float>> value;
  std::vector<std::uint32_t> count;  ///< pixels per bin over all angles
};
[[nodiscard]] SampledTruth sampledTruth(const GroundTruth& truth, const RigGeometry& geometry,
                                        std::span<const double> anglesDeg, const AngularBinning& binning);

/// GroundTruth(material, pairs, bands).sample(dirs): the 170-vector for one direction pair.
[[nodiscard]] Eigen::VectorXd truthSample(const Material& material, const Dirs& dirs,
                                          const PairSet& pairs, const BandSet& bands);

/// GroundTruth(material, pairs, bands).table(binning): the whole N³ table.
[[nodiscard]] BinnedTable truthTable(const Material& material, const PairSet& pairs,
                                     const AngularBinning& binning, const BandSet& bands);

}  // namespace brrdf::sim
