// report_session.hpp — private to brrdf_client: a session file as the report reads it (table,
// PCA record, decisions, the pairs' matrix layout), the simulator's ground truth on its bins,
// and the accuracy of the one against the other (client/report.hpp's AccuracyFigures).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "brrdf/client/report.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::client::report_detail {

/// /table/state values (docs/file-format.md).
constexpr std::uint8_t kStateEmpty = 0, kStateMeasured = 1, kStateFilled = 2, kStateReconstructed = 3;

struct Session {
  std::filesystem::path file;
  store::SessionSummary summary;
  std::vector<store::TableSlab> slabs;
  store::PcaRecord pca;
  std::vector<std::string> decisions;
  std::vector<double> ex, em;                     // distinct excitation / emission wavelengths
  std::vector<std::size_t> row, col;              // pair p → its matrix cell
  std::vector<std::vector<std::ptrdiff_t>> cell;  // [row][col] → pair or −1
  std::size_t pairs = 0;
  std::size_t bins = 0;
  int n = 0;
  std::string strategy = "unknown";
  std::vector<double> basisDeg;
  std::uint32_t pairsPerAngle = 0;

  [[nodiscard]] const store::SessionMetadata& meta() const { return summary.metadata; }
  [[nodiscard]] float mean(std::size_t p, std::size_t b) const { return slabs[p].mean[b]; }
  [[nodiscard]] std::uint8_t state(std::size_t p, std::size_t b) const { return slabs[p].state[b]; }
  /// The bin holds a finite value of any state but empty.
  [[nodiscard]] bool hasData(std::size_t p, std::size_t b) const;
  /// λo = λi: ordinary reflection (off the diagonal: fluorescence).
  [[nodiscard]] bool diagonal(std::size_t p) const;
};

/// Throws std::runtime_error naming the file: not a session file, no pairs, no data yet.
[[nodiscard]] Session loadSession(const std::filesystem::path& file);
/// A device identifies as brrdf-sim's.
[[nodiscard]] bool isSimulatorSession(const store::SessionMetadata& m);
/// A /states row's state by the API's name.
[[nodiscard]] std::string stateName(std::int32_t s);

struct Truth {
  std::string material;
  std::vector<std::vector<float>> value;  // [pair][bin], the file's pair order; 0 below the horizon
};
[[nodiscard]] Truth computeTruth(const Session& s, const std::string& name, const std::filesystem::path& materialsDir,
                                 const sim::SimRigConfig& rig, sim::TruthCrosstalk crosstalk);

/// Fits the per-pair scale when `fitScale` (into `scales`; 1 otherwise, NaN when not fittable)
/// and scores the table against the truth per pair, per state and per class (AccuracyClass).
[[nodiscard]] AccuracyFigures computeAccuracy(const Session& s, const Truth& truth, bool fitScale,
                                              std::vector<double>& scales);

}  // namespace brrdf::client::report_detail
