// test_inprocess_rig.cpp — the simulator's models behind the HAL's interfaces, in-process: the
// drivers' semantics, rig time exactly as the rig-time ledger charges it, and — the point of it —
// the same operations in-process and through the real HAL drivers against a SimRig on loopback
// give bit-identical frames and identical rig time.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "brrdf/hal/rig.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf/sim/inprocess_rig.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/rig.hpp"
#include "brrdf/sim/rig_time.hpp"

using namespace brrdf;
using namespace std::chrono_literals;
using Catch::Matchers::Contains;

namespace {

constexpr int kWidthPx = 136;
constexpr int kHeightPx = 102;
constexpr std::uint64_t kSeed = 29;

sim::SimRigConfig smallConfig() { return sim::SimRigConfig::defaults().withResolution(kWidthPx, kHeightPx); }

sim::Material material(const char* name) { return sim::loadMaterial(name, BRRDF_MATERIALS_DIR); }

template <typename T>
T opened(hal::Result<T> result) {
  INFO((result.ok() ? std::string("ok") : result.error().what()));
  REQUIRE(result.ok());
  return std::move(result).value();
}

void requireOk(const hal::Status& s) {
  INFO((s.ok() ? std::string("ok") : s.error().what()));
  REQUIRE(s.ok());
}

/// A hal::Rig of the in-process devices: what a study hands the acquisition engine.
hal::Rig inProcessHalRig(sim::InProcessRig& rig) {
  // Opened in the order Rig::open opens the served devices (it costs rig time: the filters' I1).
  auto turntable = opened(rig.openTurntable());
  auto illumination = opened(rig.openIlluminationFilter());
  auto detection = opened(rig.openDetectionFilter());
  auto wheel = opened(rig.openLedWheel());
  auto camera = opened(rig.openCamera());
  return hal::Rig::fromDevices(rig.halRigConfig(), std::move(turntable), std::move(illumination),
                               std::move(detection), std::move(wheel), std::move(camera));
}

/// The rig config brrdfd would be given for a SimRig's endpoints (deploy/rig/sim.toml, with the
/// ports the test's simulator took and the small camera's focal length).
hal::RigConfig servedRigConfig(const sim::SimRigEndpoints& at, const hal::RigConfig& like) {
  const std::string toml =
      "[geometry]\nfocal_px = " + std::to_string(like.geometry.focalPx) + "\n"
      "[turntable]\nuri = \"modbus-tcp://127.0.0.1:" + std::to_string(at.modbusTcp) + "?unit=1\"\n"
      "[illumination_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.illuminationFilterTcp) + "\"\n"
      "[detection_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.detectionFilterTcp) + "\"\n"
      "[led_wheel]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.wheelTcp) + "\"\nopen_slot = 1\ndark_slot = 6\n"
      "[[led_wheel.leds]]\nslot = 2\nnominal_nm = 380\n"
      "[[led_wheel.leds]]\nslot = 3\nnominal_nm = 370\n"
      "[[led_wheel.leds]]\nslot = 4\nnominal_nm = 390\n"
      "[[led_wheel.leds]]\nslot = 5\nnominal_nm = 400\n"
      "[camera]\nuri = \"gige://127.0.0.1\"\nframe_timeout_s = 10\n";
  return opened(hal::parseRigConfig(toml, "served-sim.toml"));
}

/// What a run through a hal::Rig recorded: every frame, and the rig clock (turntable register
/// 0x0200, ms) after every step.
struct Record {
  std::vector<hal::Frame> frames;
  std::vector<std::uint32_t> rigTimesMs;
};

struct Pair {
  double excitationNm, emissionNm;
};

/// A run engine's steps on any hal::Rig: home, moves, pair selections (the wheel to the slot the
/// rig config gives λi, the illumination filter on the xenon path only, then the detection
/// filter; unchanged devices skipped, as the engine skips them), exposure brackets. Charges the
/// same operations to `ledger` (from after the homing: the ledger starts at the home position).
Record runSteps(hal::Rig& rig, sim::RigTimeLedger& ledger) {
  REQUIRE(rig.allOpen());
  Record record;
  const auto stamp = [&] {
    const hal::Result<hal::TurntableState> s = rig.turntable()->state();
    REQUIRE(s.ok());
    record.rigTimesMs.push_back(s->rigTimeMs);
  };
  requireOk(rig.turntable()->home());
  requireOk(rig.turntable()->waitUntilInPosition(60s));
  stamp();
  int slot = -1;
  double illuminationNm = NAN, detectionNm = NAN;
  const auto selectPair = [&](const Pair& p) {
    const hal::Result<int> want = rig.config().slotForExcitation(p.excitationNm, rig.illuminationFilter()->range().minNm);
    REQUIRE(want.ok());
    if (want.value() != slot) requireOk(rig.ledWheel()->select(want.value(), 10s));
    slot = want.value();
    if (slot == rig.config().ledWheel.openSlot && illuminationNm != p.excitationNm)
      requireOk(rig.illuminationFilter()->tune(p.excitationNm, 2s));
    if (slot == rig.config().ledWheel.openSlot) illuminationNm = p.excitationNm;
    if (detectionNm != p.emissionNm) requireOk(rig.detectionFilter()->tune(p.emissionNm, 2s));
    detectionNm = p.emissionNm;
    ledger.selectPair(p.excitationNm, p.emissionNm);
    stamp();
  };
  const auto bracket = [&](std::initializer_list<double> exposuresUs) {
    for (const double us : exposuresUs) {
      requireOk(rig.camera()->setExposureUs(us));
      record.frames.push_back(opened(rig.camera()->snap(10s)));
      ledger.expose(us);
      stamp();
    }
  };
  const auto moveTo = [&](double deg) {
    requireOk(rig.turntable()->moveTo(deg));
    requireOk(rig.turntable()->waitUntilInPosition(60s));
    ledger.moveTo(deg);
    stamp();
  };
  moveTo(42.35);
  selectPair({380.0, 480.0});  // the LED, re-emitted green
  bracket({20000.0, 80000.0});
  selectPair({460.0, 540.0});  // xenon through the illumination filter, off-diagonal
  bracket({50000.0, 200000.0, 400000.0});
  selectPair({560.0, 560.0});  // diagonal
  bracket({5000.0});
  moveTo(118.0);
  bracket({5000.0, 20000.0});
  selectPair({370.0, 560.0});  // another LED; the detection filter stays
  bracket({100000.0});
  return record;
}

}  // namespace

TEST_CASE("in-process: the turntable moves, homes and alarms as the Modbus driver reports it", "[sim][inprocess]") {
  sim::InProcessRig rig(material("spectralon"), smallConfig(), kSeed);
  auto table = opened(rig.openTurntable());
  const sim::Turntable& model = rig.model().turntable();

  hal::TurntableState s = opened(table->state());
  CHECK(s.positionDeg == 0.0);
  CHECK(s.inPosition);
  CHECK(s.ready);
  CHECK_FALSE(s.moving);
  CHECK(s.rigTimeMs == 0);
  CHECK(opened(table->identity()).uri == "inprocess://turntable");

  // The driver's soft limits (the stage's): refused before anything moves.
  const hal::Status far = table->moveTo(171.0);
  REQUIRE_FALSE(far.ok());
  CHECK(far.error().code == hal::ErrorCode::kOutOfRange);
  CHECK_THAT(far.error().message, Contains("171.00°") && Contains("5.00°…170.00°"));
  CHECK(table->moveTo(NAN).error().code == hal::ErrorCode::kOutOfRange);

  // Angles in 0.01° as the Modbus driver sends them; the move is charged on the stepped clock.
  requireOk(table->moveTo(42.3449));
  requireOk(table->waitUntilInPosition(1s));
  CHECK(model.positionDeg() == 42.34);
  CHECK(model.targetDeg() == 42.34);
  CHECK(rig.clock().nowS() == Approx(sim::Turntable::trapezoidDurationS(42.34, 20.0, 40.0, 40.0)).margin(1e-12));
  s = opened(table->state());
  CHECK(s.positionDeg == 42.34);
  CHECK(s.rigTimeMs == static_cast<std::uint32_t>(std::llround(rig.clock().nowS() * 1000.0)));

  // Home: the home speed and acceleration, to 0°.
  requireOk(table->home());
  requireOk(table->waitUntilInPosition(1s));
  CHECK(model.positionDeg() == 0.0);
  CHECK(model.homed());

  // An alarm refuses moves, is reported with its code, and ALM-RST clears it.
  rig.model().turntable().raiseAlarm(sim::turntable_alarm::kSoftwareOvertravel);
  const hal::Status refused = table->moveTo(30.0);
  REQUIRE_FALSE(refused.ok());
  CHECK(refused.error().code == hal::ErrorCode::kAlarm);
  CHECK_THAT(refused.error().message, Contains("0x67") && Contains("software overtravel"));
  CHECK(opened(table->state()).alarmCode == 0x67);
  CHECK_FALSE(opened(table->state()).ready);
  requireOk(table->resetAlarm());
  requireOk(table->moveTo(30.0));
  requireOk(table->waitUntilInPosition(1s));
  CHECK(model.positionDeg() == 30.0);
}

TEST_CASE("in-process: filters open, tune and latch errors as the VariSpec driver reports them", "[sim][inprocess]") {
  sim::InProcessRig rig(material("spectralon"), smallConfig(), kSeed);
  auto illumination = opened(rig.openIlluminationFilter());
  auto detection = opened(rig.openDetectionFilter());
  // Opening initialises (I1: 1 s of rig time each, one after the other, as the driver waits).
  CHECK(rig.clock().nowS() == 2.0);
  CHECK(illumination->range().minNm == 400.0);
  CHECK(illumination->range().maxNm == 720.0);
  const hal::DeviceIdentity id = opened(detection->identity());
  CHECK(id.serial == "50002");
  CHECK(id.model == "VariSpec LCTF 400.00-720.00 nm");
  CHECK(id.uri == "inprocess://detection-filter");

  CHECK(detection->tune(399.0, 2s).error().code == hal::ErrorCode::kOutOfRange);
  // "W %.3f": the model gets the wavelength to 3 decimals, and the settle by its step.
  const double before = rig.clock().nowS();
  requireOk(detection->tune(480.0004, 2s));
  CHECK(rig.model().detectionFilter().wavelengthNm() == 480.0);
  CHECK(opened(detection->wavelengthNm()) == 480.0);
  CHECK(rig.clock().nowS() - before == Approx(rig.model().detectionFilter().settleTimeS(70.0)).margin(1e-12));
  CHECK_FALSE(rig.model().detectionFilter().settling());

  // A failed tune latches an error: read (R?), cleared (R1), reported with its code.
  rig.model().illuminationFilter().failNextTunes(1);
  const hal::Status failed = illumination->tune(500.0, 2s);
  REQUIRE_FALSE(failed.ok());
  CHECK(failed.error().code == hal::ErrorCode::kDeviceError);
  CHECK_THAT(failed.error().message, Contains("error 20") && Contains("W 500.000"));
  CHECK(rig.model().illuminationFilter().errorCode() == 0);
  requireOk(illumination->tune(500.0, 2s));
  CHECK(opened(illumination->wavelengthNm()) == 500.0);
}

TEST_CASE("in-process: the wheel selects slots, and a stalled one times out as the FW102C driver reports it",
          "[sim][inprocess]") {
  sim::InProcessRig rig(material("spectralon"), smallConfig(), kSeed);
  auto wheel = opened(rig.openLedWheel());
  CHECK(wheel->slotCount() == 6);
  CHECK(opened(wheel->position()) == 1);
  const hal::DeviceIdentity id = opened(wheel->identity());
  CHECK(id.model == "THORLABS FW102C/FW212C Filter Wheel");
  CHECK(id.firmware == "1.04");

  CHECK(wheel->select(7, 1s).error().code == hal::ErrorCode::kOutOfRange);
  requireOk(wheel->select(3, 1s));
  CHECK(opened(wheel->position()) == 3);
  CHECK(rig.model().wheel().position() == 3);
  CHECK(rig.clock().nowS() == Approx(2 * rig.model().config().wheel.slotMoveSFast).margin(1e-12));
  requireOk(wheel->select(3, 1s));  // already there: the prompt at once, no rig time
  CHECK(rig.clock().nowS() == Approx(2 * rig.model().config().wheel.slotMoveSFast).margin(1e-12));

  rig.model().wheel().setStalled(true);
  const hal::Status stalled = wheel->select(5, 1s);
  REQUIRE_FALSE(stalled.ok());
  CHECK(stalled.error().code == hal::ErrorCode::kTimeout);
  CHECK_THAT(stalled.error().message, Contains("slot 5") && Contains("reports slot 3"));
  rig.model().wheel().clearFaults();
  requireOk(wheel->select(5, 1s));
  CHECK(opened(wheel->position()) == 5);
}

TEST_CASE("in-process: the camera is Mono16 at the sensor size, keeps whole µs and books every frame",
          "[sim][inprocess]") {
  sim::InProcessRig rig(material("spectralon"), smallConfig(), kSeed);
  auto camera = opened(rig.openCamera());
  const hal::SensorInfo info = opened(camera->sensorInfo());
  CHECK(info.widthPx == kWidthPx);
  CHECK(info.heightPx == kHeightPx);
  CHECK(info.pixelFormat == "Mono16");
  CHECK(info.minExposureUs == 10.0);
  CHECK(info.maxExposureUs == 60e6);
  CHECK(opened(camera->temperatureC()) == std::optional<double>(-10.0));
  CHECK(camera->setExposureUs(5.0).error().code == hal::ErrorCode::kOutOfRange);

  // The power-up exposure, then one set with a fraction the camera cuts off.
  const hal::Frame first = opened(camera->snap(1s));
  CHECK(first.exposureUs == 10000.0);
  CHECK(rig.clock().nowS() == Approx(0.01 + 0.35).margin(1e-12));
  requireOk(camera->setExposureUs(1234.7));
  const double before = rig.clock().nowS();
  const hal::Frame frame = opened(camera->snap(1s));
  CHECK(frame.exposureUs == 1234.0);
  CHECK(rig.clock().nowS() - before == Approx(1234e-6 + 0.35).margin(1e-12));
  CHECK(frame.widthPx == kWidthPx);
  CHECK(frame.pixels.size() == static_cast<std::size_t>(kWidthPx * kHeightPx));
  CHECK(rig.framesExposed() == 2);
  CHECK(first.frameId == 65401);  // GVSP block ids as Aravis reports the GigE camera's
  CHECK(frame.frameId == 65402);
  // The pixels are the renderer's for the state at trigger time and frame index 1.
  std::vector<std::uint16_t> expected(frame.pixels.size());
  rig.model().renderer().render(rig.model().frameState(1234.0, 1), expected);
  CHECK(frame.pixels == expected);
  // The 16-bit block id wraps past 65535 to 1, never 0.
  requireOk(camera->setExposureUs(10.0));
  std::uint64_t id = 0;
  for (int i = 2; i <= 135; ++i) id = opened(camera->snap(1s)).frameId;
  CHECK(id == 1);
}

TEST_CASE("in-process: the rig config describes the simulator as deploy/rig/sim.toml does", "[sim][inprocess]") {
  sim::InProcessRig rig(material("spectralon"), sim::SimRigConfig::defaults(), kSeed);
  const hal::RigConfig c = rig.halRigConfig();
  const hal::RigConfig file = opened(hal::loadRigConfig(std::filesystem::path(BRRDF_MATERIALS_DIR).parent_path().parent_path() /
                                                        "deploy" / "rig" / "sim.toml"));
  CHECK(c.geometry.sphereRadiusMm == file.geometry.sphereRadiusMm);
  CHECK(c.geometry.cameraDistanceMm == file.geometry.cameraDistanceMm);
  CHECK(c.geometry.focalPx == file.geometry.focalPx);
  CHECK(c.geometry.lightDistanceMm == file.geometry.lightDistanceMm);
  CHECK(c.geometry.lightElevationDeg == file.geometry.lightElevationDeg);
  CHECK(c.turntable.speedDegPerS == file.turntable.speedDegPerS);
  CHECK(c.turntable.accelDegPerS2 == file.turntable.accelDegPerS2);
  CHECK(c.turntable.minDeg == file.turntable.minDeg);
  CHECK(c.turntable.maxDeg == file.turntable.maxDeg);
  CHECK(c.ledWheel.openSlot == file.ledWheel.openSlot);
  CHECK(c.ledWheel.darkSlot == file.ledWheel.darkSlot);
  REQUIRE(c.ledWheel.leds.size() == file.ledWheel.leds.size());
  for (std::size_t i = 0; i < c.ledWheel.leds.size(); ++i) {
    CHECK(c.ledWheel.leds[i].slot == file.ledWheel.leds[i].slot);
    CHECK(c.ledWheel.leds[i].nominalNm == file.ledWheel.leds[i].nominalNm);
  }
  // The small camera's focal length is the one its frames are formed with.
  sim::InProcessRig small(material("spectralon"), smallConfig(), kSeed);
  CHECK(small.halRigConfig().geometry.focalPx == Approx(10000.0 * kWidthPx / 1360.0));

  // A rig built from the in-process devices reports each one's identity.
  hal::Rig halRig = inProcessHalRig(small);
  REQUIRE(halRig.allOpen());
  REQUIRE(halRig.reports().size() == 5);
  CHECK(halRig.reports()[0].uri == "inprocess://turntable");
  CHECK_THAT(halRig.reports()[1].detail, Contains("VariSpec LCTF 400.00-720.00 nm") && Contains("serial 50001"));
  CHECK_THAT(halRig.reports()[3].detail, Contains("FW102C"));
  CHECK_THAT(halRig.reports()[4].detail, Contains("SimCam"));
  const auto& probed = halRig.probe();
  for (const hal::DeviceReport& r : probed) {
    INFO(r.role << ": " << r.detail);
    CHECK(r.ok);
  }
  CHECK_THAT(probed[4].detail, Contains("136×102 Mono16"));

  // Rig::fromDevices without a device: reported missing, the others usable.
  hal::Rig partial = hal::Rig::fromDevices(small.halRigConfig(), opened(small.openTurntable()), nullptr, nullptr,
                                           nullptr, nullptr);
  CHECK_FALSE(partial.allOpen());
  CHECK(partial.reports()[0].ok);
  CHECK_FALSE(partial.reports()[4].ok);
  CHECK(partial.camera() == nullptr);
  CHECK(partial.turntable() != nullptr);
}

TEST_CASE("in-process: the rig time of a run is what the rig-time ledger charges for it", "[sim][inprocess][rig_time]") {
  sim::InProcessRig rig(material("fluorescent-yellow"), smallConfig(), kSeed);
  hal::Rig halRig = inProcessHalRig(rig);
  sim::RigTimeLedger ledger(rig.model().config(), rig.options().motion);
  const double openedS = rig.clock().nowS();
  CHECK(openedS == 2.0);  // the filters' initialisation: not a measurement, not in the ledger
  const Record record = runSteps(halRig, ledger);
  const double runS = rig.clock().nowS() - openedS;
  INFO("in-process " << runS << " s, ledger " << ledger.totalS() << " s");
  CHECK(std::abs(runS - ledger.totalS()) <= 1e-9);
  CHECK(ledger.totalS() > 9.0);  // ~7.6 s of motion, ~4 s of frames
  CHECK(record.frames.size() == 9);
  CHECK(record.rigTimesMs.back() == static_cast<std::uint32_t>(std::llround(rig.clock().nowS() * 1000.0)));
}

/// Frames of two runs of runSteps, compared pixel for pixel.
void requireIdenticalFrames(const Record& wire, const Record& local) {
  REQUIRE(wire.frames.size() == local.frames.size());
  for (std::size_t i = 0; i < wire.frames.size(); ++i) {
    INFO("frame " << i << " at " << local.frames[i].exposureUs << " µs");
    CHECK(wire.frames[i].exposureUs == local.frames[i].exposureUs);
    CHECK(wire.frames[i].frameId == local.frames[i].frameId);
    REQUIRE(wire.frames[i].pixels.size() == local.frames[i].pixels.size());
    std::size_t differing = 0;
    for (std::size_t k = 0; k < local.frames[i].pixels.size(); ++k)
      differing += wire.frames[i].pixels[k] != local.frames[i].pixels[k] ? 1 : 0;
    CHECK(differing == 0);
  }
  // Not a dark run: the frames carry the fluorescent sample.
  std::uint64_t sum = 0;
  for (const std::uint16_t v : local.frames[2].pixels) sum += v;
  CHECK(static_cast<double>(sum) / static_cast<double>(local.frames[2].pixels.size()) > 150.0);
}

TEST_CASE("in-process and through the HAL drivers over the protocols: bit-identical frames, identical rig time",
          "[sim][inprocess][gige]") {
  // The same operations twice: through the real drivers (Modbus TCP, VariSpec and FW102C over
  // TCP, Aravis) against a SimRig on loopback on a stepped clock, and in-process.
  sim::SimRigOptions options;
  options.config = smallConfig();
  options.clockMode = sim::ClockMode::kStepped;
  options.seed = kSeed;
  options.anyPorts = true;
  options.servePtys = false;
  sim::SimRig served(material("fluorescent-yellow"), options);
  sim::InProcessRig inProcess(material("fluorescent-yellow"), smallConfig(), kSeed);

  hal::Rig overWire = hal::Rig::open(servedRigConfig(served.endpointInfo(), inProcess.halRigConfig()));
  for (const hal::DeviceReport& r : overWire.reports()) INFO(r.role << ": " << r.detail);
  REQUIRE(overWire.allOpen());
  hal::Rig direct = inProcessHalRig(inProcess);
  // Opening cost the same rig time both ways (the filters' I1), and the devices say the same.
  CHECK(served.clock().nowS() == inProcess.clock().nowS());
  CHECK(opened(overWire.camera()->sensorInfo()).minExposureUs == opened(direct.camera()->sensorInfo()).minExposureUs);
  CHECK(opened(overWire.camera()->sensorInfo()).maxExposureUs == opened(direct.camera()->sensorInfo()).maxExposureUs);
  CHECK(opened(overWire.camera()->sensorInfo()).widthPx == opened(direct.camera()->sensorInfo()).widthPx);
  CHECK(overWire.detectionFilter()->range().minNm == direct.detectionFilter()->range().minNm);
  CHECK(overWire.detectionFilter()->range().maxNm == direct.detectionFilter()->range().maxNm);
  CHECK(overWire.ledWheel()->slotCount() == direct.ledWheel()->slotCount());
  CHECK(opened(overWire.camera()->temperatureC()) == opened(direct.camera()->temperatureC()));

  sim::RigTimeLedger wireLedger(options.config), directLedger(options.config);
  const double openedS = inProcess.clock().nowS();
  const Record wire = runSteps(overWire, wireLedger);
  const Record local = runSteps(direct, directLedger);

  requireIdenticalFrames(wire, local);
  CHECK(wire.rigTimesMs == local.rigTimesMs);
  CHECK(served.clock().nowS() == inProcess.clock().nowS());
  CHECK(std::abs((inProcess.clock().nowS() - openedS) - directLedger.totalS()) <= 1e-9);
  CHECK(std::abs((served.clock().nowS() - openedS) - wireLedger.totalS()) <= 1e-9);
}

TEST_CASE("through the drivers against brrdf-sim's default scaled clock: still the in-process pixels",
          "[sim][inprocess][gige]") {
  // Pixels depend on the state at trigger time, not on the clock: the engine waits for every
  // device, so β is the move's end point, the wheel on its slot, the filters on their bands, and
  // the noise is fixed by (seed, frame index). Only the rig time differs (the client's think time).
  sim::SimRigOptions options;
  options.config = smallConfig();
  options.timeScale = 1000.0;
  options.seed = kSeed;
  options.anyPorts = true;
  options.servePtys = false;
  sim::SimRig served(material("fluorescent-yellow"), options);
  sim::InProcessRig inProcess(material("fluorescent-yellow"), smallConfig(), kSeed);
  hal::Rig overWire = hal::Rig::open(servedRigConfig(served.endpointInfo(), inProcess.halRigConfig()));
  REQUIRE(overWire.allOpen());
  hal::Rig direct = inProcessHalRig(inProcess);
  sim::RigTimeLedger wireLedger(options.config), directLedger(options.config);
  const double openedS = served.clock().nowS();
  const Record wire = runSteps(overWire, wireLedger);
  const Record local = runSteps(direct, directLedger);
  requireIdenticalFrames(wire, local);
  CHECK(served.clock().nowS() - openedS >= directLedger.totalS() - 1e-6);  // plus think time at 1×
}
