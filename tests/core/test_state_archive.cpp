// test_state_archive.cpp — a run's state as bytes and back (the resume checkpoint): what is read
// back continues exactly as the original would (to the bit), and bytes that are short or lie
// about a length are refused naming where, never a crash or a huge allocation.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "brrdf/core/calibration.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/state_archive.hpp"
#include "brrdf/core/table.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

struct Nested {
  std::map<double, std::vector<float>> series;
  std::optional<std::string> label;
  std::set<std::size_t> chosen;
  std::vector<bool> flags;
  Eigen::MatrixXf image;
  std::vector<std::pair<std::size_t, double>> levels;
  template <class Archive>
  void visitState(Archive& a) {
    a(series, label, chosen, flags, image, levels);
  }
};

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

TEST_CASE("state archive: nested containers, matrices and optionals read back equal") {
  Nested in;
  in.series = {{5.0, {1.5f, -2.0f}}, {70.0, {}}};
  in.label = "β 70°";
  in.chosen = {3, 17, 4};
  in.flags = {true, false, true, true};
  in.image = Eigen::MatrixXf::Random(3, 7);
  in.levels = {{2, 0.25}, {9, 1e-300}};
  StateWriter w;
  w(in, std::string("tail"), 42u);
  Nested out;
  std::string tail;
  unsigned answer = 0;
  StateReader r(w.bytes());
  r(out, tail, answer);
  CHECK(r.atEnd());
  CHECK(out.series == in.series);
  CHECK(out.label == in.label);
  CHECK(out.chosen == in.chosen);
  CHECK(out.flags == in.flags);
  CHECK(out.image == in.image);
  CHECK(out.levels == in.levels);
  CHECK(tail == "tail");
  CHECK(answer == 42u);
}

TEST_CASE("state archive: short bytes and lying lengths are refused naming the offset") {
  Nested in;
  in.series = {{1.0, std::vector<float>(1000, 1.0f)}};
  StateWriter w;
  w(in);
  const std::vector<std::uint8_t> whole = w.bytes();
  // Every truncation fails cleanly.
  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, whole.size() / 2, whole.size() - 1}) {
    StateReader r(std::span<const std::uint8_t>(whole.data(), cut));
    Nested out;
    CHECK_THROWS_AS(r(out), InvalidInput);
  }
  // A length of 2⁶⁰ floats is refused before anything is allocated.
  std::vector<std::uint8_t> lying = whole;
  const std::uint64_t huge = 1ull << 60;
  std::memcpy(lying.data() + 8 + 8, &huge, sizeof huge);  // the first vector's length, after the map's size and key
  StateReader r(lying);
  Nested out;
  CHECK_THROWS_WITH(r(out), Contains("runs past its end"));
}

TEST_CASE("state archive: a covariance accumulator read back mid-block continues to the same bits") {
  std::mt19937 random(7);
  std::normal_distribution<double> normal;
  const auto sample = [&] {
    Eigen::VectorXd x(6);
    for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = normal(random) * static_cast<double>(i + 1);
    return x;
  };
  CovarianceAccumulator original(6);
  for (int i = 0; i < 300; ++i) original.add(sample(), 1.0 + (i % 3));  // one block reduced, 44 pending
  StateWriter w;
  w(original);
  CovarianceAccumulator restored(1);
  StateReader r(w.bytes());
  r(restored);
  CHECK(r.atEnd());
  for (int i = 0; i < 500; ++i) {
    const Eigen::VectorXd x = sample();
    original.add(x), restored.add(x);
  }
  CHECK(restored.sampleCount() == original.sampleCount());
  const Eigen::MatrixXd a = original.covariance(), b = restored.covariance();
  for (Eigen::Index i = 0; i < a.size(); ++i) CHECK(sameBits(a.data()[i], b.data()[i]));
  CHECK(sameBits(original.meanSquaredNorm(), restored.meanSquaredNorm()));
}

TEST_CASE("state archive: a covariance accumulator whose totals no samples give is refused") {
  // Written field by field as the accumulator writes itself: the shapes consistent, the totals
  // not. Read back, a later covariance() would meet "samples but no weight" (found by the fuzzer).
  const auto bytes = [](std::uint64_t count, double weight, std::vector<double> pendingWeights) {
    StateWriter w;
    std::uint64_t dimension = 2, pending = pendingWeights.size();
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(2);
    Eigen::MatrixXd scatter = Eigen::MatrixXd::Zero(2, 2);
    Eigen::MatrixXd block = Eigen::MatrixXd::Ones(2, static_cast<Eigen::Index>(pending));
    double sumSquaredNorm = 0.0;
    w(dimension, pending, weight, count, mean, scatter, sumSquaredNorm);
    w(block, pendingWeights);
    return w.bytes();
  };
  const auto read = [](const std::vector<std::uint8_t>& b) {
    CovarianceAccumulator acc(1);
    StateReader r(b);
    r(acc);
    return acc;
  };
  CHECK(read(bytes(3, 2.5, {1.0})).sampleCount() == 4);  // consistent: accepted
  CHECK_THROWS_WITH(read(bytes(5, 0.0, {})), Contains("checkpoint") && Contains("totals"));
  CHECK_THROWS_WITH(read(bytes(0, 1.0, {})), Contains("totals"));
  CHECK_THROWS_WITH(read(bytes(1, -1.0, {})), Contains("totals"));
  CHECK_THROWS_WITH(read(bytes(0, 0.0, {0.0})), Contains("totals"));
  CHECK_THROWS_WITH(read(bytes(0, 0.0, {std::nan("")})), Contains("totals"));
}

TEST_CASE("state archive: a binned table keeps only its used bins, reads back equal and refuses another shape") {
  BinnedTable table(4, 8);
  std::vector<std::int32_t> bins(100);
  std::vector<float> values(100);
  for (std::size_t i = 0; i < 100; ++i) bins[i] = static_cast<std::int32_t>((i * 37) % 512), values[i] = 0.01f * static_cast<float>(i);
  table.accumulate(1, bins, values);
  table.accumulate(1, bins, values);
  table.addSample(3, 511, 2.5f);
  StateWriter w;
  w(table);
  CHECK(w.bytes().size() < 4 * 512 * sizeof(BinStats));  // two pairs, a fraction of their bins
  BinnedTable back(4, 8);
  StateReader r(w.bytes());
  r(back);
  CHECK(r.atEnd());
  for (std::size_t p = 0; p < 4; ++p) {
    CHECK(back.hasData(p) == table.hasData(p));
    for (std::size_t b = 0; b < table.binCount(); ++b) {
      CHECK(back.stats(p, b).count == table.stats(p, b).count);
      CHECK(back.stats(p, b).mean == table.stats(p, b).mean);
      CHECK(back.stats(p, b).m2 == table.stats(p, b).m2);
      CHECK(back.state(p, b) == table.state(p, b));
    }
  }
  BinnedTable other(4, 16);
  StateReader again(w.bytes());
  CHECK_THROWS_WITH(again(other), Contains("4 pairs × 512 bins"));
}
