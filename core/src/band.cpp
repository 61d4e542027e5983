// band.cpp — the Gaussian-plus-floor Lyot filter band.
#include "brrdf/core/band.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {
constexpr double kFourLn2 = 2.772588722239781;  // 4 ln 2: Gaussian FWHM ↔ exponent
constexpr double kIntegrationStepNm = 0.25;     // ≪ the narrowest band (10 nm FWHM)
}  // namespace

void FilterBand::validate() const {
  if (!(fwhmNm > 0.0) || !std::isfinite(fwhmNm))
    throw InvalidInput("filter band: FWHM must be finite and > 0 nm, got " + std::to_string(fwhmNm));
  if (!(peakTransmission > 0.0 && peakTransmission <= 1.0))
    throw InvalidInput("filter band: peak transmission must lie in (0, 1], got " +
                       std::to_string(peakTransmission));
  if (!(leakage >= 0.0 && leakage < 1.0))
    throw InvalidInput("filter band: leakage must lie in [0, 1), got " + std::to_string(leakage));
  if (!(sideLobeLevel >= 0.0 && sideLobeLevel <= 0.2))
    throw InvalidInput("filter band: side lobe level must lie in [0, 0.2], got " + std::to_string(sideLobeLevel));
  if (!(sideLobeOffsetFwhm >= 1.0 && sideLobeOffsetFwhm <= 20.0))
    throw InvalidInput("filter band: side lobe offset must lie in [1, 20] FWHM, got " + std::to_string(sideLobeOffsetFwhm));
  if (!(blockingHiNm > blockingLoNm))
    throw InvalidInput("filter band: blocking range " + std::to_string(blockingLoNm) + "–" +
                       std::to_string(blockingHiNm) + " nm is empty");
  if (!(centreNm >= blockingLoNm && centreNm <= blockingHiNm))
    throw InvalidInput("filter band: centre " + std::to_string(centreNm) +
                       " nm lies outside its blocking range");
}

double FilterBand::transmission(double wavelengthNm) const {
  if (wavelengthNm < blockingLoNm || wavelengthNm > blockingHiNm) return 0.0;
  const double x = (wavelengthNm - centreNm) / fwhmNm;
  double lobes = std::exp(-kFourLn2 * x * x);
  if (sideLobeLevel > 0.0) {
    const double below = x + sideLobeOffsetFwhm, above = x - sideLobeOffsetFwhm;
    lobes += sideLobeLevel * (std::exp(-kFourLn2 * below * below) + std::exp(-kFourLn2 * above * above));
  }
  return peakTransmission * ((1.0 - leakage) * lobes + leakage);
}

double FilterBand::integrate(const SampledSpectrum& s) const {
  if (s.empty()) return 0.0;
  const double lo = std::max(blockingLoNm, s.minNm());
  const double hi = std::min(blockingHiNm, s.maxNm());
  return brrdf::integrate([&](double l) { return transmission(l) * s(l); }, lo, hi,
                          kIntegrationStepNm);
}

double FilterBand::equivalentWidthNm() const {
  return brrdf::integrate([&](double l) { return transmission(l); }, blockingLoNm, blockingHiNm,
                          kIntegrationStepNm) /
         peakTransmission;
}

double FilterBand::outOfBandFraction() const {
  const auto t = [&](double l) { return transmission(l); };
  const double total = brrdf::integrate(t, blockingLoNm, blockingHiNm, kIntegrationStepNm);
  const double lo = std::max(blockingLoNm, centreNm - fwhmNm);
  const double hi = std::min(blockingHiNm, centreNm + fwhmNm);
  return 1.0 - brrdf::integrate(t, lo, hi, kIntegrationStepNm) / total;
}

SampledSpectrum FilterBand::sampled(double stepNm) const {
  std::vector<double> wl, v;
  for (double l = blockingLoNm; l <= blockingHiNm + 1e-9; l += stepNm) {
    wl.push_back(l);
    v.push_back(transmission(l));
  }
  return SampledSpectrum(std::move(wl), std::move(v));
}

double bandOverlap(const FilterBand& a, const FilterBand& b) {
  const double lo = std::max(a.blockingLoNm, b.blockingLoNm);
  const double hi = std::min(a.blockingHiNm, b.blockingHiNm);
  const double ab = integrate([&](double l) { return a.transmission(l) * b.transmission(l); }, lo,
                              hi, kIntegrationStepNm);
  const double aa = integrate([&](double l) { return a.transmission(l) * a.transmission(l); },
                              a.blockingLoNm, a.blockingHiNm, kIntegrationStepNm);
  return ab / aa;
}

FilterBand TunableFilterModel::bandAt(double centreNm) const {
  if (!(centreNm >= minNm - 1e-9 && centreNm <= maxNm + 1e-9))
    throw InvalidInput("tunable filter: " + std::to_string(centreNm) + " nm is outside its range " + std::to_string(minNm) + "–" +
                       std::to_string(maxNm) + " nm");
  const double t = maxNm > minNm ? (centreNm - minNm) / (maxNm - minNm) : 0.0;
  FilterBand band;
  band.centreNm = centreNm;
  band.fwhmNm = fwhmAtMinNm + t * (fwhmAtMaxNm - fwhmAtMinNm);
  band.peakTransmission = peakTransmission;
  band.leakage = leakage;
  band.sideLobeLevel = sideLobeLevel;
  band.sideLobeOffsetFwhm = sideLobeOffsetFwhm;
  return band;
}

int slotForExcitation(const TunableFilterModel& filter, std::span<const LedModel> leds, int openSlot, double excitationNm) {
  if (excitationNm >= filter.minNm - 1e-9 && excitationNm <= filter.maxNm + 1e-9) return openSlot;
  for (const LedModel& led : leds)
    if (std::abs(led.peakNm - excitationNm) <= 0.5) return led.slot;
  return -1;
}

const LedModel* ledInSlot(std::span<const LedModel> leds, int slot) {
  for (const LedModel& led : leds)
    if (led.slot == slot) return &led;
  return nullptr;
}

int SpectralModel::slotForExcitation(double excitationNm) const {
  return brrdf::slotForExcitation(illuminationFilter, leds, openSlot, excitationNm);
}

const LedModel* SpectralModel::ledInSlot(int slot) const { return brrdf::ledInSlot(leds, slot); }

SampledSpectrum SpectralModel::illuminationSpectrum(int wheelSlot, double illuminationNm, const WavelengthGrid& grid) const {
  std::vector<double> values(grid.size(), 0.0);
  if (const LedModel* led = ledInSlot(wheelSlot)) {
    const double k = kFourLn2 / (led->fwhmNm * led->fwhmNm);
    for (std::size_t i = 0; i < grid.size(); ++i) {
      const double d = grid.at(i) - led->peakNm;
      values[i] = led->relativePower * std::exp(-k * d * d);
    }
  } else if (wheelSlot == openSlot) {
    const FilterBand band = illuminationFilter.bandAt(illuminationNm);
    for (std::size_t i = 0; i < grid.size(); ++i)
      values[i] = (source.empty() ? 1.0 : source(grid.at(i))) * band.transmission(grid.at(i));
  }  // an empty slot: dark
  return SampledSpectrum::onGrid(grid, std::move(values));
}

SampledSpectrum SpectralModel::detectionSpectrum(double detectionNm, const WavelengthGrid& grid) const {
  const FilterBand band = detectionFilter.bandAt(detectionNm);
  std::vector<double> values(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i)
    values[i] = band.transmission(grid.at(i)) * (cameraQe.empty() ? 1.0 : cameraQe(grid.at(i)));
  return SampledSpectrum::onGrid(grid, std::move(values));
}

BandSet SpectralModel::bandSet(const PairSet& pairs, const WavelengthGrid& grid) const {
  BandSet bands;
  for (const double li : pairs.excitationGrid().wavelengthsNm()) {
    const int slot = slotForExcitation(li);
    if (slot < 0)
      throw InvalidInput("spectral model: no excitation at " + std::to_string(li) +
                         " nm: outside the illumination filter's range and no LED peaks there");
    bands.illumination.push_back(illuminationSpectrum(slot, slot == openSlot ? li : 0.0, grid));
  }
  for (const double lo : pairs.emissionGrid().wavelengthsNm()) bands.detection.push_back(detectionSpectrum(lo, grid));
  return bands;
}

SpectralModel SpectralModel::withBandShape(const BandShape& shape) const {
  SpectralModel m = *this;
  for (TunableFilterModel* f : {&m.illuminationFilter, &m.detectionFilter}) {
    f->leakage = shape.leakage;
    f->sideLobeLevel = shape.sideLobeLevel;
    f->sideLobeOffsetFwhm = shape.sideLobeOffsetFwhm;
  }
  return m;
}

SpectralModel SpectralModel::withLeakage(double leakage) const {
  SpectralModel m = *this;
  m.illuminationFilter.leakage = leakage;
  m.detectionFilter.leakage = leakage;
  return m;
}

}  // namespace brrdf
