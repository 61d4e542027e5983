// engine_config.hpp — what the run engine needs to know about the rig it drives: the rig config
// (devices, geometry, timeouts), the camera's noise model, the rig-time model, the retry policy,
// the table's default resolution and the free-disk floor. brrdfd's config extends it with what
// only a daemon has (listen addresses, auth, storage directory); a study fills it in itself.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>

#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/turntable_check.hpp"
#include "brrdf/hal/rig_config.hpp"

namespace brrdf::acquisition {

struct EngineConfig {
  hal::RigConfig rig;
  unsigned tableResolution = 32;             ///< N of the N³ table when a plan leaves it 0
  int retries = 2;                           ///< retries of a failed device call per step
  std::uint64_t minFreeBytes = 1ull << 30;   ///< pause a run when the session's disk has less
  SensorNoiseModel noise;                    ///< the camera's photon-transfer values
  TimingModel timing;                        ///< the rig-time model of estimates and ETAs
  /// The per-pair scale the pipeline divides by (empty: uncalibrated, 1). A study with a
  /// simulator's exactly known band normalisation sets it; a calibration session will.
  CalibrationHook calibration;
  /// A radiometric calibration (a calibration session's result, core/calibration.hpp): its
  /// per-pair scale replaces `calibration` (pairs matched by wavelength; a plan pair it lacks is
  /// an error), and when the plan measures the calibration's pair set the finished table's
  /// off-diagonal entries are corrected for the filters' crosstalk.
  std::shared_ptr<const RadiometricCalibration> radiometric;
  /// A resume from a checkpoint also replays the whole file and compares the two states byte
  /// for byte (a notice says which; the replay's is kept when they differ). Doubles the resume's
  /// time: for tests, and for a lab that doubts a checkpoint (brrdfd.toml storage.verify_resume).
  bool verifyResumeCheckpoint = false;
  /// A resume checkpoint once replaying the steps since the last one would take about this long
  /// (brrdfd.toml storage.resume_checkpoint_s); 0: after every step. A resume then costs reading
  /// the checkpoint and at most this much replay, whatever the session's length.
  double resumeCheckpointS = 0.5;
  /// How an image measures the turntable angle (empty: core's estimateTurntableAngle). A test
  /// puts its own here to drive the engine's check through cases a clean rig rarely shows.
  std::function<std::optional<TurntableAngleEstimate>(const RigGeometry&, std::span<const float> rate, std::span<const float> variance)>
      turntableAngleEstimator;
};

/// A timeout of the config (seconds) as the HAL takes it.
[[nodiscard]] inline std::chrono::milliseconds millisecondsOf(double seconds) {
  return std::chrono::milliseconds(static_cast<long>(seconds * 1000));
}
/// How long one frame of `exposureUs` may take to arrive: the exposure plus camera.frame_timeout_s.
[[nodiscard]] inline std::chrono::milliseconds frameTimeout(const hal::RigConfig& rig, double exposureUs) {
  return std::chrono::milliseconds(static_cast<long>(exposureUs / 1000.0 + rig.camera.frameTimeoutS * 1000));
}

}  // namespace brrdf::acquisition
