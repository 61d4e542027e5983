// render_bench.cpp — the bispectral sphere under an environment (core renderSphere) against a
// naive renderer that interpolates all 170 pairs per pixel and light and sums them.
//
//   build/bench/brrdf-bench --benchmark_filter=Render
//
// BM_RenderSphere/<px>/<threads>: project the 32³ table onto XYZ (once per illuminant) and
// render, with the sky environment of 64 directions + a sun (docs/performance.md "Rendering"),
// the rows on brrdfctl's runner (client threadedRows).
// BM_RenderSphereNaive/<px>: the same image, one thread, every pair interpolated.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "brrdf/core/colour.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/render.hpp"

namespace {

using namespace brrdf;

constexpr int kResolution = 32;
constexpr std::size_t kEnvironmentDirections = 64;

struct Scene {
  PairSet pairs;
  std::vector<std::vector<float>> means;
  std::vector<std::uint8_t> hasData;
  PairWeights weights = pairWeights(pairs, cieD65());
  std::vector<DirectionalLight> lights;

  Scene() {
    const AngularBinning binning(kResolution);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 0.3f);
    means.assign(pairs.size(), std::vector<float>(binning.binCount()));
    for (auto& m : means)
      for (float& v : m) v = u(rng);
    hasData.assign(binning.binCount(), 1);
    lights = skyEnvironment(kEnvironmentDirections, 0, 0, 0.3, 0.2);
    lights.push_back(rigLight(40.0));
  }
};

const Scene& scene() {
  static const Scene s;
  return s;
}

void BM_RenderSphere(benchmark::State& state) {
  const Scene& s = scene();
  const auto px = static_cast<int>(state.range(0));
  const auto threads = static_cast<unsigned>(state.range(1));
  std::size_t lit = 0;
  for (auto _ : state) {
    const std::vector<XyzTable> tables{XyzTable(s.weights, s.means, s.hasData, kResolution)};
    const SphereImage img = renderSphere(tables, s.lights, px, client::threadedRows(threads));
    benchmark::DoNotOptimize(img.xyz.data());
    lit = 0;
    for (std::uint8_t o : img.onSphere) lit += o;
  }
  state.counters["sphere_px"] = static_cast<double>(lit);
  state.counters["lights"] = static_cast<double>(s.lights.size());
}
BENCHMARK(BM_RenderSphere)->Args({512, 1})->Args({512, 2})->Args({256, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

/// Per pixel and light: every pair's value interpolated (8 corners × 170) and Σ_p w_p f_p — what
/// a renderer without the XYZ projection does.
void BM_RenderSphereNaive(benchmark::State& state) {
  const Scene& s = scene();
  const int px = static_cast<int>(state.range(0));
  const AngularBinning binning(kResolution);
  const int n = kResolution;
  const std::size_t pairs = s.pairs.size();
  constexpr double kPi = std::numbers::pi;
  for (auto _ : state) {
    std::vector<Eigen::Vector3f> out(static_cast<std::size_t>(px) * static_cast<std::size_t>(px), Eigen::Vector3f::Zero());
    std::vector<double> f(pairs);
    const Eigen::Vector3d wo(0, 0, -1);
    for (int y = 0; y < px; ++y)
      for (int x = 0; x < px; ++x) {
        const double u = ((x + 0.5) / px * 2.0 - 1.0) / 0.96, v = ((y + 0.5) / px * 2.0 - 1.0) / 0.96;
        if (u * u + v * v >= 1.0) continue;
        const Eigen::Vector3d normal(u, -v, -std::sqrt(1.0 - u * u - v * v));
        Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
        for (const DirectionalLight& l : s.lights) {
          const double cosI = normal.dot(l.towardsLight);
          if (cosI <= 1e-6) continue;
          const HalfDiff hd = toHalfDiffWorldUnchecked(normal, l.towardsLight, wo);
          const double t[3] = {std::sqrt(hd.thetaHRad * 2 / kPi) * n - 0.5, hd.thetaDRad * 2 / kPi * n - 0.5,
                               foldPhiDMirror(hd.phiDRad) / kPi * n - 0.5};
          int i0[3], i1[3];
          double fr[3];
          for (int k = 0; k < 3; ++k) {
            const double c = std::clamp(t[k], 0.0, n - 1.0);
            i0[k] = std::min(static_cast<int>(c), n - 1), i1[k] = std::min(i0[k] + 1, n - 1), fr[k] = c - i0[k];
          }
          std::fill(f.begin(), f.end(), 0.0);
          for (int corner = 0; corner < 8; ++corner) {
            double w = 1.0;
            std::size_t index = 0;
            for (int k = 0; k < 3; ++k) {
              const bool hi = (corner >> k) & 1;
              w *= hi ? fr[k] : 1.0 - fr[k];
              index = index * static_cast<std::size_t>(n) + static_cast<std::size_t>(hi ? i1[k] : i0[k]);
            }
            for (std::size_t p = 0; p < pairs; ++p) f[p] += w * double{s.means[p][index]};
          }
          for (std::size_t p = 0; p < pairs; ++p) xyz += (cosI * l.scale * f[p]) * s.weights.xyz.col(static_cast<Eigen::Index>(p));
        }
        out[static_cast<std::size_t>(y * px + x)] = xyz.cast<float>();
      }
    benchmark::DoNotOptimize(out.data());
  }
  (void)binning;
}
BENCHMARK(BM_RenderSphereNaive)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace
