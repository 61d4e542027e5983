// ours.cpp — OURS: metered brackets (probe, meter on the previous angle, closed loop); the model
// order n and the pairs per angle k chosen from held-out basis angles to meet the plan's PSNR
// targets at the least rig time; cost-aware Q-DEIM pairs; the weighted MAP reconstruction with
// unusable pixels at weight 0; a runtime check per angle that adds pairs (two at a time), then
// measures the angle fully and lets it join the basis; never a result stored from a design that
// is ill-conditioned, underdetermined, mismatched or covers too little of the sphere.
#include "ours.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <sstream>
#include <tuple>

#include <Eigen/Cholesky>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/pair_selection.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/reconstruction.hpp"
#include "metered_brackets.hpp"

namespace brrdf::acquisition {
namespace {

constexpr std::size_t kMaxSamplesPerAngle = 20000;  // bounds memory: P floats per sample
constexpr std::size_t kMaxRank = 10;
constexpr std::size_t kMaxPairs = 12;
/// The held-out reference is denoised on this many components of the basis of all angles.
constexpr std::size_t kDenoiseRank = 12;
constexpr double kDefaultTargetRestDb = 70.0;
/// What the ETA assumes of the model order before it is chosen (the campaign's four materials
/// chose k = 5…12).
constexpr std::size_t kGuessPairsPerAngle = 10;
constexpr double kDefaultTargetHighlightDb = 65.0;
/// The fraction of an angle's sphere samples a reconstruction must cover to be stored.
constexpr double kMinCoverage = 0.5;
constexpr float kInfF = std::numeric_limits<float>::infinity();

/// f and its variance at an angle's sampled sphere pixels (rows) for every pair (columns);
/// variance +inf where a pair is unmeasured or unusable (clipped, below the noise floor).
struct AngleSamples {
  double deg = 0.0;
  std::vector<std::uint32_t> pixels;  ///< into the image
  Eigen::VectorXd geometric;          ///< cosθi (d₀/d)² per row
  double medianGeometric = 0.0;
  Eigen::MatrixXf f, variance;
  std::vector<bool> measured;
  template <class Archive>
  void visitState(Archive& a) {
    a(deg, pixels, geometric, medianGeometric, f, variance, measured);
  }
};

AngleSamples samplesAt(double deg, const AngleGeometry& g, std::size_t pairCount) {
  AngleSamples s;
  s.deg = deg;
  const std::size_t stride = std::max<std::size_t>(1, (g.samples + kMaxSamplesPerAngle - 1) / kMaxSamplesPerAngle);
  std::size_t seen = 0;
  std::vector<double> geometric;
  for (std::size_t i = 0; i < g.bins.bin.size(); ++i)
    if (g.bins.bin[i] >= 0 && seen++ % stride == 0) {
      s.pixels.push_back(static_cast<std::uint32_t>(i));
      geometric.push_back(g.geometric[i]);
    }
  s.geometric = Eigen::Map<const Eigen::VectorXd>(geometric.data(), static_cast<Eigen::Index>(geometric.size()));
  if (!geometric.empty()) {
    std::nth_element(geometric.begin(), geometric.begin() + static_cast<std::ptrdiff_t>(geometric.size() / 2), geometric.end());
    s.medianGeometric = geometric[geometric.size() / 2];
  }
  s.f = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(s.pixels.size()), static_cast<Eigen::Index>(pairCount));
  s.variance = Eigen::MatrixXf::Constant(s.f.rows(), s.f.cols(), kInfF);
  s.measured.assign(pairCount, false);
  return s;
}

void addImage(AngleSamples& s, std::size_t pair, const PairImage& image) {
  const auto col = static_cast<Eigen::Index>(pair);
  for (std::size_t r = 0; r < s.pixels.size(); ++r) {
    s.f(static_cast<Eigen::Index>(r), col) = image.f[s.pixels[r]];
    s.variance(static_cast<Eigen::Index>(r), col) = image.variance[s.pixels[r]];
  }
  s.measured[pair] = true;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// A PCA over the complete rows of some angles: a row with any unusable pair is left out (it
/// has no full sample; a zero there would bias the dim off-diagonal pairs).
CovarianceAccumulator accumulate(const AngleSamples& a, const Saturation& saturation) {
  CovarianceAccumulator acc(static_cast<std::size_t>(a.f.cols()));
  for (Eigen::Index i = 0; i < a.f.rows(); ++i) {
    if (!a.variance.row(i).allFinite()) continue;
    acc.add(saturation.forward(a.f.row(i).transpose().cast<double>()));
  }
  return acc;
}

struct Estimate {
  Eigen::MatrixXf f;
  ReconstructionStatus status = ReconstructionStatus::kStable;
  double medianChi2PerDof = 0.0;
  std::size_t covered = 0;  ///< rows with at least n usable measured pairs
};

/// Every row of an angle from its measured columns; unusable values at weight 0.
Estimate reconstructRows(const Reconstructor& reconstructor, const AngleSamples& measured) {
  const std::vector<std::size_t>& chosen = reconstructor.pairs();
  const auto k = static_cast<Eigen::Index>(chosen.size());
  Estimate out;
  out.f.resize(measured.f.rows(), measured.f.cols());
  std::vector<ReconstructedSample> samples;
  samples.reserve(static_cast<std::size_t>(measured.f.rows()));
  Eigen::VectorXd y(k), v(k);
  for (Eigen::Index i = 0; i < measured.f.rows(); ++i) {
    std::size_t usable = 0;
    for (Eigen::Index j = 0; j < k; ++j) {
      const auto col = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
      y[j] = measured.f(i, col);
      v[j] = measured.variance(i, col);
      usable += std::isfinite(v[j]) ? 1 : 0;
    }
    ReconstructedSample s = reconstructor.reconstruct(y, v);
    out.f.row(i) = s.values.transpose().cast<float>();
    if (usable >= reconstructor.options().rank) {
      ++out.covered;
      s.values.resize(0);  // keep only the diagnostics
      samples.push_back(std::move(s));
    }
  }
  out.status = reconstructor.assessBatch(samples, &out.medianChi2PerDof);
  return out;
}

struct Score {
  double restDb = 0.0;
  double highlightDb = 0.0;
  /// The median χ²/dof the runtime check would see: the measured pairs' misfit at the steered
  /// noise (+ the truncation variance), so that no model is chosen that the check then rejects.
  double chi2PerDof = 0.0;
};

/// The noise the steered measurement of a pair will have, in f (sr⁻¹, up to the calibration):
/// the metering's display-referred target (metered_brackets.hpp) about the diffuse level.
struct SteeredNoise {
  /// The target in f at a pixel of median geometric factor (targetAbout the diffuse level in f).
  MeteringTarget atMedian;
  /// σ of f at a pixel whose geometric factor is 1/`scale` of the median one: the metering's
  /// reference and floor are rates, constant in r = f·g, so `scale` × larger in f — and the
  /// target is linear in them, σ(f; scale·ref) = scale·σ(f/scale; ref).
  [[nodiscard]] double sigmaF(double f, double scale) const { return scale * requiredSigma(atMedian, f / scale); }
};

// What the steered plan would score at a held-out basis angle with this model, estimated from
// the data alone. The reconstruction of the held-out angle from its k pairs is compared with
// that angle's own measurement over the pairs it did not use, so that the reference noise and
// the input noise are independent; both are known (the reference's variances, the posterior
// covariance for the inputs) and subtracted, leaving the model's own (transfer + truncation)
// error. To it comes the noise the steered measurement of the k pairs will have (variances
// (max(f, floor)/snr)²), carried through the posterior into the rendering. Per rendering
// channel value (D65), split into highlight (> ½ the peak) and rest.
Score predictSteeredScore(const AngleSamples& ref, const Estimate& est, const PcaModel& model, const Saturation& domain,
                          std::size_t n, const std::vector<std::size_t>& chosen, const Eigen::MatrixXd& weights,
                          const SteeredNoise& steeredNoise) {
  const Eigen::MatrixXd b = model.basis(n);
  const auto dim = b.rows();
  const auto k = static_cast<Eigen::Index>(chosen.size());
  const Eigen::Index rest = model.eigenvalues.size() - static_cast<Eigen::Index>(n);
  Eigen::VectorXd tau(dim);
  for (Eigen::Index r = 0; r < dim; ++r)
    tau[r] = rest > 0 ? (model.components.row(r).tail(rest).array().square() * model.eigenvalues.tail(rest).transpose().array()).sum() : 0.0;
  const Eigen::VectorXd priorPrecision =
      model.eigenvalues.head(static_cast<Eigen::Index>(n)).cwiseMax(model.eigenvalues[0] * 1e-14).cwiseInverse();
  Eigen::MatrixXd unmeasuredWeights = weights;
  Eigen::MatrixXd p(k, static_cast<Eigen::Index>(n));
  for (Eigen::Index j = 0; j < k; ++j) {
    const auto row = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
    unmeasuredWeights.row(row).setZero();
    p.row(j) = b.row(row);
  }
  const Eigen::MatrixXd rgbRef = (ref.f.cast<double>() * weights).array().colwise() * ref.geometric.array();
  double peak = 0;
  for (Eigen::Index i = 0; i < rgbRef.rows(); ++i)
    if (ref.variance.row(i).allFinite()) peak = std::max(peak, rgbRef.row(i).maxCoeff());
  double observed[2] = {0, 0}, refNoise[2] = {0, 0}, inNoise[2] = {0, 0}, steered[2] = {0, 0}, count[2] = {0, 0};
  Eigen::MatrixXd aIn(n, n), aSt(n, n);
  std::vector<double> chi2;
  for (Eigen::Index i = 0; i < ref.f.rows(); ++i) {
    if (!ref.variance.row(i).allFinite()) continue;
    const double g = ref.geometric[i];
    const Eigen::VectorXd x = est.f.row(i).transpose().cast<double>();
    const Eigen::VectorXd f = ref.f.row(i).transpose().cast<double>();
    const Eigen::VectorXd var = ref.variance.row(i).transpose().cast<double>();
    Eigen::VectorXd wIn(k), wSt(k);
    for (Eigen::Index j = 0; j < k; ++j) {
      const auto c = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
      const double slope = domain.derivative(f[c]);
      const double vSteered = std::pow(steeredNoise.sigmaF(f[c], ref.medianGeometric / g), 2);
      wIn[j] = 1.0 / (slope * slope * var[c] + tau[c]);
      wSt[j] = 1.0 / (slope * slope * vSteered + tau[c]);
    }
    if (k > static_cast<Eigen::Index>(n)) {
      double misfit = 0;
      for (Eigen::Index j = 0; j < k; ++j) {
        const auto c = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
        const double slope = domain.derivative(f[c]);
        misfit += std::pow(slope * (x[c] - f[c]), 2) * wSt[j];
      }
      chi2.push_back(misfit / static_cast<double>(k - static_cast<Eigen::Index>(n)));
    }
    aIn.noalias() = p.transpose() * wIn.asDiagonal() * p;
    aSt.noalias() = p.transpose() * wSt.asDiagonal() * p;
    aIn.diagonal() += priorPrecision;
    aSt.diagonal() += priorPrecision;
    const Eigen::LLT<Eigen::MatrixXd> inLlt(aIn), stLlt(aSt);
    Eigen::VectorXd jacobian(dim);
    for (Eigen::Index r = 0; r < dim; ++r) jacobian[r] = 1.0 / domain.derivative(x[r]);
    const Eigen::MatrixXd uUnmeasured = b.transpose() * (jacobian.asDiagonal() * unmeasuredWeights);
    const Eigen::MatrixXd uAll = b.transpose() * (jacobian.asDiagonal() * weights);
    const Eigen::RowVector3d diff = (x - f).transpose() * unmeasuredWeights * g;
    const Eigen::RowVector3d refVar = var.transpose() * unmeasuredWeights.cwiseAbs2() * (g * g);
    for (int c = 0; c < 3; ++c) {
      const int region = rgbRef(i, c) > 0.5 * peak ? 1 : 0;
      observed[region] += diff[c] * diff[c];
      refNoise[region] += refVar[c];
      inNoise[region] += g * g * uUnmeasured.col(c).dot(inLlt.solve(uUnmeasured.col(c)));
      steered[region] += g * g * uAll.col(c).dot(stLlt.solve(uAll.col(c)));
      count[region] += 1;
    }
  }
  double psnr[2];
  for (int r = 0; r < 2; ++r) {
    if (count[r] == 0) {
      psnr[r] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const double modelError = std::max(observed[r] - refNoise[r] - inNoise[r], 0.0);
    psnr[r] = 10.0 * std::log10(peak * peak / ((modelError + steered[r]) / count[r]));
  }
  return {psnr[0], psnr[1], chi2.empty() ? 0.0 : median(std::move(chi2))};
}

std::string pairList(const PairSet& pairs, const std::vector<std::size_t>& chosen) {
  std::ostringstream s;
  for (std::size_t i = 0; i < chosen.size(); ++i)
    s << (i ? " " : "") << pairs[chosen[i]].excitationNm << "/" << pairs[chosen[i]].emissionNm;
  return s.str();
}

std::string describe(ReconstructionStatus status, double coverage) {
  if (coverage < kMinCoverage) return "insufficient coverage";
  return toString(status);
}

class Ours : public PlannedMeteredStrategy {
public:
  Ours(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : PlannedMeteredStrategy(plan, pairs, config), config_(config), weights_(renderWeightsD65(pairs)),
        pairCostS_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(pairs.size()))),
        targetRestDb_(plan.targetRestDb > 0 ? plan.targetRestDb : kDefaultTargetRestDb),
        targetHighlightDb_(plan.targetHighlightDb > 0 ? plan.targetHighlightDb : kDefaultTargetHighlightDb) {}

  FollowUp stepDone(const MeasuredStep& m) override {
    remember(m);
    const auto pair = static_cast<std::size_t>(m.step.pairIndex);
    const double cost = timing::framesS(m.exposuresUs, config_.timing.readoutS);
    const double deg = m.step.turntableDeg;
    if (m.step.basis) {
      auto it = basis_.find(deg);
      if (it == basis_.end()) it = basis_.emplace(deg, samplesAt(deg, m.geometry, pairs_.size())).first;
      addImage(it->second, pair, m.image);
      basisCostS_ += cost;
      pairCostS_[static_cast<Eigen::Index>(pair)] += cost / static_cast<double>(plan_.basisDeg.size());
      if (--plannedSteps_ == 0) return buildModel();
      return {};
    }
    if (!current_ || current_->deg != deg) {
      current_ = samplesAt(deg, m.geometry, pairs_.size());
      images_.clear();
      stage_ = Stage::kSteered;
      k_ = k0_;
      active_.reset();
    }
    addImage(*current_, pair, m.image);
    images_[pair] = m.image;
    if (!m.lastAtAngle) return {};
    return angleDone(m.geometry);
  }

  std::vector<std::string> finish() override {
    std::vector<std::string> out = metering_.summary();
    std::ostringstream s;
    s << "ours: " << stableAngles_ << " angles reconstructed, " << recoveredAngles_ << " recovered with more pairs, "
      << fullAngles_ << " measured fully (joined the basis)";
    out.push_back(s.str());
    return out;
  }

  std::vector<ExecStep> predictedLaterSteps() const override {
    if (plannedSteps_ == 0) return {};  // the model is built: every step is planned
    return steeredAnglesGuess(plan_.pairsPerAngle > 0 ? static_cast<std::size_t>(plan_.pairsPerAngle) : kGuessPairsPerAngle);
  }
  bool predictionsLearn() const override { return true; }

  void saveState(StateWriter& out) const override { const_cast<Ours*>(this)->visitState(out); }
  void loadState(StateReader& in) override { visitState(in); }

private:
  enum class Stage { kSteered, kMorePairs, kFull };

  /// The checkpoint's part: what the steps so far taught (the designs are rebuilt from the model
  /// and their pairs; weights and targets come from the plan).
  template <class Archive>
  void visitState(Archive& a) {
    visitBase(a);
    std::uint8_t built = reconstructor_ != nullptr, recovering = active_ != nullptr;
    a(pairCostS_, basisCostS_, diffuseLevelF_, basis_, accumulators_, saturation_, model_, rank_, k0_, selection_, built,
      current_, images_, stage_, k_, recovering, stableAngles_, recoveredAngles_, fullAngles_);
    if constexpr (Archive::kReading) {
      reconstructor_.reset(), active_.reset();
      if (built) reconstructor_ = std::make_unique<Reconstructor>(model_, saturation_, selection_.pairs, options(rank_));
      if (recovering) active_ = std::make_unique<Reconstructor>(model_, saturation_, select(model_, rank_, k_).pairs, options(rank_));
    }
  }

  bool steered(const ExecStep& step) const override {
    if (step.basis) return false;
    return !(current_ && current_->deg == step.turntableDeg && stage_ == Stage::kFull);
  }

  PairSelection select(const PcaModel& model, std::size_t n, std::size_t k) const {
    return selectQrPivotWithCost(model.basis(n), std::min(k, pairs_.size()), pairCostS_);
  }
  static ReconstructionOptions options(std::size_t n) {
    ReconstructionOptions o;
    o.rank = n;
    o.regularized = true;
    return o;
  }
  SteeredNoise steeredNoise() const { return {targetAbout(diffuseLevelF_, plan_.bracket)}; }

  std::vector<ExecStep> stepsFor(double deg, std::vector<std::size_t> chosen) const {
    std::sort(chosen.begin(), chosen.end());  // excitation-major: the illumination filter moves least
    std::vector<std::int32_t> p(chosen.begin(), chosen.end());
    return stepsForAngle(deg, p, plan_.bracket, 0);
  }
  /// The chosen pairs at every non-basis angle after `afterDeg`.
  std::vector<ExecStep> steeredAngles(double afterDeg) const {
    std::vector<std::int32_t> chosen(selection_.pairs.begin(), selection_.pairs.end());
    std::sort(chosen.begin(), chosen.end());  // excitation-major: the illumination filter moves least
    return steeredSteps(chosen, afterDeg);
  }

  PcaModel mergedModel() const {
    CovarianceAccumulator acc(pairs_.size());
    for (const auto& [deg, a] : accumulators_) acc.merge(a);
    return computePca(acc);
  }

  store::PcaRecord pcaRecord() const {
    store::PcaRecord pca;
    pca.mean.assign(model_.mean.data(), model_.mean.data() + model_.mean.size());
    const Eigen::MatrixXd b = model_.basis(rank_);
    for (Eigen::Index c = 0; c < b.cols(); ++c)
      for (Eigen::Index r = 0; r < b.rows(); ++r) pca.basis.push_back(b(r, c));
    for (std::size_t c = 0; c < rank_; ++c) pca.eigenvalues.push_back(model_.eigenvalues[static_cast<Eigen::Index>(c)]);
    for (std::size_t p : selection_.pairs) pca.selectedPairs.push_back(static_cast<std::int32_t>(p));
    return pca;
  }

  FollowUp buildModel() {
    FollowUp out;
    const double first = plan_.basisDeg.front();
    // The diffuse level in sr⁻¹ (up to the calibration): the brightest diagonal pair's median f
    // at the first basis angle. It sets the floors of the steered measurement.
    {
      const AngleSamples& a = basis_.at(first);
      for (std::size_t d : pairs_.diagonalIndices()) {
        std::vector<double> col;
        for (Eigen::Index i = 0; i < a.f.rows(); ++i)
          if (std::isfinite(a.variance(i, static_cast<Eigen::Index>(d)))) col.push_back(a.f(i, static_cast<Eigen::Index>(d)));
        diffuseLevelF_ = std::max(diffuseLevelF_, median(col));
      }
    }
    // What each pair will cost at a steered angle: its bracket metered for the plan's target on
    // its basis measurements (mean over the basis angles), plus a filter settle at least.
    std::ostringstream basisCost;
    basisCost << "basis angles measured: " << basisCostS_ / 3600.0 << " h of exposure and readout; mean bracket per pair "
              << pairCostS_.mean() << " s";
    out.decisions.push_back(basisCost.str());
    pairCostS_.setZero();
    const ExposureLadder ladder{plan_.bracket.exposuresUs.empty() ? ExposureLadder::paper().exposuresUs
                                                                   : plan_.bracket.exposuresUs};
    for (const auto& [deg, a] : basis_) {
      std::vector<float> floorScale(static_cast<std::size_t>(a.f.rows()));  // as Metering meters: g / median g
      for (Eigen::Index i = 0; i < a.f.rows(); ++i)
        floorScale[static_cast<std::size_t>(i)] = floorScaleOf(a.geometric[i], a.medianGeometric);
      for (std::size_t p = 0; p < pairs_.size(); ++p) {
        std::vector<float> rates(static_cast<std::size_t>(a.f.rows()));
        for (Eigen::Index i = 0; i < a.f.rows(); ++i)
          rates[static_cast<std::size_t>(i)] =
              static_cast<float>(std::max(0.0, double{a.f(i, static_cast<Eigen::Index>(p))} * a.geometric[i]));
        MeteringTarget t = targetAbout(diffuseLevelF_ * a.medianGeometric, plan_.bracket);
        t.maxExposureUs = ladder.exposuresUs.back();
        t.readoutS = config_.timing.readoutS;
        t.darkRateDnPerS = 0.0;
        t.floorScale = floorScale;
        const double cost = plan_.bracket.kind == BracketKind::kMetered ? meterBracket(rates, ladder, config_.noise, t).costS
                                                                         : fixedBracket(ladder, t).costS;
        pairCostS_[static_cast<Eigen::Index>(p)] += cost / static_cast<double>(basis_.size());
      }
    }
    pairCostS_.array() += config_.timing.filterSettleMinS;

    // The standard PCA (a linear low-rank scene needs no saturation; docs/acquisition.md), one
    // accumulator per basis angle so that each can be held out.
    saturation_ = Saturation::identity();
    for (const auto& [deg, a] : basis_) accumulators_.emplace(deg, accumulate(a, saturation_));
    chooseModelOrder(out);

    model_ = mergedModel();
    selection_ = select(model_, rank_, k0_);
    reconstructor_ = std::make_unique<Reconstructor>(model_, saturation_, selection_.pairs, options(rank_));
    // Never a design known to be unusable: more pairs until it is stable (or all of them).
    while (reconstructor_->diagnostics().status != ReconstructionStatus::kStable && k0_ < pairs_.size()) {
      out.decisions.push_back("design " + toString(reconstructor_->diagnostics().status) + " (" +
                              reconstructor_->diagnostics().reason + ") with k = " + std::to_string(k0_) +
                              ": one more pair");
      ++k0_;
      selection_ = select(model_, rank_, k0_);
      reconstructor_ = std::make_unique<Reconstructor>(model_, saturation_, selection_.pairs, options(rank_));
    }
    std::ostringstream s;
    s << toString(selection_.method) << " pairs " << pairList(pairs_, selection_.pairs) << ": cond "
      << selection_.conditionNumber << ", noise gain " << selection_.noiseGain << ", cost " << selection_.costS
      << " s per angle, design " << toString(reconstructor_->diagnostics().status);
    out.decisions.push_back(s.str());
    out.pca = pcaRecord();
    for (auto& [deg, a] : basis_) a = AngleSamples{};  // the samples are in the accumulators now
    out.measureLater = steeredAngles(-1e9);
    return out;
  }

  void chooseModelOrder(FollowUp& out) {
    if (plan_.pairsPerAngle > 0) {
      // A fixed k: the rank that k supports with one redundant pair for the χ² check.
      k0_ = plan_.pairsPerAngle;
      rank_ = std::max<std::size_t>(1, std::min(kMaxRank, k0_ > 1 ? k0_ - 1 : 1));
      out.decisions.push_back("k = " + std::to_string(k0_) + " given by the plan: n = " + std::to_string(rank_));
      return;
    }
    // Evidence only from held-out angles that lie between other basis angles: the plan
    // interpolates between its basis angles. With no interior basis angle there is no evidence
    // of angle transfer: each basis angle is then reconstructed in-sample, and the plan says so.
    std::vector<double> heldOut;
    const double lo = plan_.basisDeg.front(), hi = plan_.basisDeg.back();
    for (double b : plan_.basisDeg)
      if (b > lo && b < hi) heldOut.push_back(b);
    const bool interpolating = !heldOut.empty();
    if (!interpolating) heldOut = plan_.basisDeg;
    const std::size_t otherAngles = plan_.turntableDeg.size() - plan_.basisDeg.size();
    struct Worst {
      double rest = 1e9, highlight = 1e9, costS = 0, chi2 = 0;
    };
    std::map<std::pair<std::size_t, std::size_t>, Worst> worst;  // (k, n)
    const PcaModel all = mergedModel();
    const Eigen::MatrixXd top = all.basis(std::min<std::size_t>(kDenoiseRank, all.dimension()));
    for (const double h : heldOut) {
      CovarianceAccumulator others(pairs_.size());
      for (const auto& [deg, acc] : accumulators_)
        if (deg != h || !interpolating) others.merge(acc);
      if (others.sampleCount() < 2) continue;
      const PcaModel model = computePca(others);
      // The held-out angle's own measurement, denoised on the first kDenoiseRank components of
      // the basis of all angles: its noise spreads over every pair and this keeps a fraction of
      // it, while the signal — of a rank the search never exceeds — stays.
      AngleSamples ref = basis_.at(h);
      for (Eigen::Index i = 0; i < ref.f.rows(); ++i) {
        const Eigen::VectorXd x = saturation_.forward(ref.f.row(i).transpose().cast<double>()) - all.mean;
        ref.f.row(i) = saturation_.inverse(all.mean + top * (top.transpose() * x)).transpose().cast<float>();
      }
      ref.variance *= static_cast<float>(static_cast<double>(kDenoiseRank) / static_cast<double>(pairs_.size()));
      for (std::size_t n = 1; n <= kMaxRank; ++n)
        // k ≥ n + 1: one redundant pair per angle, so that χ² can reveal a basis that does not
        // describe the angle (with k = n any basis fits the measured pairs exactly).
        for (std::size_t k = n + 1; k <= kMaxPairs; ++k) {
          const PairSelection sel = select(model, n, k);
          const Reconstructor rec(model, saturation_, sel.pairs, options(n));
          const Estimate est = reconstructRows(rec, ref);
          const Score score = predictSteeredScore(ref, est, model, saturation_, n, sel.pairs, weights_, steeredNoise());
          Worst& w = worst[{k, n}];
          w.rest = std::min(w.rest, std::isnan(score.restDb) ? 1e9 : score.restDb);
          w.highlight = std::min(w.highlight, std::isnan(score.highlightDb) ? 1e9 : score.highlightDb);
          w.costS = std::max(w.costS, static_cast<double>(otherAngles) * sel.costS);
          w.chi2 = std::max(w.chi2, score.chi2PerDof);
        }
    }
    if (worst.empty()) {
      rank_ = 2, k0_ = 5;
      out.decisions.push_back("no held-out evidence: n = 2, k = 5 by default");
      out.warnings.push_back("OURS: no basis angle could be held out, so the model order n = 2, k = 5 is a default, not "
                             "evidence: the targets are not verified");
      return;
    }
    // The target, unless the data cannot show it: the held-out reference is itself a
    // measurement and its noise caps every score; then 1 dB below the best model is the target.
    // Lowered one after the other, the rest first: the best highlight is the best among the
    // models that meet the rest's target (and the χ² check). Lowered apart, the two bests came
    // from different models — at 255×192 px on fluorescent-orange the best held-out highlight
    // was n = 1's (53.7 dB, rest 50.2 dB) while every n ≥ 2 read 35–43 dB — and no model met
    // both, so the compromise chased a highlight figure no usable model had (n = 3, k = 5: the
    // table's ΔE00 5× the paper plan's). The rest is the bulk of the held-out pixels; the
    // highlight is a few, whose spectrum changes with the angle of incidence, which an angle held
    // out 65–80° from the nearest other basis angle predicts worse than the plan's steered angles
    // (≤ 35–40° from one) need (docs/acquisition.md "Model order").
    const double maxChi2 = ReconstructionOptions{}.maxChi2PerDof;
    const bool anyChi2Ok = std::any_of(worst.begin(), worst.end(), [&](const auto& kv) { return kv.second.chi2 <= maxChi2; });
    // The models whose figures may set a lowered target: those the χ² check would pass (all, if none would).
    auto usable = [&](const Worst& w) { return w.chi2 <= maxChi2 || !anyChi2Ok; };
    double bestRest = -1e9, bestHighlight = -1e9;
    for (const auto& [key, w] : worst)
      if (usable(w)) bestRest = std::max(bestRest, w.rest);
    const double restTarget = std::min(targetRestDb_, bestRest - 1.0);
    for (const auto& [key, w] : worst)
      if (w.rest >= restTarget && usable(w)) bestHighlight = std::max(bestHighlight, w.highlight);
    if (bestHighlight <= -1e9)
      for (const auto& [key, w] : worst) bestHighlight = std::max(bestHighlight, w.highlight);
    const double highlightTarget = std::min(targetHighlightDb_, bestHighlight - 1.0);
    auto meets = [&](const Worst& w) { return w.rest >= restTarget && w.highlight >= highlightTarget && w.chi2 <= maxChi2; };
    // How far a model is from meeting both targets and the χ² check, in dB (≥ 0: it meets them).
    auto margin = [&](const Worst& w) {
      return std::min({w.rest - restTarget, w.highlight - highlightTarget, 10.0 * std::log10(maxChi2 / std::max(w.chi2, 1e-12))});
    };
    // The cheapest plan that meets it; among equally cheap ones (1 %) the smaller n.
    std::optional<std::pair<std::size_t, std::size_t>> best;
    for (const auto& [key, w] : worst) {
      if (!meets(w)) continue;
      if (!best) {
        best = key;
        continue;
      }
      const Worst& b = worst[*best];
      if (w.costS < b.costS * 0.99 || (w.costS <= b.costS * 1.01 && key.second < best->second)) best = key;
    }
    const bool met = best.has_value();
    if (!met) {  // no model meets both at once: the best compromise, and say so
      double bestMargin = -1e300;
      for (const auto& [key, w] : worst)
        if (const double m = margin(w); m > bestMargin) bestMargin = m, best = key;
    }
    std::tie(k0_, rank_) = *best;
    const Worst& w = worst[*best];
    {
      // The evidence behind the choice, one entry per model order: its cheapest k that meets the
      // targets, or (none does) its best compromise — so the file shows what was weighed.
      std::ostringstream e;
      e << "held-out evidence per model order (n: k, worst rest / highlight dB, χ²/dof, steered h):";
      for (std::size_t n = 1; n <= kMaxRank; ++n) {
        std::optional<std::size_t> pick;
        double pickScore = -1e300;
        for (const auto& [key, cand] : worst) {
          if (key.second != n) continue;
          // Meeting ones rank by cost (cheapest first), then the rest by margin.
          const double m = margin(cand);
          const double score = m >= 0 ? 1e12 - cand.costS : m;
          if (score > pickScore) pickScore = score, pick = key.first;
        }
        if (!pick) continue;
        const Worst& c = worst[{*pick, n}];
        e << (n > 1 ? ";" : "") << " " << n << ": " << *pick << ", " << std::fixed << std::setprecision(1) << c.rest << " / "
          << c.highlight << ", " << std::setprecision(4) << c.chi2 << ", " << std::setprecision(2) << c.costS / 3600.0
          << (meets(c) ? " meets" : "") << std::defaultfloat;
      }
      out.decisions.push_back(e.str());
    }
    std::ostringstream s;
    s << "model order from held-out basis angle(s)";
    for (double h : heldOut) s << " " << h << "°";
    s << (interpolating ? "" : " (in-sample: no interior basis angle, so no evidence of angle transfer)")
      << ": standard PCA, n = " << rank_ << ", k = " << k0_ << " (worst held-out PSNR rest " << w.rest
      << " dB, highlight " << w.highlight << " dB, predicted χ²/dof " << w.chi2 << "; target " << restTarget << " / " << highlightTarget << " dB";
    if (restTarget < targetRestDb_ || highlightTarget < targetHighlightDb_)
      s << ", lowered from " << targetRestDb_ << " / " << targetHighlightDb_
        << " dB to 1 dB below the best the held-out measurement can show (the highlight: among the models that meet the rest)";
    s << (met ? "" : "; NO model meets both targets: best compromise taken") << "; predicted " << w.costS / 3600.0
      << " h for the steered angles)";
    out.decisions.push_back(s.str());
    if (!met) {
      std::ostringstream warning;
      warning << "OURS: no model order meets the targets on the held-out evidence (the best compromise, n = " << rank_ << ", k = " << k0_
        << ", shows rest " << w.rest << " / highlight " << w.highlight << " dB against " << restTarget << " / " << highlightTarget
        << " dB): the table is expected to fall short of them";
      // Lowered too: the plan's own targets are beyond what the evidence could show at all.
      if (restTarget < targetRestDb_ || highlightTarget < targetHighlightDb_)
        warning << "; those are lowered, 1 dB below the best the held-out measurement can show (rest " << bestRest << " / highlight "
                << bestHighlight << " dB), from the plan's, below the targets " << targetRestDb_ << " / " << targetHighlightDb_
                << " dB: they cannot be verified (measure the basis angles to a higher SNR to verify more)";
      out.warnings.push_back(warning.str());
    } else if (restTarget < targetRestDb_ || highlightTarget < targetHighlightDb_) {
      std::ostringstream warning;
      warning << "OURS: the held-out measurement can show at most rest " << bestRest << " / highlight " << bestHighlight
        << " dB, below the targets " << targetRestDb_ << " / " << targetHighlightDb_
        << " dB: they cannot be verified, and the model was chosen for " << restTarget << " / " << highlightTarget
        << " dB (measure the basis angles to a higher SNR to verify more)";
      out.warnings.push_back(warning.str());
    }
  }

  /// The reconstruction of every sphere pixel of the angle from the measured images (for the
  /// table), with `reconstructor`; pixels with fewer than n usable pairs are left out.
  AngleReconstruction reconstructImage(const Reconstructor& reconstructor, const AngleGeometry& g) const {
    AngleReconstruction r;
    const std::vector<std::size_t>& chosen = reconstructor.pairs();
    const auto k = static_cast<Eigen::Index>(chosen.size());
    Eigen::VectorXd y(k), v(k);
    std::vector<Eigen::VectorXf> rows;
    for (std::size_t i = 0; i < g.bins.bin.size(); ++i) {
      if (g.bins.bin[i] < 0) continue;
      std::size_t usable = 0;
      for (Eigen::Index j = 0; j < k; ++j) {
        const PairImage& im = images_.at(chosen[static_cast<std::size_t>(j)]);
        y[j] = im.f[i];
        v[j] = im.variance[i];
        usable += std::isfinite(v[j]) ? 1 : 0;
      }
      if (usable < reconstructor.options().rank) continue;
      rows.push_back(reconstructor.reconstruct(y, v).values.cast<float>());
      r.pixels.push_back(static_cast<std::uint32_t>(i));
    }
    r.values.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(pairs_.size()));
    for (std::size_t s = 0; s < rows.size(); ++s) r.values.row(static_cast<Eigen::Index>(s)) = rows[s].transpose();
    r.measured.assign(pairs_.size(), false);
    for (const auto& [p, image] : images_) r.measured[p] = true;
    return r;
  }

  FollowUp angleDone(const AngleGeometry& g) {
    FollowUp out;
    const double deg = current_->deg;
    std::ostringstream s;
    s << "β " << deg << "°: ";
    if (stage_ == Stage::kFull) {
      // Measured fully: the angle joins the basis, and the model (and pairs) of the angles
      // still to come are rebuilt with it.
      accumulators_.emplace(deg, accumulate(*current_, saturation_));
      model_ = mergedModel();
      selection_ = select(model_, rank_, k0_);
      reconstructor_ = std::make_unique<Reconstructor>(model_, saturation_, selection_.pairs, options(rank_));
      s << "measured fully and added to the basis (new pairs " << pairList(pairs_, selection_.pairs) << ", design "
        << toString(reconstructor_->diagnostics().status) << ")";
      out.decisions.push_back(s.str());
      out.pca = pcaRecord();
      out.planFromHere = steeredAngles(deg);
      ++fullAngles_;
      current_.reset();
      images_.clear();
      return out;
    }
    const Reconstructor& rec = active_ ? *active_ : *reconstructor_;
    const Estimate est = reconstructRows(rec, *current_);
    const double coverage = current_->f.rows() > 0 ? static_cast<double>(est.covered) / static_cast<double>(current_->f.rows()) : 0.0;
    const bool stable = est.status == ReconstructionStatus::kStable && coverage >= kMinCoverage;
    s << rec.pairs().size() << " pairs, " << describe(est.status, coverage) << " (median χ²/dof " << est.medianChi2PerDof
      << ", " << static_cast<int>(coverage * 100 + 0.5) << " % of the sphere covered)";
    if (stable) {
      out.reconstruction = reconstructImage(rec, g);
      s << ": " << out.reconstruction->pixels.size() << " pixels reconstructed";
      out.decisions.push_back(s.str());
      (stage_ == Stage::kSteered ? stableAngles_ : recoveredAngles_) += 1;
      current_.reset();
      images_.clear();
      return out;
    }
    // Recovery 1: two more pairs at a time (the cost-aware selection of k + 2 for this model).
    if (k_ + 2 <= std::min<std::size_t>(2 * k0_ + 2, pairs_.size())) {
      k_ += 2;
      const PairSelection more = select(model_, rank_, k_);
      active_ = std::make_unique<Reconstructor>(model_, saturation_, more.pairs, options(rank_));
      std::vector<std::size_t> missing;
      for (std::size_t p : more.pairs)
        if (!current_->measured[p]) missing.push_back(p);
      s << " → k = " << k_ << ": measuring " << pairList(pairs_, missing);
      out.decisions.push_back(s.str());
      stage_ = Stage::kMorePairs;
      if (!missing.empty()) {
        out.measureNext = stepsFor(deg, missing);
        return out;
      }
      FollowUp again = angleDone(g);  // every pair of the larger design is measured already
      again.decisions.insert(again.decisions.begin(), out.decisions.begin(), out.decisions.end());
      return again;
    }
    // Recovery 2: measure the angle fully (the basis target) and let it join the basis.
    std::vector<std::size_t> missing;
    for (std::size_t p = 0; p < pairs_.size(); ++p)
      if (!current_->measured[p]) missing.push_back(p);
    s << " → measuring its other " << missing.size() << " pairs: the angle joins the basis";
    out.decisions.push_back(s.str());
    stage_ = Stage::kFull;
    if (missing.empty()) {  // every pair is measured already: it joins now
      FollowUp joined = angleDone(g);
      joined.decisions.insert(joined.decisions.begin(), out.decisions.begin(), out.decisions.end());
      return joined;
    }
    out.measureNext = stepsFor(deg, missing);
    return out;
  }

  const EngineConfig& config_;
  Eigen::MatrixXd weights_;
  Eigen::VectorXd pairCostS_;
  double targetRestDb_, targetHighlightDb_;
  double basisCostS_ = 0.0;
  double diffuseLevelF_ = 0.0;
  std::map<double, AngleSamples> basis_;
  std::map<double, CovarianceAccumulator> accumulators_;
  Saturation saturation_ = Saturation::identity();
  PcaModel model_;
  std::size_t rank_ = 0, k0_ = 0;  // the model order and the pairs per angle
  PairSelection selection_;
  std::unique_ptr<Reconstructor> reconstructor_;
  // The steered angle being measured.
  std::optional<AngleSamples> current_;
  std::map<std::size_t, PairImage> images_;
  Stage stage_ = Stage::kSteered;
  std::size_t k_ = 0;
  std::unique_ptr<Reconstructor> active_;  // the larger design of a recovery
  std::size_t stableAngles_ = 0, recoveredAngles_ = 0, fullAngles_ = 0;
};

}  // namespace

std::unique_ptr<AcquisitionStrategy> makeOurs(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config) {
  return std::make_unique<Ours>(plan, pairs, config);
}

}  // namespace brrdf::acquisition
