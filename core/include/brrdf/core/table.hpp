// table.hpp — the binned bispectral BRRDF: per (pair, Rusinkiewicz bin) mean, count, variance.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/error.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/state_archive.hpp"

namespace brrdf {

/// Whether a bin's value was measured, filled in from its neighbours, or is still unknown.
/// Filled bins stay distinguishable forever: PCA and scoring use measured bins only.
enum class BinState : std::uint8_t { kEmpty = 0, kMeasured = 1, kFilled = 2 };

/// Running statistics of one bin (Welford): count, mean and the sum of squared deviations.
struct BinStats {
  std::uint32_t count = 0;
  float mean = 0.0f;
  float m2 = 0.0f;  ///< Σ (x − mean)²
  /// Sample variance of the values in the bin (0 for fewer than 2 values).
  [[nodiscard]] float variance() const {
    return count > 1 ? m2 / static_cast<float>(count - 1) : 0.0f;
  }
};

static_assert(sizeof(BinStats) == 12 && std::is_trivially_copyable_v<BinStats>, "checkpoints copy BinStats as bytes");
template <>
inline constexpr bool kStateAsBytes<BinStats> = true;

/// Report of one diffusion fill.
struct FillReport {
  std::size_t filledBins = 0;  ///< bins that were empty and now hold a diffused value
  int iterations = 0;
  double maxUpdate = 0.0;      ///< last sweep's largest change, relative to the data's range
  bool converged = false;
};

/// The binned bispectral BRRDF over a pair set and an N³ Rusinkiewicz grid (flat bin index
/// (iθh·N + iθd)·N + iφd, the convention of AngularBinning). Storage is one slab per pair,
/// allocated when that pair first receives data, so a plan that measures few pairs densely
/// (the PCA-steered one) pays only for what it measures: 64³ is 3.1 MB a pair, 32³ 0.4 MB.
class BinnedTable {
public:
  /// Throws InvalidInput for pairCount = 0 or resolution outside [2, 256].
  BinnedTable(std::size_t pairCount, int resolution);

  [[nodiscard]] std::size_t pairCount() const { return slabs_.size(); }
  [[nodiscard]] int resolution() const { return resolution_; }
  [[nodiscard]] std::size_t binCount() const { return binCount_; }
  [[nodiscard]] bool hasData(std::size_t pair) const;

  /// Adds one radiance image of `pair` through a bin-index image (−1 = not a sample).
  /// Pixels flagged kHdrClipped in `flags` (HdrFlag; their value is only a lower bound) or whose
  /// value is not finite are skipped; a pixel below the noise floor is kept — the bin's mean of
  /// unbiased estimates stays unbiased, where dropping the dim ones biases dim bins high. `flags`
  /// may be empty. Throws InvalidInput on mismatched sizes, a pair or bin out of range.
  /// Returns the number of samples taken.
  std::size_t accumulate(std::size_t pair, std::span<const std::int32_t> binIndex,
                         std::span<const float> values, std::span<const std::uint8_t> flags = {});

  /// Adds one value to one bin.
  void addSample(std::size_t pair, std::size_t bin, float value);

  /// Merges another table of the same shape (parallel Welford: the result is as if every
  /// sample of `other` had been added here). Filled bins of either side are not data: they
  /// are dropped, so fill again after merging.
  void merge(const BinnedTable& other);

  [[nodiscard]] BinStats stats(std::size_t pair, std::size_t bin) const;
  [[nodiscard]] BinState state(std::size_t pair, std::size_t bin) const;
  /// The mean of every bin of one pair (0 where empty), contiguous in bin order.
  [[nodiscard]] std::vector<float> means(std::size_t pair) const;

  /// Fills the empty bins of `pair` by diffusion from its measured bins (see diffusion.hpp);
  /// they become kFilled. A pair with no measured bin is left empty.
  FillReport fillEmpty(std::size_t pair);

  /// The bispectral sample of one bin: every pair's mean (0 where the bin is empty).
  [[nodiscard]] Eigen::VectorXf sample(std::size_t bin) const;
  /// The same sample laid out as the paper's matrix: rows λo (emission grid), columns λi
  /// (excitation grid); entries with λo < λi are 0 (they cannot exist).
  [[nodiscard]] Eigen::MatrixXf sampleMatrix(std::size_t bin, const PairSet& pairs) const;

  /// A 2-D slice of one pair with one angular axis held fixed: axis 0 = θh, 1 = θd, 2 = φd.
  /// Rows and columns are the two remaining axes in order (e.g. axis 2: rows θh, cols θd).
  [[nodiscard]] Eigen::MatrixXf slice(std::size_t pair, int fixedAxis, int index) const;

  /// The accumulators for a resume checkpoint (state_archive.hpp): per pair, only the bins that
  /// hold something, so a table a session has reached a tenth of costs a tenth. Reading needs a
  /// table of the same shape (InvalidInput otherwise).
  template <class Archive>
  void visitState(Archive& a) {
    std::uint64_t pairs = slabs_.size(), bins = binCount_;
    a(pairs, bins);
    if (pairs != slabs_.size() || bins != binCount_)
      throw InvalidInput("checkpoint: a table of " + std::to_string(pairs) + " pairs × " + std::to_string(bins) +
                         " bins, this one has " + std::to_string(slabs_.size()) + " × " + std::to_string(binCount_));
    // One set of buffers for every pair: fresh memory costs page faults (a resume's largest cost).
    std::vector<std::uint32_t> used;
    std::vector<BinStats> stats;
    std::vector<BinState> states;
    for (std::size_t p = 0; p < slabs_.size(); ++p) {
      std::uint8_t present = slabs_[p] != nullptr;
      a(present);
      if (!present) {
        if constexpr (Archive::kReading) slabs_[p].reset();
        continue;
      }
      if constexpr (!Archive::kReading) {
        used.clear(), stats.clear(), states.clear();
        const Slab& s = *slabs_[p];
        for (std::size_t b = 0; b < binCount_; ++b)
          if (s.stats[b].count > 0 || s.state[b] != BinState::kEmpty) {
            used.push_back(static_cast<std::uint32_t>(b));
            stats.push_back(s.stats[b]);
            states.push_back(s.state[b]);
          }
      }
      a(used, stats, states);
      if constexpr (Archive::kReading) {
        if (stats.size() != used.size() || states.size() != used.size())
          throw InvalidInput("checkpoint: pair " + std::to_string(p) + " of the table lists " + std::to_string(used.size()) +
                             " bins but " + std::to_string(stats.size()) + " values");
        slabs_[p].reset();
        Slab& s = slab(p);
        for (std::size_t i = 0; i < used.size(); ++i) {
          if (used[i] >= binCount_)
            throw InvalidInput("checkpoint: pair " + std::to_string(p) + " of the table lists bin " + std::to_string(used[i]) +
                               " of " + std::to_string(binCount_));
          s.stats[used[i]] = stats[i];
          s.state[used[i]] = states[i];
        }
      }
    }
  }

private:
  struct Slab {
    std::vector<BinStats> stats;
    std::vector<BinState> state;
  };
  Slab& slab(std::size_t pair);
  void checkPair(std::size_t pair) const;
  void checkBin(std::size_t bin) const;

  int resolution_;
  std::size_t binCount_;
  std::vector<std::unique_ptr<Slab>> slabs_;
};

}  // namespace brrdf
