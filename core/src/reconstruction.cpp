// reconstruction.cpp — the paper's P⁺ estimator and ours (weighted MAP), with diagnostics.
#include "brrdf/core/reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "brrdf/core/error.hpp"

namespace brrdf {

std::string toString(ReconstructionStatus status) {
  switch (status) {
    case ReconstructionStatus::kStable: return "stable";
    case ReconstructionStatus::kUnderdetermined: return "underdetermined";
    case ReconstructionStatus::kIllConditioned: return "ill-conditioned";
    case ReconstructionStatus::kModelMismatch: return "model-mismatch";
  }
  return "?";
}

Reconstructor::Reconstructor(const PcaModel& model, Saturation saturation, std::vector<std::size_t> pairs,
                             ReconstructionOptions options)
    : saturation_(saturation), pairs_(std::move(pairs)), options_(options) {
  const std::size_t dimension = model.dimension();
  if (options_.rank == 0 || options_.rank > dimension)
    throw InvalidInput("reconstruction: rank " + std::to_string(options_.rank) + " must be 1…" +
                       std::to_string(dimension));
  const auto n = static_cast<Eigen::Index>(options_.rank);
  const auto k = static_cast<Eigen::Index>(pairs_.size());
  basis_ = model.basis(options_.rank);
  mean_ = model.mean;
  // evaluateSelection checks the pair list (empty, out of range, repeated) and gives cond/gain.
  const PairSelection design = evaluateSelection(basis_, pairs_);
  diagnostics_.conditionNumber = design.conditionNumber;
  diagnostics_.noiseGain = design.noiseGain;
  diagnostics_.truncationEnergy = model.eigenvalues.tail(model.eigenvalues.size() - n).sum();

  measuredBasis_.resize(k, n);
  measuredMean_.resize(k);
  truncationVariance_.resize(k);
  const Eigen::Index rest = static_cast<Eigen::Index>(dimension) - n;
  for (Eigen::Index j = 0; j < k; ++j) {
    const auto row = static_cast<Eigen::Index>(pairs_[static_cast<std::size_t>(j)]);
    measuredBasis_.row(j) = basis_.row(row);
    measuredMean_[j] = mean_[row];
    truncationVariance_[j] =
        rest > 0 ? (model.components.row(row).tail(rest).array().square() *
                    model.eigenvalues.tail(rest).transpose().array())
                       .sum()
                 : 0.0;
  }
  // The prior: λ_i per component; a floor keeps zero-variance components finite (they are
  // then pinned at the mean, which is what the data said about them).
  const double floor = std::max(model.eigenvalues[0], 1e-300) * 1e-14;
  priorPrecision_ = model.eigenvalues.head(n).cwiseMax(floor).cwiseInverse();
  pseudoInverse_ = measuredBasis_.completeOrthogonalDecomposition().pseudoInverse();

  std::ostringstream why;
  if (pairs_.size() < options_.rank) {
    diagnostics_.status = ReconstructionStatus::kUnderdetermined;
    why << pairs_.size() << " measured pairs cannot determine " << options_.rank << " basis components";
  } else if (!(diagnostics_.conditionNumber <= options_.maxConditionNumber)) {
    diagnostics_.status = ReconstructionStatus::kIllConditioned;
    why << "cond(P) = " << diagnostics_.conditionNumber << " exceeds " << options_.maxConditionNumber;
  } else if (!(diagnostics_.noiseGain <= options_.maxNoiseGain)) {
    diagnostics_.status = ReconstructionStatus::kIllConditioned;
    why << "noise gain " << diagnostics_.noiseGain << " exceeds " << options_.maxNoiseGain;
  }
  diagnostics_.reason = why.str();
}

ReconstructedSample Reconstructor::reconstruct(const Eigen::Ref<const Eigen::VectorXd>& measured,
                                               const Eigen::Ref<const Eigen::VectorXd>& variances) const {
  const auto k = static_cast<Eigen::Index>(pairs_.size());
  if (measured.size() != k)
    throw InvalidInput("reconstruction: " + std::to_string(measured.size()) + " measured values for " +
                       std::to_string(k) + " pairs");
  if (variances.size() != 0 && variances.size() != k)
    throw InvalidInput("reconstruction: " + std::to_string(variances.size()) + " variances for " +
                       std::to_string(k) + " pairs");
  if (!measured.allFinite()) throw InvalidInput("reconstruction: a measured value is not finite");
  if (variances.size() != 0 && !(variances.array() >= 0.0).all())
    throw InvalidInput("reconstruction: variances must be ≥ 0 and finite (infinite: leave the pair out)");

  const Eigen::VectorXd residual = saturation_.forward(measured) - measuredMean_;
  ReconstructedSample out;
  Eigen::VectorXd coefficients;
  if (!options_.regularized) {
    coefficients = pseudoInverse_ * residual;
  } else {
    Eigen::VectorXd weight(k);
    for (Eigen::Index j = 0; j < k; ++j) {
      const double slope = saturation_.derivative(measured[j]);
      const double v = variances.size() ? variances[j] * slope * slope : 0.0;
      // A pair with neither noise nor truncation would get infinite weight; a relative floor
      // keeps the system finite without changing any realistic weighting.
      weight[j] = 1.0 / std::max(v + truncationVariance_[j], 1e-300 + 1e-18 * residual.squaredNorm());
    }
    Eigen::MatrixXd normal = measuredBasis_.transpose() * weight.asDiagonal() * measuredBasis_;
    normal.diagonal() += priorPrecision_;
    const Eigen::LLT<Eigen::MatrixXd> llt(normal);
    coefficients = llt.solve(measuredBasis_.transpose() * weight.asDiagonal() * residual);
    const Eigen::VectorXd fitResidual = measuredBasis_ * coefficients - residual;
    out.chi2 = (fitResidual.array().square() * weight.array()).sum();
    out.degreesOfFreedom = pairs_.size() > options_.rank ? pairs_.size() - options_.rank : 0;
    const auto n = normal.rows();
    out.predictedErrorEnergy =
        llt.solve(Eigen::MatrixXd::Identity(n, n)).trace() + diagnostics_.truncationEnergy;
  }
  out.values = saturation_.inverse(mean_ + basis_ * coefficients);
  return out;
}

ReconstructionStatus Reconstructor::assessBatch(const std::vector<ReconstructedSample>& samples,
                                                double* medianChi2PerDof) const {
  std::vector<double> ratios;
  ratios.reserve(samples.size());
  for (const ReconstructedSample& s : samples)
    if (s.degreesOfFreedom > 0) ratios.push_back(s.chi2 / static_cast<double>(s.degreesOfFreedom));
  double median = 0.0;
  if (!ratios.empty()) {
    const auto mid = ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2);
    std::nth_element(ratios.begin(), mid, ratios.end());
    median = *mid;
  }
  if (medianChi2PerDof) *medianChi2PerDof = median;
  if (diagnostics_.status != ReconstructionStatus::kStable) return diagnostics_.status;
  if (!ratios.empty() && median > options_.maxChi2PerDof) return ReconstructionStatus::kModelMismatch;
  return ReconstructionStatus::kStable;
}

}  // namespace brrdf
