// report.cpp — `brrdfctl report`: a session file turned into a folder a person opens.
//
//   index.html        self-contained (inline CSS, no scripts, no external URLs)
//   NAME.png/.pdf/.svg   every figure, drawn by report_figures.py with matplotlib from figures.json
//   sphere-ILLUMINANT.png   the table rendered under each illuminant (core renderer)
//   figures.json      every number a figure shows; report.json the ReportResult
//
// One function per section of the page; each returns its HTML and adds its figures' data to the
// FigureSet (figure_set.hpp). Accuracy: a calibrated table (sr⁻¹) is compared with the truth as it
// stands; an uncalibrated one (f up to a per-pair scale s) after s is fitted per pair by least
// squares over the measured bins, f/s against t — scored per class (diagonal / fluorescent ×
// measured / filled / reconstructed), so the diagonal's large values do not hide the fluorescent
// pairs' error and the fill's bins are not counted as measurements (docs/report.md).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "brrdf/client/output.hpp"
#include "brrdf/client/report.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/colour.hpp"
#include "brrdf/core/render.hpp"
#include "brrdf/core/representation.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/sim/material_file.hpp"
#include "figure_set.hpp"
#include "png_image.hpp"
#include "report_session.hpp"

namespace brrdf::client {
namespace {

namespace fs = std::filesystem;
using namespace report_detail;

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------------------------
// Formatting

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
  return formatFixed(v, decimals);
}

std::string fmtList(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + fmt(v[i], 6);
  return s;
}

/// "a … b (n values)" for a sorted list.
std::string fmtRange(const std::vector<double>& v, const char* unit) {
  if (v.empty()) return "none";
  if (v.size() == 1) return fmt(v[0], 6) + " " + unit;
  return fmt(v.front(), 6) + " … " + fmt(v.back(), 6) + " " + unit + " (" + std::to_string(v.size()) + " values)";
}

/// A PSNR for the page: "—" for none, "∞ (exact)" for an exact match.
std::string dbText(double v) {
  if (std::isnan(v)) return "—";
  if (std::isinf(v)) return v > 0 ? "∞ (exact)" : "−∞";
  return formatFixed(v, 2) + " dB";
}

/// A PSNR for a figure: an exact match (+∞) is drawn at kExactDb, said in the caption.
constexpr double kExactDb = 200.0;
double figureDb(double v) { return std::isinf(v) && v > 0 ? kExactDb : v; }

std::string deg(double rad) { return fmtFixed(rad * 180 / kPi, 1) + "°"; }

std::string pairLabel(const Session& s, std::size_t p) {
  return fmt(s.meta().excitationNm[p], 5) + "/" + fmt(s.meta().emissionNm[p], 5) + " nm";
}

// ---------------------------------------------------------------------------------------------
// What every section reads

struct Context {
  const Session& s;
  fs::path sessionFile;
  fs::path folder;
  bool calibrated = false;
  bool simulator = false;
  std::optional<Truth> truth;
  std::vector<double> scales;  // per pair: table ≈ scale · truth (NaN: not compared)
  std::string truthNote;       // why there is no truth
  ReportResult& result;
  FigureSet& figures;

  /// The table's unit, for axis labels.
  [[nodiscard]] std::string units() const {
    return calibrated ? "table mean (sr⁻¹)" : "table mean (DN/s per unit geometric factor, uncalibrated)";
  }
  /// The truth in the table's units at (pair, bin), NaN when the pair is not compared.
  [[nodiscard]] double truthAt(std::size_t p, std::size_t b) const {
    if (!truth || !std::isfinite(scales[p])) return kNaN;
    return static_cast<double>(truth->value[p][b]) * scales[p];
  }
  [[nodiscard]] double tableAt(std::size_t p, std::size_t b) const {
    return s.hasData(p, b) ? static_cast<double>(s.mean(p, b)) : kNaN;
  }
};

struct EntryCounts {
  std::size_t measured = 0, filled = 0, reconstructed = 0;
};

EntryCounts countEntries(const Session& s) {
  EntryCounts c;
  for (std::size_t p = 0; p < s.pairs; ++p)
    for (std::size_t b = 0; b < s.bins; ++b) {
      const std::uint8_t st = s.state(p, b);
      c.measured += st == kStateMeasured;
      c.filled += st == kStateFilled;
      c.reconstructed += st == kStateReconstructed;
    }
  return c;
}

struct RigTime {
  double light = 0, dark = 0;
  std::size_t lightSteps = 0, darkSteps = 0, angles = 0;
};

RigTime rigTimeOf(const Session& s) {
  RigTime r;
  for (const store::StepRecord& st : s.summary.steps) {
    const double dt = st.rigTimeEndS - st.rigTimeStartS;
    if (!std::isfinite(dt)) continue;
    if (st.pairIndex >= 0) {
      r.light += dt;
      ++r.lightSteps;
    } else {
      r.dark += dt;
      ++r.darkSteps;
    }
  }
  r.angles = detail::distinct(s.meta().anglesDeg).size();
  return r;
}

// ---------------------------------------------------------------------------------------------
// Geometries the matrices and spectra are shown at

struct Geometry {
  std::size_t bin = 0;
  HalfDiff angles{};
  double thetaIRad = 0, thetaORad = 0;  // in the n–h plane's frame (φh = 0)
  std::array<int, 3> coords{};
  std::size_t coverage = 0;  // pairs with data at this bin
  std::string label;
};

std::vector<Geometry> pickGeometries(const Session& s) {
  const AngularBinning binning(s.n);
  std::vector<std::size_t> coverage(s.bins, 0);
  std::size_t best = 0;
  for (std::size_t b = 0; b < s.bins; ++b) {
    for (std::size_t p = 0; p < s.pairs; ++p) coverage[b] += s.state(p, b) != kStateEmpty;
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
    const auto [wi, wo] = fromHalfDiff(g.angles, 0.0);
    g.thetaIRad = std::acos(std::clamp(wi.z(), -1.0, 1.0));
    g.thetaORad = std::acos(std::clamp(wo.z(), -1.0, 1.0));
    g.coords = binning.binCoords(*pick);
    g.coverage = coverage[*pick];
    g.label = target.label;
    out.push_back(g);
  }
  return out;
}

std::string geometryText(const Geometry& g) {
  return "θi = " + deg(g.thetaIRad) + ", θo = " + deg(g.thetaORad) + " (bin " + std::to_string(g.bin) + ": θh = " +
         deg(g.angles.thetaHRad) + ", θd = " + deg(g.angles.thetaDRad) + ", φd = " + deg(g.angles.phiDRad) + ")";
}

// ---------------------------------------------------------------------------------------------
// Figure data

/// A matrix panel: rows λi, columns λo; `value(p)` NaN for "pair without data".
std::string matrixPanel(const Session& s, const std::string& label, const std::function<double(std::size_t)>& value,
                        const std::vector<std::int32_t>& outlined = {}) {
  std::vector<std::vector<double>> values(s.ex.size(), std::vector<double>(s.em.size(), kNaN));
  std::string exists = "[";
  for (std::size_t r = 0; r < s.ex.size(); ++r) {
    exists += r ? ", [" : "[";
    for (std::size_t c = 0; c < s.em.size(); ++c) {
      const std::ptrdiff_t p = s.cell[r][c];
      exists += std::string(c ? ", " : "") + (p >= 0 ? "1" : "0");
      if (p >= 0) values[r][c] = value(static_cast<std::size_t>(p));
    }
    exists += "]";
  }
  exists += "]";
  std::string out = "[";
  for (std::size_t i = 0; i < outlined.size(); ++i) {
    const std::int32_t p = outlined[i];
    if (p < 0 || static_cast<std::size_t>(p) >= s.pairs) continue;
    out += std::string(out.size() > 1 ? ", " : "") + "[" + std::to_string(s.row[static_cast<std::size_t>(p)]) + ", " +
           std::to_string(s.col[static_cast<std::size_t>(p)]) + "]";
  }
  out += "]";
  return "{\"label\": " + jsonString(label) + ", \"values\": " + jsonMatrix(values) + ", \"exists\": " + exists +
         ", \"outlined\": " + out + "}";
}

std::string matrixAxes(const Session& s) {
  return "\"ex_nm\": " + jsonList(s.ex) + ", \"em_nm\": " + jsonList(s.em);
}

double finiteMax(std::initializer_list<double> values, double start = 0) {
  double m = start;
  for (double v : values)
    if (std::isfinite(v)) m = std::max(m, v);
  return m;
}

// ---------------------------------------------------------------------------------------------
// Sections

std::string headerSection(const Context& c, const EntryCounts& counts) {
  const Session& s = c.s;
  const store::SessionMetadata& m = s.meta();
  const std::string stateNow = s.summary.states.empty() ? "UNKNOWN" : stateName(s.summary.states.back().state);
  const std::string stateReason = s.summary.states.empty() ? "" : s.summary.states.back().reason;
  std::ostringstream h;
  h << "<p><b>" << (c.calibrated ? "Calibrated" : "UNCALIBRATED") << "</b>: " << html(c.result.calibration) << "</p>\n";
  h << "<table>\n<tr><th>file</th><td>" << html(c.sessionFile.string()) << "</td></tr>\n"
    << "<tr><th>session</th><td>" << html(m.name) << " (id " << html(m.sessionId) << ")</td></tr>\n"
    << "<tr><th>material</th><td>" << html(m.material) << "</td></tr>\n"
    << "<tr><th>plan</th><td>" << html(s.strategy);
  if (!s.basisDeg.empty()) h << ", basis angles " << html(fmtList(s.basisDeg)) << "°";
  if (s.pairsPerAngle) h << ", " << s.pairsPerAngle << " pairs per angle";
  h << "</td></tr>\n<tr><th>angles β</th><td>" << html(fmtList(m.anglesDeg)) << "° (" << m.anglesDeg.size()
    << ")</td></tr>\n<tr><th>pairs</th><td>" << s.pairs << ": λi " << html(fmtRange(s.ex, "nm")) << ", λo "
    << html(fmtRange(s.em, "nm")) << "</td></tr>\n<tr><th>table</th><td>N = " << s.n << " (" << s.bins
    << " bins a pair); entries measured " << counts.measured << ", filled " << counts.filled << ", reconstructed "
    << counts.reconstructed;
  const std::size_t data = counts.measured + counts.filled + counts.reconstructed;
  if (data > 0)
    h << " — " << fmtFixed(100.0 * static_cast<double>(counts.filled) / static_cast<double>(data), 1)
      << " % of the entries with data were filled by interpolation, "
      << fmtFixed(100.0 * static_cast<double>(counts.reconstructed) / static_cast<double>(data), 1)
      << " % reconstructed from the PCA basis";
  h << "</td></tr>\n<tr><th>state</th><td>" << html(stateNow) << (stateReason.empty() ? "" : " — " + html(stateReason))
    << "</td></tr>\n<tr><th>progress</th><td>" << s.summary.steps.size() << " steps, " << s.summary.frameCount
    << " frames</td></tr>\n<tr><th>created</th><td>" << html(m.createdUtc) << ", software " << html(m.softwareVersion)
    << "</td></tr>\n<tr><th>devices</th><td>";
  for (std::size_t i = 0; i < m.devices.size(); ++i)
    h << (i ? "<br>" : "") << html(m.devices[i].role) << ": " << html(m.devices[i].model)
      << (m.devices[i].serial.empty() ? "" : " (" + html(m.devices[i].serial) + ")");
  h << (c.simulator ? "<br><i>a brrdf-sim session</i>" : "") << "</td></tr>\n</table>\n";
  return h.str();
}

std::string accuracyTable(const AccuracyFigures& a, const std::string& label) {
  std::string t = "<table><tr><th colspan=\"5\">" + html(label) +
                  "</th></tr><tr><th>pairs</th><th>bins</th><th>entries (pair × bin)</th><th>PSNR</th>"
                  "<th>relative RMSE ‖f − t‖/‖t‖</th></tr>\n";
  for (const AccuracyClass& k : a.classes)
    t += "<tr><td>" + k.pairs + "</td><td>" + k.state + "</td><td>" + std::to_string(k.entries) + "</td><td>" +
         dbText(k.psnrDb) + "</td><td>" + fmt(k.relativeRmse, 4) + "</td></tr>\n";
  t += "<tr><th>all</th><td>measured</td><td>" + std::to_string(a.measuredBins) + "</td><td>" + dbText(a.psnrMeasuredDb) +
       "</td><td>" + fmt(a.relativeRmseMeasured, 4) + "</td></tr>\n<tr><th>all</th><td>reconstructed</td><td>" +
       std::to_string(a.reconstructedBins) + "</td><td>" + dbText(a.psnrReconstructedDb) + "</td><td>" +
       fmt(a.relativeRmseReconstructed, 4) + "</td></tr>\n</table>\n";
  return t;
}

std::string accuracySection(Context& c) {
  std::string sec = "<h2>Accuracy</h2>\n";
  if (!c.result.accuracy) return sec + "<p>" + html(c.truthNote) + "</p>\n";
  const AccuracyFigures& a = *c.result.accuracy;
  sec += "<p>Against the ground truth of the simulator material <b>" + html(a.material) + "</b> at the bin centres" +
         (a.scaleFitted ? ", after fitting one positive scale per pair (least squares over its measured bins): the "
                          "table is uncalibrated."
                        : ", the table as it stands (calibrated, sr⁻¹, no fitted scale) against the truth freed of the "
                          "filters' crosstalk as the calibration frees the table; beside it, labelled, the same after a "
                          "fitted per-pair scale (what the calibration's scale error costs).") +
         " Scored per class: the diagonal pairs (λo = λi, reflection) apart from the fluorescent ones (λo &gt; λi), "
         "and the bins the plan measured apart from those the diffusion fill interpolated and those the PCA basis "
         "reconstructed. PSNR = 10 log₁₀(peak² / MSE), peak = the largest truth among the class's own entries.</p>\n";
  sec += accuracyTable(a, a.scaleFitted ? "fitted per-pair scale" : "no scale (sr⁻¹)");
  if (c.result.accuracyFittedScale) sec += accuracyTable(*c.result.accuracyFittedScale, "fitted per-pair scale");

  // Bars per class, and the measured PSNR of every pair as a matrix.
  std::vector<std::string> categories;
  for (const AccuracyClass& k : a.classes) categories.push_back(k.pairs + "\n" + k.state);
  const auto group = [&](const AccuracyFigures& x, const std::string& label, bool psnr) {
    std::vector<double> v;
    for (const AccuracyClass& k : x.classes) v.push_back(psnr ? figureDb(k.psnrDb) : k.relativeRmse);
    return "{\"label\": " + jsonString(label) + ", \"values\": " + jsonList(v) + "}";
  };
  const auto groups = [&](bool psnr) {
    std::string g = "[" + group(a, a.scaleFitted ? "fitted per-pair scale" : "as it stands (sr⁻¹)", psnr);
    if (c.result.accuracyFittedScale) g += ", " + group(*c.result.accuracyFittedScale, "fitted per-pair scale", psnr);
    return g + "]";
  };
  const std::string cats = jsonStrings(categories);
  sec += c.figures.add(
      "accuracy", "bars", "Accuracy by class of entries",
      "\"panels\": [{\"label\": \"PSNR\", \"ylabel\": \"PSNR (dB)\", \"categories\": " + cats + ", \"groups\": " + groups(true) +
          "}, {\"label\": \"relative RMSE\", \"ylabel\": \"‖f − t‖ / ‖t‖\", \"categories\": " + cats +
          ", \"groups\": " + groups(false) + "}]",
      "Left: PSNR per class (each against its own peak); right: relative RMSE. A missing bar (—): the class has no "
      "entries; an exact class is drawn at " + fmt(kExactDb, 3) + " dB.");

  std::vector<double> psnrs;
  for (const PairAccuracy& pa : a.perPair) psnrs.push_back(figureDb(pa.psnrMeasuredDb));
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : psnrs)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!(hi >= lo)) lo = 0, hi = 1;
  if (hi - lo < 1) hi = lo + 1;
  sec += c.figures.add(
      "accuracy-per-pair", "matrix", "Measured-bin PSNR of every pair",
      matrixAxes(c.s) + ", \"scale\": \"linear\", \"vmin\": " + jsonNumber(lo) + ", \"vmax\": " + jsonNumber(hi) +
          ", \"units\": \"PSNR of the measured bins (dB)\", \"panels\": [" +
          matrixPanel(c.s, "per pair", [&](std::size_t p) { return psnrs[p]; }) + "]",
      "Each cell a pair (rows excitation, columns emission): the PSNR of its measured bins against the truth, its own "
      "peak. Hatched: a pair without measured bins; an exact pair is drawn at " + fmt(kExactDb, 3) + " dB.");

  sec += "<details><summary>per pair</summary><table><tr><th>λi nm</th><th>λo nm</th><th>scale</th>"
         "<th>measured</th><th>PSNR</th><th>rel. RMSE</th><th>reconstructed</th><th>PSNR</th>"
         "<th>rel. RMSE</th></tr>\n";
  for (const PairAccuracy& pa : a.perPair)
    sec += "<tr><td>" + fmt(pa.excitationNm, 5) + "</td><td>" + fmt(pa.emissionNm, 5) + "</td><td>" + fmt(pa.scale, 5) +
           "</td><td>" + std::to_string(pa.measuredBins) + "</td><td>" + dbText(pa.psnrMeasuredDb) + "</td><td>" +
           fmt(pa.relativeRmseMeasured, 3) + "</td><td>" + std::to_string(pa.reconstructedBins) + "</td><td>" +
           dbText(pa.psnrReconstructedDb) + "</td><td>" + fmt(pa.relativeRmseReconstructed, 3) + "</td></tr>\n";
  return sec + "</table></details>\n";
}

std::string matricesSection(Context& c, const std::vector<Geometry>& geometries) {
  const Session& s = c.s;
  std::string sec = "<h2>Reradiation matrices</h2>\n<p>The excitation × emission matrix of the table at single "
                    "Rusinkiewicz bins (paper Fig. 1, bottom): the diagonal (dotted) is ordinary reflection, cells "
                    "right of it fluorescence. θi and θo are the bin centre's incidence and exitance angles.</p>\n";
  if (geometries.empty()) return sec + "<p>No bin has data.</p>\n";
  int k = 0;
  for (const Geometry& g : geometries) {
    ++k;
    double vmax = 0;
    for (std::size_t p = 0; p < s.pairs; ++p)
      if (s.hasData(p, g.bin)) vmax = finiteMax({c.tableAt(p, g.bin), c.truthAt(p, g.bin)}, vmax);
    if (!(vmax > 0)) vmax = 1;
    std::string panels = matrixPanel(s, "table", [&](std::size_t p) { return c.tableAt(p, g.bin); });
    if (c.truth)
      panels += ", " + matrixPanel(s, c.calibrated ? "ground truth" : "ground truth × fitted scale",
                                   [&](std::size_t p) { return c.truthAt(p, g.bin); });
    sec += c.figures.add(
        "matrix-" + std::to_string(k), "matrix", "Reradiation matrix, " + g.label + ": " + geometryText(g),
        matrixAxes(s) + ", \"scale\": \"log\", \"vmax\": " + jsonNumber(vmax) + ", \"decades\": 4, \"units\": " +
            jsonString(c.units()) + ", \"panels\": [" + panels + "]",
        std::to_string(g.coverage) + " of " + std::to_string(s.pairs) + " pairs have data here. " +
            (c.truth ? "Left the table, right the truth on the same colour scale. " : std::string()) +
            "Log scale over 4 decades; the range is set by the pairs with data at this bin.");
  }
  return sec;
}

std::string spectraSection(Context& c, const std::vector<Geometry>& geometries) {
  const Session& s = c.s;
  std::string sec = "<h2>Emission and excitation spectra</h2>\n";
  if (geometries.empty()) return sec + "<p>No bin has data.</p>\n";
  const auto it = std::find_if(geometries.begin(), geometries.end(), [](const Geometry& g) { return g.label == "diffuse"; });
  const Geometry& g = it != geometries.end() ? *it : geometries.front();
  // The rows (columns) with the most fluorescence at this bin, up to 4, in wavelength order.
  const auto strongest = [&](bool rows) {
    const std::size_t count = rows ? s.ex.size() : s.em.size();
    std::vector<std::pair<double, std::size_t>> score;
    for (std::size_t i = 0; i < count; ++i) {
      double sum = 0;
      for (std::size_t p = 0; p < s.pairs; ++p)
        if ((rows ? s.row[p] : s.col[p]) == i && !s.diagonal(p) && s.hasData(p, g.bin)) sum += std::max(0.0, c.tableAt(p, g.bin));
      if (sum > 0) score.emplace_back(sum, i);
    }
    std::sort(score.rbegin(), score.rend());
    std::vector<std::size_t> pick;
    for (std::size_t i = 0; i < score.size() && i < 4; ++i) pick.push_back(score[i].second);
    std::sort(pick.begin(), pick.end());
    return pick;
  };
  const auto panel = [&](bool emission) {
    const std::vector<std::size_t> lines = strongest(emission);
    std::string series;
    for (std::size_t k = 0; k < lines.size(); ++k) {
      std::vector<double> x, y, t;
      for (std::size_t p = 0; p < s.pairs; ++p) {
        if ((emission ? s.row[p] : s.col[p]) != lines[k] || s.diagonal(p)) continue;
        x.push_back(emission ? s.meta().emissionNm[p] : s.meta().excitationNm[p]);
        y.push_back(c.tableAt(p, g.bin));
        t.push_back(c.truthAt(p, g.bin));
      }
      std::vector<std::size_t> order(x.size());
      std::iota(order.begin(), order.end(), 0);
      std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
      std::vector<double> xs, ys, ts;
      for (std::size_t i : order) xs.push_back(x[i]), ys.push_back(y[i]), ts.push_back(t[i]);
      const std::string colour = "C" + std::to_string(k);
      const std::string what = (emission ? "λi = " + fmt(s.ex[lines[k]], 5) : "λo = " + fmt(s.em[lines[k]], 5)) + " nm";
      series += std::string(series.empty() ? "" : ", ") + "{\"label\": " + jsonString(what) + ", \"x\": " + jsonList(xs) +
                ", \"y\": " + jsonList(ys) + ", \"style\": \"-o\", \"colour\": \"" + colour + "\"}";
      if (c.truth)
        series += ", {\"label\": " + jsonString(what + ", truth") + ", \"x\": " + jsonList(xs) + ", \"y\": " + jsonList(ts) +
                  ", \"style\": \"--\", \"colour\": \"" + colour + "\"}";
    }
    return "{\"label\": " + jsonString(emission ? "emission spectra (a row of the matrix)" : "excitation spectra (a column)") +
           ", \"xlabel\": " + jsonString(emission ? "emission λo (nm)" : "excitation λi (nm)") + ", \"ylabel\": " +
           jsonString(c.units()) + ", \"log_y\": false, \"empty\": \"no fluorescent pair has data at this bin\", \"series\": [" +
           series + "]}";
  };
  return sec + c.figures.add(
                   "spectra", "lines", "Fluorescence spectra, " + g.label + ": " + geometryText(g),
                   "\"panels\": [" + panel(true) + ", " + panel(false) + "]",
                   "Left: what each of the (up to) four most fluorescent excitation wavelengths re-emits; right: which "
                   "excitation wavelengths feed each of the four strongest emission wavelengths. The diagonal "
                   "(reflection) is left out: its scale is the matrix's. Solid: the table" +
                       std::string(c.truth ? "; dashed: the truth." : "."));
}

std::string slicePanel(const Context& c, std::size_t p, const std::string& label, bool truth, double scale, double& vmax) {
  const Session& s = c.s;
  const AngularBinning binning(s.n);
  const int iPhi = s.n / 2;
  std::vector<std::vector<double>> values(static_cast<std::size_t>(s.n), std::vector<double>(static_cast<std::size_t>(s.n), kNaN));
  for (int r = 0; r < s.n; ++r)
    for (int col = 0; col < s.n; ++col) {
      const std::size_t b = binning.indexOf(r, col, iPhi);
      // Only the bins the table holds: the truth at an empty bin would set a range nothing shown reaches.
      if (!s.hasData(p, b)) continue;
      const double v = truth ? static_cast<double>(c.truth->value[p][b]) : c.tableAt(p, b) / scale;
      values[static_cast<std::size_t>(r)][static_cast<std::size_t>(col)] = v;
      vmax = finiteMax({v}, vmax);
    }
  return "{\"label\": " + jsonString(label) + ", \"values\": " + jsonMatrix(values) + "}";
}

std::string sliceSection(Context& c) {
  const Session& s = c.s;
  // The pair with the most measured bins (a diagonal one on ties), and the fluorescent pair whose
  // measured bins sum highest.
  std::optional<std::size_t> mostMeasured, strongestFluorescent;
  std::size_t most = 0;
  double strongest = 0;
  for (std::size_t p = 0; p < s.pairs; ++p) {
    std::size_t count = 0;
    double sum = 0;
    for (std::size_t b = 0; b < s.bins; ++b)
      if (s.state(p, b) == kStateMeasured) ++count, sum += std::max(0.0, c.tableAt(p, b) / (std::isfinite(c.scales[p]) ? c.scales[p] : 1.0));
    if (count > most || (count == most && count > 0 && s.diagonal(p) && mostMeasured && !s.diagonal(*mostMeasured))) {
      most = count;
      mostMeasured = p;
    }
    if (!s.diagonal(p) && sum > strongest) {
      strongest = sum;
      strongestFluorescent = p;
    }
  }
  std::string sec = "<h2>Table slices</h2>\n";
  if (!mostMeasured) return sec + "<p>No pair has measured bins.</p>\n";
  std::vector<double> hEdges, dEdges;
  for (int i = 0; i <= s.n; ++i) {
    const double x = static_cast<double>(i) / s.n;
    hEdges.push_back(x * x * 90.0);  // θh's square-root mapping: bin i spans ((i/N)², ((i+1)/N)²) · 90°
    dEdges.push_back(x * 90.0);
  }
  const AngularBinning binning(s.n);
  const int iPhi = s.n / 2;
  std::vector<std::size_t> pairs{*mostMeasured};
  if (strongestFluorescent && *strongestFluorescent != *mostMeasured) pairs.push_back(*strongestFluorescent);
  int k = 0;
  for (std::size_t p : pairs) {
    ++k;
    const double scale = c.truth && std::isfinite(c.scales[p]) ? c.scales[p] : 1.0;
    double vmax = 0;
    std::string panels = slicePanel(c, p, c.truth && !c.calibrated ? "table ÷ fitted scale" : "table", false, scale, vmax);
    if (c.truth) panels += ", " + slicePanel(c, p, "ground truth", true, 1.0, vmax);
    if (!(vmax > 0)) vmax = 1;
    std::vector<std::vector<double>> states(static_cast<std::size_t>(s.n), std::vector<double>(static_cast<std::size_t>(s.n)));
    for (int r = 0; r < s.n; ++r)
      for (int col = 0; col < s.n; ++col)
        states[static_cast<std::size_t>(r)][static_cast<std::size_t>(col)] = s.state(p, binning.indexOf(r, col, iPhi));
    panels += ", {\"label\": \"bin states\", \"states\": " + jsonMatrix(states) + "}";
    const std::string which = k == 1 ? "the pair with the most measured bins" : "the strongest fluorescent pair";
    sec += c.figures.add(
        "slice-" + std::to_string(k), "slice",
        "θh × θd slice of pair " + pairLabel(s, p) + " at φd = " + deg(binning.binCentre(binning.indexOf(0, 0, iPhi)).phiDRad),
        "\"theta_h_edges_deg\": " + jsonList(hEdges) + ", \"theta_d_edges_deg\": " + jsonList(dEdges) + ", \"vmax\": " +
            jsonNumber(vmax) + ", \"decades\": 3, \"units\": " + jsonString(c.truth || c.calibrated ? "sr⁻¹" : c.units()) +
            ", \"panels\": [" + panels + "]",
        "Pair " + html(pairLabel(s, p)) + " (λi/λo, " + which + "), the slice iφd = " + std::to_string(iPhi) +
            "; θh on MERL's square-root axis (bins crowd towards the highlight). Grey: a bin without data. Log scale over "
            "3 decades, its range set by the bins shown.");
  }
  return sec;
}

std::string pcaSection(Context& c) {
  const Session& s = c.s;
  std::string sec = "<h2>PCA components</h2>\n";
  const std::size_t nComp = s.pca.eigenvalues.size();
  if (nComp == 0 || s.pca.basis.size() < s.pairs)
    return sec + "<p>No PCA record: the plan did not fit a basis (a FULL plan, or the adaptive plan has not decided "
                 "yet).</p>\n";
  double total = 0;
  for (double e : s.pca.eigenvalues) total += e;
  std::vector<double> index, explained, cumulative;
  double running = 0;
  sec += "<table><tr><th>component</th><th>eigenvalue</th><th>explained (of the " + std::to_string(nComp) +
         " stored)</th><th>cumulative</th></tr>\n";
  for (std::size_t k = 0; k < nComp; ++k) {
    const double e = s.pca.eigenvalues[k];
    running += e;
    index.push_back(static_cast<double>(k + 1));
    explained.push_back(total > 0 ? 100 * e / total : kNaN);
    cumulative.push_back(total > 0 ? 100 * running / total : kNaN);
    sec += "<tr><td>" + std::to_string(k + 1) + "</td><td>" + fmt(e, 5) + "</td><td>" + fmtFixed(explained.back(), 2) +
           " %</td><td>" + fmtFixed(cumulative.back(), 2) + " %</td></tr>\n";
  }
  sec += "</table>\n";
  sec += c.figures.add("pca-eigenvalues", "lines", "PCA eigenvalues",
                       "\"panels\": [{\"label\": \"\", \"xlabel\": \"component\", \"ylabel\": \"variance explained (%)\", "
                       "\"log_y\": true, \"series\": [{\"label\": \"each\", \"x\": " + jsonList(index) + ", \"y\": " +
                           jsonList(explained) + ", \"style\": \"-o\"}, {\"label\": \"cumulative\", \"x\": " + jsonList(index) +
                           ", \"y\": " + jsonList(cumulative) + ", \"style\": \"-s\"}]}]",
                       "Share of the stored components' variance, each and cumulative (log axis).");
  const std::size_t shown = std::min<std::size_t>(std::min<std::size_t>(nComp, 4), s.pca.basis.size() / s.pairs);
  std::string panels;
  for (std::size_t k = 0; k < shown; ++k) {
    double amp = 0;
    for (std::size_t p = 0; p < s.pairs; ++p) amp = std::max(amp, std::abs(s.pca.basis[k * s.pairs + p]));
    if (!(amp > 0)) amp = 1;
    panels += std::string(k ? ", " : "") +
              matrixPanel(s, "component " + std::to_string(k + 1) + " (" + fmtFixed(explained[k], 1) + " %)",
                          [&](std::size_t p) { return s.pca.basis[k * s.pairs + p] / amp; }, s.pca.selectedPairs);
  }
  sec += c.figures.add("pca-components", "matrix", "PCA components as reradiation matrices",
                       matrixAxes(s) + ", \"scale\": \"diverging\", \"amplitude\": 1, \"units\": \"weight ÷ the component's largest |weight|\", \"panels\": [" +
                           panels + "]",
                       "Signed, each component scaled by its largest weight. Outlined: the pairs the plan selected to "
                       "measure at every angle.");
  sec += "<p>Selected pairs (" + std::to_string(s.pca.selectedPairs.size()) + "): ";
  for (std::size_t i = 0; i < s.pca.selectedPairs.size(); ++i) {
    const std::int32_t p = s.pca.selectedPairs[i];
    sec += i ? ", " : "";
    sec += p >= 0 && static_cast<std::size_t>(p) < s.pairs ? pairLabel(s, static_cast<std::size_t>(p)) : "#" + std::to_string(p);
  }
  return sec + (s.pca.selectedPairs.empty() ? "none yet.</p>\n" : " (λi/λo).</p>\n");
}

struct NamedIlluminant {
  const char* name;   // illuminantByName's
  const char* title;
};
constexpr NamedIlluminant kRenderIlluminants[] = {{"d65", "D65 daylight"},
                                                  {"a", "A incandescent (2856 K)"},
                                                  {"f11", "F11 triband fluorescent"},
                                                  {"white-led", "white LED"},
                                                  {"uva", "UV-A 365 nm black light"}};

std::string renderingsSection(Context& c, const SessionTable& st) {
  constexpr int kSizePx = 256;
  const double beta = middleAngleDeg(st);
  std::string panels, links;
  for (const NamedIlluminant& il : kRenderIlluminants) {
    const SphereImage image = rigSphere(st, illuminantByName(il.name), beta, kSizePx);
    const std::string file = std::string("sphere-") + il.name + ".png";
    writeSpherePng(image, displayExposure(image), c.folder / file);
    c.result.images.push_back(c.folder / file);
    panels += std::string(panels.empty() ? "" : ", ") + "{\"file\": " + jsonString(file) + ", \"label\": " + jsonString(il.title) + "}";
    links += std::string(links.empty() ? "" : " · ") + "<a href=\"" + html(file) + "\">" + html(il.name) + "</a>";
  }
  return "<h2>Renderings</h2>\n" +
         c.figures.add("renderings", "images", "The table on a sphere under five illuminants",
                       "\"panels\": [" + panels + "]",
                       "Light at β = " + fmt(beta, 4) +
                           "° (the session's middle angle) from the camera in the turntable plane; the bispectral "
                           "rendering equation on the session's pairs with multilinear lookup in the table (docs/render.md), "
                           "CIE 1931 → sRGB, each image exposed so its 99th percentile of the brightest channel is 1 "
                           "(the UV-A image shows only what fluorescence re-emits into the visible). A magenta checker "
                           "marks pixels whose angles the table holds no data near. Each at full size (" + std::to_string(kSizePx) + " px): " + links + ".");
}

std::string representationSection(Context& c, const SessionTable& st) {
  constexpr int kSizePx = 64;  // the choice's renderings: ΔE statistics settle well below the page's size
  std::vector<Representation> candidates;
  try {
    candidates = candidateRepresentations(st.pairs, st.table, cieD65());
  } catch (const std::exception& e) {
    // A pair set the reductions cannot fold (an emission band without its diagonal pair): said so.
    c.result.representationNote = std::string("no representation choice: ") + e.what();
    return "<h2>Which representation this table needs</h2>\n<p>" + html(c.result.representationNote) + "</p>\n";
  }
  std::string sec = "<h2>Which representation this table needs</h2>\n<p>Each representation derived from the table "
                    "rendered against the full bispectral table under a scene; the smallest within mean ΔE00 ≤ 1 and "
                    "99th percentile ≤ 3 is chosen (docs/render.md; <code>brrdfctl render --choose</code> writes it). "
                    "Rendered at " + std::to_string(kSizePx) + " px.</p>\n";
  std::vector<std::string> sceneNames;
  std::vector<RepresentationChoice> choices;
  for (const char* sceneName : {"daylight", "incandescent", "uva"}) {
    const RenderScene scene = builtinScene(sceneName, kSizePx);
    const RepresentationChoice choice = chooseRepresentation(st.pairs, st.table, candidates, scene, {}, nullptr, threadedRows());
    SceneChoice sc;
    sc.scene = sceneName;
    sc.chosen = choice.chosenName;
    sc.papersChoice = papersChoice(choice);
    for (const RepresentationScore& r : choice.scores)
      sc.scores.push_back(SceneChoice::Score{r.name, r.bytes, r.meanDeltaE, r.p99DeltaE, r.withinTolerance});
    c.result.representations.push_back(std::move(sc));
    sceneNames.push_back(sceneName);
    choices.push_back(choice);
  }
  sec += "<table><tr><th>representation</th><th>bytes</th>";
  for (const SceneChoice& sc : c.result.representations) sec += "<th>" + html(sc.scene) + " mean / p99 ΔE00</th>";
  sec += "</tr>\n";
  for (std::size_t i = 0; i < c.result.representations.front().scores.size(); ++i) {
    const SceneChoice::Score& first = c.result.representations.front().scores[i];
    sec += "<tr><td>" + html(first.name) + "</td><td>" + formatBytes(first.bytes) + "</td>";
    for (const SceneChoice& sc : c.result.representations) {
      const SceneChoice::Score& r = sc.scores[i];
      const bool chosen = r.name == sc.chosen;
      sec += std::string("<td") + (r.withinTolerance ? "" : " class=\"out\"") + ">" + (chosen ? "<b>" : "") +
             fmtFixed(r.meanDeltaE, 2) + " / " + fmtFixed(r.p99DeltaE, 2) + (chosen ? " ← chosen</b>" : "") + "</td>";
    }
    sec += "</tr>\n";
  }
  sec += "</table>\n<p>";
  for (const SceneChoice& sc : c.result.representations)
    sec += "<b>" + html(sc.scene) + "</b>: " + html(sc.chosen) + " (among the paper's four: " + html(sc.papersChoice) + "). ";
  sec += "Grey cells exceed the tolerance.</p>\n";
  return sec + c.figures.add("representations", "scatter", "Size against rendering error per representation and scene",
                             choiceScatterFields(sceneNames, choices, DeltaETolerance{}.mean),
                             "Every candidate under each scene; the dashed line is the mean tolerance, the circled point "
                             "each scene's choice (none circled: only the full table is within tolerance). Errors below "
                             "0.001 are drawn at 0.001 and named in the table only.");
}

std::string rigTimeSection(Context& c, const RigTime& rt) {
  const ReportResult& r = c.result;
  const double full = r.fullPlanRigTimeS, spent = r.rigTimeS;
  const double hours = std::max(spent, std::isfinite(full) ? full : 0.0) >= 7200 ? 3600 : 60;
  const char* unit = hours == 3600 ? "h" : "min";
  std::string sec = "<h2>Rig time</h2>\n";
  sec += c.figures.add("rig-time", "bars", "Rig time against a FULL plan",
                       "\"panels\": [{\"label\": \"\", \"ylabel\": \"rig time (" + std::string(unit) +
                           ")\", \"categories\": [\"this session\", \"FULL plan\"], \"groups\": [{\"label\": \"rig time\", \"values\": " +
                           jsonList({spent / hours, full / hours}) + "}]}]",
                       std::string("The FULL plan: every pair at every angle of this session") +
                           (r.fullPlanExtrapolated ? ", extrapolated (the file does not record it)." : ", as the daemon recorded it."));
  sec += "<p>Spent: " + fmt(spent, 6) + " s over " + std::to_string(rt.lightSteps) + " light and " +
         std::to_string(rt.darkSteps) + " dark steps. A FULL plan of the same " + std::to_string(rt.angles) + " angles × " +
         std::to_string(c.s.pairs) + " pairs: " + fmt(full, 6) + " s" +
         (r.fullPlanExtrapolated ? " — <b>extrapolated</b> (the file does not record it): mean rig time per light step × "
                                   "pairs × angles + the dark steps spent"
                                 : " (recorded by the daemon at creation)") +
         ". Ratio spent / full: " + (std::isfinite(full) && full > 0 ? fmtFixed(spent / full, 3) : "—") + ".";
  if (c.s.meta().estimatedRigTimeS > 0) sec += " The plan's own estimate was " + fmt(c.s.meta().estimatedRigTimeS, 6) + " s.";
  return sec + "</p>\n";
}

std::string decisionsSection(const Session& s) {
  if (s.decisions.empty()) return "";
  std::string sec = "<h2>Decisions</h2>\n<ol>";
  const std::size_t first = s.decisions.size() > 50 ? s.decisions.size() - 50 : 0;
  for (std::size_t i = first; i < s.decisions.size(); ++i) sec += "<li>" + html(s.decisions[i]) + "</li>";
  return sec + "</ol>" + std::string(first ? "<p>(the last 50)</p>" : "") + "\n";
}

// ---------------------------------------------------------------------------------------------
// report.json and the page

void accuracyJson(std::ostringstream& j, const std::optional<AccuracyFigures>& maybe) {
  if (!maybe) {
    j << "null";
    return;
  }
  const AccuracyFigures& a = *maybe;
  j << "{\n    \"material\": " << jsonString(a.material) << ",\n    \"scale\": " << jsonString(a.scaleFitted ? "fitted_per_pair" : "none")
    << ",\n    \"psnr_measured_db\": " << jsonNumber(a.psnrMeasuredDb)
    << ",\n    \"psnr_reconstructed_db\": " << jsonNumber(a.psnrReconstructedDb)
    << ",\n    \"relative_rmse_measured\": " << jsonNumber(a.relativeRmseMeasured)
    << ",\n    \"relative_rmse_reconstructed\": " << jsonNumber(a.relativeRmseReconstructed)
    << ",\n    \"measured_bins\": " << a.measuredBins << ",\n    \"reconstructed_bins\": " << a.reconstructedBins
    << ",\n    \"classes\": [";
  for (std::size_t i = 0; i < a.classes.size(); ++i) {
    const AccuracyClass& k = a.classes[i];
    j << (i ? "," : "") << "\n      {\"pairs\": " << jsonString(k.pairs) << ", \"state\": " << jsonString(k.state)
      << ", \"entries\": " << k.entries << ", \"psnr_db\": " << jsonNumber(k.psnrDb)
      << ", \"relative_rmse\": " << jsonNumber(k.relativeRmse) << "}";
  }
  j << "\n    ],\n    \"per_pair\": [";
  for (std::size_t i = 0; i < a.perPair.size(); ++i) {
    const PairAccuracy& pa = a.perPair[i];
    j << (i ? "," : "") << "\n      {\"excitation_nm\": " << jsonNumber(pa.excitationNm) << ", \"emission_nm\": " << jsonNumber(pa.emissionNm)
      << ", \"scale\": " << jsonNumber(pa.scale) << ", \"psnr_measured_db\": " << jsonNumber(pa.psnrMeasuredDb)
      << ", \"psnr_reconstructed_db\": " << jsonNumber(pa.psnrReconstructedDb)
      << ", \"relative_rmse_measured\": " << jsonNumber(pa.relativeRmseMeasured)
      << ", \"relative_rmse_reconstructed\": " << jsonNumber(pa.relativeRmseReconstructed)
      << ", \"measured_bins\": " << pa.measuredBins << ", \"reconstructed_bins\": " << pa.reconstructedBins << "}";
  }
  j << "\n    ]\n  }";
}

std::string reportJson(const Context& c, const EntryCounts& counts) {
  const ReportResult& r = c.result;
  const Session& s = c.s;
  const store::SessionMetadata& m = s.meta();
  const std::string stateNow = s.summary.states.empty() ? "UNKNOWN" : stateName(s.summary.states.back().state);
  const std::string stateReason = s.summary.states.empty() ? "" : s.summary.states.back().reason;
  std::ostringstream j;
  const auto paths = [&j](const std::vector<fs::path>& v) {
    j << "[";
    for (std::size_t i = 0; i < v.size(); ++i) j << (i ? ", " : "") << jsonString(v[i].string());
    j << "]";
  };
  j << "{\n  \"calibration\": " << jsonString(c.calibrated ? "calibrated" : "uncalibrated")
    << ",\n  \"calibration_note\": " << jsonString(r.calibration) << ",\n  \"folder\": " << jsonString(c.folder.string())
    << ",\n  \"index\": " << jsonString(r.index.string()) << ",\n  \"images\": ";
  paths(r.images);
  j << ",\n  \"vector_figures\": ";
  paths(r.vectorFigures);
  j << ",\n  \"rig_time_s\": " << jsonNumber(r.rigTimeS) << ",\n  \"full_plan_rig_time_s\": " << jsonNumber(r.fullPlanRigTimeS)
    << ",\n  \"full_plan_extrapolated\": " << (r.fullPlanExtrapolated ? "true" : "false")
    << ",\n  \"estimated_rig_time_s\": " << jsonNumber(m.estimatedRigTimeS > 0 ? m.estimatedRigTimeS : kNaN) << ",\n  \"accuracy\": ";
  accuracyJson(j, r.accuracy);
  j << ",\n  \"accuracy_fitted_scale\": ";
  accuracyJson(j, r.accuracyFittedScale);
  j << ",\n  \"accuracy_note\": " << (c.truthNote.empty() ? "null" : jsonString(c.truthNote))
    << ",\n  \"representation_note\": " << (r.representationNote.empty() ? "null" : jsonString(r.representationNote))
    << ",\n  \"representations\": [";
  for (std::size_t i = 0; i < r.representations.size(); ++i) {
    const SceneChoice& sc = r.representations[i];
    j << (i ? "," : "") << "\n    {\"scene\": " << jsonString(sc.scene) << ", \"chosen\": " << jsonString(sc.chosen)
      << ", \"papers_choice\": " << jsonString(sc.papersChoice) << ", \"scores\": [";
    for (std::size_t k = 0; k < sc.scores.size(); ++k) {
      const SceneChoice::Score& x = sc.scores[k];
      j << (k ? ", " : "") << "{\"name\": " << jsonString(x.name) << ", \"bytes\": " << x.bytes
        << ", \"mean_delta_e00\": " << jsonNumber(x.meanDeltaE) << ", \"p99_delta_e00\": " << jsonNumber(x.p99DeltaE)
        << ", \"within_tolerance\": " << (x.withinTolerance ? "true" : "false") << "}";
    }
    j << "]}";
  }
  j << "\n  ],\n  \"session\": {\n    \"file\": " << jsonString(c.sessionFile.string()) << ",\n    \"session_id\": " << jsonString(m.sessionId)
    << ",\n    \"name\": " << jsonString(m.name) << ",\n    \"material\": " << jsonString(m.material)
    << ",\n    \"software_version\": " << jsonString(m.softwareVersion) << ",\n    \"created_utc\": " << jsonString(m.createdUtc)
    << ",\n    \"plan_strategy\": " << jsonString(s.strategy) << ",\n    \"state\": " << jsonString(stateNow)
    << ",\n    \"state_reason\": " << jsonString(stateReason) << ",\n    \"simulator\": " << (c.simulator ? "true" : "false")
    << ",\n    \"angles_deg\": [";
  for (std::size_t i = 0; i < m.anglesDeg.size(); ++i) j << (i ? ", " : "") << jsonNumber(m.anglesDeg[i]);
  j << "],\n    \"pairs\": [";
  for (std::size_t p = 0; p < s.pairs; ++p)
    j << (p ? ", " : "") << "[" << jsonNumber(m.excitationNm[p]) << ", " << jsonNumber(m.emissionNm[p]) << "]";
  j << "],\n    \"table_resolution\": " << s.n << ",\n    \"steps\": " << s.summary.steps.size()
    << ",\n    \"frames\": " << s.summary.frameCount << ",\n    \"measured_entries\": " << counts.measured
    << ",\n    \"filled_entries\": " << counts.filled << ",\n    \"reconstructed_entries\": " << counts.reconstructed
    << ",\n    \"devices\": [";
  for (std::size_t i = 0; i < m.devices.size(); ++i) {
    const store::DeviceRecord& d = m.devices[i];
    j << (i ? ", " : "") << "{\"role\": " << jsonString(d.role) << ", \"model\": " << jsonString(d.model)
      << ", \"serial\": " << jsonString(d.serial) << ", \"firmware\": " << jsonString(d.firmware) << ", \"uri\": " << jsonString(d.uri) << "}";
  }
  j << "]\n  }\n}\n";
  return j.str();
}

void writeText(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

std::string page(const Context& c, const std::vector<std::string>& sections, const std::string& figuresNote) {
  const store::SessionMetadata& m = c.s.meta();
  const std::string title = "brrdf report — " + (m.name.empty() ? m.sessionId : m.name);
  std::string h = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" + html(title) +
                  "</title>\n<style>\n"
                  "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:80em;"
                  "padding:0 1em;color:#222;background:#fafafa}\n"
                  "h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}\n"
                  "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:0.2em 0.6em;"
                  "text-align:left}th{background:#eee}td.out{color:#999}\n"
                  "figure{margin:1em 0}figure img{max-width:100%;height:auto;background:#fff}\n"
                  "figcaption{font-size:0.9em;max-width:60em;margin-top:0.3em}.formats{color:#666}\n"
                  "</style></head><body>\n<h1>" + html(title) + "</h1>\n";
  for (const std::string& s : sections) h += s;
  h += figuresNote;
  h += "<p style=\"margin-top:3em;color:#888;font-size:0.85em\">Written by brrdfctl report; every number is also in "
       "report.json, every figure's data in figures.json.</p>\n</body></html>\n";
  return h;
}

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
  FigureSet figures(folder);
  Context c{s, sessionFile, folder, !m.calibrationPath.empty(), isSimulatorSession(m), std::nullopt,
            std::vector<double>(s.pairs, kNaN), "", result, figures};

  // Ground truth: named, or the simulator session's own material.
  const fs::path materialsDir = options.materialsDir.empty() ? sim::defaultMaterialsDir() : options.materialsDir;
  std::optional<std::string> truthName = options.truthMaterial;
  if (!truthName) {
    if (!c.simulator) {
      c.truthNote = "Not a simulator session (no device identifies as brrdf-sim), so no ground truth is known; "
                    "brrdfctl report --truth MATERIAL compares with a simulator material.";
    } else {
      const std::vector<std::string> known = sim::listMaterials(materialsDir);
      if (std::find(known.begin(), known.end(), m.material) != known.end())
        truthName = m.material;
      else
        c.truthNote = "A simulator session, but its material '" + m.material + "' is not a material of " +
                      materialsDir.string() + "; brrdfctl report --truth MATERIAL names one.";
    }
  }
  if (truthName) {
    const sim::SimRigConfig simRig = [&] {
      if (options.simRigConfig.empty()) return sim::SimRigConfig::defaults();
      try {
        return sim::loadSimRigConfig(options.simRigConfig);
      } catch (const std::exception& e) {
        throw std::runtime_error("--sim-rig " + options.simRigConfig.string() + ": " + e.what());
      }
    }();
    // A calibrated table is in sr⁻¹ with the crosstalk's leak removed: compared as it stands.
    c.truth = computeTruth(s, *truthName, materialsDir, simRig,
                           c.calibrated ? sim::TruthCrosstalk::kCrosstalkRemoved : sim::TruthCrosstalk::kAsMeasured);
    result.accuracy = computeAccuracy(s, *c.truth, !c.calibrated, c.scales);
    if (c.calibrated) {
      std::vector<double> fitted;
      result.accuracyFittedScale = computeAccuracy(s, *c.truth, true, fitted);
    }
  }

  const RigTime rt = rigTimeOf(s);
  result.rigTimeS = rt.light + rt.dark;
  if (m.fullPlanRigTimeS > 0) {
    result.fullPlanRigTimeS = m.fullPlanRigTimeS;
  } else {
    result.fullPlanExtrapolated = true;
    result.fullPlanRigTimeS = rt.lightSteps > 0 ? rt.light / static_cast<double>(rt.lightSteps) *
                                                          static_cast<double>(s.pairs * rt.angles) + rt.dark
                                                : kNaN;
  }
  // What the table's units are, first in every output (docs/calibration.md).
  result.calibration = c.calibrated ? "calibrated with " + m.calibrationPath + " (SHA-256 " + m.calibrationSha256 +
                                          "): the table is in sr^-1"
                                    : "uncalibrated: the session had no calibration — the table is in DN/s per unit of the "
                                      "geometric factor, comparable with nothing but itself";

  const EntryCounts counts = countEntries(s);
  const std::vector<Geometry> geometries = pickGeometries(s);
  // The renderer's view of the slabs just read (not a second read of the file).
  const SessionTable table = [&] {
    try {
      return sessionTable(m, s.slabs, true);
    } catch (const std::exception& e) {
      throw std::runtime_error(sessionFile.string() + ": " + e.what());
    }
  }();
  std::vector<std::string> sections;
  sections.push_back(headerSection(c, counts));
  sections.push_back(accuracySection(c));
  sections.push_back(matricesSection(c, geometries));
  sections.push_back(spectraSection(c, geometries));
  sections.push_back(sliceSection(c));
  sections.push_back(renderingsSection(c, table));
  if (options.chooseRepresentation) {
    sections.push_back(representationSection(c, table));
  } else {
    result.representationNote = "representation choice skipped (ReportOptions::chooseRepresentation)";
    sections.push_back("<h2>Which representation this table needs</h2>\n<p>Not chosen in this report.</p>\n");
  }
  sections.push_back(pcaSection(c));
  sections.push_back(rigTimeSection(c, rt));
  sections.push_back(decisionsSection(s));

  // The numbers first (report.json, figures.json, the page), then the drawing: a machine without
  // matplotlib still gets every number, and the page says why its figures are missing.
  figures.write();
  std::string figuresNote;
  std::optional<std::runtime_error> drawError;
  if (options.drawFigures) {
    try {
      const FigureSet::Drawn drawn = figures.draw();
      result.images.insert(result.images.end(), drawn.png.begin(), drawn.png.end());
      result.vectorFigures = drawn.vector;
    } catch (const std::runtime_error& e) {
      drawError = e;
      figuresNote = "<p><b>The figures could not be drawn</b>: " + html(e.what()) + "</p>\n";
    }
  } else {
    figuresNote = "<p><b>The figures were not drawn</b> (brrdfctl report --no-figures): their data is in figures.json; "
                  "/usr/bin/python3 report_figures.py FOLDER draws them.</p>\n";
  }
  result.json = reportJson(c, counts);
  writeText(folder / "report.json", result.json);
  writeText(result.index, page(c, sections, figuresNote));
  if (drawError) throw *drawError;
  return result;
}

}  // namespace brrdf::client
