// strategies.cpp — FULL / CUSTOM (the steps as planned), and the PCA-steered family
// (PCA_STEERED: the paper; PCA_STEERED_METERED: the paper with OURS' metering; OURS), each with
// METERED brackets when the plan asks for them.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "brrdf/acquisition/adaptive.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/metering.hpp"

namespace brrdf::acquisition {
namespace {

constexpr std::size_t kMaxMeteredSamples = 20000;  // bounds the memory kept per pair
constexpr double kProbeUs = 16000.0;                // 16 ms shows the highlight of any material here
constexpr int kClosedLoopRounds = 4;

/// The steered pairs of OURS and PCA_STEERED_METERED carry the whole reconstruction at their
/// angles (their noise is its noise): a higher SNR, and a floor at the diffuse level (PSNR
/// weighs absolute error, so pixels well below it need no more).
constexpr double kSteeredSnr = 400.0;
constexpr double kSteeredFloorFraction = 1.0;

/// METERED brackets: each step takes the cheapest ladder subset that meets snr / floor on the
/// rates its pair had at its previous angle (core meterBracket); a pair's first measurement is a
/// probe frame; every step closes the loop — re-metered from its own merge while pixels miss the
/// target, then repeats where one frame's well cannot reach it — up to kClosedLoopRounds rounds.
class Metering {
public:
  Metering(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : plan_(plan), pairs_(pairs), config_(config), ladder_{plan.bracket.exposuresUs} {}

  [[nodiscard]] bool enabled() const { return plan_.bracket.kind == BracketKind::kMetered; }

  std::vector<double> first(const ExecStep& step, double darkRateDnPerS, bool steered) {
    darkRateDnPerS_ = darkRateDnPerS;
    rounds_ = 0;
    if (!enabled()) return step.exposuresUs;
    auto known = lastRates_.find(static_cast<std::size_t>(step.pairIndex));
    if (known == lastRates_.end() || known->second.empty()) return {probeUs(step)};
    return meterBracket(known->second, ExposureLadder{step.exposuresUs}, config_.noise, target(step, steered)).exposuresUs;
  }

  std::vector<double> more(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                           const AngleGeometry& geometry, bool steered) {
    if (!enabled() || ++rounds_ > kClosedLoopRounds) return {};
    std::vector<float> rates, variances;
    sample(hdr, geometry, rates, &variances);
    return closedLoopExposures(rates, variances, taken, ExposureLadder{step.exposuresUs}, config_.noise,
                               target(step, steered));
  }

  [[nodiscard]] std::vector<double> predicted(const ExecStep& step, bool steered) const {
    if (!enabled()) return step.exposuresUs;
    auto known = lastRates_.find(static_cast<std::size_t>(step.pairIndex));
    if (known == lastRates_.end() || known->second.empty()) return step.exposuresUs;  // unknown: the whole ladder
    return meterBracket(known->second, ExposureLadder{step.exposuresUs}, config_.noise, target(step, steered)).exposuresUs;
  }

  /// What the next angle of this pair is metered on; the diagonal pairs set the diffuse level.
  void remember(const ExecStep& step, const HdrImage& hdr, const AngleGeometry& geometry, std::size_t frames) {
    if (!enabled()) return;
    ++steps_;
    frames_ += frames;
    std::vector<float> rates;
    sample(hdr, geometry, rates, nullptr);
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (pairs_[pair].isDiagonal() && !rates.empty()) {
      std::vector<float> sorted = rates;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      diffuseLevelDnPerS_ = std::max(diffuseLevelDnPerS_, double{sorted[sorted.size() / 2]});
    }
    lastRates_[pair] = std::move(rates);
  }

  [[nodiscard]] std::vector<std::string> summary() const {
    if (steps_ == 0) return {};
    return {"metered brackets: " + std::to_string(steps_) + " steps, " + std::to_string(frames_) +
            " frames where the full ladder takes " + std::to_string(steps_ * plan_.bracket.exposuresUs.size()) +
            "; diffuse level " + std::to_string(diffuseLevelDnPerS_) + " DN/s"};
  }

private:
  double probeUs(const ExecStep& step) const {
    // The ladder's exposure nearest 16 ms (in log): a probe that clips only the highlight.
    return *std::min_element(step.exposuresUs.begin(), step.exposuresUs.end(), [](double a, double b) {
      return std::abs(std::log(a / kProbeUs)) < std::abs(std::log(b / kProbeUs));
    });
  }

  MeteringTarget target(const ExecStep& step, bool steered) const {
    MeteringTarget t;
    t.snr = steered ? kSteeredSnr : plan_.bracket.snr;
    t.floorRateDnPerS = (steered ? kSteeredFloorFraction : plan_.bracket.floorFraction) * diffuseLevelDnPerS_;
    t.maxExposureUs = step.exposuresUs.back();
    t.readoutS = config_.timing.readoutS;
    t.darkRateDnPerS = darkRateDnPerS_;
    return t;
  }

  /// The sphere's pixels (≤ kMaxMeteredSamples of them, evenly strided): rates, and variances
  /// (+inf where clipped). A clipped pixel's rate is a lower bound; it still tells "bright".
  static void sample(const HdrImage& hdr, const AngleGeometry& geometry, std::vector<float>& rates,
                     std::vector<float>* variances) {
    const std::size_t stride = std::max<std::size_t>(1, geometry.samples / kMaxMeteredSamples);
    std::size_t seen = 0;
    for (std::size_t i = 0; i < geometry.bins.bin.size(); ++i) {
      if (geometry.bins.bin[i] < 0 || seen++ % stride != 0) continue;
      const bool clipped = (hdr.flags[i] & kHdrClipped) != 0;
      rates.push_back(std::isfinite(hdr.radianceDnPerS[i]) ? hdr.radianceDnPerS[i] : 0.0f);
      if (variances)
        variances->push_back(clipped ? std::numeric_limits<float>::infinity() : hdr.varianceDn2PerS2[i]);
    }
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  const EngineConfig& config_;
  ExposureLadder ladder_;
  std::map<std::size_t, std::vector<float>> lastRates_;
  double diffuseLevelDnPerS_ = 0.0;  // the brightest diagonal pair's median rate so far
  double darkRateDnPerS_ = 0.0;
  int rounds_ = 0;
  std::uint64_t steps_ = 0, frames_ = 0;
};

/// FULL and CUSTOM: the planned steps, nothing decided.
class PlannedSteps : public AcquisitionStrategy {
public:
  PlannedSteps(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : plan_(plan), pairs_(pairs), metering_(plan, pairs, config) {}

  std::vector<ExecStep> initialSteps() override {
    std::vector<ExecStep> steps = expandPlan(plan_, pairs_);
    steps.erase(steps.begin());  // the dark series is the engine's
    return steps;
  }
  std::vector<double> firstExposures(const ExecStep& step, double darkRateDnPerS) override {
    return metering_.first(step, darkRateDnPerS, false);
  }
  std::vector<double> moreExposures(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                                    const AngleGeometry& geometry) override {
    return metering_.more(step, taken, hdr, geometry, false);
  }
  std::vector<double> predictedExposures(const ExecStep& step) const override { return metering_.predicted(step, false); }
  FollowUp stepDone(const MeasuredStep& m) override {
    metering_.remember(m.step, m.hdr, m.geometry, m.frames);
    return {};
  }
  std::vector<std::string> finish() override { return metering_.summary(); }

private:
  const PlanSpec& plan_;
  const PairSet& pairs_;
  Metering metering_;
};

/// The PCA-steered family: every pair at the basis angles; the model and its pairs built after
/// the last of them (AdaptivePlanner); the chosen pairs at every other angle, reconstructed when
/// the angle's last step is done; an angle the model does not describe is measured fully.
class PcaSteered : public AcquisitionStrategy {
public:
  PcaSteered(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : plan_(plan), pairs_(pairs), metering_(plan, pairs, config), planner_(plan, pairs),
        steeredMetering_(plan.strategy != Strategy::kPcaSteered) {}

  std::vector<ExecStep> initialSteps() override {
    std::vector<ExecStep> steps = expandPlan(plan_, pairs_);
    steps.erase(steps.begin());
    basisLeft_ = steps.size();
    return steps;
  }
  std::vector<double> firstExposures(const ExecStep& step, double darkRateDnPerS) override {
    return metering_.first(step, darkRateDnPerS, steered(step));
  }
  std::vector<double> moreExposures(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                                    const AngleGeometry& geometry) override {
    return metering_.more(step, taken, hdr, geometry, steered(step));
  }
  std::vector<double> predictedExposures(const ExecStep& step) const override {
    return metering_.predicted(step, steered(step));
  }

  FollowUp stepDone(const MeasuredStep& m) override {
    FollowUp out;
    metering_.remember(m.step, m.hdr, m.geometry, m.frames);
    const auto pair = static_cast<std::size_t>(m.step.pairIndex);
    if (m.step.basis) {
      planner_.addBasisImage(m.step.turntableDeg, pair, m.image, m.geometry.bins.bin);
      if (--basisLeft_ == 0) buildModel(out);
      return out;
    }
    if (!planner_.built()) return out;
    angleImages_[pair] = m.image;
    if (!m.lastAtAngle || fullyMeasured_.count(m.step.turntableDeg)) {
      if (m.lastAtAngle) angleImages_.clear();
      return out;
    }
    AdaptivePlanner::AngleResult r = planner_.reconstructAngle(m.step.turntableDeg, angleImages_, m.geometry.bins.bin);
    out.decisions = std::move(r.decisions);
    if (r.measureFully) {
      fullyMeasured_.insert(m.step.turntableDeg);
      std::vector<std::int32_t> rest;
      for (std::size_t p = 0; p < pairs_.size(); ++p)
        if (!angleImages_.count(p)) rest.push_back(static_cast<std::int32_t>(p));
      out.measureNext = stepsForAngle(m.step.turntableDeg, rest, plan_.bracket, 0);
      angleImages_.clear();
      return out;
    }
    AngleReconstruction rec;
    rec.pixels = std::move(r.pixels);
    rec.values = std::move(r.values);
    rec.measured.assign(pairs_.size(), false);
    for (const auto& [p, image] : angleImages_) rec.measured[p] = true;
    out.reconstruction = std::move(rec);
    angleImages_.clear();
    return out;
  }

  std::vector<std::string> finish() override { return metering_.summary(); }

private:
  /// Measured to the steered target: a chosen pair at a non-basis angle (OURS and
  /// PCA_STEERED_METERED), not an angle being measured fully.
  bool steered(const ExecStep& step) const {
    return steeredMetering_ && !step.basis && !fullyMeasured_.count(step.turntableDeg);
  }

  void buildModel(FollowUp& out) {
    out.decisions = planner_.buildModel();
    store::PcaRecord pca;
    const std::size_t P = pairs_.size();
    pca.mean.assign(planner_.model().mean.data(), planner_.model().mean.data() + P);
    const Eigen::MatrixXd b = planner_.model().basis(planner_.rank());
    for (Eigen::Index c = 0; c < b.cols(); ++c)
      for (Eigen::Index r = 0; r < b.rows(); ++r) pca.basis.push_back(b(r, c));
    for (std::size_t c = 0; c < planner_.rank(); ++c)
      pca.eigenvalues.push_back(planner_.model().eigenvalues[static_cast<Eigen::Index>(c)]);
    for (std::size_t p : planner_.selectedPairs()) pca.selectedPairs.push_back(static_cast<std::int32_t>(p));
    out.pca = std::move(pca);
    std::vector<std::int32_t> chosen;
    for (std::size_t p : planner_.selectedPairs()) chosen.push_back(static_cast<std::int32_t>(p));
    std::sort(chosen.begin(), chosen.end());  // excitation-major: the illumination filter moves least
    for (double deg : plan_.turntableDeg) {
      if (std::find(plan_.basisDeg.begin(), plan_.basisDeg.end(), deg) != plan_.basisDeg.end()) continue;
      for (ExecStep& e : stepsForAngle(deg, chosen, plan_.bracket, 0)) out.measureLater.push_back(std::move(e));
    }
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  Metering metering_;
  AdaptivePlanner planner_;
  bool steeredMetering_;
  std::size_t basisLeft_ = 0;
  std::map<std::size_t, PairImage> angleImages_;
  std::set<double> fullyMeasured_;
};

}  // namespace

std::unique_ptr<AcquisitionStrategy> makeStrategy(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config) {
  if (adaptiveStrategy(plan.strategy)) return std::make_unique<PcaSteered>(plan, pairs, config);
  return std::make_unique<PlannedSteps>(plan, pairs, config);
}

}  // namespace brrdf::acquisition
