// test_study.cpp — the study pipeline against the simulator's physics.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <limits>
#include <numeric>
#include <string>

#include <catch2/catch.hpp>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "brrdf/core/geometry.hpp"
#include "brrdf/core/metrics.hpp"
#include "brrdf/sim/material_file.hpp"
#include "study.hpp"

using namespace brrdf;
using namespace brrdf::study;

namespace {

StudyConditions small() {
  StudyConditions c;
  c.widthPx = 96;
  c.heightPx = 72;
  return c;
}

}  // namespace

TEST_CASE("Study truth is the simulator's ground truth at each sphere pixel", "[study]") {
  const sim::Material material = sim::loadMaterial("fluorescent-yellow");
  StudyRig rig(material, small());
  const double beta = 35;
  const AngleView& view = rig.view(beta);
  const Eigen::MatrixXf& truth = rig.truth(beta);
  // The same pixels' directions from the geometry, evaluated by GroundTruth directly.
  RigGeometry geometry = rig.config().geometry;
  geometry.betaDeg = beta;
  const SphereView sphere = computeSphereView(geometry);
  sim::Renderer renderer(rig.config(), material, 1);
  const sim::GroundTruth reference(material, rig.pairs(), renderer.bandSet(rig.pairs()));
  for (std::size_t i = 0; i < view.pixels.size(); i += 97) {
    const std::uint32_t px = view.pixels[i];
    const Eigen::Vector3d n = sphere.normal[px].cast<double>(), wi = sphere.wi[px].cast<double>(),
                          wo = sphere.wo[px].cast<double>(), h = (wi + wo).normalized();
    sim::Dirs dirs;
    dirs.cosThetaI = n.dot(wi);
    dirs.cosThetaO = n.dot(wo);
    dirs.cosThetaH = n.dot(h);
    dirs.cosThetaD = wi.dot(h);
    const Eigen::VectorXd expected = reference.sample(dirs);
    for (std::size_t p = 0; p < rig.pairs().size(); ++p) {
      const double e = expected[static_cast<Eigen::Index>(p)];
      CHECK(double{truth(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(p))} ==
            Approx(e).epsilon(2e-4).margin(1e-7));
    }
  }
}

TEST_CASE("Calibrated HDR measurements are unbiased and their variance is calibrated", "[study]") {
  StudyRig rig(sim::loadMaterial("fluorescent-orange"), small());
  const double beta = 35;
  AngleSamples samples = rig.emptySamples(beta);
  const Eigen::MatrixXf& truth = rig.truth(beta);
  const std::size_t diagonal = *rig.pairs().indexOf(560, 560), fluorescent = *rig.pairs().indexOf(480, 600);
  for (std::size_t p : {diagonal, fluorescent}) {
    rig.capture(beta, p, ExposureLadder::paper().exposuresUs, samples);
    double sum = 0, sum2 = 0;
    std::size_t n = 0;
    for (Eigen::Index i = 0; i < samples.f.rows(); ++i) {
      const double var = samples.variance(i, static_cast<Eigen::Index>(p));
      if (!std::isfinite(var)) continue;
      const double z = (double{samples.f(i, static_cast<Eigen::Index>(p))} - double{truth(i, static_cast<Eigen::Index>(p))}) /
                       std::sqrt(var);
      sum += z;
      sum2 += z * z;
      ++n;
    }
    REQUIRE(n > 1000);
    const double mean = sum / static_cast<double>(n), sd = std::sqrt(sum2 / static_cast<double>(n) - mean * mean);
    INFO("pair " << p << ": z mean " << mean << ", sd " << sd << " over " << n << " px");
    CHECK(std::abs(mean) < 0.1);
    CHECK(sd > 0.85);
    CHECK(sd < 1.15);
  }
}

TEST_CASE("A metered capture meets its target where the physics allows, far cheaper than the fixed bracket",
          "[study][metering]") {
  StudyRig rig(sim::loadMaterial("fluorescent-yellow"), small());
  const double beta = 35;
  AngleSamples samples = rig.emptySamples(beta);
  const Eigen::MatrixXf& truth = rig.truth(beta);
  const std::size_t p = *rig.pairs().indexOf(460, 540);
  const AngleView& view = rig.view(beta);
  MeteringTarget target;
  target.snr = 100;
  target.darkRateDnPerS = rig.darkRateDnPerS();
  const double floorF = 0.01;  // sr⁻¹
  target.floorRateDnPerS = floorF * rig.calibration(p) * view.medianGeometric;
  // No prediction: the probe frame first, then the closed loop.
  const std::vector<double> taken = rig.captureMetered(beta, p, Eigen::VectorXf(), target, samples);
  double cost = 0;
  for (double t : taken) cost += t * 1e-6 + target.readoutS;
  CHECK(cost < fixedBracket(ExposureLadder::paper(), target).costS / 3.0);
  std::size_t met = 0, total = 0;
  for (Eigen::Index i = 0; i < samples.f.rows(); ++i) {
    const double var = samples.variance(i, static_cast<Eigen::Index>(p));
    REQUIRE(std::isfinite(var));  // nothing clipped
    const double denom = rig.calibration(p) * view.geometric[i];
    const double f = truth(i, static_cast<Eigen::Index>(p));
    // The requirement in rate units, against the true rate (the merge's variance is its own).
    const double need = std::max(f * denom, target.floorRateDnPerS) / target.snr;
    met += std::sqrt(var) * denom <= need * 1.15 ? 1 : 0;
    ++total;
  }
  INFO("exposures " << taken.size() << ", cost " << cost << " s; " << met << " of " << total << " px meet the target");
  CHECK(static_cast<double>(met) >= 0.97 * static_cast<double>(total));
}

/// The first slice's model of a shipped paint: Lambertian body, non-dispersive coat — body and
/// fluorescence share one angular factor, so a basis from two angles transfers to any other.
sim::Material separableOf(const std::string& name) {
  sim::MaterialComponent c = sim::loadMaterial(name).component(0);
  c.scattering = sim::BodyScattering::kLambertian;
  if (c.coat) c.coat->dispersionNm2 = 0.0;
  return sim::Material(c);
}

/// Reconstructs 35° from a basis at 5° and 70° (n = 3, k = 6 QR pairs) and compares the error
/// with what the measured noise alone predicts. `separable`: the world is exactly low-rank, so
/// the prediction must hold within 3 dB; otherwise the basis does not transfer exactly and the
/// error must exceed the prediction — the angle-transfer error the physics now has.
void checkHeldOutAngle(const sim::Material& material, bool separable) {
  StudyRig rig(material, small());
  FixedBracketData data(rig);
  const std::vector<const AngleSamples*> basis{&data.full(5), &data.full(70)};
  const PcaModel model = computePca(accumulateSamples(basis, Saturation::identity()));
  const std::size_t n = 3, k = 6;
  const PairSelection sel = selectQrPivot(model.basis(n), k);
  ReconstructionOptions ro;
  ro.rank = n;
  const Reconstructor rec(model, Saturation::identity(), sel.pairs, ro);
  REQUIRE(rec.diagnostics().status == ReconstructionStatus::kStable);
  const double beta = 35;
  const AngleSamples& measured = data.pairs(beta, sel.pairs);
  const AngleView& view = rig.view(beta);
  const Eigen::MatrixXf& truth = rig.truth(beta);
  const Eigen::MatrixXd weights = renderWeightsD65(rig.pairs());
  // The noise floor, derived independently of the Reconstructor: per pixel the posterior
  // covariance A⁻¹ of the basis coefficients, A = PᵀWP + Λ⁻¹ with W = 1/(v + τ) from the
  // measured variances v and the truncation variance τ, carried into each rendering channel
  // c through u_c = Bᵀ w_c: var_c = g² u_cᵀ A⁻¹ u_c. The reconstruction's actual rendering
  // error must match that prediction: it has no other error source if the basis of 5° and 70°
  // transfers to 35°.
  const Eigen::MatrixXd b = model.basis(n);
  Eigen::MatrixXd p(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(n));
  Eigen::VectorXd tau(static_cast<Eigen::Index>(k));
  const Eigen::Index rest = model.eigenvalues.size() - static_cast<Eigen::Index>(n);
  for (std::size_t j = 0; j < k; ++j) {
    const auto row = static_cast<Eigen::Index>(sel.pairs[j]);
    p.row(static_cast<Eigen::Index>(j)) = b.row(row);
    tau[static_cast<Eigen::Index>(j)] =
        (model.components.row(row).tail(rest).array().square() * model.eigenvalues.tail(rest).transpose().array()).sum();
  }
  const Eigen::MatrixXd u = b.transpose() * weights;  // n × 3
  double predictedMse = 0, actualMse = 0;
  Eigen::MatrixXf estimate(truth.rows(), truth.cols());
  Eigen::VectorXd y(static_cast<Eigen::Index>(k)), v(static_cast<Eigen::Index>(k));
  for (Eigen::Index i = 0; i < truth.rows(); ++i) {
    for (std::size_t j = 0; j < k; ++j) {
      y[static_cast<Eigen::Index>(j)] = measured.f(i, static_cast<Eigen::Index>(sel.pairs[j]));
      v[static_cast<Eigen::Index>(j)] = measured.variance(i, static_cast<Eigen::Index>(sel.pairs[j]));
    }
    const ReconstructedSample s = rec.reconstruct(y, v);
    estimate.row(i) = s.values.transpose().cast<float>();
    Eigen::MatrixXd a = p.transpose() * (v + tau).cwiseInverse().asDiagonal() * p;
    a.diagonal() += model.eigenvalues.head(static_cast<Eigen::Index>(n)).cwiseInverse();
    const Eigen::MatrixXd aInv = a.inverse();
    const double g = view.geometric[i];
    for (int c = 0; c < 3; ++c) predictedMse += g * g * u.col(c).dot(aInv * u.col(c)) / 3.0;
    const Eigen::RowVector3d err = (s.values - truth.row(i).transpose().cast<double>()).transpose() * weights * g;
    actualMse += err.squaredNorm() / 3.0;
  }
  predictedMse /= static_cast<double>(truth.rows());
  actualMse /= static_cast<double>(truth.rows());
  const Eigen::MatrixXd rgb = (truth.cast<double>() * weights).array().colwise() * view.geometric.array();
  const double peak = rgb.maxCoeff();
  const double floorDb = 10.0 * std::log10(peak * peak / predictedMse);
  const double actualDb = 10.0 * std::log10(peak * peak / actualMse);
  const Score score = scoreAngle(view, truth, estimate, weights);
  INFO("noise-derived PSNR " << floorDb << " dB, actual " << actualDb << " dB (rest " << score.psnrRestDb
                             << ", highlight " << score.psnrHighlightDb << "), residual " << score.residual);
  CHECK(score.residual < 1e-3);
  if (!separable) {
    // The scattering medium's angular shape depends on the wavelength: three components from
    // 5° and 70° leave an error at 35° the noise does not explain (7 dB on fluorescent-yellow).
    CHECK(actualDb < floorDb - 1.5);
    return;
  }
  // Within a factor 2 of the predicted MSE either way (3 dB).
  CHECK(actualDb >= floorDb - 3.0);
  CHECK(actualDb <= floorDb + 3.0);
  CHECK(score.psnrRestDb >= floorDb - 3.0);
  // And the same held-out angle from 5 random pairs with the paper's P⁺ is flagged unstable or
  // (when it happens to be well conditioned) no better than the noise allows — never silent
  // garbage: an ill-conditioned draw must carry the status.
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const PairSelection random = selectRandom(model.basis(5), 5, seed);
    ReconstructionOptions po;
    po.rank = 5;
    po.regularized = false;
    const Reconstructor paper(model, Saturation::identity(), random.pairs, po);
    const AngleReconstruction r = reconstructAngle(paper, data.pairs(beta, random.pairs));
    const Score s = scoreAngle(view, truth, r.estimate, weights);
    INFO("seed " << seed << ": cond " << random.conditionNumber << ", rest " << s.psnrRestDb << " dB, status "
                 << toString(paper.diagnostics().status));
    if (s.psnrRestDb < floorDb - 20.0) CHECK(paper.diagnostics().status != ReconstructionStatus::kStable);
  }
}

TEST_CASE("A held-out angle is reconstructed to the accuracy its own noise predicts", "[study][reconstruction]") {
  checkHeldOutAngle(separableOf("fluorescent-yellow"), true);
}

TEST_CASE("A held-out angle of a scattering-medium paint carries an angle-transfer error beyond its noise",
          "[study][reconstruction]") {
  checkHeldOutAngle(sim::loadMaterial("fluorescent-yellow"), false);
}

TEST_CASE("The paper's plans on the simulator's clock: ~45 h of exposure in full, ~5.5 h PCA-steered", "[study][rig_time]") {
  StudyRig rig(sim::loadMaterial("spectralon"), small());
  const StudyPlan plan = paperPlan({35});
  std::vector<std::size_t> all(rig.pairs().size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  const sim::RigTimeBreakdown full = fixedPlanRigTime(rig, plan, all);
  const sim::RigTimeBreakdown steered = fixedPlanRigTime(rig, plan, {17, 40, 80, 120, 169});
  // 30 angles × 170 pairs × 32.767 s = 46.4 h of exposure (the paper: 31 angles, "approx. 45 h").
  CHECK(full.exposureS / 3600.0 == Approx(30 * 170 * 32.767 / 3600.0).epsilon(1e-9));
  CHECK(full.exposureS / 3600.0 > 45.0);
  CHECK(full.exposureS / 3600.0 < 49.0);
  CHECK(steered.exposureS / 3600.0 > 5.5);
  CHECK(steered.exposureS / 3600.0 < 6.0);
  // Readout, moves, settles and dark frames come on top, never below.
  CHECK(full.totalS() > full.exposureS + 30 * 170 * 15 * rig.config().sensor.readoutS);
  const double ratio = full.totalS() / steered.totalS();
  CHECK(ratio > 7.0);
  CHECK(ratio < 9.0);
}

TEST_CASE("the engine in-process: PCA_STEERED_METERED is the paper's model with metered brackets, OURS is cheaper than both",
          "[study][engine]") {
  const sim::Material material = sim::loadMaterial("fluorescent-orange");
  StudyRig rig(material, small());
  StudyPlan plan;
  for (double b = 5; b <= 150; b += 25) plan.anglesDeg.push_back(b);  // 5, 30, …, 130
  plan.basisAnglesDeg = {5, 80, 130};
  plan.evalAnglesDeg = {30, 105};
  const PlanResult paper = runOnEngine(rig, plan, 2, 5);
  const PlanResult metered = runOnEngine(rig, plan, 5, 5);
  const PlanResult ours = runOnEngine(rig, plan, 3, 0);
  auto has = [](const PlanResult& r, const std::string& text) {
    return std::any_of(r.decisions.begin(), r.decisions.end(), [&](const std::string& d) { return d.find(text) != std::string::npos; });
  };
  // The same kind of model: the paper's rank-k saturated PCA and greedy pairs, in both.
  CHECK(has(paper, "paper: rank 5"));
  CHECK(has(metered, "paper: rank 5"));
  CHECK(has(metered, "metered brackets:"));
  CHECK_FALSE(has(paper, "metered brackets:"));
  CHECK(has(ours, "model order from held-out basis angle(s) 80°"));
  // Metering is where the paper's plan loses most of its time; OURS' model saves more.
  INFO("rig time: paper " << paper.rigTime.totalS() << " s, metered " << metered.rigTime.totalS() << " s, ours "
                          << ours.rigTime.totalS() << " s");
  CHECK(metered.rigTime.totalS() < 0.5 * paper.rigTime.totalS());
  CHECK(ours.rigTime.totalS() < paper.rigTime.totalS());
  // Every strategy's estimate is a rendering close to the truth at the evaluation angles.
  for (const PlanResult* r : {&paper, &metered, &ours}) {
    const Score s = scorePlan(rig, *r);
    INFO(r->strategy << ": rest " << s.psnrRestDb << " dB, highlight " << s.psnrHighlightDb << " dB, ΔE " << s.deltaE);
    CHECK(s.psnrRestDb > 40.0);
    CHECK(s.deltaE < 5.0);
  }
}

TEST_CASE("OURS warns when its held-out evidence cannot show its targets, and is silent when it can", "[study][engine]") {
  const sim::Material material = sim::loadMaterial("fluorescent-orange");
  StudyRig rig(material, small());
  StudyPlan plan;
  for (double b = 5; b <= 150; b += 25) plan.anglesDeg.push_back(b);  // 5, 30, …, 130
  plan.basisAnglesDeg = {5, 80, 130};
  plan.evalAnglesDeg = {30};
  OursOptions options;
  options.metering = {.snr = 300.0, .floorFraction = 0.5};
  // 120 / 110 dB: no measurement at SNR 300 can show that; the run must say so, not "stable".
  options.targetRestDb = 120.0, options.targetHighlightDb = 110.0;
  const PlanResult unverifiable = runOurs(rig, plan, options);
  REQUIRE(unverifiable.warnings.size() == 1);
  CHECK_THAT(unverifiable.warnings[0], Catch::Matchers::Contains("cannot be verified") &&
                                           Catch::Matchers::Contains("below the targets 120 / 110 dB"));
  // Whether a model also meets the lowered targets depends on the held-out data; either way the
  // status is not "stable".
  CHECK((unverifiable.status == "targets unverified" || unverifiable.status == "below its targets"));
  // The targets are lowered the rest first: the chosen model's held-out rest is within 1 dB of
  // the best any model order showed (its evidence line lists each order's; χ² within the check's).
  {
    auto number = [](const std::string& s, const std::string& after) {
      const std::size_t at = s.find(after);
      REQUIRE(at != std::string::npos);
      return std::stod(s.substr(at + after.size()));
    };
    std::string chosen, evidence;
    for (const std::string& d : unverifiable.decisions) {
      if (d.rfind("model order from", 0) == 0) chosen = d;
      if (d.rfind("held-out evidence per model order", 0) == 0) evidence = d;
    }
    REQUIRE_FALSE(chosen.empty());
    REQUIRE_FALSE(evidence.empty());
    const double chosenRest = number(chosen, "worst held-out PSNR rest ");
    double bestListed = -1e9;
    // Entries "n: k, rest / highlight, χ², h[ meets]" after the colon of the header.
    std::stringstream entries(evidence.substr(evidence.find("): ") + 3));
    for (std::string entry; std::getline(entries, entry, ';');) {
      const std::size_t comma = entry.find(", ");
      REQUIRE(comma != std::string::npos);
      const double rest = std::stod(entry.substr(comma + 2));
      const std::size_t chi = entry.find(", ", entry.find(" / "));
      const double chi2 = std::stod(entry.substr(chi + 2));
      if (chi2 <= 4.0) bestListed = std::max(bestListed, rest);
    }
    INFO(evidence << "\n" << chosen);
    CHECK(chosenRest >= bestListed - 1.0 - 0.05);  // the list's rounding: 0.1 dB
  }
  // 20 / 20 dB: any model shows that on the held-out angle.
  options.targetRestDb = 20.0, options.targetHighlightDb = 20.0;
  const PlanResult easy = runOurs(rig, plan, options);
  CHECK(easy.warnings.empty());
  CHECK(easy.status != "targets unverified");
  CHECK(easy.status != "below its targets");
}

namespace {

/// The worst |ETA − remaining| / remaining from `fromFraction` of the run's rig time until 90 %
/// of it (beyond, the remaining is a few steps and a ratio of it says little).
double worstEtaError(const PlanResult& r, double fromFraction) {
  REQUIRE_FALSE(r.progress.empty());
  const double total = r.progress.back().first;
  double worst = 0.0;
  for (const auto& [spent, eta] : r.progress) {
    if (spent < fromFraction * total || spent > 0.9 * total) continue;
    worst = std::max(worst, std::abs(eta - (total - spent)) / (total - spent));
  }
  return worst;
}

}  // namespace

TEST_CASE("the ETA of a metered adaptive plan follows the remaining rig time from 10 % of it on", "[study][engine][eta]") {
  // Before the probe survey (every pair's first look at the first angle), the nearest angle's
  // rates and the closed loop's share in the predictions, OURS' ETA through brrdfd at 10 % of
  // the paper plan's rig time was 4.4× the remaining. Here (15 angles, 96×72 px) the worst is
  // 0.44 of the remaining for OURS and 0.23 for PCA_STEERED_METERED (the paper-scale figures
  // are in docs/campaign.md); the bound guards against the predictions going back. OURS' was
  // 0.33 when its model order here was k ≈ 10, the guess the ETA prices the steered angles with
  // until the model exists; with the targets lowered the rest first it takes n = 6, k = 7, and
  // the guess overshoots during the basis angles.
  StudyRig rig(sim::loadMaterial("fluorescent-orange"), small());
  StudyPlan plan;
  for (double b = 5; b <= 150; b += 10) plan.anglesDeg.push_back(b);  // 15 angles
  plan.basisAnglesDeg = {5, 75, 145};
  plan.evalAnglesDeg = {35};
  for (int strategy : {5, 3}) {  // PCA_STEERED_METERED, OURS
    const PlanResult r = runOnEngine(rig, plan, strategy, strategy == 3 ? 0 : 5);
    const double worst = worstEtaError(r, 0.10);
    const auto order = std::find_if(r.decisions.begin(), r.decisions.end(),
                                    [](const std::string& d) { return d.rfind("model order from", 0) == 0; });
    INFO(r.strategy << ": worst ETA error from 10 % of the rig time on " << worst << " of the remaining; total "
                    << r.progress.back().first << " s; " << (order == r.decisions.end() ? std::string("k given") : *order));
    CHECK(worst < 0.5);
    // The first prediction, journalled after the probe survey (2–3 % of the rig time in): within
    // a quarter of what the plan took (the estimate at creation, the whole ladder, is 8–13× here).
    // On the first slice's separable orange it was within a fifth; the scattering-medium orange
    // gives 0.207 for PCA_STEERED_METERED (its steered angles guessed before the model exists).
    const auto said = std::find_if(r.decisions.begin(), r.decisions.end(),
                                   [](const std::string& d) { return d.rfind("probe survey of 170 pairs at 5.00°", 0) == 0; });
    REQUIRE(said != r.decisions.end());
    const std::size_t at = said->find("predicted to take ");
    REQUIRE(at != std::string::npos);
    const double predictedS = 3600.0 * std::stod(said->substr(at + 18));
    INFO(*said);
    CHECK(std::abs(predictedS / r.progress.back().first - 1.0) < 0.25);
  }
}

TEST_CASE("The display score: the reference's peak at 1, sRGB-encoded, the highlight split on the linear reference",
          "[study][score]") {
  // Two pairs; only the first renders, equally into R, G and B: a pixel's RGB is (f₀g, f₀g, f₀g).
  Eigen::MatrixXd weights = Eigen::MatrixXd::Zero(2, 3);
  weights.row(0).setOnes();
  AngleView view;
  view.geometric = Eigen::VectorXd::Ones(5);
  Eigen::MatrixXf reference(5, 2), estimate(5, 2);
  reference.col(1).setConstant(7.0f);  // does not render: its error must not count
  estimate.col(1).setConstant(-3.0f);
  reference.col(0) << 2.0f, 0.4f, 0.2f, 0.1f, std::numeric_limits<float>::quiet_NaN();
  estimate.col(0) << 1.8f, 0.4f, 0.2f, 0.12f, 5.0f;
  // The definition, written out: linear / peak (2.0), IEC 61966-2-1's encoding, clamped.
  const auto enc = [](double l) { return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055; };
  const double dHighlight = enc(1.8 / 2.0) - enc(1.0), dRest = enc(0.12 / 2.0) - enc(0.1 / 2.0);
  const HighlightPsnr s = displayPsnr(view, reference, estimate, weights);
  // The NaN reference row (pixel 5) is left out; pixel 1 alone is above ½ of the peak.
  CHECK(s.highlightDb == Approx(-10.0 * std::log10(dHighlight * dHighlight)).epsilon(1e-6));
  CHECK(s.restDb == Approx(-10.0 * std::log10(dRest * dRest / 3.0)).epsilon(1e-6));
  // On the display a small error in the dark weighs more than on the linear scale: the rest's
  // display PSNR is below its linear one.
  const Eigen::MatrixXf r4 = reference.topRows(4), e4 = estimate.topRows(4);
  AngleView v4 = view;
  v4.geometric = Eigen::VectorXd::Ones(4);
  CHECK(s.restDb < scoreAngle(v4, r4, e4, weights).psnrRestDb);

  // An exact match scores the cap; an estimate below zero shows black.
  CHECK(displayPsnr(view, reference, reference.unaryExpr([](float v) { return std::isfinite(v) ? v : 0.0f; }), weights)
            .restDb >= 299.0);
  Eigen::MatrixXf black = estimate;
  black(3, 0) = -1.0f;
  const double dBlack = enc(0.0) - enc(0.1 / 2.0);
  CHECK(displayPsnr(view, reference, black, weights).restDb == Approx(-10.0 * std::log10(dBlack * dBlack / 3.0)).epsilon(1e-6));
  CHECK_THROWS_AS(displayPsnr(view, reference, estimate.topRows(4), weights), std::invalid_argument);
}

TEST_CASE("The binned score: each bin's mean over its pixels, every (bin, pair) one value, split at ½ the peak bin",
          "[study][score]") {
  // Six pixels in three bins (pixel 5 not a sample), two pairs.
  const std::vector<std::int32_t> bins{4, 4, 9, 9, 2, -1};
  Eigen::MatrixXf reference(6, 2), estimate(6, 2);
  reference.col(0) << 1.0f, 1.0f, 0.2f, 0.2f, 0.1f, 50.0f;
  reference.col(1) << 0.3f, 0.3f, 0.05f, 0.05f, 0.02f, 50.0f;
  // Within bin 4 the pixel errors cancel (±0.1): its mean is exact, where a pixel score is not.
  estimate.col(0) << 1.1f, 0.9f, 0.25f, 0.25f, 0.1f, 0.0f;
  estimate.col(1) << 0.3f, 0.3f, 0.05f, std::numeric_limits<float>::quiet_NaN(), 0.02f, 0.0f;
  const HighlightPsnr s = binnedPsnr(bins, reference, estimate);
  // Peak 1.0 (bin 4, pair 0): the one highlight value, exact. Rest: five values, one off by
  // 0.05 (bin 9, pair 0); the NaN pixel leaves bin 9 of pair 1 its other pixel (exact).
  CHECK(s.highlightPixels == 1);
  CHECK(s.restPixels == 5);
  CHECK(s.highlightDb >= 299.0);
  CHECK(s.restDb == Approx(-10.0 * std::log10(0.05 * 0.05 / 5.0)).epsilon(1e-5));
  CHECK_THROWS_AS(binnedPsnr(std::vector<std::int32_t>(5, 0), reference, estimate), std::invalid_argument);
  CHECK_THROWS_AS(binnedPsnr(std::vector<std::int32_t>(6, -1), reference, estimate), std::invalid_argument);

  // The bins of a real view: every sphere pixel in range, most of them samples.
  StudyRig rig(sim::loadMaterial("pink"), small());
  const AngleView& view = rig.view(35.0);
  const std::vector<std::int32_t> viewBins = binsOfView(rig.config().geometry, view, 32);
  REQUIRE(viewBins.size() == view.pixels.size());
  const auto valid = std::count_if(viewBins.begin(), viewBins.end(), [](std::int32_t b) { return b >= 0 && b < 32 * 32 * 32; });
  CHECK(std::all_of(viewBins.begin(), viewBins.end(), [](std::int32_t b) { return b >= -1 && b < 32 * 32 * 32; }));
  CHECK(static_cast<double>(valid) >= 0.9 * static_cast<double>(viewBins.size()));
}
