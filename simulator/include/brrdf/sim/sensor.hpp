// sensor.hpp — the simulated camera sensor: electrons → Mono16 with every noise source.
#pragma once

#include <cstdint>
#include <span>

#include "brrdf/core/hdr.hpp"
#include "brrdf/core/spectral.hpp"

namespace brrdf::sim {

/// A cooled monochrome CCD read out into 16 bits. Defaults: a 14-bit-class sensor of the
/// paper's kind (Jenoptik ProgRes MFcool) — 1360×1024, full well 24 ke⁻ binned-down into the
/// 16-bit range by K = 2.5 DN/e⁻ would clip the ADC first, so K = 0.25 DN/e⁻ with a 240 ke⁻
/// well (a large-pixel camera) keeps both limits in view: the well fills at 60 000 DN above
/// black, the ADC at 65 535.
struct SensorConfig {
  int widthPx = 1360;
  int heightPx = 1024;
  double conversionGainDnPerElectron = 0.25;  ///< K
  double readNoiseDn = 2.4;                   ///< σ_read before quantization
  double darkCurrentEPerS = 2.0;              ///< cooled: a few e⁻/s
  double fullWellElectrons = 240000.0;
  double blackLevelDn = 100.0;
  double readoutS = 0.35;                     ///< frame readout time (rig time)
  /// Pixel response non-uniformity: each pixel's gain is 1 + prnuRms · z with z a fixed N(0, 1)
  /// per pixel (a hash of the pixel and prnuSeed: the same pattern in every frame and run).
  /// Off by default; a real CCD has 0.5–2 %.
  double prnuRms = 0.0;
  std::uint64_t prnuSeed = 0x5eed0f1a7f1e1dull;
  /// The lens' relative illumination falloff at the sensor's corner: gain × (1 − v (r/r_corner)²)
  /// with r from the image centre. Off by default; a lens wide open loses 5–30 %.
  double vignettingAtCorner = 0.0;
  /// Dark signal non-uniformity: each pixel's dark current is darkCurrentEPerS · max(0, 1 + dsnuRms · z)
  /// with z a fixed N(0, 1) per pixel (another hash of the pixel and prnuSeed). Off by default;
  /// a cooled CCD has 10–50 %.
  double dsnuRms = 0.0;
  /// Hot pixels: this fraction of the pixels (fixed by the same hash) carries an extra
  /// hotPixelDarkCurrentEPerS. Off by default; a CCD has 10⁻⁵–10⁻³ of them.
  double hotPixelFraction = 0.0;
  double hotPixelDarkCurrentEPerS = 2000.0;
  /// Warm-up over a night: the sensor's temperature rises warmUpKelvin · (1 − exp(−t / τ)) over
  /// rig time t (τ = warmUpTimeConstantS), the black level by blackLevelDnPerKelvin per kelvin
  /// and the dark current doubling every darkCurrentDoublingKelvin (silicon: ≈ 6–7 K). Dark
  /// frames taken hours before a light frame then no longer match it. Off by default
  /// (warmUpKelvin = 0).
  double warmUpKelvin = 0.0;
  double warmUpTimeConstantS = 1800.0;
  double blackLevelDnPerKelvin = 2.0;
  double darkCurrentDoublingKelvin = 6.3;
  /// Quantum efficiency vs wavelength (a front-illuminated CCD: low in the blue and UV).
  SampledSpectrum quantumEfficiency;

  /// The merge-side noise model matching this sensor: the read noise includes the 1/12 DN² of
  /// quantization, and the saturation threshold sits 5 % below full well (hdr.hpp explains).
  [[nodiscard]] SensorNoiseModel noiseModel() const;
  /// The relative response of pixel (x, y): PRNU × vignetting (1 everywhere when both are off).
  [[nodiscard]] double responseAt(int x, int y) const;
  /// Pixel (x, y)'s dark current at the sensor's starting temperature, e⁻/s: DSNU and hot pixels.
  [[nodiscard]] double darkCurrentAt(int x, int y) const;
  /// The sensor's temperature above its starting point after `rigTimeS` of rig time, K.
  [[nodiscard]] double temperatureRiseK(double rigTimeS) const;
  /// Whether any pixel differs from another in response or dark current (a fixed pattern).
  [[nodiscard]] bool hasFixedPattern() const;
  /// Throws std::invalid_argument naming the field for a non-physical value.
  void validate() const;
  /// The default QE curve (peak 0.6 near 550 nm, 0.25 at 400 nm, 0.1 at 360 nm).
  [[nodiscard]] static SampledSpectrum defaultQuantumEfficiency();
};

/// One exposure. `signalElectronsPerS` is the photo-electron rate per pixel (0 off the
/// sample); dark current is added here. Per pixel: electrons ~ Poisson(μ) with μ = (signal +
/// dark)·t (exact below 64 e⁻; above it the Gaussian with the same mean and variance, whose
/// error in any moment the merge uses is below the 16-bit quantization), clipped at full well,
/// then K·e⁻ + black + N(0, σ_read), rounded and clipped to [0, 65535]. The fixed pattern (PRNU,
/// vignetting, DSNU, hot pixels) and the warm-up at `rigTimeS` (the exposure's start on the rig
/// clock) enter the mean, the black level and the dark current.
/// Deterministic: the same seed and frameIndex give the same frame, whatever the thread.
void exposeFrame(std::span<const float> signalElectronsPerS, double exposureS,
                 const SensorConfig& sensor, std::uint64_t seed, std::uint64_t frameIndex,
                 std::span<std::uint16_t> out, double rigTimeS = 0.0);

}  // namespace brrdf::sim
