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


// What the steered plan would score at a held-out basis angle with this model, estimated from
// the data alone. The reconstruction of the held-out angle from its k pairs is compared with
// that angle's own measurement over the pairs it did not use, so that the reference noise and
// the input noise are independent; both are known (the reference's variances, the posterior
// covariance for the inputs) and subtracted, leaving the model's own (transfer + truncation)
// error. To it comes the noise the steered measurement of the k pairs will have (variances
// (max(f, floor)/snr)²), carried through the posterior into the rendering. Per rendering
// channel value, split into highlight (> ½ the peak) and rest as scoreAngle splits.
Score predictSteeredScore(const AngleView& view, const AngleSamples& ref, const AngleReconstruction& est,
                          const PcaModel& model, const Saturation& domain, std::size_t n,
                          const std::vector<std::size_t>& chosen, const Eigen::MatrixXd& weights,
                          double steeredFloorF, double floorGeometric, double steeredSnr) {
  const Eigen::MatrixXd b = model.basis(n);
  const auto dim = b.rows();
  const auto k = static_cast<Eigen::Index>(chosen.size());
  const Eigen::Index rest = model.eigenvalues.size() - static_cast<Eigen::Index>(n);
  Eigen::VectorXd tau(dim);
  for (Eigen::Index r = 0; r < dim; ++r)
    tau[r] = rest > 0 ? (model.components.row(r).tail(rest).array().square() * model.eigenvalues.tail(rest).transpose().array()).sum() : 0.0;
  const Eigen::VectorXd priorPrecision =
      model.eigenvalues.head(static_cast<Eigen::Index>(n)).cwiseMax(model.eigenvalues[0] * 1e-14).cwiseInverse();
  Eigen::MatrixXd unmeasuredWeights = weights;
  Eigen::MatrixXd p(k, static_cast<Eigen::Index>(n));
  for (Eigen::Index j = 0; j < k; ++j) {
    const auto row = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
    unmeasuredWeights.row(row).setZero();
    p.row(j) = b.row(row);
  }
  const Eigen::MatrixXd rgbRef = (ref.f.cast<double>() * weights).array().colwise() * view.geometric.array();
  double peak = 0;
  for (Eigen::Index i = 0; i < rgbRef.rows(); ++i)
    if (ref.variance.row(i).allFinite()) peak = std::max(peak, rgbRef.row(i).maxCoeff());
  // Sums per region (0 rest, 1 highlight): observed MSE over unmeasured pairs, its reference
  // and input noise, the steered noise; and the count of channel values.
  double observed[2] = {0, 0}, refNoise[2] = {0, 0}, inNoise[2] = {0, 0}, steered[2] = {0, 0}, count[2] = {0, 0};
  Eigen::MatrixXd aIn(n, n), aSt(n, n);
  for (Eigen::Index i = 0; i < ref.f.rows(); ++i) {
    if (!ref.variance.row(i).allFinite()) continue;
    const double g = view.geometric[i];
    const Eigen::VectorXd x = est.estimate.row(i).transpose().cast<double>();
    const Eigen::VectorXd f = ref.f.row(i).transpose().cast<double>();
    const Eigen::VectorXd var = ref.variance.row(i).transpose().cast<double>();
    Eigen::VectorXd wIn(k), wSt(k);
    for (Eigen::Index j = 0; j < k; ++j) {
      const auto c = static_cast<Eigen::Index>(chosen[static_cast<std::size_t>(j)]);
      const double slope = domain.derivative(f[c]);
      const double floorF = steeredFloorF * floorGeometric / g;
      const double vSteered = std::pow(std::max(f[c], floorF) / steeredSnr, 2);
      wIn[j] = 1.0 / (slope * slope * var[c] + tau[c]);
      wSt[j] = 1.0 / (slope * slope * vSteered + tau[c]);
    }
    aIn.noalias() = p.transpose() * wIn.asDiagonal() * p;
    aSt.noalias() = p.transpose() * wSt.asDiagonal() * p;
    aIn.diagonal() += priorPrecision;
    aSt.diagonal() += priorPrecision;
    const Eigen::LLT<Eigen::MatrixXd> inLlt(aIn), stLlt(aSt);
    // Data-domain error per saturated-domain error: 1/sat'(x̂) per entry.
    Eigen::VectorXd jacobian(dim);
    for (Eigen::Index r = 0; r < dim; ++r) jacobian[r] = 1.0 / domain.derivative(x[r]);
    const Eigen::MatrixXd uUnmeasured = b.transpose() * (jacobian.asDiagonal() * unmeasuredWeights);
    const Eigen::MatrixXd uAll = b.transpose() * (jacobian.asDiagonal() * weights);
    const Eigen::RowVector3d diff = (x - f).transpose() * unmeasuredWeights * g;
    const Eigen::RowVector3d refVar = var.transpose() * unmeasuredWeights.cwiseAbs2() * (g * g);
    for (int c = 0; c < 3; ++c) {
      const int region = rgbRef(i, c) > 0.5 * peak ? 1 : 0;
      observed[region] += diff[c] * diff[c];
      refNoise[region] += refVar[c];
      inNoise[region] += g * g * uUnmeasured.col(c).dot(inLlt.solve(uUnmeasured.col(c)));
      steered[region] += g * g * uAll.col(c).dot(stLlt.solve(uAll.col(c)));
      count[region] += 1;
    }
  }
  Score score;
  double psnr[2];
  for (int r = 0; r < 2; ++r) {
    if (count[r] == 0) {
      psnr[r] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const double modelError = std::max(observed[r] - refNoise[r] - inNoise[r], 0.0);
    psnr[r] = 10.0 * std::log10(peak * peak / ((modelError + steered[r]) / count[r]));
  }
  score.psnrRestDb = psnr[0];
  score.psnrHighlightDb = psnr[1];
  return score;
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
  // The noise floors in sr⁻¹, both from the material's diffuse level (0 before it is known).
  double basisFloorF() const { return options_.metering.floorFraction * diffuseLevel_; }
  double steeredFloorF() const { return options_.metering.steeredFloorFraction * diffuseLevel_; }

  // What a measurement of `pair` at `beta` must meet: the basis target at basis angles and on a
  // full recovery measurement, the steered one for the k pairs elsewhere (or when asked).
  MeteringTarget targetFor(double beta, std::size_t pair) {
    return targetFor(beta, pair, !(isBasis(plan_, beta) || fullAngle_));
  }
  MeteringTarget targetFor(double beta, std::size_t pair, bool steered) {
    MeteringTarget t;
    t.snr = steered && diffuseLevel_ > 0.0 ? options_.metering.steeredSnr : options_.metering.snr;
    t.headroom = options_.metering.headroom;
    t.darkRateDnPerS = rig_.darkRateDnPerS();
    t.readoutS = rig_.config().sensor.readoutS;
    t.floorRateDnPerS = (steered ? steeredFloorF() : basisFloorF()) * rig_.calibration(pair) *
                        rig_.view(beta).medianGeometric;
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
      oracle_.frames(oracleBracket(rig_.trueRate(beta, p), exact));
    }
    double cost = 0;
    for (double t : taken) cost += t * 1e-6 + rig_.config().sensor.readoutS;
    lastCostS_ = cost;
    return taken;
  }

  // The oracle: the same requirement met from the true rates — the cheapest set of exposures on
  // a fine ladder (2^¼ steps), then repeats of a frame where one frame's well cannot reach the
  // SNR, exactly as the closed loop does but without probes, margins or prediction errors.
  std::vector<double> oracleBracket(const Eigen::VectorXf& rate, const MeteringTarget& target) const {
    const Bracket b = meterBracket(std::span<const float>(rate.data(), static_cast<std::size_t>(rate.size())),
                                   oracleLadder_, rig_.noise(), target);
    std::vector<double> taken = b.exposuresUs;
    const SensorNoiseModel& noise = rig_.noise();
    for (int round = 0; round < 4; ++round) {
      std::vector<float> shortRates;
      std::vector<double> ratios;
      for (Eigen::Index i = 0; i < rate.size(); ++i) {
        const double r = std::max(double{rate[i]}, 0.0);
        const double need = std::max(r, target.floorRateDnPerS) / target.snr;
        const double var = predictedMergedVariance(r, taken, noise, target.darkRateDnPerS);
        if (!(var > need * need * 1.1025)) continue;  // the closed loop's 5 % in σ
        shortRates.push_back(static_cast<float>(r));
        ratios.push_back(var / (need * need));
      }
      const std::vector<double> add = repeatFrames(shortRates, ratios, taken, target, noise);
      if (add.empty()) break;
      taken.insert(taken.end(), add.begin(), add.end());
    }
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
  bool fullAngle_ = false;
  double basisHours_ = 0.0;  // measuring a non-basis angle fully (recovery): the basis SNR
  double diffuseLevel_ = 0.0;  // sr⁻¹: sets the noise floors
  std::map<double, AngleSamples> basisSamples_;
  std::map<double, CovarianceAccumulator> accumulators_[2];  // per basis angle: standard, saturated
  std::optional<Saturation> saturationScale_;                // the saturated domain's
  bool saturated_ = true;                                    // the chosen domain
  std::optional<Saturation> saturation_;
  std::size_t rank_ = 0, pairs_ = 0;
  PlanResult result_;
};

constexpr std::size_t kDenoiseRank = 12;

void OursRun::chooseModelOrder(std::vector<ModelOrderCandidate>* modelOrder) {
  if (options_.fixedRank > 0) {
    rank_ = options_.fixedRank;
    pairs_ = std::max(options_.fixedPairs, options_.fixedRank);
    saturated_ = options_.saturated;
    result_.decisions.push_back("model order fixed: n = " + std::to_string(rank_) + ", k = " + std::to_string(pairs_) +
                                ", " + (saturated_ ? "saturated" : "standard") + " PCA");
    return;
  }
  // Evidence only from held-out angles that lie between other basis angles: the plan
  // interpolates between its basis angles, and extrapolating hold-outs (the first and last
  // angle) would judge a task the plan never asks of the basis — a 2-angle basis at the far
  // ends predicts them badly and would push the choice to a wrong model. With no interior
  // angle there is no evidence of angle transfer at all: each basis angle is then
  // reconstructed from its k pairs with the basis of all of them (in-sample: it tells k and n,
  // not how the basis transfers), and the plan says so.
  std::vector<double> heldOutAngles;
  const double lo = plan_.basisAnglesDeg.front(), hi = plan_.basisAnglesDeg.back();
  for (double b : plan_.basisAnglesDeg)
    if (b > lo && b < hi) heldOutAngles.push_back(b);
  const bool interpolating = !heldOutAngles.empty();
  if (!interpolating) {
    heldOutAngles = plan_.basisAnglesDeg;
    result_.flagged = true;
  }
  std::vector<ModelOrderCandidate> candidates;
  const std::size_t otherAngles = plan_.anglesDeg.size() - plan_.basisAnglesDeg.size();
  const double basisHours = ours_.ledger.totalS() / 3600.0;
  std::vector<bool> domains;
  if (options_.searchDomain) domains = {false, true};
  else domains = {options_.saturated};
  for (const bool saturated : domains) {
    const Saturation domain = saturated ? *saturationScale_ : Saturation::identity();
    for (const double heldOut : heldOutAngles) {
      CovarianceAccumulator others(rig_.pairs().size());
      for (const auto& [beta, acc] : accumulators_[saturated ? 1 : 0])
        if (beta != heldOut || !interpolating) others.merge(acc);
      if (others.sampleCount() < 2) continue;
      const PcaModel model = computePca(others);
      // The held-out angle's own measurement, denoised: projected on the first kDenoiseRank
      // components of the basis of all angles. Its noise spreads over 170 dimensions and
      // this keeps kDenoiseRank/170 of it (and of any merge bias outside them), while the
      // signal — of a rank the search never exceeds — stays: without it, the reference's
      // noise caps every candidate's score and biases the choice.
      AngleSamples samples = basisSamples_.at(heldOut);
      {
        CovarianceAccumulator all(rig_.pairs().size());
        for (const auto& [beta, acc] : accumulators_[saturated ? 1 : 0]) all.merge(acc);
        const PcaModel full = computePca(all);
        const Eigen::MatrixXd top = full.basis(std::min<std::size_t>(kDenoiseRank, full.dimension()));
        for (Eigen::Index i = 0; i < samples.f.rows(); ++i) {
          const Eigen::VectorXd x = domain.forward(samples.f.row(i).transpose().cast<double>()) - full.mean;
          samples.f.row(i) = domain.inverse(full.mean + top * (top.transpose() * x)).transpose().cast<float>();
        }
        samples.variance *= static_cast<float>(static_cast<double>(kDenoiseRank) / static_cast<double>(rig_.pairs().size()));
      }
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
          // Predicted from the held-out angle's own measurement (the study's truth is not
          // available to a real plan): model error + the steered measurement's noise.
          c.score = predictSteeredScore(rig_.view(heldOut), samples, est, model, domain, n, sel.pairs, weights_,
                                        steeredFloorF(), rig_.view(heldOut).medianGeometric,
                                        options_.metering.steeredSnr);
          c.estimatedRigHours = basisHours + static_cast<double>(otherAngles) * sel.costS / 3600.0;
          candidates.push_back(c);
        }
    }
  }
  if (candidates.empty()) {
    rank_ = std::min<std::size_t>(2, options_.maxRank);
    pairs_ = rank_ + 3;
    saturated_ = options_.saturated;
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
  // The domain first: the saturated PCA only when its best model beats the standard one's by
  // more than 1 dB on the worse of the two margins (the simpler model otherwise).
  double domainMargin[2] = {-1e300, -1e300};
  for (const auto& [key, w] : worst)
    domainMargin[std::get<2>(key) ? 1 : 0] =
        std::max(domainMargin[std::get<2>(key) ? 1 : 0], std::min(w.rest - restTarget, w.highlight - highlightTarget));
  const bool saturatedDomain =
      options_.searchDomain ? domainMargin[1] > domainMargin[0] + 1.0 : options_.saturated;
  auto meets = [&](const Worst& w) { return w.rest >= restTarget && w.highlight >= highlightTarget; };
  // The cheapest plan that meets it; among equally cheap ones (1 %) the smaller n, then the
  // standard PCA (the simpler model).
  std::optional<Key> best;
  for (const auto& [key, w] : worst) {
    if (!meets(w) || std::get<2>(key) != saturatedDomain) continue;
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
  const bool met = best.has_value();
  if (!met) {  // no model meets both at once: the best compromise, and say so
    double bestMargin = -1e300;
    for (const auto& [key, w] : worst) {
      if (std::get<2>(key) != saturatedDomain) continue;
      const double margin = std::min(w.rest - restTarget, w.highlight - highlightTarget);
      if (margin > bestMargin) {
        bestMargin = margin;
        best = key;
      }
    }
    result_.flagged = true;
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
  s << (interpolating ? "" : " (in-sample: no interior basis angle, so no evidence of angle transfer)") << ": " << (saturated_ ? "saturated" : "standard")
    << " PCA, n = " << rank_ << ", k = " << pairs_ << " (worst held-out PSNR rest " << w.rest << " dB, highlight "
    << w.highlight << " dB; target " << restTarget << " / " << highlightTarget << " dB";
  if (restTarget < options_.targetRestDb || highlightTarget < options_.targetHighlightDb)
    s << ", lowered from " << options_.targetRestDb << " / " << options_.targetHighlightDb
      << " dB to 1 dB below the best the held-out measurement can show";
  s << (met ? "" : "; NO model meets both targets: best compromise taken") << ")";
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
    diffuseLevel_ = 0.0;
    measure(first, ref, Eigen::VectorXf(), probe);
    std::vector<double> f(probe.f.col(static_cast<Eigen::Index>(ref)).data(),
                          probe.f.col(static_cast<Eigen::Index>(ref)).data() + probe.f.rows());
    diffuseLevel_ = std::max(median(f), 1e-12);
    std::ostringstream s;
    s << "reference 560/560 nm at " << first << "°: diffuse level " << median(f) << " sr⁻¹; noise floor "
      << basisFloorF() << " sr⁻¹ at SNR " << options_.metering.snr;
    result_.decisions.push_back(s.str());
  }

  // 1. The basis angles, every pair, metered (no prediction: a probe frame each).
  // At the first angle the diagonal pairs go first: the brightest of them sets the material's
  // diffuse level, and with it the noise floor of every later measurement (the 560 nm shot
  // alone would put the floor of a red paint, dark at 560 nm, far too low and cost hours).
  std::vector<std::size_t> firstOrder = pairs.diagonalIndices();
  for (std::size_t p : pairs.offDiagonalIndices()) firstOrder.push_back(p);
  for (double beta : plan_.basisAnglesDeg) {
    moveTo(beta);
    AngleSamples samples = rig_.emptySamples(beta);
    const bool firstAngle = beta == first;
    const std::vector<std::size_t> order = firstAngle ? firstOrder : allPairs(pairs);
    for (std::size_t i = 0; i < order.size(); ++i) {
      const std::size_t p = order[i];
      measure(beta, p, Eigen::VectorXf(), samples);
      pairCostS_[static_cast<Eigen::Index>(p)] += lastCostS_ / static_cast<double>(plan_.basisAnglesDeg.size());
      if (firstAngle && i + 1 == pairs.diagonalIndices().size()) {
        double level = 0;
        for (std::size_t d : pairs.diagonalIndices()) {
          const auto col = samples.f.col(static_cast<Eigen::Index>(d));
          level = std::max(level, median(std::vector<double>(col.data(), col.data() + col.size())));
        }
        diffuseLevel_ = level;
        std::ostringstream s;
        s << "diffuse level (brightest diagonal pair, median over the sphere) " << level << " sr⁻¹: noise floor "
          << basisFloorF() << " sr⁻¹ at the basis angles, " << steeredFloorF() << " sr⁻¹ for the steered pairs";
        result_.decisions.push_back(s.str());
      }
    }
    basisSamples_.emplace(beta, std::move(samples));
  }
  {
    std::vector<std::size_t> order = allPairs(pairs);
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return pairCostS_[static_cast<Eigen::Index>(a)] > pairCostS_[static_cast<Eigen::Index>(b)];
    });
    std::ostringstream s;
    s << "basis angles measured: " << ours_.ledger.totalS() / 3600.0 << " h rig time ("
      << ours_.ledger.breakdown().exposureS / 3600.0 << " h exposing); mean metered bracket per pair "
      << pairCostS_.mean() << " s (paper: " << fixedBracket(ExposureLadder::paper(), targetFor(first, 0)).costS
      << " s); dearest pairs";
    for (std::size_t i = 0; i < 5; ++i)
      s << " " << pairs[order[i]].excitationNm << "/" << pairs[order[i]].emissionNm << " ("
        << pairCostS_[static_cast<Eigen::Index>(order[i])] << " s)";
    result_.decisions.push_back(s.str());
  }
  basisHours_ = ours_.ledger.totalS() / 3600.0;
  // What each pair will cost at the steered angles: its bracket metered for the steered target
  // from the basis measurements (mean over the basis angles), plus a filter settle at least.
  pairCostS_.setZero();
  for (const auto& [beta, samples] : basisSamples_) {
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const MeteringTarget t = targetFor(beta, p, true);
      const Eigen::VectorXf rate = predict(beta, p, samples);
      const Bracket b = meterBracket(std::span<const float>(rate.data(), static_cast<std::size_t>(rate.size())),
                                     ExposureLadder::paper(), rig_.noise(), t);
      pairCostS_[static_cast<Eigen::Index>(p)] += b.costS / static_cast<double>(basisSamples_.size());
    }
  }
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
    {
      result_.estimates[beta] = est.estimate;
      result_.measured[beta] = samples;
    }
    last = std::move(samples);
    last.f = est.estimate;  // the next angle meters from the full reconstruction
    previous = &last;
  }
  {
    std::ostringstream s;
    s << "steered angles: " << ours_.ledger.totalS() / 3600.0 - basisHours_ << " h rig time";
    result_.decisions.push_back(s.str());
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

PlanResult runOnEngine(StudyRig& rig, const StudyPlan& plan, int strategyValue, std::size_t k) {
  namespace acq = brrdf::acquisition;
  if (rig.conditions().angleErrorDeg != 0.0)
    throw std::invalid_argument("runOnEngine: the in-process rig stands where it is told (no angle error)");
  const auto strategy = static_cast<acq::Strategy>(strategyValue);
  acq::PlanSpec spec;
  spec.strategy = strategy;
  spec.turntableDeg = plan.anglesDeg;
  spec.basisDeg = plan.basisAnglesDeg;
  spec.pairsPerAngle = static_cast<unsigned>(k);
  spec.bracket = strategy == acq::Strategy::kPcaSteered ? acq::paperFixedBracket() : acq::defaultMeteredBracket();
  acq::EngineConfig engine = engineConfigFor(rig.config(), halRigConfigFor(rig.material(), rig.config()));
  engine.calibration = [&rig](std::size_t pair) { return rig.calibration(pair); };

  PlanResult r;
  r.strategy = strategy == acq::Strategy::kOurs ? "engine-ours"
               : strategy == acq::Strategy::kPcaSteered ? "engine-paper" : "engine-paper-metered";
  r.label = k > 0 ? "k=" + std::to_string(k) : "from the data";
  std::map<double, std::unordered_map<std::uint32_t, Eigen::Index>> rowOf;
  for (double beta : plan.evalAnglesDeg) {
    const AngleView& v = rig.view(beta);
    r.estimates[beta] = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(v.pixels.size()), static_cast<Eigen::Index>(rig.pairs().size()));
    for (std::size_t i = 0; i < v.pixels.size(); ++i) rowOf[beta][v.pixels[i]] = static_cast<Eigen::Index>(i);
  }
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
        if (!rec.measured[p]) est->second(row->second, static_cast<Eigen::Index>(p)) = rec.values(static_cast<Eigen::Index>(s), static_cast<Eigen::Index>(p));
    }
  };
  static std::atomic<int> counter{0};
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-study-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".h5");
  const InProcessCapture c = captureInProcess(rig.material(), rig.config(), rig.conditions().seed, engine, spec, file, listener);
  std::error_code ec;
  std::filesystem::remove(file, ec);
  if (c.result.outcome != acq::RunOutcome::kDone) throw std::runtime_error("runOnEngine: " + c.result.reason);
  r.decisions = c.decisions;
  // The engine's rig clock gives one total; exposure, readout and darks from its frames.
  r.rigTime.motionS = c.rigTimeS;
  r.status = "stable";
  for (const std::string& d : c.decisions) {
    if (d.find("measured fully") != std::string::npos || d.find("→") != std::string::npos) r.flagged = true;
    if (d.find("added to the basis") != std::string::npos || d.find("pixels reconstructed") != std::string::npos) r.recovered = r.flagged;
  }
  r.pairsPerAngle = k;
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
