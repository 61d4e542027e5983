// main.cpp — brrdf-study: the PCA study's experiments, written as CSV (and PNG charts through
// plot_study.py) into a report folder. docs/study.md explains the experiments and the figures.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <regex>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "brrdf/sim/material_file.hpp"
#include "brrdf_build_info.hpp"
#include "angle_check.hpp"
#include "calibration_check.hpp"
#include "csv.hpp"
#include "evaluation.hpp"
#include "study.hpp"

namespace fs = std::filesystem;
using namespace brrdf;
using namespace brrdf::study;

namespace {

struct Settings {
  fs::path out = "out/study";
  bool full = false;
  std::vector<std::string> materials;
  std::string sweepMaterial;
  int widthPx = 0, heightPx = 0;
  bool sweeps = true;
  bool plots = true;
  bool calibrationSweep = false;
  int calibrationSweepSeeds = 1;
  bool angleCheck = false;
  int angleCheckSeeds = 20;
  int angleCheckFirstSeed = 1;
  std::string angleCheckMaterial = "fluorescent-orange";
  std::vector<double> angleCheckAngles;
  OursOptions ours;
  bool evaluate = false;
  EvaluationSettings evaluation;
};

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom (1…30; the normal's beyond).
double studentT95(int dof) {
  static constexpr double table[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                     2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                     2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  return dof < 1 ? std::numeric_limits<double>::quiet_NaN() : dof <= 30 ? table[dof - 1] : 1.960;
}

/// "mean ± half-width of the 95 % t-interval" of `values` ("mean" alone for one value).
std::string meanInterval(const std::vector<double>& values, double scale, int decimals) {
  double mean = 0.0;
  for (double v : values) mean += v;
  mean /= static_cast<double>(values.size());
  char text[64];
  if (values.size() < 2) {
    std::snprintf(text, sizeof text, "%.*f", decimals, mean * scale);
    return text;
  }
  double ss = 0.0;
  for (double v : values) ss += (v - mean) * (v - mean);
  const double sd = std::sqrt(ss / static_cast<double>(values.size() - 1));
  const double half = studentT95(static_cast<int>(values.size()) - 1) * sd / std::sqrt(static_cast<double>(values.size()));
  std::snprintf(text, sizeof text, "%.*f ± %.*f", decimals, mean * scale, decimals, half * scale);
  return text;
}

/// Calibrate → capture → compare at each filter leakage (docs/calibration.md): the rig config
/// states 1e-4 throughout; the simulated filters leak 0 … 5 %. Per leakage and seed set k (the
/// calibration on seed 1 + 3k, the checks on 2 + 3k and 3 + 3k): the calibration's fitted
/// leakage; the Spectralon after its own calibration; fluorescent-orange corrected for
/// crosstalk, and with the scale only (crosstalk not removed), both against the truth with the
/// leaked reflection removed. With several seed sets, each leakage's mean ± 95 % t-interval.
int runCalibrationSweep(const fs::path& out, int seedSets) {
  namespace acq = brrdf::acquisition;
  fs::create_directories(out);
  Csv csv(out / "calibration_sweep.csv",
          "leakage,seed_set,fitted_leakage,spectralon_worst_diagonal,spectralon_offdiag_z_rms,orange_rel_rmse,orange_offdiag_rel,"
          "orange_rel_rmse_scale_only,orange_offdiag_rel_scale_only");
  const sim::Material spectralon = sim::loadMaterial("spectralon"), orange = sim::loadMaterial("fluorescent-orange");
  std::printf("%-9s %-4s %-10s %-12s %-10s %-12s %-12s %-14s %-14s\n", "leakage", "set", "fitted", "spec diag", "spec z", "orange rmse",
              "orange off", "scale-only rmse", "scale-only off");
  struct Figures {
    std::vector<double> spectralonWorst, spectralonZ, orangeRmse, scaleOnlyRmse;
  };
  std::vector<std::pair<double, Figures>> summary;
  for (const double leakage : {0.0, 1e-4, 1e-3, 1e-2, 5e-2}) {
    const sim::SimRigConfig rig = calibrationCheckRig(leakage);
    Figures figures;
    for (int k = 0; k < seedSets; ++k) {
      const std::uint64_t base = 3 * static_cast<std::uint64_t>(k);
      const EveryPairCapture cal = captureEveryPair(acq::Strategy::kCalibration, spectralon, rig, base + 1, nullptr, 1e-4);
      const TableError s =
          tableError(captureEveryPair(acq::Strategy::kFull, spectralon, rig, base + 2, cal.calibration, 1e-4), spectralon, rig);
      const TableError o = tableError(captureEveryPair(acq::Strategy::kFull, orange, rig, base + 3, cal.calibration, 1e-4), orange, rig);
      auto scaleOnly = std::make_shared<RadiometricCalibration>(*cal.calibration);
      scaleOnly->crosstalk.setZero();
      const TableError u = tableError(captureEveryPair(acq::Strategy::kFull, orange, rig, base + 3, scaleOnly, 1e-4), orange, rig);
      csv.row(leakage, k, cal.calibration->leakage, s.worstDiagonal, s.offDiagonalZ, o.relRmse, o.offDiagonalRmsRel, u.relRmse,
              u.offDiagonalRmsRel);
      std::printf("%-9.4g %-4d %-10.4g %-12.5f %-10.3f %-12.5f %-12.5f %-14.5f %-14.5f\n", leakage, k, cal.calibration->leakage,
                  s.worstDiagonal, s.offDiagonalZ, o.relRmse, o.offDiagonalRmsRel, u.relRmse, u.offDiagonalRmsRel);
      std::fflush(stdout);
      figures.spectralonWorst.push_back(s.worstDiagonal), figures.spectralonZ.push_back(s.offDiagonalZ);
      figures.orangeRmse.push_back(o.relRmse), figures.scaleOnlyRmse.push_back(u.relRmse);
    }
    summary.emplace_back(leakage, std::move(figures));
  }
  std::printf("\nover %d seed set(s), mean ± 95 %% t-interval (percent; z dimensionless):\n", seedSets);
  std::printf("%-9s %-18s %-14s %-18s %-18s\n", "leakage", "spec worst diag %", "spec z", "orange rmse %", "scale-only rmse %");
  for (const auto& [leakage, f] : summary)
    std::printf("%-9.4g %-18s %-14s %-18s %-18s\n", leakage, meanInterval(f.spectralonWorst, 100.0, 3).c_str(),
                meanInterval(f.spectralonZ, 1.0, 2).c_str(), meanInterval(f.orangeRmse, 100.0, 3).c_str(),
                meanInterval(f.scaleOnlyRmse, 100.0, 1).c_str());
  // The slope of the corrected error in leakage between 1 % and 5 %, per seed set: points per 1 %.
  std::vector<double> slopes;
  for (int k = 0; k < seedSets; ++k)
    slopes.push_back((summary[4].second.orangeRmse[static_cast<std::size_t>(k)] - summary[3].second.orangeRmse[static_cast<std::size_t>(k)]) *
                     100.0 / 4.0);
  std::printf("orange corrected rel. RMSE slope 1 → 5 %% leakage: %s percentage points per 1 %% of leakage\n",
              meanInterval(slopes, 1.0, 4).c_str());
  return 0;
}

/// The run engine's turntable-angle check over `seeds` seeds: clean runs (false alarms), runs
/// whose move to 50° slips by 0.3° (found? measured to within 0.05°? re-homed and DONE?), one run
/// with the offset persistent (paused naming the turntable) and one with backlash on a
/// descending plan. angle_check.csv holds every measurement.
int runAngleCheckStudy(const fs::path& out, int seeds, int firstSeed, const std::string& materialName, const std::vector<double>& angles) {
  namespace acq = brrdf::acquisition;
  fs::create_directories(out);
  Csv csv(out / "angle_check.csv", "case,seed,commanded_deg,measured_deg,sigma_deg,pixels,reduced_chi2,at_bound,outcome");
  const sim::Material orange = sim::loadMaterial(materialName);
  const sim::SimRigConfig rig = angleCheckRig();
  const auto record = [&](const std::string& kind, int seed, const AngleCheckRun& r) {
    for (const auto& [deg, e] : r.measurements)
      csv.row(kind, seed, deg, e.betaDeg, e.sigmaDeg, e.pixels, e.reducedChi2, e.atSearchBound ? 1 : 0,
              r.outcome == acq::RunOutcome::kDone ? "done" : "paused");
  };
  const double slipDeg = 0.3, slipAtDeg = 50.0;
  int falseAlarms = 0, cleanDone = 0, detected = 0, slipDone = 0;
  std::vector<double> cleanErrors, slipErrors;
  for (int seed = firstSeed; seed < firstSeed + seeds; ++seed) {
    AngleCheckPlan plan;
    if (!angles.empty()) plan.anglesDeg = angles;
    const AngleCheckRun clean = runAngleCheck(orange, rig, static_cast<std::uint64_t>(seed), {}, plan);
    record("clean", seed, clean);
    falseAlarms += clean.turntableWarnings.empty() ? 0 : 1;
    cleanDone += clean.outcome == acq::RunOutcome::kDone ? 1 : 0;
    for (const auto& [deg, e] : clean.measurements) cleanErrors.push_back(e.betaDeg - deg);
    const AngleCheckRun slip = runAngleCheck(orange, rig, static_cast<std::uint64_t>(1000 + seed),
                                             {.slipDeg = slipDeg, .slipAtDeg = slipAtDeg}, plan);
    record("slip", seed, slip);
    detected += slip.turntableWarnings.empty() ? 0 : 1;
    slipDone += slip.outcome == acq::RunOutcome::kDone ? 1 : 0;
    for (const auto& [deg, e] : slip.measurements)
      if (deg == slipAtDeg) {  // the first measurement at the slipped angle, before re-homing
        slipErrors.push_back(e.betaDeg - deg);
        break;
      }
    std::printf("seed %2d: clean %s, %zu warnings | slip %s, %zu warnings, measured %+.4f°\n", seed,
                acq::toString(clean.outcome == acq::RunOutcome::kDone ? acq::SessionState::kDone : acq::SessionState::kPaused),
                clean.turntableWarnings.size(),
                acq::toString(slip.outcome == acq::RunOutcome::kDone ? acq::SessionState::kDone : acq::SessionState::kPaused),
                slip.turntableWarnings.size(), slipErrors.empty() ? NAN : slipErrors.back());
    std::fflush(stdout);
  }
  const auto stats = [](const std::vector<double>& v, double truth) {
    double sum = 0, sq = 0, worst = 0;
    for (double x : v) sum += x, sq += (x - truth) * (x - truth), worst = std::max(worst, std::abs(x - truth));
    const double n = static_cast<double>(v.size());
    return std::tuple{sum / n, std::sqrt(sq / n), worst};
  };
  const auto [cleanMean, cleanRms, cleanWorst] = stats(cleanErrors, 0.0);
  const auto [slipMean, slipRms, slipWorst] = stats(slipErrors, slipDeg);
  const AngleCheckRun offset = runAngleCheck(orange, rig, 7, {.offsetDeg = slipDeg});
  record("offset", 7, offset);
  AngleCheckPlan descending;
  descending.anglesDeg = {120, 80, 50, 20};
  const AngleCheckRun backlash = runAngleCheck(orange, rig, 8, {.backlashDeg = slipDeg}, descending);
  record("backlash", 8, backlash);
  std::printf("clean: %d of %d runs DONE, %d with a false alarm; %zu measurements, error mean %+.4f°, RMS %.4f°, worst %.4f°\n",
              cleanDone, seeds, falseAlarms, cleanErrors.size(), cleanMean, cleanRms, cleanWorst);
  std::printf("slip %.2f° at %.0f°: detected in %d of %d runs, %d DONE after re-homing; measured %+.4f° mean, "
              "RMS about the injected %.4f°, worst %.4f°\n",
              slipDeg, slipAtDeg, detected, seeds, slipDone, slipMean, slipRms, slipWorst);
  std::printf("offset %.2f° (persistent): %s — %s\n", slipDeg, offset.outcome == acq::RunOutcome::kDone ? "DONE" : "paused",
              offset.reason.c_str());
  std::printf("backlash %.2f° on a descending plan: %s, %zu warnings — %s\n", slipDeg,
              backlash.outcome == acq::RunOutcome::kDone ? "DONE" : "paused", backlash.turntableWarnings.size(),
              backlash.reason.c_str());
  return 0;
}

double hours(const sim::RigTimeBreakdown& b) { return b.totalS() / 3600.0; }
double exposureHours(const sim::RigTimeBreakdown& b) { return b.exposureS / 3600.0; }

StudyPlan defaultPlan(bool full) {
  return paperPlan(full ? std::vector<double>{15, 35, 55, 95, 115, 135} : std::vector<double>{35, 110});
}

std::string fmtAngles(const std::vector<double>& a) {
  std::ostringstream s;
  for (std::size_t i = 0; i < a.size(); ++i) s << (i ? "/" : "") << a[i];
  return s.str();
}

// Same-angle residual energy after projection on n components, in the data domain (the
// saturated PCA is projected in its own domain and mapped back), for n = 0 … maxN, relative to
// the data's variance about its mean (PcaModel::residualEnergy's definition, so n = 0 gives 1
// for the standard PCA).
std::vector<double> projectedResidual(const PcaModel& model, const Saturation& sat,
                                      const std::vector<const AngleSamples*>& angles, std::size_t maxN) {
  std::vector<double> err(maxN + 1, 0.0);
  double total = 0;
  const Eigen::MatrixXd b = model.basis(maxN);
  Eigen::VectorXd dataMean = Eigen::VectorXd::Zero(model.mean.size());
  double count = 0;
  for (const AngleSamples* a : angles)
    for (Eigen::Index i = 0; i < a->f.rows(); ++i)
      if (a->variance.row(i).allFinite()) {
        dataMean += a->f.row(i).transpose().cast<double>();
        ++count;
      }
  dataMean /= count;
  for (const AngleSamples* a : angles)
    for (Eigen::Index i = 0; i < a->f.rows(); ++i) {
      if (!a->variance.row(i).allFinite()) continue;
      const Eigen::VectorXd x = a->f.row(i).transpose().cast<double>();
      const Eigen::VectorXd c = b.transpose() * (sat.forward(x) - model.mean);
      Eigen::VectorXd proj = model.mean;
      total += (x - dataMean).squaredNorm();
      for (std::size_t n = 0; n <= maxN; ++n) {
        if (n > 0) proj += b.col(static_cast<Eigen::Index>(n - 1)) * c[static_cast<Eigen::Index>(n - 1)];
        err[n] += (x - sat.inverse(proj)).squaredNorm();
      }
    }
  for (double& e : err) e /= total;
  return err;
}

struct MaterialSummary {
  std::string material;
  double fullH, paperH, oursH, oracleH;
  Score full, paper, ours;
  std::string oursLabel, oursStatus;
  bool oursMeetsPaper;
};

MaterialSummary studyMaterial(const Settings& settings, const std::string& name, const StudyConditions& conditions,
                              const StudyPlan& plan, Csv& residualCsv, Csv& componentsCsv, Csv& fig10Csv,
                              Csv& speedCsv, std::ofstream& decisions) {
  const auto started = std::chrono::steady_clock::now();
  const sim::Material material = sim::loadMaterial(name);
  StudyRig rig(material, conditions);
  FixedBracketData data(rig);
  decisions << "== " << name << " (" << conditions.widthPx << "×" << conditions.heightPx << " px)\n";

  // --- Fig. 6: residual energy vs basis vectors, standard and saturated -----------------------
  std::vector<const AngleSamples*> basis;
  for (double b : plan.basisAnglesDeg) basis.push_back(&data.full(b));
  const Saturation sat(diffuseLevel(basis, rig.pairs()));
  for (const bool saturated : {false, true}) {
    const Saturation s = saturated ? sat : Saturation::identity();
    const PcaModel model = computePca(accumulateSamples(basis, s));
    const std::vector<double> r = projectedResidual(model, s, basis, 40);
    const char* domain = saturated ? "saturated" : "standard";
    std::size_t n1 = r.size(), n01 = r.size();
    for (std::size_t n = 0; n < r.size(); ++n) {
      residualCsv.row(name, domain, n, r[n]);
      if (r[n] <= 0.01 && n1 == r.size()) n1 = n;
      if (r[n] <= 0.001 && n01 == r.size()) n01 = n;
    }
    componentsCsv.row(name, domain, n1, n01);
  }

  // --- Fig. 10: 35° from a basis at 5° and 70°, 5 pairs ---------------------------------------
  {
    StudyPlan p10;
    p10.anglesDeg = plan.anglesDeg;
    p10.basisAnglesDeg = {5, 70};
    p10.evalAnglesDeg = {35};
    const Eigen::MatrixXd w = renderWeightsD65(rig.pairs());
    const Eigen::MatrixXf& truth = rig.truth(35);
    for (const bool saturated : {false, true}) {
      PaperOptions po;
      po.k = 5;
      po.saturated = saturated;
      const PlanResult r = runPaper(rig, data, p10, po);
      const Score s = scoreAngle(rig.view(35), truth, r.estimates.at(35), w);
      fig10Csv.row(name, saturated ? "saturated-pca" : "standard-pca", 5, 5, s.psnrHighlightDb, s.psnrRestDb, s.deltaE,
                   s.residual);
    }
    // Ours' reconstruction (QR pairs, weighted MAP) in the saturated domain on the same data.
    const PlanResult ours = runOursModelFixedBracket(rig, data, p10, {.n = 5, .k = 5, .saturated = true});
    const Score s = scoreAngle(rig.view(35), truth, ours.estimates.at(35), w);
    fig10Csv.row(name, "ours", 5, 5, s.psnrHighlightDb, s.psnrRestDb, s.deltaE, s.residual);
    decisions << "fig10 ours: cond " << std::to_string(ours.conditionNumber) << ", " << ours.status << "\n";
  }

  // --- speed against accuracy -----------------------------------------------------------------
  auto emit = [&](const PlanResult& r, const Score& s) {
    speedCsv.row(name, r.strategy, r.label, hours(r.rigTime), exposureHours(r.rigTime), s.psnrHighlightDb, s.psnrRestDb,
                 s.deltaE, s.residual, r.status);
  };
  const PlanResult full = runFull(rig, data, plan);
  const Score fullScore = scorePlan(rig, full);
  emit(full, fullScore);
  PlanResult paper5;
  Score paper5Score;
  for (std::size_t k = 3; k <= 15; k += (k < 8 ? 1 : 2)) {
    PaperOptions po;
    po.k = k;
    const PlanResult r = runPaper(rig, data, plan, po);
    const Score s = scorePlan(rig, r);
    emit(r, s);
    if (k == 5) {
      paper5 = r;
      paper5Score = s;
      for (const std::string& d : r.decisions) decisions << "paper k=5: " << d << "\n";
    }
  }
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    PaperOptions po;
    po.k = 5;
    po.selection = SelectionMethod::kRandom;
    po.randomSeed = seed;
    PlanResult r = runPaper(rig, data, plan, po);
    r.label = "paper k=5 seed " + std::to_string(seed);
    emit(r, scorePlan(rig, r));
  }
  // Ours is the acquisition engine's OURS, the code brrdfd runs (docs/acquisition.md): the model
  // order it chose and its held-out evidence are in its decisions.
  const PlanResult ours = runOurs(rig, plan, settings.ours);
  const Score oursScore = scorePlan(rig, ours);
  emit(ours, oursScore);
  for (const std::string& d : ours.decisions) decisions << "ours: " << d << "\n";
  // The paper's plan as brrdfd runs it (the engine's PCA_STEERED, and PCA_STEERED_METERED: the
  // same model with ours' metering), beside the paper's estimator on the shared fixed-bracket
  // data above — so the report can tell how much of ours' saving is metering.
  for (const auto& [strategy, k] : std::vector<std::pair<int, std::size_t>>{{2, 5}, {5, 5}}) {
    const auto engineStarted = std::chrono::steady_clock::now();
    const PlanResult r = runOnEngine(rig, plan, strategy, k);
    const Score s = scorePlan(rig, r);
    emit(r, s);
    for (const std::string& d : r.decisions) decisions << r.strategy << ": " << d << "\n";
    std::printf("%-20s %-22s %-14s %6.2f h  rest %.1f dB  highlight %.1f dB  ΔE %.3f  [%.0f s wall]\n", name.c_str(),
                r.strategy.c_str(), r.label.c_str(), hours(r.rigTime), s.psnrRestDb, s.psnrHighlightDb, s.deltaE,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - engineStarted).count());
    std::fflush(stdout);
  }
  const double nan = std::nan("");
  const double oracleH = nan;  // the oracle bracket needs the truth's rates, which the engine never sees
  speedCsv.row(name, "paper-published", "45 h", 45.0, 45.0, fullScore.psnrHighlightDb, fullScore.psnrRestDb,
               fullScore.deltaE, fullScore.residual, "-");
  speedCsv.row(name, "paper-published", "5.5 h", 5.5, 5.5, paper5Score.psnrHighlightDb, paper5Score.psnrRestDb,
               paper5Score.deltaE, paper5Score.residual, "-");

  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  decisions << "frames rendered " << rig.framesRendered() << ", " << seconds << " s\n\n";
  decisions.flush();
  std::printf("%-20s full %6.1f h  paper(k=5) %5.2f h  ours %5.2f h (%s, oracle %5.2f h)  rest PSNR full %.1f paper %.1f ours %.1f dB  [%.0f s]\n",
              name.c_str(), hours(full.rigTime), hours(paper5.rigTime), hours(ours.rigTime), ours.label.c_str(), oracleH,
              fullScore.psnrRestDb, paper5Score.psnrRestDb, oursScore.psnrRestDb, seconds);
  std::fflush(stdout);
  MaterialSummary m{name, hours(full.rigTime), hours(paper5.rigTime), hours(ours.rigTime), oracleH,
                    fullScore, paper5Score, oursScore, ours.label, ours.status,
                    oursScore.psnrRestDb >= paper5Score.psnrRestDb && oursScore.psnrHighlightDb >= paper5Score.psnrHighlightDb};
  return m;
}

// A material with its coat's roughness replaced (the roughness sweep).
sim::Material withRoughness(const std::string& name, double roughness) {
  const fs::path file = sim::defaultMaterialsDir() / (name + ".toml");
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  const std::string edited = std::regex_replace(text.str(), std::regex(R"(roughness\s*=\s*[0-9.eE+-]+)"),
                                                "roughness = " + std::to_string(roughness));
  return sim::parseMaterial(edited, file.string() + " (roughness " + std::to_string(roughness) + ")");
}

void sweep(const Settings& settings, const std::string& sweepName, const std::string& value, const sim::Material& material,
           const StudyConditions& conditions, const StudyPlan& plan, Csv& csv, std::ofstream& decisions) {
  StudyRig rig(material, conditions);
  FixedBracketData data(rig);
  for (const bool saturated : {false, true}) {
    PaperOptions po;
    po.k = 5;
    po.saturated = saturated;
    const PlanResult r = runPaper(rig, data, plan, po);
    const Score s = scorePlan(rig, r);
    csv.row(sweepName, value, saturated ? "saturated-pca" : "standard-pca", s.psnrHighlightDb, s.psnrRestDb, s.deltaE,
            r.conditionNumber, 0, 0, hours(r.rigTime));
  }
  const PlanResult ours = runOurs(rig, plan, settings.ours);
  const Score s = scorePlan(rig, ours);
  csv.row(sweepName, value, "ours", s.psnrHighlightDb, s.psnrRestDb, s.deltaE, ours.conditionNumber, ours.flagged ? 1 : 0,
          ours.recovered ? 1 : 0, hours(ours.rigTime));
  decisions << "== sweep " << sweepName << " = " << value << " (" << material.name() << ")\n";
  for (const std::string& d : ours.decisions) decisions << "ours: " << d << "\n";
  decisions.flush();
  std::printf("sweep %-16s %-10s ours %s %5.2f h rest %.1f dB hl %.1f dB%s%s\n", sweepName.c_str(), value.c_str(),
              ours.label.c_str(), hours(ours.rigTime), s.psnrRestDb, s.psnrHighlightDb, ours.flagged ? " flagged" : "",
              ours.recovered ? " recovered" : "");
  std::fflush(stdout);
}

void runSweeps(const Settings& settings, const StudyConditions& base, const StudyPlan& plan, Csv& csv,
               std::ofstream& decisions) {
  const std::string name = settings.sweepMaterial;
  const sim::Material material = sim::loadMaterial(name);
  auto point = [&](const std::string& sweepName, const std::string& value, const std::function<void(StudyConditions&)>& edit) {
    StudyConditions c = base;
    edit(c);
    sweep(settings, sweepName, value, material, c, plan, csv, decisions);
  };
  const std::vector<double> photon = settings.full ? std::vector<double>{0.003, 0.03, 0.3, 1, 3} : std::vector<double>{0.01, 1};
  for (double v : photon) point("photon-budget", std::to_string(v), [v](StudyConditions& c) { c.photonScale = v; });
  const std::vector<double> read = settings.full ? std::vector<double>{2.4, 10, 40, 160} : std::vector<double>{40};
  for (double v : read) point("read-noise", std::to_string(v), [v](StudyConditions& c) { c.readNoiseDn = v; });
  const std::vector<double> angle = settings.full ? std::vector<double>{0.25, 1, 2, 5} : std::vector<double>{2};
  for (double v : angle) point("angle-error-deg", std::to_string(v), [v](StudyConditions& c) { c.angleErrorDeg = v; });
  const std::vector<double> leak = settings.full ? std::vector<double>{1e-4, 1e-3, 1e-2, 5e-2} : std::vector<double>{1e-2};
  for (double v : leak) point("crosstalk", std::to_string(v), [v](StudyConditions& c) { c.filterLeakage = v; });
  std::vector<std::vector<double>> placements = {{5, 150}, {5, 10, 15}};
  if (settings.full) placements = {{5, 150}, {5, 70, 150}, {5, 40, 80, 120, 150}, {5, 10, 15}, {70}};
  for (const auto& basis : placements) {
    StudyPlan p = plan;
    p.basisAnglesDeg = basis;
    p.evalAnglesDeg.clear();
    for (double b : plan.evalAnglesDeg)
      if (std::find(basis.begin(), basis.end(), b) == basis.end()) p.evalAnglesDeg.push_back(b);
    sweep(settings, "basis-angles", fmtAngles(basis), material, base, p, csv, decisions);
  }
  const std::vector<double> rough = settings.full ? std::vector<double>{0.01, 0.02, 0.05, 0.1, 0.2} : std::vector<double>{0.02};
  for (double v : rough)
    sweep(settings, "roughness", std::to_string(v), withRoughness(name, v), base, plan, csv, decisions);
  sweep(settings, "material", "speckled", sim::loadMaterial("speckled"), base, plan, csv, decisions);
}

}  // namespace

int main(int argc, char** argv) try {
  Settings settings;
  CLI::App app{"brrdf-study: the PCA-steered acquisition study on the simulator (docs/study.md)"};
  app.set_version_flag("--version", "brrdf-study " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  app.add_option("--out", settings.out, "report folder")->capture_default_str();
  app.add_flag("--full", settings.full, "the published run: 256×192 px, every fluorescent material, "
                                        "6 evaluation angles, full sweeps");
  app.add_option("--materials", settings.materials, "materials to study (default: CI set, or all with --full)")
      ->delimiter(',');
  app.add_option("--width", settings.widthPx, "camera width in px (default 170, --full 256)");
  app.add_option("--height", settings.heightPx, "camera height in px (default 128, --full 192)");
  app.add_option("--sweep-material", settings.sweepMaterial, "material of the stability sweeps");
  app.add_flag("!--no-sweeps", settings.sweeps, "skip the stability sweeps");
  app.add_flag("!--no-plots", settings.plots, "skip the PNG charts");
  app.add_option("--target-rest-db", settings.ours.targetRestDb, "ours: held-out PSNR target, rest of sphere")
      ->capture_default_str();
  app.add_option("--target-highlight-db", settings.ours.targetHighlightDb, "ours: held-out PSNR target, highlight")
      ->capture_default_str();
  app.add_option("--snr", settings.ours.metering.snr, "ours: metering SNR at the basis angles")->capture_default_str();
  app.add_option("--floor", settings.ours.metering.floorFraction,
                 "ours: noise floor as a fraction of the diffuse level")->capture_default_str();
  app.add_flag("--calibration-sweep", settings.calibrationSweep,
               "only the calibration check: calibrate on the Spectralon and capture fluorescent-orange at filter leakage "
               "0 … 5 % (calibration_sweep.csv)");
  app.add_option("--calibration-sweep-seeds", settings.calibrationSweepSeeds,
                 "seed sets of --calibration-sweep (set k: calibration seed 1 + 3k, checks 2 + 3k and 3 + 3k)")
      ->check(CLI::Range(1, 30))
      ->capture_default_str();
  app.add_flag("--angle-check", settings.angleCheck,
               "only the turntable-angle check: clean runs and runs with a 0.3° slip at 50° over --angle-check-seeds "
               "seeds, a persistent offset and backlash (angle_check.csv)");
  app.add_option("--angle-check-seeds", settings.angleCheckSeeds, "seeds of --angle-check")->capture_default_str();
  app.add_option("--angle-check-first-seed", settings.angleCheckFirstSeed,
                 "the first seed of --angle-check (1–20 tuned the model floor; 101–120 evaluate it)")->capture_default_str();
  app.add_option("--angle-check-material", settings.angleCheckMaterial, "material of --angle-check")->capture_default_str();
  app.add_option("--angle-check-angles", settings.angleCheckAngles,
                 "the plan's angles of --angle-check (default 20,50,80,120; the slip is injected at 50°)")->delimiter(',');
  EvaluationSettings& ev = settings.evaluation;
  app.add_flag("--evaluate", settings.evaluate,
               "only the evaluation: every strategy on the tuning set and the evaluation set (library + generated "
               "materials) over several noise seeds, against the truth and the full plan's measurement (evaluation.csv, "
               "evaluation.md)");
  app.add_option("--tuning-materials", ev.tuningMaterials, "--evaluate: the tuning set (reported apart; none: empty)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--evaluation-materials", ev.evaluationMaterials, "--evaluate: library materials of the evaluation set (none: only generated ones)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--generated", ev.generated, "--evaluate: generated materials added to the evaluation set")
      ->capture_default_str();
  app.add_option("--generated-seed", ev.generatedSeed, "--evaluate: the generator's first seed")->capture_default_str();
  app.add_option("--seeds", ev.seeds, "--evaluate: noise seeds per material")->check(CLI::Range(1, 100))->capture_default_str();
  app.add_option("--first-seed", ev.firstSeed, "--evaluate: the first noise seed")->capture_default_str();
  app.add_option("--jobs", ev.jobs, "--evaluate: worker processes")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--eval-angles", ev.evalAnglesDeg, "--evaluate: the scored (non-basis) angles")->delimiter(',')
      ->capture_default_str();
  app.add_flag("--check", ev.check, "--evaluate: assert the run's structural claims (exit 3 if one fails)");
  CLI11_PARSE(app, argc, argv);
  if (settings.evaluate) {
    ev.out = settings.out;
    if (settings.widthPx > 0) ev.widthPx = settings.widthPx;
    if (settings.heightPx > 0) ev.heightPx = settings.heightPx;
    ev.plots = settings.plots;
    // brrdfd's policy unless one is given here.
    if (app.count("--snr")) ev.ours.metering.snr = settings.ours.metering.snr;
    if (app.count("--floor")) ev.ours.metering.floorFraction = settings.ours.metering.floorFraction;
    if (app.count("--target-rest-db")) ev.ours.targetRestDb = settings.ours.targetRestDb;
    if (app.count("--target-highlight-db")) ev.ours.targetHighlightDb = settings.ours.targetHighlightDb;
    return runEvaluation(ev);
  }
  if (settings.calibrationSweep) return runCalibrationSweep(settings.out, settings.calibrationSweepSeeds);
  if (settings.angleCheck) return runAngleCheckStudy(settings.out, settings.angleCheckSeeds, settings.angleCheckFirstSeed, settings.angleCheckMaterial,
                                                        settings.angleCheckAngles);

  if (settings.materials.empty())
    settings.materials = settings.full ? std::vector<std::string>{"fluorescent-yellow", "fluorescent-orange",
                                                                  "fluorescent-red", "dayglo-red", "green", "pink",
                                                                  "white-paper", "white-cloth", "speckled"}
                                       : std::vector<std::string>{"fluorescent-yellow"};
  if (settings.sweepMaterial.empty()) settings.sweepMaterial = "fluorescent-yellow";
  StudyConditions conditions;
  conditions.widthPx = settings.widthPx > 0 ? settings.widthPx : (settings.full ? 256 : 170);
  conditions.heightPx = settings.heightPx > 0 ? settings.heightPx : (settings.full ? 192 : 128);
  const StudyPlan plan = defaultPlan(settings.full);

  fs::create_directories(settings.out);
  Csv residualCsv(settings.out / "residual_energy.csv", "material,domain,n,residual");
  Csv componentsCsv(settings.out / "components_needed.csv", "material,domain,n_for_1pct,n_for_0.1pct");
  Csv fig10Csv(settings.out / "fig10.csv", "material,method,k,n,psnr_highlight_db,psnr_rest_db,delta_e,residual");
  Csv speedCsv(settings.out / "speed_accuracy.csv",
               "material,strategy,label,rig_hours,exposure_hours,psnr_highlight_db,psnr_rest_db,delta_e,residual,status");
  Csv summaryCsv(settings.out / "summary.csv",
                 "material,full_hours,paper_hours,ours_hours,oracle_hours,full_over_ours,paper_over_ours,ours_over_oracle,"
                 "full_rest_db,full_highlight_db,paper_rest_db,paper_highlight_db,ours_rest_db,ours_highlight_db,"
                 "paper_delta_e,ours_delta_e,ours_model,ours_status,ours_at_least_paper");
  std::ofstream decisions(settings.out / "decisions.txt");
  std::printf("brrdf-study: %zu material(s), %d×%d px, plan %zu angles (basis %s), evaluated at %s°\n",
              settings.materials.size(), conditions.widthPx, conditions.heightPx, plan.anglesDeg.size(),
              fmtAngles(plan.basisAnglesDeg).c_str(), fmtAngles(plan.evalAnglesDeg).c_str());
  const auto started = std::chrono::steady_clock::now();
  for (const std::string& m : settings.materials) {
    const MaterialSummary s = studyMaterial(settings, m, conditions, plan, residualCsv, componentsCsv, fig10Csv, speedCsv,
                                            decisions);
    summaryCsv.row(s.material, s.fullH, s.paperH, s.oursH, s.oracleH, s.fullH / s.oursH, s.paperH / s.oursH,
                   s.oursH / s.oracleH, s.full.psnrRestDb, s.full.psnrHighlightDb, s.paper.psnrRestDb,
                   s.paper.psnrHighlightDb, s.ours.psnrRestDb, s.ours.psnrHighlightDb, s.paper.deltaE, s.ours.deltaE,
                   s.oursLabel, s.oursStatus, s.oursMeetsPaper ? 1 : 0);
  }
  if (settings.sweeps) {
    Csv stabilityCsv(settings.out / "stability.csv",
                     "sweep,value,method,psnr_highlight_db,psnr_rest_db,delta_e,cond,flagged,recovered,rig_hours");
    StudyConditions sweepConditions = conditions;
    sweepConditions.widthPx = settings.full ? 170 : 128;  // the sweeps run coarser
    sweepConditions.heightPx = settings.full ? 128 : 96;
    StudyPlan sweepPlan = plan;
    sweepPlan.evalAnglesDeg = {35, 110};
    runSweeps(settings, sweepConditions, sweepPlan, stabilityCsv, decisions);
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf("study done in %.0f s; report in %s\n", seconds, fs::absolute(settings.out).c_str());
  if (settings.plots) {
    const std::string cmd = std::string("/usr/bin/python3 '") + BRRDF_STUDY_PLOT_SCRIPT + "' '" +
                            fs::absolute(settings.out).string() + "'";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "brrdf-study: the charts failed (%s)\n", cmd.c_str());
      return 2;
    }
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "brrdf-study: %s\n", e.what());
  return 1;
}
