// geometry.hpp — the rig in the camera frame: per-pixel (n, ωi, ωo), bin images, sphere calibration.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/rusinkiewicz.hpp"

namespace brrdf {

// Frame (docs/geometry.md §1): camera-centred, pinhole at the origin, optical axis +z, image x
// (columns, rightwards) → +x, image y (rows, downwards) → +y. Lengths in mm, image coordinates in
// px with pixel (i, j) covering [i, i+1) × [j, j+1), so its centre is (i + ½, j + ½).
// The camera rides on the turntable arm: the sphere is fixed in this frame and the light moves
// with β about the turntable axis (parallel to image y through the sphere centre).

/// Ideal pinhole, square pixels, no distortion.
struct CameraIntrinsics {
  double focalPx;       ///< focal length in pixels
  double principalXPx;  ///< principal point, continuous image coordinates (centre = width/2)
  double principalYPx;
  int widthPx;
  int heightPx;

  /// Unit ray direction (camera frame) through image point (xPx, yPx).
  [[nodiscard]] Eigen::Vector3d rayDirection(double xPx, double yPx) const;
  /// The same camera read out at another resolution (binning, a reduced test rig): focal length
  /// and principal point scale with the width, so the scene covers the same part of the frame.
  [[nodiscard]] CameraIntrinsics resizedTo(int newWidthPx, int newHeightPx) const;
  /// Image point of a camera-frame point in front of the camera (z > 0; unchecked).
  [[nodiscard]] Eigen::Vector2d project(const Eigen::Vector3d& pointMm) const;
};

/// Everything that fixes the per-pixel directions at one turntable angle β.
struct RigGeometry {
  double sphereRadiusMm;
  Eigen::Vector3d sphereCentreMm;  ///< camera frame, typically (0, 0, distance)
  CameraIntrinsics camera;
  double lightDistanceMm;          ///< light source to sphere centre
  double lightElevationDeg = 0.0;  ///< light raised above the turntable plane (towards −y)
  double betaDeg;                  ///< turntable angle; 0 ⇒ light behind the camera, on axis

  /// Light position: sphere centre + lightDistanceMm · (cos e sin β, −sin e, −cos e cos β),
  /// e = lightElevationDeg. With e = 0 this is the contract's (sin β, 0, −cos β): β = 0 puts
  /// the light on the optical axis behind the camera (ωi = ωo at the sphere's front pole).
  [[nodiscard]] Eigen::Vector3d lightPositionMm() const;

  /// Throws InvalidInput, naming the field, for non-physical rigs: radius ≤ 0, sphere not wholly
  /// in front of the camera (centre z ≤ radius, which includes a camera inside the sphere),
  /// focal ≤ 0, image size ≤ 0, non-finite principal point, light inside the sphere
  /// (lightDistanceMm ≤ radius), |elevation| ≥ 90°, |β| > 180°, any non-finite value.
  void validate() const;

  /// The reference rig: 1360 × 1024 camera, principal point at the image centre, 40 mm sphere
  /// 1000 mm in front of it on the optical axis, focal 10 000 px (the sphere's outline has a
  /// radius of 400.3 px, ~800 px across), light 1500 mm from the sphere in the turntable plane.
  [[nodiscard]] static RigGeometry defaultRig(double betaDeg = 0.0);
};

/// A visible sphere point and its directions (camera frame, unit vectors).
struct SurfacePoint {
  Eigen::Vector3d positionMm;
  Eigen::Vector3d normal;
  Eigen::Vector3d wi;  ///< towards the light
  Eigen::Vector3d wo;  ///< towards the camera
};

/// Nearest intersection of the ray through image point (xPx, yPx) with the sphere, or nullopt
/// on a miss. The point may be unlit (normal·wi ≤ 0); the caller decides. Validates the rig
/// (throws InvalidInput) and throws for non-finite coordinates.
[[nodiscard]] std::optional<SurfacePoint> intersectPixel(const RigGeometry& rig, double xPx,
                                                         double yPx);

/// Per-pixel geometry at one β, row-major, width × height. Unmasked pixels hold zeros.
struct SphereView {
  int widthPx = 0;
  int heightPx = 0;
  std::vector<std::uint8_t> mask;  ///< 1 = the pixel centre sees the sphere, lit (n·wi > 0)
  std::vector<Eigen::Vector3f> normal, wi, wo;
  std::vector<float> cosThetaI;    ///< n·wi
};

/// Ray-traces every pixel centre. Throws InvalidInput for an invalid rig.
[[nodiscard]] SphereView computeSphereView(const RigGeometry& rig);

/// The irradiance a sphere point of unit `normal` receives from the rig's point source, relative
/// to what a surface facing the light at the sphere centre's distance receives:
/// cosθi · (d₀/d)², d₀ = |light − centre|, d = |light − point|. 0 when unlit (cosθi ≤ 0).
/// f = L / (E₀ · this) is what the pipeline divides every merged radiance by.
[[nodiscard]] double pointSourceFactor(const RigGeometry& rig, const Eigen::Vector3d& normal);

/// Grazing pixels carry almost no light and a calibration that divides by ~0: the pipeline
/// leaves out the outermost rim, cosθi or cosθo below this (θ > 87.1°).
inline constexpr double kRimCutCos = 0.05;

/// The geometric factor of every pixel of a view (pointSourceFactor of its normal), 0 where the
/// pixel is not a sample: not on the lit, visible sphere, or cosθi or cosθo < minCos. The one
/// computation the run engine, the study and the simulator's truth share.
[[nodiscard]] std::vector<float> computeGeometricFactor(const RigGeometry& rig, const SphereView& view,
                                                        double minCos = kRimCutCos);

/// Bin of every pixel at one β, computed once and reused for all wavelength pairs.
struct BinIndexImage {
  int widthPx = 0;
  int heightPx = 0;
  int resolution = 0;
  std::vector<std::int32_t> bin;  ///< flat AngularBinning index; −1 = not a valid sample
};

/// A pixel is valid when its centre sees the sphere, n·wi > 0 and n·wo > 0. Computed in float
/// for speed (~30 ms for the default 1360 × 1024 rig on one core of the dev box): bins equal
/// binning.binIndex(toHalfDiffWorld(…)) of intersectPixel at the pixel centre except for the
/// rare pixel within ~1e-6 rad of a bin boundary (or of the rim, n·wo → 0), which may land in
/// the neighbouring bin (or be dropped). Throws InvalidInput for an invalid rig.
[[nodiscard]] BinIndexImage computeBinIndexImage(const RigGeometry& rig,
                                                 const AngularBinning& binning);

// --- geometric calibration ---------------------------------------------------------------------

/// The sphere's outline fitted as a circle in image coordinates.
struct ImageCircle {
  double centreXPx;
  double centreYPx;
  double radiusPx;
  double rmsResidualPx;    ///< RMS geometric distance of the used edge points to the circle
  std::size_t edgePoints;  ///< edge points used (after outlier rejection)
};

/// Sub-pixel threshold crossings of `image` (row-major, widthPx × heightPx) along every row and
/// column, placed by linear interpolation between neighbouring pixel centres. Non-finite pixels
/// are skipped. Throws InvalidInput when image.size() ≠ width·height, a size is ≤ 0 or the
/// threshold is not finite.
[[nodiscard]] std::vector<Eigen::Vector2d> findEdgePoints(std::span<const float> image, int widthPx,
                                                          int heightPx, float threshold);

/// Circle through the sphere's outline: edge points (findEdgePoints), an algebraic Kåsa fit,
/// rejection of points far from it, then Gauss–Newton on the geometric distance. nullopt with
/// fewer than 8 edge points or a degenerate (collinear, non-finite) fit. The outline must be
/// complete — use a frame lit from the camera side (β ≈ 0) or a backlit silhouette: a
/// terminator is a shading edge, not the outline. Throws as findEdgePoints.
[[nodiscard]] std::optional<ImageCircle> fitSphereCircle(std::span<const float> image, int widthPx,
                                                         int heightPx, float threshold);

/// Sphere centre (camera frame, mm) from its fitted outline circle. An off-axis sphere (field
/// angle γ, angular radius α) projects to an ellipse, not a circle; this models that ellipse
/// exactly and assumes only that the fitted circle has the ellipse's centre and mean semi-axis
/// (true to second order in the eccentricity). docs/geometry.md §5: < 0.03 mm error at 1000 mm
/// for a perfect fit, where the naive reading (distance from f·tan α, direction through the circle
/// centre) is off by up to 0.8 mm. nullopt when the circle is non-physical. Throws InvalidInput
/// for sphereRadiusMm ≤ 0 or a bad focal.
[[nodiscard]] std::optional<Eigen::Vector3d> sphereCentreFromCircle(
    const ImageCircle& circle, const CameraIntrinsics& camera, double sphereRadiusMm);

/// Exact alternative: the outline rays r of a sphere form a cone, r·c = cos α, which is linear
/// in c/cos α. Solves it by least squares on the edge points (image px) and returns the centre
/// (distance r / sin α along c). No ellipse approximation; nullopt for < 8 points or a singular
/// system. Throws InvalidInput for sphereRadiusMm ≤ 0 or a bad focal.
[[nodiscard]] std::optional<Eigen::Vector3d> sphereCentreFromEdgePoints(
    std::span<const Eigen::Vector2d> edgePointsPx, const CameraIntrinsics& camera,
    double sphereRadiusMm);

}  // namespace brrdf
