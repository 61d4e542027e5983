// colour.cpp — CIE colorimetry: observer and D65 spectra, Planck's law, XYZ, sRGB, Lab, ΔE00.
#include "brrdf/core/colour.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/LU>

#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {


SampledSpectrum fromTable(double firstNm, double lastNm, const double* values, std::size_t n) {
  const WavelengthGrid grid(firstNm, lastNm, 1.0);
  return SampledSpectrum::onGrid(grid, std::vector<double>(values, values + n));
}

void requireTemperature(double temperatureK) {
  if (!std::isfinite(temperatureK) || !(temperatureK > 0.0))
    throw InvalidInput("planck: temperatureK must be finite and > 0 K, got " + formatNumber(temperatureK));
}

// ∫ a b c dλ over the common support: every factor is linear between the union of the knots,
// so the product is a cubic there and Simpson's rule is exact.
double integrateTripleProduct(const SampledSpectrum& a, const SampledSpectrum& b,
                              const SampledSpectrum& c) {
  if (a.empty() || b.empty() || c.empty()) return 0.0;
  const double lo = std::max({a.minNm(), b.minNm(), c.minNm()});
  const double hi = std::min({a.maxNm(), b.maxNm(), c.maxNm()});
  if (!(hi > lo)) return 0.0;
  std::vector<double> knots{lo, hi};
  for (const SampledSpectrum* s : {&a, &b, &c})
    for (double x : s->wavelengthsNm())
      if (x > lo && x < hi) knots.push_back(x);
  std::sort(knots.begin(), knots.end());
  knots.erase(std::unique(knots.begin(), knots.end()), knots.end());
  const auto f = [&](double x) { return a(x) * b(x) * c(x); };
  double sum = 0.0;
  for (std::size_t i = 1; i < knots.size(); ++i) {
    const double x0 = knots[i - 1], x1 = knots[i];
    sum += (x1 - x0) / 6.0 * (f(x0) + 4.0 * f(0.5 * (x0 + x1)) + f(x1));
  }
  return sum;
}

void requireFinite(const Eigen::Vector3d& v, const char* what) {
  if (!v.allFinite())
    throw InvalidInput(std::string(what) + " must be finite, got (" + formatNumber(v.x()) + ", " +
                       formatNumber(v.y()) + ", " + formatNumber(v.z()) + ")");
}

double degToRad(double deg) { return deg * std::numbers::pi / 180.0; }
double radToDeg(double rad) { return rad * 180.0 / std::numbers::pi; }

// CIE 1976 companding: cube root above (6/29)³, a linear segment below so dark colours have a
// finite slope.
double labF(double t) {
  constexpr double delta = 6.0 / 29.0;
  if (t > delta * delta * delta) return std::cbrt(t);
  return t / (3.0 * delta * delta) + 4.0 / 29.0;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
const CieObserver& cie1931Observer() {
  static const CieObserver observer{
      fromTable(kCieMinNm, kCieMaxNm, detail::kCie1931X.data(), detail::kCie1931X.size()),
      fromTable(kCieMinNm, kCieMaxNm, detail::kCie1931Y.data(), detail::kCie1931Y.size()),
      fromTable(kCieMinNm, kCieMaxNm, detail::kCie1931Z.data(), detail::kCie1931Z.size()),
  };
  return observer;
}

const SampledSpectrum& cieD65() {
  static const SampledSpectrum d65 = fromTable(detail::kCieD65FirstNm, detail::kCieD65LastNm,
                                               detail::kCieD65.data(), detail::kCieD65.size());
  return d65;
}

// ---------------------------------------------------------------------------------------------
double planckSpectralRadiance(double wavelengthNm, double temperatureK) {
  if (!std::isfinite(wavelengthNm) || !(wavelengthNm > 0.0))
    throw InvalidInput("planck: wavelengthNm must be finite and > 0 nm, got " + formatNumber(wavelengthNm));
  requireTemperature(temperatureK);
  constexpr double h = kPlanckConstantJs, c = kSpeedOfLightMPerS, k = kBoltzmannConstantJPerK;
  const double lambdaM = wavelengthNm * 1e-9;
  // B_λ = 2hc²/λ⁵ · 1/(exp(hc/λkT) − 1); expm1 keeps the Rayleigh–Jeans tail accurate, and an
  // overflowing exponent (far Wien tail) correctly gives 0.
  const double x = h * c / (lambdaM * k * temperatureK);
  const double lambda5 = std::pow(lambdaM, 5.0);
  const double perMetre = 2.0 * h * c * c / (lambda5 * std::expm1(x));
  return perMetre * 1e-9;  // W·sr⁻¹·m⁻²·m⁻¹ → per nm
}

SampledSpectrum planckSpectrum(double temperatureK, const WavelengthGrid& grid) {
  requireTemperature(temperatureK);
  if (!(grid.firstNm() > 0.0))
    throw InvalidInput("planck: the grid must start above 0 nm, got first " +
                       formatNumber(grid.firstNm()) + " nm");
  std::vector<double> values(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i)
    values[i] = planckSpectralRadiance(grid.at(i), temperatureK);
  return SampledSpectrum::onGrid(grid, std::move(values));
}

// ---------------------------------------------------------------------------------------------
Eigen::Vector3d spectrumToXyz(const SampledSpectrum& emission) {
  const CieObserver& cmf = cie1931Observer();
  return {integrateProduct(emission, cmf.x, kCieMinNm, kCieMaxNm),
          integrateProduct(emission, cmf.y, kCieMinNm, kCieMaxNm),
          integrateProduct(emission, cmf.z, kCieMinNm, kCieMaxNm)};
}

Eigen::Vector3d reflectanceToXyz(const SampledSpectrum& reflectance,
                                 const SampledSpectrum& illuminant) {
  const CieObserver& cmf = cie1931Observer();
  const double norm = integrateProduct(illuminant, cmf.y, kCieMinNm, kCieMaxNm);
  if (!(norm > 0.0))
    throw InvalidInput("reflectanceToXyz: illuminant has no luminance in " + formatNumber(kCieMinNm) +
                       "–" + formatNumber(kCieMaxNm) + " nm (∫ I ȳ dλ = " + formatNumber(norm) +
                       "), expected > 0");
  return Eigen::Vector3d(integrateTripleProduct(reflectance, illuminant, cmf.x),
                         integrateTripleProduct(reflectance, illuminant, cmf.y),
                         integrateTripleProduct(reflectance, illuminant, cmf.z)) /
         norm;
}

std::optional<Eigen::Vector2d> xyChromaticity(const Eigen::Vector3d& xyz) {
  const double sum = xyz.sum();
  if (!std::isfinite(sum) || sum == 0.0) return std::nullopt;
  return Eigen::Vector2d(xyz.x() / sum, xyz.y() / sum);
}

Eigen::Vector3d xyToXyz(double x, double y, double luminanceY) {
  if (!std::isfinite(x) || !std::isfinite(y) || !(y > 0.0) || !std::isfinite(luminanceY))
    throw InvalidInput("xyToXyz: chromaticity (" + formatNumber(x) + ", " + formatNumber(y) +
                       ") and luminance must be finite with y > 0");
  return {x / y * luminanceY, luminanceY, (1.0 - x - y) / y * luminanceY};
}

// ---------------------------------------------------------------------------------------------
const Eigen::Matrix3d& linearSrgbToXyzMatrix() {
  static const Eigen::Matrix3d m = [] {
    // Columns: each primary's XYZ at unit Y, then scaled so that R = G = B = 1 is the white.
    Eigen::Matrix3d primaries;
    primaries.col(0) = xyToXyz(kSrgbRedX, kSrgbRedY);
    primaries.col(1) = xyToXyz(kSrgbGreenX, kSrgbGreenY);
    primaries.col(2) = xyToXyz(kSrgbBlueX, kSrgbBlueY);
    const Eigen::Vector3d scale = primaries.partialPivLu().solve(srgbWhiteXyz());
    return Eigen::Matrix3d(primaries * scale.asDiagonal());
  }();
  return m;
}

const Eigen::Matrix3d& xyzToLinearSrgbMatrix() {
  static const Eigen::Matrix3d m = linearSrgbToXyzMatrix().inverse();
  return m;
}

Eigen::Vector3d srgbWhiteXyz() { return xyToXyz(kSrgbWhiteX, kSrgbWhiteY); }

Eigen::Vector3d xyzToLinearSrgb(const Eigen::Vector3d& xyz) {
  return xyzToLinearSrgbMatrix() * xyz;
}

Eigen::Vector3d linearSrgbToXyz(const Eigen::Vector3d& linearRgb) {
  return linearSrgbToXyzMatrix() * linearRgb;
}

double encodeSrgb(double linear) {
  if (linear <= 0.0031308) return 12.92 * linear;
  return 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

double decodeSrgb(double encoded) {
  if (encoded <= 0.04045) return encoded / 12.92;
  return std::pow((encoded + 0.055) / 1.055, 2.4);
}

std::uint8_t encodeSrgb8(double linear) {
  if (std::isnan(linear)) throw InvalidInput("encodeSrgb8: linear value is NaN, expected a number");
  const double v = std::clamp(encodeSrgb(std::clamp(linear, 0.0, 1.0)), 0.0, 1.0);
  return static_cast<std::uint8_t>(std::lround(v * 255.0));
}

// ---------------------------------------------------------------------------------------------
Eigen::Vector3d xyzToLab(const Eigen::Vector3d& xyz, const Eigen::Vector3d& whiteXyz) {
  requireFinite(xyz, "xyzToLab: xyz");
  if (!whiteXyz.allFinite() || !(whiteXyz.minCoeff() > 0.0))
    throw InvalidInput("xyzToLab: whiteXyz must be finite and > 0 in every component, got (" +
                       formatNumber(whiteXyz.x()) + ", " + formatNumber(whiteXyz.y()) + ", " + formatNumber(whiteXyz.z()) +
                       ")");
  const double fx = labF(xyz.x() / whiteXyz.x());
  const double fy = labF(xyz.y() / whiteXyz.y());
  const double fz = labF(xyz.z() / whiteXyz.z());
  return {116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)};
}

double ciede2000(const Eigen::Vector3d& lab1, const Eigen::Vector3d& lab2, double kL, double kC,
                 double kH) {
  requireFinite(lab1, "ciede2000: lab1");
  requireFinite(lab2, "ciede2000: lab2");
  for (const auto& [name, k] : {std::pair{"kL", kL}, std::pair{"kC", kC}, std::pair{"kH", kH}})
    if (!std::isfinite(k) || !(k > 0.0))
      throw InvalidInput(std::string("ciede2000: ") + name + " must be finite and > 0, got " +
                         formatNumber(k));

  const double L1 = lab1.x(), a1 = lab1.y(), b1 = lab1.z();
  const double L2 = lab2.x(), a2 = lab2.y(), b2 = lab2.z();
  const double pow25to7 = 6103515625.0;  // 25⁷

  // Rescale a* so that near-neutral colours get their hue spread (G), then chroma and hue.
  const double cBar = 0.5 * (std::hypot(a1, b1) + std::hypot(a2, b2));
  const double cBar7 = std::pow(cBar, 7.0);
  const double g = 0.5 * (1.0 - std::sqrt(cBar7 / (cBar7 + pow25to7)));
  const double a1p = (1.0 + g) * a1, a2p = (1.0 + g) * a2;
  const double c1p = std::hypot(a1p, b1), c2p = std::hypot(a2p, b2);
  // Hue of a neutral colour is undefined; the convention is 0 (eq. 4 of Sharma et al.).
  const auto hue = [](double b, double ap) {
    if (b == 0.0 && ap == 0.0) return 0.0;
    const double h = radToDeg(std::atan2(b, ap));
    return h < 0.0 ? h + 360.0 : h;
  };
  const double h1p = hue(b1, a1p), h2p = hue(b2, a2p);

  const double dLp = L2 - L1;
  const double dCp = c2p - c1p;
  const double chromaProduct = c1p * c2p;
  double dhp = 0.0;  // zero when either colour is neutral
  if (chromaProduct != 0.0) {
    dhp = h2p - h1p;
    if (dhp > 180.0)
      dhp -= 360.0;
    else if (dhp < -180.0)
      dhp += 360.0;
  }
  const double dHp = 2.0 * std::sqrt(chromaProduct) * std::sin(degToRad(dhp / 2.0));

  const double lBarP = 0.5 * (L1 + L2);
  const double cBarP = 0.5 * (c1p + c2p);
  // Mean hue on the circle; with a neutral colour it is the sum (i.e. the other colour's hue).
  double hBarP = h1p + h2p;
  if (chromaProduct != 0.0) {
    if (std::abs(h1p - h2p) <= 180.0)
      hBarP *= 0.5;
    else if (hBarP < 360.0)
      hBarP = 0.5 * (hBarP + 360.0);
    else
      hBarP = 0.5 * (hBarP - 360.0);
  }

  const double t = 1.0 - 0.17 * std::cos(degToRad(hBarP - 30.0)) +
                   0.24 * std::cos(degToRad(2.0 * hBarP)) +
                   0.32 * std::cos(degToRad(3.0 * hBarP + 6.0)) -
                   0.20 * std::cos(degToRad(4.0 * hBarP - 63.0));
  const double dTheta = 30.0 * std::exp(-std::pow((hBarP - 275.0) / 25.0, 2.0));
  const double cBarP7 = std::pow(cBarP, 7.0);
  const double rC = 2.0 * std::sqrt(cBarP7 / (cBarP7 + pow25to7));
  const double lm50sq = (lBarP - 50.0) * (lBarP - 50.0);
  const double sL = 1.0 + 0.015 * lm50sq / std::sqrt(20.0 + lm50sq);
  const double sC = 1.0 + 0.045 * cBarP;
  const double sH = 1.0 + 0.015 * cBarP * t;
  const double rT = -std::sin(degToRad(2.0 * dTheta)) * rC;

  const double l = dLp / (kL * sL), c = dCp / (kC * sC), h = dHp / (kH * sH);
  return std::sqrt(l * l + c * c + h * h + rT * c * h);
}

Eigen::MatrixXd renderWeightsD65(const PairSet& pairs) {
  const CieObserver& cmf = cie1931Observer();
  const SampledSpectrum& d65 = cieD65();
  double whiteY = 0;
  for (double lo : pairs.emissionGrid().wavelengthsNm()) whiteY += d65(lo) * cmf.y(lo) * 20.0;
  Eigen::MatrixXd w(static_cast<Eigen::Index>(pairs.size()), 3);
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const double lo = pairs[p].emissionNm;
    // L(λo) = Σ f(λo, λi) E(λi) cosθi; a white diffuser (f = 1/π on the diagonal) gives Y = 1.
    const double e = d65(pairs[p].excitationNm) * std::numbers::pi * 20.0 / whiteY;
    const Eigen::Vector3d rgb = xyzToLinearSrgb(Eigen::Vector3d{e * cmf.x(lo), e * cmf.y(lo), e * cmf.z(lo)});
    w.row(static_cast<Eigen::Index>(p)) = rgb.transpose();
  }
  return w;
}

}  // namespace brrdf
