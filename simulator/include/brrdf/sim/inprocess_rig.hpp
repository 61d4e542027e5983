// inprocess_rig.hpp — the virtual rig in-process: the simulator's device models behind the HAL's
// device interfaces, on a stepped clock, without any server. A study or a test runs the very
// engine the daemon runs (hal::Rig::fromDevices) and gets the decisions, pixels and rig time it
// would get through brrdfd and `brrdf-sim --clock stepped` over the real protocols.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "brrdf/hal/devices.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_model.hpp"
#include "brrdf/sim/rig_time.hpp"
#include "brrdf/sim/turntable.hpp"

namespace brrdf::sim {

struct InProcessRigOptions {
  /// The turntable profile as the HAL drives it: the rig config's [turntable] speed_deg_per_s and
  /// accel_deg_per_s2 (the deceleration is the acceleration), sent in 0.01° units. Also what
  /// halRigConfig() reports, so RigTimeLedger(config, motion) charges the same moves.
  MotionProfile motion;
  std::string cameraSerial = "BRRDF-SIM-0001";  ///< as SimRigOptions::cameraSerial
  /// Mechanical faults of the stage from the start (none for a calibrated rig): a study's
  /// angle-error sweep sets offsetDeg — the table stands that far beyond every angle it is sent
  /// while its feedback reports the angle it was sent. Later: model().turntable().setFaults.
  TurntableFaults turntableFaults;
  /// The sample sphere off the turntable axis from the start (RigModel::setSphereDisplacementMm).
  Eigen::Vector3d sphereDisplacementMm = Eigen::Vector3d::Zero();
};

/// The simulator camera's ExposureTime bounds (simulator/data/brrdf-sim-camera.xml), µs.
inline constexpr double kCameraMinExposureUs = 10.0;
inline constexpr double kCameraMaxExposureUs = 60e6;
/// The exposure register at power-up (Aravis' fake camera, ARV_FAKE_CAMERA_EXPOSURE_TIME_US_DEFAULT).
inline constexpr double kCameraPowerUpExposureUs = 10000.0;
/// Sensor temperature the simulator's camera reports, °C.
inline constexpr double kCameraTemperatureC = -10.0;

/// The device models of a RigModel on a stepped clock, handed out as implementations of
/// hal::Turntable, hal::TunableFilter, hal::LedWheel and hal::Camera that call the models
/// directly with the semantics the protocol servers give the HAL drivers:
///   * turntable — angles, speed and acceleration go to the stage in 0.01° units as the Modbus
///     driver sends them; the driver's soft limits (the stage's software limits) refuse a
///     target before it moves; alarms are refused and reported as the driver reports them;
///     state().rigTimeMs carries the clock as register 0x0200 does;
///   * filters — opened as the VariSpec driver opens one (R1, I1 and its 1 s initialisation),
///     the range as V? reports it (2 decimals), targets sent as "W %.3f" to the model's own
///     protocol engine, the settle waited for, errors latched by the model read and cleared;
///   * wheel — "pos=N" to the FW102C model's engine, the prompt waited for at the move's end;
///     a stalled wheel gives kTimeout, as the driver's missing prompt does;
///   * camera — Mono16 at the sensor size, ExposureTime 10 µs…60 s kept in whole µs, frames
///     rendered by RigModel::exposeAndRender with frame indices 0, 1, 2 … since construction —
///     the GigE camera's FrameRequest sequence, so the same operations give bit-identical pixels
///     (and the frame ids the Aravis driver reports for them: 65401, 65402 … 65535, 1 …);
/// Every call observes its device on the clock first, as the servers do before every request
/// (VirtualClock::observe), so rig time advances exactly as through `brrdf-sim --clock stepped`.
/// Waits take no wall time: a driver's timeout cannot trip (a device that never finishes — a
/// stalled wheel — fails at once).
///
/// The devices refer to this rig: destroy them (or the hal::Rig holding them) first. Each
/// device, like its driver, takes one caller at a time (hal::Rig's instances serialize them);
/// devices of different kinds may be used from different threads.
class InProcessRig {
public:
  /// Throws std::invalid_argument for a motion profile the HAL would refuse (not ≥ 0.01 units)
  /// and RigConfigError for an invalid config.
  InProcessRig(Material material, SimRigConfig config, std::uint64_t seed, InProcessRigOptions options = {});
  ~InProcessRig();
  InProcessRig(const InProcessRig&) = delete;
  InProcessRig& operator=(const InProcessRig&) = delete;

  /// Each opens a device as its HAL driver opens the served one (costing the same rig time:
  /// a filter's I1 initialisation) and returns it; the results fit hal::Rig::fromDevices.
  [[nodiscard]] hal::Result<std::unique_ptr<hal::Turntable>> openTurntable();
  [[nodiscard]] hal::Result<std::unique_ptr<hal::TunableFilter>> openIlluminationFilter();
  [[nodiscard]] hal::Result<std::unique_ptr<hal::TunableFilter>> openDetectionFilter();
  [[nodiscard]] hal::Result<std::unique_ptr<hal::LedWheel>> openLedWheel();
  [[nodiscard]] hal::Result<std::unique_ptr<hal::Camera>> openCamera();

  /// The rig config that describes this rig to the HAL and the engine, as deploy/rig/sim.toml
  /// describes brrdf-sim: its geometry (the focal length at this sensor's resolution), the
  /// turntable's limits and motion profile, the open slot, the LEDs by slot (nominal = peak),
  /// the dark slot (the first slot holding no LED other than the open one; 0 if none), and
  /// "inprocess://…" URIs (nothing to open: Rig::open refuses the scheme).
  [[nodiscard]] hal::RigConfig halRigConfig() const;

  [[nodiscard]] RigModel& model() { return model_; }
  [[nodiscard]] const RigModel& model() const { return model_; }
  [[nodiscard]] VirtualClock& clock() { return model_.clock(); }
  [[nodiscard]] const InProcessRigOptions& options() const { return options_; }
  /// Frames the camera exposed since construction (the next frame's index).
  [[nodiscard]] std::uint64_t framesExposed() const;

  /// The camera's registers and frame counter: they outlive a camera opened from them, as the
  /// GigE camera's outlive a driver's connection.
  struct CameraState;

private:
  InProcessRigOptions options_;
  RigModel model_;
  std::unique_ptr<CameraState> camera_;
};

}  // namespace brrdf::sim
