// pair_selection.cpp — greedy condition rule, Q-DEIM with and without time cost, random.
#include "brrdf/core/pair_selection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "brrdf/core/error.hpp"

namespace brrdf {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void checkBasis(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k, const char* who) {
  if (basis.rows() == 0 || basis.cols() == 0)
    throw InvalidInput(std::string(who) + ": the basis is empty");
  if (!basis.allFinite()) throw InvalidInput(std::string(who) + ": the basis has a non-finite entry");
  if (k == 0 || k > static_cast<std::size_t>(basis.rows()))
    throw InvalidInput(std::string(who) + ": k = " + std::to_string(k) + " pairs requested, must be 1…" +
                       std::to_string(basis.rows()));
}

Eigen::MatrixXd rowsOf(const Eigen::Ref<const Eigen::MatrixXd>& basis, const std::vector<std::size_t>& rows) {
  Eigen::MatrixXd p(static_cast<Eigen::Index>(rows.size()), basis.cols());
  for (std::size_t r = 0; r < rows.size(); ++r) p.row(static_cast<Eigen::Index>(r)) = basis.row(static_cast<Eigen::Index>(rows[r]));
  return p;
}

// cond(P) over min(k, n) singular values; the noise gain ‖P⁺‖_F/√dimension.
void conditionOf(const Eigen::MatrixXd& p, std::size_t dimension, double& cond, double& gain) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(p);
  const Eigen::VectorXd s = svd.singularValues();  // min(k, n), descending
  const double smax = s[0], smin = s[s.size() - 1];
  if (!(smin > smax * 1e-14)) {
    cond = kInf;
    gain = kInf;
    return;
  }
  cond = smax / smin;
  gain = std::sqrt(s.cwiseInverse().squaredNorm() / static_cast<double>(dimension));
}

// For k > n: add, one at a time, the pair with the largest reduction of trace((PᵀP)⁻¹) (per unit
// of cost when a cost is given). trace((M + bbᵀ)⁻¹) = trace(M⁻¹) − bᵀM⁻²b / (1 + bᵀM⁻¹b).
void addAOptimal(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k, const Eigen::VectorXd* costS,
                 std::vector<std::size_t>& chosen) {
  const auto n = basis.cols();
  std::vector<bool> taken(static_cast<std::size_t>(basis.rows()), false);
  for (std::size_t c : chosen) taken[c] = true;
  while (chosen.size() < k) {
    const Eigen::MatrixXd p = rowsOf(basis, chosen);
    // A relative ridge keeps M invertible for a rank-deficient basis; it does not change the
    // ranking of a healthy one.
    Eigen::MatrixXd m = p.transpose() * p;
    m.diagonal().array() += 1e-12 * std::max(m.diagonal().maxCoeff(), 1e-300);
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(m);
    const Eigen::MatrixXd mInv = ldlt.solve(Eigen::MatrixXd::Identity(n, n));
    const Eigen::MatrixXd mInv2 = mInv * mInv;
    double best = -1.0;
    std::size_t bestRow = 0;
    for (Eigen::Index r = 0; r < basis.rows(); ++r) {
      if (taken[static_cast<std::size_t>(r)]) continue;
      const Eigen::VectorXd b = basis.row(r).transpose();
      double gain = b.dot(mInv2 * b) / (1.0 + b.dot(mInv * b));
      if (costS) gain /= (*costS)[r];
      if (gain > best) {
        best = gain;
        bestRow = static_cast<std::size_t>(r);
      }
    }
    chosen.push_back(bestRow);
    taken[bestRow] = true;
  }
}

PairSelection finish(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::vector<std::size_t> chosen,
                     SelectionMethod method, const Eigen::VectorXd* costS) {
  PairSelection s = evaluateSelection(basis, std::move(chosen), method);
  if (costS)
    for (std::size_t r : s.pairs) s.costS += (*costS)[static_cast<Eigen::Index>(r)];
  return s;
}

// Column-pivoted Gram–Schmidt on Bᵀ: each pivot the row of B with the largest part orthogonal to
// the rows taken (divided by its cost when given).
std::vector<std::size_t> qrPivots(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t count,
                                  const Eigen::VectorXd* costS) {
  Eigen::MatrixXd residual = basis.transpose();  // n × dimension
  std::vector<std::size_t> chosen;
  std::vector<bool> taken(static_cast<std::size_t>(basis.rows()), false);
  const double scale = residual.colwise().squaredNorm().maxCoeff();
  for (std::size_t step = 0; step < count; ++step) {
    const Eigen::VectorXd norms = residual.colwise().squaredNorm().transpose();
    double best = -1.0;
    Eigen::Index bestCol = 0;
    for (Eigen::Index c = 0; c < norms.size(); ++c) {
      if (taken[static_cast<std::size_t>(c)]) continue;
      const double score = costS ? norms[c] / (*costS)[c] : norms[c];
      if (score > best) {
        best = score;
        bestCol = c;
      }
    }
    chosen.push_back(static_cast<std::size_t>(bestCol));
    taken[static_cast<std::size_t>(bestCol)] = true;
    const double norm = std::sqrt(norms[bestCol]);
    if (norm <= 1e-12 * std::sqrt(scale)) continue;  // rank exhausted: nothing left to remove
    const Eigen::VectorXd q = residual.col(bestCol) / norm;
    residual -= q * (q.transpose() * residual);
  }
  return chosen;
}

void checkCost(const Eigen::Ref<const Eigen::MatrixXd>& basis, const Eigen::Ref<const Eigen::VectorXd>& costS) {
  if (costS.size() != basis.rows())
    throw InvalidInput("pair selection: " + std::to_string(costS.size()) + " costs for " +
                       std::to_string(basis.rows()) + " pairs");
  for (Eigen::Index i = 0; i < costS.size(); ++i)
    if (!(std::isfinite(costS[i]) && costS[i] > 0.0))
      throw InvalidInput("pair selection: cost of pair " + std::to_string(i) + " must be finite and > 0, got " +
                         std::to_string(costS[i]));
}

}  // namespace

std::string toString(SelectionMethod method) {
  switch (method) {
    case SelectionMethod::kGreedyCondition: return "greedy-cond";
    case SelectionMethod::kQrPivot: return "qr-pivot";
    case SelectionMethod::kQrPivotTimeCost: return "qr-pivot-cost";
    case SelectionMethod::kRandom: return "random";
  }
  return "?";
}

PairSelection evaluateSelection(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::vector<std::size_t> pairs,
                                SelectionMethod method) {
  if (basis.rows() == 0 || basis.cols() == 0) throw InvalidInput("pair selection: the basis is empty");
  if (pairs.empty()) throw InvalidInput("pair selection: no pair selected");
  std::vector<bool> seen(static_cast<std::size_t>(basis.rows()), false);
  for (std::size_t p : pairs) {
    if (p >= static_cast<std::size_t>(basis.rows()))
      throw InvalidInput("pair selection: pair " + std::to_string(p) + " out of range (basis has " +
                         std::to_string(basis.rows()) + " rows)");
    if (seen[p]) throw InvalidInput("pair selection: pair " + std::to_string(p) + " selected twice");
    seen[p] = true;
  }
  PairSelection s;
  s.method = method;
  conditionOf(rowsOf(basis, pairs), static_cast<std::size_t>(basis.rows()), s.conditionNumber, s.noiseGain);
  s.pairs = std::move(pairs);
  return s;
}

PairSelection selectGreedyCondition(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k) {
  checkBasis(basis, k, "greedy selection");
  Eigen::Index r0 = 0, c0 = 0;
  basis.cwiseAbs().maxCoeff(&r0, &c0);
  std::vector<std::size_t> chosen{static_cast<std::size_t>(r0)};
  std::vector<bool> taken(static_cast<std::size_t>(basis.rows()), false);
  taken[static_cast<std::size_t>(r0)] = true;
  const auto dimension = static_cast<std::size_t>(basis.rows());
  while (chosen.size() < k) {
    double bestCond = kInf;
    std::size_t bestRow = dimension;
    for (std::size_t r = 0; r < dimension; ++r) {
      if (taken[r]) continue;
      chosen.push_back(r);
      double cond = 0, gain = 0;
      conditionOf(rowsOf(basis, chosen), dimension, cond, gain);
      chosen.pop_back();
      if (bestRow == dimension || cond < bestCond) {
        bestCond = cond;
        bestRow = r;
      }
    }
    chosen.push_back(bestRow);
    taken[bestRow] = true;
  }
  return finish(basis, std::move(chosen), SelectionMethod::kGreedyCondition, nullptr);
}

PairSelection selectQrPivot(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k) {
  checkBasis(basis, k, "QR selection");
  const auto n = static_cast<std::size_t>(basis.cols());
  std::vector<std::size_t> chosen = qrPivots(basis, std::min(k, n), nullptr);
  addAOptimal(basis, k, nullptr, chosen);
  return finish(basis, std::move(chosen), SelectionMethod::kQrPivot, nullptr);
}

PairSelection selectQrPivotWithCost(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k,
                                    const Eigen::Ref<const Eigen::VectorXd>& costS) {
  checkBasis(basis, k, "cost-aware QR selection");
  checkCost(basis, costS);
  const Eigen::VectorXd cost = costS;
  const auto n = static_cast<std::size_t>(basis.cols());
  std::vector<std::size_t> chosen = qrPivots(basis, std::min(k, n), &cost);
  addAOptimal(basis, k, &cost, chosen);
  return finish(basis, std::move(chosen), SelectionMethod::kQrPivotTimeCost, &cost);
}

PairSelection selectRandom(const Eigen::Ref<const Eigen::MatrixXd>& basis, std::size_t k, std::uint64_t seed) {
  checkBasis(basis, k, "random selection");
  std::vector<std::size_t> all(static_cast<std::size_t>(basis.rows()));
  std::iota(all.begin(), all.end(), std::size_t{0});
  std::mt19937_64 rng(seed);
  for (std::size_t i = 0; i < k; ++i) {
    std::uniform_int_distribution<std::size_t> pick(i, all.size() - 1);
    std::swap(all[i], all[pick(rng)]);
  }
  all.resize(k);
  return finish(basis, std::move(all), SelectionMethod::kRandom, nullptr);
}

}  // namespace brrdf
