// test_hdr.cpp — the HDR merge recovers true radiance with a calibrated variance.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "brrdf/core/error.hpp"
#include "brrdf/core/hdr.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

/// A physical sensor, independent of the merger's code: Poisson photo- and dark electrons,
/// Gaussian read noise, full well, 16-bit quantization and clipping.
struct SyntheticSensor {
  double gainDnPerElectron = 0.25;
  double readNoiseDn = 2.4;
  double blackLevelDn = 100.0;
  double darkCurrentEPerS = 4.0;
  double fullWellElectrons = 240000.0;  // 60000 DN of signal above black
  std::mt19937_64 rng{20101};

  std::uint16_t expose(double electronsPerS, double tS) {
    std::poisson_distribution<long long> photons((electronsPerS + darkCurrentEPerS) * tS);
    const double electrons = std::min(static_cast<double>(photons(rng)), fullWellElectrons);
    std::normal_distribution<double> read(0.0, readNoiseDn);
    const double dn = std::round(blackLevelDn + gainDnPerElectron * electrons + read(rng));
    return static_cast<std::uint16_t>(std::clamp(dn, 0.0, 65535.0));
  }

  /// What the merger is told: read noise includes the quantization step's 1/12 DN².
  SensorNoiseModel model() const {
    SensorNoiseModel m;
    m.conversionGainDnPerElectron = gainDnPerElectron;
    m.readNoiseDn = std::sqrt(readNoiseDn * readNoiseDn + 1.0 / 12.0);
    m.blackLevelDn = blackLevelDn;
    // Clipping at full well happens before the read noise, so a full pixel reads full well ± σ:
    // the threshold sits below it with margin, as on a real camera (and below non-linearity).
    m.saturationDn = static_cast<std::uint16_t>(blackLevelDn + 0.95 * gainDnPerElectron * fullWellElectrons);
    m.minSnr = 3.0;
    return m;
  }
};

/// The paper's fixed bracket: 1 ms … 16 s in powers of two (15 exposures).
std::vector<double> paperBracketUs() {
  std::vector<double> out;
  for (int k = 0; k <= 14; ++k) out.push_back(1000.0 * std::pow(2.0, k));
  return out;
}

}  // namespace

TEST_CASE("HDR merge of a Poisson + read-noise series is unbiased with calibrated variance",
          "[hdr]") {
  // 40 radiance levels spread over 6 decades, 600 pixels each.
  constexpr int kLevels = 40, kPerLevel = 600;
  const int width = kPerLevel, height = kLevels;
  std::vector<double> flux(static_cast<std::size_t>(width * height));
  for (int l = 0; l < kLevels; ++l)
    for (int x = 0; x < kPerLevel; ++x)
      flux[static_cast<std::size_t>(l * width + x)] = 2.0 * std::pow(10.0, 6.0 * l / (kLevels - 1));

  SyntheticSensor sensor;
  HdrMerger merger(width, height, sensor.model());
  std::vector<double> bracket = paperBracketUs();
  std::shuffle(bracket.begin(), bracket.end(), sensor.rng);  // order must not matter
  std::vector<std::uint16_t> frame(flux.size()), dark(flux.size());
  for (double tUs : bracket) {
    for (std::size_t i = 0; i < flux.size(); ++i) {
      frame[i] = sensor.expose(flux[i], tUs * 1e-6);
      dark[i] = sensor.expose(0.0, tUs * 1e-6);
    }
    merger.add(frame, dark, tUs);
  }
  const HdrImage hdr = merger.result();
  REQUIRE(merger.framesAdded() == 15);

  int levelsChecked = 0;
  for (int l = 0; l < kLevels; ++l) {
    double sumZ = 0, sumZ2 = 0;
    int valid = 0;
    const double truth = sensor.gainDnPerElectron * flux[static_cast<std::size_t>(l * width)];
    for (int x = 0; x < kPerLevel; ++x) {
      const auto i = static_cast<std::size_t>(l * width + x);
      if (hdr.flags[i] != kHdrValid) continue;
      const double z = (double{hdr.radianceDnPerS[i]} - truth) / std::sqrt(double{hdr.varianceDn2PerS2[i]});
      sumZ += z;
      sumZ2 += z * z;
      ++valid;
    }
    // Where the floor cut removes more than a few pixels, the survivors are a truncated (biased)
    // sample by construction: those levels test the flag, not the estimator.
    if (valid < kPerLevel * 97 / 100) continue;
    ++levelsChecked;
    const double meanZ = sumZ / valid;
    const double sdZ = std::sqrt(sumZ2 / valid - meanZ * meanZ);
    INFO("level " << l << " truth " << truth << " DN/s, valid " << valid << " mean z " << meanZ
                  << " sd z " << sdZ);
    // With 600 samples the standard error of the mean z is 0.04 and of its sd about 0.03.
    CHECK(std::abs(meanZ) < 0.2);
    CHECK(sdZ > 0.88);
    CHECK(sdZ < 1.12);
  }
  CHECK(levelsChecked >= 35);  // the merge covers the whole six decades
}

TEST_CASE("a single exposure reproduces (v − d)/t and the noise model's variance", "[hdr]") {
  SensorNoiseModel noise;
  noise.conversionGainDnPerElectron = 0.5;
  noise.readNoiseDn = 3.0;
  noise.blackLevelDn = 0.0;
  noise.minSnr = 0.0;
  HdrMerger merger(2, 1, noise);
  const std::vector<std::uint16_t> frame{1000, 50}, dark{100, 10};
  merger.add(frame, dark, 2000.0);  // 2 ms
  const HdrImage hdr = merger.result();
  CHECK(hdr.radianceDnPerS[0] == Approx(900.0 / 0.002).epsilon(1e-6));
  CHECK(hdr.radianceDnPerS[1] == Approx(40.0 / 0.002).epsilon(1e-6));
  // var(v − d) = K·v + K·d + 2σ² for a single dark frame.
  CHECK(hdr.varianceDn2PerS2[0] == Approx((0.5 * 1000 + 0.5 * 100 + 18.0) / (0.002 * 0.002)).epsilon(1e-5));
}

TEST_CASE("saturated exposures are excluded, clipped everywhere is flagged", "[hdr]") {
  SensorNoiseModel noise;
  noise.saturationDn = 60000;
  HdrMerger merger(3, 1, noise);
  const std::vector<std::uint16_t> dark{0, 0, 0};
  // Pixel 0: linear in t. Pixel 1: clipped in the long frame only. Pixel 2: clipped in both.
  merger.add(std::vector<std::uint16_t>{1000, 30000, 65535}, dark, 1000.0);
  merger.add(std::vector<std::uint16_t>{4000, 65535, 65535}, dark, 4000.0);
  const HdrImage hdr = merger.result();
  CHECK(hdr.flags[0] == kHdrValid);
  CHECK(hdr.radianceDnPerS[0] == Approx(1.0e6).epsilon(1e-5));
  CHECK(hdr.flags[1] == kHdrValid);
  CHECK(hdr.radianceDnPerS[1] == Approx(3.0e7).epsilon(1e-5));  // only the short frame counts
  CHECK(hdr.flags[2] == kHdrClipped);
  CHECK(std::isinf(hdr.varianceDn2PerS2[2]));
  CHECK(hdr.radianceDnPerS[2] == Approx(60000.0 / 0.001));  // what it is known to exceed
}

TEST_CASE("pixels below the noise floor are flagged, not dropped", "[hdr]") {
  SensorNoiseModel noise;
  noise.readNoiseDn = 10.0;
  noise.minSnr = 3.0;
  HdrMerger merger(2, 1, noise);
  merger.add(std::vector<std::uint16_t>{12, 5000}, std::vector<std::uint16_t>{0, 0}, 1000.0);
  const HdrImage hdr = merger.result();
  CHECK(hdr.flags[0] == kHdrBelowNoiseFloor);
  CHECK(hdr.radianceDnPerS[0] == Approx(12000.0).epsilon(1e-5));
  CHECK(hdr.flags[1] == kHdrValid);
}

TEST_CASE("frame order does not change the merge", "[hdr]") {
  SyntheticSensor sensor;
  const int w = 64, h = 16;
  std::vector<std::vector<std::uint16_t>> frames, darks;
  const std::vector<double> bracket = paperBracketUs();
  for (double tUs : bracket) {
    std::vector<std::uint16_t> f(static_cast<std::size_t>(w * h)), d(f.size());
    for (std::size_t i = 0; i < f.size(); ++i) {
      f[i] = sensor.expose(10.0 * static_cast<double>(i * i), tUs * 1e-6);
      d[i] = sensor.expose(0.0, tUs * 1e-6);
    }
    frames.push_back(f);
    darks.push_back(d);
  }
  HdrMerger forward(w, h, sensor.model()), backward(w, h, sensor.model());
  for (std::size_t k = 0; k < bracket.size(); ++k) forward.add(frames[k], darks[k], bracket[k]);
  for (std::size_t k = bracket.size(); k-- > 0;) backward.add(frames[k], darks[k], bracket[k]);
  const HdrImage a = forward.result(), b = backward.result();
  for (std::size_t i = 0; i < a.radianceDnPerS.size(); ++i) {
    REQUIRE(a.flags[i] == b.flags[i]);
    REQUIRE(a.radianceDnPerS[i] == Approx(b.radianceDnPerS[i]).epsilon(1e-5).margin(1e-3));
  }
}

TEST_CASE("HDR merge refuses bad input and keeps what it had", "[hdr][bad-input]") {
  HdrMerger merger(4, 2, SensorNoiseModel{});
  const std::vector<std::uint16_t> good(8, 100), small(7, 100);
  CHECK_THROWS_WITH(merger.result(), Contains("before any exposure"));
  CHECK_THROWS_WITH(merger.add(small, good, 1000), Contains("frame has 7 pixels, expected 4×2 = 8"));
  CHECK_THROWS_WITH(merger.add(good, small, 1000), Contains("dark frame has 7 pixels"));
  CHECK_THROWS_WITH(merger.add(good, good, 0.0), Contains("exposure must be finite and > 0"));
  CHECK_THROWS_WITH(merger.add(good, good, -5.0), Contains("exposure"));
  CHECK_THROWS_WITH(merger.add(good, good, NAN), Contains("exposure"));
  CHECK(merger.framesAdded() == 0);
  CHECK_THROWS_WITH(HdrMerger(0, 2, SensorNoiseModel{}), Contains("size must be positive"));
  SensorNoiseModel noReadNoise;
  noReadNoise.readNoiseDn = 0.0;
  CHECK_THROWS_WITH(HdrMerger(4, 2, noReadNoise), Contains("read noise"));
}
