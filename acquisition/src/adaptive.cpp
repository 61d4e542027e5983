// adaptive.cpp — basis model, pair selection and per-angle reconstruction for the adaptive plans.
#include "brrdf/acquisition/adaptive.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "brrdf/core/pair_selection.hpp"

namespace brrdf::acquisition {
namespace {

constexpr std::size_t kMaxSamplesPerAngle = 20000;  // bounds memory: P floats per sample
/// The fraction of an angle's sphere pixels a reconstruction must reach to be stored.
constexpr double kMinReconstructedFraction = 0.5;

std::string pairList(const PairSet& pairs, const std::vector<std::size_t>& chosen) {
  std::ostringstream s;
  for (std::size_t i = 0; i < chosen.size(); ++i)
    s << (i ? ", " : "") << "(" << pairs[chosen[i]].excitationNm << ", " << pairs[chosen[i]].emissionNm << ")";
  return s.str();
}

ReconstructionOptions paperOptions(std::size_t rank) {
  ReconstructionOptions options;
  options.regularized = false;
  options.rank = rank;
  return options;
}

}  // namespace

AdaptivePlanner::AdaptivePlanner(const PlanSpec& plan, const PairSet& pairs) : plan_(plan), pairs_(pairs) {}

void AdaptivePlanner::rebuildReconstructor() {
  reconstructor_ = std::make_unique<Reconstructor>(model_, saturation_, selected_, paperOptions(rank_));
}

void AdaptivePlanner::addBasisImage(double deg, std::size_t pair, const PairImage& image, std::span<const std::int32_t> bins) {
  BasisAngle& a = basis_[deg];
  if (a.pixels.empty()) {
    std::size_t valid = 0;
    for (std::int32_t b : bins) valid += b >= 0 ? 1 : 0;
    const std::size_t stride = std::max<std::size_t>(1, (valid + kMaxSamplesPerAngle - 1) / kMaxSamplesPerAngle);
    std::size_t seen = 0;
    for (std::size_t i = 0; i < bins.size(); ++i)
      if (bins[i] >= 0 && seen++ % stride == 0) a.pixels.push_back(static_cast<std::uint32_t>(i));
    a.f = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(a.pixels.size()), static_cast<Eigen::Index>(pairs_.size()));
    a.havePair.assign(pairs_.size(), false);
  }
  for (std::size_t s = 0; s < a.pixels.size(); ++s) {
    const std::uint32_t i = a.pixels[s];
    // A clipped or noise-floor pixel carries no usable value: the sample keeps 0 there and the
    // PCA sees it as such — rare at the basis brackets (they span the whole dynamic range).
    a.f(static_cast<Eigen::Index>(s), static_cast<Eigen::Index>(pair)) = std::isfinite(image.variance[i]) ? image.f[i] : 0.0f;
  }
  a.havePair[pair] = true;
}

AdaptivePlanner::AdaptivePlanner(const AdaptivePlanner& other)
    : plan_(other.plan_), pairs_(other.pairs_), basis_(other.basis_), saturation_(other.saturation_), model_(other.model_),
      rank_(other.rank_), selected_(other.selected_) {
  if (other.reconstructor_) rebuildReconstructor();
}

std::vector<std::size_t> AdaptivePlanner::previewPairs() const {
  AdaptivePlanner preview(*this);
  for (auto it = preview.basis_.begin(); it != preview.basis_.end();) {  // only complete angles
    const std::vector<bool>& have = it->second.havePair;
    it = std::all_of(have.begin(), have.end(), [](bool b) { return b; }) ? std::next(it) : preview.basis_.erase(it);
  }
  if (preview.basis_.empty()) return {};
  try {
    (void)preview.buildModel();
  } catch (const std::runtime_error&) {
    return {};  // too few samples so far
  }
  return preview.selected_;
}

std::vector<std::string> AdaptivePlanner::buildModel() {
  std::vector<std::string> decisions;
  const std::size_t P = pairs_.size();
  // The saturation's scale: the material's diffuse level, the median of every sample's mean
  // diagonal entry (the study's rule, docs/study.md).
  std::vector<double> diagonalMeans;
  const std::vector<std::size_t> diagonal = pairs_.diagonalIndices();
  for (const auto& [deg, a] : basis_) {
    for (std::size_t p = 0; p < P; ++p)
      if (!a.havePair[p]) throw std::runtime_error("basis angle " + std::to_string(deg) + "° lacks pair " + std::to_string(p));
    for (Eigen::Index s = 0; s < a.f.rows(); ++s) {
      double sum = 0;
      for (std::size_t d : diagonal) sum += a.f(s, static_cast<Eigen::Index>(d));
      diagonalMeans.push_back(sum / static_cast<double>(diagonal.size()));
    }
  }
  if (diagonalMeans.size() < 2 * P) {
    throw std::runtime_error("the basis angles gave " + std::to_string(diagonalMeans.size()) + " sphere samples for " +
                             std::to_string(P) + " pairs: too few for a PCA");
  }
  const double scale = saturationScaleFor(diagonalMeans);
  saturation_ = scale > 0 ? Saturation(scale) : Saturation::identity();
  CovarianceAccumulator acc(P);
  for (const auto& [deg, a] : basis_)
    for (Eigen::Index s = 0; s < a.f.rows(); ++s) acc.add(saturation_.forward(a.f.row(s).transpose().cast<double>()));
  model_ = computePca(acc);
  {
    std::ostringstream d;
    d << "basis: " << acc.sampleCount() << " samples from " << basis_.size() << " angles; saturation scale " << scale
      << " (median diagonal level); residual energy n=1…6:";
    for (std::size_t n = 1; n <= std::min<std::size_t>(6, P); ++n) d << " " << model_.residualEnergy(n);
    decisions.push_back(d.str());
  }

  // The paper: rank n = k, the unweighted P⁺.
  std::size_t k = std::max<std::size_t>(1, plan_.pairsPerAngle);
  rank_ = std::min(k, P);
  const ReconstructionOptions options = paperOptions(rank_);
  const Eigen::MatrixXd b = model_.basis(rank_);
  for (;; ++k) {
    const PairSelection selection = selectGreedyCondition(b, std::min(k, P));
    auto candidate = std::make_unique<Reconstructor>(model_, saturation_, selection.pairs, options);
    const ReconstructionDiagnostics& diag = candidate->diagnostics();
    std::ostringstream d;
    d << "paper: rank " << rank_ << ", " << toString(selection.method) << " pairs "
      << pairList(pairs_, selection.pairs) << ", cond(P) " << selection.conditionNumber << ", noise gain "
      << selection.noiseGain << " → " << toString(diag.status) << (diag.reason.empty() ? "" : " (" + diag.reason + ")");
    decisions.push_back(d.str());
    if (diag.status == ReconstructionStatus::kStable || k >= P) {
      if (diag.status != ReconstructionStatus::kStable)
        decisions.push_back("no stable design below all " + std::to_string(P) + " pairs: the other angles are measured fully");
      selected_ = selection.pairs;
      reconstructor_ = std::move(candidate);
      break;
    }
    decisions.push_back("unstable: measuring one more pair per angle rather than storing a garbage reconstruction");
  }
  basis_.clear();  // the samples are in the model now; free them
  return decisions;
}

AdaptivePlanner::AngleResult AdaptivePlanner::reconstructAngle(double deg, const std::map<std::size_t, PairImage>& images,
                                                               std::span<const std::int32_t> bins) const {
  AngleResult r;
  if (!reconstructor_) throw std::logic_error("reconstructAngle before buildModel");
  if (selected_.size() >= pairs_.size()) {
    r.measureFully = true;
    return r;
  }
  const std::size_t k = selected_.size();
  Eigen::VectorXd measured(static_cast<Eigen::Index>(k)), variances(static_cast<Eigen::Index>(k));
  std::vector<ReconstructedSample> samples;
  std::vector<std::uint32_t> pixels;
  for (std::size_t i = 0; i < bins.size(); ++i) {
    if (bins[i] < 0) continue;
    bool usable = true;
    std::size_t finite = 0;
    for (std::size_t j = 0; j < k; ++j) {
      const PairImage& im = images.at(selected_[j]);
      measured[static_cast<Eigen::Index>(j)] = im.f[i];
      // Data-domain variances: the Reconstructor carries them through the saturation itself.
      const double v = im.variance[i];
      variances[static_cast<Eigen::Index>(j)] = std::isfinite(v) ? v : std::numeric_limits<double>::infinity();
      finite += std::isfinite(v) ? 1 : 0;
      if (!std::isfinite(im.f[i])) usable = false;
    }
    if (!usable || finite < rank_) continue;  // too few usable pairs at this pixel: leave it unmeasured
    samples.push_back(reconstructor_->reconstruct(measured, variances));
    pixels.push_back(static_cast<std::uint32_t>(i));
  }
  // Never silent: an angle where too few of the sphere's pixels could be reconstructed (the
  // selected pairs below the noise floor or clipped there) has no result to store.
  std::size_t spherePixels = 0;
  for (std::int32_t b : bins) spherePixels += b >= 0 ? 1 : 0;
  if (static_cast<double>(samples.size()) < kMinReconstructedFraction * static_cast<double>(spherePixels)) {
    std::ostringstream d;
    d << "β " << deg << "°: insufficient coverage — " << samples.size() << " of " << spherePixels
      << " sphere pixels could be reconstructed from " << k << " pairs (a result needs "
      << kMinReconstructedFraction * 100 << " %) → measuring its other " << (pairs_.size() - k) << " pairs";
    r.decisions.push_back(d.str());
    r.measureFully = true;
    return r;
  }
  double chi2 = 0.0;
  const ReconstructionStatus status = reconstructor_->assessBatch(samples, &chi2);
  std::ostringstream d;
  d << "β " << deg << "°: " << samples.size() << " pixels reconstructed from " << k << " pairs, " << toString(status);
  if (reconstructor_->options().regularized) d << ", median χ²/dof " << chi2;
  if (status == ReconstructionStatus::kModelMismatch) {
    d << " → the basis does not describe this angle: measuring its other " << (pairs_.size() - k) << " pairs";
    r.decisions.push_back(d.str());
    r.measureFully = true;
    return r;
  }
  r.decisions.push_back(d.str());
  r.pixels = std::move(pixels);
  r.values.resize(static_cast<Eigen::Index>(samples.size()), static_cast<Eigen::Index>(pairs_.size()));
  for (std::size_t s = 0; s < samples.size(); ++s) r.values.row(static_cast<Eigen::Index>(s)) = samples[s].values.transpose().cast<float>();
  return r;
}

}  // namespace brrdf::acquisition
