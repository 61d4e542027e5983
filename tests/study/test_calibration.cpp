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
#include "calibration_check.hpp"
#include "inprocess_capture.hpp"

using namespace brrdf;
namespace acq = brrdf::acquisition;

namespace {

bool decided(const study::EveryPairCapture& c, const std::string& prefix) {
  return std::any_of(c.decisions.begin(), c.decisions.end(), [&](const std::string& d) { return d.rfind(prefix, 0) == 0; });
}

}  // namespace

TEST_CASE("a Spectralon calibration makes tables in sr⁻¹: the Spectralon itself, another seed, and a fluorescent paint",
          "[study][engine][calibration]") {
  // The filters leak 1e-3 (the rig config says 1e-4); the sensor's pixels differ by 1 % RMS and
  // the lens loses 6 % at the corners: the flat field must take both out.
  const sim::SimRigConfig rig = study::calibrationCheckRig(1e-3, 0.01, 0.06);
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const study::EveryPairCapture calibration = study::captureEveryPair(acq::Strategy::kCalibration, spectralon, rig, 1, nullptr, 1e-4);
  REQUIRE(calibration.calibration);
  const auto cal = calibration.calibration;
  INFO("fitted leakage " << cal->leakage << ", crosstalk residual " << cal->crosstalkResidualSigma << " σ");
  CHECK(cal->leakage == Approx(1e-3).epsilon(0.2));
  CHECK(cal->nominalLeakage == 1e-4);
  CHECK(decided(calibration, "calibration: 170 pairs on spectralon"));
  CHECK(decided(calibration, "flat field:"));
  // The flat field against the sensor's own response over the pixels it measured (both at mean 1).
  {
    REQUIRE(cal->flatWidthPx == 85);
    REQUIRE(cal->flatField.size() == 85u * 64u);
    double sum = 0, n = 0;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 85; ++x)
        if (cal->flatField[static_cast<std::size_t>(y * 85 + x)] != 1.0f) sum += rig.sensor.responseAt(x, y), ++n;
    double se = 0;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 85; ++x) {
        const float flat = cal->flatField[static_cast<std::size_t>(y * 85 + x)];
        if (flat != 1.0f) se += std::pow(flat - rig.sensor.responseAt(x, y) / (sum / n), 2);
      }
    INFO("flat field over " << cal->flatPixels << " pixels, " << cal->flatRms << " RMS; RMS error against the sensor "
                            << std::sqrt(se / n));
    CHECK(cal->flatPixels > 1000);
    CHECK(cal->flatRms > 0.01);                 // it sees the sensor's non-uniformity…
    CHECK(std::sqrt(se / n) < 0.3 * cal->flatRms);  // …and measures it
    REQUIRE(cal->darkOffsetDn.size() == cal->flatField.size());
    std::vector<float> offset = cal->darkOffsetDn;
    std::nth_element(offset.begin(), offset.begin() + static_cast<std::ptrdiff_t>(offset.size() / 2), offset.end());
    CHECK(offset[offset.size() / 2] == Approx(rig.sensor.blackLevelDn).margin(1.0));
  }

  const study::EveryPairCapture check = study::captureEveryPair(acq::Strategy::kFull, spectralon, rig, 2, cal, 1e-4);
  const study::TableError s = study::tableError(check, spectralon, rig);
  INFO("Spectralon, seed 2: diagonal worst " << s.worstDiagonal << ", off-diagonal z RMS " << s.offDiagonalZ << ", rel RMSE " << s.relRmse);
  CHECK(s.worstDiagonal < 0.01);  // every well-sampled bin within 1 % of ρ/π
  CHECK(s.offDiagonalZ < 3.0);    // off the diagonal: 0 within the noise
  CHECK(decided(check, "crosstalk:"));
  CHECK_FALSE(check.calibration);

  for (const char* name : {"fluorescent-orange", "green"}) {
    const sim::Material m = sim::loadMaterial(name);
    const study::TableError o = study::tableError(study::captureEveryPair(acq::Strategy::kFull, m, rig, 3, cal, 1e-4), m, rig);
    INFO(name << ": rel RMSE " << o.relRmse << " over " << o.entries << " entries, diagonal worst " << o.worstDiagonal);
    CHECK(o.relRmse < 0.03);  // ≤ 3 % over bins with ≥ 8 samples, fluorescent entries included
  }
}

TEST_CASE("a calibration needs the rig config's transmission curves", "[study][engine][calibration]") {
  const sim::SimRigConfig rig = study::calibrationCheckRig(1e-4);
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  acq::EngineConfig engine = study::engineConfigFor(rig, study::halRigConfigFor(spectralon, rig));
  engine.rig.spectral.given = false;
  acq::PlanSpec plan;
  plan.strategy = acq::Strategy::kCalibration;
  plan.turntableDeg = {50};
  plan.bracket = acq::BracketSpec{acq::BracketKind::kFixed, {2000, 20000, 200000}, 0, 0};
  plan.tableResolution = 16;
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

// Not in ctest (hidden tag): the same calibration with the flat field and without it, for the
// figures in docs/calibration.md. ./brrdf_study_tests "[flat]" -s
TEST_CASE("figures: a Spectralon check with and without the flat field", "[.figures][flat][engine]") {
  const sim::SimRigConfig rig = study::calibrationCheckRig(1e-3, 0.01, 0.06);
  const sim::Material spectralon = sim::loadMaterial("spectralon");
  const auto cal = study::captureEveryPair(acq::Strategy::kCalibration, spectralon, rig, 1, nullptr, 1e-4).calibration;
  REQUIRE(cal);
  auto noFlat = std::make_shared<RadiometricCalibration>(*cal);
  noFlat->flatField.clear();
  for (const auto& [label, c] : {std::pair<const char*, std::shared_ptr<const RadiometricCalibration>>{"with the flat field", cal},
                                 {"without it", noFlat}}) {
    const study::TableError s = study::tableError(study::captureEveryPair(acq::Strategy::kFull, spectralon, rig, 2, c, 1e-4), spectralon, rig);
    std::printf("Spectralon seed 2 %s: diagonal worst bin %.4f, rel RMSE %.5f\n", label, s.worstDiagonal, s.relRmse);
    const sim::Material orange = sim::loadMaterial("fluorescent-orange");
    const study::TableError o = study::tableError(study::captureEveryPair(acq::Strategy::kFull, orange, rig, 3, c, 1e-4), orange, rig);
    std::printf("fluorescent-orange seed 3 %s: rel RMSE %.5f\n", label, o.relRmse);
  }
}
