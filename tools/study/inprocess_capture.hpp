// inprocess_capture.hpp — a capture run by the acquisition engine, the very code brrdfd runs,
// against the simulator's model in-process: the simulator's device models behind the HAL's
// interfaces (sim::InProcessRig) on a stepped rig clock, into a session file of the same
// format. The same plan, material and seed give the decisions, pixels and rig time brrdfd gets
// from `brrdf-sim --clock stepped` over the real protocols.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "brrdf/acquisition/engine.hpp"
#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::study {

struct InProcessCapture {
  acquisition::RunResult result;
  std::filesystem::path file;
  std::vector<std::string> decisions;
  std::vector<store::StepRecord> steps;
  double rigTimeS = 0.0;       ///< Σ over the steps of (end − start) on the rig clock, as brrdfd reports it
  std::uint64_t frames = 0;    ///< light + dark
  double wallS = 0.0;
};

/// The engine's view of the simulated rig: `rig` (the HAL rig config, geometry included) and the
/// sensor / timing values of brrdf-sim's devices.
[[nodiscard]] acquisition::EngineConfig engineConfigFor(const sim::SimRigConfig& simConfig, const hal::RigConfig& rig);

/// Runs `plan` to its end (or a fault) on an in-process rig of `material` with `simConfig` and
/// `seed`, into a new session file `file` (replaced if it exists).
/// `listener` (optional) sees the run's steps as brrdfd's watchers would; its decision callback
/// is chained (the result's decisions are collected either way). `turntableFaults`: the stage's
/// mechanical faults from the start (sim::InProcessRigOptions).
[[nodiscard]] InProcessCapture captureInProcess(const sim::Material& material, const sim::SimRigConfig& simConfig,
                                                std::uint64_t seed, const acquisition::EngineConfig& engine,
                                                const acquisition::PlanSpec& plan, const std::filesystem::path& file,
                                                const acquisition::EngineListener& listener = {},
                                                const sim::TurntableFaults& turntableFaults = {});

/// The HAL rig config that describes the simulated rig of `simConfig` (sim::InProcessRig's).
[[nodiscard]] hal::RigConfig halRigConfigFor(const sim::Material& material, const sim::SimRigConfig& simConfig);

}  // namespace brrdf::study
