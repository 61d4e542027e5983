// reconstruction.hpp — the full bispectral sample from k measured pairs, f ≈ B P⁺ (f′ − f̄) + f̄
// (paper eq. 8), in the saturated domain, with the stability diagnostics a run engine acts on.
//
// Two estimators share one class:
//  * the paper's: unweighted least squares through the pseudo-inverse P⁺ (minimum norm for
//    k < n), no regularization;
//  * ours: the noise-weighted, regularized (maximum a posteriori) estimate
//        c = (Pᵀ W P + Λ⁻¹)⁻¹ Pᵀ W (f̃′ − f̃̄′),   W = diag(1 / (v_j + τ_j)),
//    with v_j the measured variance of pair j carried into the saturated domain, τ_j the
//    variance the components beyond n leave at pair j (Σ_{i≥n} λ_i B_ji²) and Λ the eigenvalues
//    of the n components as the prior. It cannot blow up (the prior bounds it), and its posterior
//    covariance (PᵀWP + Λ⁻¹)⁻¹ predicts its error. χ² of the fit at the measured pairs tells
//    whether the basis describes this angle at all (model mismatch), which no condition number
//    can: that is what catches a material whose spectra change with angle.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/pair_selection.hpp"
#include "brrdf/core/pca.hpp"

namespace brrdf {

/// What a run engine does with a reconstruction. Anything but kStable means: do not store the
/// result as if it were measured — measure more pairs (kUnderdetermined, kIllConditioned) or
/// measure the angle fully / add it to the basis (kModelMismatch).
enum class ReconstructionStatus {
  kStable,
  kUnderdetermined,  ///< fewer measured pairs than basis components
  kIllConditioned,   ///< cond(P) or the noise gain above its limit: noise would dominate
  kModelMismatch,    ///< the measured pairs disagree with the basis beyond their noise
};
[[nodiscard]] std::string toString(ReconstructionStatus status);

struct ReconstructionOptions {
  std::size_t rank = 5;           ///< basis components used (n)
  bool regularized = true;        ///< ours (weighted MAP); false: the paper's unweighted P⁺
  double maxConditionNumber = 50.0;
  double maxNoiseGain = 2.0;      ///< pair_selection.hpp defines the gain
  double maxChi2PerDof = 4.0;     ///< median χ²/dof above this over a batch: model mismatch
};

/// The design's diagnostics, known before any data: from the basis and the pairs alone.
struct ReconstructionDiagnostics {
  ReconstructionStatus status = ReconstructionStatus::kStable;
  std::string reason;              ///< why, in words, when not stable
  double conditionNumber = 0.0;
  double noiseGain = 0.0;
  double truncationEnergy = 0.0;   ///< Σ_{i≥n} λ_i: the error floor of rank n (saturated domain)
};

/// One reconstructed sample.
struct ReconstructedSample {
  Eigen::VectorXd values;          ///< all dimension() entries, in the data domain
  double chi2 = 0.0;               ///< Σ w_j residual_j² at the measured pairs (regularized only)
  std::size_t degreesOfFreedom = 0;  ///< k − n when k > n, else 0 (regularized only)
  /// Predicted E‖x̃ − x̃_true‖² in the saturated domain: trace of the posterior covariance plus
  /// the truncation energy (regularized only; 0 otherwise).
  double predictedErrorEnergy = 0.0;
};

class Reconstructor {
public:
  /// Throws InvalidInput for rank 0 or > the model's dimension, an empty / out-of-range pair
  /// list or repeated pairs. An unstable design is not an error: diagnostics() says so.
  Reconstructor(const PcaModel& model, Saturation saturation, std::vector<std::size_t> pairs,
                ReconstructionOptions options);

  [[nodiscard]] const ReconstructionDiagnostics& diagnostics() const { return diagnostics_; }
  [[nodiscard]] const std::vector<std::size_t>& pairs() const { return pairs_; }
  [[nodiscard]] const ReconstructionOptions& options() const { return options_; }
  [[nodiscard]] std::size_t dimension() const { return static_cast<std::size_t>(mean_.size()); }

  /// measured: the k values of pairs() in the data domain; variances: theirs (empty = all equal,
  /// which the regularized estimator takes as the truncation variance alone). An infinite
  /// variance — a clipped pixel, whose value is only a lower bound — gives that pair weight 0
  /// (the paper's P⁺ ignores variances). Throws InvalidInput on a size mismatch, a non-finite
  /// measured value or a negative / NaN variance.
  [[nodiscard]] ReconstructedSample reconstruct(const Eigen::Ref<const Eigen::VectorXd>& measured,
                                                const Eigen::Ref<const Eigen::VectorXd>& variances) const;

  /// The status of a batch of samples (e.g. every pixel of an angle): the design's status, or
  /// kModelMismatch when the median χ²/dof exceeds the limit. medianChi2PerDof gets the median.
  [[nodiscard]] ReconstructionStatus assessBatch(const std::vector<ReconstructedSample>& samples,
                                                 double* medianChi2PerDof = nullptr) const;

private:
  Saturation saturation_;
  std::vector<std::size_t> pairs_;
  ReconstructionOptions options_;
  ReconstructionDiagnostics diagnostics_;
  Eigen::VectorXd mean_;           // saturated-domain mean, all entries
  Eigen::MatrixXd basis_;          // dimension × n
  Eigen::MatrixXd measuredBasis_;  // P: k × n
  Eigen::VectorXd measuredMean_;   // mean at the measured pairs
  Eigen::VectorXd priorPrecision_; // 1/λ_i, i < n
  Eigen::VectorXd truncationVariance_;  // τ_j at the measured pairs
  Eigen::MatrixXd pseudoInverse_;  // P⁺ (n × k), the paper's estimator
};

}  // namespace brrdf
