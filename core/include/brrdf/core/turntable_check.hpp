// turntable_check.hpp — the turntable angle measured from an image: where the sphere's
// terminator (the shadow line n·ωi = 0) lies tells where the light stands.
//
// The camera rides on the turntable arm, so an angle error moves the light, not the sphere: the
// outline stays put and only the shading changes. Near the terminator every material's radiance
// goes to zero with cosθi, whatever its BRDF, so the line where it reaches zero is a
// material-independent ruler for β. docs/calibration.md, "Turntable angle".
//
// The same line tells where the light stands above the turntable plane and how far: raising
// the light tilts the line, bringing it nearer moves the line towards the lit side (the shadow
// of a point light is a small circle, n·u = r / L, not a great circle). docs/calibration.md,
// "Light position".
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <span>

#include "brrdf/core/geometry.hpp"

namespace brrdf {

struct TurntableAngleOptions {
  /// β is searched within the nominal ± this (a larger error is reported as the bound).
  double searchHalfWidthDeg = 1.5;
  /// Pixels whose nominal |cosθi| is at most this enter the fit: the band about the terminator
  /// where the radiance is (to first order) cosθi times a smooth function.
  double bandCos = 0.15;
  /// Pixels seen more grazing than this are left out (the outline's own edge is not the shadow).
  double minCosO = 0.1;
  /// Pixels whose normal lies within this of the mirror direction (the half vector of ωi and ωo
  /// at the nominal angle) are left out: a coat's highlight is surface reflection, not the body
  /// the model describes, and at large β it reaches into the band (grazing Fresnel).
  double highlightExclusionDeg = 25.0;
  /// At most this many band pixels enter the fit (an even stride through them beyond): at the full
  /// sensor the band holds ~75 000, and σ is far below any tolerance long before that.
  std::size_t maxPixels = 12000;
  /// Fewer usable band pixels than this on either side of the terminator: no estimate.
  std::size_t minPixelsPerSide = 40;
};

struct TurntableAngleEstimate {
  double betaDeg = 0.0;       ///< where the image puts the light
  double sigmaDeg = 0.0;      ///< 1σ, from the χ² curvature, inflated by √(χ²/dof) when > 1; +inf at the bound
  std::size_t pixels = 0;     ///< band pixels used (after outlier rejection)
  double reducedChi2 = 0.0;   ///< χ²/dof at the optimum: ≫ 1 means the model did not fit
  bool atSearchBound = false; ///< the optimum is at nominal ± searchHalfWidthDeg (betaDeg): |error| ≥ that
  /// χ² at the nominal angle minus χ² at the optimum: the likelihood-ratio evidence against the
  /// nominal angle (≥ 25 χ²/dof ≈ 5σ), valid at the search bound too, where σ is not.
  double chi2RiseAtNominal = 0.0;
  /// The fit needed the highlight-tail term (a glossy coat at large β).
  bool highlightTail = false;
};

/// Fits β to one merged image (dark-subtracted rate per pixel and its variance, row-major at
/// the rig camera's size; +inf or non-finite variance = unusable pixel) of the rig `nominal`
/// (its betaDeg is the commanded angle). The model over the band pixels:
///   rate = max(0, c) (d₀/d)² [A(c) B(cosθo) + a_t · tail] + b,   c = cosθi(β),
/// A ∈ span{1, c, 1 − F(c; n)}, B ∈ span{1, cosθo, 1 − F(cosθo; n)} (a body under a clear coat of
/// index n, fitted), tail = the far GGX tail of the coat's highlight (docs/calibration.md);
/// β and n by a scan and golden-section search of the profile χ² (the rest solved linearly),
/// then once more without the pixels beyond 6σ (specks, a highlight). A term for the far tail of a
/// clear coat's highlight joins the model only when the image needs it (Δχ² > 25). nullopt when the image
/// cannot tell: too few band pixels on either side (the terminator is behind the rim at small β),
/// no signal (a₀ ≤ 0 or not significant), or a degenerate fit. Throws InvalidInput when the
/// spans do not have the camera's size or the rig is invalid.
[[nodiscard]] std::optional<TurntableAngleEstimate> estimateTurntableAngle(const RigGeometry& nominal,
                                                                           std::span<const float> rate,
                                                                           std::span<const float> variance,
                                                                           const TurntableAngleOptions& options = {});

/// The shadow line's cap angle asin(r / L) in degrees: how far towards the light a light at
/// distance L moves the terminator from the great circle. A change of it is the largest change
/// in the incident direction the distance makes anywhere on the sphere (at the terminator).
[[nodiscard]] double terminatorCapDeg(double sphereRadiusMm, double lightDistanceMm);

struct LightPositionEstimate {
  double betaDeg = 0.0;            ///< the light's azimuth (the turntable angle)
  double elevationDeg = 0.0;       ///< above the turntable plane, as RigGeometry::lightElevationDeg
  double distanceMm = 0.0;         ///< from the sphere centre
  double capDeg = 0.0;             ///< terminatorCapDeg of distanceMm: what the image measures
  double sigmaBetaDeg = 0.0, sigmaElevationDeg = 0.0, sigmaCapDeg = 0.0, sigmaDistanceMm = 0.0;  ///< 1σ, marginal
  double correlationElevationCap = 0.0;
  std::size_t pixels = 0;          ///< band pixels used
  double reducedChi2 = 0.0;        ///< χ²/dof at the optimum
  bool highlightTail = false;      ///< the model needed the highlight-tail term
};

/// Fits the light's azimuth, elevation and distance jointly to one merged image, by the
/// terminator model of estimateTurntableAngle (the same pixels, coat index and tail term, from a
/// β-only fit first), then Newton's method on χ² over (β, elevation, cap angle) with the
/// covariance from its Hessian, inflated by √(χ²/dof) when > 1. One image measures the elevation
/// to a few hundredths of a degree at β ≈ 90° and the cap angle only to about a tenth (it is
/// nearly degenerate with β; docs/calibration.md): combine many images. nullopt where
/// estimateTurntableAngle has none or stops at its bound, when the fit leaves the search window
/// (nominal ± searchHalfWidthDeg in β and elevation, cap 0.01…30°) or does not converge. Throws
/// as estimateTurntableAngle does.
[[nodiscard]] std::optional<LightPositionEstimate> estimateLightPosition(const RigGeometry& nominal,
                                                                         std::span<const float> rate,
                                                                         std::span<const float> variance,
                                                                         const TurntableAngleOptions& options = {});

/// A geometric check's verdict against its tolerance, by 3σ either way.
enum class CheckVerdict { kWithin, kOff, kInconclusive };
/// kOff when |error| − 3σ > tolerance, kWithin when |error| + 3σ ≤ tolerance, else kInconclusive.
[[nodiscard]] CheckVerdict verdictOf(double errorDeg, double sigmaDeg, double toleranceDeg);
[[nodiscard]] const char* verdictName(CheckVerdict v);  ///< "within", "off", "inconclusive"

/// The light's elevation and distance over a calibration's images, against the rig config's.
struct LightPositionSummary {
  std::size_t images = 0, angles = 0;
  double elevationDeg = 0.0, sigmaElevationDeg = 0.0;
  double capDeg = 0.0, sigmaCapDeg = 0.0;          ///< terminatorCapDeg of the distance
  double distanceMm = 0.0, sigmaDistanceMm = 0.0;
  double configuredElevationDeg = 0.0, configuredDistanceMm = 0.0, configuredCapDeg = 0.0;
  double toleranceDeg = 0.0;
  /// Elevation: its error against the tolerance; distance: its cap angle's error — the largest
  /// error in the incident direction the distance makes on the sphere — against the same.
  CheckVerdict elevation = CheckVerdict::kInconclusive, distance = CheckVerdict::kInconclusive;
};

/// Combines estimateLightPosition's fits: per turntable angle the inverse-variance mean, its
/// variance with the model's floor added (images at one angle share the model's error there), then
/// the inverse-variance mean over the angles.
class LightPositionAccumulator {
public:
  /// What the model may be off by at one angle beyond the fits' σ. On synthetic images of known
  /// light position (test_turntable_check.cpp, 21 fits) the errors were consistent with σ alone
  /// (RMS 0.006° and 0.05° at σ ≈ 0.008° and 0.05°); the floors are an allowance of about one
  /// image's σ at 255×192 for what those images lack (a real body's shading), set, not tuned.
  static constexpr double kElevationFloorDeg = 0.01, kCapFloorDeg = 0.03;

  /// Throws InvalidInput for a non-physical configured light or a negative tolerance.
  LightPositionAccumulator(double configuredElevationDeg, double configuredDistanceMm, double sphereRadiusMm, double toleranceDeg);
  void add(double turntableDeg, const LightPositionEstimate& estimate);
  [[nodiscard]] std::size_t images() const { return images_; }
  /// nullopt before the first add.
  [[nodiscard]] std::optional<LightPositionSummary> result() const;

  template <class Archive>
  void visitState(Archive& a) {
    a(elevation_, distance_, radius_, tolerance_, images_, perAngle_);
  }

private:
  friend class StateReader;
  LightPositionAccumulator() : elevation_(0), distance_(0), radius_(0), tolerance_(0) {}
  struct Sums {
    double wE = 0, wEx = 0, wC = 0, wCx = 0;
    template <class Archive>
    void visitState(Archive& a) {
      a(wE, wEx, wC, wCx);
    }
  };
  double elevation_, distance_, radius_, tolerance_;
  std::size_t images_ = 0;
  std::map<double, Sums> perAngle_;
};

}  // namespace brrdf
