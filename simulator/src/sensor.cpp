// sensor.cpp — fast, deterministic shot + dark + read noise, full well, quantization, clipping.
#include "brrdf/sim/sensor.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace brrdf::sim {
namespace {

/// splitmix64's output function of z + γ: the seeding of the noise stream and the fixed patterns'
/// per-pixel hashes.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// xoshiro256+ seeded by splitmix64: fast, good statistical quality for simulation, and a
// stream fully determined by (seed, frame index).
struct Rng {
  std::uint64_t s[4];
  explicit Rng(std::uint64_t seed) {
    for (auto& v : s) {
      v = mix64(seed);
      seed += 0x9e3779b97f4a7c15ull;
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

// The fixed patterns' salts: one hash per pattern, so PRNU, DSNU and the hot pixels are
// independent of each other (PRNU's is 0: its pattern predates the others and stays the same).
constexpr std::uint64_t kPrnuSalt = 0, kDsnuSalt = 0xd5a1d5a1d5a1d5a1ull, kHotSalt = 0x407b1e57407b1e57ull;

std::uint64_t pixelHash(std::uint64_t seed, std::uint64_t salt, int x, int y) {
  return mix64((seed ^ salt) ^ mix64((static_cast<std::uint64_t>(y) << 32) | static_cast<std::uint32_t>(x)));
}

/// A fixed N(0, 1) deviate per pixel (Box–Muller on two hashes).
double fixedNormal(std::uint64_t seed, std::uint64_t salt, int x, int y) {
  const std::uint64_t h = pixelHash(seed, salt, x, y);
  const double u1 = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
  const double u2 = static_cast<double>(mix64(h) >> 11) * 0x1.0p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

/// The sensor's fixed pattern as images, computed once per sensor (every frame of a run shares
/// it; hashing 1.4 M pixels per frame would cost as much as the frame).
struct FixedPattern {
  std::vector<double> response;        // PRNU × vignetting
  std::vector<double> darkEPerS;       // DSNU and hot pixels, at the starting temperature
};

std::shared_ptr<const FixedPattern> fixedPatternOf(const SensorConfig& sensor) {
  using Key = std::tuple<int, int, double, double, double, double, double, double, std::uint64_t>;
  const Key key{sensor.widthPx,  sensor.heightPx,         sensor.prnuRms,
                sensor.vignettingAtCorner, sensor.darkCurrentEPerS, sensor.dsnuRms,
                sensor.hotPixelFraction, sensor.hotPixelDarkCurrentEPerS, sensor.prnuSeed};
  static std::mutex mutex;
  static std::map<Key, std::shared_ptr<const FixedPattern>> cache;
  std::lock_guard lock(mutex);
  if (const auto it = cache.find(key); it != cache.end()) return it->second;
  auto pattern = std::make_shared<FixedPattern>();
  const auto n = static_cast<std::size_t>(sensor.widthPx) * static_cast<std::size_t>(sensor.heightPx);
  pattern->response.resize(n);
  pattern->darkEPerS.resize(n);
  for (int y = 0; y < sensor.heightPx; ++y)
    for (int x = 0; x < sensor.widthPx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(sensor.widthPx) + static_cast<std::size_t>(x);
      pattern->response[i] = sensor.responseAt(x, y);
      pattern->darkEPerS[i] = sensor.darkCurrentAt(x, y);
    }
  if (cache.size() >= 8) cache.clear();  // a process sees a few sensors; never grow without bound
  cache.emplace(key, pattern);
  return pattern;
}

}  // namespace

double SensorConfig::responseAt(int x, int y) const {
  double gain = 1.0;
  if (prnuRms > 0.0) gain += prnuRms * fixedNormal(prnuSeed, kPrnuSalt, x, y);
  if (vignettingAtCorner > 0.0) {
    const double cx = 0.5 * (widthPx - 1), cy = 0.5 * (heightPx - 1);
    const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (cx * cx + cy * cy);
    gain *= 1.0 - vignettingAtCorner * r2;
  }
  return gain;
}

double SensorConfig::darkCurrentAt(int x, int y) const {
  double dark = darkCurrentEPerS;
  if (dsnuRms > 0.0) dark *= std::max(0.0, 1.0 + dsnuRms * fixedNormal(prnuSeed, kDsnuSalt, x, y));
  if (hotPixelFraction > 0.0) {
    const double u = static_cast<double>(pixelHash(prnuSeed, kHotSalt, x, y) >> 11) * 0x1.0p-53;
    if (u < hotPixelFraction) dark += hotPixelDarkCurrentEPerS;
  }
  return dark;
}

double SensorConfig::temperatureRiseK(double rigTimeS) const {
  if (warmUpKelvin == 0.0 || !(rigTimeS > 0.0)) return 0.0;
  return warmUpKelvin * -std::expm1(-rigTimeS / warmUpTimeConstantS);
}

bool SensorConfig::hasFixedPattern() const {
  return prnuRms > 0.0 || vignettingAtCorner > 0.0 || dsnuRms > 0.0 || hotPixelFraction > 0.0;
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
  if (!(dsnuRms >= 0 && dsnuRms <= 2)) fail("dsnuRms must lie in [0, 2]");
  if (!(hotPixelFraction >= 0 && hotPixelFraction <= 0.01)) fail("hotPixelFraction must lie in [0, 0.01]");
  if (!(hotPixelDarkCurrentEPerS >= 0 && hotPixelDarkCurrentEPerS <= 1e7))
    fail("hotPixelDarkCurrentEPerS must lie in [0, 1e7]");
  if (!(warmUpKelvin >= 0 && warmUpKelvin <= 40)) fail("warmUpKelvin must lie in [0, 40]");
  if (!(warmUpTimeConstantS > 0 && warmUpTimeConstantS <= 1e6)) fail("warmUpTimeConstantS must lie in (0, 1e6]");
  if (!(std::abs(blackLevelDnPerKelvin) <= 100)) fail("blackLevelDnPerKelvin must lie in [−100, 100]");
  if (!(darkCurrentDoublingKelvin >= 1 && darkCurrentDoublingKelvin <= 50))
    fail("darkCurrentDoublingKelvin must lie in [1, 50]");
  for (double qe : quantumEfficiency.values())
    if (qe < 0 || qe > 1) fail("quantumEfficiency values must lie in [0, 1]");
}

SampledSpectrum SensorConfig::defaultQuantumEfficiency() {
  return SampledSpectrum({300, 360, 400, 450, 500, 550, 600, 650, 700, 750, 800, 850},
                         {0.02, 0.10, 0.25, 0.42, 0.55, 0.60, 0.57, 0.50, 0.40, 0.30, 0.20, 0.10});
}

void exposeFrame(std::span<const float> signalElectronsPerS, double exposureS,
                 const SensorConfig& sensor, std::uint64_t seed, std::uint64_t frameIndex,
                 std::span<std::uint16_t> out, double rigTimeS) {
  const auto n = static_cast<std::size_t>(sensor.widthPx) * static_cast<std::size_t>(sensor.heightPx);
  if (signalElectronsPerS.size() != n || out.size() != n)
    throw std::invalid_argument("exposeFrame: buffers must hold " + std::to_string(n) + " pixels");
  if (!(exposureS > 0) || !std::isfinite(exposureS))
    throw std::invalid_argument("exposeFrame: exposure must be finite and > 0 s");
  if (!std::isfinite(rigTimeS)) throw std::invalid_argument("exposeFrame: rig time must be finite");
  Rng rng(seed ^ (frameIndex * 0xd1b54a32d192ed03ull));
  NormalSource normal{rng};
  const double k = sensor.conversionGainDnPerElectron;
  const double rise = sensor.temperatureRiseK(rigTimeS);
  const double darkGrowth = rise == 0.0 ? 1.0 : std::exp2(rise / sensor.darkCurrentDoublingKelvin);
  const double black = sensor.blackLevelDn + sensor.blackLevelDnPerKelvin * rise;
  const double uniformDark = sensor.darkCurrentEPerS * darkGrowth * exposureS;
  const std::shared_ptr<const FixedPattern> pattern = sensor.hasFixedPattern() ? fixedPatternOf(sensor) : nullptr;
  for (std::size_t i = 0; i < n; ++i) {
    const double signal = std::max(0.0, double{signalElectronsPerS[i]});
    const double response = pattern && signal != 0.0 ? pattern->response[i] : 1.0;
    const double dark = pattern ? pattern->darkEPerS[i] * darkGrowth * exposureS : uniformDark;
    const double mean = signal * response * exposureS + dark;
    double electrons = mean < kExactPoissonBelow
                           ? poisson(rng, mean)
                           : std::max(0.0, mean + std::sqrt(mean) * normal.next());
    electrons = std::min(electrons, sensor.fullWellElectrons);
    const double dn = std::round(black + k * electrons + sensor.readNoiseDn * normal.next());
    out[i] = static_cast<std::uint16_t>(std::clamp(dn, 0.0, 65535.0));
  }
}

}  // namespace brrdf::sim
