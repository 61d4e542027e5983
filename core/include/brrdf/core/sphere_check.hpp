// sphere_check.hpp — where the sample sphere really is, measured from an image of it: the lit
// part of its outline (the limb) against the dark background.
//
// Every per-pixel direction the pipeline bins by comes from the rig config's sphere and camera.
// A sphere off the turntable axis, or a principal point or focal length other than the config's,
// moves the sphere's image away from where the pipeline puts it, and every normal turns by the
// lateral offset over the sphere radius — 0.1° for 0.07 mm on a 40 mm sphere. The outline is
// the ruler: it depends on the geometry only, not on the material. docs/calibration.md, "Sphere
// position".
#pragma once

#include <cstddef>
#include <optional>
#include <span>

#include <Eigen/Core>

#include "brrdf/core/geometry.hpp"

namespace brrdf {

struct SpherePositionOptions {
  /// Outline points whose sphere point the light reaches at less than this cosθi (at the nominal
  /// geometry) are left out: near the terminator the limb fades into the background and the
  /// edge is no longer where the outline is.
  double minLimbCosI = 0.25;
  /// The first pixel inside the outline must reach this fraction of the sphere's body level (the
  /// median over the pixels the config has lit and in view at cosθi ≥ 0.3, cosθo ≥ 0.1) and minSnr
  /// times its noise.
  double minLevelFraction = 0.05;
  double minSnr = 6.0;
  /// The body's median SNR must reach this: in a noisier image (a short probe, a faint pair) the
  /// dim limb pixels drown and the first lit pixel lies inside the outline.
  double minBodySnr = 40.0;
  /// An edge point needs its first lit pixel this far above its noise and the pixel outside it
  /// within 3σ of the background: a limb too dim to tell from the noise is skipped, not read a
  /// pixel inwards.
  double edgeSnr = 12.0;
  /// The fit's RMS residual may not exceed this (a sharp edge's midpoints scatter within ±½ px,
  /// RMS 0.29): beyond it the points are not one outline of the config's size.
  double maxRmsResidualPx = 0.5;
  /// The outline is searched within the nominal image radius ± this fraction of it (≥ 4 px): a
  /// sphere displaced further is not found (nullopt), never mistaken for something else.
  double searchMarginFraction = 0.1;
  /// Fewer usable outline points than this, or a lit arc narrower than minArcDeg: no estimate.
  std::size_t minEdgePoints = 24;
  double minArcDeg = 45.0;
  /// What the fitted offset may be off by beyond its residuals' σ, in pixels, added in
  /// quadrature: the edge errors of neighbouring rows are correlated where the outline crosses
  /// them at a slowly changing phase (RMS error 0.03–0.04 px across the line of sight at 170×128
  /// and 255×192 on the tuning trials, docs/calibration.md "Sphere position").
  double gridFloorPx = 0.05;
};

struct SpherePositionEstimate {
  Eigen::Vector3d centreMm = Eigen::Vector3d::Zero();   ///< camera frame: where the outline puts the sphere
  Eigen::Vector3d offsetMm = Eigen::Vector3d::Zero();   ///< centreMm − the nominal centre
  Eigen::Matrix3d covarianceMm2 = Eigen::Matrix3d::Zero();  ///< of centreMm, 1σ²
  /// The offset across the line of sight over the sphere radius: how far the per-pixel normals
  /// the pipeline computes are turned from the true ones. Fitted at the config's angular radius
  /// (on one side's limb the free fit trades the centre against the radius), so an outline of
  /// another size (a wrong distance or focal length) shows here too.
  double tiltDeg = 0.0;
  /// 1σ of tiltDeg (along the offset; the widest direction when ~0), with the grid floor
  double sigmaTiltDeg = 0.0;
  double lateralOffsetPx = 0.0;  ///< the lateral offset as the image shows it
  double depthOffsetMm = 0.0;    ///< along the line of sight (+ = further away), from the free cone
  double sigmaDepthMm = 0.0;
  std::size_t edgePoints = 0;
  double rmsResidualPx = 0.0;
  double arcDeg = 0.0;  ///< the lit limb's angular extent about the centre
};

/// Finds the lit limb of the sphere in a merged image (dark-subtracted rate per pixel and its
/// variance, row-major at the rig camera's size; non-finite = unusable) and fits the outline
/// cone to it. The edge point on each row and column is the midpoint of the last dark and the
/// first lit pixel centre (lit: ≥ minLevelFraction of the level and minSnr σ), whatever the
/// material does at grazing view.
/// nullopt when the image cannot tell (the limb is in shadow, as at β ≈ 0; too little light or a
/// body SNR below minBodySnr; the sphere outside the search annulus; residuals beyond
/// maxRmsResidualPx). Throws InvalidInput when the spans do not have the
/// camera's size or the rig is invalid.
[[nodiscard]] std::optional<SpherePositionEstimate> estimateSpherePosition(const RigGeometry& nominal,
                                                                           std::span<const float> rate,
                                                                           std::span<const float> variance,
                                                                           const SpherePositionOptions& options = {});

}  // namespace brrdf
