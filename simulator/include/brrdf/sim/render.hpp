// render.hpp — image formation: the rig's state → the Mono16 frame the camera would read out.
#pragma once

#include <cstdint>
#include <mutex>
#include <span>
#include <vector>

#include "brrdf/core/geometry.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material.hpp"
#include "brrdf/sim/rig_config.hpp"

namespace brrdf::sim {

/// Everything about the rig that decides a frame.
struct FrameState {
  double betaDeg = 0.0;          ///< turntable angle light–sphere–camera
  int wheelSlot = 1;             ///< the open slot lets the xenon path through; others hold LEDs
  double illuminationNm = 560.0; ///< illumination LCTF centre (xenon path only)
  double detectionNm = 560.0;    ///< detection LCTF centre
  double exposureUs = 100000.0;
  std::uint64_t frameIndex = 0;  ///< with the seed, fixes the noise
  double rigTimeS = 0.0;         ///< the exposure's start on the rig clock (drift, warm-up)
  /// The sphere's centre off the turntable axis (mm, in the frame of the light at β = 0: x right,
  /// y down, z away from the camera), a mounting fault; zero on a well set-up rig.
  Eigen::Vector3d sphereDisplacementMm = Eigen::Vector3d::Zero();
};

/// The rig as the camera sees it at `betaDeg` with the sphere `displacementMm` off the turntable
/// axis: the camera rides on the arm, so the displacement turns with −β in the camera frame; the
/// light stays where it is about the axis, so its distance and direction from the sphere change.
[[nodiscard]] RigGeometry displacedSphereRig(RigGeometry rig, double betaDeg, const Eigen::Vector3d& displacementMm);

/// Forms images of the material on the sphere. Per pixel, in photo-electrons per second:
///   rate = scale · Σ_k c_k · g_k(ωi, ωo) · cosθi · (d₀/d)²
/// where g_k are the material's angular lobes at the pixel (Material::lobes), c_k the lobes'
/// spectral responses ∫∫ I(λi) K_k(λi, λo) D(λo) for the illumination I = source × band (or the
/// LED) and detection D = band × QE — crosstalk enters through the bands' leakage — and d the
/// light's distance to the surface point (d₀ its distance to the sphere centre). The angular
/// images depend on β (and a displaced sphere) only and are cached; the spectral responses on the filter and wheel state.
/// Thread-safe; render() may run concurrently with state changes elsewhere.
class Renderer {
public:
  Renderer(SimRigConfig config, Material material, std::uint64_t seed);

  /// The noise-free photo-electron rate image (e⁻/s per pixel) for a state.
  [[nodiscard]] std::vector<float> signalRate(const FrameState& state) const;
  /// One exposure: signalRate, then the sensor's noise, well, quantization and clipping.
  void render(const FrameState& state, std::span<std::uint16_t> out) const;

  /// I(λ): what reaches the sample per unit of the source scale — xenon through the
  /// illumination band, or the LED in the wheel slot (the LEDs bypass the LCTF).
  [[nodiscard]] SampledSpectrum illuminationSpectrum(int wheelSlot, double illuminationNm) const;
  /// D(λ): detection band × quantum efficiency.
  [[nodiscard]] SampledSpectrum detectionSpectrum(double detectionNm) const;

  /// The bands this rig measures each pair through — the illumination of λi (xenon through the
  /// filter, or the LED at λi below the filter's range) and the detection of λo — so that
  /// GroundTruth(material, pairs, bandSet(pairs)) scores frames of this renderer exactly.
  /// Throws RigConfigError for a λi neither the filter nor an LED provides.
  [[nodiscard]] BandSet bandSet(const PairSet& pairs) const;

  [[nodiscard]] const SimRigConfig& config() const { return config_; }
  [[nodiscard]] const Material& material() const { return material_; }
  [[nodiscard]] std::uint64_t seed() const { return seed_; }

private:
  struct AngularImages {
    double betaDeg = -1e9;
    Eigen::Vector3d sphereDisplacementMm = Eigen::Vector3d::Zero();
    std::vector<std::vector<float>> lobes;  // g_k · cosθi · falloff per pixel
  };
  [[nodiscard]] std::shared_ptr<const AngularImages> angularImages(double betaDeg, const Eigen::Vector3d& sphereDisplacementMm) const;
  [[nodiscard]] std::vector<double> responses(const FrameState& state) const;

  SimRigConfig config_;
  SpectralModel spectral_;  // config_'s transmission curves
  Material material_;
  std::uint64_t seed_;
  mutable std::mutex mutex_;
  mutable std::shared_ptr<const AngularImages> cached_;
};

}  // namespace brrdf::sim
