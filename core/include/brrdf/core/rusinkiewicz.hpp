// rusinkiewicz.hpp — half/difference angles (Rusinkiewicz 1998), the φd fold and the 3-D bins.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <utility>

#include <Eigen/Core>

namespace brrdf {

/// Rusinkiewicz half/difference angles of a direction pair. θh ∈ [0, π/2] for two directions in
/// the upper hemisphere, θd ∈ [0, π/2], φd ∈ [0, 2π) (unfolded). docs/geometry.md §2.
struct HalfDiff {
  double thetaHRad;  ///< angle between the half vector h and the normal
  double thetaDRad;  ///< angle between wi and h
  double phiDRad;    ///< azimuth of wi about h, measured from the plane containing n and h
};

/// Half/difference angles of (wi, wo) given in the local shading frame (z = normal).
/// h = normalize(wi + wo); d = wi rotated by −φh about n, then by −θh about the binormal.
/// When h ∥ n (θh = 0) φh is undefined and taken as 0, so φd is then the azimuth of wi.
/// Throws InvalidInput when an input is not finite, not unit length (|‖v‖ − 1| > 1e-5, loose
/// enough for vectors that passed through float), or when wi = −wo (no half vector).
[[nodiscard]] HalfDiff toHalfDiff(const Eigen::Vector3d& wiLocal, const Eigen::Vector3d& woLocal);

/// The exact inverse of toHalfDiff: (wi, wo) in the local frame for the given angles and the
/// half-vector azimuth φh. Throws InvalidInput for non-finite angles.
[[nodiscard]] std::pair<Eigen::Vector3d, Eigen::Vector3d> fromHalfDiff(const HalfDiff& angles,
                                                                       double phiHRad);

/// toHalfDiff for directions given in any frame (the camera frame, typically): builds a tangent
/// frame around `normal` and converts. θh, θd and φd do not depend on which tangent is chosen
/// (φd is measured from the n–h plane, which is intrinsic), except for the undefined φd at
/// θh = 0. All three vectors must be unit length (to 1e-5); throws InvalidInput otherwise.
[[nodiscard]] HalfDiff toHalfDiffWorld(const Eigen::Vector3d& normal, const Eigen::Vector3d& wi,
                                       const Eigen::Vector3d& wo);

/// toHalfDiffWorld without the checks, for per-pixel loops that guarantee unit vectors with
/// n·wi > 0 and n·wo > 0 (so the half vector exists). Same arithmetic, same results.
[[nodiscard]] HalfDiff toHalfDiffWorldUnchecked(const Eigen::Vector3d& normal,
                                                const Eigen::Vector3d& wi,
                                                const Eigen::Vector3d& wo) noexcept;

/// The fold this project uses: isotropic mirror symmetry φd ~ 2π − φd (reflection of both
/// directions through the plane containing n and h). Any finite angle in, [0, π] out.
/// Unlike the reciprocity fold it keeps (wi, wo) and (wo, wi) apart, which fluorescence needs:
/// a BRRDF off the diagonal is not reciprocal (paper §4.2; docs/architecture.md §2).
[[nodiscard]] double foldPhiDMirror(double phiDRad);

/// The MERL fold, for documentation and tests only: Helmholtz reciprocity φd ~ φd + π (swapping
/// wi and wo adds π to φd). Any finite angle in, [0, π) out. Wrong for fluorescent data.
[[nodiscard]] double foldPhiDReciprocity(double phiDRad);

/// N × N × N bins over (θh, θd, folded φd). θh uses MERL's square-root mapping (bins crowd near
/// the specular peak): iθh = ⌊√(θh / (π/2)) · N⌋; θd is linear over [0, π/2]; φd is folded with
/// foldPhiDMirror and linear over [0, π]. Every index is clamped to [0, N − 1].
/// Flat index = (iθh · N + iθd) · N + iφd.
class AngularBinning {
public:
  static constexpr int kMinResolution = 2;
  static constexpr int kMaxResolution = 256;

  /// Throws InvalidInput unless 2 ≤ resolution ≤ 256 (32 and 64 are the ones in use).
  explicit AngularBinning(int resolution);

  [[nodiscard]] int resolution() const { return n_; }
  /// N³.
  [[nodiscard]] std::size_t binCount() const;
  /// Bin of a sample; φd may be unfolded (any finite value). Throws InvalidInput for non-finite
  /// angles.
  [[nodiscard]] std::size_t binIndex(const HalfDiff& angles) const;
  /// Bin coordinates {iθh, iθd, iφd} of a flat index; throws InvalidInput when index ≥ N³.
  [[nodiscard]] std::array<int, 3> binCoords(std::size_t index) const;
  /// Angles at the centre of a bin (in the mapped coordinates, so θh of bin i is
  /// ((i + ½)/N)² · π/2); binIndex(binCentre(k)) == k. Throws InvalidInput when index ≥ N³.
  [[nodiscard]] HalfDiff binCentre(std::size_t index) const;
  /// Flat index of bin coordinates; throws InvalidInput unless each lies in [0, N − 1].
  [[nodiscard]] std::size_t indexOf(int iThetaH, int iThetaD, int iPhiD) const;

  /// The per-axis maps binIndex is built from, inline for callers that bin in bulk (and for
  /// tests of one axis, or of another fold). Inputs must be finite (unchecked); φd folded.
  [[nodiscard]] int thetaHIndex(double thetaHRad) const {
    const double x = thetaHRad * (2.0 / 3.14159265358979323846);
    return clampIndex(x > 0.0 ? std::floor(std::sqrt(x) * n_) : 0.0);
  }
  [[nodiscard]] int thetaDIndex(double thetaDRad) const {
    return clampIndex(std::floor(thetaDRad * (2.0 / 3.14159265358979323846) * n_));
  }
  [[nodiscard]] int phiDFoldedIndex(double phiDFoldedRad) const {
    return clampIndex(std::floor(phiDFoldedRad * (1.0 / 3.14159265358979323846) * n_));
  }

  bool operator==(const AngularBinning&) const = default;

private:
  [[nodiscard]] int clampIndex(double i) const {
    if (!(i > 0.0)) return 0;
    return i >= n_ - 1 ? n_ - 1 : static_cast<int>(i);
  }

  int n_;
};

}  // namespace brrdf
