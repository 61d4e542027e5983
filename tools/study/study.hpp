// study.hpp — the PCA study: the simulator's image formation → HDR merge → calibration → PCA →
// pair selection → reconstruction, scored against the simulator's ground truth, with every
// plan's rig time charged on the simulator's clock model (sim::RigTimeLedger).
//
// Everything runs in-process: no servers, no daemon. A StudyRig stands for one material on the
// virtual rig; the strategies (full, the paper's PCA-steered plan, ours, random) measure through
// it exactly as a run engine would — frame by frame, with dark frames, through HdrMerger — and
// return what they reconstructed at the evaluation angles together with their rig time.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/metrics.hpp"
#include "brrdf/core/pair_selection.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/reconstruction.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_time.hpp"

namespace brrdf::study {

/// The physical conditions of one run (what the stability sweeps vary).
struct StudyConditions {
  int widthPx = 170;               ///< camera read out at this resolution (full: 1360×1024)
  int heightPx = 128;
  double photonScale = 1.0;        ///< × the rig's electronsPerSPerUnit (light budget)
  double readNoiseDn = -1.0;       ///< < 0: the sensor's default
  double filterLeakage = -1.0;     ///< < 0: the rig's default (1e-4, OD 4); both filters
  double angleErrorDeg = 0.0;      ///< the turntable stands this far off the commanded angle
  std::uint64_t seed = 2010;
};

/// The sphere pixels at one turntable angle and their calibration.
struct AngleView {
  double betaDeg = 0.0;
  std::vector<std::uint32_t> pixels;  ///< frame indices of the sphere pixels above the horizon
  Eigen::VectorXd geometric;          ///< cosθi · (d₀/d)² per sphere pixel
  double medianGeometric = 0.0;       ///< its median (element size/2 in order): where floors sit
};

/// Calibrated bispectral samples at one angle: f (sr⁻¹) and its variance per sphere pixel
/// (rows) and wavelength pair (columns). Unmeasured or clipped entries have infinite variance.
struct AngleSamples {
  double betaDeg = 0.0;
  Eigen::MatrixXf f;
  Eigen::MatrixXf variance;
  std::vector<bool> measured;  ///< per pair
};

/// The per-pixel accuracy of an estimate against the truth at one angle.
struct Score {
  double psnrHighlightDb = 0.0;  ///< D65 rendering (linear sRGB), highlight = > ½ of the peak
  double psnrRestDb = 0.0;
  double deltaE = 0.0;           ///< mean CIEDE2000 of the D65 renderings over the sphere
  double residual = 0.0;         ///< residual energy over all 170 pairs and pixels
};
/// The mean of several scores (PSNR averaged in dB).
[[nodiscard]] Score meanScore(const std::vector<Score>& scores);

/// What to require of every metered (β, pair) measurement.
struct MeteringPolicy {
  double snr = 50.0;            ///< merged r/σ on pixels above the floor, at the basis angles
                                ///< (the steered pairs take the engine's SNR 400, floor 1.0)
  double floorFraction = 0.05;  ///< the floor, as a fraction of the material's diffuse level
};

/// One material on the virtual rig.
class StudyRig {
public:
  StudyRig(const sim::Material& material, const StudyConditions& conditions);

  [[nodiscard]] const PairSet& pairs() const { return pairs_; }
  [[nodiscard]] const sim::SimRigConfig& config() const { return config_; }
  [[nodiscard]] const SensorNoiseModel& noise() const { return noise_; }
  [[nodiscard]] const StudyConditions& conditions() const { return conditions_; }
  [[nodiscard]] const sim::Material& material() const { return material_; }

  [[nodiscard]] const AngleView& view(double betaDeg);
  /// The exact f at every sphere pixel and pair (noise-free image formation, calibrated),
  /// rendered once per angle: every plan is scored against it.
  [[nodiscard]] const Eigen::MatrixXf& truth(double betaDeg);
  /// The table bin of every sphere pixel of view(betaDeg) (binsOfView), computed once per angle
  /// and resolution: every plan's binned score uses it.
  [[nodiscard]] const std::vector<std::int32_t>& bins(double betaDeg, int resolution);
  /// The noise-free signal rate (DN/s) of a pair at the sphere pixels: the oracle's knowledge.
  [[nodiscard]] Eigen::VectorXf trueRate(double betaDeg, std::size_t pair);
  /// DN/s that f = 1 sr⁻¹ gives on a pixel of geometric factor 1 for this pair (the Spectralon
  /// calibration, known exactly here).
  [[nodiscard]] double calibration(std::size_t pair) const;
  [[nodiscard]] double darkRateDnPerS() const;

  /// Exposes and merges one pair at one angle with the given exposures (µs), writing column
  /// `pair` of `out` (which must be sized for the angle). Dark frames are rendered once per
  /// exposure time and reused. Returns the number of frames taken.
  std::size_t capture(double betaDeg, std::size_t pair, const std::vector<double>& exposuresUs,
                      AngleSamples& out);
  /// An empty AngleSamples for an angle (all unmeasured).
  [[nodiscard]] AngleSamples emptySamples(double betaDeg);

  /// Closed-loop metered capture: meters from `predictedRate` (DN/s per sphere pixel; empty =
  /// no prediction: a 16 ms probe frame first), captures, re-meters from what it measured for
  /// the pixels still short of the target (clipped or too noisy) and adds exposures until none
  /// is (at most 4 rounds). Returns the exposures used, in capture order.
  std::vector<double> captureMetered(double betaDeg, std::size_t pair, const Eigen::VectorXf& predictedRate,
                                     const MeteringTarget& target, AngleSamples& out);

  [[nodiscard]] std::uint64_t framesRendered() const { return frameIndex_; }

private:
  const std::vector<std::uint16_t>& dark(double exposureUs);
  [[nodiscard]] sim::FrameState stateFor(double betaDeg, std::size_t pair, double exposureUs) const;

  sim::Material material_;
  StudyConditions conditions_;
  sim::SimRigConfig config_;
  PairSet pairs_;
  SensorNoiseModel noise_;
  std::unique_ptr<sim::Renderer> renderer_;
  Eigen::VectorXd normalisation_;
  std::map<double, AngleView> views_;
  std::map<double, Eigen::MatrixXf> truths_;
  std::map<std::pair<double, int>, std::vector<std::int32_t>> bins_;
  std::map<double, std::vector<std::uint16_t>> darks_;
  std::uint64_t frameIndex_ = 0;
};

/// Scores an estimate (pixels × pairs) against the truth at one angle.
[[nodiscard]] Score scoreAngle(const AngleView& view, const Eigen::MatrixXf& truth,
                               const Eigen::MatrixXf& estimate, const Eigen::MatrixXd& renderWeights);
/// The PSNR of an estimate against a reference (the truth, or a measured table) on the display:
/// both rendered under D65 as scoreAngle does, exposed so the reference's brightest channel is
/// 1, sRGB-encoded (IEC 61966-2-1) and clamped to [0, 1] — the image a viewer sees, as the
/// paper's Fig. 10 PSNRs are — and split as scoreAngle splits (core psnrHighlightSplit, its
/// threshold the encoded ½ of the peak: the linear reference's highlight). Unquantized (an
/// 8-bit image would floor the rest's PSNR near 59 dB). Reference rows with a non-finite entry
/// are left out; a non-finite estimate shows black.
[[nodiscard]] HighlightPsnr displayPsnr(const AngleView& view, const Eigen::MatrixXf& reference,
                                        const Eigen::MatrixXf& estimate, const Eigen::MatrixXd& renderWeights);

/// The PSNR of an estimate against a reference on the binned table, per bin: both binned as the
/// pipeline bins the angle's pixels (core computeBinIndexImage, `resolution`³ Rusinkiewicz
/// bins; each bin's value the mean f of its pixels where both are finite), every (bin, pair)
/// one value in sr⁻¹ — what a user of the HDF5 table reads — the highlight the bins above ½ the
/// reference's brightest (core psnrHighlightSplit). `bins`: the angle's bin index per sphere
/// pixel of `view` (binsOfView). Throws std::invalid_argument when sizes differ or no bin holds
/// both.
[[nodiscard]] HighlightPsnr binnedPsnr(const std::vector<std::int32_t>& bins, const Eigen::MatrixXf& reference,
                                       const Eigen::MatrixXf& estimate);
/// The bin index (flat AngularBinning(resolution)) of every sphere pixel of `view` on `rig`'s
/// geometry at the view's angle (−1: not a valid sample).
[[nodiscard]] std::vector<std::int32_t> binsOfView(const RigGeometry& rig, const AngleView& view, int resolution);

// ---------------------------------------------------------------------------------------------
// Strategies

/// A plan's outcome: reconstructions at the evaluation angles and the rig time spent.
struct PlanResult {
  std::string strategy;
  std::string label;
  sim::RigTimeBreakdown rigTime;
  std::map<double, Eigen::MatrixXf> estimates;  ///< evaluation angle → pixels × pairs
  std::map<double, AngleSamples> measured;      ///< ours: what it measured at the evaluation angles
  std::vector<std::string> decisions;           ///< what the adaptive plan decided, and why
  std::vector<std::string> warnings;            ///< the strategy's WARNING notices (OURS: a target missed or unverified)
  std::string status = "stable";                ///< worst reconstruction status seen
  double conditionNumber = 0.0;                 ///< of the (last) design
  bool flagged = false;                         ///< an instability was detected …
  bool recovered = false;                       ///< … and measured around
  std::size_t pairsPerAngle = 0;
  std::size_t rank = 0;
  bool saturated = false;                       ///< the PCA's domain
  /// The engine's runs: (rig time spent, ETA) after every step, as brrdfctl shows them.
  std::vector<std::pair<double, double>> progress;
};

/// The plan's turntable angles and the data the fixed-bracket strategies share: every pair
/// measured with the paper's 15-exposure bracket at the basis and evaluation angles (measured
/// on demand, cached).
struct StudyPlan {
  std::vector<double> anglesDeg;       ///< every angle of the plan, ascending (5…150° by 5°)
  std::vector<double> basisAnglesDeg;  ///< fully measured angles (the paper: 0°, 70°, 150°)
  std::vector<double> evalAnglesDeg;   ///< non-basis angles scored against the truth
};
/// The paper's plan: 5…150° by 5° (the paper: 0…150°; the stage's lower limit is 5°), basis 5°,
/// 70°, 150° (the paper's 0°, 70°, 150°), scored at `evalAnglesDeg`.
[[nodiscard]] StudyPlan paperPlan(std::vector<double> evalAnglesDeg);

class FixedBracketData {
public:
  explicit FixedBracketData(StudyRig& rig) : rig_(rig) {}
  /// All 170 pairs at an angle with the paper's bracket.
  const AngleSamples& full(double betaDeg);
  /// Only the given pairs (a subset measurement, cached per pair).
  const AngleSamples& pairs(double betaDeg, const std::vector<std::size_t>& pairs);

private:
  StudyRig& rig_;
  std::map<double, AngleSamples> samples_;
};

/// Rig time of a plan that measures, at each angle, the given pairs with a fixed bracket.
[[nodiscard]] sim::RigTimeBreakdown fixedPlanRigTime(const StudyRig& rig, const StudyPlan& plan,
                                                     const std::vector<std::size_t>& pairsAtOtherAngles);

/// Accumulates a PCA over the pixels of some fully measured angles (saturated if given).
[[nodiscard]] CovarianceAccumulator accumulateSamples(const std::vector<const AngleSamples*>& angles,
                                                      const Saturation& saturation);
/// The saturation scale of a material: the median over the pixels of their mean diagonal f.
[[nodiscard]] double diffuseLevel(const std::vector<const AngleSamples*>& angles, const PairSet& pairs);

/// Reconstructs every pixel of an angle from the measured columns `pairs` of `measured`.
struct AngleReconstruction {
  Eigen::MatrixXf estimate;
  ReconstructionStatus status = ReconstructionStatus::kStable;
  double medianChi2PerDof = 0.0;
};
[[nodiscard]] AngleReconstruction reconstructAngle(const Reconstructor& reconstructor,
                                                   const AngleSamples& measured);

struct FullStrategy { };
[[nodiscard]] PlanResult runFull(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan);

/// The paper: basis from the fixed-bracket basis angles (saturated or standard PCA), greedy
/// pairs, k = n, unweighted P⁺, fixed bracket everywhere.
struct PaperOptions {
  std::size_t k = 5;
  bool saturated = true;
  SelectionMethod selection = SelectionMethod::kGreedyCondition;
  std::uint64_t randomSeed = 1;
};
[[nodiscard]] PlanResult runPaper(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan,
                                  const PaperOptions& options);

/// Ours' model without its metering: the reconstruction OURS uses (QR-pivoted pairs for n
/// components, the weighted MAP estimate), with its order (n, k) given, on the paper's
/// fixed-bracket data — so a plan's gain can be split into what its model and what its metering
/// buy. Standard PCA unless `saturated` (OURS' engine runs the standard one). An analysis like
/// runPaper: rig time is the fixed plan's with those k pairs.
struct OursModelOptions {
  std::size_t n = 5;
  std::size_t k = 5;
  bool saturated = false;
};
[[nodiscard]] PlanResult runOursModelFixedBracket(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan,
                                                  const OursModelOptions& options);

/// Ours: the acquisition engine's OURS (docs/acquisition.md) — the code brrdfd runs — in-process
/// on this rig's material, conditions and seed; what a study may set of it.
struct OursOptions {
  MeteringPolicy metering;          ///< snr and floorFraction: the plan's METERED bracket
  double targetRestDb = 65.0;       ///< held-out D65 PSNR (rest of sphere) to reach …
  double targetHighlightDb = 52.0;  ///< … and in the highlight
  std::size_t fixedPairs = 0;       ///< 0: n and k from the data; else k (n = k − 1)
};
[[nodiscard]] PlanResult runOurs(StudyRig& rig, const StudyPlan& plan, const OursOptions& options);

/// A strategy run by the acquisition engine — the code brrdfd runs — on the simulator's model
/// in-process (captureInProcess: the same material, conditions and seed; the exact band
/// calibration as the calibration hook), its estimates at the evaluation angles assembled from
/// the steps' calibrated images and the angles' reconstructions. FULL is not run (its rig time
/// is the estimate's); k: PCA_STEERED(_METERED)'s pairs per angle, 0 for OURS. The angle error
/// of the conditions is the in-process stage's offset (sim::TurntableFaults::offsetDeg); the
/// engine's own angle check is off (the sweep measures the methods, not the check).
[[nodiscard]] PlanResult runOnEngine(StudyRig& rig, const StudyPlan& plan, int strategy, std::size_t k);

/// Scores a plan at the evaluation angles against the truth (mean over the angles).
[[nodiscard]] Score scorePlan(StudyRig& rig, const PlanResult& result);

}  // namespace brrdf::study
