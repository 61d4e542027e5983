// rig_model.hpp — the virtual rig without its servers: one clock, the four device models, the
// renderer, and the camera's frame booking. SimRig serves it over the real protocols;
// InProcessRig hands it to the HAL's interfaces directly. Both form frames here, so the same
// operations give the same pixels and the same rig time either way.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>

#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/turntable.hpp"
#include "brrdf/sim/varispec.hpp"

namespace brrdf::sim {

/// The VariSpec model of a rig-config filter (its range and settle times), with a serial number.
[[nodiscard]] VariSpecConfig variSpecConfigFor(const TunableFilterConfig& optics, std::string serialNumber);
/// The FW102C model of a rig-config wheel: slot count, the open slot at power-up, slot times.
[[nodiscard]] Fw102cConfig fw102cConfigFor(const WheelConfig& wheel);

/// Serial numbers the filters report in V? (illumination, detection).
inline constexpr const char* kIlluminationFilterSerial = "50001";
inline constexpr const char* kDetectionFilterSerial = "50002";

/// The devices share one rig clock and one state; a frame is rendered from the state at trigger
/// time: β from the turntable's feedback position, the wheel slot, both filters' wavelengths.
/// Thread-safe as its parts are (each model locks itself; frames are booked under one lock).
class RigModel {
public:
  /// `timeScale` is used by ClockMode::kScaled only (≥ 1; std::invalid_argument otherwise).
  RigModel(Material material, SimRigConfig config, std::uint64_t seed,
           ClockMode clockMode = ClockMode::kScaled, double timeScale = 1.0);
  RigModel(const RigModel&) = delete;
  RigModel& operator=(const RigModel&) = delete;

  [[nodiscard]] VirtualClock& clock() { return clock_; }
  [[nodiscard]] const VirtualClock& clock() const { return clock_; }
  [[nodiscard]] Turntable& turntable() { return turntable_; }
  [[nodiscard]] const Turntable& turntable() const { return turntable_; }
  [[nodiscard]] VariSpec& illuminationFilter() { return illuminationFilter_; }
  [[nodiscard]] const VariSpec& illuminationFilter() const { return illuminationFilter_; }
  [[nodiscard]] VariSpec& detectionFilter() { return detectionFilter_; }
  [[nodiscard]] const VariSpec& detectionFilter() const { return detectionFilter_; }
  [[nodiscard]] Fw102c& wheel() { return wheel_; }
  [[nodiscard]] const Fw102c& wheel() const { return wheel_; }
  [[nodiscard]] const Renderer& renderer() const { return renderer_; }
  [[nodiscard]] const SimRigConfig& config() const { return config_; }

  /// A sphere mounted off the turntable axis (FrameState::sphereDisplacementMm); zero cures it.
  void setSphereDisplacementMm(const Eigen::Vector3d& displacementMm);
  [[nodiscard]] Eigen::Vector3d sphereDisplacementMm() const;

  /// The state a frame triggered now would be rendered from.
  [[nodiscard]] FrameState frameState(double exposureUs, std::uint64_t frameIndex) const;
  /// Renders one frame as the camera does, and accounts its exposure and readout on the clock
  /// (frames expose one after another: a new one starts when the previous readout ends). Returns
  /// when the rig would deliver the frame: after exposure and readout — on a scaled clock at most
  /// one second of wall time later (the GigE camera answers GVCP on the same thread), on a
  /// stepped clock at once, the clock then at the readout's end.
  void exposeAndRender(double exposureUs, std::uint64_t frameIndex, std::span<std::uint16_t> out);

  /// Frames exposeAndRender rendered, and the wall seconds spent rendering them (the renderer
  /// alone) and waiting for their delivery time (the rig clock; 0 on a stepped clock) — the
  /// simulator's share of a capture's wall time (control socket `status`; deploy/run-campaign.sh).
  [[nodiscard]] std::uint64_t framesRendered() const { return framesRendered_.load(); }
  [[nodiscard]] double renderWallS() const { return static_cast<double>(renderWallNs_.load()) * 1e-9; }
  [[nodiscard]] double deliveryWaitWallS() const { return static_cast<double>(waitWallNs_.load()) * 1e-9; }

private:
  SimRigConfig config_;
  VirtualClock clock_;
  Turntable turntable_;
  VariSpec illuminationFilter_;
  VariSpec detectionFilter_;
  Fw102c wheel_;
  Renderer renderer_;
  mutable std::mutex mountMutex_;
  Eigen::Vector3d sphereDisplacementMm_ = Eigen::Vector3d::Zero();
  std::mutex cameraMutex_;
  double cameraBusyUntilS_ = 0.0;
  std::atomic<std::uint64_t> framesRendered_{0};
  std::atomic<std::int64_t> renderWallNs_{0};
  std::atomic<std::int64_t> waitWallNs_{0};
};

}  // namespace brrdf::sim
