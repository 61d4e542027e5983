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
#include <tuple>
#include <vector>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/rig_timing.hpp"

namespace brrdf::acquisition {

constexpr std::size_t kMaxMeteredSamples = 20000;  // bounds the memory kept per pair and angle

/// The strictest a pixel's floor gets for its geometric factor (g / median g, floorScale): a
/// rim pixel at g / median g = 0.07 (cosθi = 0.05, the rim cut) would otherwise ask σ 14× below
/// the centre's — 16 s frames and repeats on a white diffuser, for pixels a bin averages with
/// many others.
constexpr float kMinFloorScale = 0.25f;

/// A pixel's floor scale: its geometric factor over the median one, no stricter than kMinFloorScale.
inline float floorScaleOf(double geometric, double medianGeometric) {
  return medianGeometric > 0 ? std::max(kMinFloorScale, static_cast<float>(geometric / medianGeometric)) : 1.0f;
}
constexpr int kClosedLoopRounds = 4;

/// Every METERED step, basis or steered, meets the plan's bracket (snr, floor_fraction) on a
/// display-referred curve once the diffuse level d is known: σ_r ≤ d·(max(r, floor)/d)^p / snr
/// with p = 1 − 1/2.4 (core MeteringTarget::toneExponent) — the same error on every pixel of the
/// sRGB-encoded image, so a dark pixel is measured as well as the paper's 16 s frames measure it
/// where the old constant-SNR target with a floor at ½–1 × d left it 4–10× noisier, and every
/// pixel costs about the same exposure. Chosen on the tuning set (docs/study.md, "The policy").
constexpr double kMeteringToneExponent = 1.0 - 1.0 / 2.4;

/// The plan's bracket as a target about the diffuse level `level` (a rate, or f·g): its snr, a
/// floor of floorFraction × level and, once the level is known (> 0), the display curve about
/// it. The rest of the target (floor scales, exposure cap, readout, dark rate) is the caller's.
inline MeteringTarget targetAbout(double level, const BracketSpec& bracket) {
  MeteringTarget t;
  t.snr = bracket.snr;
  t.floorRateDnPerS = bracket.floorFraction * level;
  if (level > 0) {
    t.toneExponent = kMeteringToneExponent;
    t.toneReferenceDnPerS = level;
  }
  return t;
}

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
      : plan_(plan), pairs_(pairs), config_(config) {}

  [[nodiscard]] bool enabled() const { return plan_.bracket.kind == BracketKind::kMetered; }

  std::vector<double> first(const ExecStep& step, double darkRateDnPerS) {
    darkRateDnPerS_ = darkRateDnPerS;
    rounds_ = 0;
    if (!enabled()) return step.exposuresUs;
    const std::optional<Nearest> known = nearestKnown(static_cast<std::size_t>(step.pairIndex), step.turntableDeg);
    if (!known || known->rates->rates.empty()) return {probeUs(step)};
    return meterBracket(known->rates->rates, ExposureLadder{step.exposuresUs}, config_.noise,
                        target(step, *known->floorScale))
        .exposuresUs;
  }

  std::vector<double> more(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                           const AngleGeometry& geometry) {
    if (!enabled() || ++rounds_ > kClosedLoopRounds) return {};
    Samples now = sample(hdr, geometry, true);
    MeteringTarget t = target(step, now.floorScale);
    // A diagonal pair measured before any other sets the diffuse level itself: its own median so
    // far (the probe shows it), not a floor of 0 that would ask every dark pixel for the full SNR.
    if (pairs_[static_cast<std::size_t>(step.pairIndex)].isDiagonal() && !now.rates.empty()) {
      const double level = medianOf(now.rates);
      if (level > diffuseLevelDnPerS_) {
        const MeteringTarget about = targetAbout(level, plan_.bracket);
        t.floorRateDnPerS = about.floorRateDnPerS;
        t.toneExponent = about.toneExponent;
        t.toneReferenceDnPerS = about.toneReferenceDnPerS;
      }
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

  /// What a step is expected to take (ETAs). A pair seen before (surveyed or measured): the
  /// bracket metered on its rates at the nearest angle kept — what firstExposures will ask when
  /// the step comes, unless a nearer angle is measured first — charged with the closed
  /// loop's share so far (withClosedLoop). A pair not seen yet (a CUSTOM plan's): what the
  /// first measurement (probe and closed loop) of the nearest pair of its kind (diagonal or not,
  /// nearest in wavelength) took; none of its kind measured yet: the whole ladder.
  [[nodiscard]] std::vector<double> predicted(const ExecStep& step, bool steered) const {
    if (!enabled()) return step.exposuresUs;
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (nearestKnown(pair, step.turntableDeg)) return predictedFor(pair, step, steered);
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
    if (floorScaleAt_.empty() || diffuseLevelDnPerS_ <= 0) return step.exposuresUs;  // nothing known: the whole ladder
    // None of its kind measured yet (a dim off-diagonal pair while the diagonal ones set the
    // diffuse level): dark until shown otherwise — what the floor alone asks of a dark image
    // with the sphere's geometry, after the probe when it is the pair's first measurement.
    const std::vector<float>& floorScale = floorScaleAt_.begin()->second;
    const std::vector<float> dark(floorScale.size(), 0.0f);
    std::vector<double> bracket =
        meterBracket(dark, ExposureLadder{step.exposuresUs}, config_.noise, target(step, floorScale)).exposuresUs;
    if (first) bracket.insert(bracket.begin(), probeUs(step));
    return bracket;
  }

  /// A survey step's probe (StepKind::kSurvey): the pair's rates, which its first bracket is
  /// metered on; a diagonal pair's median raises the diffuse level (every floor's reference)
  /// before any bracket is taken.
  void survey(const ExecStep& step, const HdrImage& hdr, const AngleGeometry& geometry) {
    if (!enabled()) return;
    ++surveyed_;
    learnLevels(step, sample(hdr, geometry, false), true);
    if (!firstDeg_) firstDeg_ = step.turntableDeg;
  }

  /// What the pair's later steps are metered on (kept for this angle, and for good at a basis
  /// angle); the diagonal pairs set the diffuse level.
  void remember(const ExecStep& step, bool steered, const HdrImage& hdr, const AngleGeometry& geometry,
                const std::vector<double>& exposuresUs) {
    if (!enabled()) return;
    ++steps_;
    frames_ += exposuresUs.size();
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    // A first measurement of a pair never seen (a CUSTOM plan's: the probe and the closed loop
    // from it) predicts the first measurements of its neighbours.
    if (!firstDeg_) firstDeg_ = step.turntableDeg;
    if (const std::optional<Nearest> known = nearestKnown(pair, step.turntableDeg)) {
      // The closed loop's share: what the step took against the bracket metered on the rates
      // it started from (the dark rate left out: a replay does not know the live one).
      if (!known->rates->rates.empty()) {
        MeteringTarget t = target(step, *known->floorScale);
        t.darkRateDnPerS = 0.0;
        const double open = meterBracket(known->rates->rates, ExposureLadder{step.exposuresUs}, config_.noise, t).costS;
        auto& [takenS, openS] = closedLoop_[closedLoopKind(pairs_[pair].isDiagonal(), steered, known->rates->fromSurvey)];
        takenS += timing::framesS(exposuresUs, config_.timing.readoutS);
        openS += open;
      }
    } else {
      firstTaken_[pair] = exposuresUs;
    }
    if (steered) lastSteered_[pair] = exposuresUs;
    learnLevels(step, sample(hdr, geometry, false), false);
  }

  /// What remember() learned (the checkpoint's part; the prediction cache and the step at hand's
  /// dark rate and round count are not state).
  template <class Archive>
  void visitState(Archive& a) {
    a(known_, floorScaleAt_, firstTaken_, lastSteered_, closedLoop_, firstDeg_, diffuseLevelDnPerS_, peakLevelDnPerS_, steps_, frames_, surveyed_);
    if constexpr (Archive::kReading) meteredCache_.clear();
  }

  [[nodiscard]] std::vector<std::string> summary() const {
    if (steps_ == 0) return {};
    return {"metered brackets: " + std::to_string(steps_) + " steps, " + std::to_string(frames_) +
            " frames where the full ladder takes " + std::to_string(steps_ * plan_.bracket.exposuresUs.size()) +
            (surveyed_ > 0 ? ", after a probe survey of " + std::to_string(surveyed_) + " pairs" : std::string()) +
            "; diffuse level " + std::to_string(diffuseLevelDnPerS_) + " DN/s"};
  }

private:
  std::vector<double> predictedFor(std::size_t pair, const ExecStep& step, bool steered) const {
    // A steered pair measured at a steered angle before: what it took there (its closed loop
    // included) — the next steered angle is metered on that one's rates and costs much the same.
    if (steered)
      if (auto t = lastSteered_.find(pair); t != lastSteered_.end()) return t->second;
    const Nearest known = *nearestKnown(pair, step.turntableDeg);
    if (!steered || known.deg == step.turntableDeg)
      return withClosedLoop(meteredAt(pair, known.deg, step, steered), pairs_[pair].isDiagonal(), steered,
                            known.rates->fromSurvey);
    // Steered, none measured yet: the cheaper of the brackets metered on the kept angles on
    // either side. The steered angles are metered one on the next, so their costs follow their
    // neighbours rather than a basis angle at the plan's grazing end (whose lit crescent asks
    // twice what the angles before it take: docs/acquisition.md).
    const std::map<double, KnownRates>& angles = known_.at(pair);
    const auto above = angles.lower_bound(step.turntableDeg);
    double chosen = known.deg;
    if (above != angles.end() && above != angles.begin()) {
      const double lo = std::prev(above)->first, hi = above->first;
      chosen = timing::framesS(meteredAt(pair, lo, step, true), config_.timing.readoutS) <=
                       timing::framesS(meteredAt(pair, hi, step, true), config_.timing.readoutS)
                   ? lo
                   : hi;
    }
    return withClosedLoop(meteredAt(pair, chosen, step, true), pairs_[pair].isDiagonal(), true,
                          angles.at(chosen).fromSurvey);
  }

  /// The bracket metered for `step` on the pair's rates at the kept angle `deg` (cached).
  const std::vector<double>& meteredAt(std::size_t pair, double deg, const ExecStep& step, bool steered) const {
    const auto key = std::make_tuple(pair, steered, deg);
    auto cached = meteredCache_.find(key);
    if (cached == meteredCache_.end()) {
      const KnownRates& known = known_.at(pair).at(deg);
      std::vector<double> bracket =
          known.rates.empty() ? step.exposuresUs
                              : meterBracket(known.rates, ExposureLadder{step.exposuresUs}, config_.noise,
                                             target(step, floorScaleAt_.at(deg)))
                                    .exposuresUs;
      cached = meteredCache_.emplace(key, std::move(bracket)).first;
    }
    return cached->second;
  }

  /// The closed loop's record of a kind of step: diagonal pair or not, steered step or not,
  /// metered on a survey probe or on a measured step's rates (a probe's noise leaves more to it).
  static std::uint8_t closedLoopKind(bool diagonal, bool steered, bool fromSurvey) {
    return static_cast<std::uint8_t>((diagonal ? 1 : 0) | (steered ? 2 : 0) | (fromSurvey ? 4 : 0));
  }

  /// An open-loop bracket charged as the closed loop has charged such steps so far: its cost
  /// times taken / metered over the steps of its kind (closedLoopKind) — a steered kind not seen
  /// yet takes its basis kind's ratio; none seen, 1 (the bracket as metered).
  std::vector<double> withClosedLoop(std::vector<double> bracket, bool diagonal, bool steered, bool fromSurvey) const {
    auto seen = closedLoop_.find(closedLoopKind(diagonal, steered, fromSurvey));
    if (seen == closedLoop_.end() && steered) seen = closedLoop_.find(closedLoopKind(diagonal, false, fromSurvey));
    if (seen == closedLoop_.end() || seen->second.second <= 0 || bracket.empty()) return bracket;
    return withCostRatio(std::move(bracket), std::clamp(seen->second.first / seen->second.second, 0.25, 8.0));
  }

  /// A bracket whose rig time is `ratio` × the given one's, its frames kept: every frame's
  /// exposure scaled by one factor (the ETA charges only the sum).
  std::vector<double> withCostRatio(std::vector<double> bracket, double ratio) const {
    if (bracket.empty()) return bracket;
    const double readout = config_.timing.readoutS;
    const double n = static_cast<double>(bracket.size());
    const double costS = timing::framesS(bracket, readout), wantS = ratio * costS;
    const double exposureS = costS - n * readout;
    const double scale = exposureS > 0 ? std::max(0.0, wantS - n * readout) / exposureS : 1.0;
    for (double& us : bracket) us = std::max(1.0, us * scale);
    return bracket;
  }

  static double medianOf(std::vector<float> v) { return quantileOf(std::move(v), 0.5); }

  static double quantileOf(std::vector<float> v, double q) {
    if (v.empty()) return 0.0;
    const auto at = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(at), v.end());
    return double{v[at]};
  }

  static double probeUs(const ExecStep& step) { return probeExposureUs(step.exposuresUs); }

  MeteringTarget target(const ExecStep& step, const std::vector<float>& floorScale) const {
    MeteringTarget t = targetAbout(diffuseLevelDnPerS_, plan_.bracket);
    t.floorScale = floorScale;
    t.maxExposureUs = step.exposuresUs.back();
    t.readoutS = config_.timing.readoutS;
    t.darkRateDnPerS = darkRateDnPerS_;
    return t;
  }

  /// What metering sees of one merged image.
  struct Samples {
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

  /// A pair's rates at its latest angle (a survey probe's or a measured step's), and the levels they raise.
  void learnLevels(const ExecStep& step, Samples now, bool fromSurvey) {
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (pairs_[pair].isDiagonal() && !now.rates.empty()) {
      const double level = medianOf(now.rates);
      if (level > diffuseLevelDnPerS_) {
        diffuseLevelDnPerS_ = level;
        meteredCache_.clear();  // every floor moved
      }
    }
    if (!now.rates.empty()) peakLevelDnPerS_ = std::max(peakLevelDnPerS_, quantileOf(now.rates, kPeakQuantile));
    const double deg = step.turntableDeg;
    floorScaleAt_.try_emplace(deg, std::move(now.floorScale));  // the same pixels for every pair at an angle
    std::map<double, KnownRates>& angles = known_[pair];
    angles[deg] = KnownRates{std::move(now.rates), fromSurvey};
    const auto kept = [&](double a) {
      return a == deg || std::find(plan_.basisDeg.begin(), plan_.basisDeg.end(), a) != plan_.basisDeg.end();
    };
    for (auto it = angles.begin(); it != angles.end();) it = kept(it->first) ? std::next(it) : angles.erase(it);
    for (auto f = floorScaleAt_.begin(); f != floorScaleAt_.end();) {
      const bool used = std::any_of(known_.begin(), known_.end(), [&](const auto& k) { return k.second.count(f->first) > 0; });
      f = used ? std::next(f) : floorScaleAt_.erase(f);
    }
    for (auto c = meteredCache_.begin(); c != meteredCache_.end();) c = std::get<0>(c->first) == pair ? meteredCache_.erase(c) : std::next(c);
  }

  /// What a pair's rates were at an angle: the sampled pixels' rates (their floor scales are the
  /// angle's, kept once in floorScaleAt_).
  struct KnownRates {
    template <class Archive>
    void visitState(Archive& a) {
      a(rates, fromSurvey);
    }
    std::vector<float> rates;
    bool fromSurvey = false;  ///< a survey step's probe, or a measured step's merge
  };
  struct Nearest {
    const KnownRates* rates;
    double deg;
    const std::vector<float>* floorScale;
  };
  /// The pair's rates at the kept angle nearest `deg` (the smaller on a tie), if any: a steered
  /// angle is metered on the previous one or on the basis angle nearest it, never on a far one.
  std::optional<Nearest> nearestKnown(std::size_t pair, double deg) const {
    const auto angles = known_.find(pair);
    if (angles == known_.end() || angles->second.empty()) return std::nullopt;
    const std::pair<const double, KnownRates>* best = nullptr;
    for (const auto& entry : angles->second)
      if (!best || std::abs(entry.first - deg) < std::abs(best->first - deg)) best = &entry;
    return Nearest{&best->second, best->first, &floorScaleAt_.at(best->first)};
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  const EngineConfig& config_;
  std::map<std::size_t, std::map<double, KnownRates>> known_;  ///< pair → angle → its rates (nearestKnown)
  std::map<double, std::vector<float>> floorScaleAt_;             ///< angle → its sampled pixels' floor scales
  std::map<std::size_t, std::vector<double>> lastSteered_;         ///< pair → its last steered step's frames
  std::map<std::size_t, std::vector<double>> firstTaken_;               // pair → its first measurement's frames
  std::optional<double> firstDeg_;                                       // the angle of the first step measured
  /// closedLoopKind → (Σ rig time taken, Σ the open-loop bracket's) over steps metered on known rates.
  std::map<std::uint8_t, std::pair<double, double>> closedLoop_;
  mutable std::map<std::tuple<std::size_t, bool, double>, std::vector<double>> meteredCache_;  // (pair, steered, rates' angle) → bracket
  double diffuseLevelDnPerS_ = 0.0;  // the brightest diagonal pair's median rate so far
  double peakLevelDnPerS_ = 0.0;     // the brightest step's kPeakQuantile rate so far
  double darkRateDnPerS_ = 0.0;
  int rounds_ = 0;
  std::uint64_t steps_ = 0, frames_ = 0, surveyed_ = 0;
};

/// What every strategy of this library shares: the plan's steps as expanded (the dark series is
/// the engine's), and brackets taken through Metering — steered() says which steps are steered
/// (one target for all; their costs are predicted and kept apart).
class PlannedMeteredStrategy : public AcquisitionStrategy {
public:
  PlannedMeteredStrategy(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : plan_(plan), pairs_(pairs), metering_(plan, pairs, config) {}

  std::vector<ExecStep> initialSteps() override {
    std::vector<ExecStep> steps = expandPlan(plan_, pairs_);
    steps.erase(steps.begin());
    plannedSteps_ = static_cast<std::size_t>(
        std::count_if(steps.begin(), steps.end(), [](const ExecStep& s) { return s.kind == StepKind::kMeasure; }));
    return steps;
  }
  std::vector<double> firstExposures(const ExecStep& step, double darkRateDnPerS) override {
    return metering_.first(step, darkRateDnPerS);
  }
  std::vector<double> moreExposures(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                                    const AngleGeometry& geometry) override {
    return metering_.more(step, taken, hdr, geometry);
  }
  std::vector<double> predictedExposures(const ExecStep& step) const override {
    return metering_.predicted(step, steered(step));
  }
  bool predictionsLearn() const override { return metering_.enabled(); }
  void surveyed(const ExecStep& step, const HdrImage& hdr, const AngleGeometry& geometry) override {
    metering_.survey(step, hdr, geometry);
  }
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
  /// every pair costs the same with a fixed bracket), metered to the plan's target.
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
