// pca.hpp — principal components of bispectral samples: streaming covariance, the symmetric
// eigen-decomposition, the residual-energy spectrum and the paper's saturation function.
//
// A bispectral sample is the 170-vector of one direction pair (a pixel or a bin): the entry of
// every wavelength pair of the PairSet. The paper (§5) stacks all samples of the basis angles into
// F and takes its SVD; here the samples stream through a CovarianceAccumulator (double, blocked
// Welford/Chan updates — the N×170 matrix is never formed) and the basis comes from the 170×170
// covariance by a symmetric eigensolver, which gives the same vectors at a fraction of the memory.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/state_archive.hpp"

namespace brrdf {

/// The paper's saturation (Fig. 8), applied at a data scale s > 0:
///     x = s·g(x̃/s),   g(u) = sign(u)(u² + |u|),
/// so sat(x) = x̃ = s·g⁻¹(x/s), g⁻¹(y) = sign(y)(√(1 + 4|y|) − 1)/2. It is the identity to first
/// order for |x| ≪ s and grows like √(s|x|) for |x| ≫ s: values far above the scale (the
/// specular highlight) are compressed, so a least-squares PCA no longer spends its first
/// components on them. The scale is a property of the data, not a constant: choose it per
/// material (saturationScaleFor) at the level of the non-specular signal. `identity()` is the
/// standard, unsaturated PCA.
class Saturation {
public:
  /// Throws InvalidInput unless scale is finite and > 0.
  explicit Saturation(double scale);
  [[nodiscard]] static Saturation identity();

  [[nodiscard]] double forward(double x) const;     ///< x → x̃
  [[nodiscard]] double inverse(double xt) const;    ///< x̃ → x
  /// dx̃/dx at x: propagates a variance into the saturated domain, var(x̃) ≈ sat'(x)² var(x).
  [[nodiscard]] double derivative(double x) const;
  [[nodiscard]] Eigen::VectorXd forward(const Eigen::Ref<const Eigen::VectorXd>& x) const;
  [[nodiscard]] Eigen::VectorXd inverse(const Eigen::Ref<const Eigen::VectorXd>& xt) const;

  [[nodiscard]] bool isIdentity() const { return scale_ == 0.0; }
  [[nodiscard]] double scale() const { return scale_; }  ///< 0 for the identity

  template <class Archive>
  void visitState(Archive& a) {
    a(scale_);
    if constexpr (Archive::kReading)
      if (!(scale_ == 0.0 || (std::isfinite(scale_) && scale_ > 0.0)))
        throw InvalidInput("checkpoint: a saturation scale of " + std::to_string(scale_));
  }

private:
  friend class StateReader;
  Saturation() = default;
  double scale_ = 0.0;
};

/// The data scale for Saturation: the `quantile` (0…1) of the values given, which the caller
/// draws from the non-specular signal of the material (e.g. every sample's mean diagonal
/// entry). With the median, half the body lies in the linear part and the highlight, orders
/// of magnitude above, is compressed. Non-finite and non-positive values are ignored; throws
/// InvalidInput when none is left or the quantile is outside [0, 1].
[[nodiscard]] double saturationScaleFor(std::vector<double> values, double quantile = 0.5);

/// Streaming weighted mean and covariance of fixed-dimension samples, in double. Samples are
/// buffered in blocks of kBlock, each block reduced by a centred matrix product and merged with
/// Chan's parallel update, so accuracy is that of a two-pass algorithm and memory is
/// O(dimension² + kBlock·dimension) whatever the number of samples.
class CovarianceAccumulator {
public:
  static constexpr std::size_t kBlock = 256;

  /// Throws InvalidInput for dimension 0.
  explicit CovarianceAccumulator(std::size_t dimension);

  /// Adds one sample with weight ≥ 0 (0 adds nothing). Throws InvalidInput on a size mismatch,
  /// a non-finite entry or a negative / non-finite weight, leaving the accumulator unchanged.
  void add(const Eigen::Ref<const Eigen::VectorXd>& sample, double weight = 1.0);
  /// Adds everything `other` holds (same dimension, else InvalidInput).
  void merge(const CovarianceAccumulator& other);

  [[nodiscard]] std::size_t dimension() const { return dimension_; }
  [[nodiscard]] std::size_t sampleCount() const;  ///< samples with weight > 0
  [[nodiscard]] double weightSum() const;
  [[nodiscard]] Eigen::VectorXd mean() const;
  /// Weighted population covariance Σ w (x − x̄)(x − x̄)ᵀ / Σ w. Throws InvalidInput if empty.
  [[nodiscard]] Eigen::MatrixXd covariance() const;
  /// Weighted mean of ‖x‖²: the energy residual fractions are relative to.
  [[nodiscard]] double meanSquaredNorm() const;

  /// For a resume checkpoint: the totals and the samples still pending as they are (flushing them
  /// first would change the rounding of every later result).
  template <class Archive>
  void visitState(Archive& a) {
    std::uint64_t dimension = dimension_, pending = pendingCount_, count = count_;
    a(dimension, pending, weight_, count, mean_, scatter_, sumSquaredNorm_);
    Eigen::MatrixXd block = pending_.leftCols(static_cast<Eigen::Index>(pendingCount_));
    std::vector<double> blockWeights(pendingWeight_.begin(), pendingWeight_.begin() + static_cast<std::ptrdiff_t>(pendingCount_));
    a(block, blockWeights);
    if constexpr (Archive::kReading) {
      const auto d = static_cast<Eigen::Index>(dimension);
      if (dimension == 0 || pending > kBlock || block.rows() != d || block.cols() != static_cast<Eigen::Index>(pending) ||
          blockWeights.size() != pending || mean_.size() != d || scatter_.rows() != d || scatter_.cols() != d)
        throw InvalidInput("checkpoint: a covariance accumulator of inconsistent shape");
      // The totals as add() leaves them: samples counted exactly when weight was added, every
      // pending weight positive, every number finite — else a later covariance() would call an
      // accumulator with samples empty, or divide by a weight the samples never had.
      const bool pendingWeightsValid = std::all_of(blockWeights.begin(), blockWeights.end(),
                                                   [](double w) { return std::isfinite(w) && w > 0.0; });
      if (!std::isfinite(weight_) || weight_ < 0.0 || (count == 0) != (weight_ == 0.0) || !pendingWeightsValid ||
          !std::isfinite(sumSquaredNorm_) || sumSquaredNorm_ < 0.0 || !mean_.allFinite() || !scatter_.allFinite() ||
          !block.allFinite())
        throw InvalidInput("checkpoint: a covariance accumulator whose totals no sequence of samples gives");
      dimension_ = dimension, pendingCount_ = pending, count_ = count;
      pending_.setZero(static_cast<Eigen::Index>(dimension_), static_cast<Eigen::Index>(kBlock));
      pending_.leftCols(block.cols()) = block;
      pendingWeight_.assign(kBlock, 0.0);
      std::copy(blockWeights.begin(), blockWeights.end(), pendingWeight_.begin());
    }
  }

private:
  friend class StateReader;
  CovarianceAccumulator() : dimension_(0) {}
  void flush() const;  // reduces the pending block into the totals

  std::size_t dimension_;
  mutable Eigen::MatrixXd pending_;       // dimension × kBlock, column-major samples
  mutable std::vector<double> pendingWeight_;
  mutable std::size_t pendingCount_ = 0;
  mutable double weight_ = 0.0;
  mutable std::size_t count_ = 0;
  mutable Eigen::VectorXd mean_;
  mutable Eigen::MatrixXd scatter_;       // Σ w (x − x̄)(x − x̄)ᵀ
  mutable double sumSquaredNorm_ = 0.0;   // Σ w ‖x‖²
};

/// A PCA basis: mean, components (columns, by descending variance) and their variances.
struct PcaModel {
  Eigen::VectorXd mean;
  Eigen::VectorXd eigenvalues;   ///< descending, clamped at ≥ 0
  Eigen::MatrixXd components;    ///< dimension × dimension, orthonormal columns
  double meanSquaredNorm = 0.0;  ///< E‖x‖² of the data (for energies relative to the signal)
  std::size_t sampleCount = 0;

  [[nodiscard]] std::size_t dimension() const { return static_cast<std::size_t>(mean.size()); }
  /// The first n components (dimension × n). Throws InvalidInput for n > dimension.
  [[nodiscard]] Eigen::MatrixXd basis(std::size_t n) const;
  /// The fraction of the data's variance about the mean that n components miss:
  ///   Σ_{i ≥ n} λ_i / Σ_i λ_i,
  /// the residual energy "as determined by the SVD" of the mean-subtracted F (paper Fig. 6):
  /// the error of a same-angle reconstruction from all 170 values. (Relative to E‖x‖² instead,
  /// the mean alone leaves < 0.1 % for every material here, which says nothing.) 0 when the
  /// data has no variance.
  [[nodiscard]] double residualEnergy(std::size_t n) const;
  /// residualEnergy(n) for n = 0 … dimension.
  [[nodiscard]] std::vector<double> residualEnergySpectrum() const;
  /// The least n with residualEnergy(n) ≤ target (dimension if none).
  [[nodiscard]] std::size_t componentsFor(double targetResidual) const;

  template <class Archive>
  void visitState(Archive& a) {
    a(mean, eigenvalues, components, meanSquaredNorm, sampleCount);
    if constexpr (Archive::kReading)
      if (eigenvalues.size() != mean.size() || components.rows() != mean.size() || components.cols() != mean.size())
        throw InvalidInput("checkpoint: a PCA model of inconsistent shape");
  }
};

/// The eigen-decomposition of the accumulator's covariance (Eigen's SelfAdjointEigenSolver).
/// Throws InvalidInput when the accumulator holds fewer than 2 samples.
[[nodiscard]] PcaModel computePca(const CovarianceAccumulator& data);

}  // namespace brrdf
