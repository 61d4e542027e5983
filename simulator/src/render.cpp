// render.cpp — image formation from cached angular lobe images and per-state spectral responses.
#include "brrdf/sim/render.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>

#include "brrdf/sim/sensor.hpp"

namespace brrdf::sim {

Renderer::Renderer(SimRigConfig config, Material material, std::uint64_t seed)
    : config_(std::move(config)), material_(std::move(material)), seed_(seed) {
  config_.validate();
}

SampledSpectrum Renderer::illuminationSpectrum(int wheelSlot, double illuminationNm) const {
  const WavelengthGrid& grid = materialGrid();
  std::vector<double> values(grid.size(), 0.0);
  if (const LedConfig* led = config_.ledInSlot(wheelSlot)) {
    const double k = 4.0 * std::log(2.0) / (led->fwhmNm * led->fwhmNm);
    for (std::size_t i = 0; i < grid.size(); ++i) {
      const double d = grid.at(i) - led->peakNm;
      values[i] = led->relativePower * std::exp(-k * d * d);
    }
  } else if (wheelSlot == config_.wheel.openSlot) {
    const FilterBand band = config_.illuminationFilter.bandAt(illuminationNm);
    for (std::size_t i = 0; i < grid.size(); ++i)
      values[i] = config_.xenonSpectrum(grid.at(i)) * band.transmission(grid.at(i));
  }  // an empty LED slot: dark
  return SampledSpectrum::onGrid(grid, std::move(values));
}

SampledSpectrum Renderer::detectionSpectrum(double detectionNm) const {
  const WavelengthGrid& grid = materialGrid();
  const FilterBand band = config_.detectionFilter.bandAt(detectionNm);
  std::vector<double> values(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i)
    values[i] = band.transmission(grid.at(i)) * config_.sensor.quantumEfficiency(grid.at(i));
  return SampledSpectrum::onGrid(grid, std::move(values));
}

BandSet Renderer::bandSet(const PairSet& pairs) const {
  BandSet bands;
  for (const double li : pairs.excitationGrid().wavelengthsNm()) {
    const int slot = config_.slotForExcitation(li);
    if (slot < 0)
      throw RigConfigError("rig config: no excitation at " + std::to_string(li) +
                           " nm: outside the illumination filter's range and no LED peaks there");
    bands.illumination.push_back(illuminationSpectrum(slot, slot == config_.wheel.openSlot ? li : 0.0));
  }
  for (const double lo : pairs.emissionGrid().wavelengthsNm()) bands.detection.push_back(detectionSpectrum(lo));
  return bands;
}

std::vector<double> Renderer::responses(const FrameState& state) const {
  return material_.lobeResponses(illuminationSpectrum(state.wheelSlot, state.illuminationNm),
                                 detectionSpectrum(state.detectionNm));
}

std::shared_ptr<const Renderer::AngularImages> Renderer::angularImages(double betaDeg) const {
  {
    std::lock_guard lock(mutex_);
    if (cached_ && cached_->betaDeg == betaDeg) return cached_;
  }
  RigGeometry rig = config_.geometry;
  rig.betaDeg = betaDeg;
  const SphereView view = computeSphereView(rig);
  // Irradiance of a point source, cosθi / d² relative to the sphere centre's distance: the same
  // factor the pipeline divides by (core), here over every lit, visible pixel (no rim cut).
  const std::vector<float> geometricFactor = computeGeometricFactor(rig, view, 0.0);
  const std::size_t n = view.mask.size();
  const std::size_t lobeCount = material_.lobes().size();

  auto images = std::make_shared<AngularImages>();
  images->betaDeg = betaDeg;
  images->lobes.assign(lobeCount, std::vector<float>(n, 0.0f));
  for (std::size_t i = 0; i < n; ++i) {
    if (!view.mask[i]) continue;
    const Eigen::Vector3d normal = view.normal[i].cast<double>();
    const Eigen::Vector3d wi = view.wi[i].cast<double>();
    const Eigen::Vector3d wo = view.wo[i].cast<double>();
    const Eigen::Vector3d half = (wi + wo).normalized();
    Dirs dirs;
    dirs.cosThetaI = normal.dot(wi);
    dirs.cosThetaO = normal.dot(wo);
    dirs.cosThetaH = normal.dot(half);
    dirs.cosThetaD = wi.dot(half);
    if (!dirs.aboveSurface()) continue;
    const double geometric = geometricFactor[i];
    // A speckle mix shows one component per surface point (the texture is fixed to the sphere);
    // the lobes of the other component are dark there.
    const bool speckle = material_.isMix() && material_.showsSpeckles(normal, dirs.cosThetaO);
    for (std::size_t k = 0; k < lobeCount; ++k) {
      double g;
      if (material_.isMix()) {
        const bool visible = (material_.lobes()[k].component == 1) == speckle;
        g = visible ? material_.unmixedAngularFactor(k, dirs) : 0.0;
      } else {
        g = material_.angularFactor(k, dirs);
      }
      images->lobes[k][i] = static_cast<float>(g * geometric);
    }
  }
  std::lock_guard lock(mutex_);
  cached_ = images;
  return images;
}

std::vector<float> Renderer::signalRate(const FrameState& state) const {
  const auto images = angularImages(state.betaDeg);
  const std::vector<double> c = responses(state);
  const std::size_t n = static_cast<std::size_t>(config_.sensor.widthPx) *
                        static_cast<std::size_t>(config_.sensor.heightPx);
  std::vector<float> rate(n, 0.0f);
  for (std::size_t k = 0; k < c.size(); ++k) {
    const auto weight = static_cast<float>(config_.electronsPerSPerUnit * c[k]);
    if (weight == 0.0f) continue;
    const float* __restrict g = images->lobes[k].data();
    float* __restrict r = rate.data();
    for (std::size_t i = 0; i < n; ++i) r[i] += weight * g[i];
  }
  return rate;
}

void Renderer::render(const FrameState& state, std::span<std::uint16_t> out) const {
  if (!(state.exposureUs > 0.0))
    throw std::invalid_argument("render: exposure must be > 0 µs, got " + std::to_string(state.exposureUs));
  const std::vector<float> rate = signalRate(state);
  exposeFrame(rate, state.exposureUs * 1e-6, config_.sensor, seed_, state.frameIndex, out);
}

}  // namespace brrdf::sim
