// render.cpp — image formation from cached angular lobe images and per-state spectral responses.
#include "brrdf/sim/render.hpp"

#include <numbers>

#include <cmath>
#include <memory>
#include <stdexcept>

#include "brrdf/core/error.hpp"
#include "brrdf/sim/sensor.hpp"

namespace brrdf::sim {

Renderer::Renderer(SimRigConfig config, Material material, std::uint64_t seed)
    : config_(std::move(config)), material_(std::move(material)), seed_(seed) {
  config_.validate();
  spectral_ = config_.spectralModel();
}

SampledSpectrum Renderer::illuminationSpectrum(int wheelSlot, double illuminationNm) const {
  return spectral_.illuminationSpectrum(wheelSlot, illuminationNm, materialGrid());
}

SampledSpectrum Renderer::detectionSpectrum(double detectionNm) const {
  return spectral_.detectionSpectrum(detectionNm, materialGrid());
}

BandSet Renderer::bandSet(const PairSet& pairs) const {
  try {
    return spectral_.bandSet(pairs, materialGrid());
  } catch (const InvalidInput& e) {
    throw RigConfigError(std::string("rig config: ") + e.what());
  }
}

std::vector<double> Renderer::responses(const FrameState& state) const {
  return material_.lobeResponses(illuminationSpectrum(state.wheelSlot, state.illuminationNm),
                                 detectionSpectrum(state.detectionNm));
}

RigGeometry displacedSphereRig(RigGeometry rig, double betaDeg, const Eigen::Vector3d& displacementMm) {
  rig.betaDeg = betaDeg;
  if (displacementMm.isZero()) return rig;
  // World (the light's frame) to camera frame at β: a rotation by −β about the axis (image y).
  const double b = betaDeg * std::numbers::pi / 180.0;
  const Eigen::Vector3d d(std::cos(b) * displacementMm.x() - std::sin(b) * displacementMm.z(), displacementMm.y(),
                          std::sin(b) * displacementMm.x() + std::cos(b) * displacementMm.z());
  const Eigen::Vector3d light = rig.lightPositionMm();  // about the axis, where the nominal sphere is
  rig.sphereCentreMm += d;
  const Eigen::Vector3d toLight = light - rig.sphereCentreMm;
  rig.lightDistanceMm = toLight.norm();
  const Eigen::Vector3d u = toLight / rig.lightDistanceMm;  // (cos e sin β, −sin e, −cos e cos β)
  rig.lightElevationDeg = std::asin(-u.y()) * 180.0 / std::numbers::pi;
  rig.betaDeg = std::atan2(u.x(), -u.z()) * 180.0 / std::numbers::pi;
  return rig;
}

std::shared_ptr<const Renderer::AngularImages> Renderer::angularImages(double betaDeg,
                                                                       const Eigen::Vector3d& sphereDisplacementMm) const {
  {
    std::lock_guard lock(mutex_);
    if (cached_ && cached_->betaDeg == betaDeg && cached_->sphereDisplacementMm == sphereDisplacementMm) return cached_;
  }
  const RigGeometry rig = displacedSphereRig(config_.geometry, betaDeg, sphereDisplacementMm);
  const SphereView view = computeSphereView(rig);
  // Irradiance of a point source, cosθi / d² relative to the sphere centre's distance: the same
  // factor the pipeline divides by (core), here over every lit, visible pixel (no rim cut).
  const std::vector<float> geometricFactor = computeGeometricFactor(rig, view, 0.0);
  const std::size_t n = view.mask.size();
  const std::size_t lobeCount = material_.lobes().size();

  auto images = std::make_shared<AngularImages>();
  images->betaDeg = betaDeg;
  images->sphereDisplacementMm = sphereDisplacementMm;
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
  const auto images = angularImages(state.betaDeg, state.sphereDisplacementMm);
  const std::vector<double> c = responses(state);
  const std::size_t n = static_cast<std::size_t>(config_.sensor.widthPx) *
                        static_cast<std::size_t>(config_.sensor.heightPx);
  std::vector<float> rate(n, 0.0f);
  const double scale = config_.electronsPerSPerUnit * config_.sourceDrift.powerAt(state.rigTimeS);
  for (std::size_t k = 0; k < c.size(); ++k) {
    const auto weight = static_cast<float>(scale * c[k]);
    if (weight == 0.0f) continue;
    const float* __restrict g = images->lobes[k].data();
    float* __restrict r = rate.data();
    for (std::size_t i = 0; i < n; ++i) r[i] += weight * g[i];
  }
  if (config_.strayLightFraction > 0.0 && n > 0) {
    double total = 0.0;
    for (float v : rate) total += v;
    const auto pedestal = static_cast<float>(config_.strayLightFraction * total / static_cast<double>(n));
    for (float& v : rate) v += pedestal;
  }
  return rate;
}

void Renderer::render(const FrameState& state, std::span<std::uint16_t> out) const {
  if (!(state.exposureUs > 0.0))
    throw std::invalid_argument("render: exposure must be > 0 µs, got " + std::to_string(state.exposureUs));
  const std::vector<float> rate = signalRate(state);
  exposeFrame(rate, state.exposureUs * 1e-6, config_.sensor, seed_, state.frameIndex, out, state.rigTimeS);
}

}  // namespace brrdf::sim
