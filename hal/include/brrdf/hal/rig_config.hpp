// rig_config.hpp — which devices a rig has, where they are, how to time them (TOML).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "brrdf/hal/result.hpp"

namespace brrdf::hal {

/// One LED on the wheel: the slot that gives excitation at a nominal wavelength.
struct LedSlot {
  int slot = 0;
  double nominalNm = 0.0;
};

struct TurntableSection {
  std::string uri = "modbus-tcp://127.0.0.1:1502?unit=1";
  double speedDegPerS = 20.0;
  double accelDegPerS2 = 40.0;
  double minDeg = 5.0;
  double maxDeg = 170.0;
  double moveTimeoutS = 60.0;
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
  double focalPx = 10000.0;          ///< at the camera's full resolution
  double lightDistanceMm = 1500.0;   ///< light source to sphere centre
  double lightElevationDeg = 0.0;    ///< above the turntable plane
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

  /// The wheel slot for excitation at λi: the open slot when the illumination filter can
  /// provide λi (`filterMinNm` ≤ λi), else the LED whose nominal wavelength is λi (±0.5 nm).
  [[nodiscard]] Result<int> slotForExcitation(double excitationNm, double filterMinNm) const;
};

/// Parses a rig config; unknown keys, wrong types and impossible values are kConfig errors
/// naming the file, the key and the reason.
[[nodiscard]] Result<RigConfig> parseRigConfig(std::string_view toml, std::string_view sourceName);
[[nodiscard]] Result<RigConfig> loadRigConfig(const std::filesystem::path& file);

}  // namespace brrdf::hal
