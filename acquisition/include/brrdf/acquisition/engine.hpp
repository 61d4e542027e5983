// engine.hpp — the run engine: executes a session's steps on the HAL (move, select, tune, expose),
// merges and bins every step, and journals it to the session file before the next begins.
//
// One engine run is one stretch of a session's life on the run thread: it starts from the file
// (what is done is in /steps), re-homes the turntable and pushes every device setting, then
// works through the remaining steps until the plan is done, a pause or cancel is asked for, or a
// fault it cannot recover from turns up. It never stores a step it did not finish.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/sphere_check.hpp"
#include "brrdf/core/turntable_check.hpp"
#include "brrdf/hal/rig.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::acquisition {

/// Values of brrdf.v1.SessionState (the file's /states records use them too).
enum class SessionState : std::int32_t { kCreated = 1, kRunning = 2, kPaused = 3, kDone = 4, kFailed = 5, kCancelled = 6 };
[[nodiscard]] const char* toString(SessionState state);
[[nodiscard]] bool isTerminal(SessionState state);

enum class Severity : std::int32_t { kInfo = 1, kWarning = 2, kError = 3 };
[[nodiscard]] const char* toString(Severity severity);

struct NoticeEvent {
  Severity severity = Severity::kInfo;
  std::string device;   ///< "camera", "turntable", … , "store", "" for the engine
  std::string message;
  double rigTimeS = 0.0;
};

struct ProgressEvent {
  std::uint64_t stepsDone = 0;
  std::uint64_t stepsTotal = 0;
  double rigTimeSpentS = 0.0;
  double etaS = 0.0;
};

/// How the run thread reports; each callback may be called from the run thread only.
struct EngineListener {
  std::function<void(const ProgressEvent&)> progress;
  std::function<void(const NoticeEvent&)> notice;
  std::function<void(const std::string&)> decision;
  /// Every step measured in this run (not those replayed from the file): its calibrated image.
  std::function<void(const ExecStep&, const PairImage&)> measured;
  /// Every angle's reconstruction stored in this run: `deg` and the values per pixel.
  std::function<void(double, const AngleReconstruction&)> reconstructed;
  /// Every measurement of the turntable's angle from a step's image (the commanded angle, what
  /// the image says), before the verdict: the angle check's raw figures.
  std::function<void(double, const TurntableAngleEstimate&)> angleMeasured;
  /// Every measurement of where the sphere is from a step's image (the angle, the estimate).
  std::function<void(double, const SpherePositionEstimate&)> sphereMeasured;
};

/// Asked of a running engine from other threads; checked between frames and steps.
struct RunControl {
  std::atomic<bool> pause{false};
  std::atomic<bool> cancel{false};
};

enum class RunOutcome { kDone, kPaused, kFailed, kCancelled };
struct RunResult {
  RunOutcome outcome = RunOutcome::kFailed;
  std::string reason;  ///< why it paused / failed, in words, naming the device
  bool requested = false;  ///< kPaused because RunControl::pause was set (not a fault)
  /// A finished CALIBRATION plan: its fit (core/calibration.hpp), for the caller to keep.
  std::shared_ptr<const RadiometricCalibration> calibration = nullptr;
};

/// The rig's clock: the simulator's rig time (Modbus registers 0x0200–0x0201) when the turntable
/// reports one, else the host's monotonic clock. Never goes backwards.
class RigClock {
public:
  explicit RigClock(hal::Rig& rig);
  [[nodiscard]] double nowS();

private:
  hal::Rig& rig_;
  double lastS_ = 0.0;
  double hostOffsetS_ = -1.0;
};

/// The rig limits a plan is validated against: the rig config and what the devices reported.
[[nodiscard]] RigLimits rigLimitsOf(hal::Rig& rig, const EngineConfig& config);

class RunEngine {
public:
  RunEngine(hal::Rig& rig, const EngineConfig& config);

  /// Runs the remaining steps of the session in `writer`. `plan` is the session's plan.
  /// Never throws: every failure becomes a RunResult with its reason.
  RunResult run(store::SessionWriter& writer, const PlanSpec& plan, RunControl& control,
                const EngineListener& listener);

private:
  struct Run;
  hal::Rig& rig_;
  const EngineConfig& config_;
};

}  // namespace brrdf::acquisition
