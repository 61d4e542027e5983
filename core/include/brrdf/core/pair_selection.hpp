// pair_selection.hpp — which k wavelength pairs to measure so that a rank-n PCA basis can be
// recovered from them: the paper's greedy rule, QR column pivoting (Q-DEIM), the same with a
// per-pair time cost, and a random baseline.
//
// The measurement matrix P is the k × n submatrix of the basis B (170 × n) at the chosen rows.
// With iid noise σ on the k measured values, the least-squares coefficients err by σ·P⁺ and the
// reconstructed 170-vector by σ·B P⁺; since B has orthonormal columns ‖B P⁺ e‖ = ‖P⁺ e‖, so
//   noise gain g = ‖P⁺‖_F / √dimension,
// the RMS error over the 170 reconstructed entries per unit RMS noise on the measured ones
// (√(n/k) for a perfectly conditioned P; it grows with cond(P)). For k < n, P has a null space
// and the data cannot determine the basis coefficients: cond is computed over the k singular
// values and the Reconstructor reports the design as underdetermined.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace brrdf {

enum class SelectionMethod {
  kGreedyCondition,  ///< the paper: largest basis entry first, then the pair bringing cond(P) closest to 1
  kQrPivot,          ///< Q-DEIM: column-pivoted QR of Bᵀ, then A-optimal additions beyond n
  kQrPivotTimeCost,  ///< the same, each pivot scored per second of rig time the pair costs
  kRandom,           ///< k distinct pairs uniformly at random: the baseline
};
[[nodiscard]] std::string toString(SelectionMethod method);

struct PairSelection {
  SelectionMethod method = SelectionMethod::kQrPivot;
  std::vector<std::size_t> pairs;  ///< rows of the basis, in the order chosen
  double conditionNumber = 0.0;    ///< cond(P) = σ_max/σ_min over min(k, n) singular values
  double noiseGain = 0.0;          ///< ‖P⁺‖_F / √dimension (see above)
  double costS = 0.0;              ///< Σ cost of the chosen pairs (0 when no cost was given)

  template <class Archive>
  void visitState(Archive& a) {
    a(method, pairs, conditionNumber, noiseGain, costS);
  }
};

/// cond and noise gain of the rows `pairs` of `basis` (dimension × n). +inf for a singular P.
/// Throws InvalidInput for an empty basis, an empty or out-of-range / repeated row set.
[[nodiscard]] PairSelection evaluateSelection(const Eigen::Ref<const Eigen::MatrixXd>& basis,
                                              std::vector<std::size_t> pairs,
                                              SelectionMethod method = SelectionMethod::kQrPivot);

/// The paper's rule. Throws InvalidInput for k = 0 or k > dimension.
[[nodiscard]] PairSelection selectGreedyCondition(const Eigen::Ref<const Eigen::MatrixXd>& basis,
                                                  std::size_t k);

/// Q-DEIM (Drmač & Gugercin 2016): the first min(k, n) pivots of a column-pivoted QR of Bᵀ —
/// each the row of B with the largest component orthogonal to the rows already taken — then, for
/// k > n, greedily the pair that lowers trace((PᵀP)⁻¹) (the noise gain) most.
[[nodiscard]] PairSelection selectQrPivot(const Eigen::Ref<const Eigen::MatrixXd>& basis,
                                          std::size_t k);

/// Q-DEIM with a per-pair rig-time cost (seconds, > 0, one per row of the basis: dim pairs need
/// long exposures, LED and filter changes add settle and wheel time). Pivots maximise the
/// squared residual norm per second, (for k > n) additions the variance reduction per second.
/// Throws InvalidInput for a cost vector of the wrong size or a non-positive / non-finite cost.
[[nodiscard]] PairSelection selectQrPivotWithCost(const Eigen::Ref<const Eigen::MatrixXd>& basis,
                                                  std::size_t k,
                                                  const Eigen::Ref<const Eigen::VectorXd>& costS);

/// k distinct rows uniformly at random (deterministic for a seed).
[[nodiscard]] PairSelection selectRandom(const Eigen::Ref<const Eigen::MatrixXd>& basis,
                                         std::size_t k, std::uint64_t seed);

}  // namespace brrdf
