// calibration.hpp — the calibration stage of the acquisition engine: the rig config's
// transmission curves as core's SpectralModel, the calibration target's certified reflectance,
// and the fit of a finished calibration table (a CALIBRATION plan on the target) into a
// radiometric calibration (core/calibration.hpp).
#pragma once

#include "brrdf/core/band.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf/store/calibration_file.hpp"

namespace brrdf::acquisition {

/// The grid band spectra are sampled on for calibration: 1 nm over the sensor's range, as the
/// simulator integrates.
[[nodiscard]] const WavelengthGrid& calibrationGrid();

/// The rig config's [spectral] section and LEDs as core's model. Throws InvalidInput naming
/// `[spectral]` when the rig config has none (the rig cannot be calibrated without it).
[[nodiscard]] SpectralModel spectralModelOf(const hal::RigConfig& rig);

/// The calibration target's certified reflectance ([calibration_target]: a table, or one value
/// flat over the sensor's range).
[[nodiscard]] SampledSpectrum targetReflectanceOf(const hal::CalibrationTargetSection& target);

/// Bins of the target's table that count for its reference figure: measured, ≥ this many samples.
inline constexpr std::uint32_t kCalibrationMinBinSamples = 8;

/// Fits the calibration from the finished table of a CALIBRATION plan: per pair the pooled mean
/// of the well-sampled bins (the target is Lambertian), then core's fitRadiometricCalibration
/// with the rig's transmission curves at a free leakage. Throws InvalidInput naming the pair
/// whose bins are all empty, or what the fit refuses.
[[nodiscard]] RadiometricCalibration calibrationFromTable(const BinnedTable& table, const PairSet& pairs, const hal::RigConfig& rig);

/// The calibration as its file stores it (the caller fills in provenance: time, session,
/// software, rig config digest, devices).
[[nodiscard]] store::CalibrationRecord recordOf(const RadiometricCalibration& calibration, const hal::CalibrationTargetSection& target);
/// The calibration a file holds; throws InvalidInput when its arrays do not fit together.
[[nodiscard]] RadiometricCalibration calibrationOf(const store::CalibrationRecord& record);

}  // namespace brrdf::acquisition
