// metered_brackets.hpp — METERED brackets as every strategy takes them (internal to
// acquisition/src): the probe, the meter on the previous angle, the closed loop.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/metering.hpp"

namespace brrdf::acquisition {

constexpr std::size_t kMaxMeteredSamples = 20000;  // bounds the memory kept per pair
constexpr double kProbeUs = 16000.0;                // 16 ms shows the highlight of any material here
constexpr int kClosedLoopRounds = 4;

/// The steered pairs of OURS and PCA_STEERED_METERED carry the whole reconstruction at their
/// angles (their noise is its noise): a higher SNR, and a floor at the diffuse level (PSNR
/// weighs absolute error, so pixels well below it need no more).
constexpr double kSteeredSnr = 300.0;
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
    if (known == lastRates_.end() || known->second.rates.empty()) return {probeUs(step)};
    return meterBracket(known->second.rates, ExposureLadder{step.exposuresUs}, config_.noise,
                        target(step, steered, known->second.floorScale))
        .exposuresUs;
  }

  std::vector<double> more(const ExecStep& step, const std::vector<double>& taken, const HdrImage& hdr,
                           const AngleGeometry& geometry, bool steered) {
    if (!enabled() || ++rounds_ > kClosedLoopRounds) return {};
    Samples now = sample(hdr, geometry, true);
    return closedLoopExposures(now.rates, now.variances, taken, ExposureLadder{step.exposuresUs}, config_.noise,
                               target(step, steered, now.floorScale));
  }

  [[nodiscard]] std::vector<double> predicted(const ExecStep& step, bool steered) const {
    if (!enabled()) return step.exposuresUs;
    auto known = lastRates_.find(static_cast<std::size_t>(step.pairIndex));
    if (known == lastRates_.end() || known->second.rates.empty()) return step.exposuresUs;  // unknown: the whole ladder
    return meterBracket(known->second.rates, ExposureLadder{step.exposuresUs}, config_.noise,
                        target(step, steered, known->second.floorScale))
        .exposuresUs;
  }

  /// What the next angle of this pair is metered on; the diagonal pairs set the diffuse level.
  void remember(const ExecStep& step, const HdrImage& hdr, const AngleGeometry& geometry, std::size_t frames) {
    if (!enabled()) return;
    ++steps_;
    frames_ += frames;
    Samples now = sample(hdr, geometry, false);
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (pairs_[pair].isDiagonal() && !now.rates.empty()) {
      std::vector<float> sorted = now.rates;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      diffuseLevelDnPerS_ = std::max(diffuseLevelDnPerS_, double{sorted[sorted.size() / 2]});
    }
    lastRates_[pair] = std::move(now);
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
      std::vector<float> sorted = s.floorScale;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      const float reference = sorted[sorted.size() / 2];
      for (float& g : s.floorScale) g = reference > 0 ? g / reference : 1.0f;
    }
    return s;
  }

  const PlanSpec& plan_;
  const PairSet& pairs_;
  const EngineConfig& config_;
  ExposureLadder ladder_;
  std::map<std::size_t, Samples> lastRates_;
  double diffuseLevelDnPerS_ = 0.0;  // the brightest diagonal pair's median rate so far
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

protected:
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
