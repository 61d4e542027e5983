// sensor.cpp — fast, deterministic shot + dark + read noise, full well, quantization, clipping.
#include "brrdf/sim/sensor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace brrdf::sim {
namespace {

// xoshiro256+ seeded by splitmix64: fast, good statistical quality for simulation, and a
// stream fully determined by (seed, frame index).
struct Rng {
  std::uint64_t s[4];
  explicit Rng(std::uint64_t seed) {
    for (auto& v : s) {
      seed += 0x9e3779b97f4a7c15ull;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      v = z ^ (z >> 31);
    }
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next() {
    const std::uint64_t result = s[0] + s[3];
    const std::uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }
  /// Uniform in (0, 1]: never 0, so log() is safe.
  double uniform() { return (static_cast<double>(next() >> 11) + 1.0) * 0x1.0p-53; }
};

// Box–Muller yields normals in pairs; keep the spare.
struct NormalSource {
  Rng& rng;
  double spare = 0.0;
  bool hasSpare = false;
  double next() {
    if (hasSpare) {
      hasSpare = false;
      return spare;
    }
    const double r = std::sqrt(-2.0 * std::log(rng.uniform()));
    const double phi = 6.283185307179586 * rng.uniform();
    spare = r * std::sin(phi);
    hasSpare = true;
    return r * std::cos(phi);
  }
};

constexpr double kExactPoissonBelow = 64.0;

// Knuth's multiplication method in log space is O(μ); fine below 64 e⁻.
double poisson(Rng& rng, double mean) {
  const double limit = std::exp(-mean);
  double product = rng.uniform();
  double k = 0.0;
  while (product > limit) {
    product *= rng.uniform();
    k += 1.0;
  }
  return k;
}

}  // namespace

double SensorConfig::responseAt(int x, int y) const {
  double gain = 1.0;
  if (prnuRms > 0.0) {
    // A fixed normal deviate per pixel: splitmix64 of (pixel, seed), Box–Muller.
    auto mix = [](std::uint64_t z) {
      z += 0x9e3779b97f4a7c15ull;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      return z ^ (z >> 31);
    };
    const std::uint64_t h = mix(prnuSeed ^ mix((static_cast<std::uint64_t>(y) << 32) | static_cast<std::uint32_t>(x)));
    const double u1 = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(mix(h) >> 11) * 0x1.0p-53;
    gain += prnuRms * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }
  if (vignettingAtCorner > 0.0) {
    const double cx = 0.5 * (widthPx - 1), cy = 0.5 * (heightPx - 1);
    const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (cx * cx + cy * cy);
    gain *= 1.0 - vignettingAtCorner * r2;
  }
  return gain;
}

SensorNoiseModel SensorConfig::noiseModel() const {
  SensorNoiseModel m;
  m.conversionGainDnPerElectron = conversionGainDnPerElectron;
  m.readNoiseDn = std::sqrt(readNoiseDn * readNoiseDn + 1.0 / 12.0);
  m.blackLevelDn = blackLevelDn;
  const double wellDn = blackLevelDn + 0.95 * conversionGainDnPerElectron * fullWellElectrons;
  m.saturationDn = static_cast<std::uint16_t>(std::min(wellDn, 65535.0 - 6.0 * readNoiseDn));
  return m;
}

void SensorConfig::validate() const {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("sensor: " + what); };
  if (widthPx <= 0 || heightPx <= 0) fail("widthPx and heightPx must be > 0");
  if (!(conversionGainDnPerElectron > 0)) fail("conversionGainDnPerElectron must be > 0");
  if (!(readNoiseDn > 0)) fail("readNoiseDn must be > 0");
  if (darkCurrentEPerS < 0) fail("darkCurrentEPerS must be ≥ 0");
  if (!(fullWellElectrons > 0)) fail("fullWellElectrons must be > 0");
  if (blackLevelDn < 0 || blackLevelDn > 4096) fail("blackLevelDn must lie in [0, 4096]");
  if (readoutS < 0) fail("readoutS must be ≥ 0");
  if (!(prnuRms >= 0 && prnuRms <= 0.2)) fail("prnuRms must lie in [0, 0.2]");
  if (!(vignettingAtCorner >= 0 && vignettingAtCorner < 1)) fail("vignettingAtCorner must lie in [0, 1)");
  for (double qe : quantumEfficiency.values())
    if (qe < 0 || qe > 1) fail("quantumEfficiency values must lie in [0, 1]");
}

SampledSpectrum SensorConfig::defaultQuantumEfficiency() {
  return SampledSpectrum({300, 360, 400, 450, 500, 550, 600, 650, 700, 750, 800, 850},
                         {0.02, 0.10, 0.25, 0.42, 0.55, 0.60, 0.57, 0.50, 0.40, 0.30, 0.20, 0.10});
}

void exposeFrame(std::span<const float> signalElectronsPerS, double exposureS,
                 const SensorConfig& sensor, std::uint64_t seed, std::uint64_t frameIndex,
                 std::span<std::uint16_t> out) {
  const auto n = static_cast<std::size_t>(sensor.widthPx) * static_cast<std::size_t>(sensor.heightPx);
  if (signalElectronsPerS.size() != n || out.size() != n)
    throw std::invalid_argument("exposeFrame: buffers must hold " + std::to_string(n) + " pixels");
  if (!(exposureS > 0) || !std::isfinite(exposureS))
    throw std::invalid_argument("exposeFrame: exposure must be finite and > 0 s");
  Rng rng(seed ^ (frameIndex * 0xd1b54a32d192ed03ull));
  NormalSource normal{rng};
  const double k = sensor.conversionGainDnPerElectron;
  const double dark = sensor.darkCurrentEPerS * exposureS;
  const bool uniform = sensor.prnuRms == 0.0 && sensor.vignettingAtCorner == 0.0;
  const auto w = static_cast<std::size_t>(sensor.widthPx);
  for (std::size_t i = 0; i < n; ++i) {
    const double signal = std::max(0.0, double{signalElectronsPerS[i]});
    const double response =
        uniform || signal == 0.0 ? 1.0 : sensor.responseAt(static_cast<int>(i % w), static_cast<int>(i / w));
    const double mean = signal * response * exposureS + dark;
    double electrons = mean < kExactPoissonBelow
                           ? poisson(rng, mean)
                           : std::max(0.0, mean + std::sqrt(mean) * normal.next());
    electrons = std::min(electrons, sensor.fullWellElectrons);
    const double dn = std::round(sensor.blackLevelDn + k * electrons + sensor.readNoiseDn * normal.next());
    out[i] = static_cast<std::uint16_t>(std::clamp(dn, 0.0, 65535.0));
  }
}

}  // namespace brrdf::sim
