// calibration_check.cpp — in-process calibrate → capture → compare.
#include "calibration_check.hpp"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "brrdf/sim/render.hpp"
#include "inprocess_capture.hpp"

namespace brrdf::study {

EveryPairCapture captureEveryPair(acquisition::Strategy strategy, const sim::Material& material, const sim::SimRigConfig& rig,
                                  std::uint64_t seed, std::shared_ptr<const RadiometricCalibration> calibration,
                                  double statedLeakage, const EveryPairPlan& plan) {
  namespace acq = brrdf::acquisition;
  acq::EngineConfig engine = engineConfigFor(rig, halRigConfigFor(material, rig));
  engine.rig.spectral.illuminationFilter.leakage = statedLeakage;
  engine.rig.spectral.detectionFilter.leakage = statedLeakage;
  engine.radiometric = std::move(calibration);
  acq::PlanSpec spec;
  spec.strategy = strategy;
  spec.turntableDeg = plan.anglesDeg;
  spec.bracket = acq::paperFixedBracket();
  spec.tableResolution = plan.tableResolution;
  static std::atomic<int> counter{0};
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-calibration-check-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".h5");
  const InProcessCapture c = captureInProcess(material, rig, seed, engine, spec, file);
  EveryPairCapture out;
  out.decisions = c.decisions;
  out.calibration = c.result.calibration;
  out.frames = c.frames;
  if (c.result.outcome == acq::RunOutcome::kDone) {
    store::SessionReader reader = store::SessionReader::open(file);
    for (std::size_t p = 0; p < reader.summary().metadata.excitationNm.size(); ++p) out.slabs.push_back(reader.tableSlab(p));
  }
  std::error_code ec;
  std::filesystem::remove(file, ec);
  if (c.result.outcome != acq::RunOutcome::kDone)
    throw std::runtime_error("in-process " + material.name() + " capture did not finish: " + c.result.reason);
  return out;
}

TableError tableError(const EveryPairCapture& c, const sim::Material& material, const sim::SimRigConfig& rig, const EveryPairPlan& plan,
                      sim::TruthCrosstalk crosstalk) {
  const PairSet pairs;
  const sim::GroundTruth gt(material, pairs, sim::Renderer(rig, material, 1).bandSet(pairs), crosstalk);
  const sim::SampledTruth truth = sim::sampledTruth(gt, rig.geometry, plan.anglesDeg, AngularBinning(static_cast<int>(plan.tableResolution)));
  TableError e;
  double se = 0, st = 0, zz = 0, offSe = 0, diagSt = 0;
  std::size_t zn = 0;
  for (std::size_t p = 0; p < pairs.size() && p < c.slabs.size(); ++p) {
    const bool diagonal = pairs[p].excitationNm == pairs[p].emissionNm;
    const store::TableSlab& slab = c.slabs[p];
    for (std::size_t b = 0; b < truth.count.size(); ++b) {
      if (slab.state[b] != 1 || slab.count[b] < 8) continue;
      const double f = slab.mean[b], t = truth.value[p][b];
      se += (f - t) * (f - t);
      st += t * t;
      ++e.entries;
      if (diagonal) {
        e.worstDiagonal = std::max(e.worstDiagonal, std::abs(f / t - 1.0));
        diagSt += t * t;
      } else {
        zz += (f - t) * (f - t) / (double{slab.variance[b]} / static_cast<double>(slab.count[b]));
        offSe += (f - t) * (f - t);
        ++zn;
      }
    }
  }
  e.relRmse = std::sqrt(se / st);
  e.offDiagonalZ = zn > 0 ? std::sqrt(zz / static_cast<double>(zn)) : 0.0;
  e.offDiagonalRmsRel = diagSt > 0 ? std::sqrt(offSe / diagSt) : 0.0;
  return e;
}

sim::SimRigConfig calibrationCheckRig(double leakage, double prnuRms, double vignettingAtCorner) {
  sim::SimRigConfig rig = sim::SimRigConfig::defaults().withResolution(85, 64);
  rig.illuminationFilter.leakage = leakage;
  rig.detectionFilter.leakage = leakage;
  rig.sensor.prnuRms = prnuRms;
  rig.sensor.vignettingAtCorner = vignettingAtCorner;
  return rig;
}

}  // namespace brrdf::study
