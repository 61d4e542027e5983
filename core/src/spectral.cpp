// spectral.cpp — wavelength grids, the 170-pair set and piecewise-linear spectra.
#include "brrdf/core/spectral.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {

constexpr double kGridToleranceNm = 1e-6;

std::string nm(double v) { return formatNumber(v) + " nm"; }

}  // namespace

// ---------------------------------------------------------------------------------------------
WavelengthGrid::WavelengthGrid(double firstNm, double lastNm, double stepNm)
    : firstNm_(firstNm), stepNm_(stepNm), count_(0) {
  if (!std::isfinite(firstNm) || !std::isfinite(lastNm) || !std::isfinite(stepNm))
    throw InvalidInput("wavelength grid: first, last and step must be finite");
  if (!(stepNm > 0.0))
    throw InvalidInput("wavelength grid: step must be > 0, got " + nm(stepNm));
  if (lastNm < firstNm)
    throw InvalidInput("wavelength grid: last (" + nm(lastNm) + ") is below first (" +
                       nm(firstNm) + "); grids must be ascending");
  const double steps = (lastNm - firstNm) / stepNm;
  const double whole = std::round(steps);
  if (std::abs(steps - whole) * stepNm > kGridToleranceNm)
    throw InvalidInput("wavelength grid: " + nm(firstNm) + " … " + nm(lastNm) +
                       " is not a whole number of " + nm(stepNm) + " steps");
  count_ = static_cast<std::size_t>(whole) + 1;
}

double WavelengthGrid::at(std::size_t i) const {
  if (i >= count_)
    throw InvalidInput("wavelength grid: index " + std::to_string(i) + " out of range (size " +
                       std::to_string(count_) + ")");
  return firstNm_ + stepNm_ * static_cast<double>(i);
}

std::optional<std::size_t> WavelengthGrid::indexOf(double wavelengthNm) const {
  const double pos = (wavelengthNm - firstNm_) / stepNm_;
  const double whole = std::round(pos);
  // NaN and ±inf compare false with everything: without this they passed both range tests and
  // became an index (a NaN pair once read past the end of the pair table).
  if (!std::isfinite(whole)) return std::nullopt;
  if (whole < 0.0 || whole > static_cast<double>(count_ - 1)) return std::nullopt;
  if (std::abs(pos - whole) * stepNm_ > kGridToleranceNm) return std::nullopt;
  return static_cast<std::size_t>(whole);
}

std::vector<double> WavelengthGrid::wavelengthsNm() const {
  std::vector<double> out(count_);
  for (std::size_t i = 0; i < count_; ++i) out[i] = firstNm_ + stepNm_ * static_cast<double>(i);
  return out;
}

// ---------------------------------------------------------------------------------------------
bool WavelengthPair::isDiagonal() const {
  return std::abs(emissionNm - excitationNm) <= kGridToleranceNm;
}

PairSet::PairSet() : PairSet(WavelengthGrid(380, 720, 20), WavelengthGrid(400, 720, 20)) {}

PairSet::PairSet(WavelengthGrid excitation, WavelengthGrid emission)
    : excitation_(excitation), emission_(emission) {
  matrixToIndex_.assign(excitation_.size() * emission_.size(), -1);
  for (std::size_t i = 0; i < excitation_.size(); ++i) {
    const double li = excitation_.at(i);
    for (std::size_t o = 0; o < emission_.size(); ++o) {
      const double lo = emission_.at(o);
      if (lo + kGridToleranceNm < li) continue;  // no energy gain: λo ≥ λi only
      matrixToIndex_[i * emission_.size() + o] = static_cast<std::ptrdiff_t>(pairs_.size());
      pairs_.push_back({li, lo});
    }
  }
  if (pairs_.empty())
    throw InvalidInput("pair set: no pair has emission ≥ excitation (excitation " +
                       nm(excitation_.firstNm()) + "…" + nm(excitation_.lastNm()) +
                       ", emission " + nm(emission_.firstNm()) + "…" + nm(emission_.lastNm()) +
                       ")");
}

const WavelengthPair& PairSet::at(std::size_t index) const {
  if (index >= pairs_.size())
    throw InvalidInput("pair set: index " + std::to_string(index) + " out of range (" +
                       std::to_string(pairs_.size()) + " pairs)");
  return pairs_[index];
}

std::optional<std::size_t> PairSet::indexOf(double excitationNm, double emissionNm) const {
  const auto i = excitation_.indexOf(excitationNm);
  const auto o = emission_.indexOf(emissionNm);
  if (!i || !o) return std::nullopt;
  const std::ptrdiff_t index = matrixToIndex_[*i * emission_.size() + *o];
  if (index < 0) return std::nullopt;
  return static_cast<std::size_t>(index);
}

std::vector<std::size_t> PairSet::diagonalIndices() const {
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < pairs_.size(); ++k)
    if (pairs_[k].isDiagonal()) out.push_back(k);
  return out;
}

std::vector<std::size_t> PairSet::offDiagonalIndices() const {
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < pairs_.size(); ++k)
    if (!pairs_[k].isDiagonal()) out.push_back(k);
  return out;
}

// ---------------------------------------------------------------------------------------------
SampledSpectrum::SampledSpectrum(std::vector<double> wavelengthsNm, std::vector<double> values)
    : wavelengthsNm_(std::move(wavelengthsNm)), values_(std::move(values)) {
  if (wavelengthsNm_.size() != values_.size())
    throw InvalidInput("spectrum: " + std::to_string(wavelengthsNm_.size()) +
                       " wavelengths but " + std::to_string(values_.size()) + " values");
  if (wavelengthsNm_.size() < 2)
    throw InvalidInput("spectrum: needs at least 2 samples, got " +
                       std::to_string(wavelengthsNm_.size()));
  for (std::size_t i = 0; i < values_.size(); ++i) {
    if (!std::isfinite(wavelengthsNm_[i]) || !std::isfinite(values_[i]))
      throw InvalidInput("spectrum: sample " + std::to_string(i) + " is not finite");
    if (i > 0 && !(wavelengthsNm_[i] > wavelengthsNm_[i - 1]))
      throw InvalidInput("spectrum: wavelengths must be strictly increasing, but sample " +
                         std::to_string(i) + " (" + nm(wavelengthsNm_[i]) +
                         ") follows " + nm(wavelengthsNm_[i - 1]));
  }
}

SampledSpectrum SampledSpectrum::onGrid(const WavelengthGrid& grid, std::vector<double> values) {
  return SampledSpectrum(grid.wavelengthsNm(), std::move(values));
}

double SampledSpectrum::operator()(double wavelengthNm) const {
  if (wavelengthsNm_.empty() || wavelengthNm < wavelengthsNm_.front() ||
      wavelengthNm > wavelengthsNm_.back())
    return 0.0;
  const auto upper = std::upper_bound(wavelengthsNm_.begin(), wavelengthsNm_.end(), wavelengthNm);
  if (upper == wavelengthsNm_.end()) return values_.back();
  const std::size_t hi = static_cast<std::size_t>(upper - wavelengthsNm_.begin());
  const std::size_t lo = hi - 1;
  const double t = (wavelengthNm - wavelengthsNm_[lo]) / (wavelengthsNm_[hi] - wavelengthsNm_[lo]);
  return values_[lo] + t * (values_[hi] - values_[lo]);
}

double SampledSpectrum::integral(double loNm, double hiNm) const {
  if (wavelengthsNm_.empty()) return 0.0;
  const double a = std::max(loNm, wavelengthsNm_.front());
  const double b = std::min(hiNm, wavelengthsNm_.back());
  if (!(b > a)) return 0.0;
  // Trapezoids between consecutive knots inside [a, b], plus the two clipped end pieces:
  // exact, because the interpolant is linear between knots.
  double sum = 0.0;
  double x0 = a;
  double y0 = (*this)(a);
  for (std::size_t i = 0; i < wavelengthsNm_.size(); ++i) {
    const double x = wavelengthsNm_[i];
    if (x <= a) continue;
    if (x >= b) break;
    sum += 0.5 * (y0 + values_[i]) * (x - x0);
    x0 = x;
    y0 = values_[i];
  }
  sum += 0.5 * (y0 + (*this)(b)) * (b - x0);
  return sum;
}

double SampledSpectrum::integral() const {
  return empty() ? 0.0 : integral(wavelengthsNm_.front(), wavelengthsNm_.back());
}

SampledSpectrum SampledSpectrum::scaledBy(double factor) const {
  SampledSpectrum out = *this;
  for (double& v : out.values_) v *= factor;
  return out;
}

double integrateProduct(const SampledSpectrum& a, const SampledSpectrum& b, double loNm,
                        double hiNm) {
  if (a.empty() || b.empty()) return 0.0;
  const double lo = std::max({loNm, a.minNm(), b.minNm()});
  const double hi = std::min({hiNm, a.maxNm(), b.maxNm()});
  if (!(hi > lo)) return 0.0;
  std::vector<double> knots{lo, hi};
  for (double x : a.wavelengthsNm())
    if (x > lo && x < hi) knots.push_back(x);
  for (double x : b.wavelengthsNm())
    if (x > lo && x < hi) knots.push_back(x);
  std::sort(knots.begin(), knots.end());
  knots.erase(std::unique(knots.begin(), knots.end()), knots.end());
  double sum = 0.0;
  for (std::size_t i = 1; i < knots.size(); ++i) {
    const double x0 = knots[i - 1], x1 = knots[i], xm = 0.5 * (x0 + x1);
    // Both factors are linear on [x0, x1], so the product is quadratic: Simpson is exact.
    sum += (x1 - x0) / 6.0 * (a(x0) * b(x0) + 4.0 * a(xm) * b(xm) + a(x1) * b(x1));
  }
  return sum;
}

}  // namespace brrdf
