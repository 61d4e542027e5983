// pca_bench.cpp — the PCA study's inner loops: streaming covariance (blocked vs the textbook
// per-sample Welford update), exposure metering of a full frame, per-pixel reconstruction.
#include <cstdint>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "brrdf/core/metering.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/reconstruction.hpp"

namespace {

constexpr Eigen::Index kDim = 170;
constexpr std::size_t kSamples = 8192;  // ≈ the sphere pixels of one angle at 340×256

Eigen::MatrixXd randomSamples(std::size_t count) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> z;
  Eigen::MatrixXd basis(kDim, 3);
  for (Eigen::Index i = 0; i < basis.size(); ++i) basis.data()[i] = z(rng);
  Eigen::MatrixXd samples(kDim, static_cast<Eigen::Index>(count));
  for (Eigen::Index c = 0; c < samples.cols(); ++c) {
    samples.col(c) = basis * Eigen::Vector3d(z(rng), 0.3 * z(rng), 0.1 * z(rng));
    for (Eigen::Index r = 0; r < kDim; ++r) samples(r, c) += 1e-3 * z(rng);
  }
  return samples;
}

void BM_CovarianceBlocked(benchmark::State& state) {
  const Eigen::MatrixXd samples = randomSamples(kSamples);
  for (auto _ : state) {
    brrdf::CovarianceAccumulator acc(kDim);
    for (Eigen::Index c = 0; c < samples.cols(); ++c) acc.add(samples.col(c));
    benchmark::DoNotOptimize(acc.covariance().data());
  }
  const double it = static_cast<double>(state.iterations());
  state.counters["Msamples/s"] = benchmark::Counter(it * kSamples / 1e6, benchmark::Counter::kIsRate);
  // A symmetric rank-1 update is d(d+1) flops per sample.
  state.counters["GFLOP/s"] =
      benchmark::Counter(it * kSamples * static_cast<double>(kDim * (kDim + 1)) / 1e9, benchmark::Counter::kIsRate);
  state.SetBytesProcessed(static_cast<std::int64_t>(it * kSamples * kDim * 8));
}
BENCHMARK(BM_CovarianceBlocked)->Unit(benchmark::kMillisecond)->UseRealTime();

// The peer: Welford's per-sample update, M += (x − m_old)(x − m_new)ᵀ, one outer product each.
void BM_CovarianceWelford(benchmark::State& state) {
  const Eigen::MatrixXd samples = randomSamples(kSamples);
  for (auto _ : state) {
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(kDim);
    Eigen::MatrixXd m2 = Eigen::MatrixXd::Zero(kDim, kDim);
    for (Eigen::Index c = 0; c < samples.cols(); ++c) {
      const Eigen::VectorXd delta = samples.col(c) - mean;
      mean += delta / static_cast<double>(c + 1);
      m2.noalias() += delta * (samples.col(c) - mean).transpose();
    }
    benchmark::DoNotOptimize(m2.data());
  }
  const double it = static_cast<double>(state.iterations());
  state.counters["Msamples/s"] = benchmark::Counter(it * kSamples / 1e6, benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] =
      benchmark::Counter(it * kSamples * static_cast<double>(kDim * (kDim + 1)) / 1e9, benchmark::Counter::kIsRate);
  state.SetBytesProcessed(static_cast<std::int64_t>(it * kSamples * kDim * 8));
}
BENCHMARK(BM_CovarianceWelford)->Unit(benchmark::kMillisecond)->UseRealTime();

// Metering one full 1360×1024 frame: a diffuse body over 4 decades with a highlight.
void BM_MeterBracketFullFrame(benchmark::State& state) {
  const std::size_t n = 1360 * 1024;
  std::vector<float> rates(n);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (auto& r : rates) r = u(rng) < 0.01f ? 3e6f * u(rng) : 30.0f * std::pow(10.0f, 3.0f * u(rng));
  brrdf::SensorNoiseModel noise;
  noise.blackLevelDn = 100;
  brrdf::MeteringTarget target;
  target.floorRateDnPerS = 1000;
  const brrdf::ExposureLadder ladder = brrdf::ExposureLadder::paper();
  for (auto _ : state) benchmark::DoNotOptimize(brrdf::meterBracket(rates, ladder, noise, target).costS);
  const double it = static_cast<double>(state.iterations());
  state.counters["Mpix/s"] = benchmark::Counter(it * static_cast<double>(n) / 1e6, benchmark::Counter::kIsRate);
  state.SetBytesProcessed(static_cast<std::int64_t>(it * static_cast<double>(n) * 4));
}
BENCHMARK(BM_MeterBracketFullFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

// Per-pixel reconstruction of all 170 entries from k = 8 pairs, rank 4: ours (weighted MAP,
// a 4×4 solve per pixel) and the paper's P⁺ (one precomputed matrix product).
void reconstructBench(benchmark::State& state, bool regularized) {
  brrdf::CovarianceAccumulator acc(kDim);
  const Eigen::MatrixXd samples = randomSamples(4096);
  for (Eigen::Index c = 0; c < samples.cols(); ++c) acc.add(samples.col(c));
  const brrdf::PcaModel model = brrdf::computePca(acc);
  const brrdf::PairSelection sel = brrdf::selectQrPivot(model.basis(4), 8);
  brrdf::ReconstructionOptions options;
  options.rank = 4;
  options.regularized = regularized;
  const brrdf::Reconstructor rec(model, brrdf::Saturation::identity(), sel.pairs, options);
  Eigen::VectorXd y(8), v = Eigen::VectorXd::Constant(8, 1e-6);
  for (Eigen::Index j = 0; j < 8; ++j) y[j] = samples(static_cast<Eigen::Index>(sel.pairs[static_cast<std::size_t>(j)]), 0);
  for (auto _ : state) benchmark::DoNotOptimize(rec.reconstruct(y, v).values.data());
  state.counters["kpix/s"] = benchmark::Counter(static_cast<double>(state.iterations()) / 1e3, benchmark::Counter::kIsRate);
}
void BM_ReconstructOurs(benchmark::State& state) { reconstructBench(state, true); }
void BM_ReconstructPaper(benchmark::State& state) { reconstructBench(state, false); }
BENCHMARK(BM_ReconstructOurs)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ReconstructPaper)->Unit(benchmark::kMicrosecond);

}  // namespace
