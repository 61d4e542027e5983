// pca.cpp — streaming covariance, eigen-decomposition, saturation.
#include "brrdf/core/pca.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>

#include "brrdf/core/error.hpp"

namespace brrdf {

// --- Saturation ----------------------------------------------------------------------------

Saturation::Saturation(double scale) : scale_(scale) {
  if (!(std::isfinite(scale) && scale > 0.0))
    throw InvalidInput("saturation: scale must be finite and > 0, got " + std::to_string(scale));
}

Saturation Saturation::identity() { return Saturation(); }

double Saturation::forward(double x) const {
  if (isIdentity()) return x;
  // g⁻¹(y) = sign(y)(√(1+4|y|) − 1)/2, written as 2|y|/(√(1+4|y|) + 1) to keep full relative
  // precision for |y| ≪ 1 (no cancellation).
  const double y = std::abs(x) / scale_;
  const double u = 2.0 * y / (std::sqrt(1.0 + 4.0 * y) + 1.0);
  return std::copysign(scale_ * u, x);
}

double Saturation::inverse(double xt) const {
  if (isIdentity()) return xt;
  const double u = std::abs(xt) / scale_;
  return std::copysign(scale_ * (u * u + u), xt);
}

double Saturation::derivative(double x) const {
  if (isIdentity()) return 1.0;
  // dx/dx̃ = 2|u| + 1 with u = x̃/s, so dx̃/dx = 1/(2|u| + 1).
  const double u = std::abs(forward(x)) / scale_;
  return 1.0 / (2.0 * u + 1.0);
}

Eigen::VectorXd Saturation::forward(const Eigen::Ref<const Eigen::VectorXd>& x) const {
  Eigen::VectorXd out(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) out[i] = forward(x[i]);
  return out;
}

Eigen::VectorXd Saturation::inverse(const Eigen::Ref<const Eigen::VectorXd>& xt) const {
  Eigen::VectorXd out(xt.size());
  for (Eigen::Index i = 0; i < xt.size(); ++i) out[i] = inverse(xt[i]);
  return out;
}

double saturationScaleFor(std::vector<double> values, double quantile) {
  if (!(quantile >= 0.0 && quantile <= 1.0))
    throw InvalidInput("saturation scale: quantile must lie in [0, 1], got " + std::to_string(quantile));
  std::erase_if(values, [](double v) { return !(std::isfinite(v) && v > 0.0); });
  if (values.empty())
    throw InvalidInput("saturation scale: no finite positive value to take the scale from");
  const auto at = static_cast<std::size_t>(std::llround(quantile * static_cast<double>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(at), values.end());
  return values[at];
}

// --- CovarianceAccumulator -----------------------------------------------------------------

CovarianceAccumulator::CovarianceAccumulator(std::size_t dimension) : dimension_(dimension) {
  if (dimension == 0) throw InvalidInput("covariance: dimension must be > 0");
  const auto d = static_cast<Eigen::Index>(dimension);
  pending_.resize(d, static_cast<Eigen::Index>(kBlock));
  pendingWeight_.resize(kBlock);
  mean_ = Eigen::VectorXd::Zero(d);
  scatter_ = Eigen::MatrixXd::Zero(d, d);
}

void CovarianceAccumulator::add(const Eigen::Ref<const Eigen::VectorXd>& sample, double weight) {
  if (static_cast<std::size_t>(sample.size()) != dimension_)
    throw InvalidInput("covariance: sample has " + std::to_string(sample.size()) +
                       " entries, the accumulator " + std::to_string(dimension_));
  if (!(std::isfinite(weight) && weight >= 0.0))
    throw InvalidInput("covariance: weight must be finite and ≥ 0, got " + std::to_string(weight));
  if (!sample.allFinite()) {
    Eigen::Index bad = 0;
    while (std::isfinite(sample[bad])) ++bad;
    throw InvalidInput("covariance: sample entry " + std::to_string(bad) + " is not finite");
  }
  if (weight == 0.0) return;
  pending_.col(static_cast<Eigen::Index>(pendingCount_)) = sample;
  pendingWeight_[pendingCount_] = weight;
  if (++pendingCount_ == kBlock) flush();
}

void CovarianceAccumulator::flush() const {
  if (pendingCount_ == 0) return;
  const auto m = static_cast<Eigen::Index>(pendingCount_);
  const auto block = pending_.leftCols(m);
  const Eigen::Map<const Eigen::VectorXd> w(pendingWeight_.data(), m);
  const double blockWeight = w.sum();
  const Eigen::VectorXd blockMean = block * w / blockWeight;
  // Centred on the block's own mean: the product sees deviations only, so a large common offset
  // costs no precision (the two-pass property).
  Eigen::MatrixXd centred = block.colwise() - blockMean;
  const Eigen::MatrixXd weighted = centred * w.cwiseSqrt().asDiagonal();
  Eigen::MatrixXd blockScatter = Eigen::MatrixXd::Zero(mean_.size(), mean_.size());
  blockScatter.selfadjointView<Eigen::Lower>().rankUpdate(weighted);
  blockScatter.triangularView<Eigen::StrictlyUpper>() = blockScatter.transpose();
  sumSquaredNorm_ += (block.colwise().squaredNorm().transpose().array() * w.array()).sum();

  // Chan et al.: merge (weight_, mean_, scatter_) with the block's.
  const double total = weight_ + blockWeight;
  const Eigen::VectorXd delta = blockMean - mean_;
  scatter_ += blockScatter + (weight_ * blockWeight / total) * (delta * delta.transpose());
  mean_ += delta * (blockWeight / total);
  weight_ = total;
  count_ += pendingCount_;
  pendingCount_ = 0;
}

void CovarianceAccumulator::merge(const CovarianceAccumulator& other) {
  if (other.dimension_ != dimension_)
    throw InvalidInput("covariance: cannot merge dimension " + std::to_string(other.dimension_) +
                       " into " + std::to_string(dimension_));
  flush();
  other.flush();
  if (other.weight_ == 0.0) return;
  const double total = weight_ + other.weight_;
  const Eigen::VectorXd delta = other.mean_ - mean_;
  scatter_ += other.scatter_ + (weight_ * other.weight_ / total) * (delta * delta.transpose());
  mean_ += delta * (other.weight_ / total);
  weight_ = total;
  count_ += other.count_;
  sumSquaredNorm_ += other.sumSquaredNorm_;
}

std::size_t CovarianceAccumulator::sampleCount() const { return count_ + pendingCount_; }

double CovarianceAccumulator::weightSum() const {
  flush();
  return weight_;
}

Eigen::VectorXd CovarianceAccumulator::mean() const {
  flush();
  return mean_;
}

Eigen::MatrixXd CovarianceAccumulator::covariance() const {
  flush();
  if (weight_ == 0.0) throw InvalidInput("covariance: no sample has been added");
  return scatter_ / weight_;
}

double CovarianceAccumulator::meanSquaredNorm() const {
  flush();
  if (weight_ == 0.0) throw InvalidInput("covariance: no sample has been added");
  return sumSquaredNorm_ / weight_;
}

// --- PcaModel ------------------------------------------------------------------------------

Eigen::MatrixXd PcaModel::basis(std::size_t n) const {
  if (n > dimension())
    throw InvalidInput("pca: " + std::to_string(n) + " components requested of " +
                       std::to_string(dimension()));
  return components.leftCols(static_cast<Eigen::Index>(n));
}

double PcaModel::residualEnergy(std::size_t n) const {
  if (n > dimension())
    throw InvalidInput("pca: residual energy of " + std::to_string(n) + " components requested, dimension " +
                       std::to_string(dimension()));
  const double total = eigenvalues.sum();
  if (!(total > 0.0)) return 0.0;
  const double rest = eigenvalues.tail(eigenvalues.size() - static_cast<Eigen::Index>(n)).sum();
  return rest / total;
}

std::vector<double> PcaModel::residualEnergySpectrum() const {
  std::vector<double> out(dimension() + 1);
  const double total = eigenvalues.sum();
  double rest = total;
  for (std::size_t n = 0; n <= dimension(); ++n) {
    out[n] = total > 0.0 ? std::max(rest, 0.0) / total : 0.0;
    if (n < dimension()) rest -= eigenvalues[static_cast<Eigen::Index>(n)];
  }
  return out;
}

std::size_t PcaModel::componentsFor(double targetResidual) const {
  const std::vector<double> spectrum = residualEnergySpectrum();
  for (std::size_t n = 0; n < spectrum.size(); ++n)
    if (spectrum[n] <= targetResidual) return n;
  return dimension();
}

PcaModel computePca(const CovarianceAccumulator& data) {
  if (data.sampleCount() < 2)
    throw InvalidInput("pca: needs at least 2 samples, has " + std::to_string(data.sampleCount()));
  const Eigen::MatrixXd cov = data.covariance();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(cov);
  if (solver.info() != Eigen::Success) throw InvalidInput("pca: the eigensolver did not converge");
  PcaModel model;
  model.mean = data.mean();
  model.meanSquaredNorm = data.meanSquaredNorm();
  model.sampleCount = data.sampleCount();
  // Eigen sorts ascending; the model lists descending.
  model.eigenvalues = solver.eigenvalues().reverse().cwiseMax(0.0);
  model.components = solver.eigenvectors().rowwise().reverse();
  // A sign convention so bases from different data compare: the largest entry positive.
  for (Eigen::Index c = 0; c < model.components.cols(); ++c) {
    Eigen::Index at = 0;
    model.components.col(c).cwiseAbs().maxCoeff(&at);
    if (model.components(at, c) < 0.0) model.components.col(c) *= -1.0;
  }
  return model;
}

}  // namespace brrdf
