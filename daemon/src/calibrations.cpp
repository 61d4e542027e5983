// calibrations.cpp — finding, hashing, loading and checking the daemon's calibration files.
#include "brrdf/daemon/calibrations.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iterator>

#include "brrdf/acquisition/calibration.hpp"

namespace brrdf::daemon {
namespace {

std::vector<std::uint8_t> readBytes(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw store::StoreError(file.string() + ": cannot open the calibration file");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Seconds since the epoch of "%Y-%m-%dT%H:%M:%SZ", or NaN.
double epochOf(const std::string& utc) {
  std::tm tm{};
  if (!strptime(utc.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm)) return std::nan("");
  return static_cast<double>(timegm(&tm));
}

const store::DeviceRecord* role(const std::vector<store::DeviceRecord>& devices, const std::string& name) {
  for (const store::DeviceRecord& d : devices)
    if (d.role == name) return &d;
  return nullptr;
}

}  // namespace

std::filesystem::path calibrationDir(const std::filesystem::path& storageDir) { return storageDir / "calibrations"; }

std::optional<LoadedCalibration> newestCalibration(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().extension() == ".h5") files.push_back(entry.path());
  if (files.empty()) return std::nullopt;
  std::sort(files.begin(), files.end());
  LoadedCalibration c;
  c.path = files.back();
  c.bytes = readBytes(c.path);
  c.sha256 = sha256Hex(c.bytes);
  c.record = store::readCalibrationFile(c.path);
  c.calibration = std::make_shared<const RadiometricCalibration>(acquisition::calibrationOf(c.record));
  return c;
}

LoadedCalibration calibrationFromBytes(const std::vector<std::uint8_t>& bytes, const std::string& recordedPath) {
  LoadedCalibration c;
  c.path = recordedPath;
  c.bytes = bytes;
  c.sha256 = sha256Hex(bytes);
  c.record = store::readCalibrationImage(bytes, "the session's copy of " + recordedPath);
  c.calibration = std::make_shared<const RadiometricCalibration>(acquisition::calibrationOf(c.record));
  return c;
}

std::vector<std::string> calibrationWarnings(const store::CalibrationRecord& record, const std::string& rigConfigToml,
                                             const std::vector<store::DeviceRecord>& devices, double maxAgeDays,
                                             const std::string& nowUtc) {
  std::vector<std::string> out;
  const double ageDays = (epochOf(nowUtc) - epochOf(record.createdUtc)) / 86400.0;
  if (std::isfinite(ageDays) && ageDays > maxAgeDays) {
    char text[64];
    std::snprintf(text, sizeof text, "%.1f", ageDays);
    out.push_back("calibration " + record.sessionId + " is " + text + " days old (made " + record.createdUtc + ", now " + nowUtc +
                  "; calibration.max_age_days = " + std::to_string(static_cast<int>(maxAgeDays)) + "): calibrate again");
  }
  const std::string digest = sha256Hex(rigConfigToml);
  if (record.rigConfigSha256 != digest)
    out.push_back("calibration " + record.sessionId + " was made with another rig config (SHA-256 " + record.rigConfigSha256.substr(0, 12) +
                  "…, this daemon's is " + digest.substr(0, 12) + "…): calibrate again after changing the rig");
  // The calibration found the light elsewhere than its rig config said: until the config is
  // corrected (another digest, warned above) and the rig calibrated again, directions are off.
  if (const std::optional<store::LightPositionRecord>& l = record.lightPosition;
      l && record.rigConfigSha256 == digest && (l->elevationVerdict == "off" || l->distanceVerdict == "off")) {
    char text[320];
    std::snprintf(text, sizeof text,
                  "calibration %s found the light at elevation %.2f° ± %.2f° and %.0f ± %.0f mm from the sphere, the rig config "
                  "(unchanged since) says %.2f° and %.0f mm: the table's incident directions are off by as much — correct "
                  "[geometry] light_elevation_deg / light_distance_mm and calibrate again",
                  record.sessionId.c_str(), l->elevationDeg, l->elevationSigmaDeg, l->distanceMm, l->distanceSigmaMm,
                  l->configuredElevationDeg, l->configuredDistanceMm);
    out.push_back(text);
  }
  if (const std::optional<std::string> w =
          crosstalkWarning(record.crosstalkResidualSigma, record.crosstalkPairsUsed, "calibration " + record.sessionId))
    out.push_back(*w);
  for (const store::DeviceRecord& then : record.devices) {
    const store::DeviceRecord* now = role(devices, then.role);
    if (now && now->serial != then.serial)
      out.push_back("calibration " + record.sessionId + " was made with " + then.role + " serial \"" + then.serial + "\", the rig now has \"" +
                    now->serial + "\": calibrate again after changing a device");
  }
  return out;
}

}  // namespace brrdf::daemon
