// representation.cpp — the table's smaller models and the scene-driven choice (representation.hpp).
#include "brrdf/core/representation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include <Eigen/Eigenvalues>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"

namespace brrdf {
namespace {

std::size_t binsOf(const TableData& t) { return AngularBinning(t.resolution).binCount(); }

void checkTable(const PairSet& pairs, const TableData& t) {
  const std::size_t bins = binsOf(t);
  if (t.means.size() != pairs.size())
    throw InvalidInput("table of " + std::to_string(t.means.size()) + " pairs for a pair set of " + std::to_string(pairs.size()));
  if (t.hasData.size() != bins)
    throw InvalidInput("table with " + std::to_string(t.hasData.size()) + " data flags for " + std::to_string(bins) + " bins");
  for (std::size_t p = 0; p < pairs.size(); ++p)
    if (!t.means[p].empty() && t.means[p].size() != bins)
      throw InvalidInput("pair " + std::to_string(p) + " of the table has " + std::to_string(t.means[p].size()) + " bins, not " +
                         std::to_string(bins));
}

double value(const TableData& t, std::size_t pair, std::size_t bin) {
  if (t.means[pair].empty()) return 0.0;
  const float f = t.means[pair][bin];
  return std::isfinite(f) ? static_cast<double>(f) : 0.0;
}

/// The bins with data (rows) × pairs (columns).
Eigen::MatrixXd dataMatrix(const TableData& t, std::vector<std::size_t>& rows) {
  rows.clear();
  for (std::size_t b = 0; b < t.hasData.size(); ++b)
    if (t.hasData[b]) rows.push_back(b);
  Eigen::MatrixXd x(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(t.means.size()));
  for (std::size_t p = 0; p < t.means.size(); ++p)
    for (std::size_t r = 0; r < rows.size(); ++r) x(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(p)) = value(t, p, rows[r]);
  return x;
}

/// The n leading eigenvectors of a symmetric matrix (columns, largest first).
Eigen::MatrixXd leadingEigenvectors(const Eigen::MatrixXd& c, std::size_t n) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);  // eigenvalues ascending
  const Eigen::MatrixXd top = eig.eigenvectors().rightCols(static_cast<Eigen::Index>(n));
  return top.rowwise().reverse();
}

/// A low-rank model's channels: `recon` (data rows × pairs) back at its bins, 0 elsewhere.
std::vector<std::vector<float>> expand(const Eigen::MatrixXd& recon, const std::vector<std::size_t>& rows, std::size_t bins) {
  std::vector<std::vector<float>> out(static_cast<std::size_t>(recon.cols()), std::vector<float>(bins, 0.0f));
  for (Eigen::Index p = 0; p < recon.cols(); ++p)
    for (std::size_t r = 0; r < rows.size(); ++r)
      out[static_cast<std::size_t>(p)][rows[r]] = static_cast<float>(recon(static_cast<Eigen::Index>(r), p));
  return out;
}

/// Per-bin coefficients (data rows × n) at their bins, 0 elsewhere (bins × n).
Eigen::MatrixXf compactAngular(const Eigen::MatrixXd& coefficients, const std::vector<std::size_t>& rows, std::size_t bins) {
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(bins), coefficients.cols());
  for (std::size_t r = 0; r < rows.size(); ++r)
    out.row(static_cast<Eigen::Index>(rows[r])) = coefficients.row(static_cast<Eigen::Index>(r)).cast<float>();
  return out;
}

double residualEnergyOf(const Eigen::MatrixXd& x, const Eigen::MatrixXd& recon) {
  const double total = x.squaredNorm();
  return total > 0 ? (x - recon).squaredNorm() / total : 0.0;
}

/// The assumed illuminant's band irradiance per excitation-grid band (its scale is irrelevant:
/// only ratios enter the folding).
Eigen::VectorXd assumedBands(const PairSet& pairs, const SampledSpectrum& assumed) { return pairWeights(pairs, assumed).excitation; }

std::size_t excitationIndex(const PairSet& pairs, double nm) {
  const std::optional<std::size_t> i = pairs.excitationGrid().indexOf(nm);
  if (!i) throw InvalidInput("emission band " + std::to_string(nm) + " nm is not on the excitation grid: no diagonal pair");
  return *i;
}

/// The diagonal with the fluorescence folded in under S, per emission-grid band.
std::vector<std::vector<float>> foldedDiagonal(const PairSet& pairs, const TableData& t, const SampledSpectrum& assumed) {
  const Eigen::VectorXd s = assumedBands(pairs, assumed);
  const WavelengthGrid& em = pairs.emissionGrid();
  const std::size_t bins = binsOf(t);
  std::vector<std::vector<float>> out(em.size(), std::vector<float>(bins, 0.0f));
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const std::size_t o = *em.indexOf(pairs[p].emissionNm);
    const double so = s[static_cast<Eigen::Index>(excitationIndex(pairs, pairs[p].emissionNm))];
    if (!(so > 0))
      throw InvalidInput("the assumed illuminant has no power at " + std::to_string(pairs[p].emissionNm) +
                         " nm: fluorescence cannot be folded into a reflectance there");
    const double factor = s[static_cast<Eigen::Index>(*pairs.excitationGrid().indexOf(pairs[p].excitationNm))] / so;
    if (t.means[p].empty()) continue;
    for (std::size_t b = 0; b < bins; ++b) out[o][b] += static_cast<float>(value(t, p, b) * factor);
  }
  return out;
}

}  // namespace

int rgbChannelOf(double wavelengthNm) { return wavelengthNm < 490.0 ? 0 : wavelengthNm < 580.0 ? 1 : 2; }

std::string Representation::name() const {
  switch (kind) {
    case RepresentationKind::kBispectral: return "bispectral";
    case RepresentationKind::kPca: return "PCA n=" + std::to_string(terms);
    case RepresentationKind::kSeparable: return "separable n=" + std::to_string(terms);
    case RepresentationKind::kSpectral: return "spectral";
    case RepresentationKind::kRgbXRgb: return "RGB×RGB";
    case RepresentationKind::kRgb: return "RGB";
  }
  return "?";
}

Eigen::Matrix3Xd Representation::xyzWeights(const PairSet& pairs, const PairWeights& w) const {
  const WavelengthGrid& em = pairs.emissionGrid();
  const WavelengthGrid& ex = pairs.excitationGrid();
  const auto emissionBandLight = [&](std::size_t o) { return w.excitation[static_cast<Eigen::Index>(excitationIndex(pairs, em.at(o)))]; };
  switch (kind) {
    case RepresentationKind::kBispectral:
    case RepresentationKind::kPca:
    case RepresentationKind::kSeparable:
      return w.xyz;
    case RepresentationKind::kSpectral: {
      Eigen::Matrix3Xd out(3, static_cast<Eigen::Index>(em.size()));
      for (std::size_t o = 0; o < em.size(); ++o) out.col(static_cast<Eigen::Index>(o)) = emissionBandLight(o) * w.emission.col(static_cast<Eigen::Index>(o));
      return out;
    }
    case RepresentationKind::kRgb: {
      Eigen::Matrix3Xd out = Eigen::Matrix3Xd::Zero(3, 3);
      for (std::size_t o = 0; o < em.size(); ++o)
        out.col(rgbChannelOf(em.at(o))) += emissionBandLight(o) * w.emission.col(static_cast<Eigen::Index>(o));
      return out;
    }
    case RepresentationKind::kRgbXRgb: {
      Eigen::Vector3d channelLight = Eigen::Vector3d::Zero();  // E(ci): the illuminant per input channel
      for (std::size_t i = 0; i < ex.size(); ++i) channelLight[rgbChannelOf(ex.at(i))] += w.excitation[static_cast<Eigen::Index>(i)];
      // What leaves channel co, per unit: spread over co's bands as the illuminant is (uniform where it has none).
      Eigen::Matrix3d shape = Eigen::Matrix3d::Zero();  // column co: XYZ of a unit of light leaving co
      for (int co = 0; co < 3; ++co) {
        double light = 0.0;
        std::size_t bands = 0;
        for (std::size_t o = 0; o < em.size(); ++o)
          if (rgbChannelOf(em.at(o)) == co) light += emissionBandLight(o), ++bands;
        for (std::size_t o = 0; o < em.size(); ++o) {
          if (rgbChannelOf(em.at(o)) != co) continue;
          const double share = light > 1e-12 * w.excitation.sum() ? emissionBandLight(o) / light : 1.0 / static_cast<double>(bands);
          shape.col(co) += share * w.emission.col(static_cast<Eigen::Index>(o));
        }
      }
      Eigen::Matrix3Xd out(3, 9);
      for (int co = 0; co < 3; ++co)
        for (int ci = 0; ci < 3; ++ci) out.col(co * 3 + ci) = channelLight[ci] * shape.col(co);
      return out;
    }
  }
  return w.xyz;
}

Representation bispectralRepresentation(const PairSet& pairs, const TableData& table) {
  checkTable(pairs, table);
  Representation r;
  r.kind = RepresentationKind::kBispectral;
  r.channels = table.means;
  r.bytes = pairs.size() * binsOf(table) * sizeof(float);
  return r;
}

Representation pcaRepresentation(const PairSet& pairs, const TableData& table, std::size_t n) {
  checkTable(pairs, table);
  if (n < 1 || n >= pairs.size()) throw InvalidInput("PCA with " + std::to_string(n) + " components: 1 ≤ n < " + std::to_string(pairs.size()));
  std::vector<std::size_t> rows;
  const Eigen::MatrixXd x = dataMatrix(table, rows);
  const Eigen::RowVectorXd mean = x.rows() > 0 ? Eigen::RowVectorXd(x.colwise().mean()) : Eigen::RowVectorXd::Zero(x.cols());
  const Eigen::MatrixXd centred = x.rowwise() - mean;
  const Eigen::MatrixXd u = leadingEigenvectors(centred.transpose() * centred, n);
  const Eigen::MatrixXd recon = (centred * u * u.transpose()).rowwise() + mean;
  Representation r;
  r.kind = RepresentationKind::kPca;
  r.terms = n;
  r.channels = expand(recon, rows, binsOf(table));
  r.mean = mean.transpose().cast<float>();
  r.spectral = u.cast<float>();
  r.angular = compactAngular(centred * u, rows, binsOf(table));
  r.bytes = (pairs.size() * (n + 1) + n * binsOf(table)) * sizeof(float);
  r.residualEnergy = residualEnergyOf(x, recon);
  return r;
}

Representation separableRepresentation(const PairSet& pairs, const TableData& table, std::size_t n) {
  checkTable(pairs, table);
  if (n < 1 || n >= pairs.size())
    throw InvalidInput("separable model of " + std::to_string(n) + " terms: 1 ≤ n < " + std::to_string(pairs.size()));
  std::vector<std::size_t> rows;
  const Eigen::MatrixXd x = dataMatrix(table, rows);
  const Eigen::MatrixXd u = leadingEigenvectors(x.transpose() * x, n);
  const Eigen::MatrixXd recon = x * u * u.transpose();
  Representation r;
  r.kind = RepresentationKind::kSeparable;
  r.terms = n;
  r.channels = expand(recon, rows, binsOf(table));
  r.spectral = u.cast<float>();
  r.angular = compactAngular(x * u, rows, binsOf(table));
  r.bytes = n * (pairs.size() + binsOf(table)) * sizeof(float);
  r.residualEnergy = residualEnergyOf(x, recon);
  return r;
}

Representation spectralRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed) {
  checkTable(pairs, table);
  Representation r;
  r.kind = RepresentationKind::kSpectral;
  r.channels = foldedDiagonal(pairs, table, assumed);
  r.bytes = r.channels.size() * binsOf(table) * sizeof(float);
  return r;
}

Representation rgbRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed) {
  checkTable(pairs, table);
  const std::vector<std::vector<float>> folded = foldedDiagonal(pairs, table, assumed);
  const Eigen::VectorXd s = assumedBands(pairs, assumed);
  const WavelengthGrid& em = pairs.emissionGrid();
  const std::size_t bins = binsOf(table);
  std::array<double, 3> weight{};
  for (std::size_t o = 0; o < em.size(); ++o) weight[static_cast<std::size_t>(rgbChannelOf(em.at(o)))] += s[static_cast<Eigen::Index>(excitationIndex(pairs, em.at(o)))];
  Representation r;
  r.kind = RepresentationKind::kRgb;
  r.channels.assign(3, std::vector<float>(bins, 0.0f));
  for (std::size_t o = 0; o < em.size(); ++o) {
    const auto c = static_cast<std::size_t>(rgbChannelOf(em.at(o)));
    const double share = s[static_cast<Eigen::Index>(excitationIndex(pairs, em.at(o)))] / weight[c];
    for (std::size_t b = 0; b < bins; ++b) r.channels[c][b] += static_cast<float>(share * static_cast<double>(folded[o][b]));
  }
  r.bytes = 3 * bins * sizeof(float);
  return r;
}

Representation rgbXrgbRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed) {
  checkTable(pairs, table);
  const Eigen::VectorXd s = assumedBands(pairs, assumed);
  const WavelengthGrid& ex = pairs.excitationGrid();
  std::array<double, 3> inLight{};
  for (std::size_t i = 0; i < ex.size(); ++i) inLight[static_cast<std::size_t>(rgbChannelOf(ex.at(i)))] += s[static_cast<Eigen::Index>(i)];
  const std::size_t bins = binsOf(table);
  Representation r;
  r.kind = RepresentationKind::kRgbXRgb;
  r.channels.assign(9, std::vector<float>(bins, 0.0f));
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    if (table.means[p].empty()) continue;
    const int co = rgbChannelOf(pairs[p].emissionNm), ci = rgbChannelOf(pairs[p].excitationNm);
    if (!(inLight[static_cast<std::size_t>(ci)] > 0))
      throw InvalidInput("the assumed illuminant has no power in the " + std::string("BGR").substr(static_cast<std::size_t>(ci), 1) +
                         " channel: RGB×RGB cannot be formed under it");
    const double factor = s[static_cast<Eigen::Index>(*ex.indexOf(pairs[p].excitationNm))] / inLight[static_cast<std::size_t>(ci)];
    std::vector<float>& m = r.channels[static_cast<std::size_t>(co * 3 + ci)];
    for (std::size_t b = 0; b < bins; ++b) m[b] += static_cast<float>(value(table, p, b) * factor);
  }
  r.bytes = 9 * bins * sizeof(float);
  return r;
}

// ---- the choice -----------------------------------------------------------------------------

double displayExposure(const SphereImage& image) {
  // The brightest linear-sRGB channel, not Y: a deep blue glow (a paper's brightener under UV)
  // has little Y, and exposing its Y to 1 would clip it to a magenta no display shows.
  std::vector<float> y;
  for (std::size_t i = 0; i < image.xyz.size(); ++i) {
    if (!image.onSphere[i] || !image.xyz[i].allFinite()) continue;
    const double peak = xyzToLinearSrgb(image.xyz[i].cast<double>()).maxCoeff();
    if (peak > 0) y.push_back(static_cast<float>(peak));
  }
  return exposureOf99thPercentile(std::move(y));
}

ImageDifference deltaE00(const SphereImage& reference, const SphereImage& test) {
  if (reference.sizePx != test.sizePx) throw InvalidInput("ΔE of images of different sizes");
  const double exposure = displayExposure(reference);
  const Eigen::Vector3d white = linearSrgbToXyz(Eigen::Vector3d::Ones());  // the display's D65 white, Y = 1
  ImageDifference d;
  d.perPixel.assign(reference.xyz.size(), std::numeric_limits<float>::quiet_NaN());
  std::vector<double> all;
  for (std::size_t i = 0; i < reference.xyz.size(); ++i) {
    if (!reference.onSphere[i]) continue;
    const Eigen::Vector3d a = reference.xyz[i].cast<double>() * exposure, b = test.xyz[i].cast<double>() * exposure;
    if (!(a.y() > 0 || b.y() > 0) || !a.allFinite() || !b.allFinite()) continue;
    const double e = ciede2000(xyzToLab(a.cwiseMax(0.0), white), xyzToLab(b.cwiseMax(0.0), white));
    d.perPixel[i] = static_cast<float>(e);
    all.push_back(e);
  }
  if (all.empty()) return d;
  double sum = 0.0;
  for (double e : all) sum += e, d.max = std::max(d.max, e);
  d.mean = sum / static_cast<double>(all.size());
  const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(all.size() - 1));
  std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(k), all.end());
  d.p99 = all[k];
  return d;
}

XyzTable xyzTableOf(const PairSet& pairs, const TableData& table, const Representation* representation, const PairWeights& weights) {
  if (!representation) return XyzTable(weights, table.means, table.hasData, table.resolution);
  return XyzTable(representation->xyzWeights(pairs, weights), representation->channels, table.hasData, table.resolution);
}

std::vector<DirectionalLight> RenderScene::sphereLights() const {
  std::vector<DirectionalLight> out = lights;
  for (const AreaLight& a : areaLights) {
    const std::vector<DirectionalLight> d = distantLights(a);
    out.insert(out.end(), d.begin(), d.end());
  }
  return out;
}

RepresentationChoice chooseRepresentation(const PairSet& pairs, const TableData& table, std::span<const Representation> candidates,
                                          const RenderScene& scene, const DeltaETolerance& tolerance,
                                          std::vector<SphereImage>* renderings, const RowRunner& runRows) {
  checkTable(pairs, table);
  const std::vector<DirectionalLight> lights = scene.sphereLights();
  if (scene.illuminants.empty() || lights.empty()) throw InvalidInput("scene " + scene.name + " has no light");
  std::vector<PairWeights> weights;
  for (const SampledSpectrum& s : scene.illuminants) weights.push_back(pairWeights(pairs, s));
  // The reference straight from the table's means (a bispectral Representation would copy them).
  const auto render = [&](const Representation* r) {
    std::vector<XyzTable> tables;
    for (const PairWeights& w : weights)
      tables.push_back(xyzTableOf(pairs, table, r, w));
    return renderSphere(tables, lights, scene.sizePx, runRows);
  };
  const SphereImage full = render(nullptr);
  if (renderings) renderings->assign(1, full);
  RepresentationChoice choice;
  choice.chosen = candidates.size();
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const SphereImage img = render(&candidates[k]);
    const ImageDifference d = deltaE00(full, img);
    RepresentationScore s{candidates[k].name(), candidates[k].bytes, d.mean, d.p99, d.max,
                          d.mean <= tolerance.mean && d.p99 <= tolerance.p99};
    if (s.withinTolerance && (choice.chosen == candidates.size() || s.bytes < choice.scores[choice.chosen].bytes)) choice.chosen = k;
    choice.scores.push_back(s);
    if (renderings) renderings->push_back(img);
  }
  choice.chosenName = choice.chosen < candidates.size() ? choice.scores[choice.chosen].name : "bispectral (nothing smaller within tolerance)";
  return choice;
}

}  // namespace brrdf
