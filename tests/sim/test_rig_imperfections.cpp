// test_rig_imperfections.cpp — the rig's imperfections as rig-config fields: the sensor's dark
// fixed pattern (DSNU, hot pixels) and its warm-up over a night, the light source's drift,
// veiling glare and the tunable filters' side lobes. Each against what it must do by its
// definition: a pattern of the stated RMS and fraction, fixed from frame to frame; the black
// level and dark current at the temperature of the closed-form warm-up; the signal scaled by
// the source's factor at the frame's rig time; the glare's energy; the side lobes' throughput.
#include <catch2/catch.hpp>

#include <cmath>
#include <numeric>
#include <vector>

#include "brrdf/core/band.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/sim/rig_model.hpp"
#include "brrdf/sim/sensor.hpp"

using namespace brrdf;
using namespace brrdf::sim;
using Catch::Matchers::Contains;

namespace {

/// Per pixel, the mean over `frames` dark frames of (DN − black) / K: the dark electrons.
std::vector<double> meanDarkElectrons(const SensorConfig& s, double exposureS, int frames, std::uint64_t firstFrame,
                                      double rigTimeS = 0.0) {
  const auto n = static_cast<std::size_t>(s.widthPx * s.heightPx);
  const std::vector<float> zero(n, 0.0f);
  std::vector<std::uint16_t> frame(n);
  std::vector<double> mean(n, 0.0);
  for (int f = 0; f < frames; ++f) {
    exposeFrame(zero, exposureS, s, 5, firstFrame + static_cast<std::uint64_t>(f), frame, rigTimeS);
    for (std::size_t i = 0; i < n; ++i) mean[i] += (frame[i] - s.blackLevelDn) / s.conversionGainDnPerElectron / frames;
  }
  return mean;
}

double average(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); }

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double ma = average(a), mb = average(b);
  double ab = 0, aa = 0, bb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ab += (a[i] - ma) * (b[i] - mb), aa += (a[i] - ma) * (a[i] - ma), bb += (b[i] - mb) * (b[i] - mb);
  return ab / std::sqrt(aa * bb);
}

MaterialComponent whiteDiffuser() {
  MaterialComponent m;
  m.name = "white";
  m.reflectance = SampledSpectrum({300, 830}, {0.9, 0.9});
  return m;
}

}  // namespace

TEST_CASE("dark signal non-uniformity: a fixed pattern of the stated RMS, the same in every frame", "[sensor][imperfections]") {
  SensorConfig s;
  s.widthPx = 96, s.heightPx = 64;
  s.darkCurrentEPerS = 200.0;  // 2000 e⁻ in 10 s: shot noise 2.2 %, the pattern 30 %
  s.dsnuRms = 0.3;
  const std::vector<double> a = meanDarkElectrons(s, 10.0, 4, 0), b = meanDarkElectrons(s, 10.0, 4, 100);
  // Two independent sets of frames see the same pattern; without DSNU only noise, uncorrelated.
  CHECK(correlation(a, b) > 0.98);
  const double mean = average(a);
  double var = 0;
  for (double v : a) var += (v - mean) * (v - mean);
  var /= static_cast<double>(a.size());
  // Variance = pattern² + shot (mean/4 frames) + read (σ/K)²/4.
  const double noise = mean / 4.0 + std::pow(s.readNoiseDn / s.conversionGainDnPerElectron, 2) / 4.0;
  const double patternRms = std::sqrt(var - noise) / mean;
  INFO("mean dark " << mean << " e⁻, pattern RMS " << patternRms);
  CHECK(mean == Approx(2000.0).epsilon(0.02));  // E[max(0, 1 + 0.3 z)] = 1 + 4·10⁻⁷
  CHECK(patternRms == Approx(0.3).epsilon(0.05));
  CHECK(s.darkCurrentAt(3, 4) == s.darkCurrentAt(3, 4));

  SensorConfig flat = s;
  flat.dsnuRms = 0.0;
  CHECK(std::abs(correlation(meanDarkElectrons(flat, 10.0, 4, 0), meanDarkElectrons(flat, 10.0, 4, 100))) < 0.1);
}

TEST_CASE("hot pixels: the stated fraction, fixed, each with the stated extra dark current", "[sensor][imperfections]") {
  SensorConfig s;
  s.widthPx = 200, s.heightPx = 150;
  s.hotPixelFraction = 0.005;  // 150 expected of 30 000 (binomial σ 12)
  s.hotPixelDarkCurrentEPerS = 5000.0;
  int hot = 0;
  for (int y = 0; y < s.heightPx; ++y)
    for (int x = 0; x < s.widthPx; ++x) {
      const double d = s.darkCurrentAt(x, y);
      if (d > s.darkCurrentEPerS) {
        ++hot;
        CHECK(d == Approx(s.darkCurrentEPerS + 5000.0));
      }
    }
  CHECK(hot > 150 - 4 * 12);
  CHECK(hot < 150 + 4 * 12);
  // In an exposed dark frame: 1 s gives 5000 e⁻ = 1250 DN above the rest; exactly those pixels.
  const std::vector<double> dark = meanDarkElectrons(s, 1.0, 1, 0);
  int bright = 0, matching = 0;
  for (int y = 0; y < s.heightPx; ++y)
    for (int x = 0; x < s.widthPx; ++x) {
      const bool isBright = dark[static_cast<std::size_t>(y * s.widthPx + x)] > 2500.0;
      bright += isBright;
      matching += isBright && s.darkCurrentAt(x, y) > s.darkCurrentEPerS;
    }
  CHECK(bright == hot);
  CHECK(matching == hot);
}

TEST_CASE("the sensor's warm-up: black level and dark current follow the closed-form temperature", "[sensor][imperfections]") {
  SensorConfig s;
  s.widthPx = 64, s.heightPx = 48;
  s.darkCurrentEPerS = 20.0;
  s.warmUpKelvin = 6.3;
  s.warmUpTimeConstantS = 1800.0;
  s.blackLevelDnPerKelvin = 2.0;
  s.darkCurrentDoublingKelvin = 6.3;
  CHECK(s.temperatureRiseK(0.0) == 0.0);
  CHECK(s.temperatureRiseK(1800.0) == Approx(6.3 * (1.0 - std::exp(-1.0))).epsilon(1e-12));
  CHECK(s.temperatureRiseK(1e6) == Approx(6.3).epsilon(1e-12));

  // Dark frames of 20 s at rig time 0 and after 10 h (the rise is then 6.3 K: black + 12.6 DN,
  // dark current doubled: 400 → 800 e⁻). In electrons over K: the black level's 12.6 DN is
  // 50.4 e⁻-equivalent.
  const double before = average(meanDarkElectrons(s, 20.0, 2, 0, 0.0));
  const double after = average(meanDarkElectrons(s, 20.0, 2, 10, 36000.0));
  INFO("dark at 0 h " << before << ", at 10 h " << after << " e⁻-equivalent");
  CHECK(before == Approx(400.0).epsilon(0.01));
  const double rise = s.temperatureRiseK(36000.0);
  const double expected = 400.0 * std::exp2(rise / 6.3) + 2.0 * rise / s.conversionGainDnPerElectron;
  CHECK(after == Approx(expected).epsilon(0.01));
  CHECK(after - before > 400.0);

  s.warmUpKelvin = 50;
  CHECK_THROWS_WITH(s.validate(), Contains("warmUpKelvin"));
}

TEST_CASE("the source's drift scales every pixel by its factor at the frame's rig time", "[render][imperfections]") {
  SimRigConfig rig = SimRigConfig::defaults().withResolution(85, 64);
  rig.sourceDrift.perHour = -0.004;
  rig.sourceDrift.wanderAmplitude = 0.003;
  rig.sourceDrift.wanderPeriodS = 900.0;
  CHECK(rig.sourceDrift.powerAt(0.0) == 1.0);
  CHECK(rig.sourceDrift.powerAt(3600.0) == Approx(1.0 - 0.004).epsilon(1e-12));  // 4 whole periods
  CHECK(rig.sourceDrift.powerAt(225.0) == Approx(1.0 - 0.004 / 16 + 0.003).epsilon(1e-12));
  const Renderer renderer(rig, Material(whiteDiffuser()), 1);
  FrameState at0;
  at0.betaDeg = 40;
  FrameState later = at0;
  later.rigTimeS = 8.0 * 3600.0 + 225.0;
  const std::vector<float> a = renderer.signalRate(at0), b = renderer.signalRate(later);
  const double factor = rig.sourceDrift.powerAt(later.rigTimeS);
  std::size_t lit = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i] > 0) {
      ++lit;
      CHECK(b[i] / a[i] == Approx(factor).epsilon(1e-6));
    }
  CHECK(lit > 500);

  rig.sourceDrift.perHour = 0.01;
  CHECK_THROWS_WITH(rig.validate(), Contains("drift_per_hour"));
}

TEST_CASE("veiling glare adds its fraction of the frame's light evenly, off the sphere too", "[render][imperfections]") {
  SimRigConfig rig = SimRigConfig::defaults().withResolution(85, 64);
  const Renderer clean(rig, Material(whiteDiffuser()), 1);
  rig.strayLightFraction = 2e-3;
  const Renderer glare(rig, Material(whiteDiffuser()), 1);
  FrameState state;
  state.betaDeg = 60;
  const std::vector<float> a = clean.signalRate(state), b = glare.signalRate(state);
  double total = 0, added = 0;
  for (std::size_t i = 0; i < a.size(); ++i) total += a[i], added += b[i] - a[i];
  CHECK(added == Approx(2e-3 * total).epsilon(1e-4));  // energy: the fraction, no more
  CHECK(b[0] > 0.0f);                                  // the corner, far off the sphere
  CHECK(b[0] == Approx(2e-3 * total / static_cast<double>(a.size())).epsilon(1e-4));
}

TEST_CASE("a filter's side lobes pass a neighbour band: throughput and off-diagonal pairs", "[render][imperfections]") {
  FilterBand band;
  band.centreNm = 550, band.fwhmNm = 15, band.leakage = 0;
  const double width = band.equivalentWidthNm();
  band.sideLobeLevel = 0.03;
  band.sideLobeOffsetFwhm = 2.5;
  // Each side lobe is a Gaussian of the same width at 3 % of the peak: throughput × 1.06.
  CHECK(band.equivalentWidthNm() / width == Approx(1.06).epsilon(1e-4));
  CHECK(band.transmission(550 + 37.5) / band.peakTransmission == Approx(0.03).epsilon(1e-3));
  band.sideLobeOffsetFwhm = 0.5;
  CHECK_THROWS_WITH(band.validate(), Contains("side lobe offset"));

  // A white diffuser, excitation at 520 nm and detection at 560 nm (a non-fluorescent material:
  // only crosstalk): the filters' side lobes raise the off-diagonal signal far above the OD 4 floor.
  SimRigConfig rig = SimRigConfig::defaults().withResolution(85, 64);
  const Renderer plain(rig, Material(whiteDiffuser()), 1);
  for (auto* f : {&rig.illuminationFilter, &rig.detectionFilter}) f->sideLobeLevel = 0.03, f->sideLobeOffsetFwhm = 2.5;
  rig.validate();
  const Renderer lobed(rig, Material(whiteDiffuser()), 1);
  FrameState off;
  off.betaDeg = 40, off.illuminationNm = 520, off.detectionNm = 560;
  FrameState diagonal = off;
  diagonal.illuminationNm = 560;
  const auto sum = [](const std::vector<float>& v) { return std::accumulate(v.begin(), v.end(), 0.0); };
  const double plainCrosstalk = sum(plain.signalRate(off)) / sum(plain.signalRate(diagonal));
  const double lobedCrosstalk = sum(lobed.signalRate(off)) / sum(lobed.signalRate(diagonal));
  INFO("crosstalk 520 → 560 nm: " << plainCrosstalk << " without, " << lobedCrosstalk << " with side lobes");
  CHECK(lobedCrosstalk > 10 * plainCrosstalk);
  CHECK(lobedCrosstalk < 0.1);
}

TEST_CASE("the rig config reads every imperfection and refuses one out of range naming its key", "[rig_config][imperfections]") {
  const SimRigConfig c = parseSimRigConfig(R"(
[camera]
dsnu_rms = 0.25
hot_pixel_fraction = 2e-4
hot_pixel_dark_current_e_per_s = 3000
warm_up_kelvin = 3
warm_up_time_constant_s = 2400
black_level_dn_per_kelvin = 1.5
dark_current_doubling_kelvin = 7
stray_light_fraction = 5e-4
[source]
drift_per_hour = -0.002
wander_amplitude = 0.001
wander_period_s = 600
[illumination_filter]
side_lobe_level = 0.02
side_lobe_offset_fwhm = 3
)",
                                           "imperfect.toml");
  CHECK(c.sensor.dsnuRms == 0.25);
  CHECK(c.sensor.hotPixelFraction == 2e-4);
  CHECK(c.sensor.hotPixelDarkCurrentEPerS == 3000);
  CHECK(c.sensor.warmUpKelvin == 3);
  CHECK(c.sensor.warmUpTimeConstantS == 2400);
  CHECK(c.sensor.blackLevelDnPerKelvin == 1.5);
  CHECK(c.sensor.darkCurrentDoublingKelvin == 7);
  CHECK(c.strayLightFraction == 5e-4);
  CHECK(c.sourceDrift.perHour == -0.002);
  CHECK(c.sourceDrift.wanderAmplitude == 0.001);
  CHECK(c.sourceDrift.wanderPeriodS == 600);
  CHECK(c.illuminationFilter.sideLobeLevel == 0.02);
  CHECK(c.illuminationFilter.bandAt(500).sideLobeOffsetFwhm == 3);
  CHECK(c.detectionFilter.sideLobeLevel == 0.0);
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nhot_pixel_fraction = 0.5\n", "bad.toml"),
                    Contains("bad.toml") && Contains("hotPixelFraction"));
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nstray_light_fraction = 0.2\n", "bad.toml"), Contains("stray_light_fraction"));
  CHECK_THROWS_WITH(parseSimRigConfig("[detection_filter]\nside_lobe_level = 0.5\n", "bad.toml"), Contains("side_lobe_level"));
  CHECK_THROWS_WITH(parseSimRigConfig("[source]\nwander_period_s = 0\n", "bad.toml"), Contains("wander_period_s"));
}

TEST_CASE("frames the rig exposes carry its clock: the dark level of a frame hours later has warmed", "[rig_model][imperfections]") {
  SimRigConfig rig = SimRigConfig::defaults().withResolution(85, 64);
  rig.sensor.warmUpKelvin = 6.3;
  rig.sensor.warmUpTimeConstantS = 600.0;
  rig.sensor.blackLevelDnPerKelvin = 4.0;
  RigModel model(Material(whiteDiffuser()), rig, 3, ClockMode::kStepped);
  const auto n = static_cast<std::size_t>(85 * 64);
  std::vector<std::uint16_t> first(n), later(n);
  model.exposeAndRender(1000.0, 0, first);
  // Four hours pass (a stepped clock moves once the activity is waited for).
  const double fourHoursLaterS = model.clock().nowS() + 4.0 * 3600.0;
  model.clock().busyUntil(fourHoursLaterS);
  model.clock().observe(fourHoursLaterS);
  REQUIRE(model.clock().nowS() == Approx(fourHoursLaterS));
  model.exposeAndRender(1000.0, 1, later);
  // The corner pixel sees no sample: black level + read noise only (1 ms of dark current is
  // 0.002 e⁻). The rise after 4 h at τ = 10 min is the full 6.3 K: + 25.2 DN.
  double a = 0, b = 0;
  for (std::size_t i = 0; i < 85; ++i) a += first[i], b += later[i];
  CHECK((b - a) / 85.0 == Approx(4.0 * 6.3).margin(1.0));
}
