// still_life.hpp — a small scene for the bispectral renderer: spheres standing on a grey ground
// plane, seen by a pinhole camera, under distant lights (a sun, an environment: render.hpp's
// DirectionalLight) and disc area lights, with hard and soft shadows. The spheres' materials are
// tables (XyzTable, one per illuminant), so a row of spheres can show one material through several
// representations side by side — the paper's teaser (bispectral | RGB×RGB | spectral | RGB).
//
// World frame: +y up, the ground is the plane y = 0, the camera looks from `eye` at `lookAt`.
// Radiometry as renderSphere's: XYZ referred to each illuminant's white (the white diffuser facing
// a light of scale 1 has Y = 1); the ground is a spectrally flat Lambertian of albedo groundAlbedo,
// whose XYZ under a light is albedo · the illuminant's white point · cosθi (PairWeights::whiteXyz).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/render.hpp"

namespace brrdf {

struct StillLifeSphere {
  Eigen::Vector3d centre{0.0, 1.0, 0.0};
  double radius = 1.0;
  std::size_t material = 0;  ///< which entry of renderStillLife's `materials`
};

struct StillLife {
  std::vector<StillLifeSphere> spheres;
  double groundAlbedo = 0.18;
  std::vector<DirectionalLight> lights;  ///< distant lights, shadowed by the spheres
  std::vector<AreaLight> areaLights;
  Eigen::Vector3d eye{0.0, 2.2, -9.0};
  Eigen::Vector3d lookAt{0.0, 0.9, 0.0};
  double fovDeg = 32.0;  ///< vertical field of view
  int widthPx = 640;
  int heightPx = 320;
};

/// `count` unit spheres in a row along x on the ground, 2.4 apart, sphere k with material k, and a
/// camera that frames them at `widthPx` (height: widthPx · 0.45).
[[nodiscard]] StillLife sphereRow(std::size_t count, int widthPx);

struct StillLifeImage {
  int widthPx = 0;
  int heightPx = 0;
  std::vector<Eigen::Vector3f> xyz;
  std::vector<float> coverage;         ///< of the sphere pixels' lookups (1 elsewhere)
  std::vector<std::uint8_t> object;    ///< 0 sky (nothing hit), 1 ground, 2 + k sphere k
};

/// Renders the still life: `materials[m][i]` is material m's table under illuminant i (every
/// material needs a table per illuminant the lights name); `whites[i]` the illuminant's white
/// point (PairWeights::whiteXyz) for the ground. Throws InvalidInput for a light or sphere naming
/// a missing table, a non-positive radius, an image outside 8…8192 px, or a camera at its target.
[[nodiscard]] StillLifeImage renderStillLife(const StillLife& scene, std::span<const std::vector<XyzTable>> materials,
                                             std::span<const Eigen::Vector3d> whites, const RowRunner& runRows = {});

/// 1 / the 99th percentile of the brightest linear-sRGB channel over the sphere pixels (as
/// displayExposure does for a sphere; the ground does not set it). 1 when dark.
[[nodiscard]] double stillLifeExposure(const StillLifeImage& image);

}  // namespace brrdf
