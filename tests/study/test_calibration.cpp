// test_calibration.cpp — radiometric calibration through the acquisition engine on the in-process
// rig: a Spectralon capture → the calibration → captures of other materials whose tables are
// compared with the simulator's truth in sr⁻¹, with no fitted scale.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <numbers>

#include <unistd.h>

#include "brrdf/acquisition/calibration.hpp"
#include "brrdf/core/calibration.hpp"
#include "brrdf/hal/rig_config.hpp"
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
  std::shared_ptr<const RadiometricCalibration> calibration;  ///< a CALIBRATION plan's fit
};

/// Every pair at every angle of kAngles on `material`, through the engine on the in-process rig.
/// The rig config states the filters' leakage as `statedLeakage` (what the datasheet says).
Capture capture(acq::Strategy strategy, const sim::Material& material, const sim::SimRigConfig& rig, std::uint64_t seed,
                std::shared_ptr<const RadiometricCalibration> calibration, double statedLeakage = 1e-4) {
  acq::EngineConfig engine = study::engineConfigFor(rig, study::halRigConfigFor(material, rig));
  engine.rig.spectral.illuminationFilter.leakage = statedLeakage;
  engine.rig.spectral.detectionFilter.leakage = statedLeakage;
  engine.radiometric = std::move(calibration);
  acq::PlanSpec plan;
  plan.strategy = strategy;
  plan.turntableDeg = kAngles;
  plan.bracket = acq::paperFixedBracket();
  plan.tableResolution = kTableResolution;
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-calibration-" + std::to_string(::getpid()) + "-" + material.name() + ".h5");
  const study::InProcessCapture c = study::captureInProcess(material, rig, seed, engine, plan, file);
  REQUIRE(c.result.outcome == acq::RunOutcome::kDone);
  Capture out;
  out.decisions = c.decisions;
  out.calibration = c.result.calibration;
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

bool decided(const Capture& c, const std::string& prefix) {
  return std::any_of(c.decisions.begin(), c.decisions.end(), [&](const std::string& d) { return d.rfind(prefix, 0) == 0; });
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
      if (diagonal) e.worstDiagonal = std::max(e.worstDiagonal, std::abs(f / t - 1.0));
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
  const sim::SimRigConfig rig = smallRig(1e-3);  // the filters leak 1e-3; the rig config says 1e-4
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const Capture calibration = capture(acq::Strategy::kCalibration, spectralon, rig, 1, nullptr);
  REQUIRE(calibration.calibration);
  const auto cal = calibration.calibration;
  INFO("fitted leakage " << cal->leakage << ", crosstalk residual " << cal->crosstalkResidualSigma << " σ");
  CHECK(cal->leakage == Approx(1e-3).epsilon(0.2));
  CHECK(cal->nominalLeakage == 1e-4);
  CHECK(decided(calibration, "calibration: 170 pairs on spectralon"));

  const Capture check = capture(acq::Strategy::kFull, spectralon, rig, 2, cal);
  const Error s = compare(check, spectralon, rig);
  INFO("Spectralon, seed 2: diagonal worst " << s.worstDiagonal << ", off-diagonal z RMS " << s.offDiagonalZ << ", rel RMSE " << s.relRmse);
  CHECK(s.worstDiagonal < 0.01);  // every well-sampled bin within 1 % of ρ/π
  CHECK(s.offDiagonalZ < 3.0);    // off the diagonal: 0 within the noise
  CHECK(decided(check, "crosstalk:"));
  CHECK_FALSE(check.calibration);

  const sim::Material orange = sim::loadMaterial("fluorescent-orange");
  const Error o = compare(capture(acq::Strategy::kFull, orange, rig, 3, cal), orange, rig);
  INFO("fluorescent-orange: rel RMSE " << o.relRmse << " over " << o.entries << " entries, diagonal worst " << o.worstDiagonal);
  CHECK(o.relRmse < 0.03);
}

TEST_CASE("a calibration needs the rig config's transmission curves", "[study][engine][calibration]") {
  const sim::SimRigConfig rig = smallRig(1e-4);
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  acq::EngineConfig engine = study::engineConfigFor(rig, study::halRigConfigFor(spectralon, rig));
  engine.rig.spectral.given = false;
  acq::PlanSpec plan;
  plan.strategy = acq::Strategy::kCalibration;
  plan.turntableDeg = {50};
  plan.bracket = acq::BracketSpec{acq::BracketKind::kFixed, {2000, 20000, 200000}, 0, 0};
  plan.tableResolution = kTableResolution;
  const std::filesystem::path file = std::filesystem::temp_directory_path() / ("brrdf-calibration-" + std::to_string(::getpid()) + "-nospectral.h5");
  const study::InProcessCapture c = study::captureInProcess(spectralon, rig, 1, engine, plan, file);
  std::filesystem::remove(file);
  CHECK(c.result.outcome == acq::RunOutcome::kFailed);
  CHECK_THAT(c.result.reason, Catch::Matchers::Contains("no [spectral] section"));
  CHECK(c.frames == 0);  // refused before the first frame
}

TEST_CASE("deploy/rig/sim.toml states the simulator's transmission curves", "[study][calibration]") {
  const hal::Result<hal::RigConfig> rig =
      hal::loadRigConfig(std::filesystem::path(BRRDF_REPO_DIR) / "deploy" / "rig" / "sim.toml");
  REQUIRE(rig.ok());
  const PairSet pairs;
  const BandSet stated = acq::spectralModelOf(*rig).bandSet(pairs, acq::calibrationGrid());
  const sim::SimRigConfig defaults = sim::SimRigConfig::defaults();
  const BandSet real = sim::Renderer(defaults, sim::loadMaterial("spectralon"), 1).bandSet(pairs);
  auto same = [](const SampledSpectrum& a, const SampledSpectrum& b) {
    for (double nm = 300; nm <= 830; nm += 0.5)
      if (std::abs(a(nm) - b(nm)) > 1e-12 * (1 + std::abs(b(nm)))) return false;
    return true;
  };
  for (std::size_t i = 0; i < stated.illumination.size(); ++i) CHECK(same(stated.illumination[i], real.illumination[i]));
  for (std::size_t o = 0; o < stated.detection.size(); ++o) CHECK(same(stated.detection[o], real.detection[o]));
  CHECK(acq::targetReflectanceOf(rig->calibrationTarget)(560) == 0.99);
}
