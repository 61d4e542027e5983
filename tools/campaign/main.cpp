// brrdf-campaign — the scoring half of deploy/run-campaign.sh (docs/campaign.md).
//
//   brrdf-campaign check --material M [--sim-rig FILE]
//       loads the material (library name or .toml file) and the simulator rig config the way
//       brrdf-sim does, and says what is wrong with either before anything is started.
//   brrdf-campaign score --material M --sim-rig FILE LABEL=SESSION.h5 …
//       scores each session file against the simulator's ground truth and prints one JSON object.
//
// Scoring (docs/campaign.md states the same):
//   * truth: sim::GroundTruth of the material on the session's pairs, with the bands the
//     simulated rig really uses (sim::Renderer::bandSet of the campaign's rig config), taken two
//     ways: `bin_centre_truth` at the centre of every bin of the session's N³ table (what
//     `brrdfctl report` compares with), and `sampled_truth` averaged over the directions the rig
//     samples each bin with (every pixel the pipeline bins at every angle of the plan);
//   * a calibrated session (its file holds /calibration: brrdfd divided by the calibration's s and
//     removed the filters' crosstalk) is scored as it stands, in sr⁻¹ — s = 1, "accuracy_scale":
//     "none" — against the truth with the crosstalk's leaked reflection removed as the
//     correction does (sim::TruthCrosstalk::kCrosstalkRemoved);
//   * an uncalibrated table ("accuracy_scale": "exact_response") is f up to a per-pair scale s,
//     the rig's response. The headline
//     figures divide by the simulated rig's exact response — s = electrons_per_s_per_unit ·
//     conversion gain · the truth's band normalisation, what a perfect calibration would give
//     (`sampled_truth`, `bin_centre_truth`); `scale_fit` also fits s per pair by least squares
//     over the pair's measured bins (state 1), s = Σ f·t / Σ t², as `brrdfctl report` does (a pair
//     without a positive fit is left out: pairs_scaled) — on a pair whose truth is ≈ 0 that fit
//     is a fit to noise, which is why it is not the headline; `response_check` is the median over
//     the bright pairs of fitted / exact s (≈ 1 says the exact response is the table's);
//   * the bins scored: the truth is defined there and at least one scaled pair has data (state 1
//     measured or 3 reconstructed, finite); in a bin, the entries without data (state 0 / 2) are
//     left out of both renderings — entry_coverage and missing_truth_energy say how much that is;
//   * rendering of a bin = Σ_pairs value · renderWeightsD65(pairs) (linear sRGB, D65, a white
//     diffuser renders at Y = 1), for the truth and for the table ÷ s;
//   * rest_psnr_db / highlight_psnr_db: psnrHighlightSplit over the R, G, B values of every scored
//     bin (highlight: truth value > ½ of the largest truth value; both against that peak);
//   * delta_e00: mean CIEDE2000 over the scored bins (L*a*b* relative to the sRGB white, Y = 1);
//   * rel_rmse: √(Σ (f/s − t)² / Σ t²) over the reconstructed entries (pair, bin) with state 3 —
//     null when the session reconstructed nothing; rel_rmse_measured the same over state 1.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/metrics.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"
#include "brrdf_build_info.hpp"

namespace {

namespace fs = std::filesystem;
using namespace brrdf;

constexpr std::uint8_t kStateMeasured = 1, kStateReconstructed = 3;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// brrdf.v1.SessionState RUNNING / DONE (proto/brrdf/v1/session.proto).
constexpr std::int32_t kStateRunning = 2, kStateDone = 4;

/// A failure the user can act on: printed as "brrdf-campaign: <what>", exit 2.
class UsageError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

/// Non-finite numbers are null in the JSON (a PSNR of an empty selection, no reconstruction).
std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

sim::Material loadMaterialOrExplain(const std::string& nameOrPath) {
  try {
    return sim::loadMaterial(nameOrPath);  // its errors name the file, the key, or the library
  } catch (const std::exception& e) {
    throw UsageError("material '" + nameOrPath + "': " + e.what());
  }
}

sim::SimRigConfig loadRigOrExplain(const std::string& file) {
  if (file.empty()) return sim::SimRigConfig::defaults();
  try {
    return sim::loadSimRigConfig(file);
  } catch (const std::exception& e) {
    throw UsageError(std::string("simulator rig config: ") + e.what());
  }
}

/// A uniform grid through every value of a sorted list of distinct values.
WavelengthGrid gridThrough(std::vector<double> v, const std::string& what, const std::string& file) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end(), [](double a, double b) { return std::abs(a - b) < 1e-6; }), v.end());
  if (v.empty()) throw std::runtime_error(file + ": no " + what + " wavelengths");
  if (v.size() == 1) return WavelengthGrid(v[0], v[0], 1.0);
  double step = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < v.size(); ++i) step = std::min(step, v[i] - v[i - 1]);
  for (double x : v) {
    const double k = (x - v[0]) / step;
    if (std::abs(k - std::round(k)) > 1e-6)
      throw std::runtime_error(file + ": the " + what + " wavelengths do not lie on a uniform grid");
  }
  return WavelengthGrid(v.front(), v.back(), step);
}

/// One truth for a session: per file pair, the truth value of every bin, and which bins it holds.
struct TruthValues {
  std::vector<std::vector<float>> value;  // [file pair][bin]; pairs off the grid: empty
  std::vector<std::uint8_t> valid;        // [bin]
  std::vector<std::size_t> q;             // file pair → PairSet index (SIZE_MAX: off the grid)
};

/// What one truth gives: the four figures and their extent.
struct Figures {
  double restPsnrDb = kNaN, highlightPsnrDb = kNaN, deltaE00 = kNaN, relRmse = kNaN, relRmseMeasured = kNaN;
  std::size_t pairsScaled = 0, binsWithData = 0, binsScored = 0, binsAllPairs = 0;
  std::size_t highlightValues = 0, restValues = 0, measuredEntries = 0, reconstructedEntries = 0;
  double entryCoverage = kNaN;        // of the scored bins' (scaled pair, bin) entries, the share with data
  double missingTruthEnergy = kNaN;   // Σ‖truth rendering of the entries without data‖² / Σ‖truth rendering‖²
};

struct SessionScore {
  std::string label, file;
  std::uintmax_t bytes = 0;
  std::uint64_t frames = 0, steps = 0;
  double estimatedRigTimeS = kNaN, fullPlanRigTimeS = kNaN, fileRigTimeS = kNaN;
  std::size_t pairs = 0;
  Figures centre, sampled, sampledFit;
  double responseCheck = kNaN;  // median over the bright pairs of fitted / exact scale
  std::string accuracyScale;    // "none" (a calibrated table, as it stands) or "exact_response"
  std::string calibration;      // the calibration file the session used ("" when uncalibrated)
  std::vector<std::string> decisions;
};

std::string toJson(const Figures& f) {
  std::ostringstream j;
  j << "{\"rest_psnr_db\": " << jsonNumber(f.restPsnrDb) << ", \"highlight_psnr_db\": " << jsonNumber(f.highlightPsnrDb)
    << ", \"delta_e00\": " << jsonNumber(f.deltaE00) << ", \"rel_rmse\": " << jsonNumber(f.relRmse)
    << ", \"rel_rmse_measured\": " << jsonNumber(f.relRmseMeasured) << ", \"pairs_scaled\": " << f.pairsScaled
    << ", \"bins_with_data\": " << f.binsWithData << ", \"bins_scored\": " << f.binsScored
    << ", \"bins_all_pairs\": " << f.binsAllPairs << ", \"entry_coverage\": " << jsonNumber(f.entryCoverage)
    << ", \"missing_truth_energy\": " << jsonNumber(f.missingTruthEnergy)
    << ", \"highlight_values\": " << f.highlightValues << ", \"rest_values\": " << f.restValues
    << ", \"measured_entries\": " << f.measuredEntries << ", \"reconstructed_entries\": " << f.reconstructedEntries
    << "}";
  return j.str();
}

std::string toJson(const SessionScore& s) {
  std::ostringstream j;
  j << "{\"file\": " << jsonString(s.file) << ", \"bytes\": " << s.bytes << ", \"frames\": " << s.frames
    << ", \"steps\": " << s.steps << ", \"pairs\": " << s.pairs
    << ", \"accuracy_scale\": " << jsonString(s.accuracyScale) << ", \"calibration\": " << jsonString(s.calibration)
    << ", \"file_rig_time_s\": " << jsonNumber(s.fileRigTimeS)
    << ", \"file_estimated_rig_time_s\": " << jsonNumber(s.estimatedRigTimeS)
    << ", \"file_full_plan_rig_time_s\": " << jsonNumber(s.fullPlanRigTimeS)
    << ",\n   \"bin_centre_truth\": " << toJson(s.centre) << ",\n   \"sampled_truth\": " << toJson(s.sampled)
    << ",\n   \"scale_fit\": " << toJson(s.sampledFit) << ",\n   \"response_check\": " << jsonNumber(s.responseCheck)
    << ",\n   \"file_decisions\": [";
  for (std::size_t i = 0; i < s.decisions.size(); ++i) j << (i ? ", " : "") << jsonString(s.decisions[i]);
  j << "]}";
  return j.str();
}

bool hasData(const store::TableSlab& slab, std::size_t b) {
  const std::uint8_t st = slab.state[b];
  return (st == kStateMeasured || st == kStateReconstructed) && std::isfinite(slab.mean[b]);
}

/// Per file pair, s = Σ f·t / Σ t² over its measured bins (NaN: no positive fit).
std::vector<double> fittedScales(const std::vector<store::TableSlab>& slabs, const TruthValues& truth, std::size_t bins) {
  std::vector<double> scale(slabs.size(), kNaN);
  for (std::size_t p = 0; p < slabs.size(); ++p) {
    if (truth.q[p] == SIZE_MAX) continue;
    const std::vector<float>& t = truth.value[p];
    double ft = 0, tt = 0;
    for (std::size_t b = 0; b < bins; ++b) {
      if (!truth.valid[b] || slabs[p].state[b] != kStateMeasured || !std::isfinite(slabs[p].mean[b])) continue;
      ft += double{slabs[p].mean[b]} * double{t[b]};
      tt += double{t[b]} * double{t[b]};
    }
    const double s = tt > 0 ? ft / tt : kNaN;
    if (s > 0 && std::isfinite(s)) scale[p] = s;
  }
  return scale;
}

/// The figures of one session's table against one truth, the table divided per pair by `scale`
/// (NaN: the pair is left out of both renderings). See the file's head.
Figures score(const std::vector<store::TableSlab>& slabs, const TruthValues& truth, const Eigen::MatrixXd& weights,
              std::size_t bins, const std::vector<double>& scale) {
  Figures out;
  const std::size_t pairs = slabs.size();
  double sumSqRec = 0, sumTruthRec = 0, sumSqMeas = 0, sumTruthMeas = 0;
  std::vector<std::size_t> scaled;
  for (std::size_t p = 0; p < pairs; ++p) {
    if (truth.q[p] == SIZE_MAX) continue;
    const std::vector<float>& t = truth.value[p];
    const double s = scale[p];
    if (!(s > 0 && std::isfinite(s))) continue;  // no scale: left out of both renderings
    scaled.push_back(p);
    for (std::size_t b = 0; b < bins; ++b) {
      if (!truth.valid[b] || !hasData(slabs[p], b)) continue;
      const double e = double{slabs[p].mean[b]} / s - double{t[b]};
      const double tsq = double{t[b]} * double{t[b]};
      if (slabs[p].state[b] == kStateMeasured) {
        sumSqMeas += e * e;
        sumTruthMeas += tsq;
        ++out.measuredEntries;
      } else {
        sumSqRec += e * e;
        sumTruthRec += tsq;
        ++out.reconstructedEntries;
      }
    }
  }
  out.pairsScaled = scaled.size();
  if (out.reconstructedEntries > 0 && sumTruthRec > 0) out.relRmse = std::sqrt(sumSqRec / sumTruthRec);
  if (out.measuredEntries > 0 && sumTruthMeas > 0) out.relRmseMeasured = std::sqrt(sumSqMeas / sumTruthMeas);

  std::vector<float> ref, est;
  const Eigen::Matrix3d& toXyz = linearSrgbToXyzMatrix();
  const Eigen::Vector3d white = srgbWhiteXyz();
  double deltaE = 0, missingEnergy = 0, truthEnergy = 0;
  std::size_t entries = 0, entriesWithData = 0;
  for (std::size_t b = 0; b < bins && !scaled.empty(); ++b) {
    if (!truth.valid[b]) continue;
    std::size_t withData = 0;
    Eigen::Vector3d rgbT = Eigen::Vector3d::Zero(), rgbE = Eigen::Vector3d::Zero(), rgbMissing = Eigen::Vector3d::Zero();
    for (const std::size_t p : scaled) {
      const Eigen::Vector3d w = weights.row(static_cast<Eigen::Index>(truth.q[p])).transpose();
      if (!hasData(slabs[p], b)) {
        rgbMissing += double{truth.value[p][b]} * w;
        continue;
      }
      ++withData;
      rgbT += double{truth.value[p][b]} * w;
      rgbE += (double{slabs[p].mean[b]} / scale[p]) * w;
    }
    if (withData == 0) continue;
    ++out.binsWithData;
    ++out.binsScored;
    if (withData == scaled.size()) ++out.binsAllPairs;
    entries += scaled.size();
    entriesWithData += withData;
    missingEnergy += rgbMissing.squaredNorm();
    truthEnergy += (rgbT + rgbMissing).squaredNorm();
    for (int c = 0; c < 3; ++c) {
      ref.push_back(static_cast<float>(rgbT[c]));
      est.push_back(static_cast<float>(rgbE[c]));
    }
    deltaE += ciede2000(xyzToLab(toXyz * rgbT, white), xyzToLab(toXyz * rgbE, white));
  }
  if (out.binsScored > 0) {
    out.deltaE00 = deltaE / static_cast<double>(out.binsScored);
    out.entryCoverage = static_cast<double>(entriesWithData) / static_cast<double>(entries);
    out.missingTruthEnergy = truthEnergy > 0 ? missingEnergy / truthEnergy : kNaN;
    const std::vector<std::uint8_t> mask(ref.size(), 1);
    const HighlightPsnr split = psnrHighlightSplit(ref, est, mask, 0.5);
    out.restPsnrDb = split.restDb;
    out.highlightPsnrDb = split.highlightDb;
    out.highlightValues = split.highlightPixels;
    out.restValues = split.restPixels;
  }
  return out;
}

/// The truth at the centre of every bin (what `brrdfctl report` compares with).
TruthValues binCentreTruth(const sim::GroundTruth& gt, const store::SessionMetadata& m, std::size_t bins) {
  const BinnedTable table = gt.table(AngularBinning(m.tableResolution));
  TruthValues t;
  t.valid.assign(bins, 0);
  for (std::size_t p = 0; p < m.excitationNm.size(); ++p) {
    const auto q = gt.pairs().indexOf(m.excitationNm[p], m.emissionNm[p]);
    t.q.push_back(q ? *q : SIZE_MAX);
    t.value.push_back(q ? table.means(*q) : std::vector<float>{});
  }
  // GroundTruth::table fills every pair of a bin above the horizon, so pair 0 says which bins.
  for (std::size_t b = 0; b < bins; ++b) t.valid[b] = table.state(0, b) == BinState::kMeasured ? 1 : 0;
  return t;
}

/// The truth averaged over the directions the rig samples each bin with (sim::sampledTruth), in
/// the file's pair order.
TruthValues sampledTruth(const sim::GroundTruth& gt, const sim::SimRigConfig& rig, const store::SessionMetadata& m,
                         std::size_t bins) {
  const sim::SampledTruth sampled = sim::sampledTruth(gt, rig.geometry, m.anglesDeg, AngularBinning(m.tableResolution));
  TruthValues t;
  t.valid.assign(bins, 0);
  for (std::size_t b = 0; b < bins; ++b) t.valid[b] = sampled.count[b] > 0 ? 1 : 0;
  for (std::size_t p = 0; p < m.excitationNm.size(); ++p) {
    const auto q = gt.pairs().indexOf(m.excitationNm[p], m.emissionNm[p]);
    t.q.push_back(q ? *q : SIZE_MAX);
    t.value.push_back(q ? sampled.value[*q] : std::vector<float>{});
  }
  return t;
}

struct TruthCache {
  std::map<std::string, std::shared_ptr<const TruthValues>> entries;
  std::map<std::string, std::shared_ptr<const sim::GroundTruth>> groundTruths;
};

SessionScore scoreSession(const std::string& label, const fs::path& file, const sim::Material& material,
                          const sim::SimRigConfig& rig, TruthCache& cache) {
  SessionScore out;
  out.label = label;
  out.file = file.string();
  std::error_code ec;
  out.bytes = fs::file_size(file, ec);
  if (ec) throw UsageError(file.string() + ": " + ec.message());
  store::SessionReader reader = [&] {
    try {
      return store::SessionReader::open(file);
    } catch (const std::exception& e) {
      throw UsageError(file.string() + " is not a readable brrdf session file: " + e.what());
    }
  }();
  const store::SessionSummary summary = reader.summary();
  const store::SessionMetadata& m = summary.metadata;
  out.frames = summary.frameCount;
  out.steps = summary.steps.size();
  out.estimatedRigTimeS = m.estimatedRigTimeS > 0 ? m.estimatedRigTimeS : kNaN;
  out.fullPlanRigTimeS = m.fullPlanRigTimeS > 0 ? m.fullPlanRigTimeS : kNaN;
  {  // rig time from the journal: the first RUNNING to the last DONE
    double start = kNaN, end = kNaN;
    for (const store::StateRecord& st : summary.states) {
      if (st.state == kStateRunning && std::isnan(start)) start = st.rigTimeS;
      if (st.state == kStateDone) end = st.rigTimeS;
    }
    out.fileRigTimeS = end - start;
  }
  try {
    out.decisions = reader.decisions();
  } catch (const std::exception&) {
    out.decisions.clear();
  }
  out.pairs = m.excitationNm.size();
  if (out.pairs == 0 || m.emissionNm.size() != out.pairs) throw std::runtime_error(file.string() + ": no wavelength pairs");
  const int n = m.tableResolution;
  const std::size_t bins = static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  std::vector<store::TableSlab> slabs;
  for (std::size_t p = 0; p < out.pairs; ++p) {
    store::TableSlab slab = reader.tableSlab(p);
    if (slab.mean.size() != bins || slab.state.size() != bins)
      throw std::runtime_error(file.string() + ": the table slab of pair " + std::to_string(p) + " has " +
                               std::to_string(slab.mean.size()) + " bins, expected " + std::to_string(bins));
    slabs.push_back(std::move(slab));
  }

  // The ground truth of this pair grid, with the simulated rig's bands (once per campaign).
  const WavelengthGrid exGrid = gridThrough(m.excitationNm, "excitation", file.string());
  const WavelengthGrid emGrid = gridThrough(m.emissionNm, "emission", file.string());
  char gridKey[128];
  std::snprintf(gridKey, sizeof gridKey, "%g:%g:%g/%g:%g:%g", exGrid.firstNm(), exGrid.lastNm(), exGrid.stepNm(),
                emGrid.firstNm(), emGrid.lastNm(), emGrid.stepNm());
  const bool calibrated = !m.calibrationPath.empty();
  out.accuracyScale = calibrated ? "none" : "exact_response";
  out.calibration = m.calibrationPath;
  const sim::TruthCrosstalk crosstalk = calibrated ? sim::TruthCrosstalk::kCrosstalkRemoved : sim::TruthCrosstalk::kAsMeasured;
  const std::string truthKey = std::string(gridKey) + (calibrated ? "/crosstalk-removed" : "");
  auto& gtSlot = cache.groundTruths[truthKey];
  if (!gtSlot) {
    PairSet pairSet(exGrid, emGrid);
    const sim::Renderer renderer(rig, material, 1);
    gtSlot = std::make_shared<const sim::GroundTruth>(material, pairSet, renderer.bandSet(pairSet), crosstalk);
  }
  const sim::GroundTruth& gt = *gtSlot;
  const Eigen::MatrixXd weights = renderWeightsD65(gt.pairs());

  std::string pairKey = truthKey + "@" + std::to_string(n);
  for (std::size_t p = 0; p < out.pairs; ++p) pairKey += ";" + std::to_string(m.excitationNm[p]) + "," + std::to_string(m.emissionNm[p]);
  std::string anglesKey = pairKey + "|";
  for (const double a : m.anglesDeg) anglesKey += std::to_string(a) + ",";
  auto& centre = cache.entries["centre|" + pairKey];
  if (!centre) centre = std::make_shared<const TruthValues>(binCentreTruth(gt, m, bins));
  auto& sampled = cache.entries["sampled|" + anglesKey];
  if (!sampled) sampled = std::make_shared<const TruthValues>(sampledTruth(gt, rig, m, bins));
  // The simulated rig's exact response per pair: DN/s per unit f (render.cpp: electrons/s =
  // electrons_per_s_per_unit · band-integrated response; the truth is that response over the
  // pair's normalisation; DN = K · electrons).
  // A calibrated table is scored as it stands (s = 1).
  std::vector<double> exact(out.pairs, kNaN);
  for (std::size_t p = 0; p < out.pairs; ++p)
    if (sampled->q[p] != SIZE_MAX)
      exact[p] = calibrated ? 1.0
                            : rig.electronsPerSPerUnit * rig.sensor.conversionGainDnPerElectron *
                                  gt.normalisation()(static_cast<Eigen::Index>(sampled->q[p]));
  const std::vector<double> fitted = fittedScales(slabs, *sampled, bins);
  out.centre = score(slabs, *centre, weights, bins, exact);
  out.sampled = score(slabs, *sampled, weights, bins, exact);
  out.sampledFit = score(slabs, *sampled, weights, bins, fitted);
  {  // the check that the exact response is the table's: fitted / exact over the bright pairs
    std::vector<std::pair<double, double>> energyRatio;  // (truth energy, ratio)
    for (std::size_t p = 0; p < out.pairs; ++p) {
      if (!(fitted[p] > 0) || !(exact[p] > 0)) continue;
      double e = 0;
      for (std::size_t b = 0; b < bins; ++b)
        if (sampled->valid[b] && slabs[p].state[b] == kStateMeasured) e += double{sampled->value[p][b]} * sampled->value[p][b];
      energyRatio.emplace_back(e, fitted[p] / exact[p]);
    }
    std::sort(energyRatio.begin(), energyRatio.end(), std::greater<>());
    energyRatio.resize(std::min<std::size_t>(energyRatio.size(), 10));  // the ten brightest pairs
    std::vector<double> ratios;
    for (const auto& er : energyRatio) ratios.push_back(er.second);
    if (!ratios.empty()) {
      std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2), ratios.end());
      out.responseCheck = ratios[ratios.size() / 2];
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) try {
  CLI::App app{"brrdf-campaign — checks a campaign's inputs and scores its sessions against the "
               "simulator's ground truth (deploy/run-campaign.sh, docs/campaign.md)"};
  app.set_version_flag("--version", "brrdf-campaign " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  app.require_subcommand(1);
  std::string material, simRig;
  CLI::App* check = app.add_subcommand("check", "load the material and the simulator rig config as brrdf-sim "
                                                "would; print the material's name");
  check->add_option("--material", material, "library name or .toml file")->required();
  check->add_option("--sim-rig", simRig, "brrdf-sim rig config (TOML)");
  CLI::App* score = app.add_subcommand("score", "score session files against the ground truth; JSON on stdout");
  score->add_option("--material", material, "library name or .toml file")->required();
  score->add_option("--sim-rig", simRig, "the brrdf-sim rig config the sessions were measured on")->required();
  std::vector<std::string> sessions;
  score->add_option("sessions", sessions, "LABEL=SESSION.h5 …")->required();
  CLI11_PARSE(app, argc, argv);

  const sim::Material mat = loadMaterialOrExplain(material);
  const sim::SimRigConfig rig = loadRigOrExplain(simRig);
  if (check->parsed()) {
    std::cout << mat.name() << "\n";
    return 0;
  }
  TruthCache truthCache;
  std::ostringstream j;
  j << "{\"material\": " << jsonString(mat.name()) << ", \"truth_bands\": \"the simulated rig's (Renderer::bandSet)\","
    << " \"sessions\": {";
  bool first = true;
  for (const std::string& arg : sessions) {
    const auto eq = arg.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == arg.size())
      throw UsageError("expected LABEL=SESSION.h5, got '" + arg + "'");
    const SessionScore s = scoreSession(arg.substr(0, eq), arg.substr(eq + 1), mat, rig, truthCache);
    j << (first ? "\n  " : ",\n  ") << jsonString(s.label) << ": " << toJson(s);
    first = false;
  }
  j << "\n}}\n";
  std::cout << j.str();
  return 0;
} catch (const UsageError& e) {
  std::cerr << "brrdf-campaign: " << e.what() << "\n";
  return 2;
} catch (const std::exception& e) {
  std::cerr << "brrdf-campaign: " << e.what() << "\n";
  return 1;
}
