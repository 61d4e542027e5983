// metering.cpp — metered HDR brackets: per-pixel exposure intervals, exact interval stabbing.
#include "brrdf/core/metering.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "brrdf/core/error.hpp"

namespace brrdf {

namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

void validateNoise(const SensorNoiseModel& noise) {
  if (!(noise.conversionGainDnPerElectron > 0.0) ||
      !std::isfinite(noise.conversionGainDnPerElectron))
    throw InvalidInput("metering: noise.conversionGainDnPerElectron must be finite and > 0, got " +
                       std::to_string(noise.conversionGainDnPerElectron));
  if (!(noise.readNoiseDn > 0.0) || !std::isfinite(noise.readNoiseDn))
    throw InvalidInput("metering: noise.readNoiseDn must be finite and > 0 DN, got " +
                       std::to_string(noise.readNoiseDn));
  if (!(noise.darkFramesAveraged >= 1.0) || !std::isfinite(noise.darkFramesAveraged))
    throw InvalidInput("metering: noise.darkFramesAveraged must be ≥ 1, got " +
                       std::to_string(noise.darkFramesAveraged));
  if (!(noise.blackLevelDn >= 0.0) || noise.blackLevelDn >= noise.saturationDn)
    throw InvalidInput("metering: noise.blackLevelDn " + std::to_string(noise.blackLevelDn) +
                       " DN must lie in [0, saturationDn " + std::to_string(noise.saturationDn) +
                       " DN)");
}

void validateLadder(const ExposureLadder& ladder) {
  if (ladder.exposuresUs.empty())
    throw InvalidInput("metering: ladder.exposuresUs is empty");
  for (std::size_t i = 0; i < ladder.exposuresUs.size(); ++i) {
    const double t = ladder.exposuresUs[i];
    if (!std::isfinite(t) || !(t > 0.0))
      throw InvalidInput("metering: ladder.exposuresUs[" + std::to_string(i) +
                         "] must be finite and > 0 µs, got " + std::to_string(t));
    if (i > 0 && !(t > ladder.exposuresUs[i - 1]))
      throw InvalidInput("metering: ladder.exposuresUs must be strictly ascending, but [" +
                         std::to_string(i) + "] = " + std::to_string(t) + " µs follows " +
                         std::to_string(ladder.exposuresUs[i - 1]) + " µs");
  }
}

/// Validates the ladder and the target; returns the number of ladder exposures ≤ the cap.
std::size_t validate(const ExposureLadder& ladder, const MeteringTarget& target) {
  validateLadder(ladder);
  if (!std::isfinite(target.maxExposureUs) || !(target.maxExposureUs >= ladder.exposuresUs[0]))
    throw InvalidInput("metering: target.maxExposureUs " + std::to_string(target.maxExposureUs) +
                       " µs must be finite and ≥ the shortest ladder exposure " +
                       std::to_string(ladder.exposuresUs[0]) + " µs");
  if (!std::isfinite(target.readoutS) || !(target.readoutS >= 0.0))
    throw InvalidInput("metering: target.readoutS must be finite and ≥ 0 s, got " +
                       std::to_string(target.readoutS));
  const auto end = std::upper_bound(ladder.exposuresUs.begin(), ladder.exposuresUs.end(),
                                    target.maxExposureUs);
  return static_cast<std::size_t>(end - ladder.exposuresUs.begin());
}

void validateTarget(const MeteringTarget& target) {
  if (!std::isfinite(target.snr) || !(target.snr > 0.0))
    throw InvalidInput("metering: target.snr must be finite and > 0, got " +
                       std::to_string(target.snr));
  if (!std::isfinite(target.toneExponent) || !(target.toneExponent > 0.0 && target.toneExponent <= 1.0))
    throw InvalidInput("metering: target.toneExponent must be in (0, 1], got " + std::to_string(target.toneExponent));
  if (target.toneExponent < 1.0 && !(std::isfinite(target.toneReferenceDnPerS) && target.toneReferenceDnPerS > 0.0))
    throw InvalidInput("metering: target.toneReferenceDnPerS must be finite and > 0 DN/s with toneExponent < 1, got " +
                       std::to_string(target.toneReferenceDnPerS));
  if (!std::isfinite(target.floorRateDnPerS) || !(target.floorRateDnPerS >= 0.0))
    throw InvalidInput("metering: target.floorRateDnPerS must be finite and ≥ 0 DN/s, got " +
                       std::to_string(target.floorRateDnPerS));
  if (!std::isfinite(target.headroom) || !(target.headroom > 0.0) || target.headroom > 1.0)
    throw InvalidInput("metering: target.headroom must lie in (0, 1], got " +
                       std::to_string(target.headroom));
  if (!std::isfinite(target.darkRateDnPerS) || !(target.darkRateDnPerS >= 0.0))
    throw InvalidInput("metering: target.darkRateDnPerS must be finite and ≥ 0 DN/s, got " +
                       std::to_string(target.darkRateDnPerS));
}

double cleanRate(double r) { return std::isfinite(r) && r > 0.0 ? r : 0.0; }

/// The floor of pixel i: floorRateDnPerS, times its floorScale entry when there are any.
double floorOf(const MeteringTarget& target, std::size_t i) {
  return target.floorScale.empty() ? target.floorRateDnPerS
                                   : target.floorRateDnPerS * cleanRate(double{target.floorScale[i]});
}

/// σ_r required of pixel i at rate r (its floor applied, then the tone curve; MeteringTarget).
double sigmaRequired(const MeteringTarget& target, double r, std::size_t i) {
  const double level = std::max(r, floorOf(target, i));
  if (target.toneExponent >= 1.0) return level / target.snr;
  const double ref = target.toneReferenceDnPerS;
  return ref * std::pow(level / ref, target.toneExponent) / target.snr;
}

void checkFloorScale(const MeteringTarget& target, std::size_t rates) {
  if (!target.floorScale.empty() && target.floorScale.size() != rates)
    throw InvalidInput("metering: target.floorScale has " + std::to_string(target.floorScale.size()) +
                       " entries for " + std::to_string(rates) + " pixels");
}

/// Exact stabbing DP on minB[a] = smallest right end of the intervals starting at a (kNone:
/// none). Returns ascending point indices.
std::vector<std::size_t> stab(std::span<const double> costs, std::span<const std::size_t> minB) {
  const std::size_t m = costs.size();
  // sufMinB[j] = min right end over intervals with left end ≥ j; sufMinB[m] = none.
  std::vector<std::size_t> sufMinB(m + 1, kNone);
  for (std::size_t j = m; j-- > 0;) sufMinB[j] = std::min(sufMinB[j + 1], minB[j]);
  if (sufMinB[0] == kNone) return {};

  // f[k]: cheapest set whose last point is k and which stabs every interval ending before k.
  // The step j → k (j = none for the first point) is legal iff no interval lies strictly
  // between: sufMinB[j + 1] ≥ k.
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> f(m, inf);
  std::vector<std::size_t> parent(m, kNone);
  for (std::size_t k = 0; k < m; ++k) {
    if (sufMinB[0] >= k) f[k] = costs[k];
    for (std::size_t j = 0; j < k; ++j) {
      if (f[j] < inf && sufMinB[j + 1] >= k && f[j] + costs[k] < f[k]) {
        f[k] = f[j] + costs[k];
        parent[k] = j;
      }
    }
  }
  std::size_t best = kNone;
  for (std::size_t k = 0; k < m; ++k)
    if (sufMinB[k + 1] == kNone && f[k] < inf && (best == kNone || f[k] < f[best])) best = k;
  std::vector<std::size_t> chosen;
  for (std::size_t k = best; k != kNone; k = parent[k]) chosen.push_back(k);
  std::reverse(chosen.begin(), chosen.end());
  return chosen;
}

}  // namespace

double requiredSigma(const MeteringTarget& target, double rateDnPerS, std::size_t pixel) {
  validateTarget(target);
  if (!target.floorScale.empty() && pixel >= target.floorScale.size())
    throw InvalidInput("metering: pixel " + std::to_string(pixel) + " beyond target.floorScale's " +
                       std::to_string(target.floorScale.size()) + " entries");
  return sigmaRequired(target, cleanRate(rateDnPerS), pixel);
}

ExposureLadder ExposureLadder::paper() { return geometric(1000.0, 16.384e6, 2.0); }

ExposureLadder ExposureLadder::geometric(double minUs, double maxUs, double ratio) {
  if (!std::isfinite(minUs) || !(minUs > 0.0))
    throw InvalidInput("exposure ladder: minUs must be finite and > 0, got " +
                       std::to_string(minUs));
  if (!std::isfinite(maxUs) || !(maxUs >= minUs))
    throw InvalidInput("exposure ladder: maxUs must be finite and ≥ minUs " +
                       std::to_string(minUs) + ", got " + std::to_string(maxUs));
  if (!std::isfinite(ratio) || !(ratio > 1.0))
    throw InvalidInput("exposure ladder: ratio must be finite and > 1, got " +
                       std::to_string(ratio));
  ExposureLadder ladder;
  const double limit = maxUs * (1.0 + 1e-9);
  // Powers rather than repeated products: no drift over a long ladder.
  for (int k = 0;; ++k) {
    const double t = minUs * std::pow(ratio, k);
    if (t > limit) break;
    ladder.exposuresUs.push_back(t);
  }
  return ladder;
}

double predictedMergedVariance(double rateDnPerS, std::span<const double> exposuresUs,
                               const SensorNoiseModel& noise, double darkRateDnPerS) {
  validateNoise(noise);
  if (!std::isfinite(darkRateDnPerS) || !(darkRateDnPerS >= 0.0))
    throw InvalidInput("metering: darkRateDnPerS must be finite and ≥ 0 DN/s, got " +
                       std::to_string(darkRateDnPerS));
  const double r = cleanRate(rateDnPerS);
  const double gain = noise.conversionGainDnPerElectron;
  const double n = noise.darkFramesAveraged;
  const double readVar = noise.readNoiseDn * noise.readNoiseDn * (1.0 + 1.0 / n);
  const double saturation = static_cast<double>(noise.saturationDn);
  double sumWeight = 0.0;
  for (std::size_t i = 0; i < exposuresUs.size(); ++i) {
    const double tUs = exposuresUs[i];
    if (!std::isfinite(tUs) || !(tUs > 0.0))
      throw InvalidInput("metering: exposuresUs[" + std::to_string(i) +
                         "] must be finite and > 0 µs, got " + std::to_string(tUs));
    const double t = tUs * 1e-6;
    const double above = (r + darkRateDnPerS) * t;  // expected raw value above black
    if (noise.blackLevelDn + above >= saturation) continue;
    const double variance = gain * above + gain * darkRateDnPerS * t / n + readVar;
    sumWeight += t * t / variance;
  }
  return sumWeight > 0.0 ? 1.0 / sumWeight : std::numeric_limits<double>::infinity();
}

Bracket fixedBracket(const ExposureLadder& ladder, const MeteringTarget& target) {
  const std::size_t m = validate(ladder, target);
  Bracket out;
  out.exposuresUs.assign(ladder.exposuresUs.begin(),
                         ladder.exposuresUs.begin() + static_cast<std::ptrdiff_t>(m));
  for (const double t : out.exposuresUs) out.costS += t * 1e-6 + target.readoutS;
  return out;
}

std::vector<std::size_t> minimumCostStabbing(
    std::span<const double> costs, std::span<const std::pair<std::size_t, std::size_t>> intervals) {
  for (std::size_t k = 0; k < costs.size(); ++k)
    if (!std::isfinite(costs[k]) || !(costs[k] >= 0.0))
      throw InvalidInput("interval stabbing: costs[" + std::to_string(k) +
                         "] must be finite and ≥ 0, got " + std::to_string(costs[k]));
  std::vector<std::size_t> minB(costs.size(), kNone);
  for (std::size_t i = 0; i < intervals.size(); ++i) {
    const auto [a, b] = intervals[i];
    if (a > b || b >= costs.size())
      throw InvalidInput("interval stabbing: intervals[" + std::to_string(i) + "] = [" +
                         std::to_string(a) + ", " + std::to_string(b) +
                         "] must satisfy first ≤ second < " + std::to_string(costs.size()));
    minB[a] = std::min(minB[a], b);
  }
  return stab(costs, minB);
}

Bracket meterBracket(std::span<const float> predictedRatesDnPerS, const ExposureLadder& ladder,
                     const SensorNoiseModel& noise, const MeteringTarget& target) {
  validateNoise(noise);
  validateTarget(target);
  checkFloorScale(target, predictedRatesDnPerS.size());
  const std::size_t m = validate(ladder, target);

  std::vector<double> tS(m);
  std::vector<double> costs(m);
  for (std::size_t k = 0; k < m; ++k) {
    tS[k] = ladder.exposuresUs[k] * 1e-6;
    costs[k] = tS[k] + target.readoutS;
  }

  const double gain = noise.conversionGainDnPerElectron;
  const double n = noise.darkFramesAveraged;
  const double dark = target.darkRateDnPerS;
  const double readVar = noise.readNoiseDn * noise.readNoiseDn * (1.0 + 1.0 / n);
  const double headroomDn =
      target.headroom * (static_cast<double>(noise.saturationDn) - noise.blackLevelDn);
  // Single-frame variance of the rate, as predictedMergedVariance computes it for one frame.
  const auto singleVariance = [&](double r, double t) {
    const double variance = gain * (r + dark) * t + gain * dark * t / n + readVar;
    return variance / (t * t);
  };
  const auto saturates = [&](double r, double t) { return (r + dark) * t >= headroomDn; };

  std::vector<std::size_t> minB(m, kNone);
  std::size_t unmet = 0;
  for (std::size_t pixel = 0; pixel < predictedRatesDnPerS.size(); ++pixel) {
    const double r = cleanRate(static_cast<double>(predictedRatesDnPerS[pixel]));
    const double sigma = sigmaRequired(target, r, pixel);
    if (!(sigma > 0.0)) continue;  // zero rate, zero floor: nothing required
    const double required = sigma * sigma;

    // b: the longest exposure that does not saturate with headroom.
    std::size_t b = 0;
    bool ok = true;
    if (saturates(r, tS[0])) {
      ok = false;  // too bright even at the shortest: best effort is the shortest
    } else {
      const double limit = r + dark > 0.0 ? headroomDn / (r + dark)
                                          : std::numeric_limits<double>::infinity();
      b = static_cast<std::size_t>(std::lower_bound(tS.begin(), tS.end(), limit) - tS.begin());
      b = b == 0 ? 0 : b - 1;  // tS[0] < limit is known
      while (b + 1 < m && !saturates(r, tS[b + 1])) ++b;  // rounding at the threshold
      while (b > 0 && saturates(r, tS[b])) --b;
    }

    std::size_t a = b;
    if (ok) {
      // Shortest t with required·t² − A·t − B ≥ 0, A = K(r + dark(1 + 1/n)), B = readVar.
      const double coefA = gain * (r + dark) + gain * dark / n;
      const double tMin =
          (coefA + std::sqrt(coefA * coefA + 4.0 * required * readVar)) / (2.0 * required);
      a = static_cast<std::size_t>(std::lower_bound(tS.begin(), tS.end(), tMin) - tS.begin());
      // Exact against the variance formula at the threshold (the root may round either way).
      while (a > 0 && singleVariance(r, tS[a - 1]) <= required) --a;
      while (a < m && singleVariance(r, tS[a]) > required) ++a;
      if (a > b) {
        a = b;
        ok = false;  // too dim at the longest unsaturated exposure
      }
    }
    if (!ok) ++unmet;
    minB[a] = std::min(minB[a], b);
  }

  Bracket out;
  out.pixelsUnmet = unmet;
  std::vector<std::size_t> chosen = stab(costs, minB);
  if (chosen.empty()) chosen.push_back(0);  // nothing required: one frame so a merge exists
  for (const std::size_t k : chosen) {
    out.exposuresUs.push_back(ladder.exposuresUs[k]);
    out.costS += costs[k];
  }
  return out;
}

std::vector<double> repeatFrames(const std::vector<float>& shortRates, std::vector<double> varianceRatio,
                                 const std::vector<double>& taken, const MeteringTarget& target,
                                 const SensorNoiseModel& noise) {
  constexpr std::size_t kMaxFrames = 16;
  if (varianceRatio.empty() || taken.size() >= kMaxFrames) return {};
  std::map<double, std::size_t> votes;
  for (const float rate : shortRates) {
    // Only frames well below the cap repeat: those of pixels limited by the well. A pixel
    // short at the cap is too dim for its target, and repeating 16 s frames for it would cost
    // more than the whole fixed bracket.
    double best = 0;
    for (double t : taken)
      if ((double{rate} + target.darkRateDnPerS) * t * 1e-6 < target.headroom * (noise.saturationDn - noise.blackLevelDn) &&
          t <= target.maxExposureUs / 8.0)
        best = std::max(best, t);
    if (best > 0) ++votes[best];
  }
  if (votes.empty()) return {};
  const double t = std::max_element(votes.begin(), votes.end(), [](const auto& a, const auto& b) {
                     return a.second < b.second;
                   })->first;
  std::sort(varianceRatio.begin(), varianceRatio.end());
  const double ratio = varianceRatio[varianceRatio.size() * 9 / 10];
  const auto have = static_cast<std::size_t>(std::count(taken.begin(), taken.end(), t));
  const auto want = static_cast<std::size_t>(std::ceil(static_cast<double>(have) * ratio));
  return std::vector<double>(std::min(want > have ? want - have : 0, kMaxFrames - taken.size()), t);
}

std::vector<double> closedLoopExposures(std::span<const float> ratesDnPerS, std::span<const float> variancesDn2PerS2,
                                        const std::vector<double>& taken, const ExposureLadder& ladder,
                                        const SensorNoiseModel& noise, const MeteringTarget& target) {
  if (taken.empty() || ratesDnPerS.size() != variancesDn2PerS2.size())
    throw InvalidInput("closedLoopExposures: need the exposures taken and one variance per rate");
  checkFloorScale(target, ratesDnPerS.size());
  const double shortestUs = *std::min_element(taken.begin(), taken.end());
  const double saturatingRate = (noise.saturationDn - noise.blackLevelDn) / (shortestUs * 1e-6);
  std::vector<float> shortRates;
  std::vector<double> shortVarianceRatio;  // merged variance / required, for unclipped short pixels
  std::vector<float> shortScale;           // their floor scales (clipped pixels' too: same order as shortRates)
  for (std::size_t i = 0; i < ratesDnPerS.size(); ++i) {
    const double var = variancesDn2PerS2[i];
    if (!std::isfinite(var)) {
      shortRates.push_back(static_cast<float>(4.0 * saturatingRate));
      if (!target.floorScale.empty()) shortScale.push_back(target.floorScale[i]);
      continue;
    }
    const double r = std::max(0.0, double{ratesDnPerS[i]});
    const double need = sigmaRequired(target, r, i);
    if (std::sqrt(var) > need * 1.05) {
      shortRates.push_back(static_cast<float>(r));
      shortVarianceRatio.push_back(var / (need * need));
      if (!target.floorScale.empty()) shortScale.push_back(target.floorScale[i]);
    }
  }
  if (shortRates.empty()) return {};
  MeteringTarget shortTarget = target;
  if (!target.floorScale.empty()) shortTarget.floorScale = shortScale;
  const Bracket more = meterBracket(shortRates, ladder, noise, shortTarget);
  std::vector<double> added;
  for (double t : more.exposuresUs)
    if (std::find(taken.begin(), taken.end(), t) == taken.end()) added.push_back(t);
  if (added.empty()) added = repeatFrames(shortRates, shortVarianceRatio, taken, target, noise);
  return added;
}

std::vector<double> highlightExposures(std::span<const float> ratesDnPerS, std::span<const float> variancesDn2PerS2,
                                       const std::vector<double>& taken, double thresholdDnPerS,
                                       const MeteringTarget& target, const SensorNoiseModel& noise,
                                       std::size_t minPixels) {
  if (taken.empty() || ratesDnPerS.size() != variancesDn2PerS2.size())
    throw InvalidInput("highlightExposures: need the exposures taken and one variance per rate");
  std::vector<float> bright;
  std::vector<double> excess;  // merged variance / required
  for (std::size_t i = 0; i < ratesDnPerS.size(); ++i) {
    const double r = ratesDnPerS[i], var = variancesDn2PerS2[i];
    if (!(r > thresholdDnPerS) || !std::isfinite(var)) continue;
    const double need = r / target.snr;
    if (std::sqrt(var) > 1.05 * need) {
      bright.push_back(static_cast<float>(r));
      excess.push_back(var / (need * need));
    }
  }
  if (bright.empty() || bright.size() < minPixels) return {};
  MeteringTarget highlight = target;
  highlight.floorScale = {};  // the floor is not this pass'
  return repeatFrames(bright, std::move(excess), taken, highlight, noise);
}

}  // namespace brrdf
