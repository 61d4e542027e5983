// study_rig.cpp — one material on the virtual rig: views, truth, frames, merges, calibration,
// metered capture, and the per-angle score.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/metrics.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/sim/sensor.hpp"
#include "study.hpp"

namespace brrdf::study {

namespace {
constexpr float kInfF = std::numeric_limits<float>::infinity();
}  // namespace

StudyRig::StudyRig(const sim::Material& material, const StudyConditions& conditions)
    : material_(material), conditions_(conditions) {
  sim::SimRigConfig config = sim::SimRigConfig::defaults().withResolution(conditions.widthPx, conditions.heightPx);
  config.electronsPerSPerUnit *= conditions.photonScale;
  if (conditions.readNoiseDn >= 0.0) config.sensor.readNoiseDn = conditions.readNoiseDn;
  if (conditions.filterLeakage >= 0.0) {
    config.illuminationFilter.leakage = conditions.filterLeakage;
    config.detectionFilter.leakage = conditions.filterLeakage;
  }
  config.validate();
  config_ = config;
  noise_ = config_.sensor.noiseModel();
  renderer_ = std::make_unique<sim::Renderer>(config_, material_, conditions.seed);
  const sim::GroundTruth truth(material_, pairs_, renderer_->bandSet(pairs_));
  normalisation_ = truth.normalisation();
}

double StudyRig::calibration(std::size_t pair) const {
  return config_.electronsPerSPerUnit * normalisation_[static_cast<Eigen::Index>(pair)] *
         config_.sensor.conversionGainDnPerElectron;
}

double StudyRig::darkRateDnPerS() const {
  return config_.sensor.darkCurrentEPerS * config_.sensor.conversionGainDnPerElectron;
}

const AngleView& StudyRig::view(double betaDeg) {
  if (auto it = views_.find(betaDeg); it != views_.end()) return it->second;
  // The pipeline's geometry: the commanded angle (an angle error is the rig's, not the model's).
  RigGeometry rig = config_.geometry;
  rig.betaDeg = betaDeg;
  const SphereView sphere = computeSphereView(rig);
  const std::vector<float> factor = computeGeometricFactor(rig, sphere);
  AngleView v;
  v.betaDeg = betaDeg;
  std::vector<double> geometric;
  for (std::size_t i = 0; i < factor.size(); ++i) {
    if (!(factor[i] > 0)) continue;
    v.pixels.push_back(static_cast<std::uint32_t>(i));
    geometric.push_back(factor[i]);
  }
  if (v.pixels.empty()) throw std::runtime_error("study: no sphere pixel at β = " + std::to_string(betaDeg));
  v.geometric = Eigen::Map<const Eigen::VectorXd>(geometric.data(), static_cast<Eigen::Index>(geometric.size()));
  const auto mid = geometric.begin() + static_cast<std::ptrdiff_t>(geometric.size() / 2);
  std::nth_element(geometric.begin(), mid, geometric.end());
  v.medianGeometric = *mid;
  return views_.emplace(betaDeg, std::move(v)).first->second;
}

sim::FrameState StudyRig::stateFor(double betaDeg, std::size_t pair, double exposureUs) const {
  const WavelengthPair& p = pairs_[pair];
  sim::FrameState s;
  s.betaDeg = betaDeg + conditions_.angleErrorDeg;
  s.wheelSlot = config_.slotForExcitation(p.excitationNm);
  if (s.wheelSlot < 0)
    throw std::runtime_error("study: no excitation at " + std::to_string(p.excitationNm) + " nm");
  s.illuminationNm = s.wheelSlot == config_.wheel.openSlot ? p.excitationNm : config_.illuminationFilter.minNm;
  s.detectionNm = p.emissionNm;
  s.exposureUs = exposureUs;
  return s;
}

Eigen::VectorXf StudyRig::trueRate(double betaDeg, std::size_t pair) {
  const AngleView& v = view(betaDeg);
  const std::vector<float> rate = renderer_->signalRate(stateFor(betaDeg, pair, 1.0));
  Eigen::VectorXf out(static_cast<Eigen::Index>(v.pixels.size()));
  const auto k = static_cast<float>(config_.sensor.conversionGainDnPerElectron);
  for (std::size_t i = 0; i < v.pixels.size(); ++i) out[static_cast<Eigen::Index>(i)] = rate[v.pixels[i]] * k;
  return out;
}

const Eigen::MatrixXf& StudyRig::truth(double betaDeg) {
  if (const auto it = truths_.find(betaDeg); it != truths_.end()) return it->second;
  const AngleView& v = view(betaDeg);
  Eigen::MatrixXf t(static_cast<Eigen::Index>(v.pixels.size()), static_cast<Eigen::Index>(pairs_.size()));
  // The truth is what the pipeline should report at the commanded angle.
  const double saved = conditions_.angleErrorDeg;
  conditions_.angleErrorDeg = 0.0;
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    const Eigen::VectorXf rate = trueRate(betaDeg, p);
    t.col(static_cast<Eigen::Index>(p)) =
        (rate.cast<double>().array() / (v.geometric.array() * calibration(p))).cast<float>();
  }
  conditions_.angleErrorDeg = saved;
  return truths_.emplace(betaDeg, std::move(t)).first->second;
}

AngleSamples StudyRig::emptySamples(double betaDeg) {
  const AngleView& v = view(betaDeg);
  AngleSamples s;
  s.betaDeg = betaDeg;
  s.f = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(v.pixels.size()), static_cast<Eigen::Index>(pairs_.size()));
  s.variance = Eigen::MatrixXf::Constant(s.f.rows(), s.f.cols(), kInfF);
  s.measured.assign(pairs_.size(), false);
  return s;
}

const std::vector<std::uint16_t>& StudyRig::dark(double exposureUs) {
  if (auto it = darks_.find(exposureUs); it != darks_.end()) return it->second;
  const std::size_t n = static_cast<std::size_t>(config_.sensor.widthPx) * static_cast<std::size_t>(config_.sensor.heightPx);
  const std::vector<float> zero(n, 0.0f);
  std::vector<std::uint16_t> frame(n);
  sim::exposeFrame(zero, exposureUs * 1e-6, config_.sensor, conditions_.seed, frameIndex_++, frame);
  return darks_.emplace(exposureUs, std::move(frame)).first->second;
}

std::size_t StudyRig::capture(double betaDeg, std::size_t pair, const std::vector<double>& exposuresUs,
                              AngleSamples& out) {
  const AngleView& v = view(betaDeg);
  const std::vector<float> rate = renderer_->signalRate(stateFor(betaDeg, pair, 1.0));
  HdrMerger merger(config_.sensor.widthPx, config_.sensor.heightPx, noise_);
  std::vector<std::uint16_t> frame(rate.size());
  for (const double t : exposuresUs) {
    const std::vector<std::uint16_t>& d = dark(t);
    sim::exposeFrame(rate, t * 1e-6, config_.sensor, conditions_.seed, frameIndex_++, frame);
    merger.add(frame, d, t);
  }
  const HdrImage hdr = merger.result();
  const double scale = calibration(pair);
  const auto col = static_cast<Eigen::Index>(pair);
  for (std::size_t i = 0; i < v.pixels.size(); ++i) {
    const std::uint32_t px = v.pixels[i];
    const double denom = scale * v.geometric[static_cast<Eigen::Index>(i)];
    const auto row = static_cast<Eigen::Index>(i);
    if (hdr.flags[px] & kHdrClipped) {
      out.f(row, col) = static_cast<float>(hdr.radianceDnPerS[px] / denom);
      out.variance(row, col) = kInfF;
    } else {
      out.f(row, col) = static_cast<float>(hdr.radianceDnPerS[px] / denom);
      out.variance(row, col) = static_cast<float>(hdr.varianceDn2PerS2[px] / (denom * denom));
    }
  }
  out.measured[pair] = true;
  return exposuresUs.size();
}

std::vector<double> StudyRig::captureMetered(double betaDeg, std::size_t pair, const Eigen::VectorXf& predictedRate,
                                             const MeteringTarget& target, AngleSamples& out) {
  const AngleView& v = view(betaDeg);
  const ExposureLadder ladder = ExposureLadder::paper();
  const double scale = calibration(pair);
  const auto col = static_cast<Eigen::Index>(pair);
  std::vector<double> taken;
  Eigen::VectorXf rates = predictedRate;
  if (rates.size() == 0) {
    taken.push_back(16000.0);  // a probe frame: 16 ms shows the highlight of any material here
  } else {
    const Bracket b = meterBracket(std::span<const float>(rates.data(), static_cast<std::size_t>(rates.size())),
                                   ladder, noise_, target);
    taken = b.exposuresUs;
  }
  capture(betaDeg, pair, taken, out);
  std::vector<float> rate(v.pixels.size()), variance(v.pixels.size());
  for (int round = 0; round < 4; ++round) {
    // What the merge says each pixel's rate is (clipped: variance +inf), for the closed loop.
    for (std::size_t i = 0; i < v.pixels.size(); ++i) {
      const auto row = static_cast<Eigen::Index>(i);
      const double denom = scale * v.geometric[row];
      rate[i] = static_cast<float>(double{out.f(row, col)} * denom);
      variance[i] = static_cast<float>(double{out.variance(row, col)} * denom * denom);
    }
    const std::vector<double> added = closedLoopExposures(rate, variance, taken, ladder, noise_, target);
    if (added.empty()) break;  // on target, or out of reach (cap, full well): best effort taken
    taken.insert(taken.end(), added.begin(), added.end());
    std::sort(taken.begin(), taken.end());
    capture(betaDeg, pair, taken, out);  // re-merge everything taken (the frames are re-exposed identically)
  }
  return taken;
}

// --- scoring ---------------------------------------------------------------------------------

Score scoreAngle(const AngleView& view, const Eigen::MatrixXf& truth, const Eigen::MatrixXf& estimate,
                 const Eigen::MatrixXd& renderWeights) {
  if (truth.rows() != estimate.rows() || truth.cols() != estimate.cols())
    throw std::invalid_argument("score: estimate and truth differ in size");
  Score s;
  const Eigen::MatrixXd t = truth.cast<double>(), e = estimate.cast<double>();
  s.residual = (t - e).squaredNorm() / t.squaredNorm();
  // Renderings under D65, lit by the rig's light (cosθi · falloff).
  const Eigen::MatrixXd rgbT = (t * renderWeights).array().colwise() * view.geometric.array();
  const Eigen::MatrixXd rgbE = (e * renderWeights).array().colwise() * view.geometric.array();
  std::vector<float> refV, estV;
  refV.reserve(static_cast<std::size_t>(rgbT.size()));
  estV.reserve(static_cast<std::size_t>(rgbT.size()));
  const Eigen::Matrix3d& toXyz = linearSrgbToXyzMatrix();
  double deltaE = 0;
  for (Eigen::Index i = 0; i < rgbT.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      refV.push_back(static_cast<float>(rgbT(i, c)));
      estV.push_back(static_cast<float>(rgbE(i, c)));
    }
    const Eigen::Vector3d labT = xyzToLab(toXyz * rgbT.row(i).transpose(), srgbWhiteXyz());
    const Eigen::Vector3d labE = xyzToLab(toXyz * rgbE.row(i).transpose(), srgbWhiteXyz());
    deltaE += ciede2000(labT, labE);
  }
  s.deltaE = deltaE / static_cast<double>(rgbT.rows());
  const std::vector<std::uint8_t> mask(refV.size(), 1);
  const HighlightPsnr split = psnrHighlightSplit(refV, estV, mask, 0.5);
  s.psnrHighlightDb = split.highlightDb;
  s.psnrRestDb = split.restDb;
  return s;
}

HighlightPsnr displayPsnr(const AngleView& view, const Eigen::MatrixXf& reference, const Eigen::MatrixXf& estimate,
                          const Eigen::MatrixXd& renderWeights) {
  if (reference.rows() != estimate.rows() || reference.cols() != estimate.cols())
    throw std::invalid_argument("score: estimate and reference differ in size");
  const Eigen::MatrixXd rgbR = (reference.cast<double>() * renderWeights).array().colwise() * view.geometric.array();
  const Eigen::MatrixXd rgbE =
      (estimate.unaryExpr([](float v) { return std::isfinite(v) ? v : 0.0f; }).cast<double>() * renderWeights).array().colwise() *
      view.geometric.array();
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(rgbR.size()));
  double peak = 0.0;
  for (Eigen::Index i = 0; i < rgbR.rows(); ++i) {
    const bool finite = reference.row(i).allFinite();
    for (Eigen::Index c = 0; c < 3; ++c) mask[static_cast<std::size_t>(3 * i + c)] = finite ? 1 : 0;
    if (finite) peak = std::max(peak, rgbR.row(i).maxCoeff());
  }
  if (!(peak > 0.0)) throw std::invalid_argument("score: the reference has no finite row that renders");
  const auto display = [peak](double linear) { return static_cast<float>(std::clamp(encodeSrgb(std::max(linear, 0.0) / peak), 0.0, 1.0)); };
  std::vector<float> refV(mask.size(), 0.0f), estV(mask.size(), 0.0f);
  for (Eigen::Index i = 0; i < rgbR.rows(); ++i)
    for (Eigen::Index c = 0; c < 3; ++c) {
      const auto k = static_cast<std::size_t>(3 * i + c);
      if (!mask[k]) continue;
      refV[k] = display(rgbR(i, c));
      estV[k] = display(rgbE(i, c));
    }
  return psnrHighlightSplit(refV, estV, mask, encodeSrgb(0.5));
}

const std::vector<std::int32_t>& StudyRig::bins(double betaDeg, int resolution) {
  const auto key = std::make_pair(betaDeg, resolution);
  if (auto it = bins_.find(key); it != bins_.end()) return it->second;
  return bins_.emplace(key, binsOfView(config_.geometry, view(betaDeg), resolution)).first->second;
}

std::vector<std::int32_t> binsOfView(const RigGeometry& rig, const AngleView& view, int resolution) {
  RigGeometry at = rig;
  at.betaDeg = view.betaDeg;
  const BinIndexImage image = computeBinIndexImage(at, AngularBinning(resolution));
  std::vector<std::int32_t> bins;
  bins.reserve(view.pixels.size());
  for (const std::uint32_t pixel : view.pixels) bins.push_back(image.bin.at(pixel));
  return bins;
}

HighlightPsnr binnedPsnr(const std::vector<std::int32_t>& bins, const Eigen::MatrixXf& reference,
                         const Eigen::MatrixXf& estimate) {
  if (reference.rows() != estimate.rows() || reference.cols() != estimate.cols() ||
      static_cast<Eigen::Index>(bins.size()) != reference.rows())
    throw std::invalid_argument("binned score: estimate, reference and bins differ in size");
  struct Sums {
    double reference = 0.0, estimate = 0.0;
    std::uint32_t count = 0;
  };
  std::vector<float> refV, estV;
  for (Eigen::Index p = 0; p < reference.cols(); ++p) {
    std::map<std::int32_t, Sums> perBin;
    for (Eigen::Index i = 0; i < reference.rows(); ++i) {
      const float r = reference(i, p), e = estimate(i, p);
      const std::int32_t b = bins[static_cast<std::size_t>(i)];
      if (b < 0 || !std::isfinite(r) || !std::isfinite(e)) continue;
      Sums& s = perBin[b];
      s.reference += r, s.estimate += e, ++s.count;
    }
    for (const auto& [bin, s] : perBin) {
      refV.push_back(static_cast<float>(s.reference / s.count));
      estV.push_back(static_cast<float>(s.estimate / s.count));
    }
  }
  if (refV.empty()) throw std::invalid_argument("binned score: no bin holds both the reference and the estimate");
  const std::vector<std::uint8_t> mask(refV.size(), 1);
  return psnrHighlightSplit(refV, estV, mask, 0.5);
}

Score meanScore(const std::vector<Score>& scores) {
  Score m;
  if (scores.empty()) return m;
  for (const Score& s : scores) {
    m.psnrHighlightDb += s.psnrHighlightDb;
    m.psnrRestDb += s.psnrRestDb;
    m.deltaE += s.deltaE;
    m.residual += s.residual;
  }
  const auto n = static_cast<double>(scores.size());
  m.psnrHighlightDb /= n;
  m.psnrRestDb /= n;
  m.deltaE /= n;
  m.residual /= n;
  return m;
}

}  // namespace brrdf::study
