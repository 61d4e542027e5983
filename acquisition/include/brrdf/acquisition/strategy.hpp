// strategy.hpp — what decides which steps a run takes: the strategy interface
// (AcquisitionStrategy; the enum Strategy names a plan's kind) and its
// implementations (FULL, PCA_STEERED, PCA_STEERED_METERED, OURS; CUSTOM runs its steps as given).
//
// The run engine owns the devices, the file and the step list; a strategy owns the science. The
// engine asks it for the steps known at the start, for each step's exposures (and, closed loop,
// for more while a step misses its target), and tells it every finished step; the strategy
// answers with its decisions and what to measure next. Everything a strategy decides follows
// from the merged images it was shown, in order: on a resume the engine restores it from the
// session's checkpoint (saveState / loadState) and shows it the steps in the file after that
// again, and it decides the same (decisions already journalled are not written twice).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/core/state_archive.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::acquisition {

/// A finished step as a strategy sees it.
struct MeasuredStep {
  const ExecStep& step;
  const HdrImage& hdr;          ///< merged rates (DN/s), flags
  const PairImage& image;       ///< calibrated, geometry-corrected f and its variance per pixel
  const AngleGeometry& geometry;
  const std::vector<double>& exposuresUs;  ///< the frames the step took, in order
  bool lastAtAngle = false;     ///< no further step is planned at this angle right now
};

/// Values of pairs not measured at an angle, reconstructed per pixel (the table stores them as
/// samples of their bins, marked reconstructed).
struct AngleReconstruction {
  std::vector<std::uint32_t> pixels;  ///< into the image
  Eigen::MatrixXf values;             ///< pixels × pairs (NaN where not reconstructed)
  std::vector<bool> measured;         ///< per pair: measured at this angle (not stored again)
};

/// What a strategy asks for after a step.
struct FollowUp {
  std::vector<std::string> decisions;     ///< journalled with the step, in order
  /// What the strategy cannot promise (a target no model meets, or one its evidence cannot show):
  /// each a WARNING notice of the session, so a run that falls short never reads as "stable".
  std::vector<std::string> warnings;
  std::vector<ExecStep> measureNext;      ///< inserted right after this step (indices renumbered)
  std::vector<ExecStep> measureLater;     ///< appended at the end of the plan
  /// Replaces every step planned after this one (a model that changed changes the pairs of the
  /// angles still to come). Applied before measureNext and measureLater.
  std::optional<std::vector<ExecStep>> planFromHere;
  std::optional<store::PcaRecord> pca;    ///< the model, written once when it is built
  std::optional<AngleReconstruction> reconstruction;
};

class AcquisitionStrategy {
public:
  virtual ~AcquisitionStrategy() = default;

  /// The measure steps known before anything is measured (the engine adds the dark series).
  [[nodiscard]] virtual std::vector<ExecStep> initialSteps() = 0;
  /// The exposures a step starts with. `darkRateDnPerS`: the sensor's dark current.
  [[nodiscard]] virtual std::vector<double> firstExposures(const ExecStep& step, double darkRateDnPerS) {
    (void)darkRateDnPerS;
    return step.exposuresUs;
  }
  /// Closed loop: more exposures for a step whose merge so far (`hdr`, of `taken`) misses its
  /// target; empty when it is done (or the target is out of reach: best effort).
  [[nodiscard]] virtual std::vector<double> moreExposures(const ExecStep& step, const std::vector<double>& taken,
                                                          const HdrImage& hdr, const AngleGeometry& geometry) {
    (void)step, (void)taken, (void)hdr, (void)geometry;
    return {};
  }
  /// The exposures a planned step is expected to take: what ETAs and re-estimates charge.
  [[nodiscard]] virtual std::vector<double> predictedExposures(const ExecStep& step) const { return step.exposuresUs; }
  /// The steps the strategy has not planned yet but expects to (a prediction, charged by the
  /// ETA after the planned steps): the PCA family's steered angles before its model is built.
  [[nodiscard]] virtual std::vector<ExecStep> predictedLaterSteps() const { return {}; }
  /// Whether predictedExposures / predictedLaterSteps may change with each finished step (the
  /// engine re-estimates after every step then; otherwise only when the steps change).
  [[nodiscard]] virtual bool predictionsLearn() const { return false; }
  /// A finished survey step (StepKind::kSurvey): its probe's merge, for metering only — nothing
  /// of it is binned, and it decides nothing.
  virtual void surveyed(const ExecStep& step, const HdrImage& hdr, const AngleGeometry& geometry) {
    (void)step, (void)hdr, (void)geometry;
  }
  /// A finished step: learn from it, say what follows.
  virtual FollowUp stepDone(const MeasuredStep& measured) = 0;
  /// After the last step: the run's summary decisions.
  [[nodiscard]] virtual std::vector<std::string> finish() { return {}; }

  /// Everything stepDone has learned, for a resume checkpoint: loadState on a strategy made from
  /// the same plan and config, after initialSteps, leaves it as if it had been shown the same
  /// steps again. Caches and what firstExposures / moreExposures set for the step at hand are
  /// left out (a replay from the file does not rebuild them either).
  virtual void saveState(StateWriter& out) const = 0;
  virtual void loadState(StateReader& in) = 0;
};

/// The strategy of a valid plan. `pairs` must be pairSetOf(plan.grid) and outlive it.
[[nodiscard]] std::unique_ptr<AcquisitionStrategy> makeStrategy(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config);

}  // namespace brrdf::acquisition
