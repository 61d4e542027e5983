// metered_brackets.hpp — METERED brackets as every strategy takes them (internal to
// acquisition/src): the probe, the meter on the previous angle, the closed loop.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/rig_timing.hpp"

namespace brrdf::acquisition {

constexpr std::size_t kMaxMeteredSamples = 20000;  // bounds the memory kept per pair

/// The strictest a pixel's floor gets for its geometric factor (g / median g, floorScale): a
/// rim pixel at g / median g = 0.07 (cosθi = 0.05, the rim cut) would otherwise ask σ 14× below
/// the centre's — 16 s frames and repeats on a white diffuser, for pixels a bin averages with
/// many others.
constexpr float kMinFloorScale = 0.25f;

/// A pixel's floor scale: its geometric factor over the median one, no stricter than kMinFloorScale.
inline float floorScaleOf(double geometric, double medianGeometric) {
  return medianGeometric > 0 ? std::max(kMinFloorScale, static_cast<float>(geometric / medianGeometric)) : 1.0f;
}
constexpr double kProbeUs = 16000.0;                // 16 ms shows the highlight of any material here
constexpr int kClosedLoopRounds = 4;

/// The steered pairs of OURS and PCA_STEERED_METERED carry the whole reconstruction at their
/// angles (their noise is its noise): a higher SNR, and a floor at the diffuse level (PSNR
/// weighs absolute error, so pixels well below it need no more).
constexpr double kSteeredSnr = 300.0;
constexpr double kSteeredFloorFraction = 1.0;

/// The highlight: pixels brighter than kHighlightOverDiffuse × the diffuse level or than
/// kHighlightOfPeak × the brightest level seen (its 99.9th percentile, so one hot pixel does not
/// set it) — the values the PSNR's highlight counts. They take kHighlightSnrFactor × the step's
/// SNR (4× its photons: SNR 600 at the default 300; when at least kMinHighlightPixels of them
/// fall short, so one hot pixel does not cost repeats).
constexpr double kHighlightOverDiffuse = 2.0;
constexpr double kHighlightOfPeak = 0.5;
constexpr double kPeakQuantile = 0.999;
constexpr double kHighlightSnrFactor = 2.0;
constexpr double kHighlightBudget = 0.5;
constexpr std::size_t kMinHighlightPixels = 4;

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
    if (known == lastRates_.end() || known->second.rates.empty()) return {probeUs(step)};
    return meterBracket(known->second.rates, ExposureLadder{step.exposuresUs}, config_.noise,
                        target(step, steered, known->second.floorScale))
        .exposuresUs;
  }

  std::vector<double> more(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                           const AngleGeometry& geometry, bool steered) {
    if (!enabled() || ++rounds_ > kClosedLoopRounds) return {};
    Samples now = sample(hdr, geometry, true);
    MeteringTarget t = target(step, steered, now.floorScale);
    // A diagonal pair measured before any other sets the diffuse level itself: its own median so
    // far (the probe shows it), not a floor of 0 that would ask every dark pixel for the full SNR.
    if (pairs_[static_cast<std::size_t>(step.pairIndex)].isDiagonal() && !now.rates.empty()) {
      const double level = medianOf(now.rates);
      if (level > diffuseLevelDnPerS_)
        t.floorRateDnPerS = (steered ? kSteeredFloorFraction : plan_.bracket.floorFraction) * level;
    }
    std::vector<double> add =
        closedLoopExposures(now.rates, now.variances, taken, ExposureLadder{step.exposuresUs}, config_.noise, t);
    if (!add.empty() || diffuseLevelDnPerS_ <= 0) return add;
    // The target met: the highlight takes kHighlightSnrFactor × the SNR, by repeats of a short frame — a highlight
    // bin's error is the PSNR's, and a short frame costs little more than its readout.
    const double threshold = std::min(kHighlightOverDiffuse * diffuseLevelDnPerS_,
                                      kHighlightOfPeak * std::max(peakLevelDnPerS_, quantileOf(now.rates, kPeakQuantile)));
    MeteringTarget highlight = t;
    highlight.snr = kHighlightSnrFactor * t.snr;
    std::vector<double> repeats =
        highlightExposures(now.rates, now.variances, taken, threshold, highlight, config_.noise, kMinHighlightPixels);
    // A bounded extra: at most kHighlightBudget × the step's rig time so far, and never more
    // frames than the whole ladder (a metered step's file stays within the fixed bracket's). A
    // highlight in a dim pair's long step gets its repeats; a bright diffuse body, whose step is
    // short frames already, gets few. What the budget leaves short is best effort.
    if (repeats.empty()) return repeats;
    const double stepS = timing::framesS(taken, config_.timing.readoutS);
    const double repeatS = timing::frameS(repeats.front(), config_.timing.readoutS);
    const auto affordable = static_cast<std::size_t>(std::floor(kHighlightBudget * stepS / repeatS));
    const std::size_t room = step.exposuresUs.size() > taken.size() ? step.exposuresUs.size() - taken.size() : 0;
    repeats.resize(std::min({repeats.size(), affordable, room}));
    return repeats;
  }

  /// What a step is expected to take (ETAs). A pair measured before: the exposures it took at
  /// its last step of the same kind (basis / steered; the closed loop's additions and repeats
  /// included), else the bracket metered on its last rates. A pair not measured yet: what the
  /// first measurement (probe and closed loop) of the nearest pair of its kind (diagonal or not,
  /// nearest in wavelength) took; none of its kind measured yet: the whole ladder.
  [[nodiscard]] std::vector<double> predicted(const ExecStep& step, bool steered) const {
    if (!enabled()) return step.exposuresUs;
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (lastRates_.count(pair)) return predictedFor(pair, step, steered);
    // Its first measurement is at the first angle (every plan measures every pair there); a later
    // step of a pair not measured yet costs what the nearest measured pair's next step will.
    const bool first = !firstDeg_ || step.turntableDeg == *firstDeg_;
    const std::vector<double>* nearest = nullptr;
    std::size_t nearestPair = 0;
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [p, exposures] : firstTaken_) {
      if (pairs_[p].isDiagonal() != pairs_[pair].isDiagonal()) continue;  // a diagonal pair says little of a dim one
      const double d = std::hypot(pairs_[p].excitationNm - pairs_[pair].excitationNm,
                                                pairs_[p].emissionNm - pairs_[pair].emissionNm);
      if (d < best) best = d, nearest = &exposures, nearestPair = p;
    }
    if (nearest) return first ? *nearest : predictedFor(nearestPair, step, steered);
    if (lastRates_.empty() || diffuseLevelDnPerS_ <= 0) return step.exposuresUs;  // nothing known: the whole ladder
    // None of its kind measured yet (a dim off-diagonal pair while the diagonal ones set the
    // diffuse level): dark until shown otherwise — what the floor alone asks of a dark image
    // with the sphere's geometry, after the probe when it is the pair's first measurement.
    const Samples& geometry = lastRates_.begin()->second;
    const std::vector<float> dark(geometry.rates.size(), 0.0f);
    std::vector<double> bracket =
        meterBracket(dark, ExposureLadder{step.exposuresUs}, config_.noise, target(step, steered, geometry.floorScale))
            .exposuresUs;
    if (first) bracket.insert(bracket.begin(), probeUs(step));
    return bracket;
  }

  /// What the next angle of this pair is metered on; the diagonal pairs set the diffuse level.
  void remember(const ExecStep& step, bool steered, const HdrImage& hdr, const AngleGeometry& geometry,
                const std::vector<double>& exposuresUs) {
    if (!enabled()) return;
    ++steps_;
    frames_ += exposuresUs.size();
    Samples now = sample(hdr, geometry, false);
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (pairs_[pair].isDiagonal() && !now.rates.empty()) {
      const double level = medianOf(now.rates);
      if (level > diffuseLevelDnPerS_) {
        diffuseLevelDnPerS_ = level;
        meteredCache_.clear();  // every floor moved
      }
    }
    if (!now.rates.empty()) peakLevelDnPerS_ = std::max(peakLevelDnPerS_, quantileOf(now.rates, kPeakQuantile));
    // What a step metered on known rates took predicts the pair's next step of its kind; a first
    // measurement (the probe and the closed loop from it) does not: it costs more than any later one.
    if (!firstDeg_) firstDeg_ = step.turntableDeg;
    if (lastRates_.count(pair)) taken_[{pair, steered}] = exposuresUs;
    else firstTaken_[pair] = exposuresUs;
    lastRates_[pair] = std::move(now);
    meteredCache_.erase({pair, false});
    meteredCache_.erase({pair, true});
  }

  /// What remember() learned (the checkpoint's part; the prediction cache and the step at hand's
  /// dark rate and round count are not state).
  template <class Archive>
  void visitState(Archive& a) {
    a(lastRates_, taken_, firstTaken_, firstDeg_, diffuseLevelDnPerS_, peakLevelDnPerS_, steps_, frames_);
    if constexpr (Archive::kReading) meteredCache_.clear();
  }

  [[nodiscard]] std::vector<std::string> summary() const {
    if (steps_ == 0) return {};
    return {"metered brackets: " + std::to_string(steps_) + " steps, " + std::to_string(frames_) +
            " frames where the full ladder takes " + std::to_string(steps_ * plan_.bracket.exposuresUs.size()) +
            "; diffuse level " + std::to_string(diffuseLevelDnPerS_) + " DN/s"};
  }

private:
  std::vector<double> predictedFor(std::size_t pair, const ExecStep& step, bool steered) const {
    if (auto t = taken_.find({pair, steered}); t != taken_.end()) return t->second;
    auto cached = meteredCache_.find({pair, steered});
    if (cached != meteredCache_.end()) return cached->second;
    const Samples& known = lastRates_.at(pair);
    std::vector<double> bracket =
        known.rates.empty() ? step.exposuresUs
                            : meterBracket(known.rates, ExposureLadder{step.exposuresUs}, config_.noise,
                                           target(step, steered, known.floorScale))
                                  .exposuresUs;
    meteredCache_.emplace(std::make_pair(pair, steered), bracket);
    return bracket;
  }

  static double medianOf(std::vector<float> v) { return quantileOf(std::move(v), 0.5); }

  static double quantileOf(std::vector<float> v, double q) {
    if (v.empty()) return 0.0;
    const auto at = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(at), v.end());
    return double{v[at]};
  }

  double probeUs(const ExecStep& step) const {
    // The ladder's exposure nearest 16 ms (in log): a probe that clips only the highlight.
    return *std::min_element(step.exposuresUs.begin(), step.exposuresUs.end(), [](double a, double b) {
      return std::abs(std::log(a / kProbeUs)) < std::abs(std::log(b / kProbeUs));
    });
  }

  MeteringTarget target(const ExecStep& step, bool steered, const std::vector<float>& floorScale) const {
    MeteringTarget t;
    t.floorScale = floorScale;
    t.snr = steered ? kSteeredSnr : plan_.bracket.snr;
    t.floorRateDnPerS = (steered ? kSteeredFloorFraction : plan_.bracket.floorFraction) * diffuseLevelDnPerS_;
    t.maxExposureUs = step.exposuresUs.back();
    t.readoutS = config_.timing.readoutS;
    t.darkRateDnPerS = darkRateDnPerS_;
    return t;
  }

  /// What metering sees of one merged image.
  struct Samples {
    template <class Archive>
    void visitState(Archive& a) {
      a(rates, variances, floorScale);
    }
    std::vector<float> rates, variances;
    /// g / median g: the floor of each pixel (MeteringTarget::floorScale). The bins hold r / g,
    /// so the same rate noise is 1/g times larger in them at the rim: the floor is one of r / g.
    std::vector<float> floorScale;
  };

  /// The sphere's pixels (≤ kMaxMeteredSamples of them, evenly strided): rates, variances (+inf
  /// where clipped; when asked) and floor scales. A clipped pixel's rate is a lower bound; it still
  /// tells "bright".
  static Samples sample(const HdrImage& hdr, const AngleGeometry& geometry, bool withVariances) {
    Samples s;
    const std::size_t stride = std::max<std::size_t>(1, geometry.samples / kMaxMeteredSamples);
    std::size_t seen = 0;
    for (std::size_t i = 0; i < geometry.bins.bin.size(); ++i) {
      if (geometry.bins.bin[i] < 0 || seen++ % stride != 0) continue;
      const bool clipped = (hdr.flags[i] & kHdrClipped) != 0;
      s.rates.push_back(std::isfinite(hdr.radianceDnPerS[i]) ? hdr.radianceDnPerS[i] : 0.0f);
      if (withVariances) s.variances.push_back(clipped ? std::numeric_limits<float>::infinity() : hdr.varianceDn2PerS2[i]);
      s.floorScale.push_back(geometry.geometric[i]);
    }
    if (!s.floorScale.empty()) {
      const double reference = medianOf(s.floorScale);
      for (float& g : s.floorScale) g = floorScaleOf(g, reference);
    }
    return s;
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  const EngineConfig& config_;
  ExposureLadder ladder_;
  std::map<std::size_t, Samples> lastRates_;
  std::map<std::pair<std::size_t, bool>, std::vector<double>> taken_;  // (pair, steered) → its last step's frames
  std::map<std::size_t, std::vector<double>> firstTaken_;               // pair → its first measurement's frames
  std::optional<double> firstDeg_;                                       // the angle of the first step measured
  mutable std::map<std::pair<std::size_t, bool>, std::vector<double>> meteredCache_;  // predictions metered on lastRates_
  double diffuseLevelDnPerS_ = 0.0;  // the brightest diagonal pair's median rate so far
  double peakLevelDnPerS_ = 0.0;     // the brightest step's kPeakQuantile rate so far
  double darkRateDnPerS_ = 0.0;
  int rounds_ = 0;
  std::uint64_t steps_ = 0, frames_ = 0;
};

/// What every strategy of this library shares: the plan's steps as expanded (the dark series is
/// the engine's), and brackets taken through Metering — steered() says which steps take the
/// steered target.
class PlannedMeteredStrategy : public AcquisitionStrategy {
public:
  PlannedMeteredStrategy(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : plan_(plan), pairs_(pairs), metering_(plan, pairs, config) {}

  std::vector<ExecStep> initialSteps() override {
    std::vector<ExecStep> steps = expandPlan(plan_, pairs_);
    steps.erase(steps.begin());
    plannedSteps_ = steps.size();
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
  bool predictionsLearn() const override { return metering_.enabled(); }
  void saveState(StateWriter& out) const override { const_cast<PlannedMeteredStrategy*>(this)->visitBase(out); }
  void loadState(StateReader& in) override { visitBase(in); }

protected:
  template <class Archive>
  void visitBase(Archive& a) {
    a(metering_, plannedSteps_);
  }

  /// Remembers a finished step for metering (and for the predictions).
  void remember(const MeasuredStep& m) { metering_.remember(m.step, steered(m.step), m.hdr, m.geometry, m.exposuresUs); }

  /// The steered angles a PCA-family plan will measure once its model is built, as the ETA
  /// charges them before it is: `k` pairs at every angle that is not a basis angle — the k
  /// diagonal pairs spread over the grid (bright, cheap: what a cost-aware choice mostly takes;
  /// every pair costs the same with a fixed bracket), metered to the steered target.
  std::vector<ExecStep> steeredAnglesGuess(std::size_t k) const {
    const std::vector<std::size_t> diagonal = pairs_.diagonalIndices();
    std::vector<std::int32_t> chosen;
    const std::size_t n = std::min(k, diagonal.size());
    for (std::size_t j = 0; j < n; ++j) chosen.push_back(static_cast<std::int32_t>(diagonal[j * diagonal.size() / n]));
    for (std::size_t j = chosen.size(); j < k && j < pairs_.size(); ++j) chosen.push_back(static_cast<std::int32_t>(j));
    std::sort(chosen.begin(), chosen.end());
    chosen.erase(std::unique(chosen.begin(), chosen.end()), chosen.end());
    return steeredSteps(chosen);
  }

  /// `pairs` (in the order given) at every non-basis angle of the plan after `afterDeg`.
  std::vector<ExecStep> steeredSteps(std::span<const std::int32_t> pairs,
                                     double afterDeg = -std::numeric_limits<double>::infinity()) const {
    std::vector<ExecStep> out;
    for (double deg : plan_.turntableDeg) {
      if (deg <= afterDeg || std::find(plan_.basisDeg.begin(), plan_.basisDeg.end(), deg) != plan_.basisDeg.end()) continue;
      for (ExecStep& e : stepsForAngle(deg, pairs, plan_.bracket, 0)) out.push_back(std::move(e));
    }
    return out;
  }

  [[nodiscard]] virtual bool steered(const ExecStep& step) const {
    (void)step;
    return false;
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  Metering metering_;
  std::size_t plannedSteps_ = 0;  ///< what initialSteps() planned (the basis, for the PCA family)
};

}  // namespace brrdf::acquisition
