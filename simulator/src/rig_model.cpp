// rig_model.cpp — the device models on one clock, and a frame: the state at trigger time through
// the renderer, its exposure and readout booked on the clock.
#include "brrdf/sim/rig_model.hpp"

#include <algorithm>
#include <chrono>
#include <thread>

namespace brrdf::sim {

// RigTimeLedger (rig_time.cpp) configures its timing models with the same mapping: keep in step.
VariSpecConfig variSpecConfigFor(const TunableFilterConfig& optics, std::string serialNumber) {
  VariSpecConfig c;
  c.minNm = optics.minNm;
  c.maxNm = optics.maxNm;
  c.settleMinS = optics.settleMinS;
  c.settleMaxS = optics.settleMaxS;
  c.serialNumber = std::move(serialNumber);
  return c;
}

Fw102cConfig fw102cConfigFor(const WheelConfig& w) {
  Fw102cConfig c;
  c.positionCount = w.slotCount;
  c.initialPosition = w.openSlot;
  c.slotTimeFastS = w.slotMoveSFast;
  c.slotTimeSlowS = w.slotMoveSSlow;
  return c;
}

RigModel::RigModel(Material material, SimRigConfig config, std::uint64_t seed, ClockMode clockMode,
                   double timeScale)
    : config_(std::move(config)),
      clock_(clockMode, timeScale),
      turntable_(clock_, config_.turntable),
      illuminationFilter_(clock_, variSpecConfigFor(config_.illuminationFilter, kIlluminationFilterSerial)),
      detectionFilter_(clock_, variSpecConfigFor(config_.detectionFilter, kDetectionFilterSerial)),
      wheel_(clock_, fw102cConfigFor(config_.wheel)),
      renderer_(config_, std::move(material), seed) {}

void RigModel::setSphereDisplacementMm(const Eigen::Vector3d& displacementMm) {
  std::lock_guard lock(mountMutex_);
  sphereDisplacementMm_ = displacementMm;
}

Eigen::Vector3d RigModel::sphereDisplacementMm() const {
  std::lock_guard lock(mountMutex_);
  return sphereDisplacementMm_;
}

FrameState RigModel::frameState(double exposureUs, std::uint64_t frameIndex) const {
  FrameState s;
  s.sphereDisplacementMm = sphereDisplacementMm();
  s.betaDeg = turntable_.loadPositionDeg();  // the light is where the table is, not its encoder
  s.wheelSlot = wheel_.position();
  // While a filter settles its liquid crystals pass neither band cleanly; the model takes the
  // new band (clients wait for '>' before exposing, as the drivers must).
  s.illuminationNm = std::clamp(illuminationFilter_.wavelengthNm(), config_.illuminationFilter.minNm,
                                config_.illuminationFilter.maxNm);
  s.detectionNm = std::clamp(detectionFilter_.wavelengthNm(), config_.detectionFilter.minNm,
                             config_.detectionFilter.maxNm);
  s.exposureUs = exposureUs;
  s.frameIndex = frameIndex;
  return s;
}

void RigModel::exposeAndRender(double exposureUs, std::uint64_t frameIndex, std::span<std::uint16_t> out) {
  FrameState state = frameState(exposureUs, frameIndex);
  double readyS;
  {
    // One sensor: an exposure starts when the previous readout has ended.
    std::lock_guard lock(cameraMutex_);
    const double startS = std::max(clock_.nowS(), cameraBusyUntilS_);
    state.rigTimeS = startS;
    readyS = startS + exposureUs * 1e-6 + config_.sensor.readoutS;
    cameraBusyUntilS_ = readyS;
  }
  clock_.busyUntil(readyS);
  {
    VirtualClock::Freeze freeze(clock_);  // rendering is the simulator's time, not the rig's
    const auto renderStart = std::chrono::steady_clock::now();
    renderer_.render(state, out);
    renderWallNs_.fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::steady_clock::now() - renderStart)
                                .count());
    framesRendered_.fetch_add(1);
  }
  // Deliver when the rig would: after exposure and readout. On the GigE camera this runs on the
  // thread that also answers GVCP, so waits beyond a second (long exposures at low time scales)
  // are cut short — the frame comes early on the wall, but rig time still accounts the whole
  // exposure. A stepped clock waits no wall time and moves to readyS.
  const auto wait = clock_.wallDurationUntil(readyS);
  const auto held = std::min<VirtualClock::WallClock::duration>(wait, std::chrono::seconds(1));
  if (held > VirtualClock::WallClock::duration::zero()) {
    const auto waitStart = std::chrono::steady_clock::now();
    std::this_thread::sleep_for(held);
    waitWallNs_.fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(
                              std::chrono::steady_clock::now() - waitStart)
                              .count());
  }
}

}  // namespace brrdf::sim
