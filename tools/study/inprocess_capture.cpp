// inprocess_capture.cpp — the engine on the simulator's model, in-process.
#include "inprocess_capture.hpp"

#include <chrono>
#include <system_error>

#include "brrdf/hal/rig.hpp"
#include "brrdf/sim/inprocess_rig.hpp"

namespace brrdf::study {

acquisition::EngineConfig engineConfigFor(const sim::SimRigConfig& simConfig, const hal::RigConfig& rig) {
  acquisition::EngineConfig e;
  e.rig = rig;
  e.noise = simConfig.sensor.noiseModel();
  e.timing.speedDegPerS = rig.turntable.speedDegPerS;
  e.timing.accelDegPerS2 = rig.turntable.accelDegPerS2;
  e.timing.filterSettleMinS = simConfig.detectionFilter.settleMinS;
  e.timing.filterSettleMaxS = simConfig.detectionFilter.settleMaxS;
  e.timing.filterSpanNm = simConfig.detectionFilter.maxNm - simConfig.detectionFilter.minNm;
  e.timing.wheelSlotS = simConfig.wheel.slotMoveSFast;
  e.timing.readoutS = simConfig.sensor.readoutS;
  e.minFreeBytes = 0;
  return e;
}

hal::RigConfig halRigConfigFor(const sim::Material& material, const sim::SimRigConfig& simConfig) {
  return sim::InProcessRig(material, simConfig, 1).halRigConfig();
}

InProcessCapture captureInProcess(const sim::Material& material, const sim::SimRigConfig& simConfig, std::uint64_t seed,
                                  const acquisition::EngineConfig& engine, const acquisition::PlanSpec& plan,
                                  const std::filesystem::path& file, const acquisition::EngineListener& outer,
                                  const sim::TurntableFaults& turntableFaults) {
  const auto wallStart = std::chrono::steady_clock::now();
  sim::InProcessRigOptions options;
  options.motion.speedDegS = engine.rig.turntable.speedDegPerS;
  options.motion.accelDegS2 = engine.rig.turntable.accelDegPerS2;
  options.turntableFaults = turntableFaults;
  sim::InProcessRig simRig(material, simConfig, seed, options);
  auto take = [](auto result, const char* role) {
    if (!result.ok()) throw std::runtime_error(std::string("in-process ") + role + ": " + result.error().what());
    return std::move(result).value();
  };
  hal::Rig rig = hal::Rig::fromDevices(engine.rig, take(simRig.openTurntable(), "turntable"),
                                       take(simRig.openIlluminationFilter(), "illumination filter"),
                                       take(simRig.openDetectionFilter(), "detection filter"),
                                       take(simRig.openLedWheel(), "LED wheel"), take(simRig.openCamera(), "camera"));
  const hal::Result<hal::SensorInfo> sensor = rig.camera()->sensorInfo();
  if (!sensor.ok()) throw std::runtime_error("in-process camera: " + sensor.error().what());

  store::SessionMetadata meta;
  meta.sessionId = file.stem().string();
  meta.name = file.stem().string();
  meta.material = material.name();
  meta.softwareVersion = "in-process";
  meta.createdUtc = "1970-01-01T00:00:00Z";
  const PairSet pairs = acquisition::pairSetOf(plan.grid);
  for (const WavelengthPair& p : pairs.pairs()) meta.excitationNm.push_back(p.excitationNm), meta.emissionNm.push_back(p.emissionNm);
  meta.anglesDeg = plan.turntableDeg;
  meta.tableResolution = static_cast<int>(plan.tableResolution != 0 ? plan.tableResolution : engine.tableResolution);
  meta.frameWidthPx = sensor->widthPx;
  meta.frameHeightPx = sensor->heightPx;
  std::error_code ec;
  std::filesystem::remove(file, ec);
  store::SessionWriter writer = store::SessionWriter::create(file, meta);

  InProcessCapture out;
  out.file = file;
  acquisition::RunControl control;
  acquisition::EngineListener listener = outer;
  listener.decision = [&](const std::string& d) {
    out.decisions.push_back(d);
    if (outer.decision) outer.decision(d);
  };
  acquisition::RunEngine runner(rig, engine);
  out.result = runner.run(writer, plan, control, listener);
  const store::SessionSummary summary = writer.summary();
  out.steps = summary.steps;
  out.frames = summary.frameCount;
  for (const store::StepRecord& s : summary.steps) out.rigTimeS += s.rigTimeEndS - s.rigTimeStartS;
  out.wallS = std::chrono::duration<double>(std::chrono::steady_clock::now() - wallStart).count();
  return out;
}

}  // namespace brrdf::study
