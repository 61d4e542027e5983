// report_session.cpp — the session file as the report reads it, the simulator's ground truth on
// its bins and the accuracy figures (report_session.hpp).
#include "report_session.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include <google/protobuf/util/json_util.h>

#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/v1/plan.pb.h"
#include "brrdf/v1/session.pb.h"
#include "png_image.hpp"

namespace brrdf::client::report_detail {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

/// A pair's or the whole table's figures (PairAccuracy and AccuracyFigures name them alike).
template <class Scores>
void setScores(Scores& out, const ErrorSum& measured, const ErrorSum& reconstructed) {
  out.measuredBins = measured.count;
  out.reconstructedBins = reconstructed.count;
  out.psnrMeasuredDb = measured.psnrDb();
  out.psnrReconstructedDb = reconstructed.psnrDb();
  out.relativeRmseMeasured = measured.relativeRmse();
  out.relativeRmseReconstructed = reconstructed.relativeRmse();
}

}  // namespace

bool Session::hasData(std::size_t p, std::size_t b) const {
  return state(p, b) != kStateEmpty && std::isfinite(mean(p, b));
}

bool Session::diagonal(std::size_t p) const {
  return std::abs(meta().excitationNm[p] - meta().emissionNm[p]) < 1e-6;
}

std::string stateName(std::int32_t s) {
  const std::string& name = v1::SessionState_Name(static_cast<v1::SessionState>(s));
  return name.empty() ? "state " + std::to_string(s) : name;
}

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

AccuracyFigures computeAccuracy(const Session& s, const Truth& truth, bool fitScale, std::vector<double>& scales) {
  AccuracyFigures a;
  a.material = truth.material;
  a.scaleFitted = fitScale;
  ErrorSum measuredAll, reconstructedAll;
  std::array<std::array<ErrorSum, 3>, 2> byClass{};  // [diagonal 0 / fluorescent 1][measured, filled, reconstructed]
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
      std::array<ErrorSum, 3>& classes = byClass[s.diagonal(p) ? 0 : 1];
      for (std::size_t b = 0; b < s.bins; ++b) {
        const std::uint8_t st = s.state(p, b);
        if (st == kStateEmpty || st > kStateReconstructed || !std::isfinite(s.mean(p, b))) continue;
        const double f = double{s.mean(p, b)} / scale, t = truth.value[p][b];
        classes[st - 1].add(f, t);
        if (st == kStateMeasured) measured.add(f, t);
        if (st == kStateReconstructed) reconstructed.add(f, t);
      }
    } else {
      pa.scale = kNaN;  // no positive fit (no measured bins, or anti-correlated): not compared
    }
    setScores(pa, measured, reconstructed);
    measuredAll.add(measured);
    reconstructedAll.add(reconstructed);
    a.perPair.push_back(pa);
  }
  setScores(a, measuredAll, reconstructedAll);
  const char* pairClass[] = {"diagonal", "fluorescent"};
  const char* stateClass[] = {"measured", "filled", "reconstructed"};
  for (std::size_t d = 0; d < 2; ++d)
    for (std::size_t k = 0; k < 3; ++k) {
      const ErrorSum& e = byClass[d][k];
      a.classes.push_back(AccuracyClass{pairClass[d], stateClass[k], e.count, e.psnrDb(), e.relativeRmse()});
    }
  return a;
}

}  // namespace brrdf::client::report_detail
