// calibration_file.hpp — a radiometric calibration as one small HDF5 file, written when a
// CALIBRATION session finishes and referenced (path + SHA-256) and copied by every session that
// uses it.
//
// Layout (docs/file-format.md):
//   /  attributes: format "brrdf-calibration", format_version 2, created_utc, session_id
//      (the calibration session), target_name, software_version, rig_config_sha256,
//      leakage, nominal_leakage, crosstalk_residual_sigma, crosstalk_pairs_used,
//      side_lobe_level, side_lobe_offset_fwhm, nominal_side_lobe_level (absent in older files: 0)
//   /pairs              (P, 2) float64 [excitation_nm, emission_nm]
//   /scale              (P) float64: table entry (DN/s per unit of the geometric factor) per sr⁻¹
//   /scale_variance     (P) float64
//   /diagonal_nm        (J) float64: the diagonal wavelengths the crosstalk reads
//   /crosstalk_inputs   (C) int64: the pair row each column of /crosstalk reads (format 2; format 1
//                       has none: its columns are the diagonal pairs of /diagonal_nm)
//   /crosstalk          (P, C) float64: f_p −= Σ_c crosstalk[p, c] · f[crosstalk_inputs[c]]
//   /target_reflectance (K, 2) float64 [nm, ρ]: the target's certified reflectance
//   /flat_field         (H, W) float32: the camera's relative response per pixel (format 2, when
//                       measured), attributes pixels, rms
//   /dark_offset_dn, /dark_rate_dn_per_s (H, W) float32: dark frame = offset + rate · t (format 2)
//   /light_position     group (absent: not measured), attributes: images, angles, elevation_deg,
//                       elevation_sigma_deg, distance_mm, distance_sigma_mm, cap_deg, cap_sigma_deg,
//                       configured_elevation_deg, configured_distance_mm, tolerance_deg,
//                       elevation_verdict, distance_verdict ("within" / "off" / "inconclusive")
//   /devices            scalar string: one line per device "role<TAB>model<TAB>serial<TAB>firmware"
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "brrdf/store/session_file.hpp"

namespace brrdf::store {

/// Where the calibration's images put the light, against the rig config (core LightPositionSummary).
struct LightPositionRecord {
  std::uint64_t images = 0, angles = 0;
  double elevationDeg = 0.0, elevationSigmaDeg = 0.0, distanceMm = 0.0, distanceSigmaMm = 0.0, capDeg = 0.0, capSigmaDeg = 0.0;
  double configuredElevationDeg = 0.0, configuredDistanceMm = 0.0, toleranceDeg = 0.0;
  std::string elevationVerdict, distanceVerdict;  ///< "within", "off", "inconclusive"
};

struct CalibrationRecord {
  std::string createdUtc;
  std::string sessionId;
  std::string targetName;
  std::string softwareVersion;
  std::string rigConfigSha256;   ///< of the rig config TOML the calibration ran with
  std::vector<DeviceRecord> devices;
  std::vector<double> excitationNm, emissionNm;
  std::vector<double> scale, scaleVariance;
  std::vector<double> diagonalNm;
  std::vector<double> crosstalk;  ///< P × C, row-major
  /// The pair row each column of `crosstalk` reads (C entries); empty: the diagonal pairs at
  /// diagonalNm (C = J, a format 1 file).
  std::vector<std::int64_t> crosstalkInputs;
  std::vector<std::pair<double, double>> targetReflectance;
  int flatWidthPx = 0, flatHeightPx = 0;  ///< of the three maps below (all empty: not measured)
  std::vector<float> flatField;           ///< H × W row-major, mean 1 over the pixels measured
  std::uint64_t flatPixels = 0;
  double flatRms = 0.0;
  std::vector<float> darkOffsetDn, darkRateDnPerS;  ///< H × W each
  double leakage = 0.0, nominalLeakage = 0.0, crosstalkResidualSigma = 0.0;
  double sideLobeLevel = 0.0, sideLobeOffsetFwhm = 0.0, nominalSideLobeLevel = 0.0;
  std::uint64_t crosstalkPairsUsed = 0;
  std::optional<LightPositionRecord> lightPosition;  ///< nullopt: not measured
};

/// Writes `record` to a new file (replacing `file`: written to a temporary name, then renamed,
/// so a reader never sees half a calibration). Throws StoreError naming the file; InvalidInput-
/// like inconsistencies (sizes that do not match) are StoreError too.
void writeCalibrationFile(const std::filesystem::path& file, const CalibrationRecord& record);
/// Reads a calibration file; StoreError names the file and what is missing or wrong.
[[nodiscard]] CalibrationRecord readCalibrationFile(const std::filesystem::path& file);
/// Reads a calibration from its bytes (a session file's /calibration/file copy) without touching
/// the disk; `name` names it in errors.
[[nodiscard]] CalibrationRecord readCalibrationImage(std::span<const std::uint8_t> bytes, const std::string& name);

}  // namespace brrdf::store
