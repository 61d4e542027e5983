// render.cpp — illuminants, pair weights, the XYZ table and the sphere renderer (render.hpp).
#include "brrdf/core/render.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kSpectrumMinNm = 300.0, kSpectrumMaxNm = 830.0;


/// A spectrum sampled at 1 nm over [loNm, hiNm] from a function, scaled so that its value at
/// `referenceNm` is `reference`.
template <class F>
SampledSpectrum sampled(F&& f, double referenceNm, double reference = 1.0, double loNm = kSpectrumMinNm,
                        double hiNm = kSpectrumMaxNm) {
  const WavelengthGrid grid(loNm, hiNm, 1.0);
  std::vector<double> v(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) v[i] = f(grid.at(i));
  const double at = f(referenceNm);
  if (at > 0)
    for (double& x : v) x *= reference / at;
  return SampledSpectrum::onGrid(grid, std::move(v));
}

double gaussian(double nm, double peakNm, double fwhmNm) {
  const double sigma = fwhmNm / (2.0 * std::sqrt(2.0 * std::log(2.0)));
  const double z = (nm - peakNm) / sigma;
  return std::exp(-0.5 * z * z);
}

}  // namespace

// ---- illuminants ----------------------------------------------------------------------------

SampledSpectrum blackbodyIlluminant(double kelvin) {
  if (!(kelvin >= 100.0 && kelvin <= 1e6))
    throw InvalidInput("black body at " + formatNumber(kelvin) + " K: the temperature must lie in 100 K…10⁶ K");
  return sampled([kelvin](double nm) { return planckSpectralRadiance(nm, kelvin); }, 560.0, 100.0);
}

SampledSpectrum cieIlluminantA() { return blackbodyIlluminant(2856.0); }

SampledSpectrum cieIlluminantF11() {
  // CIE 15:2004 Table T.6, F11, 380…780 nm at 5 nm.
  static const std::array<double, 81> kF11 = {
      0.91,  0.63,  0.46,  0.37,  1.29,  12.68, 1.59,  1.79,  2.46,  3.33,  4.49,  33.94, 12.13, 6.95,
      7.19,  7.12,  6.72,  6.13,  5.46,  4.79,  5.66,  14.29, 14.96, 8.97,  4.72,  2.33,  1.47,  1.10,
      0.89,  0.83,  1.18,  4.90,  39.59, 72.84, 32.61, 7.52,  2.83,  1.96,  1.67,  4.43,  11.28, 14.76,
      12.73, 9.74,  7.33,  9.72,  55.27, 42.58, 13.18, 13.16, 12.26, 5.11,  2.07,  2.34,  3.58,  3.01,
      2.48,  2.14,  1.54,  1.33,  1.46,  1.94,  2.00,  1.20,  1.35,  4.10,  5.58,  2.51,  0.57,  0.27,
      0.23,  0.21,  0.24,  0.24,  0.20,  0.24,  0.32,  0.26,  0.16,  0.12,  0.09};
  return SampledSpectrum::onGrid(WavelengthGrid(380.0, 780.0, 5.0), std::vector<double>(kF11.begin(), kF11.end()));
}

SampledSpectrum ledIlluminant(double peakNm, double fwhmNm) {
  if (!(peakNm >= 250.0 && peakNm <= 1000.0) || !(fwhmNm >= 1.0 && fwhmNm <= 200.0))
    throw InvalidInput("LED of peak " + formatNumber(peakNm) + " nm, FWHM " + formatNumber(fwhmNm) +
                       " nm: the peak must lie in 250…1000 nm and the FWHM in 1…200 nm");
  // Sampled out to 4 FWHM on either side (e⁻⁴⁴ of the peak there), wherever that lies.
  const double lo = std::floor(peakNm - 4.0 * fwhmNm), hi = std::ceil(peakNm + 4.0 * fwhmNm);
  return sampled([=](double nm) { return gaussian(nm, peakNm, fwhmNm); }, peakNm, 1.0, lo, hi);
}

SampledSpectrum whiteLedIlluminant() {
  return sampled([](double nm) { return gaussian(nm, 450.0, 20.0) + 3.2 * gaussian(nm, 560.0, 120.0); }, 450.0);
}

SampledSpectrum uvaBlackLight() { return ledIlluminant(365.0, 12.0); }

SampledSpectrum mixIlluminants(std::span<const std::pair<double, SampledSpectrum>> parts) {
  if (parts.empty()) throw InvalidInput("a mixture of illuminants needs at least one part");
  double lo = 1e9, hi = -1e9;
  for (const auto& [w, s] : parts) {
    if (!(w >= 0.0) || !std::isfinite(w)) throw InvalidInput("a mixture weight of " + formatNumber(w) + ": weights must be finite and ≥ 0");
    if (s.empty()) throw InvalidInput("a mixture part is an empty spectrum");
    lo = std::min(lo, std::floor(s.minNm())), hi = std::max(hi, std::ceil(s.maxNm()));
  }
  const WavelengthGrid grid(lo, hi, 1.0);
  std::vector<double> v(grid.size(), 0.0);
  for (std::size_t i = 0; i < grid.size(); ++i)
    for (const auto& [w, s] : parts) v[i] += w * s(grid.at(i));
  return SampledSpectrum::onGrid(grid, std::move(v));
}

// ---- pair weights ---------------------------------------------------------------------------

PairWeights pairWeights(const PairSet& pairs, const SampledSpectrum& illuminant) {
  if (illuminant.empty()) throw InvalidInput("pairWeights: the illuminant is an empty spectrum");
  const double total = illuminant.integral(kSpectrumMinNm, kSpectrumMaxNm);
  if (!(total > 0)) throw InvalidInput("pairWeights: the illuminant has no power in 300…830 nm");
  const WavelengthGrid& ex = pairs.excitationGrid();
  const WavelengthGrid& em = pairs.emissionGrid();
  const CieObserver& cmf = cie1931Observer();

  std::vector<double> bandIrradiance(ex.size());
  double captured = 0.0;
  for (std::size_t i = 0; i < ex.size(); ++i) {
    bandIrradiance[i] = illuminant.integral(ex.at(i) - 0.5 * ex.stepNm(), ex.at(i) + 0.5 * ex.stepNm());
    captured += bandIrradiance[i];
  }
  std::vector<Eigen::Vector3d> bandCmf(em.size());
  for (std::size_t o = 0; o < em.size(); ++o) {
    const double a = em.at(o) - 0.5 * em.stepNm(), b = em.at(o) + 0.5 * em.stepNm();
    bandCmf[o] = Eigen::Vector3d(cmf.x.integral(a, b), cmf.y.integral(a, b), cmf.z.integral(a, b)) / em.stepNm();
  }

  PairWeights w;
  w.capturedFraction = captured / total;
  w.xyz.resize(3, static_cast<Eigen::Index>(pairs.size()));
  Eigen::Vector3d bandWhite = Eigen::Vector3d::Zero();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const std::size_t i = *ex.indexOf(pairs[p].excitationNm), o = *em.indexOf(pairs[p].emissionNm);
    w.xyz.col(static_cast<Eigen::Index>(p)) = bandIrradiance[i] * bandCmf[o];
    if (pairs[p].isDiagonal()) bandWhite += w.xyz.col(static_cast<Eigen::Index>(p)) / kPi;
  }
  const Eigen::Vector3d exactWhite(integrateProduct(illuminant, cmf.x, kCieMinNm, kCieMaxNm) / kPi,
                                   integrateProduct(illuminant, cmf.y, kCieMinNm, kCieMaxNm) / kPi,
                                   integrateProduct(illuminant, cmf.z, kCieMinNm, kCieMaxNm) / kPi);
  for (int c = 0; c < 3; ++c) {
    const double ratio = bandWhite[c] > 0 && exactWhite[c] > 0 ? exactWhite[c] / bandWhite[c] : 0.0;
    if (ratio >= 0.5 && ratio <= 2.0) w.balance[c] = ratio;
  }
  w.whiteScale = exactWhite.y() > 1e-9 * total ? 1.0 / exactWhite.y() : kPi / total;
  w.xyz = (w.balance.asDiagonal() * w.xyz) * w.whiteScale;
  w.whiteXyz = bandWhite.cwiseProduct(w.balance) * w.whiteScale;
  w.excitation = Eigen::Map<const Eigen::VectorXd>(bandIrradiance.data(), static_cast<Eigen::Index>(bandIrradiance.size()));
  w.emission.resize(3, static_cast<Eigen::Index>(em.size()));
  for (std::size_t o = 0; o < em.size(); ++o)
    w.emission.col(static_cast<Eigen::Index>(o)) = bandCmf[o].cwiseProduct(w.balance) * w.whiteScale;
  return w;
}

// ---- the XYZ table --------------------------------------------------------------------------

XyzTable::XyzTable(const PairWeights& weights, std::span<const std::vector<float>> means,
                   std::span<const std::uint8_t> hasData, int resolution)
    : XyzTable(weights.xyz, means, hasData, resolution) {}

XyzTable::XyzTable(const Eigen::Matrix3Xd& weights, std::span<const std::vector<float>> means,
                   std::span<const std::uint8_t> hasData, int resolution)
    : binning_(resolution) {
  const std::size_t bins = binning_.binCount();
  if (means.size() != static_cast<std::size_t>(weights.cols()))
    throw InvalidInput("XyzTable: " + std::to_string(means.size()) + " channels of values for weights of " +
                       std::to_string(weights.cols()));
  if (hasData.size() != bins)
    throw InvalidInput("XyzTable: " + std::to_string(hasData.size()) + " data flags for " + std::to_string(bins) + " bins");
  xyz_.assign(3 * bins, 0.0f);
  hasData_.assign(hasData.begin(), hasData.end());
  for (std::size_t p = 0; p < means.size(); ++p) {
    const std::vector<float>& m = means[p];
    if (m.empty()) continue;
    if (m.size() != bins)
      throw InvalidInput("XyzTable: pair " + std::to_string(p) + " has " + std::to_string(m.size()) + " bins, expected " +
                         std::to_string(bins));
    const auto c0 = static_cast<float>(weights(0, static_cast<Eigen::Index>(p)));
    const auto c1 = static_cast<float>(weights(1, static_cast<Eigen::Index>(p)));
    const auto c2 = static_cast<float>(weights(2, static_cast<Eigen::Index>(p)));
    for (std::size_t b = 0; b < bins; ++b) {
      const float f = std::isfinite(m[b]) ? m[b] : 0.0f;
      xyz_[3 * b] += c0 * f, xyz_[3 * b + 1] += c1 * f, xyz_[3 * b + 2] += c2 * f;
    }
  }
}

Eigen::Vector3f XyzTable::binValue(std::size_t bin) const {
  if (bin >= hasData_.size()) throw InvalidInput("XyzTable::binValue: bin " + std::to_string(bin) + " out of range");
  return {xyz_[3 * bin], xyz_[3 * bin + 1], xyz_[3 * bin + 2]};
}

XyzTable::Lookup XyzTable::at(const HalfDiff& angles) const {
  const int n = binning_.resolution();
  // Coordinates in bin units, bin centres at integers (the binning's maps without the floor).
  const double th = std::sqrt(std::max(0.0, angles.thetaHRad) * (2.0 / kPi)) * n - 0.5;
  const double td = std::max(0.0, angles.thetaDRad) * (2.0 / kPi) * n - 0.5;
  const double tp = foldPhiDMirror(angles.phiDRad) * (1.0 / kPi) * n - 0.5;
  struct Axis {
    int i0, i1;
    double f;
  };
  const auto split = [n](double t) -> Axis {
    if (!(t > 0.0)) return {0, 0, 0.0};
    if (t >= n - 1) return {n - 1, n - 1, 0.0};
    const int i = static_cast<int>(t);
    return {i, i + 1, t - i};
  };
  const Axis a[3] = {split(th), split(td), split(tp)};
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double weight = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    double w = 1.0;
    std::size_t index = 0;
    for (int k = 0; k < 3; ++k) {
      const bool hi = (corner >> k) & 1;
      w *= hi ? a[k].f : 1.0 - a[k].f;
      index = index * static_cast<std::size_t>(n) + static_cast<std::size_t>(hi ? a[k].i1 : a[k].i0);
    }
    if (w <= 0.0 || !hasData_[index]) continue;
    sum += w * Eigen::Vector3f(xyz_[3 * index], xyz_[3 * index + 1], xyz_[3 * index + 2]).cast<double>();
    weight += w;
  }
  Lookup out;
  out.coverage = static_cast<float>(std::min(1.0, weight));
  if (weight > 0.0) out.xyz = (sum / weight).cast<float>();
  return out;
}

// ---- scenes ---------------------------------------------------------------------------------

DirectionalLight rigLight(double betaDeg, std::size_t illuminant, double scale) {
  const double b = betaDeg * kPi / 180.0;
  return {Eigen::Vector3d(std::sin(b), 0.0, -std::cos(b)), illuminant, scale};
}

std::vector<Eigen::Vector3d> areaLightSamples(const AreaLight& light) {
  const double d0 = light.centre.norm();
  if (!(light.radius >= 0) || !std::isfinite(light.radius) || light.samples < 1 || !light.centre.allFinite() || !(d0 > 1e-9))
    throw InvalidInput("an area light needs a finite radius ≥ 0, at least one sample and a centre away from the origin");
  const Eigen::Vector3d n = -light.centre / d0;  // the disc faces the origin
  const Eigen::Vector3d helper = std::abs(n.y()) < 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d t1 = n.cross(helper).normalized(), t2 = n.cross(t1);
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < light.samples; ++k) {
    const double r = light.radius * std::sqrt((k + 0.5) / light.samples), phi = k * golden;
    out.push_back(light.centre + r * (std::cos(phi) * t1 + std::sin(phi) * t2));
  }
  return out;
}

std::vector<DirectionalLight> distantLights(const AreaLight& light) {
  const Eigen::Vector3d n = -light.centre.normalized();
  const double d0Sq = light.centre.squaredNorm();
  std::vector<DirectionalLight> out;
  for (const Eigen::Vector3d& q : areaLightSamples(light)) {
    const Eigen::Vector3d towards = q.normalized();
    const double cosL = std::max(0.0, -n.dot(towards));  // the disc's own cosine towards the origin
    out.push_back({towards, light.illuminant, light.scale * cosL * d0Sq / q.squaredNorm() / light.samples});
  }
  return out;
}

double exposureOf99thPercentile(std::vector<float> brightest) {
  if (brightest.empty()) return 1.0;
  const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(brightest.size() - 1));
  std::nth_element(brightest.begin(), brightest.begin() + static_cast<std::ptrdiff_t>(k), brightest.end());
  return brightest[k] > 0 ? 1.0 / static_cast<double>(brightest[k]) : 1.0;
}

std::vector<DirectionalLight> skyEnvironment(std::size_t samples, std::size_t sky, std::size_t ground, double skyScale,
                                             double groundAlbedo) {
  if (samples < 8) throw InvalidInput("an environment of " + std::to_string(samples) + " directions: at least 8");
  // A uniform sky of radiance R gives a horizontal diffuser facing up E = πR; each of the N
  // directions stands for 4π/N sr, so a sample's irradiance at normal incidence is R·4π/N.
  const double solidAngle = 4.0 * kPi / static_cast<double>(samples);
  const double skyRadiance = skyScale / kPi;
  std::vector<DirectionalLight> lights;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (std::size_t i = 0; i < samples; ++i) {
    const double y = 1.0 - (static_cast<double>(i) + 0.5) * 2.0 / static_cast<double>(samples);
    const double r = std::sqrt(std::max(0.0, 1.0 - y * y));
    const double phi = golden * static_cast<double>(i);
    const Eigen::Vector3d d(r * std::cos(phi), y, r * std::sin(phi));
    const bool above = y > 0.0;
    // The ground is lit by the whole sky (E = skyScale) and reflects it diffusely: R = ρ E / π.
    const double radiance = above ? skyRadiance : groundAlbedo * skyScale / kPi;
    lights.push_back({d, above ? sky : ground, radiance * solidAngle});
  }
  return lights;
}

std::size_t SphereImage::uncovered(float minCoverage) const {
  std::size_t count = 0;
  for (std::size_t i = 0; i < onSphere.size(); ++i)
    if (onSphere[i] && coverage[i] < minCoverage && xyz[i].allFinite()) ++count;
  return count;
}

SphereImage renderSphere(std::span<const XyzTable> tables, std::span<const DirectionalLight> lights, int sizePx,
                         const RowRunner& runRows) {
  if (sizePx < 8 || sizePx > 8192) throw InvalidInput("sphere of " + std::to_string(sizePx) + " px: must lie in 8…8192");
  for (const DirectionalLight& l : lights) {
    if (l.illuminant >= tables.size())
      throw InvalidInput("a light names illuminant " + std::to_string(l.illuminant) + " of " + std::to_string(tables.size()));
    if (!l.towardsLight.allFinite() || std::abs(l.towardsLight.norm() - 1.0) > 1e-6)
      throw InvalidInput("a light's direction must be a finite unit vector");
  }
  SphereImage img;
  img.sizePx = sizePx;
  const auto pixels = static_cast<std::size_t>(sizePx) * static_cast<std::size_t>(sizePx);
  img.xyz.assign(pixels, Eigen::Vector3f::Zero());
  img.coverage.assign(pixels, 0.0f);
  img.onSphere.assign(pixels, 0);
  const Eigen::Vector3d wo(0.0, 0.0, -1.0);
  constexpr double kRadius = 0.96;  // of the half image: a thin margin

  // Captured by value (only the image by reference): with [&] every thread read the captured
  // locals through the calling thread's stack frame, next to what it wrote there, and two threads
  // took as long as one (false sharing; 512² under 65 lights: 686 → 331 ms with this).
  const auto rows = [tables, lights, sizePx, wo, &img](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < sizePx; ++x) {
        const double u = ((x + 0.5) / sizePx * 2.0 - 1.0) / kRadius;
        const double v = ((y + 0.5) / sizePx * 2.0 - 1.0) / kRadius;
        const double r2 = u * u + v * v;
        if (r2 >= 1.0) continue;
        // Image y grows downwards, world +y is up.
        const Eigen::Vector3d normal(u, -v, -std::sqrt(1.0 - r2));
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(sizePx) + static_cast<std::size_t>(x);
        img.onSphere[i] = 1;
        if (normal.dot(wo) <= 1e-6) continue;
        Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
        double covered = 0.0, lit = 0.0;
        for (const DirectionalLight& l : lights) {
          const double cosI = normal.dot(l.towardsLight);
          if (cosI <= 1e-6) continue;
          const XyzTable::Lookup hit = tables[l.illuminant].at(toHalfDiffWorldUnchecked(normal, l.towardsLight, wo));
          const double w = cosI * l.scale;
          xyz += w * hit.xyz.cast<double>();
          covered += w * static_cast<double>(hit.coverage);
          lit += w;
        }
        img.xyz[i] = xyz.cast<float>();
        img.coverage[i] = lit > 0 ? static_cast<float>(covered / lit) : 1.0f;  // unlit: black is right
      }
  };
  if (runRows) runRows(sizePx, rows);
  else rows(0, sizePx);
  return img;
}

}  // namespace brrdf
