// angle_check.hpp — the run engine's turntable-angle check against injected stage faults,
// in-process over seeds: does a slipped angle get found, re-homed and measured again, how close
// is the measured error to the injected one, and does a clean rig raise false alarms?
// tests/study and `brrdf-study --angle-check` both run it.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "brrdf/acquisition/engine.hpp"
#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/core/turntable_check.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/turntable.hpp"

namespace brrdf::study {

/// The plan of every run: FULL at these angles over a few bright pairs of fluorescent-orange
/// (600–620 nm excitation, 600–640 nm emission), table 8³.
struct AngleCheckPlan {
  std::vector<double> anglesDeg{20, 50, 80, 120};
  acquisition::GridSpec grid{600, 620, 20, 600, 640, 20};
};

struct AngleCheckRun {
  acquisition::RunOutcome outcome = acquisition::RunOutcome::kFailed;
  std::string reason;
  /// Every measurement the engine made: (commanded angle, what the image said), in order.
  std::vector<std::pair<double, TurntableAngleEstimate>> measurements;
  std::vector<std::string> turntableWarnings;  ///< the engine's WARNING notices naming the turntable
  std::vector<std::string> decisions;
};

/// One FULL run of `plan` on `material` with the stage's `faults` from the start; `estimator`
/// (optional) replaces the engine's angle estimator (acquisition::EngineConfig).
[[nodiscard]] AngleCheckRun runAngleCheck(const sim::Material& material, const sim::SimRigConfig& rig, std::uint64_t seed,
                                          const sim::TurntableFaults& faults, const AngleCheckPlan& plan = {},
                                          decltype(acquisition::EngineConfig::turntableAngleEstimator) estimator = {});

/// The rig of the angle checks: 170×128 px (the sensor's aspect: the principal point where the
/// engine assumes it), the simulator's other defaults.
[[nodiscard]] sim::SimRigConfig angleCheckRig();

}  // namespace brrdf::study
