// ground_truth.cpp — band integration of the material model onto pairs and Rusinkiewicz bins.
#include "brrdf/sim/ground_truth.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "brrdf/core/error.hpp"

namespace brrdf::sim {

namespace {

std::vector<double> atKnots(const SampledSpectrum& s, double shiftNm = 0.0) {
  const WavelengthGrid& grid = materialGrid();
  std::vector<double> v(grid.size(), 0.0);
  if (!s.empty())
    for (std::size_t j = 0; j < grid.size(); ++j) v[j] = s(grid.at(j) + shiftNm);
  return v;
}

SampledSpectrum product(const FilterBand& band, const SampledSpectrum& other) {
  const WavelengthGrid& grid = materialGrid();
  std::vector<double> v(grid.size());
  for (std::size_t j = 0; j < grid.size(); ++j) {
    const double l = grid.at(j);
    v[j] = band.transmission(l) * (other.empty() ? 1.0 : other(l));
  }
  return SampledSpectrum::onGrid(grid, std::move(v));
}

}  // namespace

SampledSpectrum ledSpectrum(double centreNm, double fwhmNm) {
  if (!(fwhmNm > 0.0) || !std::isfinite(centreNm))
    throw InvalidInput("ledSpectrum: fwhmNm must be > 0 and centreNm finite, got fwhm " +
                       std::to_string(fwhmNm));
  const WavelengthGrid& grid = materialGrid();
  const double k = 4.0 * std::log(2.0) / (fwhmNm * fwhmNm);
  std::vector<double> v(grid.size());
  for (std::size_t j = 0; j < grid.size(); ++j) {
    const double d = grid.at(j) - centreNm;
    v[j] = std::exp(-k * d * d);
  }
  return SampledSpectrum::onGrid(grid, std::move(v));
}

BandSet makeBandSet(const PairSet& pairs, const BandModel& model) {
  BandSet bands;
  for (const double l : pairs.excitationGrid().wavelengthsNm()) {
    if (l < model.ledBelowNm) {
      // The LED wheel lights the sample directly: the illumination filter is not in its path.
      const SampledSpectrum led = ledSpectrum(l, model.ledFwhmNm);
      bands.illumination.push_back(led);
      continue;
    }
    FilterBand band = model.illuminationFilter;
    band.centreNm = l;
    band.validate();
    bands.illumination.push_back(product(band, model.source));
  }
  for (const double l : pairs.emissionGrid().wavelengthsNm()) {
    FilterBand band = model.detectionFilter;
    band.centreNm = l;
    band.validate();
    bands.detection.push_back(product(band, model.cameraQe));
  }
  return bands;
}

double pairNormalisation(const SampledSpectrum& illumination, const SampledSpectrum& detection,
                         double shiftNm) {
  const std::vector<double> in = atKnots(illumination);
  const std::vector<double> out = atKnots(detection, shiftNm);
  double sum = 0.0;
  for (std::size_t j = 0; j < in.size(); ++j)
    sum += (j == 0 || j + 1 == in.size() ? 0.5 : 1.0) * in[j] * out[j] * kMaterialStepNm;
  return sum;
}

double truthEntry(const Material& material, const Dirs& dirs, const SampledSpectrum& illumination,
                  const SampledSpectrum& detection, double shiftNm) {
  const double n = pairNormalisation(illumination, detection, shiftNm);
  if (!(n > 0.0))
    throw InvalidInput("truthEntry: the bands do not overlap even when shifted by " +
                       std::to_string(shiftNm) + " nm (normalisation 0)");
  const std::vector<double> c = material.lobeResponses(illumination, detection);
  double sum = 0.0;
  for (std::size_t k = 0; k < c.size(); ++k) sum += material.angularFactor(k, dirs) * c[k];
  return sum / n;
}

GroundTruth::GroundTruth(Material material, PairSet pairs, const BandSet& bands, TruthCrosstalk crosstalk)
    : material_(std::move(material)), pairs_(std::move(pairs)) {
  if (bands.illumination.size() != pairs_.excitationGrid().size() ||
      bands.detection.size() != pairs_.emissionGrid().size())
    throw InvalidInput("GroundTruth: the band set has " + std::to_string(bands.illumination.size()) +
                       " illumination and " + std::to_string(bands.detection.size()) +
                       " detection spectra; the pair set needs " +
                       std::to_string(pairs_.excitationGrid().size()) + " and " +
                       std::to_string(pairs_.emissionGrid().size()));
  const std::size_t lobes = material_.lobes().size();
  responses_.resize(static_cast<Eigen::Index>(pairs_.size()), static_cast<Eigen::Index>(lobes));
  normalisation_.resize(static_cast<Eigen::Index>(pairs_.size()));
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    const WavelengthPair& pair = pairs_[p];
    const auto i = *pairs_.excitationGrid().indexOf(pair.excitationNm);
    const auto o = *pairs_.emissionGrid().indexOf(pair.emissionNm);
    const double shift = pair.emissionNm - pair.excitationNm;
    const double n = pairNormalisation(bands.illumination[i], bands.detection[o], shift);
    if (!(n > 0.0))
      throw InvalidInput("GroundTruth: pair (" + std::to_string(pair.excitationNm) + ", " +
                         std::to_string(pair.emissionNm) +
                         ") nm: illumination and shifted detection band do not overlap");
    const std::vector<double> c = material_.lobeResponses(bands.illumination[i], bands.detection[o]);
    const auto row = static_cast<Eigen::Index>(p);
    normalisation_(row) = n;
    const bool offDiagonal = pair.emissionNm != pair.excitationNm;
    for (std::size_t k = 0; k < lobes; ++k) {
      const bool leaked = offDiagonal && crosstalk == TruthCrosstalk::kCrosstalkRemoved && material_.lobes()[k].hasDiagonal();
      responses_(row, static_cast<Eigen::Index>(k)) = leaked ? 0.0 : c[k] / n;
    }
  }
}

Eigen::VectorXd GroundTruth::angularFactors(const Dirs& dirs) const {
  Eigen::VectorXd g(static_cast<Eigen::Index>(material_.lobes().size()));
  for (std::size_t k = 0; k < material_.lobes().size(); ++k)
    g(static_cast<Eigen::Index>(k)) = material_.angularFactor(k, dirs);
  return g;
}

Eigen::VectorXd GroundTruth::sample(const Dirs& dirs) const {
  if (!dirs.aboveSurface()) return Eigen::VectorXd::Zero(responses_.rows());
  return responses_ * angularFactors(dirs);
}

double GroundTruth::entry(std::size_t pair, const Dirs& dirs) const {
  if (pair >= pairs_.size())
    throw InvalidInput("GroundTruth::entry: pair " + std::to_string(pair) + " ≥ " +
                       std::to_string(pairs_.size()));
  if (!dirs.aboveSurface()) return 0.0;
  return responses_.row(static_cast<Eigen::Index>(pair)).dot(angularFactors(dirs));
}

BinnedTable GroundTruth::table(const AngularBinning& binning) const {
  BinnedTable table(pairs_.size(), binning.resolution());
  for (std::size_t bin = 0; bin < binning.binCount(); ++bin) {
    const Dirs dirs = Dirs::fromHalfDiff(binning.binCentre(bin));
    if (!dirs.aboveSurface()) continue;
    const Eigen::VectorXd s = responses_ * angularFactors(dirs);
    for (std::size_t p = 0; p < pairs_.size(); ++p)
      table.addSample(p, bin, static_cast<float>(s(static_cast<Eigen::Index>(p))));
  }
  return table;
}

Eigen::VectorXd truthSample(const Material& material, const Dirs& dirs, const PairSet& pairs,
                            const BandSet& bands) {
  return GroundTruth(material, pairs, bands).sample(dirs);
}

BinnedTable truthTable(const Material& material, const PairSet& pairs,
                       const AngularBinning& binning, const BandSet& bands) {
  return GroundTruth(material, pairs, bands).table(binning);
}

SampledTruth sampledTruth(const GroundTruth& truth, const RigGeometry& geometry, std::span<const double> anglesDeg,
                          const AngularBinning& binning) {
  const std::size_t bins = binning.binCount();
  const std::size_t P = truth.pairs().size();
  std::vector<double> sum(P * bins, 0.0);
  SampledTruth out;
  out.count.assign(bins, 0);
  for (const double beta : anglesDeg) {
    RigGeometry g = geometry;
    g.betaDeg = beta;
    const SphereView view = computeSphereView(g);
    const std::vector<float> factor = computeGeometricFactor(g, view);
    const BinIndexImage index = computeBinIndexImage(g, binning);
    for (std::size_t i = 0; i < index.bin.size(); ++i) {
      if (index.bin[i] < 0 || !(factor[i] > 0)) continue;
      const Eigen::Vector3d n = view.normal[i].cast<double>(), wi = view.wi[i].cast<double>(), wo = view.wo[i].cast<double>();
      const Eigen::Vector3d h = (wi + wo).normalized();
      const Dirs d{n.dot(wi), n.dot(wo), n.dot(h), wi.dot(h)};
      const Eigen::VectorXd s = truth.sample(d);
      const auto b = static_cast<std::size_t>(index.bin[i]);
      for (std::size_t q = 0; q < P; ++q) sum[q * bins + b] += s(static_cast<Eigen::Index>(q));
      ++out.count[b];
    }
  }
  out.value.assign(P, std::vector<float>(bins, 0.0f));
  for (std::size_t q = 0; q < P; ++q)
    for (std::size_t b = 0; b < bins; ++b)
      if (out.count[b] > 0) out.value[q][b] = static_cast<float>(sum[q * bins + b] / out.count[b]);
  return out;
}

}  // namespace brrdf::sim
