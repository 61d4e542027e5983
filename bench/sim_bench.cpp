// sim_bench.cpp — the simulator's image formation: one full 1360×1024 frame, noise included.
#include <benchmark/benchmark.h>

#include <vector>

#include "brrdf/sim/render.hpp"

namespace {

brrdf::sim::Material paint(bool medium = false) {
  brrdf::sim::MaterialComponent m;
  if (medium) {
    // Every effect of the model on: a scattering-medium body with fluorescence at depth under a
    // dispersive lacquer (docs/materials.md §1).
    m.scattering = brrdf::sim::BodyScattering::kMedium;
  }
  m.name = "bench-yellow";
  m.reflectance = brrdf::SampledSpectrum({300, 480, 520, 830}, {0.05, 0.05, 0.8, 0.8});
  brrdf::sim::Fluorophore f;
  f.name = "dye";
  f.absorption = brrdf::SampledSpectrum({300, 400, 450, 500, 530, 830}, {0, 0.3, 0.85, 0.4, 0, 0});
  f.emission = brrdf::SampledSpectrum({300, 500, 540, 580, 830}, {0, 0, 1, 0, 0});
  f.quantumYield = 0.5;
  m.fluorophores.push_back(f);
  m.coat = brrdf::sim::ClearCoat{0.08, 1.5, medium ? 5200.0 : 0.0};
  return brrdf::sim::Material(m);
}

const brrdf::sim::Renderer& renderer() {
  static const brrdf::sim::Renderer r(brrdf::sim::SimRigConfig::defaults(), paint(), 1);
  return r;
}

const brrdf::sim::Renderer& mediumRenderer() {
  static const brrdf::sim::Renderer r(brrdf::sim::SimRigConfig::defaults(), paint(true), 1);
  return r;
}

const brrdf::sim::Renderer& mediumSmallRenderer() {
  static const brrdf::sim::Renderer r(brrdf::sim::SimRigConfig::defaults().withResolution(256, 192), paint(true), 1);
  return r;
}

// Every rig imperfection on as well (docs/simulator.md "The rig's imperfections", the values of
// deploy/run-campaign.sh --imperfect): the fixed patterns, warm-up, glare, drift, side lobes.
brrdf::sim::SimRigConfig imperfectRig(int width, int height) {
  brrdf::sim::SimRigConfig c = brrdf::sim::SimRigConfig::defaults().withResolution(width, height);
  c.sensor.prnuRms = 0.01, c.sensor.vignettingAtCorner = 0.1, c.sensor.dsnuRms = 0.3;
  c.sensor.hotPixelFraction = 2e-4, c.sensor.warmUpKelvin = 3.0;
  c.strayLightFraction = 3e-4;
  c.sourceDrift.perHour = -0.003, c.sourceDrift.wanderAmplitude = 0.002;
  for (auto* f : {&c.illuminationFilter, &c.detectionFilter}) f->sideLobeLevel = 0.02, f->sideLobeOffsetFwhm = 2.5;
  return c;
}

const brrdf::sim::Renderer& imperfectRenderer() {
  static const brrdf::sim::Renderer r(imperfectRig(1360, 1024), paint(true), 1);
  return r;
}

const brrdf::sim::Renderer& imperfectSmallRenderer() {
  static const brrdf::sim::Renderer r(imperfectRig(256, 192), paint(true), 1);
  return r;
}

// The reduced-resolution rig CI runs full plans on: 340×256, the same optics scaled.
const brrdf::sim::Renderer& quarterRenderer() {
  static const brrdf::sim::Renderer r = [] {
    return brrdf::sim::Renderer(brrdf::sim::SimRigConfig::defaults().withResolution(340, 256), paint(), 1);
  }();
  return r;
}

// A paper-style full plan at 340×256: 31 angles × 170 pairs × 15 exposures = 79 050 frames,
// each a new filter state; β changes 31 times. Reported as the projected plan wall time.
void BM_RenderFrameQuarter(benchmark::State& state) {
  const auto& r = quarterRenderer();
  std::vector<std::uint16_t> frame(340 * 256);
  brrdf::sim::FrameState s;
  s.betaDeg = 45;
  s.illuminationNm = 440;
  s.detectionNm = 540;
  s.exposureUs = 2.0e6;
  r.render(s, frame);
  for (auto _ : state) {
    ++s.frameIndex;
    s.detectionNm = s.detectionNm >= 700 ? 540 : s.detectionNm + 20;
    r.render(s, frame);
    benchmark::DoNotOptimize(frame.data());
  }
}
BENCHMARK(BM_RenderFrameQuarter)->Unit(benchmark::kMillisecond)->UseRealTime();

// Frames on one renderer: at the β of the previous one (the common case: 170 pairs × 15
// exposures per β — spectral responses for the new filter state, the lobe sum, the sensor noise),
// or each after a turntable move (the angular lobe images rebuilt as well).
void frames(benchmark::State& state, const brrdf::sim::Renderer& r, int width, int height, bool newBeta, std::size_t lobes) {
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  brrdf::sim::FrameState s;
  s.betaDeg = 45;
  s.illuminationNm = 440;
  s.detectionNm = 540;
  s.exposureUs = 2.0e6;
  s.rigTimeS = 3600.0;  // an hour into the night: drift and warm-up (where on) at work
  r.render(s, frame);  // warm the β cache (and the sensor's fixed pattern)
  for (auto _ : state) {
    ++s.frameIndex;
    s.rigTimeS += 2.35;
    if (newBeta) s.betaDeg = s.betaDeg >= 160 ? 5 : s.betaDeg + 5;
    else s.detectionNm = s.detectionNm >= 700 ? 540 : s.detectionNm + 20;
    r.render(s, frame);
    benchmark::DoNotOptimize(frame.data());
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["lobes"] = static_cast<double>(lobes);
}

// The first slice's model (Lambertian body under a plain coat: 3 lobes), full sensor.
void BM_RenderFrame(benchmark::State& state) { frames(state, renderer(), 1360, 1024, false, paint().lobes().size()); }
void BM_RenderFrameNewBeta(benchmark::State& state) { frames(state, renderer(), 1360, 1024, true, paint().lobes().size()); }
BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameNewBeta)->Unit(benchmark::kMillisecond)->UseRealTime();

// Every effect on (medium body, fluorescence at depth, dispersive coat): the compressed medium's
// lobes, at the full sensor and at the study's 256 × 192.
void BM_RenderFrameMedium(benchmark::State& state) { frames(state, mediumRenderer(), 1360, 1024, false, paint(true).lobes().size()); }
void BM_RenderFrameMediumNewBeta(benchmark::State& state) { frames(state, mediumRenderer(), 1360, 1024, true, paint(true).lobes().size()); }
void BM_RenderFrameMedium256(benchmark::State& state) { frames(state, mediumSmallRenderer(), 256, 192, false, paint(true).lobes().size()); }
void BM_RenderFrameMedium256NewBeta(benchmark::State& state) { frames(state, mediumSmallRenderer(), 256, 192, true, paint(true).lobes().size()); }
BENCHMARK(BM_RenderFrameMedium)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameMediumNewBeta)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameMedium256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameMedium256NewBeta)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same material on a lab's rig: every imperfection of the rig config on.
void BM_RenderFrameImperfect(benchmark::State& state) { frames(state, imperfectRenderer(), 1360, 1024, false, paint(true).lobes().size()); }
void BM_RenderFrameImperfect256(benchmark::State& state) { frames(state, imperfectSmallRenderer(), 256, 192, false, paint(true).lobes().size()); }
BENCHMARK(BM_RenderFrameImperfect)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameImperfect256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
