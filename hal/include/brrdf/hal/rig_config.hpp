// rig_config.hpp — which devices a rig has, where they are, how to time them (TOML).
#pragma once

#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "brrdf/hal/result.hpp"

namespace brrdf::hal {

/// One LED on the wheel: the slot that gives excitation at a nominal wavelength.
struct LedSlot {
  int slot = 0;
  double nominalNm = 0.0;
  double fwhmNm = 12.0;        ///< emission width (datasheet), for the calibration's band model
  double relativePower = 1.0;  ///< spectral power at the peak relative to the source's
};

struct TurntableSection {
  std::string uri = "modbus-tcp://127.0.0.1:1502?unit=1";
  double speedDegPerS = 20.0;
  double accelDegPerS2 = 40.0;
  double minDeg = 5.0;
  double maxDeg = 170.0;
  double moveTimeoutS = 60.0;
  /// The run engine measures the angle from each new angle's first images (the terminator,
  /// core/turntable_check.hpp); a deviation beyond this is re-homed and measured again once,
  /// then pauses the session. 0 turns the check off.
  double angleToleranceDeg = 0.1;
};

struct FilterSection {
  std::string uri;
  double settleTimeoutS = 2.0;
};

struct WheelSection {
  std::string uri = "tcp://127.0.0.1:7103";
  int openSlot = 1;  ///< the empty slot: the xenon path through the illumination filter
  /// An opaque (blank) slot: the camera sees no light there, so dark frames are taken with the
  /// wheel on it. 0 = the wheel has none (no dark frames can be taken).
  int darkSlot = 0;
  std::vector<LedSlot> leds;
  double moveTimeoutS = 10.0;
};

struct CameraSection {
  std::string uri = "gige://127.0.0.1";
  double frameTimeoutS = 30.0;  ///< on top of the exposure time
};

/// The rig's measured geometry (what core's RigGeometry needs at every β): the sample sphere,
/// the camera's distance and focal length, the light source's distance and elevation.
/// Refined per session by the geometric calibration (sphere fit); these are the starting values.
struct GeometrySection {
  double sphereRadiusMm = 40.0;
  double cameraDistanceMm = 1000.0;  ///< camera pinhole to sphere centre
  double focalPx = 10000.0;          ///< at sensorWidthPx (the delivered width when 0)
  /// The sensor size focalPx and the principal point are given at; a camera read out smaller
  /// (binning, a reduced test rig) scales all three by its width over this. 0 = as delivered.
  int sensorWidthPx = 0;
  int sensorHeightPx = 0;
  /// Principal point at the sensor size, px (continuous coordinates); NaN = the sensor's centre.
  double principalXPx = std::numeric_limits<double>::quiet_NaN();
  double principalYPx = std::numeric_limits<double>::quiet_NaN();
  double lightDistanceMm = 1500.0;   ///< light source to sphere centre
  double lightElevationDeg = 0.0;    ///< above the turntable plane
  /// The run engine measures where the sphere is from each new angle's first images (its lit
  /// outline, core/sphere_check.hpp); when the per-pixel normals the config implies are turned
  /// by more than this from the measured ones the session pauses. 0 turns the check off.
  double sphereToleranceDeg = 0.1;
  /// A CALIBRATION plan measures where the light stands from the terminator in its diagonal
  /// images (core/turntable_check.hpp); an elevation, or a distance whose largest effect on the
  /// incident direction, off from this config by more than this is a warning. 0 turns it off.
  double lightToleranceDeg = 0.1;
};

/// A spectrum as a table of [nm, value] rows (ascending nm).
using SpectrumTable = std::vector<std::pair<double, double>>;

/// A tunable filter's pass band as its datasheet gives it: the range, the FWHM at both ends
/// (linear between), the peak transmission and the out-of-band floor (fraction of the peak).
struct FilterBandSection {
  double minNm = 400.0;
  double maxNm = 720.0;
  double fwhmAtMinNm = 10.0;
  double fwhmAtMaxNm = 20.0;
  double peakTransmission = 0.35;
  double leakage = 1e-4;
  /// The Lyot stack's secondary pass bands, if the datasheet shows them: each this fraction of
  /// the peak, this many FWHM either side (the calibration fits them when the reference needs).
  double sideLobeLevel = 0.0;
  double sideLobeOffsetFwhm = 2.0;
};

/// The transmission curves of the illumination and detection branch (paper §4.2: the spectral
/// scaling of the off-diagonal pairs comes from them and the Spectralon's diagonal). Optional:
/// without it a rig can capture uncalibrated but cannot be calibrated.
struct SpectralSection {
  bool given = false;  ///< the file has a [spectral] table
  FilterBandSection illuminationFilter;
  FilterBandSection detectionFilter;
  SpectrumTable source;    ///< relative spectral power at the sample; empty = flat
  SpectrumTable cameraQe;  ///< quantum efficiency; empty = flat
};

/// The reference the calibration plan measures: a sphere of the same size as the samples (the
/// only shape this rig's geometry images), its certified reflectance — one value, or a table.
struct CalibrationTargetSection {
  std::string name = "spectralon";
  double reflectance = 0.99;         ///< used when reflectanceSpectrum is empty
  SpectrumTable reflectanceSpectrum;  ///< [nm, ρ] rows from the target's certificate
};

/// The rig config: devices by URI (docs/architecture.md §4), the timeouts the drivers use, the wavelength ↔
/// LED slot table and the geometry. Every key is optional: the defaults are the simulator's.
struct RigConfig {
  GeometrySection geometry;
  TurntableSection turntable;
  FilterSection illuminationFilter{"tcp://127.0.0.1:7101", 2.0};
  FilterSection detectionFilter{"tcp://127.0.0.1:7102", 2.0};
  WheelSection ledWheel;
  CameraSection camera;
  SpectralSection spectral;
  CalibrationTargetSection calibrationTarget;

  /// The wheel slot for excitation at λi: the open slot when the illumination filter can
  /// provide λi (`filterMinNm` ≤ λi), else the LED whose nominal wavelength is λi (±0.5 nm).
  [[nodiscard]] Result<int> slotForExcitation(double excitationNm, double filterMinNm) const;
};

/// Parses a rig config; unknown keys, wrong types and impossible values are kConfig errors
/// naming the file, the key and the reason.
[[nodiscard]] Result<RigConfig> parseRigConfig(std::string_view toml, std::string_view sourceName);
[[nodiscard]] Result<RigConfig> loadRigConfig(const std::filesystem::path& file);

}  // namespace brrdf::hal
