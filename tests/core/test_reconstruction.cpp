// test_reconstruction.cpp — wavelength-pair selection and the reconstruction of a full bispectral
// sample from k measured pairs (paper §5, eq. 8), with its stability diagnostics.
//
// Expectations come from the mathematics: designs with a known best choice, an independent SVD
// of P, closed-form noise gains, synthetic data with a known model, Monte-Carlo error energies.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include <Eigen/Dense>

#include "brrdf/core/error.hpp"
#include "brrdf/core/pair_selection.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/reconstruction.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

constexpr std::size_t kDim = 170;
constexpr Eigen::Index kDimI = static_cast<Eigen::Index>(kDim);

Eigen::MatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd g(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) g(i, j) = normal(rng);
  return g;
}

/// Full orthonormal Q of the QR of g: its first columns span g's first columns.
Eigen::MatrixXd fullQ(const Eigen::MatrixXd& g) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  return qr.householderQ() * Eigen::MatrixXd::Identity(g.rows(), g.rows());
}

Eigen::MatrixXd randomOrthonormal(Eigen::Index dim, Eigen::Index r, std::mt19937_64& rng) {
  return fullQ(gaussian(dim, r, rng)).leftCols(r);
}

/// cond and noise gain of rows `pairs` of `basis`, from an independent JacobiSVD.
struct Design {
  double cond = 0.0;
  double gain = 0.0;
};
Design svdDesign(const Eigen::MatrixXd& basis, const std::vector<std::size_t>& pairs) {
  Eigen::MatrixXd p(static_cast<Eigen::Index>(pairs.size()), basis.cols());
  for (std::size_t i = 0; i < pairs.size(); ++i)
    p.row(static_cast<Eigen::Index>(i)) = basis.row(static_cast<Eigen::Index>(pairs[i]));
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(p);
  const Eigen::VectorXd sv = svd.singularValues();  // min(k, n), descending
  Design d;
  const double smin = sv(sv.size() - 1);
  d.cond = smin > 0.0 ? sv(0) / smin : std::numeric_limits<double>::infinity();
  double inv2 = 0.0;
  for (Eigen::Index i = 0; i < sv.size(); ++i) inv2 += 1.0 / (sv(i) * sv(i));
  d.gain = std::sqrt(inv2) / std::sqrt(static_cast<double>(basis.rows()));
  return d;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::set<std::size_t> asSet(const std::vector<std::size_t>& v) { return {v.begin(), v.end()}; }

void requireValidPairs(const PairSelection& sel, std::size_t k, std::size_t dim) {
  REQUIRE(sel.pairs.size() == k);
  REQUIRE(asSet(sel.pairs).size() == k);
  for (std::size_t p : sel.pairs) REQUIRE(p < dim);
}

/// A basis (dim × n, orthonormal columns) with prescribed rows: `rows[i]` = `values[i]`·e_{cols[i]}
/// (each listed row a scaled unit vector), the remainder of each column spread as random noise
/// over the other rows. Columns stay orthonormal: the prescribed parts of different columns live
/// in different rows, the random parts are orthonormal and vanish on the prescribed rows.
Eigen::MatrixXd prescribedBasis(Eigen::Index dim, Eigen::Index n, const std::vector<Eigen::Index>& rows,
                                const std::vector<Eigen::Index>& cols, const std::vector<double>& values,
                                std::mt19937_64& rng, const std::vector<Eigen::Index>& pureColumns = {}) {
  Eigen::MatrixXd g = gaussian(dim, n, rng);
  for (Eigen::Index r : rows) g.row(r).setZero();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(dim, n);
  // q is zero on the prescribed rows up to rounding: Q = G R⁻¹ row by row.
  for (Eigen::Index r : rows) q.row(r).setZero();
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(dim, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    double prescribed2 = 0.0;
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (cols[i] == j) {
        b(rows[i], j) = values[i];
        prescribed2 += values[i] * values[i];
      }
    const bool pure = std::find(pureColumns.begin(), pureColumns.end(), j) != pureColumns.end();
    if (!pure) b.col(j) += std::sqrt(1.0 - prescribed2) * q.col(j);
  }
  return b;
}

/// A PCA model with known truth: full orthonormal components (QR of g), given spectrum and mean.
PcaModel makeModel(const Eigen::MatrixXd& g, const std::vector<double>& lambda, const Eigen::VectorXd& mean) {
  PcaModel m;
  m.components = fullQ(g);
  m.eigenvalues = Eigen::Map<const Eigen::VectorXd>(lambda.data(), static_cast<Eigen::Index>(lambda.size()));
  m.mean = mean;
  m.meanSquaredNorm = mean.squaredNorm() + m.eigenvalues.sum();
  m.sampleCount = 10000;
  return m;
}

std::vector<double> spectrum(const std::vector<double>& head, double tail) {
  std::vector<double> l(kDim, tail);
  std::copy(head.begin(), head.end(), l.begin());
  return l;
}

Eigen::VectorXd smoothMean(double base, double amplitude) {
  Eigen::VectorXd m(kDimI);
  for (Eigen::Index i = 0; i < kDimI; ++i) m(i) = base + amplitude * std::sin(0.37 * static_cast<double>(i));
  return m;
}

/// A draw from the model: mean + Σ √λ_i z_i c_i over all components (the model is the truth).
Eigen::VectorXd drawFrom(const PcaModel& m, std::mt19937_64& rng, Eigen::Index components = -1) {
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Index n = components < 0 ? m.components.cols() : components;
  Eigen::VectorXd c(n);
  for (Eigen::Index i = 0; i < n; ++i) c(i) = std::sqrt(m.eigenvalues(i)) * normal(rng);
  return m.mean + m.components.leftCols(n) * c;
}

Eigen::VectorXd at(const Eigen::VectorXd& f, const std::vector<std::size_t>& pairs) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t i = 0; i < pairs.size(); ++i) v(static_cast<Eigen::Index>(i)) = f(static_cast<Eigen::Index>(pairs[i]));
  return v;
}

ReconstructionOptions opts(std::size_t rank, bool regularized) {
  ReconstructionOptions o;
  o.rank = rank;
  o.regularized = regularized;
  return o;
}

}  // namespace

// =============================================================================================
// Pair selection
// =============================================================================================

TEST_CASE("Selection: a basis with a clearly best choice", "[selection]") {
  std::mt19937_64 rng(42);
  // Rows 17, 80, 150 are 0.9 e0, 0.8 e1, 0.85 e2; every other row is small (~0.07 in norm).
  const Eigen::MatrixXd b = prescribedBasis(kDimI, 3, {17, 80, 150}, {0, 1, 2}, {0.9, 0.8, 0.85}, rng);
  REQUIRE((b.transpose() * b - Eigen::MatrixXd::Identity(3, 3)).norm() <= 1e-12);
  const std::set<std::size_t> best{17, 80, 150};

  const PairSelection greedy = selectGreedyCondition(b, 3);
  const PairSelection qr = selectQrPivot(b, 3);
  requireValidPairs(greedy, 3, kDim);
  requireValidPairs(qr, 3, kDim);
  CHECK(asSet(greedy.pairs) == best);
  CHECK(asSet(qr.pairs) == best);
  CHECK(greedy.pairs.front() == 17);  // the paper starts with the largest basis entry
  CHECK(qr.pairs.front() == 17);      // the row of largest norm is the first pivot
  CHECK(greedy.method == SelectionMethod::kGreedyCondition);
  CHECK(qr.method == SelectionMethod::kQrPivot);
  // P = diag(0.9, 0.8, 0.85): cond 0.9/0.8, ‖P⁺‖_F² = Σ 1/a².
  const double gain = std::sqrt(1.0 / 0.81 + 1.0 / 0.64 + 1.0 / 0.7225) / std::sqrt(170.0);
  for (const PairSelection* s : {&greedy, &qr}) {
    CHECK(s->conditionNumber == Approx(0.9 / 0.8).epsilon(1e-12));
    CHECK(s->noiseGain == Approx(gain).epsilon(1e-12));
    CHECK(s->costS == 0.0);
  }
  // Uniform cost: the cost-aware variant makes the same choice.
  const PairSelection cost = selectQrPivotWithCost(b, 3, Eigen::VectorXd::Constant(kDimI, 2.0));
  CHECK(asSet(cost.pairs) == best);
  CHECK(cost.method == SelectionMethod::kQrPivotTimeCost);
  CHECK(cost.costS == Approx(6.0).epsilon(1e-14));
  // k > n: the three pivots first, then distinct additions.
  for (std::size_t k : {5, 9}) {
    const PairSelection more = selectQrPivot(b, k);
    requireValidPairs(more, k, kDim);
    CHECK(asSet({more.pairs.begin(), more.pairs.begin() + 3}) == best);
    CHECK(more.noiseGain < qr.noiseGain);  // adding rows cannot raise trace((PᵀP)⁻¹)
    const PairSelection g = selectGreedyCondition(b, k);
    requireValidPairs(g, k, kDim);
  }
}

TEST_CASE("Selection: QR and greedy beat random designs on random bases", "[selection]") {
  constexpr Eigen::Index n = 5;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(1000 + seed);
    const Eigen::MatrixXd b = randomOrthonormal(kDimI, n, rng);
    for (std::size_t k = 5; k <= 10; ++k) {
      INFO("seed " << seed << ", k = " << k);
      std::vector<double> randomCond, randomGain;
      for (std::uint64_t s = 0; s < 201; ++s) {
        const PairSelection r = selectRandom(b, k, 7919 * seed + s);
        requireValidPairs(r, k, kDim);
        const Design d = svdDesign(b, r.pairs);
        CHECK(r.conditionNumber == Approx(d.cond).epsilon(1e-9));
        CHECK(r.noiseGain == Approx(d.gain).epsilon(1e-9));
        randomCond.push_back(d.cond);
        randomGain.push_back(d.gain);
      }
      const double medCond = median(randomCond);
      const double medGain = median(randomGain);
      for (const PairSelection& sel : {selectQrPivot(b, k), selectGreedyCondition(b, k),
                                       selectQrPivotWithCost(b, k, Eigen::VectorXd::Ones(kDimI))}) {
        INFO(toString(sel.method) << ": cond " << sel.conditionNumber << " gain " << sel.noiseGain
                                  << " vs random median cond " << medCond << " gain " << medGain);
        requireValidPairs(sel, k, kDim);
        const Design d = svdDesign(b, sel.pairs);
        CHECK(sel.conditionNumber == Approx(d.cond).epsilon(1e-9));
        CHECK(sel.noiseGain == Approx(d.gain).epsilon(1e-9));
        // cond is what every method controls: far better than a typical random design.
        CHECK(sel.conditionNumber <= 0.5 * medCond);
        // The noise gain: for k = n it is dominated by σ_min, like cond; for k > n the
        // A-optimal additions of Q-DEIM target it directly, the paper's cond rule only beats
        // the median.
        if (k == static_cast<std::size_t>(n)) {
          CHECK(sel.noiseGain <= 0.5 * medGain);
        } else if (sel.method == SelectionMethod::kGreedyCondition) {
          CHECK(sel.noiseGain <= medGain);
        } else {
          CHECK(sel.noiseGain <= 0.75 * medGain);
        }
        const PairSelection e = evaluateSelection(b, sel.pairs, sel.method);
        CHECK(e.pairs == sel.pairs);
        CHECK(e.method == sel.method);
        CHECK(e.conditionNumber == Approx(d.cond).epsilon(1e-9));
        CHECK(e.noiseGain == Approx(d.gain).epsilon(1e-9));
      }
      // Uniform cost reduces to plain Q-DEIM.
      CHECK(asSet(selectQrPivotWithCost(b, k, Eigen::VectorXd::Constant(kDimI, 3.0)).pairs) ==
            asSet(selectQrPivot(b, k).pairs));
    }
  }
}

TEST_CASE("Selection: noise gain of ideal designs", "[selection]") {
  constexpr Eigen::Index n = 5;
  SECTION("B = the first n unit vectors, P = I: gain = √n/√dimension") {
    const Eigen::MatrixXd b = Eigen::MatrixXd::Identity(kDimI, n);
    const PairSelection e = evaluateSelection(b, {0, 1, 2, 3, 4});
    CHECK(e.conditionNumber == Approx(1.0).epsilon(1e-14));
    CHECK(e.noiseGain == Approx(std::sqrt(5.0 / 170.0)).epsilon(1e-14));
    // Order is irrelevant to P's singular values.
    CHECK(evaluateSelection(b, {4, 2, 0, 3, 1}).noiseGain == Approx(e.noiseGain).epsilon(1e-14));
    // Selection finds the only rows that are not zero.
    CHECK(asSet(selectQrPivot(b, 5).pairs) == std::set<std::size_t>{0, 1, 2, 3, 4});
    CHECK(asSet(selectGreedyCondition(b, 5).pairs) == std::set<std::size_t>{0, 1, 2, 3, 4});
    // A zero row makes P singular: +inf.
    const PairSelection singular = evaluateSelection(b, {0, 1, 2, 3, 100});
    CHECK(std::isinf(singular.conditionNumber));
    CHECK(std::isinf(singular.noiseGain));
    // k < n: cond over the k singular values (both 1); ‖P⁺‖_F = √2.
    const PairSelection under = evaluateSelection(b, {1, 3});
    CHECK(under.conditionNumber == Approx(1.0).epsilon(1e-14));
    CHECK(under.noiseGain == Approx(std::sqrt(2.0 / 170.0)).epsilon(1e-14));
  }
  SECTION("evenly spread energy, P = √(k/dim)·U: gain = √(n/k)") {
    std::mt19937_64 rng(5);
    constexpr Eigen::Index k = 10;
    const Eigen::MatrixXd u = randomOrthonormal(k, n, rng);
    const Eigen::MatrixXd v = randomOrthonormal(kDimI - k, n, rng);
    Eigen::MatrixXd b(kDimI, n);
    b.topRows(k) = std::sqrt(static_cast<double>(k) / 170.0) * u;
    b.bottomRows(kDimI - k) = std::sqrt(1.0 - static_cast<double>(k) / 170.0) * v;
    REQUIRE((b.transpose() * b - Eigen::MatrixXd::Identity(n, n)).norm() <= 1e-12);
    std::vector<std::size_t> pairs(static_cast<std::size_t>(k));
    std::iota(pairs.begin(), pairs.end(), std::size_t{0});
    const PairSelection e = evaluateSelection(b, pairs);
    CHECK(e.conditionNumber == Approx(1.0).epsilon(1e-12));
    CHECK(e.noiseGain == Approx(std::sqrt(0.5)).epsilon(1e-12));
  }
}

TEST_CASE("Selection: the cost-aware variant weighs rig time", "[selection]") {
  std::mt19937_64 rng(77);
  // Column 0: row 10 = 0.70 (100 s) and row 20 = 0.68 (1 s) — a cheap, almost-as-good twin.
  // Column 1: row 30 = 0.80 (1 s). Column 2: nothing but row 40 = 1 (500 s), the only pair
  // spanning that direction.
  const Eigen::MatrixXd b =
      prescribedBasis(kDimI, 3, {10, 20, 30, 40}, {0, 0, 1, 2}, {0.70, 0.68, 0.80, 1.0}, rng, {2});
  REQUIRE((b.transpose() * b - Eigen::MatrixXd::Identity(3, 3)).norm() <= 1e-12);
  Eigen::VectorXd cost = Eigen::VectorXd::Ones(kDimI);
  cost(10) = 100.0;
  cost(40) = 500.0;

  const PairSelection plain = selectQrPivot(b, 3);
  const PairSelection aware = selectQrPivotWithCost(b, 3, cost);
  requireValidPairs(aware, 3, kDim);
  CHECK(asSet(plain.pairs) == std::set<std::size_t>{10, 30, 40});
  CHECK(asSet(aware.pairs) == std::set<std::size_t>{20, 30, 40});
  CHECK(aware.costS == Approx(502.0).epsilon(1e-14));
  CHECK(aware.costS < 600.0);  // plain Q-DEIM's choice would cost 601 s
  CHECK(aware.conditionNumber == Approx(1.0 / 0.68).epsilon(1e-9));
  CHECK(aware.conditionNumber <= 1.1 * plain.conditionNumber);
  CHECK(std::isfinite(aware.conditionNumber));

  // k > n: costS is the sum over the chosen pairs, and the expensive row 10 stays out (its
  // direction is already measured by the cheap twin).
  const PairSelection more = selectQrPivotWithCost(b, 6, cost);
  requireValidPairs(more, 6, kDim);
  double sum = 0.0;
  for (std::size_t p : more.pairs) sum += cost(static_cast<Eigen::Index>(p));
  CHECK(more.costS == Approx(sum).epsilon(1e-14));
  CHECK(asSet(more.pairs).count(40) == 1);
  CHECK(asSet(more.pairs).count(10) == 0);
}

TEST_CASE("Selection: random is deterministic per seed", "[selection]") {
  std::mt19937_64 rng(8);
  const Eigen::MatrixXd b = randomOrthonormal(kDimI, 5, rng);
  const PairSelection a = selectRandom(b, 7, 123);
  const PairSelection again = selectRandom(b, 7, 123);
  const PairSelection other = selectRandom(b, 7, 124);
  requireValidPairs(a, 7, kDim);
  requireValidPairs(other, 7, kDim);
  CHECK(a.method == SelectionMethod::kRandom);
  CHECK(a.pairs == again.pairs);
  CHECK(a.pairs != other.pairs);
  // Every row is reachable: over many seeds the union covers (nearly) all 170.
  std::set<std::size_t> seen;
  for (std::uint64_t s = 0; s < 200; ++s) {
    const auto p = selectRandom(b, 5, s).pairs;
    seen.insert(p.begin(), p.end());
  }
  CHECK(seen.size() >= 160);  // P(a row never drawn in 1000 draws) ≈ e^{-5.9}
  // k = dimension: a permutation of all rows.
  const PairSelection all = selectRandom(b, kDim, 9);
  requireValidPairs(all, kDim, kDim);
}

TEST_CASE("Selection: bad input", "[selection]") {
  std::mt19937_64 rng(9);
  const Eigen::MatrixXd b = randomOrthonormal(kDimI, 4, rng);
  const Eigen::VectorXd cost = Eigen::VectorXd::Ones(kDimI);
  CHECK_THROWS_AS(selectGreedyCondition(b, 0), InvalidInput);
  CHECK_THROWS_AS(selectQrPivot(b, 0), InvalidInput);
  CHECK_THROWS_AS(selectQrPivotWithCost(b, 0, cost), InvalidInput);
  CHECK_THROWS_AS(selectRandom(b, 0, 1), InvalidInput);
  CHECK_THROWS_AS(selectGreedyCondition(b, kDim + 1), InvalidInput);
  CHECK_THROWS_AS(selectQrPivot(b, kDim + 1), InvalidInput);
  CHECK_THROWS_AS(selectQrPivotWithCost(b, kDim + 1, cost), InvalidInput);
  CHECK_THROWS_AS(selectRandom(b, kDim + 1, 1), InvalidInput);
  CHECK_THROWS_AS(selectQrPivotWithCost(b, 4, Eigen::VectorXd::Ones(kDimI - 1)), InvalidInput);
  for (double bad : {0.0, -2.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Eigen::VectorXd c = cost;
    c(33) = bad;
    INFO("cost " << bad);
    CHECK_THROWS_AS(selectQrPivotWithCost(b, 4, c), InvalidInput);
  }
  CHECK_THROWS_AS(evaluateSelection(b, {}), InvalidInput);
  CHECK_THROWS_AS(evaluateSelection(b, {3, 7, 3}), InvalidInput);
  CHECK_THROWS_AS(evaluateSelection(b, {3, kDim}), InvalidInput);
  CHECK_THROWS_AS(evaluateSelection(Eigen::MatrixXd(0, 0), {0}), InvalidInput);
  CHECK_NOTHROW(evaluateSelection(b, {0, kDim - 1}));
  CHECK(toString(SelectionMethod::kGreedyCondition) != toString(SelectionMethod::kQrPivot));
  CHECK(toString(SelectionMethod::kQrPivotTimeCost) != toString(SelectionMethod::kRandom));
  CHECK_FALSE(toString(SelectionMethod::kRandom).empty());
}

// =============================================================================================
// Reconstruction
// =============================================================================================

TEST_CASE("Reconstruction: exact recovery of rank-n data", "[reconstruction]") {
  std::mt19937_64 rng(2010);
  constexpr std::size_t n = 5;
  // Exactly rank 5: the truncated components carry nothing.
  const PcaModel model = makeModel(gaussian(kDimI, kDimI, rng), spectrum({40.0, 12.0, 5.0, 2.0, 1.0}, 0.0),
                                   smoothMean(1.0, 0.5));
  const Eigen::MatrixXd bn = model.basis(n);
  for (std::size_t k : {5, 8, 12}) {
    const PairSelection sel = selectQrPivot(bn, k);
    const Design d = svdDesign(bn, sel.pairs);
    INFO("k = " << k << ", cond " << d.cond << ", gain " << d.gain);
    for (bool regularized : {false, true}) {
      INFO((regularized ? "ours" : "paper"));
      const Reconstructor rec(model, Saturation::identity(), sel.pairs, opts(n, regularized));
      CHECK(rec.dimension() == kDim);
      CHECK(rec.pairs() == sel.pairs);
      CHECK(rec.options().rank == n);
      const ReconstructionDiagnostics& diag = rec.diagnostics();
      CHECK(diag.conditionNumber == Approx(d.cond).epsilon(1e-9));
      CHECK(diag.noiseGain == Approx(d.gain).epsilon(1e-9));
      CHECK(diag.truncationEnergy == Approx(0.0).margin(1e-15));
      const bool expectStable = d.cond <= 50.0 && d.gain <= 2.0;
      CHECK(diag.status == (expectStable ? ReconstructionStatus::kStable : ReconstructionStatus::kIllConditioned));
      if (k >= 8) CHECK(diag.status == ReconstructionStatus::kStable);
      // Variances ≫ λ: ours falls back on the prior (the mean); the paper's ignores them.
      {
        const Eigen::VectorXd f = drawFrom(model, rng, static_cast<Eigen::Index>(n));
        const Eigen::VectorXd huge = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(k), 1e12);
        const ReconstructedSample vague = rec.reconstruct(at(f, sel.pairs), huge);
        if (regularized) {
          CHECK((vague.values - model.mean).norm() <= 1e-6 * (f - model.mean).norm());
          CHECK(vague.predictedErrorEnergy == Approx(60.0).epsilon(1e-6));  // trace Λ = Σ λ_i = 60
        } else {
          CHECK((vague.values - f).cwiseAbs().maxCoeff() <= 1e-9 * f.cwiseAbs().maxCoeff());
        }
      }
      // σ = 1e-9: the prior's shrinkage, ~v/(σ_min(P)²λ_n) ≈ 1e-16, is invisible.
      const Eigen::VectorXd variances = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(k), 1e-18);
      for (int draw = 0; draw < 20; ++draw) {
        const Eigen::VectorXd f = drawFrom(model, rng, static_cast<Eigen::Index>(n));
        const ReconstructedSample out = rec.reconstruct(at(f, sel.pairs), variances);
        REQUIRE(out.values.size() == kDimI);
        CHECK((out.values - f).cwiseAbs().maxCoeff() <= 1e-9 * f.cwiseAbs().maxCoeff());
        if (regularized) {
          CHECK(out.degreesOfFreedom == k - n);
          CHECK(out.chi2 <= 1e-3);
          CHECK(out.predictedErrorEnergy >= 0.0);
          CHECK(out.predictedErrorEnergy <= 1e-12);
        } else {
          CHECK(out.chi2 == 0.0);
          CHECK(out.predictedErrorEnergy == 0.0);
        }
      }
    }
  }
}

TEST_CASE("Reconstruction: exact in the saturated domain, PCA built on saturated samples",
          "[reconstruction]") {
  std::mt19937_64 rng(1010);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr Eigen::Index r = 4;
  const double s = 1.0;  // the body's raw level (checked below)
  const Saturation sat(s);
  // Saturated-domain truth: body at sat(1) = 0.618…, a "highlight" on every 17th pair at x̃ = 10
  // (raw 110, two orders above the body), rank-4 variation.
  Eigen::VectorXd meanT(kDimI);
  for (Eigen::Index i = 0; i < kDimI; ++i)
    meanT(i) = (i % 17 == 0) ? 10.0 : sat.forward(1.0) + 0.05 * std::sin(0.3 * static_cast<double>(i));
  const Eigen::MatrixXd basisT = randomOrthonormal(kDimI, r, rng);
  const std::vector<double> lambda{1.0, 0.25, 0.0625, 0.015};
  auto drawRaw = [&] {
    Eigen::VectorXd c(r);
    for (Eigen::Index i = 0; i < r; ++i) c(i) = std::sqrt(lambda[static_cast<std::size_t>(i)]) * normal(rng);
    return sat.inverse(Eigen::VectorXd(meanT + basisT * c));
  };

  CovarianceAccumulator satAcc(kDim), rawAcc(kDim);
  std::vector<double> levels;
  for (int i = 0; i < 1500; ++i) {
    const Eigen::VectorXd raw = drawRaw();
    satAcc.add(sat.forward(raw));
    rawAcc.add(raw);
    for (Eigen::Index j = 0; j < kDimI; ++j) levels.push_back(raw(j));
  }
  CHECK(saturationScaleFor(levels) == Approx(s).epsilon(0.3));  // s is the data's median level
  const PcaModel model = computePca(satAcc);
  REQUIRE(model.eigenvalues(r) <= 1e-12 * model.eigenvalues(0));

  const PairSelection sel = selectQrPivot(model.basis(static_cast<std::size_t>(r)), 8);
  const Eigen::VectorXd tiny = Eigen::VectorXd::Constant(8, 1e-20);
  for (bool regularized : {false, true}) {
    INFO((regularized ? "ours" : "paper"));
    const Reconstructor rec(model, sat, sel.pairs, opts(static_cast<std::size_t>(r), regularized));
    CHECK(rec.diagnostics().status == ReconstructionStatus::kStable);
    for (int draw = 0; draw < 20; ++draw) {
      const Eigen::VectorXd f = drawRaw();  // fresh, not in the training set
      const ReconstructedSample out = rec.reconstruct(at(f, sel.pairs), tiny);
      for (Eigen::Index j = 0; j < kDimI; ++j) CHECK(std::abs(out.values(j) - f(j)) <= 1e-9 * std::max(std::abs(f(j)), s));
    }
  }
  // Control: the raw data are not rank 4 — unsaturated rank-4 PCA cannot do this.
  const PcaModel rawModel = computePca(rawAcc);
  const PairSelection rawSel = selectQrPivot(rawModel.basis(static_cast<std::size_t>(r)), 8);
  const Reconstructor rawRec(rawModel, Saturation::identity(), rawSel.pairs, opts(static_cast<std::size_t>(r), false));
  double worst = 0.0;
  for (int draw = 0; draw < 20; ++draw) {
    const Eigen::VectorXd f = drawRaw();
    const ReconstructedSample out = rawRec.reconstruct(at(f, rawSel.pairs), Eigen::VectorXd());
    worst = std::max(worst, (out.values - f).cwiseAbs().maxCoeff() / f.cwiseAbs().maxCoeff());
  }
  CHECK(worst > 1e-6);
}

TEST_CASE("Reconstruction: with noise ours beats the paper and predicts its error", "[reconstruction]") {
  std::mt19937_64 rng(31337);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  constexpr std::size_t n = 5;
  constexpr std::size_t k = 10;
  const Saturation sat(1.0);
  // Saturated-domain model = the truth; tail components carry 1e-5 each.
  const PcaModel model = makeModel(gaussian(kDimI, kDimI, rng), spectrum({1.0, 0.3, 0.1, 0.03, 0.01}, 1e-5),
                                   smoothMean(1.0, 0.3));
  const PairSelection sel = selectQrPivot(model.basis(n), k);
  // Heteroscedastic raw noise, σ = 0.05 … 0.25 at a raw level ≈ 2 (sat' ≈ 1/3).
  Eigen::VectorXd sigma(static_cast<Eigen::Index>(k));
  for (Eigen::Index j = 0; j < sigma.size(); ++j) sigma(j) = 0.05 + 0.2 * uniform(rng);
  const Eigen::VectorXd variances = sigma.array().square();

  const Reconstructor ours(model, sat, sel.pairs, opts(n, true));
  const Reconstructor paper(model, sat, sel.pairs, opts(n, false));
  CHECK(ours.diagnostics().truncationEnergy == Approx(165e-5).epsilon(1e-9));

  constexpr int draws = 3000;
  double errOurs = 0.0, errPaper = 0.0, predicted = 0.0;
  std::vector<double> chi2PerDof;
  for (int i = 0; i < draws; ++i) {
    const Eigen::VectorXd truthT = drawFrom(model, rng);
    const Eigen::VectorXd raw = sat.inverse(truthT);
    Eigen::VectorXd measured = at(raw, sel.pairs);
    for (Eigen::Index j = 0; j < measured.size(); ++j) measured(j) += sigma(j) * normal(rng);
    const ReconstructedSample a = ours.reconstruct(measured, variances);
    const ReconstructedSample b = paper.reconstruct(measured, variances);
    errOurs += (sat.forward(a.values) - truthT).squaredNorm();
    errPaper += (sat.forward(b.values) - truthT).squaredNorm();
    predicted += a.predictedErrorEnergy;
    chi2PerDof.push_back(a.chi2 / static_cast<double>(a.degreesOfFreedom));
  }
  errOurs /= draws;
  errPaper /= draws;
  predicted /= draws;
  INFO("E err² ours " << errOurs << ", paper " << errPaper << ", predicted " << predicted);
  CHECK(errOurs <= errPaper);
  CHECK(errOurs <= 0.8 * errPaper);  // weighting + prior: a clear gain at this noise level
  CHECK(predicted == Approx(errOurs).epsilon(0.2));
  CHECK(predicted > ours.diagnostics().truncationEnergy);
  // The right model, the right variances: χ²/dof ≈ 1.
  const double medianChi2 = median(chi2PerDof);
  CHECK(medianChi2 > 0.5);
  CHECK(medianChi2 < 2.0);
}

TEST_CASE("Reconstruction: unstable designs are diagnosed, ours stays bounded", "[reconstruction]") {
  std::mt19937_64 rng(4242);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr std::size_t n = 5;
  const std::vector<double> lambda = spectrum({1.0, 0.3, 0.1, 0.03, 0.01}, 1e-6);
  const Eigen::VectorXd mean = smoothMean(1.0, 0.5);

  SECTION("k < n: underdetermined, the reason names the numbers") {
    const PcaModel model = makeModel(gaussian(kDimI, kDimI, rng), lambda, mean);
    const std::vector<std::size_t> pairs{3, 50, 120};
    for (bool regularized : {false, true}) {
      const Reconstructor rec(model, Saturation::identity(), pairs, opts(n, regularized));
      CHECK(rec.diagnostics().status == ReconstructionStatus::kUnderdetermined);
      CHECK_THAT(rec.diagnostics().reason, Contains("3"));
      CHECK_THAT(rec.diagnostics().reason, Contains("5"));
      CHECK(rec.diagnostics().conditionNumber == Approx(svdDesign(model.basis(n), pairs).cond).epsilon(1e-9));
      const Eigen::VectorXd f = drawFrom(model, rng);
      const ReconstructedSample out = rec.reconstruct(at(f, pairs), Eigen::VectorXd::Constant(3, 1e-6));
      CHECK(out.values.allFinite());
      CHECK(out.values.norm() <= 2.0 * f.norm());
      CHECK(out.degreesOfFreedom == 0);
      std::vector<ReconstructedSample> batch{out, out};
      CHECK(rec.assessBatch(batch) == ReconstructionStatus::kUnderdetermined);
    }
  }

  SECTION("two nearly identical rows: ill-conditioned; P⁺ amplifies noise, ours does not") {
    // Rows 60 and 61 of the first n components differ by ~1e-9 (Q = G R⁻¹ row by row).
    Eigen::MatrixXd g = gaussian(kDimI, kDimI, rng);
    g.row(61).head(n) = g.row(60).head(n) + 1e-8 * gaussian(1, n, rng);
    const PcaModel model = makeModel(g, lambda, mean);
    const std::vector<std::size_t> pairs{60, 61, 5, 90, 140};
    const Design d = svdDesign(model.basis(n), pairs);
    REQUIRE(d.cond > 1e6);
    const Reconstructor ours(model, Saturation::identity(), pairs, opts(n, true));
    const Reconstructor paper(model, Saturation::identity(), pairs, opts(n, false));
    for (const Reconstructor* rec : {&ours, &paper}) {
      CHECK(rec->diagnostics().status == ReconstructionStatus::kIllConditioned);
      CHECK(rec->diagnostics().conditionNumber == Approx(d.cond).epsilon(1e-5));
      CHECK_FALSE(rec->diagnostics().reason.empty());
    }
    const double sigma = 1e-3;
    const Eigen::VectorXd variances = Eigen::VectorXd::Constant(5, sigma * sigma);
    std::vector<double> paperErr;
    double oursErr2 = 0.0, predicted = 0.0;
    constexpr int draws = 60;
    for (int i = 0; i < draws; ++i) {
      const Eigen::VectorXd f = drawFrom(model, rng);
      Eigen::VectorXd measured = at(f, pairs);
      for (Eigen::Index j = 0; j < measured.size(); ++j) measured(j) += sigma * normal(rng);
      const ReconstructedSample a = ours.reconstruct(measured, variances);
      const ReconstructedSample b = paper.reconstruct(measured, variances);
      REQUIRE(a.values.allFinite());
      CHECK(a.values.norm() <= 2.0 * f.norm());
      CHECK((a.values - f).norm() <= 0.5 * f.norm());
      oursErr2 += (a.values - f).squaredNorm();
      predicted += a.predictedErrorEnergy;
      paperErr.push_back((b.values - f).norm() / f.norm());
    }
    oursErr2 /= draws;
    predicted /= draws;
    INFO("ours E err² " << oursErr2 << ", predicted " << predicted << ", paper median rel. err "
                        << median(paperErr));
    // σ/σ_min(P) ≈ 1e-3/1e-9: the paper's estimate is garbage, by orders of magnitude.
    CHECK(median(paperErr) >= 100.0);
    // Ours is bounded by the prior: never worse on average than guessing the mean.
    double priorEnergy = 0.0;
    for (double l : lambda) priorEnergy += l;
    CHECK(oursErr2 <= priorEnergy);
    CHECK(predicted <= priorEnergy);
    CHECK(oursErr2 == Approx(predicted).epsilon(0.6));
  }

  SECTION("two identical rows: ill-conditioned, ours finite and bounded") {
    Eigen::MatrixXd g = gaussian(kDimI, kDimI, rng);
    g.row(61).head(n) = g.row(60).head(n);
    const PcaModel model = makeModel(g, lambda, mean);
    const std::vector<std::size_t> pairs{60, 61, 5, 90, 140};  // k = n: P has rank n − 1
    const Reconstructor ours(model, Saturation::identity(), pairs, opts(n, true));
    CHECK(ours.diagnostics().status == ReconstructionStatus::kIllConditioned);
    CHECK(ours.diagnostics().conditionNumber > 1e10);
    for (int i = 0; i < 10; ++i) {
      const Eigen::VectorXd f = drawFrom(model, rng);
      const ReconstructedSample a = ours.reconstruct(at(f, pairs), Eigen::VectorXd::Constant(5, 1e-6));
      REQUIRE(a.values.allFinite());
      CHECK((a.values - f).norm() <= 0.5 * f.norm());
    }
  }
}

TEST_CASE("Reconstruction: χ² detects a model that does not describe the data", "[reconstruction]") {
  std::mt19937_64 rng(555);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr std::size_t n = 5;
  constexpr std::size_t k = 10;
  const Saturation sat(1.0);
  const std::vector<double> lambda = spectrum({1.0, 0.3, 0.1, 0.03, 0.01}, 1e-5);
  const Eigen::VectorXd mean = smoothMean(1.0, 0.3);
  const PcaModel model = makeModel(gaussian(kDimI, kDimI, rng), lambda, mean);
  const PcaModel other = makeModel(gaussian(kDimI, kDimI, rng), lambda, mean);  // another material
  const PairSelection sel = selectQrPivot(model.basis(n), k);
  const Reconstructor rec(model, sat, sel.pairs, opts(n, true));
  REQUIRE(rec.diagnostics().status == ReconstructionStatus::kStable);
  const double sigma = 0.01;  // raw; ≈ 0.0033 in the saturated domain, v ≈ the tail's 1e-5
  const Eigen::VectorXd variances = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(k), sigma * sigma);

  auto batchFrom = [&](const PcaModel& truth) {
    std::vector<ReconstructedSample> batch;
    for (int i = 0; i < 400; ++i) {
      Eigen::VectorXd measured = at(sat.inverse(drawFrom(truth, rng)), sel.pairs);
      for (Eigen::Index j = 0; j < measured.size(); ++j) measured(j) += sigma * normal(rng);
      batch.push_back(rec.reconstruct(measured, variances));
      REQUIRE(batch.back().degreesOfFreedom == k - n);
    }
    return batch;
  };

  double own = -1.0;
  CHECK(rec.assessBatch(batchFrom(model), &own) == rec.diagnostics().status);
  CHECK(own >= 0.5);
  CHECK(own <= 2.0);

  double mismatch = -1.0;
  CHECK(rec.assessBatch(batchFrom(other), &mismatch) == ReconstructionStatus::kModelMismatch);
  CHECK(mismatch > 10.0 * rec.options().maxChi2PerDof);
  INFO("median χ²/dof own " << own << ", other " << mismatch);
  CHECK(mismatch > 20.0 * own);
  CHECK(rec.assessBatch(batchFrom(other)) == ReconstructionStatus::kModelMismatch);  // null pointer ok
}

TEST_CASE("Reconstruction: bad input", "[reconstruction]") {
  std::mt19937_64 rng(66);
  const PcaModel model = makeModel(gaussian(kDimI, kDimI, rng), spectrum({1.0, 0.5, 0.2}, 1e-4),
                                   smoothMean(1.0, 0.2));
  const std::vector<std::size_t> pairs{1, 40, 80, 120, 160};
  const Saturation id = Saturation::identity();
  CHECK_THROWS_AS(Reconstructor(model, id, pairs, opts(0, true)), InvalidInput);
  CHECK_THROWS_AS(Reconstructor(model, id, pairs, opts(kDim + 1, true)), InvalidInput);
  CHECK_THROWS_AS(Reconstructor(model, id, {}, opts(3, true)), InvalidInput);
  CHECK_THROWS_AS(Reconstructor(model, id, {1, 40, kDim}, opts(3, true)), InvalidInput);
  CHECK_THROWS_AS(Reconstructor(model, id, {1, 40, 40, 80}, opts(3, true)), InvalidInput);
  CHECK_NOTHROW(Reconstructor(model, id, pairs, opts(kDim, false)));  // rank = dimension is allowed

  for (bool regularized : {false, true}) {
    const Reconstructor rec(model, id, pairs, opts(3, regularized));
    const Eigen::VectorXd good = at(model.mean, pairs);
    const Eigen::VectorXd var = Eigen::VectorXd::Constant(5, 1e-4);
    CHECK_NOTHROW(rec.reconstruct(good, var));
    CHECK_THROWS_AS(rec.reconstruct(good.head(4), var), InvalidInput);
    CHECK_THROWS_AS(rec.reconstruct(good, var.head(4)), InvalidInput);
    CHECK_THROWS_AS(rec.reconstruct(good, Eigen::VectorXd::Constant(6, 1e-4)), InvalidInput);
    Eigen::VectorXd nan = good;
    nan(2) = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_AS(rec.reconstruct(nan, var), InvalidInput);
    Eigen::VectorXd inf = good;
    inf(0) = std::numeric_limits<double>::infinity();
    CHECK_THROWS_AS(rec.reconstruct(inf, var), InvalidInput);
    Eigen::VectorXd badVar = var;
    badVar(1) = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_AS(rec.reconstruct(good, badVar), InvalidInput);
    badVar(1) = -1e-4;
    CHECK_THROWS_AS(rec.reconstruct(good, badVar), InvalidInput);
    // An infinite variance (a clipped pixel) is allowed: the pair gets weight 0, which for ours
    // is exactly the reconstruction without that pair — even when its value is garbage.
    badVar(1) = std::numeric_limits<double>::infinity();
    Eigen::VectorXd garbage = good;
    garbage(1) = 1e6;
    if (regularized) {
      const std::vector<std::size_t> without{1, 80, 120, 160};
      const Reconstructor smaller(model, id, without, opts(3, true));
      const Eigen::VectorXd y4{{garbage(0), garbage(2), garbage(3), garbage(4)}};
      const Eigen::VectorXd v4 = Eigen::VectorXd::Constant(4, 1e-4);
      const ReconstructedSample a = rec.reconstruct(garbage, badVar), b = smaller.reconstruct(y4, v4);
      CHECK((a.values - b.values).cwiseAbs().maxCoeff() <= 1e-9 * b.values.cwiseAbs().maxCoeff());
    } else {
      CHECK_NOTHROW(rec.reconstruct(good, badVar));
    }
    // Empty variances are allowed: the truncation variance alone.
    const ReconstructedSample out = rec.reconstruct(good, Eigen::VectorXd());
    CHECK(out.values.allFinite());
    // The mean maps to the mean.
    CHECK((out.values - model.mean).cwiseAbs().maxCoeff() <= 1e-12);
  }
  CHECK(toString(ReconstructionStatus::kStable) != toString(ReconstructionStatus::kModelMismatch));
  CHECK(toString(ReconstructionStatus::kUnderdetermined) != toString(ReconstructionStatus::kIllConditioned));
}
