// plan.hpp — measurement plans inside the daemon: built, validated, expanded into executable
// steps and estimated on the rig-time model. The structs mirror proto/brrdf/v1/plan.proto (the
// conversion lives at the gRPC edge); field paths in errors use the API's names.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "brrdf/core/spectral.hpp"
#include "brrdf/hal/rig_config.hpp"

namespace brrdf::acquisition {

/// Plan.Strategy (0 = STRATEGY_UNSPECIFIED, rejected by validation).
/// PCA_STEERED is the paper's method as published (fixed bracket, saturated PCA, greedy cond(P),
/// P⁺); PCA_STEERED_METERED the same with OURS' metering, so that a comparison can say how much
/// of a saving is metering and how much is the model.
/// kCalibration: every pair at every angle, like kFull, on the rig's calibration target; the
/// finished table is fitted into a radiometric calibration (core/calibration.hpp).
enum class Strategy { kUnspecified = 0, kFull = 1, kPcaSteered = 2, kOurs = 3, kCustom = 4, kPcaSteeredMetered = 5, kCalibration = 6 };
/// FULL and CALIBRATION: every pair at every angle of the plan.
[[nodiscard]] bool everyPairEveryAngle(Strategy strategy);
/// PCA_STEERED, PCA_STEERED_METERED and OURS: steps after the basis angles are decided at run time.
[[nodiscard]] bool adaptiveStrategy(Strategy strategy);
/// Bracket.Kind (0 = KIND_UNSPECIFIED, rejected by validation).
enum class BracketKind { kUnspecified = 0, kFixed = 1, kMetered = 2 };

struct BracketSpec {
  BracketKind kind = BracketKind::kUnspecified;
  std::vector<double> exposuresUs;  ///< ascending; METERED: the ladder the meter chooses from
  double snr = 0.0;                 ///< METERED only
  double floorFraction = 0.0;       ///< METERED only, in (0, 1]
  bool operator==(const BracketSpec&) const = default;
};

/// One CUSTOM step (PlanStep).
struct StepSpec {
  double turntableDeg = 0.0;
  WavelengthPair pair{0.0, 0.0};
  BracketSpec bracket;
  bool operator==(const StepSpec&) const = default;
};

/// PairGrid; the defaults are the paper's grids.
struct GridSpec {
  double excitationFirstNm = 380.0, excitationLastNm = 720.0, excitationStepNm = 20.0;
  double emissionFirstNm = 400.0, emissionLastNm = 720.0, emissionStepNm = 20.0;
  bool operator==(const GridSpec&) const = default;
};

/// Plan.
struct PlanSpec {
  Strategy strategy = Strategy::kUnspecified;
  std::vector<double> turntableDeg;
  std::vector<double> basisDeg;
  unsigned pairsPerAngle = 0;
  BracketSpec bracket;
  std::vector<StepSpec> steps;
  double targetRestDb = 0.0;
  double targetHighlightDb = 0.0;
  GridSpec grid;
  unsigned tableResolution = 0;  ///< 0: the daemon's default (kDefaultTableResolution)
  /// Measure without a calibration (the table stays uncalibrated, and says so); otherwise a
  /// session is refused while the daemon has none. A CALIBRATION plan needs none.
  bool uncalibrated = false;
  bool operator==(const PlanSpec&) const = default;
};

/// BuildPlanRequest (an unset bracket / grid is nullopt).
struct BuildRequest {
  Strategy strategy = Strategy::kUnspecified;
  double firstDeg = 0.0, lastDeg = 0.0, stepDeg = 0.0;
  std::vector<double> basisDeg;
  unsigned pairsPerAngle = 0;
  std::optional<BracketSpec> bracket;
  std::optional<GridSpec> grid;
  unsigned tableResolution = 0;
  bool uncalibrated = false;
};

/// What the rig can do (from the rig config and the devices at open).
struct RigLimits {
  double minDeg = 5.0, maxDeg = 170.0;
  double illuminationMinNm = 400.0, illuminationMaxNm = 720.0;
  double detectionMinNm = 400.0, detectionMaxNm = 720.0;
  double minExposureUs = 1.0, maxExposureUs = 16.384e6;
  std::vector<hal::LedSlot> leds;  ///< excitation below / beyond the illumination filter
  int openSlot = 1;                ///< the xenon path through the illumination filter
  int slotCount = 6;
  int darkSlot = 0;                ///< 0: the wheel has no opaque slot (no darks possible)
  std::size_t maxSteps = 100000;
  unsigned maxTableResolution = 128;
};

/// The rig-time model: how long each action takes (defaults = brrdf-sim's devices).
struct TimingModel {
  double speedDegPerS = 20.0, accelDegPerS2 = 40.0;  ///< symmetric trapezoid
  double filterSettleMinS = 0.05, filterSettleMaxS = 0.2;
  double filterSpanNm = 320.0;  ///< |Δλ| at which a re-tune costs filterSettleMaxS
  double wheelSlotS = 0.25;     ///< per slot, shortest way round
  double readoutS = 0.35;       ///< per frame, after its exposure
};

/// A field error: the field path in the API's names (e.g. "plan.turntable_deg[3]",
/// "plan.bracket.exposures_us[0]", "plan.steps[12].pair.emission_nm") and why, with the
/// offending value and the allowed range.
struct FieldError {
  std::string field;
  std::string message;
};

using PlanResult = std::variant<PlanSpec, FieldError>;

inline constexpr std::size_t kMaxAngles = 10000;
inline constexpr std::size_t kMaxExposuresPerBracket = 64;
/// N of the N³ table when a plan leaves table_resolution 0.
inline constexpr unsigned kDefaultTableResolution = 32;

/// The pair set of a grid spec (throws InvalidInput for an invalid grid, as core does).
[[nodiscard]] PairSet pairSetOf(const GridSpec& grid);

/// The paper's fixed bracket (ExposureLadder::paper(), 15 exposures 1 ms … 16.384 s).
[[nodiscard]] BracketSpec paperFixedBracket();
/// The default METERED bracket (OURS, PCA_STEERED_METERED): the paper's ladder, snr 350 at the
/// diffuse level on the display-referred curve, floor 1 % of it (docs/acquisition.md, "Metering").
[[nodiscard]] BracketSpec defaultMeteredBracket();

/// Checks every field; the first error wins, in the proto's field order (strategy,
/// turntable_deg, basis_deg, pairs_per_angle, bracket, steps, targets, grid, table_resolution),
/// then the whole-plan frame count, then the rig's dark slot ("rig.led_wheel.dark_slot").
/// Checks that need the pair set are skipped when the grid is invalid (the grid's own error
/// is then reported at its turn).
[[nodiscard]] std::optional<FieldError> validatePlan(const PlanSpec& plan, const RigLimits& rig);

/// Builds a plan from a request (fields "request.*" for the request's own errors), fills the
/// defaults, then validates the result (fields "plan.*").
[[nodiscard]] PlanResult buildPlan(const BuildRequest& request, const RigLimits& rig);

// ---- expansion ----------------------------------------------------------------------------

/// kSurvey: a METERED plan's first look at a pair — one probe frame at the first angle measured,
/// before any bracket there (every pair in turn): it meters the pair's first bracket on its own
/// rates, gives every floor the material's diffuse level from the start, and lets the ETA
/// predict every step of the angle. Its frame is stored; nothing of it is binned.
enum class StepKind { kDarkSeries, kMeasure, kSurvey };

/// A METERED plan's probe: the ladder's exposure nearest 16 ms (in log) — a frame that shows
/// every material here and clips only the highlight.
constexpr double kProbeUs = 16000.0;
[[nodiscard]] double probeExposureUs(std::span<const double> ladderUs);

struct ExecStep {
  std::uint64_t index = 0;
  StepKind kind = StepKind::kMeasure;
  double turntableDeg = 0.0;
  std::int32_t pairIndex = -1;  ///< into the plan's PairSet; −1 for the dark series
  std::vector<double> exposuresUs;  ///< darks: one frame each; METERED: the ladder
  bool basis = false;               ///< PCA_STEERED / OURS: a fully measured basis angle
  bool operator==(const ExecStep&) const = default;
  template <class Archive>
  void visitState(Archive& a) {
    a(index, kind, turntableDeg, pairIndex, exposuresUs, basis);
  }
};

/// The distinct exposure times of every bracket the plan uses, ascending (the dark series).
[[nodiscard]] std::vector<double> darkExposuresUs(const PlanSpec& plan);

/// The executable steps of a valid plan: step 0 is the dark series (at the first angle); a
/// METERED plan's probe survey (one kSurvey step per pair at the first angle it measures); then
/// FULL: every angle ascending × every pair in PairSet order; PCA_STEERED / OURS: the basis
/// angles only (all pairs, basis = true) — the run engine appends the rest with stepsForAngle;
/// CUSTOM: the steps in order. `pairs` must be pairSetOf(plan.grid).
[[nodiscard]] std::vector<ExecStep> expandPlan(const PlanSpec& plan, const PairSet& pairs);

/// One kMeasure step per pair at `deg`, indices from firstIndex, basis = false.
[[nodiscard]] std::vector<ExecStep> stepsForAngle(double deg, std::span<const std::int32_t> pairs,
                                                  const BracketSpec& bracket,
                                                  std::uint64_t firstIndex);

// ---- estimate -----------------------------------------------------------------------------

/// The device state the rig-time walk carries from step to step.
struct RigState {
  double turntableDeg = 0.0;
  double illuminationNm = 0.0;
  double detectionNm = 0.0;
  int wheelSlot = 1;
};

/// The default starting state: turntable at 0°, both filters at their minimum, the wheel on
/// the open slot.
[[nodiscard]] RigState defaultStart(const RigLimits& rig);

/// Symmetric-trapezoid move duration (as brrdf-sim's Turntable::trapezoidDurationS).
[[nodiscard]] double moveTimeS(double distanceDeg, const TimingModel& timing);
/// A filter re-tune by Δλ: settleMin + (settleMax − settleMin)·min(1, |Δλ|/span); 0 for Δλ = 0.
[[nodiscard]] double filterSettleS(double deltaNm, const TimingModel& timing);
/// Wheel move: wheelSlotS × the shortest distance round a slotCount-slot wheel.
[[nodiscard]] double wheelMoveS(int fromSlot, int toSlot, int slotCount, const TimingModel& timing);
/// The wheel slot that serves excitation at λi: the open slot inside the illumination filter's
/// range, else the LED with that nominal wavelength (±0.5 nm), else nullopt.
[[nodiscard]] std::optional<int> slotForExcitation(double excitationNm, const RigLimits& rig);

/// The rig time of one step from `state` (updated to the state after it): move (angles
/// rounded to 0.01° as the drive receives them), then the wheel, then the illumination filter
/// (xenon path only), then the detection filter, then each exposure + readout. The dark series:
/// the move, the wheel to the dark slot, every dark frame, the wheel back to the open slot.
/// Throws InvalidInput for a pair index outside `pairs` or an unreachable excitation.
[[nodiscard]] double stepTimeS(const ExecStep& step, RigState& state, const PairSet& pairs,
                               const RigLimits& rig, const TimingModel& timing);

struct PlanEstimate {
  double rigTimeS = 0.0;
  double exposureS = 0.0;  ///< Σ exposure times, dark frames included
  std::uint64_t frames = 0;  ///< light + dark frames
  std::uint64_t bytes = 0;
  std::uint64_t steps = 0;   ///< executable steps, the dark series included
  bool adaptive = false;
  std::vector<std::string> warnings;
};

/// Estimates a valid plan (validate first: throws InvalidInput for an invalid one) by walking
/// its executable steps as the rig would. PCA_STEERED: basis angles × all pairs, then the
/// other angles × the first k pairs (warning: the real pairs are chosen at run time). OURS:
/// the same with k = pairs_per_angle or an estimated 10 (warning: data-driven). METERED: every
/// ladder exposure (an upper bound, warned). Bytes = frames × W × H × 2 + pairs × N³ × 13 +
/// 64 KiB of metadata.
[[nodiscard]] PlanEstimate estimatePlan(const PlanSpec& plan, const RigLimits& rig,
                                        const TimingModel& timing, int frameWidthPx,
                                        int frameHeightPx);
[[nodiscard]] PlanEstimate estimatePlan(const PlanSpec& plan, const RigLimits& rig,
                                        const TimingModel& timing, int frameWidthPx,
                                        int frameHeightPx, const RigState& start);

}  // namespace brrdf::acquisition
