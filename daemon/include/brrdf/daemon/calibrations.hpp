// calibrations.hpp — the daemon's calibration files: where they live (<storage>/calibrations/,
// one per finished CALIBRATION session, named by its id), which one a new session uses (the
// newest), what about it deserves a warning (age, another rig config, other devices), and the
// SHA-256 every session records of it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "brrdf/core/calibration.hpp"
#include "brrdf/daemon/digest.hpp"
#include "brrdf/store/calibration_file.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::daemon {

/// Where a daemon keeps its calibration files.
[[nodiscard]] std::filesystem::path calibrationDir(const std::filesystem::path& storageDir);

/// A calibration as a session uses it.
struct LoadedCalibration {
  std::filesystem::path path;
  std::string sha256;
  std::vector<std::uint8_t> bytes;  ///< the file, to be copied into the session file
  store::CalibrationRecord record;
  std::shared_ptr<const RadiometricCalibration> calibration;
};

/// The newest calibration file of `dir` (file names are session ids, which sort by creation),
/// or nullopt when there is none. Throws store::StoreError for one that cannot be read.
[[nodiscard]] std::optional<LoadedCalibration> newestCalibration(const std::filesystem::path& dir);
/// A calibration from its bytes (a session file's copy); throws store::StoreError.
[[nodiscard]] LoadedCalibration calibrationFromBytes(const std::vector<std::uint8_t>& bytes, const std::string& recordedPath);

/// What a session should be warned of about the calibration it uses: older than `maxAgeDays`
/// (by its created_utc against `nowUtc`), made with another rig config (digest), or with other
/// device serials than `devices` — each message names both sides.
[[nodiscard]] std::vector<std::string> calibrationWarnings(const store::CalibrationRecord& record, const std::string& rigConfigToml,
                                                           const std::vector<store::DeviceRecord>& devices, double maxAgeDays,
                                                           const std::string& nowUtc);

}  // namespace brrdf::daemon
