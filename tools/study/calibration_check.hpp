// calibration_check.hpp — calibrate → capture → compare with the truth in sr⁻¹, in-process: the
// acquisition engine's CALIBRATION plan on the Spectralon, FULL captures calibrated with it, and
// their tables scored against the simulator's truth with the leaked reflection removed (no
// fitted scale). tests/study and `brrdf-study --calibration-sweep` both run it.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "brrdf/acquisition/plan.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::study {

/// The plan every case uses: these angles, every pair, the paper's fixed bracket.
struct EveryPairPlan {
  std::vector<double> anglesDeg{20, 50, 80};
  unsigned tableResolution = 16;
};

struct EveryPairCapture {
  std::vector<store::TableSlab> slabs;  ///< the session file's finished table
  std::vector<std::string> decisions;
  std::shared_ptr<const RadiometricCalibration> calibration;  ///< a CALIBRATION plan's fit
  std::uint64_t frames = 0;
};

/// Runs `strategy` (FULL or CALIBRATION) on `material` through the engine on the in-process rig.
/// The engine's rig config states both filters' leakage as `statedLeakage` (a datasheet value;
/// the simulated filters leak what `rig` says). Throws std::runtime_error unless the run ends DONE.
[[nodiscard]] EveryPairCapture captureEveryPair(acquisition::Strategy strategy, const sim::Material& material,
                                                const sim::SimRigConfig& rig, std::uint64_t seed,
                                                std::shared_ptr<const RadiometricCalibration> calibration, double statedLeakage,
                                                const EveryPairPlan& plan = {});

/// A table against the truth averaged over the pixels of each bin (sim::sampledTruth), over the
/// (pair, bin) entries measured with ≥ 8 samples.
struct TableError {
  double relRmse = 0.0;        ///< √(Σ (f − t)² / Σ t²)
  double worstDiagonal = 0.0;  ///< max |f/t − 1| over the diagonal pairs
  double offDiagonalZ = 0.0;   ///< RMS of (f − t) / σ_mean over the off-diagonal entries
  double offDiagonalRmsRel = 0.0;  ///< √(Σ_off (f − t)² / Σ_diag t²): the off-diagonal error against the diagonal's level
  std::size_t entries = 0;
};
[[nodiscard]] TableError tableError(const EveryPairCapture& capture, const sim::Material& material, const sim::SimRigConfig& rig,
                                    const EveryPairPlan& plan = {},
                                    sim::TruthCrosstalk truth = sim::TruthCrosstalk::kCrosstalkRemoved);

/// The rig of the calibration checks: 85×64 px (the sensor's aspect, so the principal point is
/// at the image centre where the engine assumes it) with both filters leaking `leakage`, and the
/// sensor's response non-uniformity and the lens' vignetting (sim::SensorConfig).
[[nodiscard]] sim::SimRigConfig calibrationCheckRig(double leakage, double prnuRms = 0.0, double vignettingAtCorner = 0.0);

}  // namespace brrdf::study
