// test_table.cpp — binned table statistics, merging, slices and the diffusion fill.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "brrdf/core/diffusion.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/table.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {
std::size_t flat(int n, int i, int j, int k) { return static_cast<std::size_t>((i * n + j) * n + k); }
}  // namespace

TEST_CASE("bins keep count, mean and sample variance of what they received", "[table]") {
  BinnedTable table(3, 8);
  const std::vector<std::int32_t> bins{5, 5, 5, -1, 7, 5};
  const std::vector<float> values{1.0f, 2.0f, 3.0f, 99.0f, 10.0f, NAN};
  CHECK(table.accumulate(1, bins, values) == 4);  // −1 and NaN skipped
  const BinStats s = table.stats(1, 5);
  CHECK(s.count == 3);
  CHECK(s.mean == Approx(2.0));
  CHECK(s.variance() == Approx(1.0));  // sample variance of {1, 2, 3}
  CHECK(table.state(1, 5) == BinState::kMeasured);
  CHECK(table.state(1, 6) == BinState::kEmpty);
  CHECK_FALSE(table.hasData(0));  // untouched pairs cost nothing
  // A clipped pixel (a lower bound) is left out; one below the noise floor is kept.
  const std::vector<std::uint8_t> flags{0, kHdrClipped, 0, 0, 0, 0};
  table.accumulate(2, bins, values, flags);
  CHECK(table.stats(2, 5).count == 2);
  const std::vector<std::uint8_t> dim{0, kHdrBelowNoiseFloor, 0, 0, 0, 0};
  table.accumulate(0, bins, values, dim);
  CHECK(table.stats(0, 5).count == 3);
}

TEST_CASE("a dim bin's mean stays unbiased: pixels below the noise floor are kept", "[table]") {
  // A pair whose truth is 0.2 σ: most pixels read below 3 σ and are flagged below the floor.
  // Dropping them would leave the mean of the > 3 σ tail (≈ 3.3 σ); keeping them gives 0.2 σ.
  std::mt19937 rng(11);
  std::normal_distribution<float> pixel(0.2f, 1.0f);
  std::vector<float> values(20000);
  std::vector<std::uint8_t> flags(values.size());
  std::vector<std::int32_t> bins(values.size(), 7);
  for (std::size_t i = 0; i < values.size(); ++i) {
    values[i] = pixel(rng);
    flags[i] = values[i] * values[i] < 9.0f ? kHdrBelowNoiseFloor : kHdrValid;
  }
  BinnedTable table(1, 4);
  CHECK(table.accumulate(0, bins, values, flags) == values.size());
  CHECK(table.stats(0, 7).mean == Approx(0.2).margin(0.03));  // 4 standard errors
}

TEST_CASE("merging tables equals accumulating everything into one", "[table]") {
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(5.0f, 2.0f);
  std::uniform_int_distribution<std::int32_t> bin(0, 63);
  BinnedTable all(2, 4), a(2, 4), b(2, 4);
  for (int frame = 0; frame < 6; ++frame) {
    std::vector<std::int32_t> idx(500);
    std::vector<float> v(500);
    for (std::size_t i = 0; i < idx.size(); ++i) { idx[i] = bin(rng); v[i] = noise(rng); }
    all.accumulate(frame % 2, idx, v);
    (frame < 3 ? a : b).accumulate(frame % 2, idx, v);
  }
  a.merge(b);
  for (std::size_t p = 0; p < 2; ++p)
    for (std::size_t k = 0; k < 64; ++k) {
      REQUIRE(a.stats(p, k).count == all.stats(p, k).count);
      REQUIRE(a.stats(p, k).mean == Approx(all.stats(p, k).mean).epsilon(1e-5));
      REQUIRE(a.stats(p, k).variance() == Approx(all.stats(p, k).variance()).epsilon(1e-4));
    }
  CHECK_THROWS_WITH(a.merge(BinnedTable(2, 8)), Contains("cannot merge"));
}

TEST_CASE("diffusion fill reproduces a linear field exactly inside the data", "[table][diffusion]") {
  const int n = 16;
  const auto linear = [](int i, int j, int k) { return 3.0 + 0.5 * i - 0.25 * j + 0.125 * k; };
  BinnedTable table(1, n);
  std::mt19937 rng(3);
  std::bernoulli_distribution drop(0.6);
  std::size_t holes = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const bool onFace = i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 || k == n - 1;
        const bool block = i >= 4 && i < 12 && j >= 5 && j < 11 && k >= 3 && k < 13;  // a big hole
        if (!onFace && (block || drop(rng))) { ++holes; continue; }
        table.addSample(0, flat(n, i, j, k), static_cast<float>(linear(i, j, k)));
      }
  const FillReport report = table.fillEmpty(0);
  CHECK(report.converged);
  CHECK(report.filledBins == holes);
  double worst = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const std::size_t b = flat(n, i, j, k);
        CHECK(table.state(0, b) != BinState::kEmpty);
        worst = std::max(worst, std::abs(double{table.stats(0, b).mean} - linear(i, j, k)));
      }
  CHECK(worst < 1e-4);  // float storage; the solve itself converges to 1e-7 of the range
  // Filled bins stay marked as filled, with no count: they are not measurements.
  CHECK(table.state(0, flat(n, 8, 8, 8)) == BinState::kFilled);
  CHECK(table.stats(0, flat(n, 8, 8, 8)).count == 0);
  // A later measurement replaces the guess.
  table.addSample(0, flat(n, 8, 8, 8), 42.0f);
  CHECK(table.state(0, flat(n, 8, 8, 8)) == BinState::kMeasured);
  CHECK(table.stats(0, flat(n, 8, 8, 8)).mean == 42.0f);
}

TEST_CASE("diffusion never overshoots the data and extrapolates flat at the faces", "[diffusion]") {
  const int n = 12;
  std::vector<double> values(static_cast<std::size_t>(n * n * n), 0.0);
  std::vector<std::uint8_t> known(values.size(), 0);
  // Data only at θh index 6..11 (a turntable sweep that never reached small half angles).
  for (int i = 6; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        values[flat(n, i, j, k)] = std::sin(0.3 * i) + 0.1 * j * k;
        known[flat(n, i, j, k)] = 1;
      }
  const DiffusionResult r = diffuseFill(values, known, n);
  CHECK(r.converged);
  double lo = 1e9, hi = -1e9;
  for (std::size_t c = 0; c < values.size(); ++c)
    if (known[c]) { lo = std::min(lo, values[c]); hi = std::max(hi, values[c]); }
  for (std::size_t c = 0; c < values.size(); ++c) {
    REQUIRE(values[c] >= lo - 1e-9);
    REQUIRE(values[c] <= hi + 1e-9);
  }
  // Zero flux: data that vary only along θh are continued flat past the last measured row.
  std::fill(values.begin(), values.end(), 0.0);
  for (int i = 6; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) values[flat(n, i, j, k)] = std::sin(0.3 * i);
  REQUIRE(diffuseFill(values, known, n).converged);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        REQUIRE(values[flat(n, i, j, k)] == Approx(std::sin(0.3 * 6)).margin(1e-5));
}

TEST_CASE("slices and bispectral samples read the table back", "[table]") {
  const PairSet pairs;
  BinnedTable table(pairs.size(), 4);
  const std::size_t bin = flat(4, 1, 2, 3);
  for (std::size_t p = 0; p < pairs.size(); ++p) table.addSample(p, bin, static_cast<float>(p));
  const Eigen::VectorXf sample = table.sample(bin);
  CHECK(sample.size() == 170);
  CHECK(sample[169] == 169.0f);
  const Eigen::MatrixXf m = table.sampleMatrix(bin, pairs);
  CHECK(m.rows() == 17);
  CHECK(m.cols() == 18);
  CHECK(m(0, 0) == 0.0f);                                   // (λi 380, λo 400) = pair 0
  CHECK(m(16, 0) == 16.0f);                                 // (380, 720)
  CHECK(m(0, 1) == 17.0f);                                  // (400, 400), the first diagonal
  CHECK(m(0, 17) == 0.0f);                                  // (720, 400): impossible, stays 0
  CHECK(table.slice(5, 2, 3)(1, 2) == 5.0f);                // φd fixed: rows θh, cols θd
  CHECK(table.slice(5, 0, 1)(2, 3) == 5.0f);                // θh fixed: rows θd, cols φd
  CHECK(table.slice(5, 1, 2)(1, 3) == 5.0f);                // θd fixed: rows θh, cols φd
  CHECK(table.slice(5, 1, 2)(0, 0) == 0.0f);
}

TEST_CASE("table refuses bad shapes and indices", "[table][bad-input]") {
  CHECK_THROWS_WITH(BinnedTable(0, 32), Contains("at least one"));
  CHECK_THROWS_WITH(BinnedTable(170, 1), Contains("resolution"));
  BinnedTable table(2, 4);
  const std::vector<std::int32_t> bins{0, 1};
  const std::vector<float> one{1.0f};
  CHECK_THROWS_WITH(table.accumulate(0, bins, one), Contains("bin-index image has 2 pixels"));
  CHECK_THROWS_WITH(table.accumulate(5, bins, std::vector<float>{1, 2}), Contains("pair 5 out of range"));
  CHECK_THROWS_WITH(table.accumulate(0, std::vector<std::int32_t>{64, 0}, std::vector<float>{1, 2}),
                    Contains("holds 64"));
  CHECK_THROWS_WITH(table.slice(0, 3, 0), Contains("axis"));
  CHECK_THROWS_WITH(table.addSample(0, 1, INFINITY), Contains("not finite"));
}
