// calibration.cpp — N and W from band spectra, the calibration fit, the crosstalk correction.
#include "brrdf/core/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include <Eigen/LU>

#include "brrdf/core/error.hpp"
#include "brrdf/core/golden_section.hpp"

namespace brrdf {
namespace {

/// Hat function j of the diagonal wavelengths at λ (constant beyond the two ends).
double hat(std::span<const double> knotsNm, std::size_t j, double lambdaNm) {
  const std::size_t n = knotsNm.size();
  if (n == 1) return 1.0;
  if (lambdaNm <= knotsNm.front()) return j == 0 ? 1.0 : 0.0;
  if (lambdaNm >= knotsNm.back()) return j + 1 == n ? 1.0 : 0.0;
  if (j > 0 && lambdaNm >= knotsNm[j - 1] && lambdaNm <= knotsNm[j])
    return (lambdaNm - knotsNm[j - 1]) / (knotsNm[j] - knotsNm[j - 1]);
  if (j + 1 < n && lambdaNm >= knotsNm[j] && lambdaNm <= knotsNm[j + 1])
    return (knotsNm[j + 1] - lambdaNm) / (knotsNm[j + 1] - knotsNm[j]);
  return 0.0;
}

/// Trapezoid weights of a spectrum's own knots.
std::vector<double> trapezoidWeights(std::span<const double> x) {
  std::vector<double> w(x.size(), 0.0);
  for (std::size_t k = 0; k + 1 < x.size(); ++k) {
    const double h = 0.5 * (x[k + 1] - x[k]);
    w[k] += h;
    w[k + 1] += h;
  }
  return w;
}

struct PairIndices {
  std::size_t excitation, emission;
};

std::vector<PairIndices> gridIndices(const PairSet& pairs, const BandSet& bands) {
  if (bands.illumination.size() != pairs.excitationGrid().size() || bands.detection.size() != pairs.emissionGrid().size())
    throw InvalidInput("calibration: the band set has " + std::to_string(bands.illumination.size()) + " illumination and " +
                       std::to_string(bands.detection.size()) + " detection spectra; the pair set needs " +
                       std::to_string(pairs.excitationGrid().size()) + " and " + std::to_string(pairs.emissionGrid().size()));
  std::vector<PairIndices> out;
  out.reserve(pairs.size());
  for (const WavelengthPair& p : pairs.pairs())
    out.push_back({*pairs.excitationGrid().indexOf(p.excitationNm), *pairs.emissionGrid().indexOf(p.emissionNm)});
  return out;
}

double pi() { return std::numbers::pi; }

}  // namespace

PairResponseModel pairResponseModel(const PairSet& pairs, const BandSet& bands) {
  const std::vector<PairIndices> idx = gridIndices(pairs, bands);
  PairResponseModel m;
  m.diagonalPairs = pairs.diagonalIndices();
  if (m.diagonalPairs.empty()) throw InvalidInput("calibration: the pair set has no diagonal pair (λi = λo)");
  std::sort(m.diagonalPairs.begin(), m.diagonalPairs.end(),
            [&](std::size_t a, std::size_t b) { return pairs[a].excitationNm < pairs[b].excitationNm; });
  for (const std::size_t d : m.diagonalPairs) m.diagonalNm.push_back(pairs[d].excitationNm);
  const auto P = static_cast<Eigen::Index>(pairs.size());
  const auto J = static_cast<Eigen::Index>(m.diagonalNm.size());
  m.normalisation.resize(P);
  m.reflected.setZero(P, J);
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const SampledSpectrum& in = bands.illumination[idx[p].excitation];
    const SampledSpectrum& out = bands.detection[idx[p].emission];
    if (in.empty() || out.empty())
      throw InvalidInput("calibration: pair (" + std::to_string(pairs[p].excitationNm) + ", " +
                         std::to_string(pairs[p].emissionNm) + ") nm has an empty band spectrum");
    const double shift = pairs[p].emissionNm - pairs[p].excitationNm;
    const std::span<const double> x = in.wavelengthsNm();
    const std::span<const double> iv = in.values();
    const std::vector<double> w = trapezoidWeights(x);
    double n = 0.0;
    Eigen::VectorXd r = Eigen::VectorXd::Zero(J);
    for (std::size_t k = 0; k < x.size(); ++k) {
      const double weight = w[k] * iv[k];
      if (weight == 0.0) continue;
      n += weight * out(x[k] + shift);
      const double direct = weight * out(x[k]);
      if (direct == 0.0) continue;
      for (Eigen::Index j = 0; j < J; ++j) r(j) += direct * hat(m.diagonalNm, static_cast<std::size_t>(j), x[k]);
    }
    if (!(n > 0.0))
      throw InvalidInput("calibration: pair (" + std::to_string(pairs[p].excitationNm) + ", " +
                         std::to_string(pairs[p].emissionNm) + ") nm: the bands do not overlap even when shifted (N = 0)");
    m.normalisation(static_cast<Eigen::Index>(p)) = n;
    m.reflected.row(static_cast<Eigen::Index>(p)) = r.transpose() / n;
  }
  // G: u_ia = ∫ I_i h_a over the excitation grid's hats, v_ob = ∫ D_o h_b over the emission
  // grid's (each on its own spectrum's knots), one column per off-diagonal pair's node (a, b).
  const std::vector<double> exNodes = pairs.excitationGrid().wavelengthsNm();
  const std::vector<double> emNodes = pairs.emissionGrid().wavelengthsNm();
  const auto hatIntegrals = [](const SampledSpectrum& spectrum, const std::vector<double>& nodes) {
    const std::span<const double> x = spectrum.wavelengthsNm();
    const std::vector<double> w = trapezoidWeights(x);
    Eigen::VectorXd out = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(nodes.size()));
    for (std::size_t k = 0; k < x.size(); ++k)
      for (std::size_t a = 0; a < nodes.size(); ++a) out(static_cast<Eigen::Index>(a)) += w[k] * spectrum.values()[k] * hat(nodes, a, x[k]);
    return out;
  };
  std::vector<Eigen::VectorXd> u, v;
  for (const SampledSpectrum& in : bands.illumination) u.push_back(hatIntegrals(in, exNodes));
  for (const SampledSpectrum& out : bands.detection) v.push_back(hatIntegrals(out, emNodes));
  m.offDiagonalPairs = pairs.offDiagonalIndices();
  m.fluorescent.setZero(P, static_cast<Eigen::Index>(m.offDiagonalPairs.size()));
  for (std::size_t c = 0; c < m.offDiagonalPairs.size(); ++c) {
    const PairIndices node = idx[m.offDiagonalPairs[c]];
    for (std::size_t p = 0; p < pairs.size(); ++p)
      m.fluorescent(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(c)) =
          u[idx[p].excitation](static_cast<Eigen::Index>(node.excitation)) * v[idx[p].emission](static_cast<Eigen::Index>(node.emission)) /
          m.normalisation(static_cast<Eigen::Index>(p));
  }
  return m;
}

Eigen::VectorXd bandAveraged(const PairSet& pairs, const BandSet& bands, const SampledSpectrum& spectrum) {
  const std::vector<PairIndices> idx = gridIndices(pairs, bands);
  std::vector<std::size_t> diagonal = pairs.diagonalIndices();
  std::sort(diagonal.begin(), diagonal.end(),
            [&](std::size_t a, std::size_t b) { return pairs[a].excitationNm < pairs[b].excitationNm; });
  Eigen::VectorXd avg(static_cast<Eigen::Index>(diagonal.size()));
  for (std::size_t j = 0; j < diagonal.size(); ++j) {
    const std::size_t p = diagonal[j];
    const SampledSpectrum& in = bands.illumination[idx[p].excitation];
    const SampledSpectrum& out = bands.detection[idx[p].emission];
    const std::span<const double> x = in.wavelengthsNm();
    const std::vector<double> w = trapezoidWeights(x);
    double num = 0.0, den = 0.0;
    for (std::size_t k = 0; k < x.size(); ++k) {
      const double weight = w[k] * in.values()[k] * out(x[k]);
      num += weight * spectrum(x[k]);
      den += weight;
    }
    if (!(den > 0.0)) throw InvalidInput("calibration: the diagonal band at " + std::to_string(pairs[p].excitationNm) + " nm passes nothing");
    avg(static_cast<Eigen::Index>(j)) = num / den;
  }
  return avg;
}

std::optional<std::size_t> RadiometricCalibration::pairIndex(double excitation, double emission) const {
  for (std::size_t q = 0; q < excitationNm.size(); ++q)
    if (std::abs(excitationNm[q] - excitation) < 1e-6 && std::abs(emissionNm[q] - emission) < 1e-6) return q;
  return std::nullopt;
}

PooledMean pooledMean(std::span<const float> mean, std::span<const float> variance, std::span<const std::uint32_t> count,
                      std::span<const std::uint8_t> state, std::uint32_t minCount) {
  if (variance.size() != mean.size() || count.size() != mean.size() || state.size() != mean.size())
    throw InvalidInput("pooledMean: " + std::to_string(mean.size()) + " means, " + std::to_string(variance.size()) + " variances, " +
                       std::to_string(count.size()) + " counts and " + std::to_string(state.size()) + " states");
  PooledMean out;
  double sum = 0.0;
  for (std::size_t b = 0; b < mean.size(); ++b) {
    if (state[b] != 1 || count[b] < std::max<std::uint32_t>(minCount, 1) || !std::isfinite(mean[b])) continue;
    sum += static_cast<double>(count[b]) * double{mean[b]};
    out.samples += count[b];
    ++out.bins;
  }
  if (out.samples < 2) return {std::nan(""), std::nan(""), out.samples, out.bins};
  out.mean = sum / static_cast<double>(out.samples);
  double ss = 0.0;  // within-bin plus between-bin squares about the pooled mean
  for (std::size_t b = 0; b < mean.size(); ++b) {
    if (state[b] != 1 || count[b] < std::max<std::uint32_t>(minCount, 1) || !std::isfinite(mean[b])) continue;
    const double d = double{mean[b]} - out.mean;
    const auto n = static_cast<double>(count[b]);
    ss += (count[b] > 1 ? double{variance[b]} * (n - 1.0) : 0.0) + n * d * d;
  }
  const auto total = static_cast<double>(out.samples);
  out.varianceOfMean = ss / (total - 1.0) / total;
  return out;
}

namespace {

/// X = W B⁻¹ with the diagonal rows zeroed: B (the diagonal pairs' rows of W) maps ρ/π at the
/// knots to the band averages a table's diagonal holds, so B⁻¹ recovers the knots from them
/// before W leaks them into the off-diagonal pairs.
Eigen::MatrixXd crosstalkMatrix(const PairResponseModel& m) {
  const auto J = static_cast<Eigen::Index>(m.diagonalPairs.size());
  Eigen::MatrixXd B(J, J);
  for (Eigen::Index j = 0; j < J; ++j) B.row(j) = m.reflected.row(static_cast<Eigen::Index>(m.diagonalPairs[static_cast<std::size_t>(j)]));
  Eigen::MatrixXd X = m.reflected * B.inverse();
  for (const std::size_t dp : m.diagonalPairs) X.row(static_cast<Eigen::Index>(dp)).setZero();
  return X;
}

}  // namespace

Eigen::MatrixXd jointCrosstalkMatrix(const PairResponseModel& m) {
  const Eigen::Index P = m.reflected.rows(), J = m.reflected.cols(), C = m.fluorescent.cols();
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(P, P);
  const auto diagonalOnly = [&] {
    const Eigen::MatrixXd x = crosstalkMatrix(m);
    for (Eigen::Index j = 0; j < J; ++j) X.col(static_cast<Eigen::Index>(m.diagonalPairs[static_cast<std::size_t>(j)])) = x.col(j);
    return X;
  };
  if (J + C != P) return diagonalOnly();
  Eigen::MatrixXd M(P, P);
  M << m.reflected, m.fluorescent;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(M);
  if (!lu.isInvertible()) return diagonalOnly();
  // r = (M⁻¹)_top m: the reflectance knots the whole bispectral sample implies.
  const Eigen::MatrixXd knotsFromAll = lu.inverse().topRows(J);
  X = m.reflected * knotsFromAll;
  for (const std::size_t dp : m.diagonalPairs) X.row(static_cast<Eigen::Index>(dp)).setZero();
  return X;
}

namespace {

/// Everything the calibration derives at one leakage.
struct Evaluation {
  double leakage = 0.0;
  PairResponseModel model;
  Eigen::VectorXd scale, scaleVariance;
  double chi2 = 0.0;
  std::size_t used = 0;
};

Evaluation evaluate(const PairSet& pairs, const ReferenceMeasurement& ref, const SampledSpectrum& rho,
                    const NominalBands& nominal, const BandShape& shape) {
  Evaluation e;
  e.leakage = shape.leakage;
  const BandSet bands = nominal(shape);
  e.model = pairResponseModel(pairs, bands);
  const Eigen::VectorXd rhoBar = bandAveraged(pairs, bands, rho);
  const auto P = static_cast<Eigen::Index>(pairs.size());
  e.scale.resize(P);
  e.scaleVariance.resize(P);
  // The diagonal's s from the reference.
  auto diagonalIndexAt = [&](double nm) -> std::optional<std::size_t> {
    for (std::size_t j = 0; j < e.model.diagonalNm.size(); ++j)
      if (std::abs(e.model.diagonalNm[j] - nm) < 1e-6) return j;
    return std::nullopt;
  };
  for (std::size_t j = 0; j < e.model.diagonalPairs.size(); ++j) {
    const auto p = static_cast<Eigen::Index>(e.model.diagonalPairs[j]);
    const double f = rhoBar(static_cast<Eigen::Index>(j)) / pi();
    e.scale(p) = ref.mean(p) / f;
    e.scaleVariance(p) = ref.varianceOfMean(p) / (f * f);
  }
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    if (pairs[p].excitationNm == pairs[p].emissionNm) continue;
    std::optional<std::size_t> j = diagonalIndexAt(pairs[p].excitationNm);
    if (!j) j = diagonalIndexAt(pairs[p].emissionNm);
    if (!j) throw InvalidInput("calibration: pair (" + std::to_string(pairs[p].excitationNm) + ", " + std::to_string(pairs[p].emissionNm) +
                               ") nm has no diagonal pair at either wavelength to take its scale from");
    const auto dp = static_cast<Eigen::Index>(e.model.diagonalPairs[*j]);
    const auto row = static_cast<Eigen::Index>(p);
    const double ratio = e.model.normalisation(row) / e.model.normalisation(dp);
    e.scale(row) = e.scale(dp) * ratio;
    e.scaleVariance(row) = e.scaleVariance(dp) * ratio * ratio;
  }
  // The reference's off-diagonal entries against the crosstalk its own diagonal predicts.
  const Eigen::MatrixXd X = crosstalkMatrix(e.model);
  const Eigen::VectorXd diagonalF = rhoBar / pi();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    if (pairs[p].excitationNm == pairs[p].emissionNm) continue;
    const auto row = static_cast<Eigen::Index>(p);
    const double s = e.scale(row);
    const double c = ref.mean(row) / s;
    const double y = X.row(row).dot(diagonalF);
    const double var = ref.varianceOfMean(row) / (s * s) + 1e-4 * y * y;  // + a 1 % model floor
    if (!std::isfinite(c) || !(var > 0.0)) continue;
    e.chi2 += (c - y) * (c - y) / var;
    ++e.used;
  }
  return e;
}

/// A band shape with its leakage fitted, and the evaluation there.
struct FittedShape {
  BandShape shape;
  Evaluation evaluation;
  [[nodiscard]] double chi2() const { return evaluation.chi2; }
  [[nodiscard]] double sigma() const {
    return evaluation.used > 0 ? std::sqrt(evaluation.chi2 / static_cast<double>(evaluation.used)) : 0.0;
  }
};

/// The leakage of `shape` (its side lobes held) by a log-spaced scan over [1e-7, 0.2], then
/// golden section around the best point.
FittedShape fitLeakage(const PairSet& pairs, const ReferenceMeasurement& reference, const SampledSpectrum& targetReflectance,
                       const NominalBands& nominalBands, BandShape shape) {
  const auto chi2At = [&](double logLeakage) {
    BandShape s = shape;
    s.leakage = std::exp(logLeakage);
    return evaluate(pairs, reference, targetReflectance, nominalBands, s).chi2;
  };
  const double lo = std::log(1e-7), hi = std::log(0.2);
  constexpr int kScan = 41;
  std::vector<double> logs(kScan), chi(kScan);
  std::size_t best = 0;
  for (int k = 0; k < kScan; ++k) {
    logs[static_cast<std::size_t>(k)] = lo + (hi - lo) * k / (kScan - 1);
    chi[static_cast<std::size_t>(k)] = chi2At(logs[static_cast<std::size_t>(k)]);
    if (chi[static_cast<std::size_t>(k)] < chi[best]) best = static_cast<std::size_t>(k);
  }
  const GoldenMinimum refined =
      goldenSectionMinimum(chi2At, logs[best == 0 ? 0 : best - 1], logs[std::min<std::size_t>(best + 1, kScan - 1)], 0.0, 30);
  shape.leakage = std::exp(chi[best] < refined.value ? logs[best] : refined.x);
  return {shape, evaluate(pairs, reference, targetReflectance, nominalBands, shape)};
}

}  // namespace

RadiometricCalibration fitRadiometricCalibration(const PairSet& pairs, const ReferenceMeasurement& reference,
                                                 const SampledSpectrum& targetReflectance, const NominalBands& nominalBands,
                                                 const BandShape& nominal) {
  const auto P = static_cast<Eigen::Index>(pairs.size());
  if (reference.mean.size() != P || reference.varianceOfMean.size() != P)
    throw InvalidInput("calibration: the reference has " + std::to_string(reference.mean.size()) + " means and " +
                       std::to_string(reference.varianceOfMean.size()) + " variances for " + std::to_string(pairs.size()) + " pairs");
  if (targetReflectance.empty()) throw InvalidInput("calibration: the target's reflectance spectrum is empty");
  for (const double v : targetReflectance.values())
    if (!(v > 0.0 && v <= 1.2))
      throw InvalidInput("calibration: the target's reflectance must lie in (0, 1.2], got " + std::to_string(v));
  for (const std::size_t d : pairs.diagonalIndices()) {
    const double m = reference.mean(static_cast<Eigen::Index>(d));
    if (!(m > 0.0) || !std::isfinite(m))
      throw InvalidInput("calibration: the reference's diagonal pair at " + std::to_string(pairs[d].excitationNm) +
                         " nm measured " + std::to_string(m) + " (must be > 0): no light, or the target is not in view");
  }
  // The stated side lobes first; only a reference they leave unexplained searches for others.
  // The floor reaches every pair, the side lobes the pairs 1–4 FWHM off the diagonal, but a
  // floor fitted without side lobes rises to stand in for them: so the search alternates — the
  // side lobes scanned and refined at the current leakage (one evaluation per point), then the
  // leakage fitted at the shape found — until the shape settles (at most 5 rounds).
  FittedShape fit = fitLeakage(pairs, reference, targetReflectance, nominalBands, nominal);
  if (fit.sigma() > kCrosstalkExplainedSigma) {
    const auto chi2Of = [&](const BandShape& shape) {
      return evaluate(pairs, reference, targetReflectance, nominalBands, shape).chi2;
    };
    FittedShape current = fit;
    for (int round = 0; round < 5; ++round) {
      BandShape best = current.shape;
      double bestChi2 = current.chi2();
      for (const double offset : {1.5, 2.0, 2.5, 3.0, 3.5, 4.0})
        for (const double level : {0.002, 0.005, 0.01, 0.02, 0.04, 0.08}) {
          BandShape shape = current.shape;
          shape.sideLobeLevel = level, shape.sideLobeOffsetFwhm = offset;
          if (const double chi2 = chi2Of(shape); chi2 < bestChi2) best = shape, bestChi2 = chi2;
        }
      if (best.sideLobeLevel > 0.0) {
        // Golden section on log(level) about the best point.
        const auto at = [&](double logLevel) {
          BandShape shape = best;
          shape.sideLobeLevel = std::exp(logLevel);
          return chi2Of(shape);
        };
        const GoldenMinimum refined =
            goldenSectionMinimum(at, std::log(best.sideLobeLevel / 2.5), std::log(std::min(0.2, best.sideLobeLevel * 2.5)), 0.0, 20);
        if (refined.value < bestChi2) best.sideLobeLevel = std::exp(refined.x);
      }
      FittedShape next = fitLeakage(pairs, reference, targetReflectance, nominalBands, best);
      const bool settled = next.chi2() >= current.chi2() * (1.0 - 1e-3);
      if (next.chi2() < current.chi2()) current = std::move(next);
      if (settled) break;
    }
    if (current.chi2() < fit.chi2()) fit = std::move(current);
  }
  const Evaluation& e = fit.evaluation;
  const double leakage = fit.shape.leakage;

  RadiometricCalibration cal;
  for (const WavelengthPair& p : pairs.pairs()) cal.excitationNm.push_back(p.excitationNm), cal.emissionNm.push_back(p.emissionNm);
  cal.scale = e.scale;
  cal.scaleVariance = e.scaleVariance;
  cal.diagonalPairs = e.model.diagonalPairs;
  cal.diagonalNm = e.model.diagonalNm;
  cal.crosstalk = jointCrosstalkMatrix(e.model);
  for (std::size_t p = 0; p < pairs.size(); ++p) cal.crosstalkInputs.push_back(p);
  cal.leakage = leakage;
  cal.nominalLeakage = nominal.leakage;
  cal.sideLobeLevel = fit.shape.sideLobeLevel;
  cal.sideLobeOffsetFwhm = fit.shape.sideLobeLevel > 0.0 ? fit.shape.sideLobeOffsetFwhm : 0.0;
  cal.nominalSideLobeLevel = nominal.sideLobeLevel;
  cal.crosstalkPairsUsed = e.used;
  cal.crosstalkResidualSigma = e.used > 0 ? std::sqrt(e.chi2 / static_cast<double>(e.used)) : 0.0;
  return cal;
}

std::optional<std::string> crosstalkWarning(double residualSigma, std::size_t pairsUsed, const std::string& which) {
  if (!(residualSigma > kCrosstalkExplainedSigma)) return std::nullopt;
  return which + ": the reference's off-diagonal entries stand " + formatNumber(residualSigma) + " σ RMS from the crosstalk model over " +
         std::to_string(pairsUsed) +
         " pairs (explained: ≤ 3 σ), so the correction leaves reflected light in the fluorescent entries — the filters' curves differ "
         "from the rig config's [spectral] section (leakage and side lobes were fitted), or light or dark signal reaches the camera "
         "that the darks do not remove (stray light, a warming sensor)";
}

std::size_t correctCrosstalk(const RadiometricCalibration& calibration, std::span<float> values, std::span<float> variances) {
  const auto P = static_cast<std::size_t>(calibration.crosstalk.rows());
  if (values.size() != P || variances.size() != P)
    throw InvalidInput("correctCrosstalk: " + std::to_string(values.size()) + " values and " + std::to_string(variances.size()) +
                       " variances for a calibration of " + std::to_string(P) + " pairs");
  const std::size_t C = calibration.crosstalkInputs.size();
  if (static_cast<Eigen::Index>(C) != calibration.crosstalk.cols())
    throw InvalidInput("correctCrosstalk: the crosstalk has " + std::to_string(calibration.crosstalk.cols()) + " columns but " +
                       std::to_string(C) + " inputs");
  // The inputs as they were measured: corrected entries must not feed later rows.
  std::vector<double> f(C), v(C);
  std::vector<bool> known(C);
  for (std::size_t c = 0; c < C; ++c) {
    f[c] = values[calibration.crosstalkInputs[c]];
    v[c] = variances[calibration.crosstalkInputs[c]];
    known[c] = std::isfinite(f[c]);
  }
  std::size_t uncorrected = 0;
  for (std::size_t p = 0; p < P; ++p) {
    const auto row = static_cast<Eigen::Index>(p);
    double r = 0.0, rv = 0.0;
    bool ok = true, any = false;
    for (std::size_t c = 0; c < C; ++c) {
      const double x = calibration.crosstalk(row, static_cast<Eigen::Index>(c));
      if (x == 0.0) continue;
      any = true;
      if (!known[c]) {
        ok = false;
        break;
      }
      r += x * f[c];
      if (std::isfinite(v[c])) rv += x * x * v[c];
    }
    if (!any) continue;
    if (!ok || !std::isfinite(values[p])) {
      ++uncorrected;
      continue;
    }
    values[p] = static_cast<float>(double{values[p]} - r);
    variances[p] = static_cast<float>(double{variances[p]} + rv);
  }
  return uncorrected;
}

FlatFieldAccumulator::FlatFieldAccumulator(int widthPx, int heightPx)
    : widthPx_(widthPx), heightPx_(heightPx),
      sumWeighted_(static_cast<std::size_t>(widthPx) * static_cast<std::size_t>(heightPx), 0.0),
      sumWeights_(sumWeighted_.size(), 0.0) {
  if (widthPx < 1 || heightPx < 1) throw InvalidInput("FlatFieldAccumulator: the size must be positive");
}

void FlatFieldAccumulator::add(std::size_t pair, std::span<const float> f, std::span<const float> variance) {
  if (f.size() != sumWeighted_.size() || variance.size() != f.size())
    throw InvalidInput("FlatFieldAccumulator: an image of " + std::to_string(f.size()) + " pixels, expected " +
                       std::to_string(sumWeighted_.size()));
  std::vector<float> valid;
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f[i] > 0.0f && std::isfinite(f[i]) && std::isfinite(variance[i])) valid.push_back(f[i]);
  auto known = std::find_if(pairLevel_.begin(), pairLevel_.end(), [&](const auto& l) { return l.first == pair; });
  if (known == pairLevel_.end()) {
    if (valid.size() < 16) return;  // too little of the target lit to set the pair's level
    std::nth_element(valid.begin(), valid.begin() + static_cast<std::ptrdiff_t>(valid.size() / 2), valid.end());
    pairLevel_.emplace_back(pair, double{valid[valid.size() / 2]});
    known = pairLevel_.end() - 1;
  }
  const double median = known->second;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (!(f[i] > 0.0f && std::isfinite(f[i]) && std::isfinite(variance[i]) && variance[i] > 0.0f)) continue;
    const double r = double{f[i]} / median, var = double{variance[i]} / (median * median);
    if (r > 3.0) continue;  // a hot pixel or a reflection: not the target's response
    sumWeighted_[i] += r / var;
    sumWeights_[i] += 1.0 / var;
  }
}

FlatFieldAccumulator::Result FlatFieldAccumulator::result() const {
  Result out;
  out.response.assign(sumWeighted_.size(), 1.0f);
  double sum = 0.0;
  for (std::size_t i = 0; i < sumWeighted_.size(); ++i)
    if (sumWeights_[i] > 0.0) sum += sumWeighted_[i] / sumWeights_[i], ++out.pixels;
  if (out.pixels == 0) return out;
  const double mean = sum / static_cast<double>(out.pixels);
  double ss = 0.0;
  for (std::size_t i = 0; i < sumWeighted_.size(); ++i) {
    if (!(sumWeights_[i] > 0.0)) continue;
    const double r = sumWeighted_[i] / sumWeights_[i] / mean;
    out.response[i] = static_cast<float>(r);
    ss += (r - 1.0) * (r - 1.0);
  }
  out.rms = std::sqrt(ss / static_cast<double>(out.pixels));
  return out;
}

DarkModel fitDarkModel(std::span<const double> exposuresUs, std::span<const std::vector<std::uint16_t>> frames) {
  if (exposuresUs.size() != frames.size() || frames.empty())
    throw InvalidInput("fitDarkModel: " + std::to_string(exposuresUs.size()) + " exposures for " + std::to_string(frames.size()) + " frames");
  const std::size_t n = frames.front().size();
  for (const auto& f : frames)
    if (f.size() != n) throw InvalidInput("fitDarkModel: dark frames of different sizes");
  DarkModel m;
  m.offsetDn.resize(n);
  m.rateDnPerS.resize(n);
  double tMean = 0.0;
  for (const double us : exposuresUs) tMean += us * 1e-6;
  tMean /= static_cast<double>(exposuresUs.size());
  double tVar = 0.0;
  for (const double us : exposuresUs) tVar += (us * 1e-6 - tMean) * (us * 1e-6 - tMean);
  for (std::size_t i = 0; i < n; ++i) {
    double vMean = 0.0;
    for (const auto& f : frames) vMean += f[i];
    vMean /= static_cast<double>(frames.size());
    double cov = 0.0;
    if (tVar > 0.0)
      for (std::size_t k = 0; k < frames.size(); ++k) cov += (exposuresUs[k] * 1e-6 - tMean) * (frames[k][i] - vMean);
    const double rate = tVar > 0.0 ? cov / tVar : 0.0;
    m.rateDnPerS[i] = static_cast<float>(rate);
    m.offsetDn[i] = static_cast<float>(vMean - rate * tMean);
  }
  return m;
}

}  // namespace brrdf
