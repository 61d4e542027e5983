// angle_check.cpp — in-process runs of the engine's turntable-angle check.
#include "angle_check.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>

#include "inprocess_capture.hpp"

namespace brrdf::study {

AngleCheckRun runAngleCheck(const sim::Material& material, const sim::SimRigConfig& rig, std::uint64_t seed,
                            const sim::TurntableFaults& faults, const AngleCheckPlan& plan,
                            decltype(acquisition::EngineConfig::turntableAngleEstimator) estimator) {
  namespace acq = brrdf::acquisition;
  acq::EngineConfig engine = engineConfigFor(rig, halRigConfigFor(material, rig));
  engine.turntableAngleEstimator = std::move(estimator);
  acq::PlanSpec spec;
  spec.strategy = acq::Strategy::kFull;
  spec.turntableDeg = plan.anglesDeg;
  spec.bracket = acq::paperFixedBracket();
  spec.grid = plan.grid;
  spec.tableResolution = 8;
  AngleCheckRun out;
  acq::EngineListener listener;
  listener.angleMeasured = [&out](double deg, const TurntableAngleEstimate& e) { out.measurements.emplace_back(deg, e); };
  listener.notice = [&out](const acq::NoticeEvent& n) {
    if (n.severity == acq::Severity::kWarning && n.device == "turntable") out.turntableWarnings.push_back(n.message);
  };
  static std::atomic<int> counter{0};
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("brrdf-angle-check-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".h5");
  const InProcessCapture c = captureInProcess(material, rig, seed, engine, spec, file, listener, faults);
  std::error_code ec;
  std::filesystem::remove(file, ec);
  out.outcome = c.result.outcome;
  out.reason = c.result.reason;
  out.decisions = c.decisions;
  return out;
}

sim::SimRigConfig angleCheckRig() { return sim::SimRigConfig::defaults().withResolution(170, 128); }

}  // namespace brrdf::study
