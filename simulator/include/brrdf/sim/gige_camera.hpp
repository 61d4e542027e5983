// gige_camera.hpp — the rig camera served as a real GigE Vision device (our GVCP/GVSP server on
// Aravis' fake-camera register model).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

namespace brrdf::sim {

/// What the camera asks the renderer for: one frame, at the exposure the client set.
struct FrameRequest {
  int widthPx = 0;
  int heightPx = 0;
  double exposureUs = 0.0;       ///< the client's ExposureTime (the device keeps whole µs)
  std::uint64_t frameIndex = 0;  ///< 0, 1, 2 … per exposed frame since construction (drops included)
};

/// Fills widthPx × heightPx Mono16 pixels (row-major, no padding) for the request.
/// Thread context: called on the camera's serving thread, which also answers GVCP — a slow
/// renderer stalls the camera's control channel for as long as it runs (see docs/sim-camera.md).
using FrameRenderer = std::function<void(const FrameRequest&, std::span<std::uint16_t> pixels)>;

struct GigeCameraOptions {
  /// Interface to serve on, by name ("lo") or IPv4 address ("127.0.0.1"). GVCP binds UDP port
  /// 3956 on that address, so there is one camera per address on a host.
  std::string interfaceName = "lo";
  /// Device serial number, < 16 characters (the GigE Vision bootstrap field is 16 bytes).
  std::string serialNumber = "BRRDF-SIM-0001";
  int widthPx = 1360;   ///< sensor width, also the default Width
  int heightPx = 1024;  ///< sensor height, also the default Height
  /// GenICam description to serve; empty = the built-in one (Mono16, ExposureTime µs,
  /// software trigger, DeviceTemperature). A replacement must keep the built-in register map.
  std::string genicamFile;
};

/// A GigE Vision camera on a local address: discovery, GVCP register access (gvcp.hpp,
/// validated) and GVSP streaming served by our own thread on Aravis' ArvFakeCamera (registers,
/// GenICam XML, frame clock), so any Aravis client (the daemon's driver, arv-tool-0.8,
/// arv-camera-test-0.8) talks to it as to a lab camera. Pixels come from
/// the FrameRenderer at the moment the camera exposes (a software trigger, or each free-run
/// period). Faults (drops, late frames, disconnect) are injected on demand.
///
/// All member functions are thread-safe. Non-copyable; movable.
class GigeCamera {
public:
  /// Starts serving. Throws std::runtime_error naming what failed (unknown interface,
  /// GVCP port already taken by another camera on that address, bad options, Aravis refusal).
  GigeCamera(GigeCameraOptions options, FrameRenderer renderer);
  ~GigeCamera();
  GigeCamera(GigeCamera&&) noexcept;
  GigeCamera& operator=(GigeCamera&&) noexcept;
  GigeCamera(const GigeCamera&) = delete;
  GigeCamera& operator=(const GigeCamera&) = delete;

  /// True while the camera answers GVCP (false between disconnect() and reconnect()).
  [[nodiscard]] bool running() const;
  /// The id Aravis lists for it (arv_get_device_id, arv-tool-0.8): "<vendor>-<model>-<serial>".
  [[nodiscard]] std::string deviceId() const;
  /// The IPv4 address it serves on, e.g. "127.0.0.1" (also accepted by arv_open_device).
  [[nodiscard]] std::string address() const;

  // Faults.
  /// The next n exposed frames are rendered but never sent (no GVSP packet leaves).
  void dropNextFrames(int n);
  /// Cancels pending drops and the frame delay (dropNextFrames adds up; this resets).
  void clearFaults();
  /// Every following frame leaves `extra` late (0 = on time). At most maxFrameDelay: the
  /// camera holds its single serving thread while a frame waits, so GVCP stalls too, and a longer
  /// stall would outlast the 3 s heartbeat. Throws std::invalid_argument beyond it.
  void delayFrames(std::chrono::milliseconds extra);
  static constexpr std::chrono::milliseconds maxFrameDelay{2000};
  /// The link goes down: GVCP and GVSP stop (sockets closed, port 3956 freed); the camera
  /// keeps its settings (ROI, pixel format, exposure, trigger) but loses its controller and
  /// its stream, as after a cable pull outlasting the heartbeat. No effect if already down.
  void disconnect();
  /// The link comes back with the kept settings, acquisition stopped, no controller.
  /// Throws std::runtime_error if the address cannot be served again. No effect if up.
  void reconnect();

  /// Frames handed to the GVSP sender since construction (dropped frames not counted).
  [[nodiscard]] std::uint64_t framesSent() const;
  /// Frames exposed (renderer called) since construction, dropped ones included.
  [[nodiscard]] std::uint64_t framesExposed() const;

  /// What DeviceTemperature reads, °C (a cooled sensor: −10 °C by default).
  void setDeviceTemperatureC(double celsius);

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace brrdf::sim
