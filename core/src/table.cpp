// table.cpp — the binned bispectral BRRDF with per-bin Welford statistics.
#include "brrdf/core/table.hpp"

#include <cmath>
#include <string>

#include "brrdf/core/diffusion.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/hdr.hpp"

namespace brrdf {

BinnedTable::BinnedTable(std::size_t pairCount, int resolution) : resolution_(resolution) {
  if (pairCount == 0) throw InvalidInput("binned table: needs at least one wavelength pair");
  if (resolution < 2 || resolution > 256)
    throw InvalidInput("binned table: resolution must lie in [2, 256] bins per axis, got " +
                       std::to_string(resolution));
  const auto n = static_cast<std::size_t>(resolution);
  binCount_ = n * n * n;
  slabs_.resize(pairCount);
}

void BinnedTable::checkPair(std::size_t pair) const {
  if (pair >= slabs_.size())
    throw InvalidInput("binned table: pair " + std::to_string(pair) + " out of range (" +
                       std::to_string(slabs_.size()) + " pairs)");
}

void BinnedTable::checkBin(std::size_t bin) const {
  if (bin >= binCount_)
    throw InvalidInput("binned table: bin " + std::to_string(bin) + " out of range (" +
                       std::to_string(binCount_) + " bins)");
}

BinnedTable::Slab& BinnedTable::slab(std::size_t pair) {
  checkPair(pair);
  if (!slabs_[pair]) {
    slabs_[pair] = std::make_unique<Slab>();
    slabs_[pair]->stats.resize(binCount_);
    slabs_[pair]->state.assign(binCount_, BinState::kEmpty);
  }
  return *slabs_[pair];
}

bool BinnedTable::hasData(std::size_t pair) const {
  checkPair(pair);
  return slabs_[pair] != nullptr;
}

namespace {
// Welford's update: numerically stable in float even for thousands of samples per bin.
inline void welford(BinStats& s, float x) {
  ++s.count;
  const float delta = x - s.mean;
  s.mean += delta / static_cast<float>(s.count);
  s.m2 += delta * (x - s.mean);
}
}  // namespace

std::size_t BinnedTable::accumulate(std::size_t pair, std::span<const std::int32_t> binIndex,
                                    std::span<const float> values,
                                    std::span<const std::uint8_t> flags) {
  if (binIndex.size() != values.size())
    throw InvalidInput("binned table: bin-index image has " + std::to_string(binIndex.size()) +
                       " pixels but the radiance image " + std::to_string(values.size()));
  if (!flags.empty() && flags.size() != values.size())
    throw InvalidInput("binned table: flag image has " + std::to_string(flags.size()) +
                       " pixels but the radiance image " + std::to_string(values.size()));
  const auto bins = static_cast<std::int64_t>(binCount_);
  for (const std::int32_t b : binIndex)
    if (b >= bins || b < -1)
      throw InvalidInput("binned table: bin-index image holds " + std::to_string(b) +
                         ", outside [−1, " + std::to_string(binCount_ - 1) + "]");
  Slab& s = slab(pair);
  std::size_t taken = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::int32_t b = binIndex[i];
    // Only a clipped pixel is left out: its value is a lower bound. A pixel below the noise floor
    // is an unbiased (if noisy) estimate; dropping it would keep only the dim bins' upward noise
    // and bias them high by about their noise (what a metered bracket's floor allows).
    if (b < 0 || (!flags.empty() && (flags[i] & kHdrClipped) != 0) || !std::isfinite(values[i])) continue;
    const auto bin = static_cast<std::size_t>(b);
    if (s.state[bin] == BinState::kFilled) s.stats[bin] = {};  // a measurement replaces a guess
    welford(s.stats[bin], values[i]);
    s.state[bin] = BinState::kMeasured;
    ++taken;
  }
  return taken;
}

void BinnedTable::addSample(std::size_t pair, std::size_t bin, float value) {
  checkBin(bin);
  if (!std::isfinite(value))
    throw InvalidInput("binned table: sample for pair " + std::to_string(pair) + ", bin " +
                       std::to_string(bin) + " is not finite");
  Slab& s = slab(pair);
  if (s.state[bin] == BinState::kFilled) s.stats[bin] = {};
  welford(s.stats[bin], value);
  s.state[bin] = BinState::kMeasured;
}

void BinnedTable::merge(const BinnedTable& other) {
  if (other.pairCount() != pairCount() || other.resolution_ != resolution_)
    throw InvalidInput("binned table: cannot merge a " + std::to_string(other.pairCount()) +
                       "-pair " + std::to_string(other.resolution_) + "³ table into a " +
                       std::to_string(pairCount()) + "-pair " + std::to_string(resolution_) +
                       "³ one");
  for (std::size_t p = 0; p < slabs_.size(); ++p) {
    if (!other.slabs_[p]) continue;
    const Slab& o = *other.slabs_[p];
    Slab& s = slab(p);
    for (std::size_t b = 0; b < binCount_; ++b) {
      if (s.state[b] == BinState::kFilled) {
        s.stats[b] = {};
        s.state[b] = BinState::kEmpty;
      }
      if (o.state[b] != BinState::kMeasured) continue;
      BinStats& a = s.stats[b];
      const BinStats& c = o.stats[b];
      // Chan, Golub & LeVeque's pairwise combination of two Welford states.
      const double na = a.count, nc = c.count, nt = na + nc;
      const double delta = double{c.mean} - double{a.mean};
      a.mean = static_cast<float>(double{a.mean} + delta * nc / nt);
      a.m2 = static_cast<float>(double{a.m2} + double{c.m2} + delta * delta * na * nc / nt);
      a.count += c.count;
      s.state[b] = BinState::kMeasured;
    }
  }
}

BinStats BinnedTable::stats(std::size_t pair, std::size_t bin) const {
  checkPair(pair);
  checkBin(bin);
  return slabs_[pair] ? slabs_[pair]->stats[bin] : BinStats{};
}

BinState BinnedTable::state(std::size_t pair, std::size_t bin) const {
  checkPair(pair);
  checkBin(bin);
  return slabs_[pair] ? slabs_[pair]->state[bin] : BinState::kEmpty;
}

std::vector<float> BinnedTable::means(std::size_t pair) const {
  checkPair(pair);
  std::vector<float> out(binCount_, 0.0f);
  if (slabs_[pair])
    for (std::size_t b = 0; b < binCount_; ++b) out[b] = slabs_[pair]->stats[b].mean;
  return out;
}

FillReport BinnedTable::fillEmpty(std::size_t pair) {
  checkPair(pair);
  FillReport report;
  if (!slabs_[pair]) return report;
  Slab& s = *slabs_[pair];
  std::vector<double> values(binCount_);
  std::vector<std::uint8_t> known(binCount_);
  bool anyMeasured = false;
  for (std::size_t b = 0; b < binCount_; ++b) {
    known[b] = s.state[b] == BinState::kMeasured ? 1 : 0;
    values[b] = known[b] ? double{s.stats[b].mean} : 0.0;
    anyMeasured = anyMeasured || known[b];
  }
  if (!anyMeasured) return report;  // nothing to diffuse from: the pair stays empty
  const DiffusionResult solve = diffuseFill(values, known, resolution_);
  report.iterations = solve.iterations;
  report.maxUpdate = solve.maxUpdate;
  report.converged = solve.converged;
  for (std::size_t b = 0; b < binCount_; ++b) {
    if (known[b]) continue;
    s.stats[b] = BinStats{0, static_cast<float>(values[b]), 0.0f};
    s.state[b] = BinState::kFilled;
    ++report.filledBins;
  }
  return report;
}

Eigen::VectorXf BinnedTable::sample(std::size_t bin) const {
  checkBin(bin);
  Eigen::VectorXf out = Eigen::VectorXf::Zero(static_cast<Eigen::Index>(slabs_.size()));
  for (std::size_t p = 0; p < slabs_.size(); ++p)
    if (slabs_[p] && slabs_[p]->state[bin] != BinState::kEmpty)
      out[static_cast<Eigen::Index>(p)] = slabs_[p]->stats[bin].mean;
  return out;
}

Eigen::MatrixXf BinnedTable::sampleMatrix(std::size_t bin, const PairSet& pairs) const {
  if (pairs.size() != slabs_.size())
    throw InvalidInput("binned table: pair set has " + std::to_string(pairs.size()) +
                       " pairs, the table " + std::to_string(slabs_.size()));
  const Eigen::VectorXf v = sample(bin);
  Eigen::MatrixXf m = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(pairs.emissionGrid().size()),
                                            static_cast<Eigen::Index>(pairs.excitationGrid().size()));
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const auto row = *pairs.emissionGrid().indexOf(pairs[p].emissionNm);
    const auto col = *pairs.excitationGrid().indexOf(pairs[p].excitationNm);
    m(static_cast<Eigen::Index>(row), static_cast<Eigen::Index>(col)) = v[static_cast<Eigen::Index>(p)];
  }
  return m;
}

Eigen::MatrixXf BinnedTable::slice(std::size_t pair, int fixedAxis, int index) const {
  checkPair(pair);
  if (fixedAxis < 0 || fixedAxis > 2)
    throw InvalidInput("binned table: slice axis must be 0 (θh), 1 (θd) or 2 (φd), got " +
                       std::to_string(fixedAxis));
  if (index < 0 || index >= resolution_)
    throw InvalidInput("binned table: slice index " + std::to_string(index) + " outside [0, " +
                       std::to_string(resolution_ - 1) + "]");
  const int n = resolution_;
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(n, n);
  if (!slabs_[pair]) return out;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      int ijk[3];
      const int free0 = fixedAxis == 0 ? 1 : 0;
      const int free1 = fixedAxis == 2 ? 1 : 2;
      ijk[fixedAxis] = index;
      ijk[free0] = r;
      ijk[free1] = c;
      const auto bin = static_cast<std::size_t>((ijk[0] * n + ijk[1]) * n + ijk[2]);
      out(r, c) = slabs_[pair]->stats[bin].mean;
    }
  return out;
}

}  // namespace brrdf
