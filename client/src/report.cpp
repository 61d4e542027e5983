// report.cpp — `brrdfctl report`: a session file turned into a folder a person opens.
//
//   index.html        self-contained (inline CSS, no scripts, no external URLs)
//   matrix-K.png      the bispectral matrix (rows λi, columns λo) at a few measured geometries
//   truth-matrix-K.png   … the ground truth at the same bins (simulator sessions)
//   pca-K.png         PCA components as bispectral matrices (diverging map), selected pairs outlined
//   slice.png         a θh × θd table slice of one pair: table | truth | bin states
//   sphere-d65.png, sphere-a.png   renderSphere() of the session
//   report.json       the ReportResult
//
// Images carry no text: captions, axes, ranges and colour legends are HTML next to them.
// Accuracy: a calibrated table (sr⁻¹) is compared with the truth t as it stands; an uncalibrated
// one (f up to a per-pair scale s) after s is fitted per pair by least squares over the measured
// bins (s = Σ f·t / Σ t²), f/s against t. The calibrated table also gets the fitted-scale figure,
// labelled, beside its own.
#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include <google/protobuf/util/json_util.h>

#include "brrdf/client/report.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"
#include "brrdf/client/output.hpp"
#include "brrdf/v1/plan.pb.h"
#include "brrdf/v1/session.pb.h"
#include "png_image.hpp"

namespace brrdf::client {
namespace {

namespace fs = std::filesystem;
using detail::Rgb;
using detail::RgbImage;

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::uint8_t kStateEmpty = 0, kStateMeasured = 1, kStateFilled = 2, kStateReconstructed = 3;
constexpr Rgb kNoPairColour{28, 28, 28};
constexpr Rgb kNoDataColour{120, 120, 120};

// ---------------------------------------------------------------------------------------------
// Formatting

std::string html(std::string_view s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string fmt(double v, int precision = 4) {
  if (std::isnan(v)) return "—";
  if (std::isinf(v)) return v > 0 ? "∞" : "−∞";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", precision, v);
  return buf;
}

std::string fmtFixed(double v, int decimals) {
  if (std::isnan(v)) return "—";
  if (std::isinf(v)) return v > 0 ? "∞" : "−∞";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string fmtList(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + fmt(v[i], 6);
  return s;
}

/// "a … b (step s, n values)" for a sorted list.
std::string fmtRange(const std::vector<double>& v, const char* unit) {
  if (v.empty()) return "none";
  if (v.size() == 1) return fmt(v[0], 6) + " " + unit;
  return fmt(v.front(), 6) + " … " + fmt(v.back(), 6) + " " + unit + " (" + std::to_string(v.size()) +
         " values)";
}

/// A /states row's state by the API's name (the file stores brrdf.v1.SessionState numbers).
std::string stateName(std::int32_t s) {
  const std::string& name = v1::SessionState_Name(static_cast<v1::SessionState>(s));
  return name.empty() ? "state " + std::to_string(s) : name;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// ---------------------------------------------------------------------------------------------
// The session as read


std::size_t indexIn(const std::vector<double>& sorted, double x) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), x - 1e-6);
  return static_cast<std::size_t>(it - sorted.begin());
}

struct Session {
  fs::path file;
  store::SessionSummary summary;
  std::vector<store::TableSlab> slabs;
  store::PcaRecord pca;
  std::vector<std::string> decisions;
  std::vector<double> ex, em;             // distinct excitation / emission wavelengths
  std::vector<std::size_t> row, col;      // pair p → its matrix cell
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
};

Session loadSession(const fs::path& file) {
  Session s;
  s.file = file;
  std::optional<store::SessionReader> reader;
  try {
    reader.emplace(store::SessionReader::open(file));
    s.summary = reader->summary();
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + " is not a readable brrdf session file: " + e.what());
  }
  const store::SessionMetadata& m = s.summary.metadata;
  s.pairs = m.excitationNm.size();
  if (s.pairs == 0 || m.emissionNm.size() != s.pairs)
    throw std::runtime_error(file.string() + " has no wavelength pairs (/pairs is empty)");
  if (m.tableResolution < AngularBinning::kMinResolution || m.tableResolution > AngularBinning::kMaxResolution)
    throw std::runtime_error(file.string() + ": table resolution " + std::to_string(m.tableResolution) +
                             " is not a valid N (2…256)");
  s.n = m.tableResolution;
  s.bins = static_cast<std::size_t>(s.n) * static_cast<std::size_t>(s.n) * static_cast<std::size_t>(s.n);
  std::size_t dataEntries = 0;
  try {
    for (std::size_t p = 0; p < s.pairs; ++p) {
      store::TableSlab slab = reader->tableSlab(p);
      if (slab.mean.size() != s.bins || slab.state.size() != s.bins)
        throw std::runtime_error("the slab of pair " + std::to_string(p) + " has " +
                                 std::to_string(slab.mean.size()) + " bins, expected N³ = " +
                                 std::to_string(s.bins));
      for (std::size_t b = 0; b < s.bins; ++b)
        if (slab.state[b] != kStateEmpty) ++dataEntries;
      s.slabs.push_back(std::move(slab));
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": cannot read /table: " + e.what());
  }
  if (dataEntries == 0)
    throw std::runtime_error(file.string() +
                             " has no measured bins yet: is the capture still at its first step?");
  try {
    s.pca = reader->pca();
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": cannot read /pca: " + e.what());
  }
  try {
    s.decisions = reader->decisions();
  } catch (const std::exception&) {
    s.decisions.clear();  // decisions are commentary: a report without them is still a report
  }

  s.ex = detail::distinct(m.excitationNm);
  s.em = detail::distinct(m.emissionNm);
  s.cell.assign(s.ex.size(), std::vector<std::ptrdiff_t>(s.em.size(), -1));
  for (std::size_t p = 0; p < s.pairs; ++p) {
    s.row.push_back(indexIn(s.ex, m.excitationNm[p]));
    s.col.push_back(indexIn(s.em, m.emissionNm[p]));
    s.cell[s.row.back()][s.col.back()] = static_cast<std::ptrdiff_t>(p);
  }

  if (!m.planJson.empty()) {
    v1::Plan plan;
    google::protobuf::util::JsonParseOptions opts;
    opts.ignore_unknown_fields = true;
    if (google::protobuf::util::JsonStringToMessage(m.planJson, &plan, opts).ok()) {
      s.strategy = v1::Plan_Strategy_Name(plan.strategy());
      s.basisDeg.assign(plan.basis_deg().begin(), plan.basis_deg().end());
      s.pairsPerAngle = plan.pairs_per_angle();
    }
  }
  return s;
}

bool isSimulatorSession(const store::SessionMetadata& m) {
  for (const store::DeviceRecord& d : m.devices) {
    const std::string text = lower(d.model + " " + d.serial + " " + d.uri);
    // brrdf-sim's camera identifies as vendor "brrdf", model "SimCam", serial "BRRDF-SIM-…".
    for (const char* mark : {"simcam", "brrdf-sim", "simulat", "sim://"})
      if (text.find(mark) != std::string::npos) return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------------
// Ground truth and accuracy

/// A uniform grid through every value of a sorted list, or nullopt.
std::optional<WavelengthGrid> gridOf(const std::vector<double>& v) {
  if (v.size() == 1) return WavelengthGrid(v[0], v[0], 1.0);
  double step = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < v.size(); ++i) step = std::min(step, v[i] - v[i - 1]);
  for (double x : v) {
    const double k = (x - v[0]) / step;
    if (std::abs(k - std::round(k)) > 1e-6) return std::nullopt;
  }
  try {
    return WavelengthGrid(v.front(), v.back(), step);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

struct Truth {
  std::string material;
  std::vector<std::vector<float>> value;  // [pair][bin], the file's pair order; 0 below the horizon
};

Truth computeTruth(const Session& s, const std::string& name, const fs::path& materialsDir, const sim::SimRigConfig& rig,
                   sim::TruthCrosstalk crosstalk) {
  sim::Material material = [&] {
    try {
      return sim::loadMaterial(name, materialsDir);
    } catch (const std::exception& e) {
      throw std::runtime_error("ground truth for " + s.file.string() + ": " + e.what());
    }
  }();
  const auto exGrid = gridOf(s.ex), emGrid = gridOf(s.em);
  if (!exGrid || !emGrid)
    throw std::runtime_error("ground truth for " + s.file.string() +
                             ": the pairs do not lie on uniform wavelength grids");
  const PairSet pairSet(*exGrid, *emGrid);
  // The bands brrdf-sim measures each pair through (its filters, source, QE and LEDs): what a
  // calibrated table is in sr⁻¹ of.
  const BandSet bands = [&] {
    try {
      return sim::Renderer(rig, material, 1).bandSet(pairSet);
    } catch (const std::exception& e) {
      throw std::runtime_error("ground truth for " + s.file.string() + ": " + e.what());
    }
  }();
  const sim::GroundTruth truth(std::move(material), pairSet, bands, crosstalk);
  const AngularBinning binning(s.n);
  const BinnedTable table = truth.table(binning);
  Truth t;
  t.material = name;
  t.value.assign(s.pairs, std::vector<float>(s.bins, 0.0f));
  for (std::size_t p = 0; p < s.pairs; ++p) {
    const auto q = pairSet.indexOf(s.meta().excitationNm[p], s.meta().emissionNm[p]);
    if (!q) continue;  // λo < λi: cannot exist, truth 0
    t.value[p] = table.means(*q);
  }
  return t;
}

struct ErrorSum {
  double sumSq = 0, sumTruthSq = 0, peak = 0;
  std::size_t count = 0;
  void add(double f, double t) {
    const double e = f - t;
    sumSq += e * e;
    sumTruthSq += t * t;
    peak = std::max(peak, std::abs(t));
    ++count;
  }
  void add(const ErrorSum& o) {
    sumSq += o.sumSq;
    sumTruthSq += o.sumTruthSq;
    peak = std::max(peak, o.peak);
    count += o.count;
  }
  [[nodiscard]] double psnrDb() const {
    if (count == 0 || !(peak > 0)) return kNaN;
    const double mse = sumSq / static_cast<double>(count);
    if (mse <= 0) return std::numeric_limits<double>::infinity();
    return 10.0 * std::log10(peak * peak / mse);
  }
  [[nodiscard]] double relativeRmse() const {
    if (count == 0 || !(sumTruthSq > 0)) return kNaN;
    return std::sqrt(sumSq / sumTruthSq);
  }
};

AccuracyFigures computeAccuracy(const Session& s, const Truth& truth, bool fitScale, std::vector<double>& scales) {
  AccuracyFigures a;
  a.material = truth.material;
  a.scaleFitted = fitScale;
  ErrorSum measuredAll, reconstructedAll;
  scales.assign(s.pairs, kNaN);
  for (std::size_t p = 0; p < s.pairs; ++p) {
    PairAccuracy pa;
    pa.excitationNm = s.meta().excitationNm[p];
    pa.emissionNm = s.meta().emissionNm[p];
    double ft = 0, tt = 0;
    for (std::size_t b = 0; b < s.bins; ++b) {
      if (s.state(p, b) != kStateMeasured || !std::isfinite(s.mean(p, b))) continue;
      const double t = truth.value[p][b];
      ft += double{s.mean(p, b)} * t;
      tt += t * t;
    }
    const double scale = !fitScale ? 1.0 : tt > 0 ? ft / tt : kNaN;
    pa.scale = scale;
    ErrorSum measured, reconstructed;
    if (scale > 0 && std::isfinite(scale)) {
      scales[p] = scale;
      for (std::size_t b = 0; b < s.bins; ++b) {
        const std::uint8_t st = s.state(p, b);
        if ((st != kStateMeasured && st != kStateReconstructed) || !std::isfinite(s.mean(p, b))) continue;
        (st == kStateMeasured ? measured : reconstructed).add(double{s.mean(p, b)} / scale, truth.value[p][b]);
      }
    } else {
      pa.scale = kNaN;  // no positive fit (no measured bins, or anti-correlated): not compared
    }
    pa.measuredBins = measured.count;
    pa.reconstructedBins = reconstructed.count;
    pa.psnrMeasuredDb = measured.psnrDb();
    pa.psnrReconstructedDb = reconstructed.psnrDb();
    pa.relativeRmseMeasured = measured.relativeRmse();
    pa.relativeRmseReconstructed = reconstructed.relativeRmse();
    measuredAll.add(measured);
    reconstructedAll.add(reconstructed);
    a.perPair.push_back(pa);
  }
  a.measuredBins = measuredAll.count;
  a.reconstructedBins = reconstructedAll.count;
  a.psnrMeasuredDb = measuredAll.psnrDb();
  a.psnrReconstructedDb = reconstructedAll.psnrDb();
  a.relativeRmseMeasured = measuredAll.relativeRmse();
  a.relativeRmseReconstructed = reconstructedAll.relativeRmse();
  return a;
}

// ---------------------------------------------------------------------------------------------
// Images

struct LogScale {
  double max = 0;
  double decades = 4;
  [[nodiscard]] double min() const { return max * std::pow(10.0, -decades); }
  [[nodiscard]] double t(double v) const {
    if (!(max > 0) || !std::isfinite(v)) return 0.0;
    return std::log10(std::max(v, min()) / max) / decades + 1.0;
  }
};

struct Geometry {
  std::size_t bin = 0;
  HalfDiff angles{};
  std::array<int, 3> coords{};
  std::size_t coverage = 0;  // pairs with data at this bin
  std::string label;
};

std::vector<Geometry> pickGeometries(const Session& s) {
  const AngularBinning binning(s.n);
  std::vector<std::size_t> coverage(s.bins, 0);
  std::size_t best = 0;
  for (std::size_t b = 0; b < s.bins; ++b) {
    for (std::size_t p = 0; p < s.pairs; ++p)
      if (s.state(p, b) != kStateEmpty) ++coverage[b];
    best = std::max(best, coverage[b]);
  }
  const std::size_t threshold = std::max<std::size_t>(1, static_cast<std::size_t>(0.8 * static_cast<double>(best)));
  struct Target {
    double thetaH, thetaD, phiD;
    const char* label;
  };
  const Target targets[] = {{2, 15, 90, "near-specular"}, {35, 20, 90, "diffuse"}, {15, 60, 90, "grazing"}};
  std::vector<Geometry> out;
  for (const Target& target : targets) {
    double bestScore = std::numeric_limits<double>::infinity();
    std::optional<std::size_t> pick;
    for (std::size_t b = 0; b < s.bins; ++b) {
      if (coverage[b] < threshold) continue;
      if (std::any_of(out.begin(), out.end(), [&](const Geometry& g) { return g.bin == b; })) continue;
      const HalfDiff c = binning.binCentre(b);
      const double dh = c.thetaHRad * 180 / kPi - target.thetaH, dd = c.thetaDRad * 180 / kPi - target.thetaD,
                   dp = c.phiDRad * 180 / kPi - target.phiD;
      const double score = dh * dh + dd * dd + 0.1 * dp * dp;
      if (score < bestScore) {
        bestScore = score;
        pick = b;
      }
    }
    if (!pick) continue;
    Geometry g;
    g.bin = *pick;
    g.angles = binning.binCentre(*pick);
    g.coords = binning.binCoords(*pick);
    g.coverage = coverage[*pick];
    g.label = target.label;
    out.push_back(g);
  }
  return out;
}

constexpr int kCellPx = 18, kGapPx = 2;

/// A bispectral matrix image: rows λi, columns λo; `colour(p)` gives a pair's cell colour or
/// nullopt for "pair without data"; cells of `outlined` pairs get a black outline.
template <typename ColourOf>
RgbImage matrixImage(const Session& s, ColourOf colour, const std::vector<std::int32_t>& outlined = {}) {
  const int rows = static_cast<int>(s.ex.size()), cols = static_cast<int>(s.em.size());
  const int pitch = kCellPx + kGapPx;
  RgbImage img(cols * pitch + kGapPx, rows * pitch + kGapPx, {0, 0, 0});
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const std::ptrdiff_t p = s.cell[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)];
      const int x = kGapPx + c * pitch, y = kGapPx + r * pitch;
      if (p < 0) {
        img.fillRect(x, y, kCellPx, kCellPx, kNoPairColour);
        continue;
      }
      const std::optional<Rgb> rgb = colour(static_cast<std::size_t>(p));
      img.fillRect(x, y, kCellPx, kCellPx, rgb ? *rgb : kNoDataColour);
      if (!rgb) {  // a small cross: pair exists, no data at this bin
        for (int k = 4; k < kCellPx - 4; ++k) {
          img.set(x + k, y + k, {60, 60, 60});
          img.set(x + kCellPx - 1 - k, y + k, {60, 60, 60});
        }
      }
      if (std::find(outlined.begin(), outlined.end(), static_cast<std::int32_t>(p)) != outlined.end()) {
        img.strokeRect(x, y, kCellPx, kCellPx, {0, 0, 0});
        img.strokeRect(x + 1, y + 1, kCellPx - 2, kCellPx - 2, {0, 0, 0});
      }
    }
  return img;
}

struct ImageRecord {
  fs::path file;
  std::string html;  // the figure
};

std::string legendHtml(bool diverging, const std::string& minLabel, const std::string& maxLabel,
                       const std::string& what) {
  return "<div class=\"legend\"><span>" + html(minLabel) + "</span><span class=\"bar\" style=\"background:" +
         detail::cssGradient(diverging) + "\"></span><span>" + html(maxLabel) + "</span><span class=\"what\">" +
         html(what) + "</span></div>";
}

std::string matrixAxesHtml(const Session& s) {
  return "rows: excitation λi " + html(fmtRange(s.ex, "nm")) + ", top → bottom; columns: emission λo " +
         html(fmtRange(s.em, "nm")) + ", left → right. Black cells: no such pair (λo &lt; λi or not "
         "planned); grey with a cross: the pair has no data at this bin.";
}

std::string imgTag(const fs::path& name, int w, int h) {
  return "<img src=\"" + html(name.string()) + "\" width=\"" + std::to_string(w) + "\" height=\"" +
         std::to_string(h) + "\" alt=\"" + html(name.string()) + "\">";
}

std::string deg(double rad) { return fmtFixed(rad * 180 / kPi, 1) + "°"; }

}  // namespace

// ---------------------------------------------------------------------------------------------

ReportResult writeReport(const std::filesystem::path& sessionFile, const std::filesystem::path& folder,
                         const ReportOptions& options) {
  const Session s = loadSession(sessionFile);
  const store::SessionMetadata& m = s.meta();

  {
    std::error_code ec;
    fs::create_directories(folder, ec);
    if (ec || !fs::is_directory(folder))
      throw std::runtime_error("cannot create the report folder " + folder.string() + ": " +
                               (ec ? ec.message() : std::string("it exists and is not a directory")));
  }

  ReportResult result;
  result.folder = folder;
  result.index = folder / "index.html";
  const fs::path materialsDir = options.materialsDir.empty() ? sim::defaultMaterialsDir() : options.materialsDir;

  // --- ground truth ---------------------------------------------------------------------------
  const bool simulator = isSimulatorSession(m);
  std::optional<std::string> truthName = options.truthMaterial;
  std::string truthNote;
  if (!truthName) {
    if (!simulator) {
      truthNote = "Not a simulator session (no device identifies as brrdf-sim), so no ground truth is "
                  "known; brrdfctl report --truth MATERIAL compares with a simulator material.";
    } else {
      const std::vector<std::string> known = sim::listMaterials(materialsDir);
      if (std::find(known.begin(), known.end(), m.material) != known.end()) {
        truthName = m.material;
      } else {
        truthNote = "A simulator session, but its material '" + m.material + "' is not a material of " +
                    materialsDir.string() + "; brrdfctl report --truth MATERIAL names one.";
      }
    }
  }
  // A calibrated table is in sr⁻¹ with the crosstalk's leak removed: compared as it stands.
  const bool calibrated = !s.summary.metadata.calibrationPath.empty();
  std::optional<Truth> truth;
  std::vector<double> scales(s.pairs, kNaN);
  if (truthName) {
    const sim::SimRigConfig simRig = [&] {
      if (options.simRigConfig.empty()) return sim::SimRigConfig::defaults();
      try {
        return sim::loadSimRigConfig(options.simRigConfig);
      } catch (const std::exception& e) {
        throw std::runtime_error("--sim-rig " + options.simRigConfig.string() + ": " + e.what());
      }
    }();
    truth = computeTruth(s, *truthName, materialsDir, simRig,
                         calibrated ? sim::TruthCrosstalk::kCrosstalkRemoved : sim::TruthCrosstalk::kAsMeasured);
    result.accuracy = computeAccuracy(s, *truth, !calibrated, scales);
    if (calibrated) {
      std::vector<double> fitted;
      result.accuracyFittedScale = computeAccuracy(s, *truth, true, fitted);
    }
  }

  // --- rig time -------------------------------------------------------------------------------
  double lightTime = 0, darkTime = 0;
  std::size_t lightSteps = 0, darkSteps = 0;
  for (const store::StepRecord& st : s.summary.steps) {
    const double dt = st.rigTimeEndS - st.rigTimeStartS;
    if (!std::isfinite(dt)) continue;
    if (st.pairIndex >= 0) {
      lightTime += dt;
      ++lightSteps;
    } else {
      darkTime += dt;
      ++darkSteps;
    }
  }
  result.rigTimeS = lightTime + darkTime;
  const std::size_t angleCount = detail::distinct(m.anglesDeg).size();
  if (m.fullPlanRigTimeS > 0) {
    result.fullPlanRigTimeS = m.fullPlanRigTimeS;
  } else {
    result.fullPlanExtrapolated = true;
    result.fullPlanRigTimeS =
        lightSteps > 0 ? lightTime / static_cast<double>(lightSteps) * static_cast<double>(s.pairs * angleCount) + darkTime
                       : kNaN;
  }

  std::vector<std::string> figures;  // HTML sections, in order
  auto addImage = [&](const std::string& name, const RgbImage& img) {
    const fs::path file = folder / name;
    detail::writePng(file, img);
    result.images.push_back(file);
    return imgTag(name, img.width, img.height);
  };

  // --- bispectral matrices at a few geometries --------------------------------------------------
  std::string matricesHtml;
  {
    const std::vector<Geometry> geometries = pickGeometries(s);
    int k = 0;
    for (const Geometry& g : geometries) {
      ++k;
      LogScale scale;
      for (std::size_t p = 0; p < s.pairs; ++p)
        if (s.state(p, g.bin) != kStateEmpty && std::isfinite(s.mean(p, g.bin)))
          scale.max = std::max(scale.max, double{s.mean(p, g.bin)});
      if (!(scale.max > 0)) scale.max = 1;
      const RgbImage img = matrixImage(s, [&](std::size_t p) -> std::optional<Rgb> {
        if (s.state(p, g.bin) == kStateEmpty || !std::isfinite(s.mean(p, g.bin))) return std::nullopt;
        return detail::sequentialColour(scale.t(s.mean(p, g.bin)));
      });
      const std::string where = "θh = " + deg(g.angles.thetaHRad) + ", θd = " + deg(g.angles.thetaDRad) +
                                ", φd = " + deg(g.angles.phiDRad) + " (bin " + std::to_string(g.bin) + ": iθh " +
                                std::to_string(g.coords[0]) + ", iθd " + std::to_string(g.coords[1]) + ", iφd " +
                                std::to_string(g.coords[2]) + ")";
      matricesHtml += "<figure>" + addImage("matrix-" + std::to_string(k) + ".png", img);
      if (truth) {
        const RgbImage timg = matrixImage(s, [&](std::size_t p) -> std::optional<Rgb> {
          if (!std::isfinite(scales[p])) return std::nullopt;
          return detail::sequentialColour(scale.t(double{truth->value[p][g.bin]} * scales[p]));
        });
        matricesHtml += " " + addImage("truth-matrix-" + std::to_string(k) + ".png", timg);
      }
      matricesHtml += "<figcaption><b>" + html(g.label) + "</b> geometry, " + html(where) + "; " +
                      std::to_string(g.coverage) + " of " + std::to_string(s.pairs) +
                      " pairs have data here. " +
                      (truth ? std::string(calibrated ? "Left: the table; right: the ground truth, same colour scale. "
                                                      : "Left: the table; right: the ground truth × the fitted per-pair "
                                                        "scale, same colour scale. ")
                             : std::string()) +
                      matrixAxesHtml(s) +
                      (calibrated ? " Values: the table mean (calibrated, sr⁻¹), log scale over 4 decades."
                                  : " Values: the table mean (uncalibrated, DN/s per geometric unit), log scale over 4 decades.") +
                      legendHtml(false, fmt(scale.min(), 3), fmt(scale.max, 3), calibrated ? "log₁₀ scale, sr⁻¹" : "log₁₀ scale, DN/s") +
                      "</figcaption></figure>\n";
    }
    if (geometries.empty()) matricesHtml = "<p>No bin has data.</p>";
  }
  figures.push_back("<h2>Bispectral matrix slices</h2>\n<p>The excitation × emission matrix of the "
                    "table at single Rusinkiewicz bins (paper Fig. 1, bottom): the diagonal is ordinary "
                    "reflection, cells right of it fluorescence.</p>\n" + matricesHtml);

  // --- PCA ------------------------------------------------------------------------------------
  {
    std::string sec = "<h2>PCA components</h2>\n";
    const std::size_t nComp = s.pca.eigenvalues.size();
    if (nComp == 0 || s.pca.basis.size() < s.pairs) {
      sec += "<p>No PCA record: the plan did not fit a basis (a FULL plan, or the adaptive plan has not "
             "decided yet).</p>\n";
    } else {
      double total = 0;
      for (double e : s.pca.eigenvalues) total += e;
      sec += "<table><tr><th>component</th><th>eigenvalue</th><th>explained (of the " +
             std::to_string(nComp) + " stored)</th><th>cumulative</th></tr>\n";
      double cumulative = 0;
      for (std::size_t c = 0; c < nComp; ++c) {
        const double e = s.pca.eigenvalues[c];
        cumulative += e;
        sec += "<tr><td>" + std::to_string(c + 1) + "</td><td>" + fmt(e, 5) + "</td><td>" +
               (total > 0 ? fmtFixed(100 * e / total, 2) + " %" : "—") + "</td><td>" +
               (total > 0 ? fmtFixed(100 * cumulative / total, 2) + " %" : "—") + "</td></tr>\n";
      }
      sec += "</table>\n";
      const std::size_t shown = std::min<std::size_t>(std::min<std::size_t>(nComp, 4), s.pca.basis.size() / s.pairs);
      for (std::size_t c = 0; c < shown; ++c) {
        double amp = 0;
        for (std::size_t p = 0; p < s.pairs; ++p) amp = std::max(amp, std::abs(s.pca.basis[c * s.pairs + p]));
        if (!(amp > 0)) amp = 1;
        const RgbImage img = matrixImage(
            s,
            [&](std::size_t p) -> std::optional<Rgb> {
              return detail::divergingColour(s.pca.basis[c * s.pairs + p] / amp);
            },
            s.pca.selectedPairs);
        sec += "<figure>" + addImage("pca-" + std::to_string(c + 1) + ".png", img) +
               "<figcaption>Component " + std::to_string(c + 1) + " (eigenvalue " +
               fmt(s.pca.eigenvalues[c], 4) + "). " + matrixAxesHtml(s) +
               " Outlined cells: the selected pairs. Signed, linear scale." +
               legendHtml(true, fmt(-amp, 3), fmt(amp, 3), "linear, diverging") + "</figcaption></figure>\n";
      }
      sec += "<p>Selected pairs (" + std::to_string(s.pca.selectedPairs.size()) + "): ";
      for (std::size_t i = 0; i < s.pca.selectedPairs.size(); ++i) {
        const std::int32_t p = s.pca.selectedPairs[i];
        sec += i ? ", " : "";
        if (p >= 0 && static_cast<std::size_t>(p) < s.pairs)
          sec += fmt(m.excitationNm[static_cast<std::size_t>(p)], 5) + "/" +
                 fmt(m.emissionNm[static_cast<std::size_t>(p)], 5) + " nm";
        else
          sec += "#" + std::to_string(p);
      }
      sec += s.pca.selectedPairs.empty() ? "none yet.</p>\n" : " (λi/λo).</p>\n";
    }
    figures.push_back(sec);
  }

  // --- rig time -------------------------------------------------------------------------------
  {
    const double full = result.fullPlanRigTimeS, spent = result.rigTimeS;
    const double top = std::max({spent, std::isfinite(full) ? full : 0.0, 1e-9});
    auto bar = [&](const std::string& label, double v, const char* colour) {
      const double pct = std::isfinite(v) ? 100.0 * v / top : 0.0;
      return "<div class=\"barrow\"><span class=\"barlabel\">" + html(label) +
             "</span><span class=\"barbox\"><span class=\"barfill\" style=\"width:" + fmtFixed(pct, 1) +
             "%;background:" + colour + "\"></span></span><span>" + formatDuration(v) + "</span></div>\n";
    };
    std::string sec = "<h2>Rig time</h2>\n";
    sec += bar("this session", spent, "#3b7dd8");
    sec += bar("a FULL plan", full, "#999999");
    sec += "<p>Spent: " + fmt(spent, 6) + " s over " + std::to_string(lightSteps) + " light and " +
           std::to_string(darkSteps) + " dark steps. A FULL plan of the same " + std::to_string(angleCount) +
           " angles × " + std::to_string(s.pairs) + " pairs: " + fmt(full, 6) + " s" +
           (result.fullPlanExtrapolated
                ? " — <b>extrapolated</b> (the file does not record it): mean rig time per light step × "
                  "pairs × angles + the dark steps spent"
                : " (recorded by the daemon at creation)") +
           ". Ratio spent / full: " + (std::isfinite(full) && full > 0 ? fmtFixed(spent / full, 3) : "—") + ".";
    if (m.estimatedRigTimeS > 0) sec += " The plan's own estimate was " + fmt(m.estimatedRigTimeS, 6) + " s.";
    sec += "</p>\n";
    figures.push_back(sec);
  }

  // --- table slice (and accuracy) -------------------------------------------------------------
  {
    std::size_t slicePair = 0, most = 0;
    for (std::size_t p = 0; p < s.pairs; ++p) {
      std::size_t count = 0;
      for (std::size_t b = 0; b < s.bins; ++b) count += s.state(p, b) == kStateMeasured;
      const bool better = count > most || (count == most && count > 0 &&
                                           m.excitationNm[p] == m.emissionNm[p] &&
                                           m.excitationNm[slicePair] != m.emissionNm[slicePair]);
      if (better) {
        most = count;
        slicePair = p;
      }
    }
    const AngularBinning binning(s.n);
    const int iPhi = s.n / 2;
    const int cellPx = std::max(4, 256 / s.n), panel = s.n * cellPx, gap = 8;
    const int panels = truth ? 3 : 2;
    RgbImage img(panels * panel + (panels - 1) * gap, panel, {255, 255, 255});
    LogScale scale;
    const double sc = truth && std::isfinite(scales[slicePair]) ? scales[slicePair] : 1.0;
    for (int r = 0; r < s.n; ++r)
      for (int c = 0; c < s.n; ++c) {
        const std::size_t b = binning.indexOf(r, c, iPhi);
        if (s.state(slicePair, b) != kStateEmpty && std::isfinite(s.mean(slicePair, b)))
          scale.max = std::max(scale.max, double{s.mean(slicePair, b)} / sc);
        if (truth) scale.max = std::max(scale.max, double{truth->value[slicePair][b]});
      }
    if (!(scale.max > 0)) scale.max = 1;
    scale.decades = 3;
    const Rgb stateColours[] = {{40, 40, 40}, {240, 200, 60}, {70, 110, 190}, {200, 80, 160}};
    for (int r = 0; r < s.n; ++r)
      for (int c = 0; c < s.n; ++c) {
        const std::size_t b = binning.indexOf(r, c, iPhi);
        const std::uint8_t st = s.state(slicePair, b);
        const int y = r * cellPx;
        img.fillRect(c * cellPx, y, cellPx, cellPx,
                     st == kStateEmpty ? kNoDataColour
                                       : detail::sequentialColour(scale.t(double{s.mean(slicePair, b)} / sc)));
        int x = panel + gap;
        if (truth) {
          img.fillRect(x + c * cellPx, y, cellPx, cellPx,
                       st == kStateEmpty ? kNoDataColour
                                         : detail::sequentialColour(scale.t(truth->value[slicePair][b])));
          x += panel + gap;
        }
        img.fillRect(x + c * cellPx, y, cellPx, cellPx, stateColours[st < 4 ? st : 0]);
      }
    const AngularBinning& bn = binning;
    const HalfDiff lo = bn.binCentre(bn.indexOf(0, 0, iPhi)), hi = bn.binCentre(bn.indexOf(s.n - 1, s.n - 1, iPhi));
    std::string sec = std::string("<h2>") + (truth ? "Accuracy" : "Table slice") + "</h2>\n";
    if (result.accuracy) {
      const AccuracyFigures& a = *result.accuracy;
      const auto figuresRows = [](const AccuracyFigures& x, const std::string& label) {
        return "<tr><td>" + label + ", measured (state 1)</td><td>" + std::to_string(x.measuredBins) + "</td><td>" +
               fmtFixed(x.psnrMeasuredDb, 2) + " dB</td><td>" + fmt(x.relativeRmseMeasured, 4) + "</td></tr>\n"
               "<tr><td>" + label + ", reconstructed (state 3)</td><td>" + std::to_string(x.reconstructedBins) +
               "</td><td>" + fmtFixed(x.psnrReconstructedDb, 2) + " dB</td><td>" + fmt(x.relativeRmseReconstructed, 4) +
               "</td></tr>\n";
      };
      sec += "<p>Against the ground truth of the simulator material <b>" + html(a.material) + "</b> at the bin centres" +
             (a.scaleFitted ? ", after fitting one positive scale per pair (least squares over its measured bins): the "
                              "table is uncalibrated."
                            : ", the table as it stands (calibrated, sr⁻¹, no fitted scale) against the truth freed of "
                              "the filters' crosstalk as the calibration frees the table; beside it, labelled, the "
                              "figure after a fitted per-pair scale.") +
             " PSNR peak = the largest truth value among the compared entries.</p>\n<table><tr><th></th>"
             "<th>entries (pair × bin)</th><th>PSNR</th><th>relative RMSE ‖f − t‖/‖t‖</th></tr>\n" +
             figuresRows(a, a.scaleFitted ? "fitted per-pair scale" : "no scale (sr⁻¹)") +
             (result.accuracyFittedScale ? figuresRows(*result.accuracyFittedScale, "fitted per-pair scale") : std::string()) +
             "</table>\n";
      sec += "<details><summary>per pair</summary><table><tr><th>λi nm</th><th>λo nm</th><th>scale</th>"
             "<th>measured</th><th>PSNR</th><th>rel. RMSE</th><th>reconstructed</th><th>PSNR</th>"
             "<th>rel. RMSE</th></tr>\n";
      for (const PairAccuracy& pa : a.perPair)
        sec += "<tr><td>" + fmt(pa.excitationNm, 5) + "</td><td>" + fmt(pa.emissionNm, 5) + "</td><td>" +
               fmt(pa.scale, 5) + "</td><td>" + std::to_string(pa.measuredBins) + "</td><td>" +
               fmtFixed(pa.psnrMeasuredDb, 2) + "</td><td>" + fmt(pa.relativeRmseMeasured, 3) + "</td><td>" +
               std::to_string(pa.reconstructedBins) + "</td><td>" + fmtFixed(pa.psnrReconstructedDb, 2) +
               "</td><td>" + fmt(pa.relativeRmseReconstructed, 3) + "</td></tr>\n";
      sec += "</table></details>\n";
    } else {
      sec += "<p>" + html(truthNote) + "</p>\n";
    }
    sec += "<figure>" + addImage("slice.png", img) + "<figcaption>Pair " +
           fmt(m.excitationNm[slicePair], 5) + "/" + fmt(m.emissionNm[slicePair], 5) +
           " nm (λi/λo, the pair with the most measured bins), the slice φd = " +
           deg(bn.binCentre(bn.indexOf(0, 0, iPhi)).phiDRad) + " (iφd " + std::to_string(iPhi) +
           "): rows θh " + deg(lo.thetaHRad) + " … " + deg(hi.thetaHRad) +
           " (bin centres, square-root spacing, top → bottom), columns θd " + deg(lo.thetaDRad) + " … " +
           deg(hi.thetaDRad) + " (left → right). " +
           (truth ? (calibrated ? "Left: the table; middle: the ground truth; right: bin states."
                                : "Left: the table ÷ the fitted scale; middle: the ground truth; right: bin states.")
                  : (calibrated ? "Left: the table mean (sr⁻¹); right: bin states." : "Left: the table mean (uncalibrated); right: bin states.")) +
           " Grey: empty bin. Log scale over 3 decades." +
           legendHtml(false, fmt(scale.min(), 3), fmt(scale.max, 3), truth || calibrated ? "log₁₀ scale, sr⁻¹" : "log₁₀ scale, DN/s") +
           "<div class=\"legend\">states: <span class=\"sw\" style=\"background:" + detail::cssColour(stateColours[1]) +
           "\"></span>measured <span class=\"sw\" style=\"background:" + detail::cssColour(stateColours[2]) +
           "\"></span>filled <span class=\"sw\" style=\"background:" + detail::cssColour(stateColours[3]) +
           "\"></span>reconstructed <span class=\"sw\" style=\"background:" + detail::cssColour(stateColours[0]) +
           "\"></span>empty</div></figcaption></figure>\n";
    figures.push_back(sec);
  }

  // --- sphere renderings ----------------------------------------------------------------------
  {
    std::string sec = "<h2>Sphere renderings</h2>\n<div class=\"row\">";
    const std::pair<Illuminant, const char*> lights[] = {{Illuminant::kD65, "d65"}, {Illuminant::kA, "a"}};
    double beta = 0;
    for (const auto& [light, name] : lights) {
      RenderOptions ro;
      ro.illuminant = light;
      const std::string file = std::string("sphere-") + name + ".png";
      const RenderResult r = renderSphere(sessionFile, folder / file, ro);
      result.images.push_back(r.file);
      sec += "<figure>" + imgTag(file, r.widthPx, r.heightPx) + "<figcaption>under " +
             (light == Illuminant::kD65 ? "D65 (daylight)" : "A (incandescent, 2856 K)") + "</figcaption></figure>";
    }
    {
      const std::vector<double> angles = detail::distinct(m.anglesDeg);
      beta = angles.empty() ? 40.0 : angles[angles.size() / 2];
    }
    sec += "</div>\n<p>The table rendered on a sphere seen along the camera axis, light at β = " + fmt(beta, 4) +
           "° (the session's middle angle) in the turntable plane; per pixel the bin's bispectral sample "
           "times the illuminant, summed over λi, then CIE 1931 → sRGB with one exposure (99th percentile "
           "of luminance → 1). The table is used as the file holds it (one exposure for the image, so a "
           "calibration changes only its colour balance). Empty bins take the "
           "nearest bin with data; unlit pixels and the background are black.</p>\n";
    figures.push_back(sec);
  }

  // --- decisions ------------------------------------------------------------------------------
  if (!s.decisions.empty()) {
    std::string sec = "<h2>Decisions</h2>\n<ol>";
    const std::size_t first = s.decisions.size() > 50 ? s.decisions.size() - 50 : 0;
    for (std::size_t i = first; i < s.decisions.size(); ++i) sec += "<li>" + html(s.decisions[i]) + "</li>";
    sec += "</ol>" + std::string(first ? "<p>(the last 50)</p>" : "") + "\n";
    figures.push_back(sec);
  }

  // What the table's units are, first in every output (docs/calibration.md).
  result.calibration = calibrated ? "calibrated with " + s.summary.metadata.calibrationPath + " (SHA-256 " +
                                        s.summary.metadata.calibrationSha256 + "): the table is in sr^-1"
                                  : "uncalibrated: the session had no calibration — the table is in DN/s per unit of the "
                                    "geometric factor, comparable with nothing but itself";

  // --- JSON -----------------------------------------------------------------------------------
  const std::string stateNow = s.summary.states.empty() ? "UNKNOWN" : stateName(s.summary.states.back().state);
  const std::string stateReason = s.summary.states.empty() ? "" : s.summary.states.back().reason;
  std::size_t measuredEntries = 0, reconstructedEntries = 0, filledEntries = 0;
  for (std::size_t p = 0; p < s.pairs; ++p)
    for (std::size_t b = 0; b < s.bins; ++b) {
      const std::uint8_t st = s.state(p, b);
      measuredEntries += st == kStateMeasured;
      filledEntries += st == kStateFilled;
      reconstructedEntries += st == kStateReconstructed;
    }
  {
    std::ostringstream j;
    j << "{\n  \"calibration\": " << jsonString(calibrated ? "calibrated" : "uncalibrated")
      << ",\n  \"calibration_note\": " << jsonString(result.calibration) << ",\n  \"folder\": " << jsonString(folder.string()) << ",\n  \"index\": " << jsonString(result.index.string())
      << ",\n  \"images\": [";
    for (std::size_t i = 0; i < result.images.size(); ++i)
      j << (i ? ", " : "") << jsonString(result.images[i].string());
    j << "],\n  \"rig_time_s\": " << jsonNumber(result.rigTimeS)
      << ",\n  \"full_plan_rig_time_s\": " << jsonNumber(result.fullPlanRigTimeS)
      << ",\n  \"full_plan_extrapolated\": " << (result.fullPlanExtrapolated ? "true" : "false")
      << ",\n  \"estimated_rig_time_s\": " << jsonNumber(m.estimatedRigTimeS > 0 ? m.estimatedRigTimeS : kNaN)
      << ",\n  \"accuracy\": ";
    const auto accuracyJson = [&j](const std::optional<AccuracyFigures>& maybe) {
      if (!maybe) {
        j << "null";
        return;
      }
      const AccuracyFigures& a = *maybe;
      j << "{\n    \"material\": " << jsonString(a.material)
        << ",\n    \"scale\": " << jsonString(a.scaleFitted ? "fitted_per_pair" : "none")
        << ",\n    \"psnr_measured_db\": " << jsonNumber(a.psnrMeasuredDb)
        << ",\n    \"psnr_reconstructed_db\": " << jsonNumber(a.psnrReconstructedDb)
        << ",\n    \"relative_rmse_measured\": " << jsonNumber(a.relativeRmseMeasured)
        << ",\n    \"relative_rmse_reconstructed\": " << jsonNumber(a.relativeRmseReconstructed)
        << ",\n    \"measured_bins\": " << a.measuredBins << ",\n    \"reconstructed_bins\": " << a.reconstructedBins
        << ",\n    \"per_pair\": [";
      for (std::size_t i = 0; i < a.perPair.size(); ++i) {
        const PairAccuracy& pa = a.perPair[i];
        j << (i ? "," : "") << "\n      {\"excitation_nm\": " << jsonNumber(pa.excitationNm)
          << ", \"emission_nm\": " << jsonNumber(pa.emissionNm) << ", \"scale\": " << jsonNumber(pa.scale)
          << ", \"psnr_measured_db\": " << jsonNumber(pa.psnrMeasuredDb)
          << ", \"psnr_reconstructed_db\": " << jsonNumber(pa.psnrReconstructedDb)
          << ", \"relative_rmse_measured\": " << jsonNumber(pa.relativeRmseMeasured)
          << ", \"relative_rmse_reconstructed\": " << jsonNumber(pa.relativeRmseReconstructed)
          << ", \"measured_bins\": " << pa.measuredBins << ", \"reconstructed_bins\": " << pa.reconstructedBins << "}";
      }
      j << "\n    ]\n  }";
    };
    accuracyJson(result.accuracy);
    j << ",\n  \"accuracy_fitted_scale\": ";
    accuracyJson(result.accuracyFittedScale);
    j << ",\n  \"accuracy_note\": " << (truthNote.empty() ? "null" : jsonString(truthNote));
    j << ",\n  \"session\": {\n    \"file\": " << jsonString(sessionFile.string())
      << ",\n    \"session_id\": " << jsonString(m.sessionId) << ",\n    \"name\": " << jsonString(m.name)
      << ",\n    \"material\": " << jsonString(m.material) << ",\n    \"software_version\": " << jsonString(m.softwareVersion)
      << ",\n    \"created_utc\": " << jsonString(m.createdUtc) << ",\n    \"plan_strategy\": " << jsonString(s.strategy)
      << ",\n    \"state\": " << jsonString(stateNow) << ",\n    \"state_reason\": " << jsonString(stateReason)
      << ",\n    \"simulator\": " << (simulator ? "true" : "false") << ",\n    \"angles_deg\": [";
    for (std::size_t i = 0; i < m.anglesDeg.size(); ++i) j << (i ? ", " : "") << jsonNumber(m.anglesDeg[i]);
    j << "],\n    \"pairs\": [";
    for (std::size_t p = 0; p < s.pairs; ++p)
      j << (p ? ", " : "") << "[" << jsonNumber(m.excitationNm[p]) << ", " << jsonNumber(m.emissionNm[p]) << "]";
    j << "],\n    \"table_resolution\": " << s.n << ",\n    \"steps\": " << s.summary.steps.size()
      << ",\n    \"frames\": " << s.summary.frameCount << ",\n    \"measured_entries\": " << measuredEntries
      << ",\n    \"filled_entries\": " << filledEntries << ",\n    \"reconstructed_entries\": " << reconstructedEntries
      << ",\n    \"devices\": [";
    for (std::size_t i = 0; i < m.devices.size(); ++i) {
      const store::DeviceRecord& d = m.devices[i];
      j << (i ? ", " : "") << "{\"role\": " << jsonString(d.role) << ", \"model\": " << jsonString(d.model)
        << ", \"serial\": " << jsonString(d.serial) << ", \"firmware\": " << jsonString(d.firmware)
        << ", \"uri\": " << jsonString(d.uri) << "}";
    }
    j << "]\n  }\n}\n";
    result.json = j.str();
  }
  {
    const fs::path jsonFile = folder / "report.json";
    std::ofstream out(jsonFile, std::ios::binary | std::ios::trunc);
    out << result.json;
    if (!out) throw std::runtime_error("cannot write " + jsonFile.string());
  }

  // --- HTML -----------------------------------------------------------------------------------
  {
    std::ostringstream h;
    const std::string title = "brrdf report — " + (m.name.empty() ? m.sessionId : m.name);
    h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" << html(title)
      << "</title>\n<style>\n"
         "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:72em;"
         "padding:0 1em;color:#222;background:#fafafa}\n"
         "h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}\n"
         "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:0.2em 0.6em;"
         "text-align:left}th{background:#eee}\n"
         "figure{display:inline-block;vertical-align:top;margin:0.8em 1.5em 0.8em 0;max-width:60em}\n"
         "figure img{image-rendering:pixelated;border:1px solid #999;background:#000}\n"
         "figcaption{font-size:0.9em;max-width:48em;margin-top:0.3em}\n"
         ".legend{display:flex;align-items:center;gap:0.5em;margin-top:0.4em;font-size:0.9em}\n"
         ".legend .bar{display:inline-block;width:14em;height:1em;border:1px solid #666}\n"
         ".legend .what{color:#666}.sw{display:inline-block;width:1em;height:1em;border:1px solid #666;"
         "margin-left:0.6em}\n"
         ".barrow{display:flex;align-items:center;gap:0.8em;margin:0.3em 0}.barlabel{width:9em}\n"
         ".barbox{display:inline-block;width:30em;height:1.2em;background:#e4e4e4;border:1px solid #aaa}\n"
         ".barfill{display:block;height:100%}\n.row{display:flex;flex-wrap:wrap}\n"
         "</style></head><body>\n<h1>" << html(title) << "</h1>\n";
    h << "<p><b>" << (calibrated ? "Calibrated" : "UNCALIBRATED") << "</b>: " << html(result.calibration) << "</p>\n";
    h << "<table>\n<tr><th>file</th><td>" << html(sessionFile.string()) << "</td></tr>\n"
      << "<tr><th>session</th><td>" << html(m.name) << " (id " << html(m.sessionId) << ")</td></tr>\n"
      << "<tr><th>material</th><td>" << html(m.material) << "</td></tr>\n"
      << "<tr><th>plan</th><td>" << html(s.strategy);
    if (!s.basisDeg.empty()) h << ", basis angles " << html(fmtList(s.basisDeg)) << "°";
    if (s.pairsPerAngle) h << ", " << s.pairsPerAngle << " pairs per angle";
    h << "</td></tr>\n<tr><th>angles β</th><td>" << html(fmtList(m.anglesDeg)) << "° (" << m.anglesDeg.size()
      << ")</td></tr>\n<tr><th>pairs</th><td>" << s.pairs << ": λi " << html(fmtRange(s.ex, "nm")) << ", λo "
      << html(fmtRange(s.em, "nm")) << "</td></tr>\n<tr><th>table</th><td>N = " << s.n << " (" << s.bins
      << " bins a pair); entries measured " << measuredEntries << ", filled " << filledEntries << ", reconstructed "
      << reconstructedEntries << "</td></tr>\n<tr><th>state</th><td>" << html(stateNow)
      << (stateReason.empty() ? "" : " — " + html(stateReason)) << "</td></tr>\n<tr><th>progress</th><td>"
      << s.summary.steps.size() << " steps, " << s.summary.frameCount << " frames</td></tr>\n"
      << "<tr><th>created</th><td>" << html(m.createdUtc) << ", software " << html(m.softwareVersion) << "</td></tr>\n"
      << "<tr><th>devices</th><td>";
    for (std::size_t i = 0; i < m.devices.size(); ++i)
      h << (i ? "<br>" : "") << html(m.devices[i].role) << ": " << html(m.devices[i].model)
        << (m.devices[i].serial.empty() ? "" : " (" + html(m.devices[i].serial) + ")");
    h << (simulator ? "<br><i>a brrdf-sim session</i>" : "") << "</td></tr>\n</table>\n";
    for (const std::string& f : figures) h << f;
    h << "<p style=\"margin-top:3em;color:#888;font-size:0.85em\">Written by brrdfctl report; the figures "
         "are also in report.json.</p>\n</body></html>\n";
    std::ofstream out(result.index, std::ios::binary | std::ios::trunc);
    out << h.str();
    if (!out) throw std::runtime_error("cannot write " + result.index.string());
  }
  return result;
}

}  // namespace brrdf::client
