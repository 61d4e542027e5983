// band.hpp — tunable-filter pass bands: shape, peak transmission and out-of-band leakage.
#pragma once

#include <span>
#include <vector>

#include "brrdf/core/spectral.hpp"

namespace brrdf {

/// The transmission of a liquid-crystal (Lyot) tunable filter tuned to centreNm:
///   T(λ) = peak · [(1 − leakage) · (G(λ − c) + s · (G(λ − c − o) + G(λ − c + o))) + leakage]
/// with G(x) = exp(−4 ln2 x² / fwhm²), inside [blockingLoNm, blockingHiNm] and 0 outside. The
/// Gaussian main lobe stands for the stacked Lyot stages (VariSpec VIS: 10–20 nm FWHM, paper
/// §4.1); the constant floor is the finite blocking of the polarizers, which puts a little light
/// of every other wavelength into every band — the crosstalk that the Spectralon calibration
/// measures (paper §4.2). The side lobes (level s = sideLobeLevel of the peak, o =
/// sideLobeOffsetFwhm · fwhm either side; off by default) are the Lyot stack's secondary
/// transmission maxima: a neighbour band's light, 1–5 % of the peak in a real filter, which puts
/// a highlight into the off-diagonal pairs next to the diagonal.
struct FilterBand {
  double centreNm = 550.0;
  double fwhmNm = 15.0;
  double peakTransmission = 0.4;
  double leakage = 1e-3;          ///< floor as a fraction of the peak
  double sideLobeLevel = 0.0;     ///< each side lobe's height, as a fraction of the main lobe's
  double sideLobeOffsetFwhm = 2.0;///< the side lobes' distance from the centre, in FWHM
  double blockingLoNm = 360.0;    ///< range over which the floor applies (the sensor's range)
  double blockingHiNm = 830.0;

  /// Throws InvalidInput for fwhm ≤ 0, peak ∉ (0, 1], leakage ∉ [0, 1), side lobes ∉ [0, 0.2]
  /// or closer than 1 FWHM, an empty blocking range or a centre outside it.
  void validate() const;

  [[nodiscard]] double transmission(double wavelengthNm) const;
  /// ∫ T(λ) s(λ) dλ: the signal a flat-response detector behind this band sees from s.
  [[nodiscard]] double integrate(const SampledSpectrum& s) const;
  /// ∫ T(λ) dλ / peak — the width of a rectangular band passing the same energy.
  [[nodiscard]] double equivalentWidthNm() const;
  /// Fraction of the band's throughput (for a flat spectrum) outside centre ± fwhm: how much of
  /// what it passes is leakage rather than the band it is tuned to.
  [[nodiscard]] double outOfBandFraction() const;
  /// The transmission sampled every stepNm over the blocking range, as a spectrum.
  [[nodiscard]] SampledSpectrum sampled(double stepNm = 1.0) const;
};

/// ∫ Ta(λ) Tb(λ) dλ / ∫ Ta(λ)² dλ: how strongly band b responds to what band a passes,
/// relative to a itself (1 for identical bands, ≈ leakage for distant ones).
[[nodiscard]] double bandOverlap(const FilterBand& a, const FilterBand& b);

/// A tunable filter over its range: Lyot bands widen with wavelength (VariSpec VIS: ~10 nm FWHM
/// at 400 nm, ~20 nm at 720 nm, paper §4.1), so the FWHM is interpolated linearly between the
/// two ends; peak transmission and leakage floor are the same everywhere.
struct TunableFilterModel {
  double minNm = 400.0;
  double maxNm = 720.0;
  double fwhmAtMinNm = 10.0;
  double fwhmAtMaxNm = 20.0;
  double peakTransmission = 0.35;  ///< at band centre, polarizers included
  double leakage = 1e-4;           ///< out-of-band floor, fraction of peak (crosstalk; OD 4)
  double sideLobeLevel = 0.0;      ///< FilterBand's side lobes (off by default)
  double sideLobeOffsetFwhm = 2.0;

  /// The pass band when tuned to centreNm (throws InvalidInput outside the range).
  [[nodiscard]] FilterBand bandAt(double centreNm) const;
};

/// What a calibration fits of both filters' shape: the blocking floor and the side lobes
/// (FilterBand's fields of the same names), the same for the two filters.
struct BandShape {
  double leakage = 1e-4;
  double sideLobeLevel = 0.0;
  double sideLobeOffsetFwhm = 2.0;
};

/// A near-UV LED on the wheel: a Gaussian emission, bypassing the illumination filter.
struct LedModel {
  int slot = 2;
  double peakNm = 380.0;
  double fwhmNm = 12.0;
  double relativePower = 1.0;  ///< spectral power at the peak relative to the source's maximum region
};

/// The wheel slot that gives excitation at λi: `openSlot` inside the illumination filter's range,
/// else the LED peaking at λi (±0.5 nm), else −1. The one rule the simulator and the model share.
[[nodiscard]] int slotForExcitation(const TunableFilterModel& illuminationFilter, std::span<const LedModel> leds, int openSlot,
                                    double excitationNm);
/// The LED in `slot`, or nullptr (the open slot, an empty one).
[[nodiscard]] const LedModel* ledInSlot(std::span<const LedModel> leds, int slot);

/// The spectra a pair set is measured with: illumination[i] reaches the sample for excitation-grid
/// wavelength i (source × illumination band, or an LED); detection[o] is detection band × camera
/// QE for emission-grid wavelength o. Relative units: everything uses their ratios.
struct BandSet {
  std::vector<SampledSpectrum> illumination;
  std::vector<SampledSpectrum> detection;
};

/// What the rig's light passes through, as its transmission curves say (the simulator's rig, or
/// a lab's manufacturer data): the source, the two filters, the LEDs and the camera's QE. The
/// one place that turns them into per-pair spectra — the simulator renders with it, the
/// calibration scales with it.
struct SpectralModel {
  TunableFilterModel illuminationFilter;
  TunableFilterModel detectionFilter;
  SampledSpectrum source;    ///< relative spectral power at the sample (xenon); empty = flat 1
  SampledSpectrum cameraQe;  ///< quantum efficiency; empty = flat 1
  std::vector<LedModel> leds;
  int openSlot = 1;          ///< the wheel slot that lets the source through the illumination filter

  /// The open slot inside the illumination filter's range, else the LED peaking at λi (±0.5 nm),
  /// else −1.
  [[nodiscard]] int slotForExcitation(double excitationNm) const;
  [[nodiscard]] const LedModel* ledInSlot(int slot) const;
  /// I(λ) on `grid`: the source through the filter tuned to illuminationNm (open slot), the LED
  /// of the slot, or 0 everywhere (an empty slot).
  [[nodiscard]] SampledSpectrum illuminationSpectrum(int wheelSlot, double illuminationNm, const WavelengthGrid& grid) const;
  /// D(λ) on `grid`: the detection band × QE.
  [[nodiscard]] SampledSpectrum detectionSpectrum(double detectionNm, const WavelengthGrid& grid) const;
  /// One spectrum per excitation / emission wavelength of `pairs`. Throws InvalidInput naming
  /// a λi that neither the filter nor an LED provides, or a λo outside the detection filter.
  [[nodiscard]] BandSet bandSet(const PairSet& pairs, const WavelengthGrid& grid) const;
  /// The same rig with both filters' leakage set to `leakage`.
  [[nodiscard]] SpectralModel withLeakage(double leakage) const;
  /// The same rig with both filters' leakage and side lobes set to `shape`'s.
  [[nodiscard]] SpectralModel withBandShape(const BandShape& shape) const;
};

}  // namespace brrdf
