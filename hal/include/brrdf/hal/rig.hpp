// rig.hpp — one object that opens every device of a rig config and says which failed and why.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "brrdf/hal/devices.hpp"
#include "brrdf/hal/rig_config.hpp"

namespace brrdf::hal {

/// What opening (or probing) one device gave: its role, URI, and either a summary of what it
/// reported or the named error.
struct DeviceReport {
  std::string role;    ///< "turntable", "illumination filter", "detection filter", "LED wheel", "camera"
  std::string uri;
  bool ok = false;
  std::string detail;  ///< identity, range and state — or Error::what()
};

/// The rig's devices, each opened from its URI and held in its framework instance
/// (device_instance.hpp: state checks, one lock, logging, retries, re-open after a disconnect).
/// A device that failed to open stays null and its report says why; the others are usable
/// (a lab can fix the filter and keep the camera open).
class Rig {
public:
  /// Opens everything; never fails as a whole — read reports().
  static Rig open(const RigConfig& config);
  /// A rig of devices opened elsewhere (the simulator's in-process rig, a test double), each
  /// held in its framework instance as open() holds a driver — the same state checks, lock,
  /// logging and retries, so an engine cannot tell the two apart. `config` describes them (the
  /// engine reads geometry, LED slots, timeouts from it; its URIs are not opened). reports()
  /// come from each device's identity; a null device is reported as missing and stays null. A
  /// given device cannot be re-opened: after a kDisconnected its calls fail with kDisconnected.
  static Rig fromDevices(RigConfig config, std::unique_ptr<Turntable> turntable,
                         std::unique_ptr<TunableFilter> illuminationFilter,
                         std::unique_ptr<TunableFilter> detectionFilter, std::unique_ptr<LedWheel> ledWheel,
                         std::unique_ptr<Camera> camera);

  [[nodiscard]] bool allOpen() const;
  [[nodiscard]] const std::vector<DeviceReport>& reports() const { return reports_; }
  /// Asks every open device for its identity, range and state; updates and returns reports().
  const std::vector<DeviceReport>& probe();

  [[nodiscard]] Turntable* turntable() { return turntable_.get(); }
  [[nodiscard]] TunableFilter* illuminationFilter() { return illuminationFilter_.get(); }
  [[nodiscard]] TunableFilter* detectionFilter() { return detectionFilter_.get(); }
  [[nodiscard]] LedWheel* ledWheel() { return ledWheel_.get(); }
  [[nodiscard]] Camera* camera() { return camera_.get(); }
  [[nodiscard]] const RigConfig& config() const { return config_; }

private:
  RigConfig config_;
  std::unique_ptr<Turntable> turntable_;
  std::unique_ptr<TunableFilter> illuminationFilter_;
  std::unique_ptr<TunableFilter> detectionFilter_;
  std::unique_ptr<LedWheel> ledWheel_;
  std::unique_ptr<Camera> camera_;
  std::vector<DeviceReport> reports_;
};

/// Opens one device from its URI (the scheme decides the driver and transport).
Result<std::unique_ptr<Turntable>> openTurntable(const TurntableSection& section);
Result<std::unique_ptr<TunableFilter>> openTunableFilter(const FilterSection& section, const std::string& role);
Result<std::unique_ptr<LedWheel>> openLedWheel(const WheelSection& section);
Result<std::unique_ptr<Camera>> openCamera(const CameraSection& section);

}  // namespace brrdf::hal
