// test_pca.cpp — the streaming covariance, the PCA and the paper's saturation function.
//
// Every expectation is derived from the mathematics (two-pass reference statistics computed
// here, known synthetic models, closed forms of the saturation), never from the
// implementation's own output.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "brrdf/core/error.hpp"
#include "brrdf/core/pca.hpp"

using namespace brrdf;

namespace {

constexpr std::size_t kDim = 170;
constexpr Eigen::Index kDimI = static_cast<Eigen::Index>(kDim);

/// A random dim × r matrix with orthonormal columns (thin Q of a Gaussian matrix).
Eigen::MatrixXd randomOrthonormal(Eigen::Index dim, Eigen::Index r, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd g(dim, r);
  for (Eigen::Index j = 0; j < r; ++j)
    for (Eigen::Index i = 0; i < dim; ++i) g(i, j) = normal(rng);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  return qr.householderQ() * Eigen::MatrixXd::Identity(dim, r);
}

/// Two-pass reference statistics of the columns of X (optionally weighted), in long double.
struct Reference {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  double meanSquaredNorm = 0.0;
};

Reference twoPass(const Eigen::MatrixXd& x, const std::vector<double>& weight = {}) {
  const Eigen::Index d = x.rows();
  const Eigen::Index n = x.cols();
  auto w = [&](Eigen::Index j) -> long double {
    return weight.empty() ? 1.0L : static_cast<long double>(weight[static_cast<std::size_t>(j)]);
  };
  long double wsum = 0.0L;
  for (Eigen::Index j = 0; j < n; ++j) wsum += w(j);
  std::vector<long double> mean(static_cast<std::size_t>(d), 0.0L);
  long double sq = 0.0L;
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < d; ++i) {
      const long double v = static_cast<long double>(x(i, j));
      mean[static_cast<std::size_t>(i)] += w(j) * v;
      sq += w(j) * v * v;
    }
  for (auto& m : mean) m /= wsum;
  Reference ref;
  ref.mean.resize(d);
  for (Eigen::Index i = 0; i < d; ++i) ref.mean(i) = static_cast<double>(mean[static_cast<std::size_t>(i)]);
  ref.meanSquaredNorm = static_cast<double>(sq / wsum);
  // Centred values, then the product in long double.
  std::vector<long double> c(static_cast<std::size_t>(d * n));
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < d; ++i)
      c[static_cast<std::size_t>(j * d + i)] =
          static_cast<long double>(x(i, j)) - mean[static_cast<std::size_t>(i)];
  ref.cov.resize(d, d);
  for (Eigen::Index a = 0; a < d; ++a)
    for (Eigen::Index b = a; b < d; ++b) {
      long double s = 0.0L;
      for (Eigen::Index j = 0; j < n; ++j)
        s += w(j) * c[static_cast<std::size_t>(j * d + a)] * c[static_cast<std::size_t>(j * d + b)];
      ref.cov(a, b) = ref.cov(b, a) = static_cast<double>(s / wsum);
    }
  return ref;
}

double relDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

/// Samples mean + B diag(√λ) z, one per column.
Eigen::MatrixXd lowRankSamples(const Eigen::VectorXd& mean, const Eigen::MatrixXd& basis,
                               const std::vector<double>& lambda, Eigen::Index count,
                               std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd x(mean.size(), count);
  Eigen::VectorXd z(basis.cols());
  for (Eigen::Index j = 0; j < count; ++j) {
    for (Eigen::Index i = 0; i < basis.cols(); ++i)
      z(i) = std::sqrt(lambda[static_cast<std::size_t>(i)]) * normal(rng);
    x.col(j) = mean + basis * z;
  }
  return x;
}

Eigen::VectorXd smoothMean(Eigen::Index dim) {
  Eigen::VectorXd m(dim);
  for (Eigen::Index i = 0; i < dim; ++i) m(i) = 1.0 + 0.5 * std::sin(0.37 * static_cast<double>(i));
  return m;
}

/// Exact equality of everything an accumulator reports (used for "left unchanged").
void requireSameState(const CovarianceAccumulator& a, const CovarianceAccumulator& b) {
  REQUIRE(a.sampleCount() == b.sampleCount());
  REQUIRE(a.weightSum() == b.weightSum());
  REQUIRE(a.meanSquaredNorm() == b.meanSquaredNorm());
  REQUIRE((a.mean() - b.mean()).cwiseAbs().maxCoeff() == 0.0);
  REQUIRE((a.covariance() - b.covariance()).cwiseAbs().maxCoeff() == 0.0);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// CovarianceAccumulator and computePca
// ---------------------------------------------------------------------------------------------

TEST_CASE("PCA recovers a synthetic rank-4 model exactly", "[pca]") {
  std::mt19937_64 rng(20100517);
  constexpr Eigen::Index r = 4;
  constexpr Eigen::Index n = 5000;
  const std::vector<double> lambda{100.0, 10.0, 1.0, 0.1};
  const Eigen::MatrixXd b = randomOrthonormal(kDimI, r, rng);
  const Eigen::VectorXd mean = smoothMean(kDimI);
  const Eigen::MatrixXd x = lowRankSamples(mean, b, lambda, n, rng);
  const Reference ref = twoPass(x);

  CovarianceAccumulator acc(kDim);
  REQUIRE(acc.dimension() == kDim);
  REQUIRE(acc.sampleCount() == 0);
  for (Eigen::Index j = 0; j < n; ++j) acc.add(x.col(j));

  REQUIRE(acc.sampleCount() == static_cast<std::size_t>(n));
  REQUIRE(acc.weightSum() == Approx(static_cast<double>(n)).epsilon(1e-15));
  CHECK(relDiff(acc.mean(), ref.mean) <= 1e-9);
  CHECK(relDiff(acc.covariance(), ref.cov) <= 1e-9);
  CHECK(acc.meanSquaredNorm() == Approx(ref.meanSquaredNorm).epsilon(1e-9));
  // The covariance is symmetric.
  const Eigen::MatrixXd cov = acc.covariance();
  CHECK((cov - cov.transpose()).norm() <= 1e-14 * cov.norm());

  const PcaModel model = computePca(acc);
  REQUIRE(model.dimension() == kDim);
  REQUIRE(model.sampleCount == static_cast<std::size_t>(n));
  REQUIRE(model.eigenvalues.size() == kDimI);
  REQUIRE(model.components.rows() == kDimI);
  REQUIRE(model.components.cols() == kDimI);
  CHECK(relDiff(model.mean, ref.mean) <= 1e-9);
  CHECK(model.meanSquaredNorm == Approx(ref.meanSquaredNorm).epsilon(1e-9));

  SECTION("the spectrum: non-increasing, ≥ 0, zero beyond the rank, λ matches the draw") {
    const double l1 = model.eigenvalues(0);
    for (Eigen::Index i = 0; i + 1 < kDimI; ++i) {
      INFO("i = " << i);
      CHECK(model.eigenvalues(i) >= model.eigenvalues(i + 1));
    }
    CHECK(model.eigenvalues.minCoeff() >= 0.0);
    for (Eigen::Index i = r; i < kDimI; ++i) CHECK(model.eigenvalues(i) <= 1e-9 * l1);
    // The eigenvalues of the sample covariance (reference, independent of the accumulator)...
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(ref.cov);
    for (Eigen::Index i = 0; i < r; ++i) {
      const double refL = es.eigenvalues()(kDimI - 1 - i);
      CHECK(model.eigenvalues(i) == Approx(refL).epsilon(1e-9));
      // ...and the population values: the sample variance of N = 5000 normal draws is within a
      // few √(2/N) ≈ 2 % of λ.
      CHECK(model.eigenvalues(i) == Approx(lambda[static_cast<std::size_t>(i)]).epsilon(0.12));
    }
  }

  SECTION("components are orthonormal and the first r span span(B)") {
    const Eigen::MatrixXd& c = model.components;
    CHECK((c.transpose() * c - Eigen::MatrixXd::Identity(kDimI, kDimI)).norm() <= 1e-10);
    const Eigen::MatrixXd cr = model.basis(static_cast<std::size_t>(r));
    REQUIRE(cr.rows() == kDimI);
    REQUIRE(cr.cols() == r);
    CHECK((cr - c.leftCols(r)).norm() == 0.0);
    const Eigen::MatrixXd outside = cr - b * (b.transpose() * cr);  // (I − BBᵀ) C_r
    CHECK(outside.norm() <= 1e-8);
    // And the other way round: B lies in span(C_r) (same dimension, so equivalent, but cheap).
    CHECK((b - cr * (cr.transpose() * b)).norm() <= 1e-8);
    // Eigenvectors: cov·c_i = λ_i c_i against the reference covariance.
    for (Eigen::Index i = 0; i < r; ++i)
      CHECK((ref.cov * c.col(i) - model.eigenvalues(i) * c.col(i)).norm() <= 1e-8 * model.eigenvalues(0));
    CHECK(model.basis(0).cols() == 0);
    CHECK(model.basis(kDim).cols() == kDimI);
    CHECK_THROWS_AS(model.basis(kDim + 1), InvalidInput);
  }

  SECTION("residual energy: zero at the rank, 1 at 0 (fraction of the variance about the mean)") {
    // The header's definition: Σ_{i≥n} λ_i / Σ_i λ_i, the paper's SVD residual of the
    // mean-subtracted F; the denominator is trace(cov).
    CHECK(model.residualEnergy(static_cast<std::size_t>(r)) <= 1e-10);
    CHECK(model.residualEnergy(0) == Approx(1.0).epsilon(1e-12));
    CHECK(model.eigenvalues.sum() == Approx(ref.cov.trace()).epsilon(1e-9));
    // residualEnergy(n) from the reference spectrum.
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(ref.cov);
    double tail = 0.0;
    for (Eigen::Index i = 0; i < r; ++i) tail += es.eigenvalues()(kDimI - 1 - i);
    for (Eigen::Index m = 0; m < r; ++m) {
      INFO("n = " << m);
      CHECK(model.residualEnergy(static_cast<std::size_t>(m)) ==
            Approx(tail / ref.cov.trace()).epsilon(1e-8));
      // the λ of the draw: Σ_{i≥n} λ_i / Σ λ_i of the population within sampling error
      double popTail = 0.0, popAll = 0.0;
      for (std::size_t i = 0; i < lambda.size(); ++i) {
        popAll += lambda[i];
        if (i >= static_cast<std::size_t>(m)) popTail += lambda[i];
      }
      CHECK(model.residualEnergy(static_cast<std::size_t>(m)) == Approx(popTail / popAll).epsilon(0.12));
      tail -= es.eigenvalues()(kDimI - 1 - m);
    }
    const std::vector<double> spectrum = model.residualEnergySpectrum();
    REQUIRE(spectrum.size() == kDim + 1);
    for (std::size_t m = 0; m <= kDim; ++m) CHECK(spectrum[m] == Approx(model.residualEnergy(m)).margin(1e-15));
    for (std::size_t m = 0; m < kDim; ++m) CHECK(spectrum[m] >= spectrum[m + 1]);
    CHECK(spectrum[kDim] == Approx(0.0).margin(1e-15));
    CHECK(spectrum[0] == Approx(1.0).epsilon(1e-12));
  }

  SECTION("componentsFor: the least n reaching the target") {
    const double r1 = model.residualEnergy(1);
    const double r2 = model.residualEnergy(2);
    const double r3 = model.residualEnergy(3);
    REQUIRE(r1 > r2);
    REQUIRE(r2 > r3);
    CHECK(model.componentsFor(1.0) == 0);
    CHECK(model.componentsFor(model.residualEnergy(0)) == 0);
    CHECK(model.componentsFor(0.5 * (r1 + r2)) == 2);
    CHECK(model.componentsFor(r2) == 2);  // ≤ target, inclusive
    CHECK(model.componentsFor(0.5 * (r2 + r3)) == 3);
    CHECK(model.componentsFor(1e-9) == static_cast<std::size_t>(r));
    CHECK(model.componentsFor(-1.0) == kDim);  // none reaches it
  }
}

TEST_CASE("PCA of data without variance: residual energy 0", "[pca]") {
  // Dyadic entries: sums and means are exact, so the variance is exactly zero.
  CovarianceAccumulator acc(kDim);
  Eigen::VectorXd x(kDimI);
  for (Eigen::Index i = 0; i < kDimI; ++i) x(i) = 1.0 + 0.25 * static_cast<double>(i % 4);
  for (int i = 0; i < 8; ++i) acc.add(x);
  const PcaModel model = computePca(acc);
  CHECK(relDiff(model.mean, x) <= 1e-15);
  CHECK(model.eigenvalues.cwiseAbs().maxCoeff() <= 1e-25);
  CHECK(model.eigenvalues.minCoeff() >= 0.0);
  CHECK(model.residualEnergy(0) == 0.0);
  CHECK(model.componentsFor(0.0) == 0);
  CHECK(model.meanSquaredNorm == Approx(x.squaredNorm()).epsilon(1e-14));
}

TEST_CASE("CovarianceAccumulator: merge of two halves equals one pass over all", "[pca]") {
  std::mt19937_64 rng(7);
  const Eigen::MatrixXd b = randomOrthonormal(kDimI, 6, rng);
  const Eigen::MatrixXd x = lowRankSamples(smoothMean(kDimI), b, {9.0, 4.0, 2.0, 1.0, 0.5, 0.1}, 1500, rng);
  CovarianceAccumulator all(kDim), first(kDim), second(kDim);
  constexpr Eigen::Index split = 611;  // neither half a multiple of kBlock
  for (Eigen::Index j = 0; j < x.cols(); ++j) {
    all.add(x.col(j));
    (j < split ? first : second).add(x.col(j));
  }
  CovarianceAccumulator merged = first;
  merged.merge(second);
  CHECK(merged.sampleCount() == all.sampleCount());
  CHECK(merged.weightSum() == Approx(all.weightSum()).epsilon(1e-15));
  CHECK(relDiff(merged.mean(), all.mean()) <= 1e-12);
  CHECK(relDiff(merged.covariance(), all.covariance()) <= 1e-11);
  CHECK(merged.meanSquaredNorm() == Approx(all.meanSquaredNorm()).epsilon(1e-12));
  const Reference ref = twoPass(x);
  CHECK(relDiff(merged.covariance(), ref.cov) <= 1e-9);

  SECTION("merging into / from an empty accumulator") {
    CovarianceAccumulator empty(kDim);
    empty.merge(all);
    CHECK(empty.sampleCount() == all.sampleCount());
    CHECK(relDiff(empty.mean(), all.mean()) <= 1e-14);
    CHECK(relDiff(empty.covariance(), all.covariance()) <= 1e-14);
    CovarianceAccumulator copy = all;
    copy.merge(CovarianceAccumulator(kDim));
    CHECK(copy.sampleCount() == all.sampleCount());
    CHECK(relDiff(copy.covariance(), all.covariance()) <= 1e-14);
  }
  SECTION("merging a different dimension throws and leaves it unchanged") {
    CovarianceAccumulator copy = all;
    CovarianceAccumulator other(kDim - 1);
    other.add(Eigen::VectorXd::Ones(kDimI - 1));
    CHECK_THROWS_AS(copy.merge(other), InvalidInput);
    requireSameState(copy, all);
  }
}

TEST_CASE("CovarianceAccumulator: weights", "[pca]") {
  std::mt19937_64 rng(11);
  constexpr Eigen::Index d = 12;
  const Eigen::MatrixXd b = randomOrthonormal(d, 3, rng);
  const Eigen::MatrixXd x = lowRankSamples(smoothMean(d), b, {3.0, 2.0, 1.0}, 700, rng);

  SECTION("weight 2 equals adding twice") {
    CovarianceAccumulator twice(static_cast<std::size_t>(d)), weighted(static_cast<std::size_t>(d));
    for (Eigen::Index j = 0; j < x.cols(); ++j) {
      const bool doubled = (j % 3 == 0);
      weighted.add(x.col(j), doubled ? 2.0 : 1.0);
      twice.add(x.col(j));
      if (doubled) twice.add(x.col(j));
    }
    CHECK(weighted.weightSum() == Approx(twice.weightSum()).epsilon(1e-15));
    CHECK(relDiff(weighted.mean(), twice.mean()) <= 1e-13);
    CHECK(relDiff(weighted.covariance(), twice.covariance()) <= 1e-12);
    CHECK(weighted.meanSquaredNorm() == Approx(twice.meanSquaredNorm()).epsilon(1e-13));
    CHECK(weighted.sampleCount() == static_cast<std::size_t>(x.cols()));
    CHECK(twice.sampleCount() > weighted.sampleCount());
  }
  SECTION("arbitrary weights match the weighted two-pass formulas") {
    std::uniform_real_distribution<double> uw(0.1, 5.0);
    std::vector<double> w(static_cast<std::size_t>(x.cols()));
    for (auto& v : w) v = uw(rng);
    CovarianceAccumulator acc(static_cast<std::size_t>(d));
    for (Eigen::Index j = 0; j < x.cols(); ++j) acc.add(x.col(j), w[static_cast<std::size_t>(j)]);
    const Reference ref = twoPass(x, w);
    double wsum = 0.0;
    for (double v : w) wsum += v;
    CHECK(acc.weightSum() == Approx(wsum).epsilon(1e-12));
    CHECK(relDiff(acc.mean(), ref.mean) <= 1e-12);
    CHECK(relDiff(acc.covariance(), ref.cov) <= 1e-11);
    CHECK(acc.meanSquaredNorm() == Approx(ref.meanSquaredNorm).epsilon(1e-12));
  }
  SECTION("weight 0 adds nothing") {
    CovarianceAccumulator a(static_cast<std::size_t>(d)), z(static_cast<std::size_t>(d));
    for (Eigen::Index j = 0; j < 300; ++j) {
      a.add(x.col(j));
      z.add(x.col(j));
      z.add(x.col(j + 300) * 1e3, 0.0);
    }
    CHECK(z.sampleCount() == a.sampleCount());
    CHECK(z.weightSum() == a.weightSum());
    CHECK(relDiff(z.mean(), a.mean()) <= 1e-14);
    CHECK(relDiff(z.covariance(), a.covariance()) <= 1e-13);
  }
}

TEST_CASE("CovarianceAccumulator keeps a unit variance under a 1e6 offset", "[pca]") {
  // A naive Σx² − (Σx)²/N would lose ~1e12·ε ≈ 2e-4 of the unit variance; the blocked, centred
  // update keeps it to ~1e-10. The reference is a two-pass computation in long double.
  std::mt19937_64 rng(99);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr Eigen::Index d = 40;
  constexpr Eigen::Index n = 3000;
  Eigen::MatrixXd x(d, n);
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < d; ++i) x(i, j) = 1e6 + normal(rng);
  CovarianceAccumulator acc(static_cast<std::size_t>(d));
  for (Eigen::Index j = 0; j < n; ++j) acc.add(x.col(j));
  const Reference ref = twoPass(x);
  CHECK(relDiff(acc.mean(), ref.mean) <= 1e-13);
  const Eigen::MatrixXd cov = acc.covariance();
  CHECK((cov - ref.cov).cwiseAbs().maxCoeff() <= 1e-8);
  // The variance itself is ≈ 1 (sampling: ±5·√(2/N) ≈ 0.13).
  for (Eigen::Index i = 0; i < d; ++i) CHECK(cov(i, i) == Approx(1.0).epsilon(0.15));
  // Offset and per-block means: merging halves must not lose it either.
  CovarianceAccumulator a(static_cast<std::size_t>(d)), b(static_cast<std::size_t>(d));
  for (Eigen::Index j = 0; j < n; ++j) (j < 1000 ? a : b).add(x.col(j));
  a.merge(b);
  CHECK((a.covariance() - ref.cov).cwiseAbs().maxCoeff() <= 1e-8);
  const PcaModel model = computePca(acc);
  CHECK(model.eigenvalues(0) == Approx(1.0).epsilon(0.5));
  CHECK(model.eigenvalues(d - 1) == Approx(1.0).epsilon(0.5));
}

TEST_CASE("CovarianceAccumulator and computePca reject bad input", "[pca]") {
  CHECK_THROWS_AS(CovarianceAccumulator(0), InvalidInput);

  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr std::size_t d = 8;
  auto sample = [&] {
    Eigen::VectorXd v(static_cast<Eigen::Index>(d));
    for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = normal(rng);
    return v;
  };
  std::vector<Eigen::VectorXd> good;
  for (int i = 0; i < 300; ++i) good.push_back(sample());  // spans a block boundary

  SECTION("empty: no covariance, no PCA") {
    CovarianceAccumulator acc(d);
    CHECK_THROWS_AS(acc.covariance(), InvalidInput);
    CHECK_THROWS_AS(computePca(acc), InvalidInput);
    acc.add(good[0]);
    CHECK_THROWS_AS(computePca(acc), InvalidInput);  // one sample
    acc.add(good[1], 0.0);
    CHECK_THROWS_AS(computePca(acc), InvalidInput);  // a weight-0 sample is no sample
    acc.add(good[2], 7.0);
    CHECK_NOTHROW(computePca(acc));
  }
  SECTION("a rejected sample leaves the accumulator unchanged") {
    CovarianceAccumulator acc(d), reference(d);
    for (std::size_t i = 0; i < 130; ++i) {
      acc.add(good[i]);
      reference.add(good[i]);
    }
    Eigen::VectorXd nan = good[200];
    nan(3) = std::numeric_limits<double>::quiet_NaN();
    Eigen::VectorXd inf = good[201];
    inf(0) = std::numeric_limits<double>::infinity();
    CHECK_THROWS_AS(acc.add(Eigen::VectorXd::Ones(static_cast<Eigen::Index>(d - 1))), InvalidInput);
    CHECK_THROWS_AS(acc.add(Eigen::VectorXd::Ones(static_cast<Eigen::Index>(d + 1))), InvalidInput);
    CHECK_THROWS_AS(acc.add(nan), InvalidInput);
    CHECK_THROWS_AS(acc.add(inf), InvalidInput);
    CHECK_THROWS_AS(acc.add(good[202], -1.0), InvalidInput);
    CHECK_THROWS_AS(acc.add(good[203], std::numeric_limits<double>::quiet_NaN()), InvalidInput);
    CHECK_THROWS_AS(acc.add(good[204], std::numeric_limits<double>::infinity()), InvalidInput);
    requireSameState(acc, reference);
    // Nothing of the rejected samples surfaces later, across the next block flush either.
    for (std::size_t i = 130; i < good.size(); ++i) {
      acc.add(good[i]);
      reference.add(good[i]);
    }
    requireSameState(acc, reference);
  }
}

// ---------------------------------------------------------------------------------------------
// Saturation
// ---------------------------------------------------------------------------------------------

namespace {
/// The paper's form (Fig. 8) with a scale: x = sign(x̃)(x̃²/s + |x̃|).
double paperInverse(double xt, double s) {
  return std::copysign(xt * xt / s + std::abs(xt), xt);
}
std::vector<double> logGrid(double lo, double hi, int count) {
  std::vector<double> v;
  for (int i = 0; i < count; ++i)
    v.push_back(lo * std::pow(hi / lo, static_cast<double>(i) / static_cast<double>(count - 1)));
  return v;
}
}  // namespace

TEST_CASE("Saturation: round trip over 16 decades, odd, monotone", "[pca]") {
  for (double s : {1e-3, 1.0, 37.5, 2.5e4}) {
    INFO("scale " << s);
    const Saturation sat(s);
    REQUIRE_FALSE(sat.isIdentity());
    REQUIRE(sat.scale() == s);
    CHECK(sat.forward(0.0) == 0.0);
    CHECK(sat.inverse(0.0) == 0.0);
    for (double m : logGrid(1e-8, 1e8, 161)) {
      for (double sign : {1.0, -1.0}) {
        const double x = sign * m * s;
        INFO("x = " << x);
        const double xt = sat.forward(x);
        CHECK(std::abs(sat.inverse(xt) - x) <= 1e-12 * std::abs(x));
        // odd
        CHECK(std::abs(sat.forward(-x) + xt) <= 1e-15 * std::abs(xt));
        // the paper's form: x = sign(x̃)(x̃²/s + |x̃|), evaluated independently
        CHECK(std::abs(paperInverse(xt, s) - x) <= 1e-12 * std::abs(x));
        CHECK(std::abs(sat.inverse(xt) - paperInverse(xt, s)) <= 1e-13 * std::abs(x));
        // same sign, compressed: |x̃| ≤ |x|
        CHECK(xt * x > 0.0);
        CHECK(std::abs(xt) <= std::abs(x));
      }
    }
    // Strictly increasing on a fine grid through zero.
    double previous = sat.forward(-1e3 * s);
    for (int i = -1999; i <= 2000; ++i) {
      const double x = 1e3 * s * static_cast<double>(i) / 2000.0;
      const double xt = sat.forward(x);
      CHECK(xt > previous);
      previous = xt;
    }
  }
}

TEST_CASE("Saturation: linear below the scale, √(s|x|) above it", "[pca]") {
  for (double s : {0.02, 1.0, 800.0}) {
    INFO("scale " << s);
    const Saturation sat(s);
    // g⁻¹(y) = y − y² + 2y³ − … for small y > 0: forward(x)/x − 1 ≈ −|x|/s.
    for (double y : logGrid(1e-5, 1e-2, 31)) {
      for (double sign : {1.0, -1.0}) {
        const double x = sign * y * s;
        const double deviation = 1.0 - sat.forward(x) / x;
        INFO("y = " << y);
        CHECK(deviation >= 0.97 * y);
        CHECK(deviation <= 1.03 * y);
      }
    }
    // √(1 + 4y) = 2√y + 1/(4√y) + O(y^-3/2): forward(x) = √(s|x|) − s/2 + s/(8√y) + O(s·y^-3/2).
    for (double y : logGrid(1e2, 1e10, 33)) {
      const double x = y * s;
      const double xt = sat.forward(x);
      INFO("y = " << y);
      CHECK(xt / std::sqrt(s * x) == Approx(1.0).epsilon(1.0 / std::sqrt(y)));
      const double leading = std::sqrt(s * x) - 0.5 * s + s / (8.0 * std::sqrt(y));
      CHECK(std::abs(xt - leading) <= s * (0.02 / std::pow(y, 1.5)) + 1e-14 * xt);
      CHECK(sat.forward(-x) == Approx(-xt).epsilon(1e-15));
    }
  }
}

TEST_CASE("Saturation: derivative and vector forms", "[pca]") {
  const double s = 3.0;
  const Saturation sat(s);
  CHECK(sat.derivative(0.0) == Approx(1.0).epsilon(1e-15));
  for (double m : logGrid(1e-6, 1e6, 49)) {
    for (double sign : {1.0, -1.0}) {
      const double x = sign * m * s;
      INFO("x = " << x);
      // dx̃/dx = 1/(dx/dx̃) = 1/(1 + 2|x̃|/s) = 1/√(1 + 4|x|/s)
      const double analytic = 1.0 / std::sqrt(1.0 + 4.0 * std::abs(x) / s);
      CHECK(sat.derivative(x) == Approx(analytic).epsilon(1e-12));
      CHECK(sat.derivative(x) == Approx(1.0 / (1.0 + 2.0 * std::abs(sat.forward(x)) / s)).epsilon(1e-12));
      // central difference with h ≪ |x| (sat is C¹ but not C² at 0, so never straddle it);
      // truncation O(h²f'''/f') ≲ 1e-8 relative, rounding O(ε·f/h) ≲ 1e-11
      const double h = 1e-4 * std::abs(x);
      const double fd = (sat.forward(x + h) - sat.forward(x - h)) / (2.0 * h);
      CHECK(sat.derivative(x) == Approx(fd).epsilon(1e-6));
      CHECK(sat.derivative(x) > 0.0);
      CHECK(sat.derivative(-x) == Approx(sat.derivative(x)).epsilon(1e-15));
    }
  }
  Eigen::VectorXd x(7);
  x << -1e5, -3.0, -1e-4, 0.0, 2e-3, 3.0, 4e7;
  const Eigen::VectorXd xt = sat.forward(x);
  const Eigen::VectorXd back = sat.inverse(xt);
  REQUIRE(xt.size() == x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    CHECK(xt(i) == sat.forward(x(i)));
    CHECK(back(i) == sat.inverse(xt(i)));
    CHECK(std::abs(back(i) - x(i)) <= 1e-12 * std::abs(x(i)));
  }
}

TEST_CASE("Saturation: identity and bad scales", "[pca]") {
  const Saturation id = Saturation::identity();
  CHECK(id.isIdentity());
  CHECK(id.scale() == 0.0);
  for (double x : {-1e12, -2.5, -1e-300, 0.0, 1e-9, 0.75, 3e8}) {
    CHECK(id.forward(x) == x);
    CHECK(id.inverse(x) == x);
    CHECK(id.derivative(x) == 1.0);
  }
  Eigen::VectorXd v(3);
  v << -4.0, 0.5, 1e9;
  CHECK((id.forward(v) - v).cwiseAbs().maxCoeff() == 0.0);
  CHECK((id.inverse(v) - v).cwiseAbs().maxCoeff() == 0.0);

  CHECK_THROWS_AS(Saturation(0.0), InvalidInput);
  CHECK_THROWS_AS(Saturation(-1.0), InvalidInput);
  CHECK_THROWS_AS(Saturation(std::numeric_limits<double>::quiet_NaN()), InvalidInput);
  CHECK_THROWS_AS(Saturation(std::numeric_limits<double>::infinity()), InvalidInput);
  CHECK_NOTHROW(Saturation(1e-300));
}

TEST_CASE("saturationScaleFor: the quantile of the valid values", "[pca]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> values{7.0, -3.0, 2.0, nan, 9.0, 0.0, 1.0, inf, 5.0, -inf, 3.0, 8.0, -0.5, 4.0, 6.0};
  // valid: 1 … 9 (nine values) — the quantile definitions agree at these points
  CHECK(saturationScaleFor(values) == Approx(5.0).epsilon(1e-15));
  CHECK(saturationScaleFor(values, 0.5) == Approx(5.0).epsilon(1e-15));
  CHECK(saturationScaleFor(values, 0.0) == Approx(1.0).epsilon(1e-15));
  CHECK(saturationScaleFor(values, 1.0) == Approx(9.0).epsilon(1e-15));
  CHECK(saturationScaleFor(values, 0.25) == Approx(3.0).epsilon(1e-15));
  CHECK(saturationScaleFor(values, 0.75) == Approx(7.0).epsilon(1e-15));
  CHECK(saturationScaleFor({42.0}) == Approx(42.0).epsilon(1e-15));
  // A highlight orders of magnitude above the body does not move the median.
  std::vector<double> body;
  for (int i = 1; i <= 101; ++i) body.push_back(static_cast<double>(i));
  const double median = saturationScaleFor(body);
  for (int i = 0; i < 40; ++i) body.push_back(1e6);
  CHECK(median == Approx(51.0).epsilon(1e-15));
  CHECK(saturationScaleFor(body) < 100.0);
  // The result is a valid scale.
  CHECK_NOTHROW(Saturation(saturationScaleFor(values)));

  CHECK_THROWS_AS(saturationScaleFor({}), InvalidInput);
  CHECK_THROWS_AS(saturationScaleFor({0.0, -1.0, nan, inf, -inf}), InvalidInput);
  CHECK_THROWS_AS(saturationScaleFor(values, -0.1), InvalidInput);
  CHECK_THROWS_AS(saturationScaleFor(values, 1.1), InvalidInput);
  CHECK_THROWS_AS(saturationScaleFor(values, nan), InvalidInput);
}
