// geometry.cpp — pinhole rays onto the sample sphere, per-pixel directions and bins, outline fits.
#include "brrdf/core/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <Eigen/Dense>

#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr std::size_t kMinEdgePoints = 8;


void requireFinite(double v, const char* what) {
  if (!std::isfinite(v)) throw InvalidInput(std::string(what) + " is not finite (" + formatNumber(v) + ")");
}

void validateCamera(const CameraIntrinsics& c, const char* fn) {
  const std::string p = std::string(fn) + ": camera.";
  if (!std::isfinite(c.focalPx) || !(c.focalPx > 0.0))
    throw InvalidInput(p + "focalPx must be finite and > 0, got " + formatNumber(c.focalPx));
  if (!std::isfinite(c.principalXPx) || !std::isfinite(c.principalYPx))
    throw InvalidInput(p + "principal point (" + formatNumber(c.principalXPx) + ", " +
                       formatNumber(c.principalYPx) + ") is not finite");
  if (c.widthPx <= 0 || c.heightPx <= 0)
    throw InvalidInput(p + "image size " + std::to_string(c.widthPx) + " × " +
                       std::to_string(c.heightPx) + " px, expected both > 0");
}

// What a ray needs of the rig, computed once per call rather than once per pixel.
struct Scene {
  Eigen::Vector3d centre;
  double radius;
  double radiusSq;
  double invRadius;
  Eigen::Vector3d light;
};

Scene sceneOf(const RigGeometry& rig) {
  return {rig.sphereCentreMm, rig.sphereRadiusMm, rig.sphereRadiusMm * rig.sphereRadiusMm,
          1.0 / rig.sphereRadiusMm, rig.lightPositionMm()};
}

// The one ray–sphere intersection every path uses (so the bin image, the sphere view and
// intersectPixel agree to the last bit). `dir` is the unit ray direction from the pinhole.
// The discriminant is formed as r² − |C − (d·C) d|² — the squared distance of the centre from
// the ray — instead of (d·C)² − |C|² + r², which cancels catastrophically at 1000 mm / 40 mm.
bool trace(const Scene& s, const Eigen::Vector3d& dir, SurfacePoint& out) {
  const double b = dir.dot(s.centre);
  const Eigen::Vector3d q = s.centre - b * dir;
  const double disc = s.radiusSq - q.squaredNorm();
  if (!(disc >= 0.0)) return false;
  const double t = b - std::sqrt(disc);
  if (!(t > 0.0)) return false;
  out.positionMm = t * dir;
  out.normal = (out.positionMm - s.centre) * s.invRadius;
  out.normal.normalize();  // removes the rounding of t; keeps ‖n‖ = 1 to the last ulp
  out.wo = -dir;
  out.wi = (s.light - out.positionMm).normalized();
  return true;
}

// Range [lo, hi) of pixel indices along one image axis whose centres can see the sphere: the two
// planes through the pinhole that contain the other image axis and touch the sphere. With
// a = centre along this axis and z = centre depth the tangent slopes u solve
// (a − u z)² = r²(1 + u²). Widened by one pixel so the per-pixel test decides at the rim.
std::pair<int, int> pixelRange(double a, double z, double r, double focal, double principal,
                               int size) {
  const double denom = z * z - r * r;  // > 0: validate() keeps the sphere in front of the camera
  const double root = r * std::sqrt(std::max(0.0, a * a + z * z - r * r));
  const double uLo = (a * z - root) / denom;
  const double uHi = (a * z + root) / denom;
  const double lo = std::floor(principal + focal * uLo - 0.5) - 1.0;
  const double hi = std::ceil(principal + focal * uHi - 0.5) + 2.0;
  const auto clampTo = [size](double v) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(size)));
  };
  return {clampTo(lo), clampTo(hi)};
}

// Pixel-centre ray components in normalized image coordinates, shared by every pixel of a
// column (x) or row (y).
std::vector<double> pixelCentreCoords(int count, double principal, double focal) {
  std::vector<double> out(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) out[static_cast<std::size_t>(i)] = (i + 0.5 - principal) / focal;
  return out;
}

std::vector<float> pixelCentreCoordsF(int count, double principal, double focal) {
  std::vector<float> out(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i)
    out[static_cast<std::size_t>(i)] = static_cast<float>((i + 0.5 - principal) / focal);
  return out;
}

constexpr float kPiF = std::numbers::pi_v<float>;
constexpr float kTwoOverPiF = 2.0f / std::numbers::pi_v<float>;
constexpr float kOneOverPiF = 1.0f / std::numbers::pi_v<float>;

// atan2(y, x) for y ≥ 0, in [0, π] — all three Rusinkiewicz angles have this form (the φd
// mirror fold is atan2(|y|, x)). Octant reduction to a = min/max ∈ [0, 1] and the polynomial of
// Abramowitz & Stegun 4.4.49 (|ε| ≤ 2e-8 rad, so float rounding dominates). One division, no
// libm call and no special-case branches (libm's atan2 was a third of the loop's time).
inline float atan2Upper(float y, float x) {
  const float ax = std::abs(x);
  const float mn = y < ax ? y : ax;
  const float mx = y < ax ? ax : y;
  const float a = mn / (mx > 0.0f ? mx : 1.0f);
  const float z = a * a;
  float p = -0.0161657367f + z * 0.0028662257f;
  p = 0.0429096138f + z * p;
  p = -0.0752896400f + z * p;
  p = 0.1065626393f + z * p;
  p = -0.1420889944f + z * p;
  p = 0.1999355085f + z * p;
  p = -0.3333314528f + z * p;
  p = 1.0f + z * p;
  p *= a;
  p = y > ax ? 0.5f * kPiF - p : p;
  return x < 0.0f ? kPiF - p : p;
}

Eigen::Vector3d rayFromNormalized(double u, double v) {
  return Eigen::Vector3d(u, v, 1.0).normalized();
}

struct CircleParams {
  double cx, cy, r;
};

// Kåsa: |p|² + D x + E y + F = 0 is linear in (D, E, F). Points are centred first so the
// normal equations stay well conditioned at image coordinates of ~1000 px.
std::optional<CircleParams> kasaFit(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::MatrixXd a(static_cast<Eigen::Index>(pts.size()), 3);
  Eigen::VectorXd rhs(static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d p = pts[i] - mean;
    const auto row = static_cast<Eigen::Index>(i);
    a(row, 0) = p.x();
    a(row, 1) = p.y();
    a(row, 2) = 1.0;
    rhs(row) = -p.squaredNorm();
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 3) return std::nullopt;
  const Eigen::Vector3d def = qr.solve(rhs);
  const double r2 = 0.25 * (def(0) * def(0) + def(1) * def(1)) - def(2);
  if (!def.allFinite() || !(r2 > 0.0)) return std::nullopt;
  return CircleParams{mean.x() - 0.5 * def(0), mean.y() - 0.5 * def(1), std::sqrt(r2)};
}

double geometricCost(const std::vector<Eigen::Vector2d>& pts, const CircleParams& c) {
  double sum = 0.0;
  for (const auto& p : pts) {
    const double e = std::hypot(p.x() - c.cx, p.y() - c.cy) - c.r;
    sum += e * e;
  }
  return sum;
}

// Gauss–Newton on Σ (‖p − c‖ − r)²: the algebraic fit weights points by their distance and is
// biased for partial or noisy outlines; the geometric one is what "sub-pixel" means.
CircleParams refineGeometric(const std::vector<Eigen::Vector2d>& pts, CircleParams c) {
  double cost = geometricCost(pts, c);
  for (int iter = 0; iter < 50; ++iter) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const auto& p : pts) {
      const double dx = p.x() - c.cx, dy = p.y() - c.cy;
      const double d = std::hypot(dx, dy);
      if (!(d > 0.0)) continue;
      const Eigen::Vector3d j(-dx / d, -dy / d, -1.0);
      jtj += j * j.transpose();
      jtr += j * (d - c.r);
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(jtj);
    if (ldlt.info() != Eigen::Success) break;
    const Eigen::Vector3d step = ldlt.solve(-jtr);
    if (!step.allFinite()) break;
    const CircleParams next{c.cx + step(0), c.cy + step(1), c.r + step(2)};
    const double nextCost = geometricCost(pts, next);
    if (!(nextCost <= cost) || !(next.r > 0.0)) break;  // keep the best; GN rarely overshoots here
    c = next;
    cost = nextCost;
    if (step.norm() < 1e-10 * (1.0 + c.r)) break;
  }
  return c;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
CameraIntrinsics CameraIntrinsics::resizedTo(int newWidthPx, int newHeightPx) const {
  if (newWidthPx <= 0 || newHeightPx <= 0)
    throw InvalidInput("camera: resized image must be positive, got " + std::to_string(newWidthPx) + "×" +
                       std::to_string(newHeightPx));
  const double scale = static_cast<double>(newWidthPx) / widthPx;
  return {focalPx * scale, principalXPx * scale, principalYPx * scale, newWidthPx, newHeightPx};
}

Eigen::Vector3d CameraIntrinsics::rayDirection(double xPx, double yPx) const {
  return rayFromNormalized((xPx - principalXPx) / focalPx, (yPx - principalYPx) / focalPx);
}

Eigen::Vector2d CameraIntrinsics::project(const Eigen::Vector3d& pointMm) const {
  return {principalXPx + focalPx * pointMm.x() / pointMm.z(),
          principalYPx + focalPx * pointMm.y() / pointMm.z()};
}

Eigen::Vector3d RigGeometry::lightPositionMm() const {
  const double beta = betaDeg * kDegToRad;
  const double elev = lightElevationDeg * kDegToRad;
  const Eigen::Vector3d dir(std::cos(elev) * std::sin(beta), -std::sin(elev),
                            -std::cos(elev) * std::cos(beta));
  return sphereCentreMm + lightDistanceMm * dir;
}

void RigGeometry::validate() const {
  constexpr const char* fn = "rig geometry";
  const std::string p = std::string(fn) + ": ";
  if (!std::isfinite(sphereRadiusMm) || !(sphereRadiusMm > 0.0))
    throw InvalidInput(p + "sphereRadiusMm must be finite and > 0, got " + formatNumber(sphereRadiusMm));
  if (!sphereCentreMm.allFinite())
    throw InvalidInput(p + "sphereCentreMm is not finite");
  if (!(sphereCentreMm.z() > sphereRadiusMm))
    throw InvalidInput(p + "sphereCentreMm.z = " + formatNumber(sphereCentreMm.z()) +
                       " mm, expected > sphereRadiusMm = " + formatNumber(sphereRadiusMm) +
                       " mm (the whole sphere in front of the camera; a camera inside or "
                       "beside the sphere sees no outline)");
  validateCamera(camera, fn);
  if (!std::isfinite(lightDistanceMm) || !(lightDistanceMm > sphereRadiusMm))
    throw InvalidInput(p + "lightDistanceMm = " + formatNumber(lightDistanceMm) +
                       " mm, expected > sphereRadiusMm = " + formatNumber(sphereRadiusMm) +
                       " mm (the light must be outside the sphere)");
  if (!std::isfinite(lightElevationDeg) || !(std::abs(lightElevationDeg) < 90.0))
    throw InvalidInput(p + "lightElevationDeg = " + formatNumber(lightElevationDeg) +
                       "°, expected within (−90°, 90°)");
  if (!std::isfinite(betaDeg) || !(std::abs(betaDeg) <= 180.0))
    throw InvalidInput(p + "betaDeg = " + formatNumber(betaDeg) + "°, expected within [−180°, 180°]");
}

RigGeometry RigGeometry::defaultRig(double betaDeg) {
  RigGeometry rig{
      .sphereRadiusMm = 40.0,
      .sphereCentreMm = Eigen::Vector3d(0.0, 0.0, 1000.0),
      .camera = {.focalPx = 10000.0, .principalXPx = 680.0, .principalYPx = 512.0,
                 .widthPx = 1360, .heightPx = 1024},
      .lightDistanceMm = 1500.0,
      .lightElevationDeg = 0.0,
      .betaDeg = betaDeg,
  };
  rig.validate();
  return rig;
}

std::optional<SurfacePoint> intersectPixel(const RigGeometry& rig, double xPx, double yPx) {
  rig.validate();
  requireFinite(xPx, "intersectPixel: xPx");
  requireFinite(yPx, "intersectPixel: yPx");
  const Scene scene = sceneOf(rig);
  const double u = (xPx - rig.camera.principalXPx) / rig.camera.focalPx;
  const double v = (yPx - rig.camera.principalYPx) / rig.camera.focalPx;
  SurfacePoint hit;
  if (!trace(scene, rayFromNormalized(u, v), hit)) return std::nullopt;
  return hit;
}

double pointSourceFactor(const RigGeometry& rig, const Eigen::Vector3d& normal) {
  const Eigen::Vector3d centre = rig.sphereCentreMm, light = rig.lightPositionMm();
  const Eigen::Vector3d point = centre + rig.sphereRadiusMm * normal;
  const double cosI = normal.dot((light - point).normalized());
  if (!(cosI > 0.0)) return 0.0;
  return cosI * (light - centre).squaredNorm() / (light - point).squaredNorm();
}

std::vector<float> computeGeometricFactor(const RigGeometry& rig, const SphereView& view, double minCos) {
  const Eigen::Vector3d centre = rig.sphereCentreMm, light = rig.lightPositionMm();
  const double d0Squared = (light - centre).squaredNorm();
  std::vector<float> factor(view.mask.size(), 0.0f);
  for (std::size_t i = 0; i < view.mask.size(); ++i) {
    if (!view.mask[i]) continue;
    const Eigen::Vector3d n = view.normal[i].cast<double>();
    const double cosI = n.dot(view.wi[i].cast<double>()), cosO = n.dot(view.wo[i].cast<double>());
    if (cosI < minCos || cosO < minCos) continue;
    const Eigen::Vector3d point = centre + rig.sphereRadiusMm * n;
    factor[i] = static_cast<float>(cosI * d0Squared / (light - point).squaredNorm());
  }
  return factor;
}

SphereView computeSphereView(const RigGeometry& rig) {
  rig.validate();
  const CameraIntrinsics& cam = rig.camera;
  const Scene scene = sceneOf(rig);
  const auto w = static_cast<std::size_t>(cam.widthPx);
  const auto h = static_cast<std::size_t>(cam.heightPx);
  SphereView view;
  view.widthPx = cam.widthPx;
  view.heightPx = cam.heightPx;
  view.mask.assign(w * h, 0);
  view.normal.assign(w * h, Eigen::Vector3f::Zero());
  view.wi.assign(w * h, Eigen::Vector3f::Zero());
  view.wo.assign(w * h, Eigen::Vector3f::Zero());
  view.cosThetaI.assign(w * h, 0.0f);

  const std::vector<double> us = pixelCentreCoords(cam.widthPx, cam.principalXPx, cam.focalPx);
  const std::vector<double> vs = pixelCentreCoords(cam.heightPx, cam.principalYPx, cam.focalPx);
  const Eigen::Vector3d& c = rig.sphereCentreMm;
  const auto [x0, x1] = pixelRange(c.x(), c.z(), rig.sphereRadiusMm, cam.focalPx,
                                   cam.principalXPx, cam.widthPx);
  const auto [y0, y1] = pixelRange(c.y(), c.z(), rig.sphereRadiusMm, cam.focalPx,
                                   cam.principalYPx, cam.heightPx);
  SurfacePoint hit;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      if (!trace(scene, rayFromNormalized(us[static_cast<std::size_t>(x)],
                                          vs[static_cast<std::size_t>(y)]),
                 hit))
        continue;
      const double cosI = hit.normal.dot(hit.wi);
      if (!(cosI > 0.0) || !(hit.normal.dot(hit.wo) > 0.0)) continue;
      const std::size_t k = static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x);
      view.mask[k] = 1;
      view.normal[k] = hit.normal.cast<float>();
      view.wi[k] = hit.wi.cast<float>();
      view.wo[k] = hit.wo.cast<float>();
      view.cosThetaI[k] = static_cast<float>(cosI);
    }
  }
  return view;
}

BinIndexImage computeBinIndexImage(const RigGeometry& rig, const AngularBinning& binning) {
  rig.validate();
  const CameraIntrinsics& cam = rig.camera;
  const auto w = static_cast<std::size_t>(cam.widthPx);
  const auto h = static_cast<std::size_t>(cam.heightPx);
  BinIndexImage out;
  out.widthPx = cam.widthPx;
  out.heightPx = cam.heightPx;
  out.resolution = binning.resolution();
  out.bin.assign(w * h, -1);

  // Hoisted: per-column and per-row ray components, the outline's bounding box (≈ 45 % of the
  // default frame) outside which nothing is traced, and everything about the sphere and light.
  // The loop runs in float with a polynomial atan2 (~3× faster than double + libm). Angles come
  // out within ~1e-6 rad of the double path; the narrowest bin, θh bin 0, is (π/2)/N² wide —
  // 3.8e-4 rad at N = 64 — so only pixels within a hair of a bin boundary can land in the
  // neighbouring bin (tests bound the fraction and check the neighbour).
  // Precision is kept where float would lose it: everything is relative to the sphere centre
  // (no 1000 mm − 960 mm cancellations) and the normal comes from the ray's closest approach.
  const std::vector<float> us = pixelCentreCoordsF(cam.widthPx, cam.principalXPx, cam.focalPx);
  const std::vector<float> vs = pixelCentreCoordsF(cam.heightPx, cam.principalYPx, cam.focalPx);
  const Eigen::Vector3d& cd = rig.sphereCentreMm;
  const auto [x0, x1] = pixelRange(cd.x(), cd.z(), rig.sphereRadiusMm, cam.focalPx,
                                   cam.principalXPx, cam.widthPx);
  const auto [y0, y1] = pixelRange(cd.y(), cd.z(), rig.sphereRadiusMm, cam.focalPx,
                                   cam.principalYPx, cam.heightPx);
  const Eigen::Vector3f c = cd.cast<float>();
  const Eigen::Vector3f lightRel = (rig.lightPositionMm() - cd).cast<float>();
  const auto r = static_cast<float>(rig.sphereRadiusMm);
  const float r2 = r * r;
  const float invR = 1.0f / r;
  const float n = static_cast<float>(binning.resolution());
  const int nMax = binning.resolution() - 1;
  const auto stride = static_cast<std::int32_t>(binning.resolution());
  const auto toIndex = [nMax](float v) {
    const int i = static_cast<int>(v);  // v ≥ 0: truncation is floor
    return static_cast<std::int32_t>(i > nMax ? nMax : i);
  };

  for (int y = y0; y < y1; ++y) {
    std::int32_t* row = out.bin.data() + static_cast<std::size_t>(y) * w;
    const float v = vs[static_cast<std::size_t>(y)];
    const float v2p1 = v * v + 1.0f;
    for (int x = x0; x < x1; ++x) {
      const float u = us[static_cast<std::size_t>(x)];
      const float invLen = 1.0f / std::sqrt(u * u + v2p1);
      const float dx = u * invLen, dy = v * invLen, dz = invLen;
      const float b = dx * c.x() + dy * c.y() + dz * c.z();
      const float qx = c.x() - b * dx, qy = c.y() - b * dy, qz = c.z() - b * dz;
      const float disc = r2 - (qx * qx + qy * qy + qz * qz);
      if (!(disc >= 0.0f)) continue;
      // Hit = b d − √disc d; hit − centre = −q − √disc d, so n needs no large differences.
      const float sq = std::sqrt(disc);
      const float nx = -(qx + sq * dx) * invR, ny = -(qy + sq * dy) * invR,
                  nz = -(qz + sq * dz) * invR;
      const float lx = lightRel.x() - r * nx, ly = lightRel.y() - r * ny,
                  lz = lightRel.z() - r * nz;
      const float invL = 1.0f / std::sqrt(lx * lx + ly * ly + lz * lz);
      const float ix = lx * invL, iy = ly * invL, iz = lz * invL;  // wi
      const float ox = -dx, oy = -dy, oz = -dz;                      // wo
      const float cosI = nx * ix + ny * iy + nz * iz;
      const float cosO = nx * ox + ny * oy + nz * oz;
      if (!(cosI > 0.0f) || !(cosO > 0.0f)) continue;

      const float sx = ix + ox, sy = iy + oy, sz = iz + oz;
      const float sumLen = std::sqrt(sx * sx + sy * sy + sz * sz);
      const float invSum = 1.0f / sumLen;  // > 0: wi and wo both leave the surface
      const float hx = sx * invSum, hy = sy * invSum, hz = sz * invSum;
      // yd = n × h (length sin θh), xd = yd × h; see rusinkiewicz.cpp.
      float yx = ny * hz - nz * hy, yy = nz * hx - nx * hz, yz = nx * hy - ny * hx;
      const float sinH = std::sqrt(yx * yx + yy * yy + yz * yz);
      const float thetaH = atan2Upper(sinH, nx * hx + ny * hy + nz * hz);
      const float mx = ix - ox, my = iy - oy, mz = iz - oz;  // |wi ∓ wo| = 2 sin θd, 2 cos θd
      const float thetaD = atan2Upper(std::sqrt(mx * mx + my * my + mz * mz), sumLen);
      // h ∥ n: φd is undefined; use the same fallback binormal as the double path.
      if (sinH < 1e-7f) {
        const float sgn = nz < 0.0f ? -1.0f : 1.0f;
        const float ba = -1.0f / (sgn + nz);
        yx = nx * ny * ba;
        yy = sgn + ny * ny * ba;
        yz = -ny;
      }
      const float xx = yy * hz - yz * hy, xy = yz * hx - yx * hz, xz = yx * hy - yy * hx;
      const float phiFolded = atan2Upper(std::abs(ix * yx + iy * yy + iz * yz),
                                         ix * xx + iy * xy + iz * xz);

      const std::int32_t iH = toIndex(std::sqrt(thetaH * kTwoOverPiF) * n);
      const std::int32_t iD = toIndex(thetaD * kTwoOverPiF * n);
      const std::int32_t iP = toIndex(phiFolded * kOneOverPiF * n);
      row[x] = (iH * stride + iD) * stride + iP;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
std::vector<Eigen::Vector2d> findEdgePoints(std::span<const float> image, int widthPx,
                                            int heightPx, float threshold) {
  if (widthPx <= 0 || heightPx <= 0)
    throw InvalidInput("findEdgePoints: image size " + std::to_string(widthPx) + " × " +
                       std::to_string(heightPx) + " px, expected both > 0");
  const auto w = static_cast<std::size_t>(widthPx);
  const auto h = static_cast<std::size_t>(heightPx);
  if (image.size() != w * h)
    throw InvalidInput("findEdgePoints: image has " + std::to_string(image.size()) +
                       " pixels, expected width × height = " + std::to_string(w) + " × " +
                       std::to_string(h) + " = " + std::to_string(w * h));
  if (!std::isfinite(threshold))
    throw InvalidInput("findEdgePoints: threshold is not finite");

  std::vector<Eigen::Vector2d> pts;
  const double t = static_cast<double>(threshold);
  // A crossing lies between two neighbouring pixel centres with one value below and one at or
  // above the threshold; its position is the linear interpolation of the two values.
  const auto crossing = [t](float a, float b, double& frac) {
    if (!std::isfinite(a) || !std::isfinite(b)) return false;
    const double da = static_cast<double>(a), db = static_cast<double>(b);
    if ((da < t) == (db < t)) return false;
    frac = (t - da) / (db - da);
    return true;
  };
  double f = 0.0;
  for (std::size_t y = 0; y < h; ++y) {
    const float* row = image.data() + y * w;
    for (std::size_t x = 0; x + 1 < w; ++x)
      if (crossing(row[x], row[x + 1], f))
        pts.emplace_back(static_cast<double>(x) + 0.5 + f, static_cast<double>(y) + 0.5);
  }
  for (std::size_t y = 0; y + 1 < h; ++y) {
    const float* row = image.data() + y * w;
    for (std::size_t x = 0; x < w; ++x)
      if (crossing(row[x], row[x + w], f))
        pts.emplace_back(static_cast<double>(x) + 0.5, static_cast<double>(y) + 0.5 + f);
  }
  return pts;
}

std::optional<ImageCircle> fitSphereCircle(std::span<const float> image, int widthPx,
                                           int heightPx, float threshold) {
  std::vector<Eigen::Vector2d> pts = findEdgePoints(image, widthPx, heightPx, threshold);
  if (pts.size() < kMinEdgePoints) return std::nullopt;
  std::optional<CircleParams> c = kasaFit(pts);
  if (!c) return std::nullopt;

  // Drop crossings that belong to something else (dust, a reflection of the mount): far from
  // the first circle compared with how well the bulk of the points fit it. The floor keeps
  // genuine noisy edge points (spread ~0.1 px) from being trimmed.
  std::vector<double> res(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    res[i] = std::abs(std::hypot(pts[i].x() - c->cx, pts[i].y() - c->cy) - c->r);
  std::vector<double> sorted = res;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  const double limit = std::max(6.0 * sorted[sorted.size() / 2], 0.75);
  std::vector<Eigen::Vector2d> kept;
  kept.reserve(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (res[i] <= limit) kept.push_back(pts[i]);
  if (kept.size() < kMinEdgePoints) return std::nullopt;
  if (kept.size() != pts.size()) {
    c = kasaFit(kept);
    if (!c) return std::nullopt;
  }

  const CircleParams fit = refineGeometric(kept, *c);
  if (!std::isfinite(fit.cx) || !std::isfinite(fit.cy) || !(fit.r > 0.0) ||
      !std::isfinite(fit.r))
    return std::nullopt;
  const double rms = std::sqrt(geometricCost(kept, fit) / static_cast<double>(kept.size()));
  return ImageCircle{fit.cx, fit.cy, fit.r, rms, kept.size()};
}

std::optional<Eigen::Vector3d> sphereCentreFromCircle(const ImageCircle& circle,
                                                      const CameraIntrinsics& camera,
                                                      double sphereRadiusMm) {
  if (!std::isfinite(sphereRadiusMm) || !(sphereRadiusMm > 0.0))
    throw InvalidInput("sphereCentreFromCircle: sphereRadiusMm must be finite and > 0, got " +
                       formatNumber(sphereRadiusMm));
  if (!std::isfinite(camera.focalPx) || !(camera.focalPx > 0.0))
    throw InvalidInput("sphereCentreFromCircle: camera.focalPx must be finite and > 0, got " +
                       formatNumber(camera.focalPx));
  if (!std::isfinite(circle.centreXPx) || !std::isfinite(circle.centreYPx) ||
      !std::isfinite(circle.radiusPx) || !(circle.radiusPx > 0.0))
    return std::nullopt;

  // Normalized image plane (z = 1). A sphere seen at field angle γ with angular radius α
  // projects to an ellipse, major axis radial, with K = cos²α − sin²γ:
  //   centre at tan-distance sinγ cosγ / K, semi-axes a = sinα cosα / K, b = sinα / √K.
  // The least-squares circle through its outline has the ellipse's centre and radius (a + b)/2
  // (row/column sampling has four-fold symmetry, which cancels the cos 2θ term of the
  // ellipse's radius), so solve those two equations for (γ, α) by fixed-point iteration.
  const Eigen::Vector2d pc((circle.centreXPx - camera.principalXPx) / camera.focalPx,
                           (circle.centreYPx - camera.principalYPx) / camera.focalPx);
  const double rc = pc.norm();
  const double rho = circle.radiusPx / camera.focalPx;
  const Eigen::Vector2d azimuth = rc > 0.0 ? Eigen::Vector2d(pc / rc) : Eigen::Vector2d(1.0, 0.0);
  double gamma = std::atan(rc);
  double alpha = std::atan(rho);
  for (int iter = 0; iter < 100; ++iter) {
    const double sg = std::sin(gamma), cg = std::cos(gamma);
    const double sa = std::sin(alpha), ca = std::cos(alpha);
    const double k = ca * ca - sg * sg;
    if (!(k > 0.0)) return std::nullopt;  // the sphere would reach the camera's horizon
    const double centreModel = sg * cg / k;
    const double radiusModel = 0.5 * (sa * ca / k + sa / std::sqrt(k));
    const double nextGamma = std::atan(std::tan(gamma) + (rc - centreModel));
    const double nextAlpha = std::atan(std::tan(alpha) + (rho - radiusModel));
    const double change = std::abs(nextGamma - gamma) + std::abs(nextAlpha - alpha);
    gamma = nextGamma;
    alpha = nextAlpha;
    if (change < 1e-15) break;
  }
  if (!(alpha > 0.0) || !(alpha < 0.5 * std::numbers::pi) || !std::isfinite(gamma))
    return std::nullopt;
  const double distance = sphereRadiusMm / std::sin(alpha);
  const Eigen::Vector3d dir(std::sin(gamma) * azimuth.x(), std::sin(gamma) * azimuth.y(),
                            std::cos(gamma));
  return Eigen::Vector3d(distance * dir);
}

std::optional<Eigen::Vector3d> sphereCentreFromEdgePoints(
    std::span<const Eigen::Vector2d> edgePointsPx, const CameraIntrinsics& camera,
    double sphereRadiusMm) {
  if (!std::isfinite(sphereRadiusMm) || !(sphereRadiusMm > 0.0))
    throw InvalidInput("sphereCentreFromEdgePoints: sphereRadiusMm must be finite and > 0, got " +
                       formatNumber(sphereRadiusMm));
  if (!std::isfinite(camera.focalPx) || !(camera.focalPx > 0.0))
    throw InvalidInput("sphereCentreFromEdgePoints: camera.focalPx must be finite and > 0, got " +
                       formatNumber(camera.focalPx));
  if (edgePointsPx.size() < kMinEdgePoints) return std::nullopt;
  // Every outline ray r satisfies r·c = cos α (c the unit direction to the centre), i.e.
  // r·w = 1 with w = c / cos α: linear least squares, exact for any field angle.
  Eigen::MatrixXd a(static_cast<Eigen::Index>(edgePointsPx.size()), 3);
  for (std::size_t i = 0; i < edgePointsPx.size(); ++i) {
    const Eigen::Vector2d& p = edgePointsPx[i];
    if (!p.allFinite()) return std::nullopt;
    a.row(static_cast<Eigen::Index>(i)) = camera.rayDirection(p.x(), p.y()).transpose();
  }
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(a.rows());
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 3) return std::nullopt;
  const Eigen::Vector3d wv = qr.solve(ones);
  const double len = wv.norm();
  if (!wv.allFinite() || !(len > 1.0) || !(wv.z() > 0.0)) return std::nullopt;
  const double cosAlpha = 1.0 / len;
  const double sinAlpha = std::sqrt(1.0 - cosAlpha * cosAlpha);
  return Eigen::Vector3d((sphereRadiusMm / sinAlpha) * (wv / len));
}

}  // namespace brrdf
