// test_sensor.cpp — the simulated sensor's statistics match its noise model.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "brrdf/sim/sensor.hpp"

using namespace brrdf::sim;

namespace {
struct Moments { double mean, variance; };
Moments moments(const std::vector<std::uint16_t>& v) {
  double s = 0, s2 = 0;
  for (auto x : v) { s += x; s2 += double(x) * x; }
  const auto count = static_cast<double>(v.size());
  const double m = s / count;
  return {m, s2 / count - m * m};
}
SensorConfig smallSensor() {
  SensorConfig s;
  s.widthPx = 400;
  s.heightPx = 250;  // 100 000 pixels
  s.quantumEfficiency = SensorConfig::defaultQuantumEfficiency();
  return s;
}
}  // namespace

TEST_CASE("mean and variance follow shot + dark + read noise", "[sim][sensor]") {
  const SensorConfig sensor = smallSensor();
  const std::size_t n = 100000;
  const double nd = 1e5;
  for (const double rate : {0.0, 20.0, 3000.0, 200000.0}) {
    const std::vector<float> signal(n, static_cast<float>(rate));
    std::vector<std::uint16_t> frame(n);
    const double t = 0.5;
    exposeFrame(signal, t, sensor, 7, 1, frame);
    const Moments m = moments(frame);
    const double electrons = (rate + sensor.darkCurrentEPerS) * t;
    const double k = sensor.conversionGainDnPerElectron;
    const double expectedMean = sensor.blackLevelDn + k * electrons;
    const double expectedVar = k * k * electrons + sensor.readNoiseDn * sensor.readNoiseDn + 1.0 / 12;
    INFO("rate " << rate << " e-/s: mean " << m.mean << " var " << m.variance);
    // Standard errors with 1e5 samples: mean ±√(var/n), variance ±var·√(2/n) ≈ 0.45 %.
    CHECK(m.mean == Approx(expectedMean).margin(5 * std::sqrt(expectedVar / nd)));
    CHECK(m.variance == Approx(expectedVar).epsilon(0.03));
  }
}

TEST_CASE("low signals are Poisson: variance equals mean in electrons", "[sim][sensor]") {
  SensorConfig sensor = smallSensor();
  sensor.readNoiseDn = 0.05;            // isolate the shot noise
  sensor.conversionGainDnPerElectron = 1.0;
  sensor.darkCurrentEPerS = 0.0;
  const std::size_t n = 100000;
  const double nd = 1e5;
  const std::vector<float> signal(n, 3.0f);  // 3 e⁻ in 1 s
  std::vector<std::uint16_t> frame(n);
  exposeFrame(signal, 1.0, sensor, 3, 0, frame);
  std::size_t zeros = 0;
  for (auto v : frame) zeros += v == static_cast<std::uint16_t>(sensor.blackLevelDn) ? 1 : 0;
  const Moments m = moments(frame);
  CHECK(m.mean - sensor.blackLevelDn == Approx(3.0).margin(0.03));
  CHECK(m.variance == Approx(3.0).epsilon(0.03));
  CHECK(double(zeros) / nd == Approx(std::exp(-3.0)).epsilon(0.05));  // P(0) of Poisson(3)
}

TEST_CASE("full well and the ADC clip, frames are deterministic under a seed", "[sim][sensor]") {
  const SensorConfig sensor = smallSensor();
  const std::size_t n = 100000;
  const std::vector<float> bright(n, 1.0e9f);
  std::vector<std::uint16_t> a(n), b(n), c(n);
  exposeFrame(bright, 1.0, sensor, 11, 5, a);
  const double wellDn = sensor.blackLevelDn + sensor.conversionGainDnPerElectron * sensor.fullWellElectrons;
  const Moments m = moments(a);
  CHECK(m.mean == Approx(wellDn).margin(0.1));
  CHECK(std::sqrt(m.variance) == Approx(std::sqrt(sensor.readNoiseDn * sensor.readNoiseDn + 1.0 / 12)).epsilon(0.05));
  CHECK(sensor.noiseModel().saturationDn < wellDn - 5 * sensor.readNoiseDn);
  exposeFrame(bright, 1.0, sensor, 11, 5, b);
  CHECK(a == b);
  exposeFrame(bright, 1.0, sensor, 11, 6, c);
  CHECK(a != c);
  CHECK_THROWS_AS(exposeFrame(bright, 0.0, sensor, 1, 1, a), std::invalid_argument);
}
