// test_metering.cpp — metered HDR brackets: predicted variance, exact stabbing, scene brackets.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "brrdf/core/error.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/metering.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

/// The simulated camera (simulator/sensor.hpp defaults), independent of the metering code:
/// Poisson photo- and dark electrons, full well, Gaussian read noise, 16-bit quantization.
struct Camera {
  double gainDnPerElectron = 0.25;
  double readNoiseDn = 2.4;
  double blackLevelDn = 100.0;
  double darkCurrentEPerS = 2.0;
  double fullWellElectrons = 240000.0;
  std::mt19937 rng{4242};

  std::uint16_t expose(double electronsPerS, double tS) {
    std::poisson_distribution<long long> electrons((electronsPerS + darkCurrentEPerS) * tS);
    const double e = std::min(static_cast<double>(electrons(rng)), fullWellElectrons);
    std::normal_distribution<double> read(0.0, readNoiseDn);
    const double dn = std::round(blackLevelDn + gainDnPerElectron * e + read(rng));
    return static_cast<std::uint16_t>(std::clamp(dn, 0.0, 65535.0));
  }

  /// What the merge is told (as sim::SensorConfig::noiseModel does it).
  [[nodiscard]] SensorNoiseModel model() const {
    SensorNoiseModel m;
    m.conversionGainDnPerElectron = gainDnPerElectron;
    m.readNoiseDn = std::sqrt(readNoiseDn * readNoiseDn + 1.0 / 12.0);
    m.blackLevelDn = blackLevelDn;
    m.saturationDn =
        static_cast<std::uint16_t>(blackLevelDn + 0.95 * gainDnPerElectron * fullWellElectrons);
    return m;
  }
  [[nodiscard]] double darkRateDnPerS() const { return darkCurrentEPerS * gainDnPerElectron; }
  /// A metering target for this camera's dark current.
  [[nodiscard]] MeteringTarget target(double snr, double floorRateDnPerS) const {
    MeteringTarget t;
    t.darkRateDnPerS = darkRateDnPerS();
    t.snr = snr;
    t.floorRateDnPerS = floorRateDnPerS;
    return t;
  }
};

double requiredVariance(double rate, const MeteringTarget& target) {
  const double sigma = std::max(std::max(rate, 0.0), target.floorRateDnPerS) / target.snr;
  return sigma * sigma;
}

bool meets(double rate, const Bracket& bracket, const SensorNoiseModel& noise,
           const MeteringTarget& target) {
  const double v = predictedMergedVariance(rate, bracket.exposuresUs, noise, target.darkRateDnPerS);
  return v <= requiredVariance(rate, target) * (1.0 + 1e-9);
}

double headroomDn(const SensorNoiseModel& noise, const MeteringTarget& target) {
  return target.headroom * (static_cast<double>(noise.saturationDn) - noise.blackLevelDn);
}

}  // namespace

TEST_CASE("ladders: the paper's bracket and geometric ladders", "[metering]") {
  const ExposureLadder paper = ExposureLadder::paper();
  REQUIRE(paper.exposuresUs.size() == 15);
  CHECK(paper.exposuresUs.front() == Approx(1000.0));
  CHECK(paper.exposuresUs.back() == Approx(16.384e6));
  for (std::size_t i = 1; i < paper.exposuresUs.size(); ++i)
    CHECK(paper.exposuresUs[i] == Approx(2.0 * paper.exposuresUs[i - 1]));

  const ExposureLadder fine = ExposureLadder::geometric(100.0, 1e6, std::sqrt(10.0));
  CHECK(fine.exposuresUs.size() == 9);  // 100 µs … 1 s in half decades

  const MeteringTarget target;
  const Bracket fixed = fixedBracket(paper, target);
  CHECK(fixed.exposuresUs.size() == 15);
  CHECK(fixed.costS == Approx(32.767 + 15 * 0.35));  // Σ t + 15 readouts = 38.0 s
  MeteringTarget capped;
  capped.maxExposureUs = 1.1e6;
  CHECK(fixedBracket(paper, capped).exposuresUs.size() == 11);  // 1 ms … 1.024 s
}

TEST_CASE("predictedMergedVariance matches a real HdrMerger merge of simulated frames",
          "[metering]") {
  Camera camera;
  const SensorNoiseModel noise = camera.model();
  const std::vector<double> bracketUs{1000.0, 10000.0, 100000.0, 1e6, 4e6};
  const int n = 20000;
  // Dim (read-noise dominated), mid (shot-noise dominated, every frame used) and bright (the
  // 4 s frame saturates and must be excluded from the prediction as from the merge).
  for (const double rate : {20.0, 3000.0, 30000.0}) {
    CAPTURE(rate);
    HdrMerger merger(n, 1, noise);
    std::vector<std::uint16_t> frame(n);
    std::vector<std::uint16_t> dark(n);
    const double electronsPerS = rate / camera.gainDnPerElectron;
    for (const double tUs : bracketUs) {
      for (int i = 0; i < n; ++i) {
        frame[static_cast<std::size_t>(i)] = camera.expose(electronsPerS, tUs * 1e-6);
        dark[static_cast<std::size_t>(i)] = camera.expose(0.0, tUs * 1e-6);
      }
      merger.add(frame, dark, tUs);
    }
    const HdrImage image = merger.result();
    double mean = 0.0;
    for (const float r : image.radianceDnPerS) mean += static_cast<double>(r);
    mean /= n;
    double empirical = 0.0;
    for (const float r : image.radianceDnPerS) {
      const double d = static_cast<double>(r) - mean;
      empirical += d * d;
    }
    empirical /= n - 1;
    const double predicted =
        predictedMergedVariance(rate, bracketUs, noise, camera.darkRateDnPerS());
    CHECK(mean == Approx(rate).epsilon(0.01));
    CHECK(empirical == Approx(predicted).epsilon(0.05));  // σ of the estimate ≈ 1 %
    // The merger's own per-pixel variance is the same quantity.
    CHECK(static_cast<double>(image.varianceDn2PerS2[0]) == Approx(predicted).epsilon(0.1));
  }

  // Every frame saturated: no information.
  CHECK(std::isinf(predictedMergedVariance(1e9, bracketUs, noise, 0.5)));
  CHECK(std::isinf(predictedMergedVariance(1.0, std::vector<double>{}, noise, 0.5)));
  CHECK_THROWS_AS(predictedMergedVariance(1.0, std::vector<double>{0.0}, noise, 0.5),
                  InvalidInput);
}

TEST_CASE("one pixel: a single exposure, the shortest that meets the SNR", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  MeteringTarget target;
  target.darkRateDnPerS = camera.darkRateDnPerS();
  for (const double rate : {300.0, 2000.0, 20000.0, 1e5, 5e5}) {
    CAPTURE(rate);
    const std::vector<float> rates{static_cast<float>(rate)};
    const Bracket bracket = meterBracket(rates, ladder, noise, target);
    REQUIRE(bracket.exposuresUs.size() == 1);
    CHECK(bracket.pixelsUnmet == 0);
    const double t = bracket.exposuresUs[0];
    CHECK(bracket.costS == Approx(t * 1e-6 + target.readoutS));
    CHECK(meets(rate, bracket, noise, target));
    CHECK((rate + target.darkRateDnPerS) * t * 1e-6 < headroomDn(noise, target));
    const auto it = std::find(ladder.exposuresUs.begin(), ladder.exposuresUs.end(), t);
    REQUIRE(it != ladder.exposuresUs.end());
    if (it != ladder.exposuresUs.begin()) {
      const Bracket shorter{{*(it - 1)}, 0.0, 0};
      CHECK_FALSE(meets(rate, shorter, noise, target));
    }
  }
  // rate 2000 DN/s at SNR 100 needs σ ≤ 20 DN/s: 1.024 s gives ≈ 22, 2.048 s ≈ 15.7.
  const std::vector<float> rates{2000.0f};
  CHECK(meterBracket(rates, ladder, noise, target).exposuresUs[0] == Approx(2.048e6));
}

TEST_CASE("a bright highlight over a dim body gets a short and a long exposure", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  MeteringTarget target;
  target.snr = 30.0;
  target.darkRateDnPerS = camera.darkRateDnPerS();
  const double body = 100.0;
  const double highlight = 2e6;
  std::vector<float> rates(10000, static_cast<float>(body));
  std::fill(rates.begin(), rates.begin() + 50, static_cast<float>(highlight));
  const Bracket bracket = meterBracket(rates, ExposureLadder::paper(), noise, target);
  REQUIRE(bracket.exposuresUs.size() >= 2);
  CHECK(bracket.pixelsUnmet == 0);
  REQUIRE(std::is_sorted(bracket.exposuresUs.begin(), bracket.exposuresUs.end()));
  const double shortS = bracket.exposuresUs.front() * 1e-6;
  CHECK((highlight + target.darkRateDnPerS) * shortS < headroomDn(noise, target));
  CHECK(meets(highlight, bracket, noise, target));
  CHECK(meets(body, bracket, noise, target));
  // The body alone needs a long frame that would saturate the highlight.
  const double longS = bracket.exposuresUs.back() * 1e-6;
  CHECK(highlight * longS > static_cast<double>(noise.saturationDn));
  CHECK(bracket.costS < fixedBracket(ExposureLadder::paper(), target).costS);
}

TEST_CASE("interval stabbing is exactly optimal (brute force over all subsets)", "[metering]") {
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> costDist(0.1, 10.0);
  const std::size_t m = 8;
  std::uniform_int_distribution<std::size_t> point(0, m - 1);
  std::uniform_int_distribution<int> count(0, 12);
  for (int trial = 0; trial < 500; ++trial) {
    CAPTURE(trial);
    std::vector<double> costs(m);
    for (double& c : costs) c = costDist(rng);
    if (trial % 5 == 0)  // geometric costs, as a ladder has
      for (std::size_t k = 0; k < m; ++k) costs[k] = 0.35 + 0.001 * std::pow(2.0, k);
    std::vector<std::pair<std::size_t, std::size_t>> intervals(
        static_cast<std::size_t>(count(rng)));
    for (auto& [a, b] : intervals) {
      a = point(rng);
      b = point(rng);
      if (a > b) std::swap(a, b);
    }
    const auto stabs = [&](unsigned mask) {
      for (const auto& [a, b] : intervals) {
        bool hit = false;
        for (std::size_t k = a; k <= b; ++k) hit = hit || ((mask >> k) & 1u) != 0;
        if (!hit) return false;
      }
      return true;
    };
    double best = std::numeric_limits<double>::infinity();
    for (unsigned mask = 0; mask < (1u << m); ++mask) {
      if (!stabs(mask)) continue;
      double c = 0.0;
      for (std::size_t k = 0; k < m; ++k)
        if ((mask >> k) & 1u) c += costs[k];
      best = std::min(best, c);
    }
    const std::vector<std::size_t> chosen = minimumCostStabbing(costs, intervals);
    unsigned mask = 0;
    double c = 0.0;
    for (const std::size_t k : chosen) {
      REQUIRE(k < m);
      mask |= 1u << k;
      c += costs[k];
    }
    CHECK(std::is_sorted(chosen.begin(), chosen.end()));
    CHECK(stabs(mask));
    CHECK(c == Approx(best).margin(1e-12));
  }
  const std::vector<double> costs{1.0, 1.0};
  const std::vector<std::pair<std::size_t, std::size_t>> bad{{1, 0}};
  CHECK_THROWS_WITH(minimumCostStabbing(costs, bad), Contains("intervals[0]"));
}

TEST_CASE("a realistic scene: cheaper than the paper's bracket and every pixel meets the target",
          "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  std::mt19937 rng(2024);
  // 100k pixels: a quarter off the sample (0, some NaN), a diffuse body log-uniform over
  // 300 … 30 000 DN/s, and a 1 % specular highlight up to 3·10⁶ DN/s.
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<float> rates(100000);
  for (std::size_t i = 0; i < rates.size(); ++i) {
    const double x = u(rng);
    if (x < 0.25)
      rates[i] = i % 97 == 0 ? std::numeric_limits<float>::quiet_NaN() : 0.0f;
    else if (x < 0.99)
      rates[i] = static_cast<float>(300.0 * std::pow(100.0, u(rng)));
    else
      rates[i] = static_cast<float>(3e4 * std::pow(100.0, u(rng)));
  }
  for (const double snr : {20.0, 50.0, 100.0}) {
    CAPTURE(snr);
    MeteringTarget target;
    target.snr = snr;
    target.darkRateDnPerS = camera.darkRateDnPerS();
    target.floorRateDnPerS = 1000.0;  // below this an absolute σ ≤ 1000/snr DN/s suffices
    const Bracket bracket = meterBracket(rates, ladder, noise, target);
    const Bracket fixed = fixedBracket(ladder, target);
    CHECK(bracket.pixelsUnmet == 0);
    CHECK(bracket.costS <= fixed.costS);
    CHECK(bracket.exposuresUs.size() < fixed.exposuresUs.size());
    std::size_t failing = 0;
    for (const float r : rates) {
      const double rate = std::isfinite(r) ? static_cast<double>(r) : 0.0;
      if (!meets(rate, bracket, noise, target)) ++failing;
    }
    CHECK(failing == 0);
  }
}

TEST_CASE("pixels out of reach are counted unmet and get a best-effort exposure", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  MeteringTarget target;
  target.darkRateDnPerS = camera.darkRateDnPerS();

  // 1 DN/s at SNR 100 would need σ ≤ 0.01 DN/s: hopeless even at 16 s.
  std::vector<float> dim{1.0f};
  Bracket bracket = meterBracket(dim, ladder, noise, target);
  CHECK(bracket.pixelsUnmet == 1);
  REQUIRE(bracket.exposuresUs.size() == 1);
  CHECK(bracket.exposuresUs[0] == Approx(16.384e6));  // the longest allowed
  target.maxExposureUs = 1e6;
  bracket = meterBracket(dim, ladder, noise, target);
  CHECK(bracket.pixelsUnmet == 1);
  CHECK(bracket.exposuresUs[0] == Approx(512000.0));  // the cap is respected

  // The same pixel with a floor is reachable: it needs only σ ≤ floor/snr.
  target.maxExposureUs = 16.384e6;
  target.floorRateDnPerS = 5000.0;
  bracket = meterBracket(dim, ladder, noise, target);
  CHECK(bracket.pixelsUnmet == 0);
  CHECK(meets(1.0, bracket, noise, target));

  // Too bright even at 1 ms (10⁸ DN/s · 1 ms ≫ full well): unmet, given the shortest frame.
  target.floorRateDnPerS = 0.0;
  std::vector<float> mixed{1e8f, 2000.0f, 0.5f};
  bracket = meterBracket(mixed, ladder, noise, target);
  CHECK(bracket.pixelsUnmet == 2);
  CHECK(bracket.exposuresUs.front() == Approx(1000.0));
  CHECK(meets(2000.0, bracket, noise, target));

  // Nothing required (all off-sample, no floor): one frame, the cheapest.
  std::vector<float> off(100, 0.0f);
  bracket = meterBracket(off, ladder, noise, target);
  CHECK(bracket.pixelsUnmet == 0);
  REQUIRE(bracket.exposuresUs.size() == 1);
  CHECK(bracket.exposuresUs[0] == Approx(1000.0));
}

TEST_CASE("a per-pixel floor scale: a pixel whose bin value is r / g needs its floor times g", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  MeteringTarget target = camera.target(100.0, 5000.0);
  // Two dark pixels (rate 10 DN/s): at scale 1 σ ≤ 50 DN/s, at scale 0.1 (the rim) σ ≤ 5 DN/s.
  const std::vector<float> rates{10.0f, 10.0f};
  const Bracket plain = meterBracket(rates, ladder, noise, target);
  const std::vector<float> scale{1.0f, 0.1f};
  target.floorScale = scale;
  const Bracket scaled = meterBracket(rates, ladder, noise, target);
  CHECK(plain.exposuresUs.size() == 1);
  CHECK(scaled.exposuresUs.back() > plain.exposuresUs.back() * 4.0);  // read-noise limited: σ ∝ 1/t
  CHECK(std::sqrt(predictedMergedVariance(10.0, scaled.exposuresUs, noise, target.darkRateDnPerS)) <= 5.0);
  CHECK_FALSE(std::sqrt(predictedMergedVariance(10.0, plain.exposuresUs, noise, target.darkRateDnPerS)) <= 5.0);
  // The closed loop asks the same of the pixel it merged: short at scale 0.1, met at scale 1.
  const std::vector<float> variance{30.0f * 30.0f, 30.0f * 30.0f};
  CHECK_FALSE(closedLoopExposures(rates, variance, plain.exposuresUs, ladder, noise, target).empty());
  const std::vector<float> ones{1.0f, 1.0f};
  target.floorScale = ones;
  CHECK(closedLoopExposures(rates, variance, plain.exposuresUs, ladder, noise, target).empty());
  // One scale per pixel, or none.
  const std::vector<float> three{1.0f, 1.0f, 1.0f};
  target.floorScale = three;
  CHECK_THROWS_WITH(meterBracket(rates, ladder, noise, target), Contains("target.floorScale has 3 entries for 2 pixels"));
  CHECK_THROWS_AS(closedLoopExposures(rates, variance, plain.exposuresUs, ladder, noise, target), InvalidInput);
}

TEST_CASE("metering rejects bad input, naming the field", "[metering]") {
  const SensorNoiseModel noise = Camera{}.model();
  const std::vector<float> rates{1000.0f};
  const MeteringTarget target;
  CHECK_THROWS_WITH(meterBracket(rates, ExposureLadder{}, noise, target),
                    Contains("ladder.exposuresUs"));
  CHECK_THROWS_AS(meterBracket(rates, ExposureLadder{}, noise, target), InvalidInput);
  const ExposureLadder unsorted{{1000.0, 4000.0, 2000.0}};
  CHECK_THROWS_WITH(meterBracket(rates, unsorted, noise, target), Contains("ascending"));
  CHECK_THROWS_WITH(meterBracket(rates, unsorted, noise, target), Contains("ladder.exposuresUs"));
  CHECK_THROWS_WITH(fixedBracket(unsorted, target), Contains("ladder.exposuresUs"));
  const ExposureLadder negative{{-1.0, 1000.0}};
  CHECK_THROWS_WITH(meterBracket(rates, negative, noise, target), Contains("ladder.exposuresUs[0]"));

  MeteringTarget bad = target;
  bad.snr = 0.0;
  CHECK_THROWS_WITH(meterBracket(rates, ExposureLadder::paper(), noise, bad),
                    Contains("target.snr"));
  bad.snr = -3.0;
  CHECK_THROWS_AS(meterBracket(rates, ExposureLadder::paper(), noise, bad), InvalidInput);
  bad = target;
  bad.headroom = 1.5;
  CHECK_THROWS_WITH(meterBracket(rates, ExposureLadder::paper(), noise, bad),
                    Contains("target.headroom"));
  bad = target;
  bad.maxExposureUs = 10.0;
  CHECK_THROWS_WITH(meterBracket(rates, ExposureLadder::paper(), noise, bad),
                    Contains("target.maxExposureUs"));
  bad = target;
  bad.floorRateDnPerS = -1.0;
  CHECK_THROWS_WITH(meterBracket(rates, ExposureLadder::paper(), noise, bad),
                    Contains("target.floorRateDnPerS"));

  CHECK_THROWS_WITH(ExposureLadder::geometric(1000.0, 1e6, 1.0), Contains("ratio"));
  CHECK_THROWS_WITH(ExposureLadder::geometric(0.0, 1e6, 2.0), Contains("minUs"));
  CHECK_THROWS_WITH(ExposureLadder::geometric(1000.0, 10.0, 2.0), Contains("maxUs"));
  CHECK_THROWS_AS(ExposureLadder::geometric(1000.0, 1e6, std::nan("")), InvalidInput);
}

TEST_CASE("the highlight pass: repeats bring the pixels above the threshold to the highlight's SNR", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  MeteringTarget target = camera.target(300.0, 1e4);
  // A diffuse body at 2·10⁴ DN/s and a highlight of 20 pixels at 4·10⁶ DN/s, metered for SNR 300.
  std::vector<float> rates(1000, 2e4f);
  rates.insert(rates.end(), 20, 4e6f);
  const Bracket taken = meterBracket(rates, ladder, noise, target);
  std::vector<float> variances;
  for (float r : rates) variances.push_back(static_cast<float>(predictedMergedVariance(r, taken.exposuresUs, noise, target.darkRateDnPerS)));
  REQUIRE(closedLoopExposures(rates, variances, taken.exposuresUs, ladder, noise, target).empty());  // the step's target is met

  MeteringTarget highlight = target;
  highlight.snr = 600.0;
  const double threshold = 4e4;
  const double before = std::sqrt(variances.back()) / rates.back();
  REQUIRE(before > 1.05 / highlight.snr);  // SNR 300 territory: short of 600
  const std::vector<double> added = highlightExposures(rates, variances, taken.exposuresUs, threshold, highlight, noise, 4);
  REQUIRE_FALSE(added.empty());
  std::vector<double> all = taken.exposuresUs;
  all.insert(all.end(), added.begin(), added.end());
  const double after = std::sqrt(predictedMergedVariance(rates.back(), all, noise, target.darkRateDnPerS)) / rates.back();
  CHECK(after <= 1.05 / highlight.snr);
  // The diffuse body is not the pass': its repeats are short frames of the highlight's length.
  CHECK(*std::max_element(added.begin(), added.end()) <= *std::min_element(taken.exposuresUs.begin(), taken.exposuresUs.end()) * 8.0 + 1.0);

  // Nothing above the threshold, too few pixels short, or the highlight's SNR already met: no repeats.
  CHECK(highlightExposures(rates, variances, taken.exposuresUs, 5e6, highlight, noise, 4).empty());
  CHECK(highlightExposures(rates, variances, taken.exposuresUs, threshold, highlight, noise, 21).empty());
  std::vector<float> met = variances;
  for (std::size_t i = 1000; i < met.size(); ++i) met[i] = static_cast<float>(std::pow(rates[i] / 700.0, 2));
  CHECK(highlightExposures(rates, met, taken.exposuresUs, threshold, highlight, noise, 4).empty());
  // A clipped highlight pixel (+inf) is the closed loop's.
  std::vector<float> clipped = variances;
  for (std::size_t i = 1000; i < clipped.size(); ++i) clipped[i] = std::numeric_limits<float>::infinity();
  CHECK(highlightExposures(rates, clipped, taken.exposuresUs, threshold, highlight, noise, 4).empty());
  const std::vector<float> short1(3, 1.0f);
  CHECK_THROWS_AS(highlightExposures(rates, short1, taken.exposuresUs, threshold, highlight, noise, 4), InvalidInput);
}

TEST_CASE("a display-referred target: every pixel's sRGB error the same, about one exposure for all", "[metering]") {
  const Camera camera;
  const SensorNoiseModel noise = camera.model();
  const ExposureLadder ladder = ExposureLadder::paper();
  const double ref = 20000.0;  // DN/s: the level whose σ is ref / snr
  MeteringTarget tone = camera.target(300.0, 0.01 * ref);
  tone.toneExponent = 1.0 - 1.0 / 2.4;
  tone.toneReferenceDnPerS = ref;

  // The slope of the sRGB encoding above its linear toe, 1.055·(x^(1/2.4))′, at x = r / peak:
  // σ_r times it is the display error, which must not depend on r.
  const double peak = 10.0 * ref;
  const auto slope = [&](double r) { return 1.055 / 2.4 * std::pow(r / peak, 1.0 / 2.4 - 1.0) / peak; };
  const double atRef = slope(ref) * requiredSigma(tone, ref);
  CHECK(requiredSigma(tone, ref) == Approx(ref / 300.0));
  for (const double r : {0.02 * ref, 0.1 * ref, 3.0 * ref, 10.0 * ref}) {
    CAPTURE(r);
    CHECK(slope(r) * requiredSigma(tone, r) == Approx(atRef).epsilon(1e-9));
  }
  // Below the floor, the floor's σ; with p = 1 the constant SNR of before.
  CHECK(requiredSigma(tone, 0.001 * ref) == Approx(requiredSigma(tone, 0.01 * ref)));
  MeteringTarget plain = tone;
  plain.toneExponent = 1.0;
  CHECK(requiredSigma(plain, 0.1 * ref) == Approx(0.1 * ref / 300.0));

  // Photons ∝ r^(2−2p): the exposure barely moves with the rate (t ∝ r^(1−2p) = r^−0.17), where
  // a constant SNR needs 10× the time a decade down.
  std::vector<double> toneUs, plainUs;
  for (const double r : {0.05 * ref, 0.5 * ref}) {
    const std::vector<float> rates{static_cast<float>(r)};
    const Bracket a = meterBracket(rates, ladder, noise, tone);
    const Bracket b = meterBracket(rates, ladder, noise, plain);
    CHECK(a.pixelsUnmet == 0);
    CHECK(predictedMergedVariance(r, a.exposuresUs, noise, tone.darkRateDnPerS) <=
          std::pow(requiredSigma(tone, r), 2) * (1.0 + 1e-9));
    toneUs.push_back(std::accumulate(a.exposuresUs.begin(), a.exposuresUs.end(), 0.0));
    plainUs.push_back(std::accumulate(b.exposuresUs.begin(), b.exposuresUs.end(), 0.0));
  }
  CHECK(toneUs[0] <= 2.0 * toneUs[1]);
  CHECK(plainUs[0] >= 4.0 * plainUs[1]);
  // The closed loop asks the same: a merge that meets the tone target is done, a noisier one is not.
  const std::vector<float> rates{static_cast<float>(0.05 * ref)};
  const double need = requiredSigma(tone, 0.05 * ref);
  const std::vector<float> met{static_cast<float>(0.9 * need * need)}, short_{static_cast<float>(4.0 * need * need)};
  CHECK(closedLoopExposures(rates, met, {1e6}, ladder, noise, tone).empty());
  CHECK_FALSE(closedLoopExposures(rates, short_, {1e6}, ladder, noise, tone).empty());

  MeteringTarget bad = tone;
  bad.toneExponent = 0.0;
  CHECK_THROWS_WITH(meterBracket(rates, ladder, noise, bad), Contains("target.toneExponent"));
  bad.toneExponent = 1.5;
  CHECK_THROWS_AS(requiredSigma(bad, 1.0), InvalidInput);
  bad = tone;
  bad.toneReferenceDnPerS = 0.0;
  CHECK_THROWS_WITH(meterBracket(rates, ladder, noise, bad), Contains("target.toneReferenceDnPerS"));
}
