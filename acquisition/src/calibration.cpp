// calibration.cpp — the rig config's curves as core's model, and a calibration table's fit.
#include "brrdf/acquisition/calibration.hpp"

#include <cmath>
#include <numbers>
#include <optional>
#include <string>

#include "brrdf/core/error.hpp"

namespace brrdf::acquisition {
namespace {

SampledSpectrum spectrumOf(const hal::SpectrumTable& table) {
  if (table.empty()) return {};
  std::vector<double> nm, v;
  for (const auto& [x, y] : table) nm.push_back(x), v.push_back(y);
  return SampledSpectrum(std::move(nm), std::move(v));
}

TunableFilterModel filterOf(const hal::FilterBandSection& f) {
  return {f.minNm, f.maxNm, f.fwhmAtMinNm, f.fwhmAtMaxNm, f.peakTransmission, f.leakage, f.sideLobeLevel, f.sideLobeOffsetFwhm};
}

}  // namespace

const WavelengthGrid& calibrationGrid() {
  static const WavelengthGrid grid(300.0, 830.0, 1.0);
  return grid;
}

SpectralModel spectralModelOf(const hal::RigConfig& rig) {
  if (!rig.spectral.given)
    throw InvalidInput("rig config: no [spectral] section — the calibration needs the illumination and detection branch's "
                       "transmission curves (filters' FWHM, peak, leakage; source; camera QE), see docs/calibration.md");
  SpectralModel m;
  m.illuminationFilter = filterOf(rig.spectral.illuminationFilter);
  m.detectionFilter = filterOf(rig.spectral.detectionFilter);
  m.source = spectrumOf(rig.spectral.source);
  m.cameraQe = spectrumOf(rig.spectral.cameraQe);
  m.openSlot = rig.ledWheel.openSlot;
  for (const hal::LedSlot& led : rig.ledWheel.leds) m.leds.push_back({led.slot, led.nominalNm, led.fwhmNm, led.relativePower});
  return m;
}

SampledSpectrum targetReflectanceOf(const hal::CalibrationTargetSection& target) {
  if (!target.reflectanceSpectrum.empty()) return spectrumOf(target.reflectanceSpectrum);
  return SampledSpectrum({calibrationGrid().firstNm(), calibrationGrid().lastNm()}, {target.reflectance, target.reflectance});
}

RadiometricCalibration calibrationFromTable(const BinnedTable& table, const PairSet& pairs, const hal::RigConfig& rig) {
  const SpectralModel model = spectralModelOf(rig);
  ReferenceMeasurement ref{Eigen::VectorXd(static_cast<Eigen::Index>(pairs.size())), Eigen::VectorXd(static_cast<Eigen::Index>(pairs.size()))};
  const std::size_t bins = table.binCount();
  std::vector<float> mean(bins), variance(bins);
  std::vector<std::uint32_t> count(bins);
  std::vector<std::uint8_t> state(bins);
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    for (std::size_t b = 0; b < bins; ++b) {
      const BinStats s = table.stats(p, b);
      mean[b] = s.mean, variance[b] = s.variance(), count[b] = s.count;
      state[b] = static_cast<std::uint8_t>(table.state(p, b));
    }
    const PooledMean m = pooledMean(mean, variance, count, state, kCalibrationMinBinSamples);
    if (m.bins == 0)
      throw InvalidInput("calibration: pair (" + std::to_string(pairs[p].excitationNm) + ", " + std::to_string(pairs[p].emissionNm) +
                         ") nm has no bin with " + std::to_string(kCalibrationMinBinSamples) + " or more samples: is the target in view?");
    ref.mean(static_cast<Eigen::Index>(p)) = m.mean;
    ref.varianceOfMean(static_cast<Eigen::Index>(p)) = m.varianceOfMean;
  }
  const auto bands = [&](const BandShape& shape) { return model.withBandShape(shape).bandSet(pairs, calibrationGrid()); };
  // One shape for both filters: the detection filter's as stated (the fit takes both alike).
  const BandShape stated{model.detectionFilter.leakage, model.detectionFilter.sideLobeLevel, model.detectionFilter.sideLobeOffsetFwhm};
  return fitRadiometricCalibration(pairs, ref, targetReflectanceOf(rig.calibrationTarget), bands, stated);
}

store::CalibrationRecord recordOf(const RadiometricCalibration& c, const hal::CalibrationTargetSection& target) {
  store::CalibrationRecord r;
  r.targetName = target.name;
  r.excitationNm = c.excitationNm;
  r.emissionNm = c.emissionNm;
  r.scale.assign(c.scale.data(), c.scale.data() + c.scale.size());
  r.scaleVariance.assign(c.scaleVariance.data(), c.scaleVariance.data() + c.scaleVariance.size());
  r.diagonalNm = c.diagonalNm;
  for (Eigen::Index p = 0; p < c.crosstalk.rows(); ++p)
    for (Eigen::Index j = 0; j < c.crosstalk.cols(); ++j) r.crosstalk.push_back(c.crosstalk(p, j));
  for (const std::size_t q : c.crosstalkInputs) r.crosstalkInputs.push_back(static_cast<std::int64_t>(q));
  const SampledSpectrum rho = targetReflectanceOf(target);
  for (std::size_t k = 0; k < rho.wavelengthsNm().size(); ++k) r.targetReflectance.emplace_back(rho.wavelengthsNm()[k], rho.values()[k]);
  r.leakage = c.leakage;
  r.nominalLeakage = c.nominalLeakage;
  r.sideLobeLevel = c.sideLobeLevel;
  r.sideLobeOffsetFwhm = c.sideLobeOffsetFwhm;
  r.nominalSideLobeLevel = c.nominalSideLobeLevel;
  r.crosstalkResidualSigma = c.crosstalkResidualSigma;
  r.crosstalkPairsUsed = c.crosstalkPairsUsed;
  r.flatWidthPx = c.flatWidthPx;
  r.flatHeightPx = c.flatHeightPx;
  r.flatField = c.flatField;
  r.flatPixels = c.flatPixels;
  r.flatRms = c.flatRms;
  r.darkOffsetDn = c.darkOffsetDn;
  r.darkRateDnPerS = c.darkRateDnPerS;
  if (const std::optional<LightPositionSummary>& l = c.lightPosition) {
    r.lightPosition = store::LightPositionRecord{
        .images = l->images, .angles = l->angles, .elevationDeg = l->elevationDeg, .elevationSigmaDeg = l->sigmaElevationDeg,
        .distanceMm = l->distanceMm, .distanceSigmaMm = l->sigmaDistanceMm, .capDeg = l->capDeg, .capSigmaDeg = l->sigmaCapDeg,
        .configuredElevationDeg = l->configuredElevationDeg, .configuredDistanceMm = l->configuredDistanceMm,
        .toleranceDeg = l->toleranceDeg, .elevationVerdict = verdictName(l->elevation), .distanceVerdict = verdictName(l->distance)};
  }
  return r;
}

RadiometricCalibration calibrationOf(const store::CalibrationRecord& r) {
  const std::size_t P = r.excitationNm.size();
  const std::size_t C = r.crosstalkInputs.empty() ? r.diagonalNm.size() : r.crosstalkInputs.size();
  if (r.emissionNm.size() != P || r.scale.size() != P || r.scaleVariance.size() != P || r.crosstalk.size() != P * C)
    throw InvalidInput("calibration file: " + std::to_string(P) + " pairs but " + std::to_string(r.scale.size()) + " scales and " +
                       std::to_string(r.crosstalk.size()) + " crosstalk entries");
  RadiometricCalibration c;
  c.excitationNm = r.excitationNm;
  c.emissionNm = r.emissionNm;
  c.scale = Eigen::Map<const Eigen::VectorXd>(r.scale.data(), static_cast<Eigen::Index>(P));
  c.scaleVariance = Eigen::Map<const Eigen::VectorXd>(r.scaleVariance.data(), static_cast<Eigen::Index>(P));
  c.diagonalNm = r.diagonalNm;
  for (const double nm : r.diagonalNm) {
    const std::optional<std::size_t> d = c.pairIndex(nm, nm);
    if (!d) throw InvalidInput("calibration file: no diagonal pair at " + std::to_string(nm) + " nm");
    c.diagonalPairs.push_back(*d);
  }
  c.crosstalk = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      r.crosstalk.data(), static_cast<Eigen::Index>(P), static_cast<Eigen::Index>(C));
  // Format 1 files read the diagonal pairs (W B⁻¹); format 2 names its inputs.
  if (r.crosstalkInputs.empty()) c.crosstalkInputs = c.diagonalPairs;
  for (const std::int64_t q : r.crosstalkInputs) c.crosstalkInputs.push_back(static_cast<std::size_t>(q));
  c.leakage = r.leakage;
  c.nominalLeakage = r.nominalLeakage;
  c.sideLobeLevel = r.sideLobeLevel;
  c.sideLobeOffsetFwhm = r.sideLobeOffsetFwhm;
  c.nominalSideLobeLevel = r.nominalSideLobeLevel;
  c.crosstalkResidualSigma = r.crosstalkResidualSigma;
  c.crosstalkPairsUsed = r.crosstalkPairsUsed;
  c.flatWidthPx = r.flatWidthPx;
  c.flatHeightPx = r.flatHeightPx;
  c.flatField = r.flatField;
  c.flatPixels = r.flatPixels;
  c.flatRms = r.flatRms;
  c.darkOffsetDn = r.darkOffsetDn;
  c.darkRateDnPerS = r.darkRateDnPerS;
  if (const std::optional<store::LightPositionRecord>& l = r.lightPosition) {
    const auto verdict = [](const std::string& name) {
      return name == "within" ? CheckVerdict::kWithin : name == "off" ? CheckVerdict::kOff : CheckVerdict::kInconclusive;
    };
    LightPositionSummary s;
    s.images = l->images, s.angles = l->angles;
    s.elevationDeg = l->elevationDeg, s.sigmaElevationDeg = l->elevationSigmaDeg;
    s.capDeg = l->capDeg, s.sigmaCapDeg = l->capSigmaDeg;
    s.distanceMm = l->distanceMm, s.sigmaDistanceMm = l->distanceSigmaMm;
    s.configuredElevationDeg = l->configuredElevationDeg, s.configuredDistanceMm = l->configuredDistanceMm;
    // The sphere's radius is in the record only as distance · sin(cap).
    s.configuredCapDeg = terminatorCapDeg(l->distanceMm * std::sin(l->capDeg * std::numbers::pi / 180.0), l->configuredDistanceMm);
    s.toleranceDeg = l->toleranceDeg;
    s.elevation = verdict(l->elevationVerdict), s.distance = verdict(l->distanceVerdict);
    c.lightPosition = s;
  }
  return c;
}

}  // namespace brrdf::acquisition
