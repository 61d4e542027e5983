// strategies.cpp — FULL / CUSTOM (the steps as planned), and the PCA-steered family
// (PCA_STEERED: the paper; PCA_STEERED_METERED: the paper with OURS' metering; OURS), each with
// METERED brackets when the plan asks for them.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "brrdf/acquisition/adaptive.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "brrdf/core/metering.hpp"
#include "metered_brackets.hpp"
#include "ours.hpp"

namespace brrdf::acquisition {
namespace {

/// FULL and CUSTOM: the planned steps, nothing decided.
class PlannedSteps : public PlannedMeteredStrategy {
public:
  using PlannedMeteredStrategy::PlannedMeteredStrategy;
  FollowUp stepDone(const MeasuredStep& m) override {
    remember(m);
    return {};
  }
  std::vector<std::string> finish() override { return metering_.summary(); }
};

/// The PCA-steered family: every pair at the basis angles; the model and its pairs built after
/// the last of them (AdaptivePlanner); the chosen pairs at every other angle, reconstructed when
/// the angle's last step is done; an angle the model does not describe is measured fully.
class PcaSteered : public PlannedMeteredStrategy {
public:
  PcaSteered(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config)
      : PlannedMeteredStrategy(plan, pairs, config), planner_(plan, pairs),
        steeredMetering_(plan.strategy != Strategy::kPcaSteered) {}

  FollowUp stepDone(const MeasuredStep& m) override {
    FollowUp out;
    remember(m);
    const auto pair = static_cast<std::size_t>(m.step.pairIndex);
    if (m.step.basis) {
      planner_.addBasisImage(m.step.turntableDeg, pair, m.image, m.geometry.bins.bin);
      if (--plannedSteps_ == 0) buildModel(out);
      else if (m.lastAtAngle) guessFromBasisSoFar();
      return out;
    }
    if (!planner_.built()) return out;
    angleImages_[pair] = m.image;
    if (!m.lastAtAngle || fullyMeasured_.count(m.step.turntableDeg)) {
      if (m.lastAtAngle) angleImages_.clear();
      return out;
    }
    AdaptivePlanner::AngleResult r = planner_.reconstructAngle(m.step.turntableDeg, angleImages_, m.geometry.bins.bin);
    out.decisions = std::move(r.decisions);
    if (r.measureFully) {
      fullyMeasured_.insert(m.step.turntableDeg);
      std::vector<std::int32_t> rest;
      for (std::size_t p = 0; p < pairs_.size(); ++p)
        if (!angleImages_.count(p)) rest.push_back(static_cast<std::int32_t>(p));
      out.measureNext = stepsForAngle(m.step.turntableDeg, rest, plan_.bracket, 0);
      angleImages_.clear();
      return out;
    }
    AngleReconstruction rec;
    rec.pixels = std::move(r.pixels);
    rec.values = std::move(r.values);
    rec.measured.assign(pairs_.size(), false);
    for (const auto& [p, image] : angleImages_) rec.measured[p] = true;
    out.reconstruction = std::move(rec);
    angleImages_.clear();
    return out;
  }

  std::vector<std::string> finish() override { return metering_.summary(); }

  void saveState(StateWriter& out) const override { const_cast<PcaSteered*>(this)->visitState(out); }
  void loadState(StateReader& in) override { visitState(in); }
  template <class Archive>
  void visitState(Archive& a) {
    visitBase(a);
    a(planner_, angleImages_, fullyMeasured_, guess_);
  }

  std::vector<ExecStep> predictedLaterSteps() const override {
    if (planner_.built()) return {};
    if (!guess_.empty()) return steeredSteps(guess_);
    return steeredAnglesGuess(static_cast<std::size_t>(std::max(1u, plan_.pairsPerAngle)));
  }
  bool predictionsLearn() const override { return true; }

private:
  /// A steered step: a chosen pair at a non-basis angle (OURS and PCA_STEERED_METERED), not an
  /// angle being measured fully (metered to the same target; its costs are kept apart).
  bool steered(const ExecStep& step) const override {
    return steeredMetering_ && !step.basis && !fullyMeasured_.count(step.turntableDeg);
  }

  /// After a basis angle that is not the last: the pairs a model of the basis so far would
  /// steer with — the ETA's guess of the steered angles until the real model is built.
  void guessFromBasisSoFar() {
    guess_.clear();
    for (std::size_t p : planner_.previewPairs()) guess_.push_back(static_cast<std::int32_t>(p));
    std::sort(guess_.begin(), guess_.end());
  }

  void buildModel(FollowUp& out) {
    out.decisions = planner_.buildModel();
    store::PcaRecord pca;
    const std::size_t P = pairs_.size();
    pca.mean.assign(planner_.model().mean.data(), planner_.model().mean.data() + P);
    const Eigen::MatrixXd b = planner_.model().basis(planner_.rank());
    for (Eigen::Index c = 0; c < b.cols(); ++c)
      for (Eigen::Index r = 0; r < b.rows(); ++r) pca.basis.push_back(b(r, c));
    for (std::size_t c = 0; c < planner_.rank(); ++c)
      pca.eigenvalues.push_back(planner_.model().eigenvalues[static_cast<Eigen::Index>(c)]);
    for (std::size_t p : planner_.selectedPairs()) pca.selectedPairs.push_back(static_cast<std::int32_t>(p));
    out.pca = std::move(pca);
    std::vector<std::int32_t> chosen;
    for (std::size_t p : planner_.selectedPairs()) chosen.push_back(static_cast<std::int32_t>(p));
    std::sort(chosen.begin(), chosen.end());  // excitation-major: the illumination filter moves least
    out.measureLater = steeredSteps(chosen);
  }

  AdaptivePlanner planner_;
  bool steeredMetering_;
  std::map<std::size_t, PairImage> angleImages_;
  std::set<double> fullyMeasured_;
  std::vector<std::int32_t> guess_;  ///< guessFromBasisSoFar's pairs
};

}  // namespace

std::unique_ptr<AcquisitionStrategy> makeStrategy(const PlanSpec& plan, const PairSet& pairs, const EngineConfig& config) {
  if (plan.strategy == Strategy::kOurs) return makeOurs(plan, pairs, config);
  if (adaptiveStrategy(plan.strategy)) return std::make_unique<PcaSteered>(plan, pairs, config);
  return std::make_unique<PlannedSteps>(plan, pairs, config);
}

}  // namespace brrdf::acquisition
