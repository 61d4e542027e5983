// still_life.cpp — spheres on a ground plane under distant and area lights (still_life.hpp).
#include "brrdf/core/still_life.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/rusinkiewicz.hpp"

namespace brrdf {
namespace {

constexpr double kEpsilon = 1e-7;

struct LightSample {
  Eigen::Vector3d position;   // on an area light; unused for a distant light
  Eigen::Vector3d direction;  // towards a distant light
  double weight = 0;          // irradiance scale for a surface facing it (before cosθi and 1/d²)
  double distanceSq0 = 0;     // 0: distant; else |centre|², the 1/d² falloff's reference
  Eigen::Vector3d lightNormal = Eigen::Vector3d::Zero();
  std::size_t illuminant = 0;
};

/// The ray o + t d (d unit) against a sphere: the nearest t > kEpsilon, if any.
std::optional<double> hitSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const StillLifeSphere& s) {
  const Eigen::Vector3d oc = o - s.centre;
  const double b = oc.dot(d), c = oc.squaredNorm() - s.radius * s.radius;
  const double disc = b * b - c;
  if (disc < 0) return std::nullopt;
  const double root = std::sqrt(disc);
  for (double t : {-b - root, -b + root})
    if (t > kEpsilon) return t;
  return std::nullopt;
}

bool occluded(const Eigen::Vector3d& p, const Eigen::Vector3d& dir, double maxT, const std::vector<StillLifeSphere>& spheres,
              std::size_t self) {
  for (std::size_t k = 0; k < spheres.size(); ++k) {
    if (k == self) continue;  // a convex sphere does not shadow itself where n·ωi > 0
    const std::optional<double> t = hitSphere(p, dir, spheres[k]);
    if (t && *t < maxT) return true;
  }
  return false;
}

std::vector<LightSample> lightSamples(const StillLife& scene) {
  std::vector<LightSample> out;
  for (const DirectionalLight& l : scene.lights)
    out.push_back(LightSample{Eigen::Vector3d::Zero(), l.towardsLight, l.scale, 0.0, Eigen::Vector3d::Zero(), l.illuminant});
  for (const AreaLight& a : scene.areaLights) {
    const std::vector<Eigen::Vector3d> points = areaLightSamples(a);
    const Eigen::Vector3d n = -a.centre.normalized();  // faces the origin
    for (const Eigen::Vector3d& q : points)
      out.push_back(LightSample{q, Eigen::Vector3d::Zero(), a.scale / static_cast<double>(points.size()), a.centre.squaredNorm(), n,
                                a.illuminant});
  }
  return out;
}

}  // namespace

StillLife sphereRow(std::size_t count, int widthPx) {
  StillLife s;
  const double pitch = 2.4;
  for (std::size_t k = 0; k < count; ++k)
    s.spheres.push_back(StillLifeSphere{{(static_cast<double>(k) - (static_cast<double>(count) - 1) / 2.0) * pitch, 1.0, 0.0}, 1.0, k});
  s.widthPx = widthPx;
  s.fovDeg = 18.0;  // a long lens from afar: spheres at the row's ends stay round
  s.heightPx = std::max(8, static_cast<int>(std::lround(widthPx * 0.45)));
  // Frame the row: half its width (plus a margin) inside the horizontal field of view.
  const double halfWidth = (static_cast<double>(count) - 1) / 2.0 * pitch + 1.5;
  const double aspect = static_cast<double>(s.widthPx) / s.heightPx;
  const double tanHalfV = std::tan(s.fovDeg / 2 * 3.14159265358979323846 / 180);
  const double distance = std::max(6.0, halfWidth / (tanHalfV * aspect));
  s.lookAt = {0.0, 0.9, 0.0};
  s.eye = s.lookAt + distance * Eigen::Vector3d(0.0, 0.22, -1.0).normalized();
  return s;
}

StillLifeImage renderStillLife(const StillLife& scene, std::span<const std::vector<XyzTable>> materials,
                               std::span<const Eigen::Vector3d> whites, const RowRunner& runRows) {
  if (scene.widthPx < 8 || scene.widthPx > 8192 || scene.heightPx < 8 || scene.heightPx > 8192)
    throw InvalidInput("still life of " + std::to_string(scene.widthPx) + " × " + std::to_string(scene.heightPx) +
                       " px: each side must lie in 8…8192");
  const Eigen::Vector3d forward0 = scene.lookAt - scene.eye;
  if (!(forward0.norm() > 1e-9) || !std::isfinite(scene.fovDeg) || scene.fovDeg <= 0 || scene.fovDeg >= 180)
    throw InvalidInput("still life camera: the eye must differ from the target and the field of view lie in (0°, 180°)");
  const std::vector<LightSample> samples = lightSamples(scene);
  for (const LightSample& l : samples)
    if (l.illuminant >= whites.size())
      throw InvalidInput("a light names illuminant " + std::to_string(l.illuminant) + " of " + std::to_string(whites.size()));
  for (const DirectionalLight& l : scene.lights)
    if (!l.towardsLight.allFinite() || std::abs(l.towardsLight.norm() - 1.0) > 1e-6)
      throw InvalidInput("a light's direction must be a finite unit vector");
  for (const StillLifeSphere& s : scene.spheres) {
    if (!(s.radius > 0)) throw InvalidInput("a sphere's radius must be positive");
    if (s.material >= materials.size())
      throw InvalidInput("a sphere names material " + std::to_string(s.material) + " of " + std::to_string(materials.size()));
    if (materials[s.material].size() < whites.size())
      throw InvalidInput("material " + std::to_string(s.material) + " has " + std::to_string(materials[s.material].size()) +
                         " tables for " + std::to_string(whites.size()) + " illuminants");
  }

  StillLifeImage img;
  img.widthPx = scene.widthPx;
  img.heightPx = scene.heightPx;
  const auto pixels = static_cast<std::size_t>(img.widthPx) * static_cast<std::size_t>(img.heightPx);
  img.xyz.assign(pixels, Eigen::Vector3f::Zero());
  img.coverage.assign(pixels, 1.0f);
  img.object.assign(pixels, 0);

  const Eigen::Vector3d forward = forward0.normalized();
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
  const Eigen::Vector3d up = forward.cross(right);
  const double tanHalf = std::tan(scene.fovDeg / 2 * 3.14159265358979323846 / 180);
  const double aspect = static_cast<double>(img.widthPx) / img.heightPx;

  const auto rows = [&scene, materials, whites, &samples, &img, forward, right, up, tanHalf, aspect](int y0, int y1) {
    const std::vector<StillLifeSphere>& spheres = scene.spheres;
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < img.widthPx; ++x) {
        const double u = ((x + 0.5) / img.widthPx * 2.0 - 1.0) * tanHalf * aspect;
        const double v = (1.0 - (y + 0.5) / img.heightPx * 2.0) * tanHalf;
        const Eigen::Vector3d d = (forward + u * right + v * up).normalized();
        double nearest = std::numeric_limits<double>::infinity();
        std::size_t hitObject = 0;  // 0 none, 1 ground, 2 + k sphere k
        for (std::size_t k = 0; k < spheres.size(); ++k)
          if (const std::optional<double> t = hitSphere(scene.eye, d, spheres[k]); t && *t < nearest) nearest = *t, hitObject = 2 + k;
        if (d.y() < -1e-9) {
          const double t = -scene.eye.y() / d.y();
          if (t > kEpsilon && t < nearest) nearest = t, hitObject = 1;
        }
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(img.widthPx) + static_cast<std::size_t>(x);
        img.object[i] = static_cast<std::uint8_t>(std::min<std::size_t>(hitObject, 255));
        if (hitObject == 0) continue;
        const Eigen::Vector3d p = scene.eye + nearest * d;
        const std::size_t self = hitObject >= 2 ? hitObject - 2 : spheres.size();
        const Eigen::Vector3d normal = hitObject == 1 ? Eigen::Vector3d::UnitY() : ((p - spheres[self].centre) / spheres[self].radius).eval();
        const Eigen::Vector3d wo = -d;
        if (normal.dot(wo) <= 1e-6) continue;
        const Eigen::Vector3d origin = p + 1e-6 * normal;
        Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
        double covered = 0.0, lit = 0.0;
        for (const LightSample& l : samples) {
          Eigen::Vector3d wi = l.direction;
          double weight = l.weight, maxT = std::numeric_limits<double>::infinity();
          if (l.distanceSq0 > 0) {  // an area light's sample: 1/d² falloff and the disc's cosine
            const Eigen::Vector3d toLight = l.position - p;
            const double distSq = toLight.squaredNorm();
            maxT = std::sqrt(distSq);
            wi = toLight / maxT;
            const double cosL = -l.lightNormal.dot(wi);
            if (cosL <= 0) continue;
            weight *= l.distanceSq0 / distSq * cosL;
          }
          const double cosI = normal.dot(wi);
          if (cosI <= 1e-6 || occluded(origin, wi, maxT, spheres, self)) continue;
          const double w = cosI * weight;
          if (hitObject == 1) {
            xyz += w * scene.groundAlbedo * whites[l.illuminant];
          } else {
            const XyzTable::Lookup hit = materials[spheres[self].material][l.illuminant].at(toHalfDiffWorldUnchecked(normal, wi, wo));
            xyz += w * hit.xyz.cast<double>();
            covered += w * static_cast<double>(hit.coverage);
            lit += w;
          }
        }
        img.xyz[i] = xyz.cast<float>();
        if (hitObject >= 2) img.coverage[i] = lit > 0 ? static_cast<float>(covered / lit) : 1.0f;
      }
  };
  if (runRows) runRows(img.heightPx, rows);
  else rows(0, img.heightPx);
  return img;
}

double stillLifeExposure(const StillLifeImage& image) {
  std::vector<float> peaks;
  for (std::size_t i = 0; i < image.xyz.size(); ++i) {
    if (image.object[i] < 2 || !image.xyz[i].allFinite()) continue;
    const double peak = xyzToLinearSrgb(image.xyz[i].cast<double>()).maxCoeff();
    if (peak > 0) peaks.push_back(static_cast<float>(peak));
  }
  return exposureOf99thPercentile(std::move(peaks));
}

}  // namespace brrdf
