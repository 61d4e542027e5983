// report.hpp — what `brrdfctl report` and `brrdfctl render` make of a session file: a folder a
// person opens (index.html + PNGs + report.json) and sphere renderings. Reads the file with
// brrdf::store only: no daemon needed, the file is self-describing (docs/file-format.md).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace brrdf::client {

enum class Illuminant { kD65, kA, kE };

struct RenderOptions {
  int sizePx = 256;           // the sphere image is sizePx × sizePx
  double betaDeg = 0;         // light–sphere–camera angle; 0: the session's middle angle
  Illuminant illuminant = Illuminant::kD65;
};

struct RenderResult {
  std::filesystem::path file;
  int widthPx = 0;
  int heightPx = 0;
};

/// A sphere rendered from the measured table of `sessionFile`, written as an 8-bit sRGB PNG.
/// Throws std::runtime_error naming the file and what is wrong (not a session file, no table).
RenderResult renderSphere(const std::filesystem::path& sessionFile, const std::filesystem::path& png,
                          const RenderOptions& options);

/// Accuracy against ground truth (simulator sessions), over bins with state measured (1) and
/// reconstructed (3) separately, after the per-pair scale s(λi, λo) of the uncalibrated table
/// is fitted (least squares on measured bins).
struct PairAccuracy {
  double excitationNm = 0;
  double emissionNm = 0;
  double scale = 0;                   // fitted s: table ≈ s · truth (NaN when not fittable)
  double psnrMeasuredDb = 0;          // NaN when the pair has no such bins
  double psnrReconstructedDb = 0;
  double relativeRmseMeasured = 0;
  double relativeRmseReconstructed = 0;
  std::size_t measuredBins = 0;
  std::size_t reconstructedBins = 0;
};

struct AccuracyFigures {
  std::string material;               // the simulator material compared with
  double psnrMeasuredDb = 0;          // all pairs, measured bins
  double psnrReconstructedDb = 0;     // reconstructed bins (NaN when there are none)
  double relativeRmseMeasured = 0;    // ‖f − t‖ / ‖t‖ over measured bins
  double relativeRmseReconstructed = 0;
  std::size_t measuredBins = 0;       // (pair, bin) entries compared
  std::size_t reconstructedBins = 0;
  std::vector<PairAccuracy> perPair;  // one per row of /pairs (PairSet order of the file)
};

struct ReportOptions {
  std::optional<std::string> truthMaterial;  // a simulator material name or .toml file; unset: auto
  std::filesystem::path materialsDir;        // where simulator materials live; empty: the default
};

struct ReportResult {
  std::filesystem::path folder;
  std::filesystem::path index;                 // folder / "index.html"
  std::vector<std::filesystem::path> images;   // every PNG written
  double rigTimeS = 0;                         // rig time the session spent (its steps)
  double fullPlanRigTimeS = 0;                 // what a FULL plan of the same angles/pairs would take
  bool fullPlanExtrapolated = false;           // the file did not record it: extrapolated from the steps
  std::optional<AccuracyFigures> accuracy;     // set when ground truth is known
  /// What the report's first line says of the units: "uncalibrated: …" or "calibrated with …".
  std::string calibration;
  std::string json;                            // the whole result as JSON (also folder/report.json)
};

/// Writes the report folder for `sessionFile` into `folder` (created; files replaced).
/// Throws std::runtime_error naming the file and what is wrong.
ReportResult writeReport(const std::filesystem::path& sessionFile, const std::filesystem::path& folder,
                         const ReportOptions& options);

}  // namespace brrdf::client
