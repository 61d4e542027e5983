// test_calibration.cpp — radiometric calibration through the acquisition engine on the in-process
// rig: a Spectralon capture → the calibration → captures of other materials whose tables are
// compared with the simulator's truth in sr⁻¹, with no fitted scale.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <numbers>

#include <unistd.h>

#include "brrdf/core/calibration.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/store/session_file.hpp"
#include "inprocess_capture.hpp"

using namespace brrdf;
namespace acq = brrdf::acquisition;

namespace {

constexpr unsigned kTableResolution = 16;
const std::vector<double> kAngles{20, 50, 80};

struct Capture {
  std::vector<store::TableSlab> slabs;
  std::vector<std::string> decisions;
};

Capture fullCapture(const sim::Material& material, const sim::SimRigConfig& rig, std::uint64_t seed,
                    std::shared_ptr<const RadiometricCalibration> calibration) {
  acq::EngineConfig engine = study::engineConfigFor(rig, study::halRigConfigFor(material, rig));
  engine.radiometric = std::move(calibration);
  acq::PlanSpec plan;
  plan.strategy = acq::Strategy::kFull;
  plan.turntableDeg = kAngles;
  plan.bracket = acq::paperFixedBracket();
  plan.tableResolution = kTableResolution;
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-calibration-" + std::to_string(::getpid()) + "-" + material.name() + ".h5");
  const study::InProcessCapture c = study::captureInProcess(material, rig, seed, engine, plan, file);
  REQUIRE(c.result.outcome == acq::RunOutcome::kDone);
  Capture out;
  out.decisions = c.decisions;
  {
    store::SessionReader reader = store::SessionReader::open(file);
    for (std::size_t p = 0; p < reader.summary().metadata.excitationNm.size(); ++p) out.slabs.push_back(reader.tableSlab(p));
  }
  std::filesystem::remove(file);
  return out;
}

sim::SimRigConfig smallRig(double leakage) {
  // 85×64 keeps the full sensor's 85:64 aspect, so the principal point stays at the image centre
  // where the engine assumes it (at 96×72 it is 0.14 px off, and silhouette pixels bin as black).
  sim::SimRigConfig rig = sim::SimRigConfig::defaults().withResolution(85, 64);
  rig.illuminationFilter.leakage = leakage;
  rig.detectionFilter.leakage = leakage;
  return rig;
}

/// The bands a lab's rig config would describe: the simulator's filters, source, QE and LEDs,
/// at a leakage the calibration is free to choose.
NominalBands nominal(const sim::SimRigConfig& rig, const sim::Material& material, const PairSet& pairs) {
  return [=](double leakage) {
    sim::SimRigConfig c = rig;
    c.illuminationFilter.leakage = leakage;
    c.detectionFilter.leakage = leakage;
    return sim::Renderer(c, material, 1).bandSet(pairs);
  };
}

std::shared_ptr<const RadiometricCalibration> calibrate(const sim::SimRigConfig& rig, std::uint64_t seed, double nominalLeakage) {
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const Capture c = fullCapture(spectralon, rig, seed, nullptr);
  const PairSet pairs;
  ReferenceMeasurement ref{Eigen::VectorXd(static_cast<Eigen::Index>(pairs.size())), Eigen::VectorXd(static_cast<Eigen::Index>(pairs.size()))};
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const PooledMean m = pooledMean(c.slabs[p].mean, c.slabs[p].variance, c.slabs[p].count, c.slabs[p].state, 8);
    ref.mean(static_cast<Eigen::Index>(p)) = m.mean;
    ref.varianceOfMean(static_cast<Eigen::Index>(p)) = m.varianceOfMean;
  }
  const SampledSpectrum rho = spectralon.component(0).reflectance;
  return std::make_shared<const RadiometricCalibration>(
      fitRadiometricCalibration(pairs, ref, rho, nominal(rig, spectralon, pairs), nominalLeakage));
}

struct Error {
  double relRmse = 0.0;      ///< √(Σ (f − t)² / Σ t²) over (pair, bin) with ≥ 8 samples
  double worstDiagonal = 0;  ///< max |f / t − 1| over the diagonal pairs' bins
  double offDiagonalZ = 0;   ///< RMS of (f − t) / σ_mean over the off-diagonal entries
  std::size_t entries = 0;
};

Error compare(const Capture& c, const sim::Material& material, const sim::SimRigConfig& rig) {
  const PairSet pairs;
  const sim::GroundTruth gt(material, pairs, sim::Renderer(rig, material, 1).bandSet(pairs), sim::TruthCrosstalk::kCrosstalkRemoved);
  const sim::SampledTruth truth = sim::sampledTruth(gt, rig.geometry, kAngles, AngularBinning(kTableResolution));
  Error e;
  double se = 0, st = 0, zz = 0;
  std::size_t zn = 0;
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const bool diagonal = pairs[p].excitationNm == pairs[p].emissionNm;
    for (std::size_t b = 0; b < truth.count.size(); ++b) {
      if (c.slabs[p].state[b] != 1 || c.slabs[p].count[b] < 8) continue;
      const double f = c.slabs[p].mean[b], t = truth.value[p][b];
      se += (f - t) * (f - t);
      st += t * t;
      ++e.entries;
      if (diagonal && std::abs(f / t - 1.0) > e.worstDiagonal) {
        e.worstDiagonal = std::abs(f / t - 1.0);
        std::fprintf(stderr, "DBG pair %zu bin %zu count %u f %g t %g sd %g z %g\n", p, b, c.slabs[p].count[b], f, t,
                     std::sqrt(c.slabs[p].variance[b]), (f - t) / std::sqrt(double{c.slabs[p].variance[b]} / static_cast<double>(c.slabs[p].count[b])));
      }
      else {
        zz += (f - t) * (f - t) / (double{c.slabs[p].variance[b]} / c.slabs[p].count[b]);
        ++zn;
      }
    }
  }
  e.relRmse = std::sqrt(se / st);
  e.offDiagonalZ = std::sqrt(zz / static_cast<double>(zn));
  return e;
}

}  // namespace

TEST_CASE("a Spectralon calibration makes tables in sr⁻¹: the Spectralon itself, another seed, and a fluorescent paint",
          "[study][engine][calibration]") {
  const sim::SimRigConfig rig = smallRig(1e-3);
  const auto cal = calibrate(rig, 1, 1e-4);  // the config says 1e-4; the filters leak 1e-3
  INFO("fitted leakage " << cal->leakage << ", crosstalk residual " << cal->crosstalkResidualSigma << " σ");
  CHECK(cal->leakage == Approx(1e-3).epsilon(0.2));

  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const Capture check = fullCapture(spectralon, rig, 2, cal);
  const Error s = compare(check, spectralon, rig);
  INFO("Spectralon, seed 2: diagonal worst " << s.worstDiagonal << ", off-diagonal z RMS " << s.offDiagonalZ << ", rel RMSE " << s.relRmse);
  CHECK(s.worstDiagonal < 0.01);  // every well-sampled bin within 1 % of ρ/π
  CHECK(s.offDiagonalZ < 3.0);    // off the diagonal: 0 within the noise
  CHECK(std::any_of(check.decisions.begin(), check.decisions.end(), [](const std::string& d) { return d.rfind("crosstalk:", 0) == 0; }));

  const sim::Material orange = sim::loadMaterial("fluorescent-orange");
  const Error o = compare(fullCapture(orange, rig, 3, cal), orange, rig);
  INFO("fluorescent-orange: rel RMSE " << o.relRmse << " over " << o.entries << " entries, diagonal worst " << o.worstDiagonal);
  CHECK(o.relRmse < 0.03);
}
