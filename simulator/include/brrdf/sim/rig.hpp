// rig.hpp — the assembled virtual rig: one clock, four devices, their servers, the renderer.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_model.hpp"
#include "brrdf/sim/turntable.hpp"
#include "brrdf/sim/varispec.hpp"

namespace brrdf::sim {

class AsciiServer;
class GigeCamera;
class ModbusServer;

struct SimRigOptions {
  SimRigConfig config = SimRigConfig::defaults();
  /// Scaled: rig time off the wall at timeScale× while busy; stepped: only by declared device
  /// activity, reproducible to the bit (clock.hpp; brrdf-sim --clock).
  ClockMode clockMode = ClockMode::kScaled;
  double timeScale = 1.0;      ///< ClockMode::kScaled only
  std::uint64_t seed = 1;
  bool serveTcp = true;        ///< Modbus TCP, the three ASCII devices, the control socket
  bool servePtys = true;       ///< Modbus RTU and the ASCII devices on ptys as well
  bool serveCamera = true;     ///< the GigE Vision camera (one per address on a host)
  std::uint16_t controlPort = 7199;  ///< line-based control socket (status, faults); 0 = any
  bool anyPorts = false;       ///< ignore the config's ports and take free ones (tests)
  std::string cameraSerial = "BRRDF-SIM-0001";
};

/// Where the devices are served (0 / empty where not served).
struct SimRigEndpoints {
  std::uint16_t modbusTcp = 0, illuminationFilterTcp = 0, detectionFilterTcp = 0, wheelTcp = 0,
                controlTcp = 0;
  std::string modbusRtu, illuminationFilterPty, detectionFilterPty, wheelPty;
  std::string cameraId, cameraAddress;
};

/// The virtual rig: a RigModel (devices on one rig clock and one state; the camera renders the
/// material from the state at trigger time: β from the turntable's feedback position, the wheel
/// slot, both filters' wavelengths) served over the real protocols. Construction starts every
/// server; destruction stops them. On a stepped clock every server observes its device before it
/// serves a request (VirtualClock::observe), so a client that polls sees each activity done.
class SimRig {
public:
  SimRig(Material material, SimRigOptions options);
  ~SimRig();
  SimRig(const SimRig&) = delete;
  SimRig& operator=(const SimRig&) = delete;

  [[nodiscard]] VirtualClock& clock() { return model_.clock(); }
  [[nodiscard]] Turntable& turntable() { return model_.turntable(); }
  [[nodiscard]] VariSpec& illuminationFilter() { return model_.illuminationFilter(); }
  [[nodiscard]] VariSpec& detectionFilter() { return model_.detectionFilter(); }
  [[nodiscard]] Fw102c& wheel() { return model_.wheel(); }
  [[nodiscard]] const Renderer& renderer() const { return model_.renderer(); }
  [[nodiscard]] RigModel& model() { return model_; }
  [[nodiscard]] ModbusServer* modbus() { return modbus_.get(); }
  [[nodiscard]] GigeCamera* camera() { return camera_.get(); }

  /// The state a frame triggered now would be rendered from.
  [[nodiscard]] FrameState frameState(double exposureUs, std::uint64_t frameIndex) const;
  /// Renders one frame as the camera does, and accounts its exposure and readout on the clock
  /// (frames expose one after another: a new one starts when the previous readout ends).
  void exposeAndRender(double exposureUs, std::uint64_t frameIndex, std::span<std::uint16_t> out);

  [[nodiscard]] SimRigEndpoints endpointInfo() const;
  /// Where each device is served, one "name: address" per line (what brrdf-sim prints).
  [[nodiscard]] std::string endpoints() const;
  /// One line of key=value pairs: rig time, β, filters, wheel, alarms, frames.
  [[nodiscard]] std::string statusLine() const;
  /// Executes a control-socket command ("status", "fault …", "help"); returns the reply line.
  [[nodiscard]] std::string control(std::string_view command);

private:
  SimRigOptions options_;
  RigModel model_;
  std::unique_ptr<ModbusServer> modbus_;
  std::unique_ptr<AsciiServer> illuminationServer_;
  std::unique_ptr<AsciiServer> detectionServer_;
  std::unique_ptr<AsciiServer> wheelServer_;
  std::unique_ptr<AsciiServer> controlServer_;
  std::unique_ptr<GigeCamera> camera_;
};

}  // namespace brrdf::sim
