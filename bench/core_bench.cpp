// core_bench.cpp — HDR merge, bin-index image and table accumulation vs this machine's triad.
//
// Every figure is printed twice: as Google Benchmark counters, and in a closing summary as a
// fraction of the triad bandwidth measured in the same process, so noisy shared machines still
// give comparable ratios. Run: build/bench/brrdf-bench [--benchmark_repetitions=3 …]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "brrdf/core/geometry.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/core/sphere_check.hpp"
#include "brrdf/core/turntable_check.hpp"

namespace {

constexpr int kWidth = 1360, kHeight = 1024;  // the paper's camera, full frame
constexpr std::size_t kPixels = static_cast<std::size_t>(kWidth) * kHeight;
constexpr int kExposures = 15;  // 1 ms … 16 s in powers of two

// ---------------------------------------------------------------------------------------------
// STREAM triad a = b + s·c on arrays far larger than the caches: the machine's sustainable
// single-core bandwidth, counted as STREAM does (24 bytes per element, no write-allocate).
void BM_Triad(benchmark::State& state) {
  const std::size_t n = std::size_t{1} << 24;  // 3 × 128 MiB
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  const double s = 3.0;
  for (auto _ : state) {
    double* __restrict pa = a.data();
    const double* __restrict pb = b.data();
    const double* __restrict pc = c.data();
    for (std::size_t i = 0; i < n; ++i) pa[i] = pb[i] + s * pc[i];
    benchmark::DoNotOptimize(a.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * n * 3 * sizeof(double)));
}
BENCHMARK(BM_Triad)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
struct Series {
  std::vector<std::vector<std::uint16_t>> frames, darks;
  std::vector<double> exposuresUs;
};

const Series& series() {
  static const Series s = [] {
    Series out;
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> logFlux(0.0f, 6.0f);
    std::vector<double> flux(kPixels);
    for (double& f : flux) f = std::pow(10.0, double{logFlux(rng)});  // DN/s, six decades
    std::normal_distribution<float> read(0.0f, 2.5f);
    for (int k = 0; k < kExposures; ++k) {
      const double tS = 1e-3 * std::pow(2.0, k);
      std::vector<std::uint16_t> f(kPixels), d(kPixels);
      for (std::size_t i = 0; i < kPixels; ++i) {
        const double v = 100.0 + flux[i] * tS + double{read(rng)};
        f[i] = static_cast<std::uint16_t>(std::clamp(v, 0.0, 65535.0));
        d[i] = static_cast<std::uint16_t>(std::clamp(100.0 + double{read(rng)}, 0.0, 65535.0));
      }
      out.frames.push_back(std::move(f));
      out.darks.push_back(std::move(d));
      out.exposuresUs.push_back(tS * 1e6);
    }
    return out;
  }();
  return s;
}

// Bytes a merge must move at the least: per frame the frame and dark (2 + 2) and the two float
// accumulators read and written (8 + 8); once per series the reset (8) and the result (read 8,
// write radiance, variance, flags: 9).
constexpr double kMergeBytesPerPixel = kExposures * (4.0 + 16.0) + 8.0 + 17.0;

void BM_HdrMerge(benchmark::State& state) {
  const Series& s = series();
  brrdf::SensorNoiseModel noise;
  noise.blackLevelDn = 100.0;
  brrdf::HdrMerger merger(kWidth, kHeight, noise);
  for (auto _ : state) {
    merger.reset();
    for (int k = 0; k < kExposures; ++k) merger.add(s.frames[k], s.darks[k], s.exposuresUs[k]);
    brrdf::HdrImage out = merger.result();
    benchmark::DoNotOptimize(out.radianceDnPerS.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.SetBytesProcessed(static_cast<std::int64_t>(iterations * kPixels * kMergeBytesPerPixel));
  state.counters["frame_Mpix/s"] = benchmark::Counter(iterations * kPixels * kExposures / 1e6,
                                                      benchmark::Counter::kIsRate);
  state.counters["series/s"] = benchmark::Counter(iterations, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_HdrMerge)->Unit(benchmark::kMillisecond)->UseRealTime();

// The peer: the merge as one would first write it — double precision, a branch per pixel,
// every frame's weight computed with divisions. Same maths, same output.
void BM_HdrMergePlainLoop(benchmark::State& state) {
  const Series& s = series();
  const double gain = 0.25, readVar = 2.0 * 2.5 * 2.5, black = 100.0;
  std::vector<double> sumW(kPixels), sumWr(kPixels);
  std::vector<float> radiance(kPixels), variance(kPixels);
  std::vector<std::uint8_t> flags(kPixels);
  for (auto _ : state) {
    std::fill(sumW.begin(), sumW.end(), 0.0);
    std::fill(sumWr.begin(), sumWr.end(), 0.0);
    for (int k = 0; k < kExposures; ++k) {
      const double t = s.exposuresUs[k] * 1e-6;
      for (std::size_t i = 0; i < kPixels; ++i) {
        const std::uint16_t v = s.frames[k][i];
        if (v >= 60000) continue;
        const double signal = double(v) - double(s.darks[k][i]);
        const double var = gain * std::max(double(v) - black, 0.0) +
                           gain * std::max(double(s.darks[k][i]) - black, 0.0) + readVar;
        const double r = signal / t;
        const double w = t * t / var;
        sumW[i] += w;
        sumWr[i] += w * r;
      }
    }
    for (std::size_t i = 0; i < kPixels; ++i) {
      if (sumW[i] > 0) {
        radiance[i] = static_cast<float>(sumWr[i] / sumW[i]);
        variance[i] = static_cast<float>(1.0 / sumW[i]);
        flags[i] = 0;
      } else {
        flags[i] = 1;
      }
    }
    benchmark::DoNotOptimize(radiance.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.SetBytesProcessed(static_cast<std::int64_t>(iterations * kPixels * kMergeBytesPerPixel));
  state.counters["frame_Mpix/s"] = benchmark::Counter(iterations * kPixels * kExposures / 1e6,
                                                      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_HdrMergePlainLoop)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
void BM_BinIndexImage(benchmark::State& state) {
  const brrdf::RigGeometry rig = brrdf::RigGeometry::defaultRig(70.0);
  const brrdf::AngularBinning binning(static_cast<int>(state.range(0)));
  std::size_t valid = 0;
  for (auto _ : state) {
    brrdf::BinIndexImage image = brrdf::computeBinIndexImage(rig, binning);
    valid = static_cast<std::size_t>(std::count_if(image.bin.begin(), image.bin.end(),
                                                   [](std::int32_t b) { return b >= 0; }));
    benchmark::DoNotOptimize(image.bin.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["Mpix/s"] = benchmark::Counter(iterations * kPixels / 1e6, benchmark::Counter::kIsRate);
  state.counters["sphere_px"] = static_cast<double>(valid);
  // Output bytes only (one int32 per pixel): the computation, not memory, bounds this one.
  state.SetBytesProcessed(static_cast<std::int64_t>(iterations * kPixels * 4));
}
BENCHMARK(BM_BinIndexImage)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
// A Lambertian sphere at β = 50° with shot and read noise, at the width given (the full
// 1360 × 1024 sensor and the campaign's 255): the image both geometric checks read.
struct CheckImage {
  brrdf::RigGeometry rig;
  std::vector<float> rate, variance;
};

CheckImage checkImage(int widthPx) {
  CheckImage im{brrdf::RigGeometry::defaultRig(50.0), {}, {}};
  im.rig.camera = im.rig.camera.resizedTo(widthPx, widthPx * 1024 / 1360);
  const std::vector<float> g = brrdf::computeGeometricFactor(im.rig, brrdf::computeSphereView(im.rig), 0.0);
  std::mt19937 rng(1);
  std::normal_distribution<float> normal;
  im.rate.resize(g.size());
  im.variance.resize(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    im.variance[i] = 1e4f * g[i] * 2.0f + 100.0f;
    im.rate[i] = 1e4f * g[i] + std::sqrt(im.variance[i]) * normal(rng);
  }
  return im;
}

// The run engine's turntable-angle check, once per angle.
void BM_TurntableAngleCheck(benchmark::State& state) {
  const CheckImage im = checkImage(static_cast<int>(state.range(0)));
  std::size_t pixels = 0;
  for (auto _ : state) {
    const auto e = brrdf::estimateTurntableAngle(im.rig, im.rate, im.variance);
    pixels = e ? e->pixels : 0;
    benchmark::DoNotOptimize(e);
  }
  state.counters["band_px"] = static_cast<double>(pixels);
}
BENCHMARK(BM_TurntableAngleCheck)->Arg(255)->Arg(1360)->Unit(benchmark::kMillisecond)->UseRealTime();

// The run engine's sphere-position check on the same image: its lit limb found and fitted
// (core/sphere_check.hpp), once per angle beside the angle check.
void BM_SpherePositionCheck(benchmark::State& state) {
  const CheckImage im = checkImage(static_cast<int>(state.range(0)));
  std::size_t points = 0;
  for (auto _ : state) {
    const auto e = brrdf::estimateSpherePosition(im.rig, im.rate, im.variance);
    points = e ? e->edgePoints : 0;
    benchmark::DoNotOptimize(e);
  }
  state.counters["edge_points"] = static_cast<double>(points);
}
BENCHMARK(BM_SpherePositionCheck)->Arg(255)->Arg(1360)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
void BM_AccumulatePair64(benchmark::State& state) {
  const brrdf::RigGeometry rig = brrdf::RigGeometry::defaultRig(70.0);
  const brrdf::AngularBinning binning(64);
  const brrdf::BinIndexImage bins = brrdf::computeBinIndexImage(rig, binning);
  std::vector<float> radiance(kPixels);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> value(0.1f, 1.0f);
  for (float& r : radiance) r = value(rng);
  const std::vector<std::uint8_t> flags(kPixels, 0);
  brrdf::BinnedTable table(170, 64);
  std::size_t samples = 0;
  for (auto _ : state) {
    samples = table.accumulate(42, bins.bin, radiance, flags);
    benchmark::ClobberMemory();
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["Mpix/s"] = benchmark::Counter(iterations * kPixels / 1e6, benchmark::Counter::kIsRate);
  state.counters["samples"] = static_cast<double>(samples);
  // Streams read: bin index (4), value (4), flag (1) per pixel; plus one 12-byte bin
  // read-modify-write per sample.
  state.SetBytesProcessed(static_cast<std::int64_t>(
      iterations * (static_cast<double>(kPixels) * 9.0 + static_cast<double>(samples) * 24.0)));
}
BENCHMARK(BM_AccumulatePair64)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
// Records each run's bandwidth so main() can quote it as a fraction of the triad.
class SummaryReporter : public benchmark::ConsoleReporter {
public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      // Single runs, or the median when repetitions report aggregates only.
      const bool median = run.run_type == Run::RT_Aggregate && run.aggregate_name == "median";
      if ((run.run_type != Run::RT_Iteration && !median) || run.error_occurred) continue;
      const auto it = run.counters.find("bytes_per_second");
      if (it == run.counters.end()) continue;
      std::string name = run.benchmark_name();
      if (const auto suffix = name.find("/real_time"); suffix != std::string::npos) name.erase(suffix);
      if (median) {
        medians[name] = static_cast<double>(it->second);
      } else {
        auto& best = bytesPerSecond[name];
        best = std::max(best, static_cast<double>(it->second));
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::map<std::string, double> bytesPerSecond;
  std::map<std::string, double> medians;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  std::cout.flush();  // the console reporter's table first, then our summary
  for (const auto& [name, bps] : reporter.medians) reporter.bytesPerSecond[name] = bps;
  const auto triad = reporter.bytesPerSecond.find("BM_Triad");
  if (triad == reporter.bytesPerSecond.end() || triad->second <= 0) return 0;
  std::printf("\nSummary (fraction of the triad bandwidth measured in this run, %.2f GB/s):\n",
              triad->second / 1e9);
  for (const auto& [name, bps] : reporter.bytesPerSecond) {
    if (name == "BM_Triad") continue;
    std::printf("  %-28s %8.2f GB/s  %6.1f %% of triad\n", name.c_str(), bps / 1e9,
                100.0 * bps / triad->second);
  }
  const auto ours = reporter.bytesPerSecond.find("BM_HdrMerge");
  const auto plain = reporter.bytesPerSecond.find("BM_HdrMergePlainLoop");
  if (ours != reporter.bytesPerSecond.end() && plain != reporter.bytesPerSecond.end())
    std::printf("  HDR merge speed-up over the plain loop: %.2f×\n", ours->second / plain->second);
  std::fflush(stdout);
  benchmark::Shutdown();
  return 0;
}
