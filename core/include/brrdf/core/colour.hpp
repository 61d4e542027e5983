// colour.hpp — CIE colorimetry: the 1931 observer, D65, Planck's law, XYZ, sRGB, L*a*b*, ΔE00.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include <Eigen/Core>

#include "brrdf/core/spectral.hpp"

namespace brrdf {

// ---------------------------------------------------------------------------------------------
// Physical constants (CODATA 2018; h, c and k_B are exact in the 2019 SI).

inline constexpr double kPlanckConstantJs = 6.62607015e-34;      ///< h, J·s
inline constexpr double kSpeedOfLightMPerS = 299792458.0;        ///< c, m/s
inline constexpr double kBoltzmannConstantJPerK = 1.380649e-23;  ///< k_B, J/K
/// Wien's displacement constant b = λ_max·T for spectral radiance per wavelength, m·K.
inline constexpr double kWienDisplacementMK = 2.897771955e-3;
/// Stefan–Boltzmann constant σ, W·m⁻²·K⁻⁴ (M = σT⁴ = π ∫ B dλ).
inline constexpr double kStefanBoltzmannWPerM2K4 = 5.670374419e-8;

// ---------------------------------------------------------------------------------------------
// CIE 1931 2° standard observer

inline constexpr double kCieMinNm = 360.0;  ///< first row of the CIE 1 nm tabulation
inline constexpr double kCieMaxNm = 830.0;  ///< last row of the CIE 1 nm tabulation
/// ∫ ȳ(λ) dλ over 360–830 nm for the 1 nm table, in nm: the value pbrt-v4 publishes as
/// CIE_Y_integral. The equal-energy spectrum s ≡ 1 has Y = kCieYIntegral.
inline constexpr double kCieYIntegral = 106.856895;
/// Maximum luminous efficacy K_m (lm/W) at 555 nm (540 THz) that turns ∫ L ȳ dλ into luminance.
inline constexpr double kMaxLuminousEfficacyLmPerW = 683.0;

/// x̄, ȳ, z̄ of the CIE 1931 2° observer, 360–830 nm at 1 nm, as published (dimensionless,
/// ȳ = V(λ), peak ȳ(555) = 1). Piecewise-linear between rows, 0 outside like every spectrum.
struct CieObserver {
  SampledSpectrum x;
  SampledSpectrum y;
  SampledSpectrum z;
};

/// The tabulated observer (built once, thread-safe; see docs/colour.md for the source).
[[nodiscard]] const CieObserver& cie1931Observer();

/// CIE standard illuminant D65, relative spectral power, 300–830 nm at 1 nm, 100 at 560 nm.
[[nodiscard]] const SampledSpectrum& cieD65();

// ---------------------------------------------------------------------------------------------
// Planck's law

/// Black-body spectral radiance B_λ(λ, T) in W·sr⁻¹·m⁻²·nm⁻¹ (per nanometre of wavelength).
/// Throws InvalidInput unless wavelengthNm and temperatureK are finite and > 0.
[[nodiscard]] double planckSpectralRadiance(double wavelengthNm, double temperatureK);

/// B_λ(λ, T) sampled on `grid` (same units). Throws InvalidInput for a bad temperature or a grid
/// that reaches λ ≤ 0.
[[nodiscard]] SampledSpectrum planckSpectrum(double temperatureK, const WavelengthGrid& grid);

// ---------------------------------------------------------------------------------------------
// Spectrum → XYZ

/// Raw tristimulus integrals (∫ s x̄ dλ, ∫ s ȳ dλ, ∫ s z̄ dλ) of an emission spectrum, in the
/// spectrum's unit × nm. Exact for the piecewise-linear spectrum and CMFs. An equal-energy
/// spectrum of value 1 gives Y = kCieYIntegral; divide by it for "Y = 1 at unit radiance".
[[nodiscard]] Eigen::Vector3d spectrumToXyz(const SampledSpectrum& emission);

/// XYZ of a reflecting surface under `illuminant`: ∫ r I x̄ dλ / ∫ I ȳ dλ, so the perfect white
/// reflector (r ≡ 1 where I is defined) has Y = 1 and XYZ = the illuminant's white point.
/// Exact for piecewise-linear r and I (the triple product is cubic per interval: Simpson).
/// Throws InvalidInput when the illuminant has no luminance (∫ I ȳ dλ ≤ 0).
[[nodiscard]] Eigen::Vector3d reflectanceToXyz(const SampledSpectrum& reflectance,
                                               const SampledSpectrum& illuminant);

/// (x, y) = (X, Y) / (X + Y + Z); nullopt when X + Y + Z is 0 or not finite (black has none).
[[nodiscard]] std::optional<Eigen::Vector2d> xyChromaticity(const Eigen::Vector3d& xyz);

/// XYZ with luminance Y of chromaticity (x, y). Throws InvalidInput unless y > 0.
[[nodiscard]] Eigen::Vector3d xyToXyz(double x, double y, double luminanceY = 1.0);

// ---------------------------------------------------------------------------------------------
// sRGB (IEC 61966-2-1)

/// sRGB primaries and white, CIE 1931 xy (IEC 61966-2-1 = ITU-R BT.709 primaries, D65 white
/// rounded to (0.3127, 0.3290) as the standard states it).
inline constexpr double kSrgbRedX = 0.64, kSrgbRedY = 0.33;
inline constexpr double kSrgbGreenX = 0.30, kSrgbGreenY = 0.60;
inline constexpr double kSrgbBlueX = 0.15, kSrgbBlueY = 0.06;
inline constexpr double kSrgbWhiteX = 0.3127, kSrgbWhiteY = 0.3290;

/// The linear-sRGB → XYZ matrix derived from the primaries and the white above (white Y = 1):
/// columns are the primaries' XYZ, scaled so RGB (1,1,1) maps to the white.
[[nodiscard]] const Eigen::Matrix3d& linearSrgbToXyzMatrix();
/// Its inverse (XYZ → linear sRGB).
[[nodiscard]] const Eigen::Matrix3d& xyzToLinearSrgbMatrix();
/// XYZ of the sRGB white, (x, y) = (0.3127, 0.3290), Y = 1.
[[nodiscard]] Eigen::Vector3d srgbWhiteXyz();

/// XYZ (white Y = 1) → linear sRGB. Out-of-gamut colours come out < 0 or > 1, unclipped.
[[nodiscard]] Eigen::Vector3d xyzToLinearSrgb(const Eigen::Vector3d& xyz);
[[nodiscard]] Eigen::Vector3d linearSrgbToXyz(const Eigen::Vector3d& linearRgb);

/// The sRGB transfer function, linear → encoded: 12.92·L for L ≤ 0.0031308, otherwise
/// 1.055·L^(1/2.4) − 0.055. Not clamped (negative values take the linear branch); NaN stays NaN.
[[nodiscard]] double encodeSrgb(double linear);
/// Its inverse, encoded → linear: V/12.92 for V ≤ 0.04045, otherwise ((V + 0.055)/1.055)^2.4.
[[nodiscard]] double decodeSrgb(double encoded);
/// encodeSrgb clamped to [0, 1] and rounded to the nearest of 0…255 (±inf clamp).
/// Throws InvalidInput for NaN: a NaN pixel is an upstream bug, not a colour.
[[nodiscard]] std::uint8_t encodeSrgb8(double linear);

// ---------------------------------------------------------------------------------------------
// CIE 1976 L*a*b* and CIEDE2000

/// CIE 1976 L*a*b* of `xyz` relative to the reference white `whiteXyz` (same scale, e.g. both
/// with white Y = 1). Throws InvalidInput unless xyz is finite and every white component is
/// finite and > 0.
[[nodiscard]] Eigen::Vector3d xyzToLab(const Eigen::Vector3d& xyz, const Eigen::Vector3d& whiteXyz);

/// CIEDE2000 colour difference ΔE00 of two L*a*b* colours (CIE 142-2001), implemented after
/// Sharma, Wu & Dalal, "The CIEDE2000 color-difference formula: implementation notes,
/// supplementary test data, and mathematical observations", Color Res. Appl. 30 (2005) 21–30,
/// including the hue conventions for zero chroma and for hue differences of exactly 180°.
/// kL, kC, kH are the parametric weights (1 for the reference conditions). Symmetric.
/// Throws InvalidInput for non-finite input or a weight that is not > 0.
[[nodiscard]] double ciede2000(const Eigen::Vector3d& lab1, const Eigen::Vector3d& lab2,
                               double kL = 1.0, double kC = 1.0, double kH = 1.0);

// ---------------------------------------------------------------------------------------------
/// The D65 rendering weights: the linear-sRGB contribution of f at each pair (pairs × 3) for a
/// white-normalised D65 lighting a surface at cosθi = 1, L(λo) = Σ f(λo, λi) E(λi) — a white
/// diffuser (f = 1/π on the diagonal) renders at Y = 1. 20 nm bands (the paper's grids).
[[nodiscard]] Eigen::MatrixXd renderWeightsD65(const PairSet& pairs);

namespace detail {
// The published tables, verbatim, defined in cie_tables.cpp. Use cie1931Observer() and cieD65().
inline constexpr std::size_t kCie1931Samples = 471;  // 360…830 nm, 1 nm
inline constexpr double kCieD65FirstNm = 300.0;
inline constexpr double kCieD65LastNm = 830.0;
inline constexpr std::size_t kCieD65Samples = 531;  // 300…830 nm, 1 nm
extern const std::array<double, kCie1931Samples> kCie1931X;
extern const std::array<double, kCie1931Samples> kCie1931Y;
extern const std::array<double, kCie1931Samples> kCie1931Z;
extern const std::array<double, kCieD65Samples> kCieD65;
}  // namespace detail

}  // namespace brrdf
