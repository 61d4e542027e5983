// strategies.cpp — the plans the study compares: full, the paper's PCA-steered plan, ours, random.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Cholesky>
#include <set>
#include <tuple>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "brrdf/acquisition/plan.hpp"
#include "inprocess_capture.hpp"
#include "study.hpp"

#include <atomic>
#include <filesystem>
#include <regex>
#include <unistd.h>

namespace brrdf::study {

namespace {

constexpr float kInfF = std::numeric_limits<float>::infinity();

bool isBasis(const StudyPlan& plan, double beta) {
  return std::find(plan.basisAnglesDeg.begin(), plan.basisAnglesDeg.end(), beta) != plan.basisAnglesDeg.end();
}

std::vector<std::size_t> allPairs(const PairSet& pairs) {
  std::vector<std::size_t> all(pairs.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  return all;
}

std::string pairList(const PairSet& pairs, const std::vector<std::size_t>& chosen) {
  std::ostringstream s;
  for (std::size_t i = 0; i < chosen.size(); ++i)
    s << (i ? " " : "") << pairs[chosen[i]].excitationNm << "/" << pairs[chosen[i]].emissionNm;
  return s.str();
}

// Dark frames are taken once per exposure time per session (docs/architecture.md §6).
struct Charger {
  sim::RigTimeLedger ledger;
  std::set<double> darks;
  void frames(const std::vector<double>& exposuresUs) {
    for (double t : exposuresUs) {
      if (darks.insert(t).second) ledger.darkFrame(t);
      ledger.expose(t);
    }
  }
};



}  // namespace

StudyPlan paperPlan(std::vector<double> evalAnglesDeg) {
  StudyPlan plan;
  for (double b = 5; b <= 150; b += 5) plan.anglesDeg.push_back(b);
  plan.basisAnglesDeg = {5, 70, 150};
  plan.evalAnglesDeg = std::move(evalAnglesDeg);
  return plan;
}

// --- shared fixed-bracket data ----------------------------------------------------------------

const AngleSamples& FixedBracketData::full(double betaDeg) { return pairs(betaDeg, allPairs(rig_.pairs())); }

const AngleSamples& FixedBracketData::pairs(double betaDeg, const std::vector<std::size_t>& wanted) {
  auto it = samples_.find(betaDeg);
  if (it == samples_.end()) it = samples_.emplace(betaDeg, rig_.emptySamples(betaDeg)).first;
  const std::vector<double> bracket = ExposureLadder::paper().exposuresUs;
  for (std::size_t p : wanted)
    if (!it->second.measured[p]) rig_.capture(betaDeg, p, bracket, it->second);
  return it->second;
}

sim::RigTimeBreakdown fixedPlanRigTime(const StudyRig& rig, const StudyPlan& plan,
                                       const std::vector<std::size_t>& pairsAtOtherAngles) {
  Charger c{sim::RigTimeLedger(rig.config()), {}};
  const std::vector<double> bracket = ExposureLadder::paper().exposuresUs;
  std::vector<std::size_t> others = pairsAtOtherAngles;
  std::sort(others.begin(), others.end());  // excitation-major: fewest wheel and filter changes
  const std::vector<std::size_t> all = allPairs(rig.pairs());
  for (double beta : plan.anglesDeg) {
    c.ledger.moveTo(beta);
    for (std::size_t p : isBasis(plan, beta) ? all : others) {
      c.ledger.selectPair(rig.pairs()[p].excitationNm, rig.pairs()[p].emissionNm);
      c.frames(bracket);
    }
  }
  return c.ledger.breakdown();
}

// --- PCA helpers ------------------------------------------------------------------------------

CovarianceAccumulator accumulateSamples(const std::vector<const AngleSamples*>& angles, const Saturation& saturation) {
  if (angles.empty()) throw std::invalid_argument("study: no angle to build a basis from");
  CovarianceAccumulator acc(static_cast<std::size_t>(angles.front()->f.cols()));
  for (const AngleSamples* a : angles)
    for (Eigen::Index i = 0; i < a->f.rows(); ++i) {
      // A pixel clipped in some pair has no complete sample; it is left out of the basis.
      if (!a->variance.row(i).allFinite()) continue;
      acc.add(saturation.forward(a->f.row(i).transpose().cast<double>()));
    }
  return acc;
}

double diffuseLevel(const std::vector<const AngleSamples*>& angles, const PairSet& pairs) {
  const std::vector<std::size_t> diagonal = pairs.diagonalIndices();
  std::vector<double> levels;
  for (const AngleSamples* a : angles)
    for (Eigen::Index i = 0; i < a->f.rows(); ++i) {
      double sum = 0;
      for (std::size_t d : diagonal) sum += double{a->f(i, static_cast<Eigen::Index>(d))};
      levels.push_back(sum / static_cast<double>(diagonal.size()));
    }
  return saturationScaleFor(levels, 0.5);
}

AngleReconstruction reconstructAngle(const Reconstructor& reconstructor, const AngleSamples& measured) {
  const std::vector<std::size_t>& chosen = reconstructor.pairs();
  const auto k = static_cast<Eigen::Index>(chosen.size());
  AngleReconstruction out;
  out.estimate.resize(measured.f.rows(), measured.f.cols());
  std::vector<ReconstructedSample> samples;
  samples.reserve(static_cast<std::size_t>(measured.f.rows()));
  Eigen::VectorXd y(k), v(k);
  const Eigen::VectorXd none;
  for (Eigen::Index i = 0; i < measured.f.rows(); ++i) {
    for (Eigen::Index j = 0; j < k; ++j) {
      const auto col = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
      y[j] = measured.f(i, col);
      v[j] = measured.variance(i, col);
    }
    ReconstructedSample s = reconstructor.reconstruct(y, reconstructor.options().regularized ? Eigen::Ref<const Eigen::VectorXd>(v) : Eigen::Ref<const Eigen::VectorXd>(none));
    out.estimate.row(i) = s.values.transpose().cast<float>();
    s.values.resize(0);  // keep only the diagnostics
    samples.push_back(std::move(s));
  }
  out.status = reconstructor.assessBatch(samples, &out.medianChi2PerDof);
  return out;
}

// --- full ---------------------------------------------------------------------------------------

PlanResult runFull(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan) {
  PlanResult r;
  r.strategy = "full";
  r.label = "all 170 pairs";
  r.pairsPerAngle = rig.pairs().size();
  r.rigTime = fixedPlanRigTime(rig, plan, allPairs(rig.pairs()));
  for (double beta : plan.evalAnglesDeg) r.estimates[beta] = data.full(beta).f;
  return r;
}

namespace {
/// The PCA of the plan's fully measured basis angles (fixed bracket), in the saturated domain or
/// the standard one: what the fixed-bracket analyses reconstruct with.
std::pair<Saturation, PcaModel> basisModel(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan, bool saturated) {
  std::vector<const AngleSamples*> basis;
  for (double beta : plan.basisAnglesDeg) basis.push_back(&data.full(beta));
  const Saturation saturation = saturated ? Saturation(diffuseLevel(basis, rig.pairs())) : Saturation::identity();
  return {saturation, computePca(accumulateSamples(basis, saturation))};
}
}  // namespace

// --- the paper --------------------------------------------------------------------------------

PlanResult runPaper(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan, const PaperOptions& options) {
  PlanResult r;
  r.strategy = options.selection == SelectionMethod::kRandom ? "random" : "paper";
  const auto [saturation, model] = basisModel(rig, data, plan, options.saturated);
  const Eigen::MatrixXd b = model.basis(options.k);
  const PairSelection selection = options.selection == SelectionMethod::kRandom
                                      ? selectRandom(b, options.k, options.randomSeed)
                                      : selectGreedyCondition(b, options.k);
  ReconstructionOptions ro;
  ro.rank = options.k;
  ro.regularized = false;
  const Reconstructor reconstructor(model, saturation, selection.pairs, ro);
  r.label = "k=" + std::to_string(options.k);
  r.pairsPerAngle = options.k;
  r.rank = options.k;
  r.conditionNumber = selection.conditionNumber;
  r.status = toString(reconstructor.diagnostics().status);
  r.flagged = false;  // the paper's method has no check
  r.decisions.push_back(std::string(options.saturated ? "saturated" : "standard") + " PCA, scale " +
                        std::to_string(saturation.scale()) + "; " + toString(selection.method) + " pairs " +
                        pairList(rig.pairs(), selection.pairs) + ", cond " + std::to_string(selection.conditionNumber));
  r.rigTime = fixedPlanRigTime(rig, plan, selection.pairs);
  for (double beta : plan.evalAnglesDeg)
    r.estimates[beta] = reconstructAngle(reconstructor, data.pairs(beta, selection.pairs)).estimate;
  return r;
}

PlanResult runOursModelFixedBracket(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan,
                                    const OursModelOptions& options) {
  PlanResult r;
  r.strategy = "ours-model-fixed-bracket";
  const auto [saturation, model] = basisModel(rig, data, plan, options.saturated);
  const PairSelection selection = selectQrPivot(model.basis(options.n), options.k);
  ReconstructionOptions ro;
  ro.rank = options.n;
  const Reconstructor reconstructor(model, saturation, selection.pairs, ro);
  r.label = std::string(options.saturated ? "sat" : "std") + " n=" + std::to_string(options.n) + " k=" + std::to_string(options.k);
  r.pairsPerAngle = options.k;
  r.rank = options.n;
  r.saturated = options.saturated;
  r.conditionNumber = selection.conditionNumber;
  r.decisions.push_back(r.label + ": QR pairs " + pairList(rig.pairs(), selection.pairs) + ", cond " +
                        std::to_string(selection.conditionNumber));
  r.rigTime = fixedPlanRigTime(rig, plan, selection.pairs);
  ReconstructionStatus worst = ReconstructionStatus::kStable;
  for (double beta : plan.evalAnglesDeg) {
    const AngleReconstruction a = reconstructAngle(reconstructor, data.pairs(beta, selection.pairs));
    r.estimates[beta] = a.estimate;
    if (static_cast<int>(a.status) > static_cast<int>(worst)) worst = a.status;
  }
  r.status = toString(worst);
  return r;
}

// --- the engine ------------------------------------------------------------------------------

namespace {

/// `spec` run by the acquisition engine in-process on this rig's material, conditions and seed.
PlanResult runSpecOnEngine(StudyRig& rig, const StudyPlan& plan, const acquisition::PlanSpec& spec, std::string strategy,
                           std::string label) {
  namespace acq = brrdf::acquisition;
  acq::EngineConfig engine = engineConfigFor(rig.config(), halRigConfigFor(rig.material(), rig.config()));
  // The sweeps measure what an angle error does to each method, so the engine's own angle check
  // (which would pause such a run at its first verifiable angle) is off here.
  engine.rig.turntable.angleToleranceDeg = 0.0;
  // The Spectralon calibration, known exactly here: f in sr⁻¹ as the truth has it.
  engine.calibration = [&rig](std::size_t pair) { return rig.calibration(pair); };

  PlanResult r;
  r.strategy = std::move(strategy);
  r.label = std::move(label);
  std::map<double, std::unordered_map<std::uint32_t, Eigen::Index>> rowOf;
  for (double beta : plan.evalAnglesDeg) {
    const AngleView& v = rig.view(beta);
    r.estimates[beta] = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(v.pixels.size()), static_cast<Eigen::Index>(rig.pairs().size()));
    for (std::size_t i = 0; i < v.pixels.size(); ++i) rowOf[beta][v.pixels[i]] = static_cast<Eigen::Index>(i);
  }
  // The estimate at an evaluation angle: the measured pairs' calibrated images, the others'
  // reconstruction (a pixel the engine could not reconstruct stays 0 and is scored so).
  acq::EngineListener listener;
  listener.measured = [&](const acq::ExecStep& step, const acq::PairImage& image) {
    auto est = r.estimates.find(step.turntableDeg);
    if (est == r.estimates.end()) return;
    for (const auto& [px, row] : rowOf[step.turntableDeg]) est->second(row, step.pairIndex) = image.f[px];
  };
  listener.reconstructed = [&](double deg, const acq::AngleReconstruction& rec) {
    auto est = r.estimates.find(deg);
    if (est == r.estimates.end()) return;
    for (std::size_t s = 0; s < rec.pixels.size(); ++s) {
      auto row = rowOf[deg].find(rec.pixels[s]);
      if (row == rowOf[deg].end()) continue;
      for (std::size_t p = 0; p < rec.measured.size(); ++p)
        if (!rec.measured[p])
          est->second(row->second, static_cast<Eigen::Index>(p)) = rec.values(static_cast<Eigen::Index>(s), static_cast<Eigen::Index>(p));
    }
  };
  listener.progress = [&r](const acq::ProgressEvent& p) { r.progress.emplace_back(p.rigTimeSpentS, p.etaS); };
  listener.notice = [&r](const acq::NoticeEvent& n) {
    if (n.severity == acq::Severity::kWarning && n.device.empty() && n.message.rfind("OURS:", 0) == 0) r.warnings.push_back(n.message);
  };
  static std::atomic<int> counter{0};
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-study-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".h5");
  const InProcessCapture c = captureInProcess(rig.material(), rig.config(), rig.conditions().seed, engine, spec, file,
                                              listener, {.offsetDeg = rig.conditions().angleErrorDeg});
  std::error_code ec;
  std::filesystem::remove(file, ec);
  if (c.result.outcome != acq::RunOutcome::kDone) throw std::runtime_error("study: the engine's " + r.strategy + " run: " + c.result.reason);
  r.decisions = c.decisions;
  // The engine's rig clock gives one total (moves, settles, wheel, exposures, readout, darks).
  r.rigTime.motionS = c.rigTimeS;
  for (const std::string& d : c.decisions) {
    if (d.rfind("β ", 0) == 0 && d.find("→") != std::string::npos) r.flagged = true;
    if (d.find("added to the basis") != std::string::npos) r.recovered = true;
    if (d.rfind("β ", 0) == 0 && d.find("pixels reconstructed") != std::string::npos && r.flagged) r.recovered = true;
    if (d.find("design ") != std::string::npos && d.find("stable") == std::string::npos) r.status = "unstable design";
  }
  if (r.flagged) r.status = "recovered";
  // What the strategy itself said it could not promise outranks "stable".
  if (!r.warnings.empty())
    r.status = std::any_of(r.warnings.begin(), r.warnings.end(),
                           [](const std::string& w) { return w.find("no model order meets") != std::string::npos; })
                   ? "below its targets"
                   : "targets unverified";
  return r;
}

}  // namespace

PlanResult runOnEngine(StudyRig& rig, const StudyPlan& plan, int strategyValue, std::size_t k) {
  namespace acq = brrdf::acquisition;
  const auto strategy = static_cast<acq::Strategy>(strategyValue);
  acq::PlanSpec spec;
  spec.strategy = strategy;
  spec.turntableDeg = plan.anglesDeg;
  spec.basisDeg = plan.basisAnglesDeg;
  spec.pairsPerAngle = static_cast<unsigned>(k);
  spec.bracket = strategy == acq::Strategy::kPcaSteered ? acq::paperFixedBracket() : acq::defaultMeteredBracket();
  const std::string name = strategy == acq::Strategy::kOurs         ? "engine-ours"
                           : strategy == acq::Strategy::kPcaSteered ? "engine-paper"
                                                                    : "engine-paper-metered";
  PlanResult r = runSpecOnEngine(rig, plan, spec, name, k > 0 ? "k=" + std::to_string(k) : "from the data");
  r.pairsPerAngle = k;
  r.rank = k;
  return r;
}

PlanResult runOurs(StudyRig& rig, const StudyPlan& plan, const OursOptions& options) {
  namespace acq = brrdf::acquisition;
  acq::PlanSpec spec;
  spec.strategy = acq::Strategy::kOurs;
  spec.turntableDeg = plan.anglesDeg;
  spec.basisDeg = plan.basisAnglesDeg;
  spec.pairsPerAngle = static_cast<unsigned>(options.fixedPairs);
  spec.bracket = acq::defaultMeteredBracket();
  spec.bracket.snr = options.metering.snr;
  spec.bracket.floorFraction = options.metering.floorFraction;
  spec.targetRestDb = options.targetRestDb;
  spec.targetHighlightDb = options.targetHighlightDb;
  PlanResult r = runSpecOnEngine(rig, plan, spec, "ours", "");
  // The model the engine chose, from its decision ("…: standard PCA, n = 4, k = 5 (…").
  static const std::regex order(R"(n = (\d+), k = (\d+))");
  for (const std::string& d : r.decisions) {
    std::smatch m;
    if ((d.rfind("model order", 0) == 0 || d.find("given by the plan") != std::string::npos) && std::regex_search(d, m, order)) {
      r.rank = std::stoul(m[1]);
      r.pairsPerAngle = std::stoul(m[2]);
    }
  }
  r.label = "std n=" + std::to_string(r.rank) + " k=" + std::to_string(r.pairsPerAngle);
  return r;
}

Score scorePlan(StudyRig& rig, const PlanResult& result) {
  const Eigen::MatrixXd weights = renderWeightsD65(rig.pairs());
  std::vector<Score> scores;
  for (const auto& [beta, estimate] : result.estimates)
    scores.push_back(scoreAngle(rig.view(beta), rig.truth(beta), estimate, weights));
  return meanScore(scores);
}

}  // namespace brrdf::study
