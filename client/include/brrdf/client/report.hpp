// report.hpp — what `brrdfctl report` and `brrdfctl render` make of a session file: a folder a
// person opens (index.html, figures as PNG + PDF + SVG, report.json) and sphere renderings. Reads the file with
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
  std::filesystem::path exr;  // also the linear rendering as OpenEXR (writeSphereExr), if set
  bool exrSpectral = false;   // and in it one channel per emission band (renderSpectralPlanes)
  bool includeFilled = true;  // false: the diffusion fill's bins hold no data (their angles marked)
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
/// reconstructed (3) separately. A calibrated table is compared as it stands (sr⁻¹, no scale)
/// with the truth freed of the filters' crosstalk, as the calibration's correction frees the
/// table; an uncalibrated one after a per-pair scale s(λi, λo) is fitted (least squares on the
/// measured bins) against the truth as measured. The truth uses the bands brrdf-sim measures
/// each pair through (its rig config: ReportOptions::simRigConfig).
struct PairAccuracy {
  double excitationNm = 0;
  double emissionNm = 0;
  double scale = 0;                   // s: table ≈ s · truth (1 when not fitted; NaN when not fittable)
  double psnrMeasuredDb = 0;          // NaN when the pair has no such bins
  double psnrReconstructedDb = 0;
  double relativeRmseMeasured = 0;
  double relativeRmseReconstructed = 0;
  std::size_t measuredBins = 0;
  std::size_t reconstructedBins = 0;
};

/// The entries of one class: the pairs on the diagonal (λo = λi, reflection) or off it
/// (fluorescence), in one bin state (measured, filled by the diffusion fill, reconstructed from the
/// PCA basis). The PSNR's peak is the largest truth among the class's own entries, so a class of
/// faint fluorescent pairs is not scored against the diagonal's peak.
struct AccuracyClass {
  std::string pairs;            // "diagonal" or "fluorescent"
  std::string state;            // "measured", "filled" or "reconstructed"
  std::size_t entries = 0;      // (pair, bin) entries compared
  double psnrDb = 0;            // NaN when there are none
  double relativeRmse = 0;
};

struct AccuracyFigures {
  std::string material;               // the simulator material compared with
  bool scaleFitted = false;           // s fitted per pair (false: the table as it stands, s = 1)
  double psnrMeasuredDb = 0;          // all pairs, measured bins
  double psnrReconstructedDb = 0;     // reconstructed bins (NaN when there are none)
  double relativeRmseMeasured = 0;    // ‖f − t‖ / ‖t‖ over measured bins
  double relativeRmseReconstructed = 0;
  std::size_t measuredBins = 0;       // (pair, bin) entries compared
  std::size_t reconstructedBins = 0;
  std::vector<PairAccuracy> perPair;  // one per row of /pairs (PairSet order of the file)
  /// diagonal × {measured, filled, reconstructed}, then fluorescent × the same: six classes.
  std::vector<AccuracyClass> classes;
};

struct ReportOptions {
  std::optional<std::string> truthMaterial;  // a simulator material name or .toml file; unset: auto
  std::filesystem::path materialsDir;        // where simulator materials live; empty: the default
  /// The brrdf-sim rig config the session was captured on (its --rig file); empty: brrdf-sim's
  /// built-in rig. Its bands are the ones the truth is integrated over.
  std::filesystem::path simRigConfig;
  /// Draw the figures (report_figures.py under /usr/bin/python3 with matplotlib, or $BRRDF_PYTHON);
  /// false: figures.json and the page's numbers only, the page says the figures were not drawn.
  bool drawFigures = true;
  /// Choose the representation each of daylight / incandescent / UV-A needs (renders every
  /// candidate three times: the report's slowest part); false: the section says it was skipped.
  bool chooseRepresentation = true;
};

/// What the representation choice found under one built-in scene (representation.hpp).
struct SceneChoice {
  std::string scene;
  std::string chosen;           // the smallest within tolerance, or "bispectral"
  std::string papersChoice;     // among RGB, RGB×RGB, spectral, bispectral only
  struct Score {
    std::string name;
    std::size_t bytes = 0;
    double meanDeltaE = 0, p99DeltaE = 0;
    bool withinTolerance = false;
  };
  std::vector<Score> scores;
};

struct ReportResult {
  std::filesystem::path folder;
  std::filesystem::path index;                 // folder / "index.html"
  std::vector<std::filesystem::path> images;   // every PNG written (figures and renderings)
  std::vector<std::filesystem::path> vectorFigures;  // every figure also as PDF and SVG
  std::vector<SceneChoice> representations;    // daylight, incandescent, UV-A
  std::string representationNote;              // why there is no choice (empty when there is)
  double rigTimeS = 0;                         // rig time the session spent (its steps)
  double fullPlanRigTimeS = 0;                 // what a FULL plan of the same angles/pairs would take
  bool fullPlanExtrapolated = false;           // the file did not record it: extrapolated from the steps
  /// Set when ground truth is known: a calibrated table with no fitted scale, an uncalibrated
  /// one with a fitted per-pair scale (AccuracyFigures::scaleFitted says which).
  std::optional<AccuracyFigures> accuracy;
  /// A calibrated table's figures after a fitted per-pair scale too, beside `accuracy`: what the
  /// calibration's scale error costs (unset for an uncalibrated table).
  std::optional<AccuracyFigures> accuracyFittedScale;
  /// What the report's first line says of the units: "uncalibrated: …" or "calibrated with …".
  std::string calibration;
  std::string json;                            // the whole result as JSON (also folder/report.json)
};

/// Writes the report folder for `sessionFile` into `folder` (created; files replaced).
/// Throws std::runtime_error naming the file and what is wrong.
ReportResult writeReport(const std::filesystem::path& sessionFile, const std::filesystem::path& folder,
                         const ReportOptions& options);

}  // namespace brrdf::client
