// strategies.cpp — the plans the study compares: full, the paper's PCA-steered plan, ours, random.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>
#include <tuple>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "study.hpp"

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

// Dark frames are taken once per exposure time per session (DESIGN §6).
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

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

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

// --- the paper --------------------------------------------------------------------------------

PlanResult runPaper(StudyRig& rig, FixedBracketData& data, const StudyPlan& plan, const PaperOptions& options) {
  PlanResult r;
  r.strategy = options.selection == SelectionMethod::kRandom ? "random" : "paper";
  std::vector<const AngleSamples*> basis;
  for (double beta : plan.basisAnglesDeg) basis.push_back(&data.full(beta));
  const Saturation saturation = options.saturated ? Saturation(diffuseLevel(basis, rig.pairs())) : Saturation::identity();
  const PcaModel model = computePca(accumulateSamples(basis, saturation));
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

// --- ours -------------------------------------------------------------------------------------

namespace {

class OursRun {
public:
  OursRun(StudyRig& rig, const StudyPlan& plan, const OursOptions& options)
      : rig_(rig), plan_(plan), options_(options), ours_{sim::RigTimeLedger(rig.config()), {}},
        oracle_{sim::RigTimeLedger(rig.config()), {}}, weights_(renderWeightsD65(rig.pairs())),
        pairCostS_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rig.pairs().size()))) {}

  PlanResult run(std::vector<ModelOrderCandidate>* modelOrder);

private:
  MeteringTarget targetFor(double beta, std::size_t pair) {
    MeteringTarget t;
    t.snr = isBasis(plan_, beta) || fullAngle_ ? options_.metering.snr : options_.metering.steeredSnr;
    t.headroom = options_.metering.headroom;
    t.darkRateDnPerS = rig_.darkRateDnPerS();
    t.readoutS = rig_.config().sensor.readoutS;
    const AngleView& v = rig_.view(beta);
    std::vector<double> g(v.geometric.data(), v.geometric.data() + v.geometric.size());
    t.floorRateDnPerS = floorF_ * rig_.calibration(pair) * median(g);
    return t;
  }

  // One metered pair measurement, charged to ours and (with the truth) to the oracle.
  std::vector<double> measure(double beta, std::size_t p, const Eigen::VectorXf& predicted, AngleSamples& out) {
    const WavelengthPair& wp = rig_.pairs()[p];
    ours_.ledger.selectPair(wp.excitationNm, wp.emissionNm);
    const MeteringTarget target = targetFor(beta, p);
    const std::vector<double> taken = rig_.captureMetered(beta, p, predicted, target, out);
    ours_.frames(taken);
    if (options_.computeOracle) {
      oracle_.ledger.selectPair(wp.excitationNm, wp.emissionNm);
      MeteringTarget exact = target;
      exact.headroom = 1.0;  // the oracle knows every rate: no margin needed
      const Eigen::VectorXf rate = rig_.trueRate(beta, p);
      const Bracket b = meterBracket(std::span<const float>(rate.data(), static_cast<std::size_t>(rate.size())),
                                     oracleLadder_, rig_.noise(), exact);
      oracle_.frames(b.exposuresUs);
    }
    double cost = 0;
    for (double t : taken) cost += t * 1e-6 + rig_.config().sensor.readoutS;
    lastCostS_ = cost;
    return taken;
  }

  void moveTo(double beta) {
    ours_.ledger.moveTo(beta);
    if (options_.computeOracle) oracle_.ledger.moveTo(beta);
  }

  // The predicted rate of `pair` at `beta` from the last angle's f (measured or reconstructed).
  Eigen::VectorXf predict(double beta, std::size_t pair, const AngleSamples& previous) {
    const AngleView& now = rig_.view(beta);
    const AngleView& before = rig_.view(previous.betaDeg);
    std::unordered_map<std::uint32_t, Eigen::Index> rowOf;
    for (std::size_t i = 0; i < before.pixels.size(); ++i) rowOf[before.pixels[i]] = static_cast<Eigen::Index>(i);
    const auto col = static_cast<Eigen::Index>(pair);
    const double fallback = double{previous.f.col(col).maxCoeff()};
    Eigen::VectorXf rate(static_cast<Eigen::Index>(now.pixels.size()));
    for (std::size_t i = 0; i < now.pixels.size(); ++i) {
      const auto it = rowOf.find(now.pixels[i]);
      const double f = it == rowOf.end() ? fallback : double{previous.f(it->second, col)};
      rate[static_cast<Eigen::Index>(i)] =
          static_cast<float>(std::max(f, 0.0) * rig_.calibration(pair) * now.geometric[static_cast<Eigen::Index>(i)]);
    }
    return rate;
  }

  PairSelection select(const PcaModel& model, std::size_t n, std::size_t k) const {
    const Eigen::MatrixXd b = model.basis(n);
    if (options_.randomPairs) return selectRandom(b, k, options_.randomSeed);
    return selectQrPivotWithCost(b, k, pairCostS_);
  }

  ReconstructionOptions reconstructionOptions(std::size_t n) const {
    ReconstructionOptions ro;
    ro.rank = n;
    ro.regularized = true;
    return ro;
  }

  void chooseModelOrder(std::vector<ModelOrderCandidate>* modelOrder);

  StudyRig& rig_;
  const StudyPlan& plan_;
  OursOptions options_;
  Charger ours_, oracle_;
  Eigen::MatrixXd weights_;
  ExposureLadder oracleLadder_ = ExposureLadder::geometric(1000.0, 16.384e6, std::pow(2.0, 0.25));
  Eigen::VectorXd pairCostS_;
  double lastCostS_ = 0.0;
  bool fullAngle_ = false;  // measuring a non-basis angle fully (recovery): the basis SNR
  double floorF_ = 0.0;
  std::map<double, AngleSamples> basisSamples_;
  std::map<double, CovarianceAccumulator> accumulators_[2];  // per basis angle: standard, saturated
  std::optional<Saturation> saturationScale_;                // the saturated domain's
  bool saturated_ = true;                                    // the chosen domain
  std::optional<Saturation> saturation_;
  std::size_t rank_ = 0, pairs_ = 0;
  PlanResult result_;
};

void OursRun::chooseModelOrder(std::vector<ModelOrderCandidate>* modelOrder) {
  if (options_.fixedRank > 0) {
    rank_ = options_.fixedRank;
    pairs_ = std::max(options_.fixedPairs, options_.fixedRank);
    saturated_ = options_.fixedSaturated;
    result_.decisions.push_back("model order fixed: n = " + std::to_string(rank_) + ", k = " + std::to_string(pairs_) +
                                ", " + (saturated_ ? "saturated" : "standard") + " PCA");
    return;
  }
  // Evidence only from held-out angles that lie between other basis angles: the plan
  // interpolates between its basis angles, and extrapolating hold-outs (the first and last
  // angle) would judge a task the plan never asks of the basis. With no interior angle, all.
  std::vector<double> heldOutAngles;
  const double lo = plan_.basisAnglesDeg.front(), hi = plan_.basisAnglesDeg.back();
  for (double b : plan_.basisAnglesDeg)
    if (b > lo && b < hi) heldOutAngles.push_back(b);
  const bool interpolating = !heldOutAngles.empty();
  if (!interpolating) heldOutAngles = plan_.basisAnglesDeg;
  std::vector<ModelOrderCandidate> candidates;
  const std::size_t otherAngles = plan_.anglesDeg.size() - plan_.basisAnglesDeg.size();
  const double basisHours = ours_.ledger.totalS() / 3600.0;
  for (const bool saturated : {false, true}) {
    const Saturation domain = saturated ? *saturationScale_ : Saturation::identity();
    for (const double heldOut : heldOutAngles) {
      CovarianceAccumulator others(rig_.pairs().size());
      for (const auto& [beta, acc] : accumulators_[saturated ? 1 : 0])
        if (beta != heldOut) others.merge(acc);
      if (others.sampleCount() < 2) continue;
      const PcaModel model = computePca(others);
      const AngleSamples& samples = basisSamples_.at(heldOut);
      for (std::size_t n = 1; n <= options_.maxRank; ++n)
        // k ≥ n + 1: one redundant pair per angle, so that χ² can reveal a basis that does not
        // describe the angle (with k = n any basis fits the measured pairs exactly).
        for (std::size_t k = n + 1; k <= options_.maxPairs; ++k) {
          const PairSelection sel = select(model, n, k);
          const Reconstructor rec(model, domain, sel.pairs, reconstructionOptions(n));
          const AngleReconstruction est = reconstructAngle(rec, samples);
          ModelOrderCandidate c;
          c.saturated = saturated;
          c.heldOutDeg = heldOut;
          c.rank = n;
          c.pairs = k;
          // Scored against the held-out angle's own measurement: the study's truth is not
          // available to a real plan.
          c.score = scoreAngle(rig_.view(heldOut), samples.f, est.estimate, weights_);
          c.estimatedRigHours = basisHours + static_cast<double>(otherAngles) * sel.costS / 3600.0;
          candidates.push_back(c);
        }
    }
  }
  if (candidates.empty()) {
    rank_ = std::min<std::size_t>(2, options_.maxRank);
    pairs_ = rank_ + 3;
    saturated_ = false;
    result_.decisions.push_back("one basis angle: no held-out evidence; n = " + std::to_string(rank_) + ", k = " +
                                std::to_string(pairs_) + " by default");
    result_.flagged = true;
    return;
  }
  // Per model: the worst over the held-out angles, and the plan time (the largest estimate).
  struct Worst {
    double rest = 1e9, highlight = 1e9, hours = 0;
  };
  using Key = std::tuple<std::size_t, std::size_t, bool>;  // k, n, saturated
  std::map<Key, Worst> worst;
  for (const ModelOrderCandidate& c : candidates) {
    Worst& w = worst[{c.pairs, c.rank, c.saturated}];
    w.rest = std::min(w.rest, c.score.psnrRestDb);
    w.highlight = std::min(w.highlight, c.score.psnrHighlightDb);
    w.hours = std::max(w.hours, c.estimatedRigHours);
  }
  // The target, unless the data cannot show it: the held-out reference is itself a
  // measurement, and its noise caps every score. Then "within 1 dB of the best model the data
  // can tell apart" is the target.
  double bestRest = -1e9, bestHighlight = -1e9;
  for (const auto& [key, w] : worst) {
    bestRest = std::max(bestRest, w.rest);
    bestHighlight = std::max(bestHighlight, w.highlight);
  }
  const double restTarget = std::min(options_.targetRestDb, bestRest - 1.0);
  const double highlightTarget = std::min(options_.targetHighlightDb, bestHighlight - 1.0);
  auto meets = [&](const Worst& w) { return w.rest >= restTarget && w.highlight >= highlightTarget; };
  // The cheapest plan that meets it; among equally cheap ones (1 %) the smaller n, then the
  // standard PCA (the simpler model).
  std::optional<Key> best;
  for (const auto& [key, w] : worst) {
    if (!meets(w)) continue;
    if (!best) {
      best = key;
      continue;
    }
    const Worst& b = worst[*best];
    const auto [k, n, sat] = key;
    const auto [bk, bn, bsat] = *best;
    if (w.hours < b.hours * 0.99 ||
        (w.hours <= b.hours * 1.01 && std::make_tuple(n, sat) < std::make_tuple(bn, bsat)))
      best = key;
  }
  for (ModelOrderCandidate& c : candidates) {
    const Key key{c.pairs, c.rank, c.saturated};
    c.meetsTarget = meets(worst[key]);
    c.chosen = key == *best;
  }
  std::tie(pairs_, rank_, saturated_) = *best;
  const Worst& w = worst[*best];
  std::ostringstream s;
  s << "model order from held-out basis angle(s)";
  for (double h : heldOutAngles) s << " " << h << "°";
  s << (interpolating ? "" : " (extrapolating: no interior basis angle)") << ": " << (saturated_ ? "saturated" : "standard")
    << " PCA, n = " << rank_ << ", k = " << pairs_ << " (worst held-out PSNR rest " << w.rest << " dB, highlight "
    << w.highlight << " dB; target " << restTarget << " / " << highlightTarget << " dB";
  if (restTarget < options_.targetRestDb || highlightTarget < options_.targetHighlightDb)
    s << ", lowered from " << options_.targetRestDb << " / " << options_.targetHighlightDb
      << " dB to 1 dB below the best the held-out measurement can show";
  s << ")";
  result_.decisions.push_back(s.str());
  if (modelOrder) *modelOrder = std::move(candidates);
}

PlanResult OursRun::run(std::vector<ModelOrderCandidate>* modelOrder) {
  result_.strategy = options_.randomPairs ? "random" : "ours";
  const PairSet& pairs = rig_.pairs();
  const double first = plan_.basisAnglesDeg.front();

  // The material's diffuse level sets the absolute noise floor: a metering shot of 560/560 nm.
  moveTo(first);
  {
    AngleSamples probe = rig_.emptySamples(first);
    const std::size_t ref = *pairs.indexOf(560, 560);
    floorF_ = 0.0;
    measure(first, ref, Eigen::VectorXf(), probe);
    std::vector<double> f(probe.f.col(static_cast<Eigen::Index>(ref)).data(),
                          probe.f.col(static_cast<Eigen::Index>(ref)).data() + probe.f.rows());
    floorF_ = options_.metering.floorFraction * std::max(median(f), 1e-12);
    std::ostringstream s;
    s << "reference 560/560 nm at " << first << "°: diffuse level " << median(f) << " sr⁻¹; noise floor "
      << floorF_ << " sr⁻¹ at SNR " << options_.metering.snr;
    result_.decisions.push_back(s.str());
  }

  // 1. The basis angles, every pair, metered (no prediction: a probe frame each).
  for (double beta : plan_.basisAnglesDeg) {
    moveTo(beta);
    AngleSamples samples = rig_.emptySamples(beta);
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      measure(beta, p, Eigen::VectorXf(), samples);
      pairCostS_[static_cast<Eigen::Index>(p)] += lastCostS_ / static_cast<double>(plan_.basisAnglesDeg.size());
    }
    basisSamples_.emplace(beta, std::move(samples));
  }
  // Switching overhead per pair (a filter settle at least) on top of its exposures.
  pairCostS_.array() += rig_.config().detectionFilter.settleMinS;

  // 2. The saturated PCA, one accumulator per angle (the hold-out merges the others).
  std::vector<const AngleSamples*> all;
  for (const auto& [beta, s] : basisSamples_) all.push_back(&s);
  saturationScale_ = Saturation(diffuseLevel(all, pairs));
  for (const auto& [beta, s] : basisSamples_) {
    accumulators_[0].emplace(beta, accumulateSamples({&s}, Saturation::identity()));
    accumulators_[1].emplace(beta, accumulateSamples({&s}, *saturationScale_));
  }
  result_.decisions.push_back("saturation scale (median diffuse level of the basis) " +
                              std::to_string(saturationScale_->scale()) + " sr⁻¹");

  // 3. Domain, n and k from the held-out basis angles.
  chooseModelOrder(modelOrder);
  saturation_ = saturated_ ? *saturationScale_ : Saturation::identity();
  std::map<double, CovarianceAccumulator>& basisAccumulators = accumulators_[saturated_ ? 1 : 0];

  // 4. The final basis and pairs.
  auto buildModel = [&] {
    CovarianceAccumulator acc(pairs.size());
    for (const auto& [beta, a] : basisAccumulators) acc.merge(a);
    return computePca(acc);
  };
  PcaModel model = buildModel();
  PairSelection selection = select(model, rank_, pairs_);
  auto reconstructor = std::make_unique<Reconstructor>(model, *saturation_, selection.pairs, reconstructionOptions(rank_));
  result_.rank = rank_;
  result_.pairsPerAngle = pairs_;
  result_.saturated = saturated_;
  result_.conditionNumber = selection.conditionNumber;
  result_.decisions.push_back(toString(selection.method) + " pairs " + pairList(pairs, selection.pairs) + ": cond " +
                              std::to_string(selection.conditionNumber) + ", noise gain " +
                              std::to_string(selection.noiseGain) + ", design " +
                              toString(reconstructor->diagnostics().status));
  ReconstructionStatus worstStatus = reconstructor->diagnostics().status;

  // 5. Every other angle: the k pairs, metered from the previous angle's f; check; recover.
  const AngleSamples* previous = &basisSamples_.begin()->second;
  AngleSamples last;
  for (double beta : plan_.anglesDeg) {
    if (isBasis(plan_, beta)) {
      previous = &basisSamples_.at(beta);
      continue;
    }
    moveTo(beta);
    AngleSamples samples = rig_.emptySamples(beta);
    std::vector<std::size_t> measuring = selection.pairs;
    std::sort(measuring.begin(), measuring.end());
    for (std::size_t p : measuring) measure(beta, p, predict(beta, p, *previous), samples);
    AngleReconstruction est = reconstructAngle(*reconstructor, samples);
    if (est.status != ReconstructionStatus::kStable) {
      result_.flagged = true;
      std::ostringstream s;
      s << beta << "°: " << toString(est.status) << " (median χ²/dof " << est.medianChi2PerDof << ")";
      // Recovery 1: more pairs (the selection is greedy: its first k are the k already measured).
      std::size_t k = pairs_;
      while (est.status != ReconstructionStatus::kStable && k + 2 <= std::min<std::size_t>(2 * pairs_ + 2, pairs.size())) {
        k += 2;
        const PairSelection more = select(model, rank_, k);
        for (std::size_t p : more.pairs)
          if (!samples.measured[p]) measure(beta, p, predict(beta, p, *previous), samples);
        const Reconstructor bigger(model, *saturation_, more.pairs, reconstructionOptions(rank_));
        est = reconstructAngle(bigger, samples);
        s << "; k = " << k << ": " << toString(est.status) << " (χ²/dof " << est.medianChi2PerDof << ")";
      }
      if (est.status != ReconstructionStatus::kStable) {
        // Recovery 2: measure the angle fully and let it join the basis.
        fullAngle_ = true;
        for (std::size_t p = 0; p < pairs.size(); ++p)
          if (!samples.measured[p]) measure(beta, p, predict(beta, p, *previous), samples);
        fullAngle_ = false;
        est.estimate = samples.f;
        basisAccumulators.emplace(beta, accumulateSamples({&samples}, *saturation_));
        model = buildModel();
        selection = select(model, rank_, pairs_);
        reconstructor = std::make_unique<Reconstructor>(model, *saturation_, selection.pairs, reconstructionOptions(rank_));
        s << "; measured fully and added to the basis (new pairs " << pairList(pairs, selection.pairs) << ")";
      }
      result_.recovered = true;
      result_.decisions.push_back(s.str());
      if (static_cast<int>(est.status) > static_cast<int>(worstStatus)) worstStatus = est.status;
    }
    if (std::find(plan_.evalAnglesDeg.begin(), plan_.evalAnglesDeg.end(), beta) != plan_.evalAnglesDeg.end())
      result_.estimates[beta] = est.estimate;
    last = std::move(samples);
    last.f = est.estimate;  // the next angle meters from the full reconstruction
    previous = &last;
  }
  result_.status = toString(worstStatus);
  result_.rigTime = ours_.ledger.breakdown();
  if (options_.computeOracle) result_.oracleRigTime = oracle_.ledger.breakdown();
  result_.label = std::string(saturated_ ? "sat" : "std") + " n=" + std::to_string(rank_) + " k=" + std::to_string(pairs_);
  return result_;
}

}  // namespace

PlanResult runOurs(StudyRig& rig, const StudyPlan& plan, const OursOptions& options,
                   std::vector<ModelOrderCandidate>* modelOrder) {
  OursRun run(rig, plan, options);
  return run.run(modelOrder);
}

Score scorePlan(StudyRig& rig, const PlanResult& result) {
  const Eigen::MatrixXd weights = renderWeightsD65(rig.pairs());
  std::vector<Score> scores;
  for (const auto& [beta, estimate] : result.estimates)
    scores.push_back(scoreAngle(rig.view(beta), rig.truth(beta), estimate, weights));
  return meanScore(scores);
}

}  // namespace brrdf::study
