// evaluation.cpp — the study's evaluation run (docs/study.md "The evaluation"): tasks of one
// material and one noise seed, split over worker processes, each task running every strategy on
// its own virtual rig and writing one row per strategy.
#include "evaluation.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "brrdf/acquisition/plan.hpp"
#include "brrdf/core/colour.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/material_generator.hpp"
#include "csv.hpp"

namespace fs = std::filesystem;

namespace brrdf::study {

namespace {

constexpr const char* kHeader =
    "task,set,material,kind,seed,strategy,label,pairs,rank,rig_hours,"
    "truth_rest_db,truth_highlight_db,truth_srgb_rest_db,truth_srgb_highlight_db,"
    "measured_srgb_rest_db,measured_srgb_highlight_db,measured_bin_rest_db,measured_bin_highlight_db,delta_e,residual,status,flagged,target_rest_db,target_highlight_db,wall_s";

struct Task {
  std::string set;  ///< "tuning" or "evaluation"
  std::string name;
  std::string kind;  ///< "library" or the generator's kind
  sim::Material material;
  std::uint64_t seed = 0;
};

/// The table resolution the binned score bins at: brrdfd's default (acquisition::kDefaultTableResolution).
constexpr int kBinnedScoreResolution = static_cast<int>(acquisition::kDefaultTableResolution);

/// Per-angle scores averaged over the plan's evaluation angles (PSNR in dB).
struct Scores {
  Score truthLinear;
  HighlightPsnr truthDisplay, measuredDisplay;
  HighlightPsnr measuredBins;  ///< the binned table's, per bin (binnedPsnr at the default table resolution)
};

Scores scoreAll(StudyRig& rig, const PlanResult& r, const std::map<double, Eigen::MatrixXf>& measuredReference) {
  const Eigen::MatrixXd w = renderWeightsD65(rig.pairs());
  std::vector<Score> linear;
  Scores s;
  for (const auto& [beta, estimate] : r.estimates) {
    const Eigen::MatrixXf& truth = rig.truth(beta);
    linear.push_back(scoreAngle(rig.view(beta), truth, estimate, w));
    const HighlightPsnr t = displayPsnr(rig.view(beta), truth, estimate, w);
    const HighlightPsnr m = displayPsnr(rig.view(beta), measuredReference.at(beta), estimate, w);
    s.truthDisplay.restDb += t.restDb, s.truthDisplay.highlightDb += t.highlightDb;
    s.measuredDisplay.restDb += m.restDb, s.measuredDisplay.highlightDb += m.highlightDb;
    const HighlightPsnr b = binnedPsnr(rig.bins(beta, kBinnedScoreResolution), measuredReference.at(beta), estimate);
    s.measuredBins.restDb += b.restDb, s.measuredBins.highlightDb += b.highlightDb;
  }
  const auto n = static_cast<double>(linear.size());
  for (HighlightPsnr* p : {&s.truthDisplay, &s.measuredDisplay, &s.measuredBins}) p->restDb /= n, p->highlightDb /= n;
  s.truthLinear = meanScore(linear);
  return s;
}

/// Runs every strategy on one material and seed, a row each into `rows`.
void runTask(std::size_t index, const Task& task, const EvaluationSettings& settings, Csv& rows, std::ostream& decisions) {
  namespace acq = brrdf::acquisition;
  const auto started = std::chrono::steady_clock::now();
  StudyConditions conditions;
  conditions.widthPx = settings.widthPx;
  conditions.heightPx = settings.heightPx;
  conditions.seed = task.seed;
  StudyRig rig(task.material, conditions);
  FixedBracketData data(rig);
  const StudyPlan plan = paperPlan(settings.evalAnglesDeg);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  decisions << "== " << task.set << " " << task.name << " seed " << task.seed << "\n";

  // The measured reference: the full plan's own measurement at the evaluation angles (the paper
  // scored its reconstructions against its full measurement), an independent noise draw from
  // every other plan's at those angles except the fixed-bracket analyses that share its data.
  const PlanResult full = runFull(rig, data, plan);
  const std::map<double, Eigen::MatrixXf> reference = full.estimates;

  auto emit = [&](const PlanResult& r, bool isReference, double targetRest, double targetHighlight) {
    const Scores s = scoreAll(rig, r, reference);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    rows.row(index, task.set, task.name, task.kind, task.seed, r.strategy, r.label, r.pairsPerAngle, r.rank,
             r.rigTime.totalS() / 3600.0, s.truthLinear.psnrRestDb, s.truthLinear.psnrHighlightDb, s.truthDisplay.restDb,
             s.truthDisplay.highlightDb, isReference ? nan : s.measuredDisplay.restDb,
             isReference ? nan : s.measuredDisplay.highlightDb, isReference ? nan : s.measuredBins.restDb,
             isReference ? nan : s.measuredBins.highlightDb, s.truthLinear.deltaE, s.truthLinear.residual, r.status,
             r.flagged ? 1 : 0, targetRest, targetHighlight, wall);
    std::printf("%-10s %-22s seed %-4llu %-26s %-14s %6.2f h  truth rest %5.1f / hl %5.1f dB  display vs measured %5.1f / %5.1f dB  %s\n",
                task.set.c_str(), task.name.c_str(), static_cast<unsigned long long>(task.seed), r.strategy.c_str(),
                r.label.c_str(), r.rigTime.totalS() / 3600.0, s.truthLinear.psnrRestDb, s.truthLinear.psnrHighlightDb,
                s.measuredDisplay.restDb, s.measuredDisplay.highlightDb, r.status.c_str());
    std::fflush(stdout);
  };
  // A strategy that fails is a row with its reason as the status, never a lost task.
  auto failed = [&](const std::string& strategy, const std::exception& e) {
    rows.row(index, task.set, task.name, task.kind, task.seed, strategy, "-", 0, 0, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan,
             std::string("failed: ") + e.what(), 0, nan, nan,
             std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
    std::printf("%-10s %-22s seed %-4llu %-26s FAILED: %s\n", task.set.c_str(), task.name.c_str(),
                static_cast<unsigned long long>(task.seed), strategy.c_str(), e.what());
  };

  emit(full, true, nan, nan);
  for (const bool saturated : {true, false}) {
    PaperOptions po;
    po.k = 5;
    po.saturated = saturated;
    PlanResult r = runPaper(rig, data, plan, po);
    r.strategy = saturated ? "paper-saturated" : "paper-standard";
    emit(r, false, nan, nan);
  }
  std::size_t oursK = 0, oursN = 0;
  try {
    const PlanResult ours = runOurs(rig, plan, settings.ours);
    oursK = ours.pairsPerAngle, oursN = ours.rank;
    emit(ours, false, settings.ours.targetRestDb, settings.ours.targetHighlightDb);
    for (const std::string& d : ours.decisions) decisions << "ours: " << d << "\n";
  } catch (const std::exception& e) {
    failed("ours", e);
  }
  if (oursK > 0) {
    // The paper's model at ours' pair count, in both domains: the same k, so the rest is model.
    for (const bool saturated : {true, false}) {
      PaperOptions po;
      po.k = oursK;
      po.saturated = saturated;
      PlanResult r = runPaper(rig, data, plan, po);
      r.strategy = saturated ? "paper-saturated-at-ours-k" : "paper-standard-at-ours-k";
      emit(r, false, nan, nan);
    }
    emit(runOursModelFixedBracket(rig, data, plan, {.n = std::max<std::size_t>(oursN, 1), .k = oursK, .saturated = false}),
         false, nan, nan);
  }
  try {
    PlanResult metered = runOnEngine(rig, plan, static_cast<int>(acq::Strategy::kPcaSteeredMetered), 5);
    metered.strategy = "paper-metered";
    emit(metered, false, nan, nan);
  } catch (const std::exception& e) {
    failed("paper-metered", e);
  }
  decisions.flush();
}

std::vector<Task> buildTasks(const EvaluationSettings& settings) {
  std::set<std::string> tuning(settings.tuningMaterials.begin(), settings.tuningMaterials.end());
  for (const std::string& m : settings.evaluationMaterials)
    if (tuning.count(m)) throw std::invalid_argument("evaluation: " + m + " is in both the tuning and the evaluation set");
  struct Entry {
    std::string set, name, kind;
    sim::Material material;
  };
  std::vector<Entry> entries;
  for (const std::string& m : settings.tuningMaterials)
    if (!m.empty() && m != "none") entries.push_back({"tuning", m, "library", sim::loadMaterial(m)});
  for (const std::string& m : settings.evaluationMaterials)
    if (!m.empty() && m != "none") entries.push_back({"evaluation", m, "library", sim::loadMaterial(m)});
  if (settings.generated > 0) {
    const fs::path folder = settings.out / "materials";
    for (const sim::GeneratedMaterial& g : sim::generateMaterials(settings.generated, settings.generatedSeed, {}, folder))
      entries.push_back({"evaluation", g.name, sim::kindName(g.kind), sim::loadMaterialFile(folder / (g.name + ".toml"))});
  }
  std::vector<Task> tasks;
  for (int s = 0; s < settings.seeds; ++s)  // seed-major: a run stopped early has every material at its first seeds
    for (const Entry& e : entries) tasks.push_back({e.set, e.name, e.kind, e.material, settings.firstSeed + static_cast<std::uint64_t>(s)});
  return tasks;
}

fs::path partPath(const fs::path& out, int worker, const char* what) {
  return out / (std::string(what) + ".part" + std::to_string(worker));
}

/// One worker: the tasks i with i mod jobs = worker. Returns false if a task threw.
bool runWorker(int worker, const std::vector<Task>& tasks, const EvaluationSettings& settings) {
  Csv rows(partPath(settings.out, worker, "evaluation.csv"), "");
  std::ofstream decisions(partPath(settings.out, worker, "decisions.txt"));
  bool ok = true;
  for (std::size_t i = static_cast<std::size_t>(worker); i < tasks.size(); i += static_cast<std::size_t>(settings.jobs)) {
    try {
      runTask(i, tasks[i], settings, rows, decisions);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "brrdf-study: evaluation task %zu (%s seed %llu): %s\n", i, tasks[i].name.c_str(),
                   static_cast<unsigned long long>(tasks[i].seed), e.what());
      ok = false;
    }
  }
  return ok;
}

/// The workers' part files as one, rows in task order (each task's rows in the order written).
void mergeParts(const fs::path& out, int jobs) {
  std::vector<std::pair<std::size_t, std::string>> lines;
  std::ofstream decisions(out / "evaluation_decisions.txt");
  for (int w = 0; w < jobs; ++w) {
    std::ifstream in(partPath(out, w, "evaluation.csv"));
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) lines.emplace_back(std::stoul(line.substr(0, line.find(','))), line);
    std::ifstream d(partPath(out, w, "decisions.txt"));
    decisions << d.rdbuf();
    fs::remove(partPath(out, w, "evaluation.csv"));
    fs::remove(partPath(out, w, "decisions.txt"));
  }
  std::stable_sort(lines.begin(), lines.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::ofstream csv(out / "evaluation.csv");
  csv << kHeader << "\n";
  for (const auto& [task, line] : lines) csv << line << "\n";
}

}  // namespace

int runEvaluation(const EvaluationSettings& settings) {
  if (settings.seeds < 1 || settings.jobs < 1) throw std::invalid_argument("evaluation: --seeds and --jobs must be ≥ 1");
  fs::create_directories(settings.out);
  const std::vector<Task> tasks = buildTasks(settings);
  {
    std::ofstream sets(settings.out / "sets.txt");
    sets << "# the evaluation's sets, fixed before it ran; policy: ours targets " << settings.ours.targetRestDb << " / "
         << settings.ours.targetHighlightDb << " dB, metering SNR " << settings.ours.metering.snr << ", floor "
         << settings.ours.metering.floorFraction << "\n";
    std::set<std::string> seen;
    for (const Task& t : tasks)
      if (seen.insert(t.name).second) sets << t.set << "," << t.name << "," << t.kind << "\n";
  }
  std::printf("brrdf-study evaluation: %zu tasks (%zu materials × %d seeds from %llu), %d×%d px, %d worker(s)\n", tasks.size(),
              tasks.size() / static_cast<std::size_t>(settings.seeds), settings.seeds,
              static_cast<unsigned long long>(settings.firstSeed), settings.widthPx, settings.heightPx, settings.jobs);
  std::fflush(stdout);
  const auto started = std::chrono::steady_clock::now();
  bool ok = true;
  if (settings.jobs == 1) {
    ok = runWorker(0, tasks, settings);
  } else {
    std::vector<pid_t> workers;
    for (int w = 0; w < settings.jobs; ++w) {
      const pid_t pid = ::fork();
      if (pid < 0) throw std::runtime_error("evaluation: fork failed");
      if (pid == 0) {
        bool workerOk = false;
        try {
          workerOk = runWorker(w, tasks, settings);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "brrdf-study: evaluation worker %d: %s\n", w, e.what());
        }
        std::fflush(stdout);
        ::_exit(workerOk ? 0 : 1);
      }
      workers.push_back(pid);
    }
    for (const pid_t pid : workers) {
      int status = 0;
      if (::waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) ok = false;
    }
  }
  mergeParts(settings.out, settings.jobs);
  std::printf("evaluation done in %.0f s; %s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count(),
              (settings.out / "evaluation.csv").c_str());
  if (!ok) {
    std::fprintf(stderr, "brrdf-study: an evaluation task failed (its rows so far are in evaluation.csv)\n");
    return 1;
  }
  if (settings.plots || settings.check) {
    std::string cmd = std::string("/usr/bin/python3 '") + BRRDF_STUDY_EVALUATE_SCRIPT + "' '" + fs::absolute(settings.out).string() + "'";
    if (!settings.plots) cmd += " --no-plots";
    if (settings.check) cmd += " --check";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "brrdf-study: the evaluation's summary failed (%s)\n", cmd.c_str());
      return 2;
    }
  }
  return 0;
}

}  // namespace brrdf::study
