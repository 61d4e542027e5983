// test_rig.cpp — the whole virtual rig over its real protocols: move over Modbus, tune over
// ASCII, grab through Aravis; the frame carries the model's radiance within the model's noise.
#include <catch2/catch.hpp>

#include <modbus.h>

#include <cmath>
#include <thread>

#include "aravis_test_client.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/modbus_server.hpp"
#include "brrdf/sim/rig.hpp"
#include "protocol_test_util.hpp"

using namespace brrdf::sim;
using namespace std::chrono_literals;
using Catch::Matchers::Contains;

namespace {

SimRigOptions smallRigOptions() {
  SimRigOptions o;
  o.config = SimRigConfig::defaults().withResolution(340, 256);
  o.timeScale = 1000;
  o.anyPorts = true;
  o.servePtys = false;
  o.seed = 77;
  return o;
}

std::uint32_t read32(modbus_t* ctx, int address) {
  std::uint16_t regs[2] = {0, 0};
  REQUIRE(modbus_read_registers(ctx, address, 2, regs) == 2);
  return (std::uint32_t{regs[0]} << 16) | regs[1];
}

void write32(modbus_t* ctx, int address, std::int32_t value) {
  const auto v = static_cast<std::uint32_t>(value);
  const std::uint16_t regs[2] = {static_cast<std::uint16_t>(v >> 16), static_cast<std::uint16_t>(v & 0xffff)};
  REQUIRE(modbus_write_registers(ctx, address, 2, regs) == 2);
}

/// Moves the turntable over Modbus TCP as a driver would, polling until in position.
void moveTo(std::uint16_t port, double betaDeg) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  REQUIRE(ctx != nullptr);
  modbus_set_slave(ctx, 1);
  modbus_set_response_timeout(ctx, 1, 0);
  REQUIRE(modbus_connect(ctx) == 0);
  write32(ctx, az_reg::kOperationType, 1);
  write32(ctx, az_reg::kTargetPosition, static_cast<std::int32_t>(std::lround(betaDeg * 100)));
  write32(ctx, az_reg::kSpeed, 2000);  // 20 °/s
  write32(ctx, az_reg::kAccel, 4000);
  write32(ctx, az_reg::kDecel, 4000);
  write32(ctx, az_reg::kTrigger, 1);
  bool inPosition = false;
  for (int i = 0; i < 500 && !inPosition; ++i) {
    const std::uint32_t status = read32(ctx, az_reg::kOutputStatus);
    inPosition = (status & az_bit::kInPos) && !(status & az_bit::kMove);
    if (!inPosition) std::this_thread::sleep_for(2ms);
  }
  REQUIRE(inPosition);
  CHECK(static_cast<std::int32_t>(read32(ctx, az_reg::kFeedbackPosition)) == std::lround(betaDeg * 100));
  modbus_close(ctx);
  modbus_free(ctx);
}

/// Initialises and tunes a VariSpec over TCP, waiting for '>' (ready).
void tune(std::uint16_t port, double nm) {
  using namespace brrdf::sim::test;
  TestFd fd = connectLoopback(port);
  REQUIRE(sendAll(fd.get(), "I1\r"));
  CHECK(readLike(fd.get(), "I1\r") == "I1\r");
  char command[32];
  std::snprintf(command, sizeof command, "W %.3f\r", nm);
  bool ready = false;
  for (int i = 0; i < 400 && !ready; ++i) {  // initialise, then settle: poll busy
    REQUIRE(sendAll(fd.get(), "!"));
    ready = readLike(fd.get(), "!>") == "!>";
    if (!ready) std::this_thread::sleep_for(2ms);
  }
  REQUIRE(ready);
  REQUIRE(sendAll(fd.get(), command));
  CHECK(readLike(fd.get(), command) == command);
  ready = false;
  for (int i = 0; i < 400 && !ready; ++i) {
    REQUIRE(sendAll(fd.get(), "!"));
    ready = readLike(fd.get(), "!>") == "!>";
    if (!ready) std::this_thread::sleep_for(2ms);
  }
  REQUIRE(ready);
}

/// Grabs one software-triggered Mono16 frame through Aravis.
std::vector<std::uint16_t> grab(double exposureUs) {
  using brrdf::sim::testing::Client;
  Client client("127.0.0.1");
  client.set("PixelFormat", "Mono16");
  client.set("TriggerMode", "On");
  client.set("TriggerSource", "Software");
  client.setExposureUs(exposureUs);
  client.start();
  std::this_thread::sleep_for(50ms);
  REQUIRE(client.trigger());
  const auto frame = client.pop(5000ms);
  REQUIRE(frame.has_value());
  REQUIRE(frame->status == ARV_BUFFER_STATUS_SUCCESS);
  std::vector<std::uint16_t> pixels(frame->bytes.size() / 2);
  std::memcpy(pixels.data(), frame->bytes.data(), pixels.size() * 2);
  return pixels;
}

/// z-scores of a frame against the model's expectation for the rig's current state.
void requireFrameMatchesModel(SimRig& rig, const std::vector<std::uint16_t>& frame, double exposureUs,
                              double minMeanSignalDn) {
  const SensorConfig& sensor = rig.renderer().config().sensor;
  const std::vector<float> rate = rig.renderer().signalRate(rig.frameState(exposureUs, 0));
  REQUIRE(frame.size() == rate.size());
  const double t = exposureUs * 1e-6, k = sensor.conversionGainDnPerElectron;
  double sumZ = 0, sumZ2 = 0, signalDn = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < rate.size(); ++i) {
    if (rate[i] <= 0.0f) continue;
    const double electrons = (double{rate[i]} + sensor.darkCurrentEPerS) * t;
    if (electrons > 0.9 * sensor.fullWellElectrons) continue;
    const double mean = sensor.blackLevelDn + k * electrons;
    const double sd = std::sqrt(k * k * electrons + sensor.readNoiseDn * sensor.readNoiseDn + 1.0 / 12);
    const double z = (static_cast<double>(frame[i]) - mean) / sd;
    sumZ += z;
    sumZ2 += z * z;
    signalDn += k * electrons;
    ++n;
  }
  REQUIRE(n > 5000);
  const double meanZ = sumZ / static_cast<double>(n);
  const double sdZ = std::sqrt(sumZ2 / static_cast<double>(n) - meanZ * meanZ);
  INFO("pixels " << n << ", mean signal " << signalDn / static_cast<double>(n) << " DN, z mean " << meanZ
                 << " sd " << sdZ);
  CHECK(signalDn / static_cast<double>(n) > minMeanSignalDn);  // a real signal, not just the floor
  CHECK(std::abs(meanZ) < 0.05);
  CHECK(sdZ > 0.95);
  CHECK(sdZ < 1.05);
}

}  // namespace

TEST_CASE("Spectralon through Modbus, VariSpec and Aravis carries the model's radiance", "[sim][rig][gige]") {
  SimRig rig(loadMaterial("spectralon", BRRDF_MATERIALS_DIR), smallRigOptions());
  const SimRigEndpoints at = rig.endpointInfo();
  const double rigStartS = rig.clock().nowS();
  moveTo(at.modbusTcp, 70.0);
  // 70° at 20 °/s with 40 °/s² ramps: 3.5 s cruise + 0.5 s of ramps, on the rig clock.
  CHECK(rig.clock().nowS() - rigStartS >= 4.0);
  CHECK(rig.turntable().positionDeg() == Approx(70.0));
  tune(at.illuminationFilterTcp, 560.0);
  tune(at.detectionFilterTcp, 560.0);
  CHECK(rig.frameState(1, 0).illuminationNm == Approx(560.0));
  const double beforeGrabS = rig.clock().nowS();
  const double exposureUs = 200000;
  const std::vector<std::uint16_t> frame = grab(exposureUs);
  // The exposure and readout were spent on the rig clock (the render itself was not).
  CHECK(rig.clock().nowS() - beforeGrabS >= exposureUs * 1e-6 + rig.renderer().config().sensor.readoutS);
  requireFrameMatchesModel(rig, frame, exposureUs, 1000.0);
}

TEST_CASE("a fluorescent sample's off-diagonal frame carries the model's reradiation", "[sim][rig][gige]") {
  SimRig rig(loadMaterial("fluorescent-yellow", BRRDF_MATERIALS_DIR), smallRigOptions());
  const SimRigEndpoints at = rig.endpointInfo();
  moveTo(at.modbusTcp, 30.0);
  tune(at.illuminationFilterTcp, 460.0);  // absorbed …
  tune(at.detectionFilterTcp, 540.0);     // … and re-emitted green-yellow
  const double exposureUs = 2.0e6;
  requireFrameMatchesModel(rig, grab(exposureUs), exposureUs, 100.0);
}

TEST_CASE("the control socket reports status and injects faults", "[sim][rig]") {
  SimRigOptions options = smallRigOptions();
  options.serveCamera = false;
  SimRig rig(loadMaterial("spectralon", BRRDF_MATERIALS_DIR), options);
  CHECK_THAT(rig.control("status"), Contains("ok rig_time_s=") && Contains("beta_deg=0.000"));
  CHECK_THAT(rig.control("fault wheel stall on"), Contains("ok"));
  CHECK(rig.wheel().stalled());
  CHECK_THAT(rig.control("fault turntable alarm 67"), Contains("ok"));
  CHECK(rig.turntable().alarmCode() == 0x67);
  CHECK_THAT(rig.control("fault turntable alarm zz"), Contains("error: alarm code"));
  // Mechanical faults: what the table does with them is test_turntable.cpp's; here the parsing.
  CHECK_THAT(rig.control("fault turntable slip 0.3 at 50"), Contains("ok"));
  CHECK_THAT(rig.control("fault turntable offset -0.25"), Contains("ok"));
  CHECK_THAT(rig.control("fault turntable backlash 0.1"), Contains("ok"));
  CHECK_THAT(rig.control("fault turntable backlash -0.1"), Contains("error: backlash must be"));
  CHECK_THAT(rig.control("fault turntable offset 20"), Contains("|DEG| ≤ 10"));
  CHECK_THAT(rig.control("fault turntable slip 0.3 near 50"), Contains("[at ANGLE]"));
  CHECK_THAT(rig.control("fault turntable offset"), Contains("error: cannot parse"));
  // The sample off the turntable axis (what the renderer does with it: test_sphere_check.cpp).
  CHECK_THAT(rig.control("fault sphere displaced 0.5 0 -0.25"), Contains("ok"));
  CHECK_THAT(rig.control("status"), Contains("sphere_displacement_mm=0.5000,0.0000,-0.2500"));
  CHECK_THAT(rig.control("fault sphere displaced 0.5 0"), Contains("error: expected 'fault sphere displaced DX DY DZ'"));
  CHECK_THAT(rig.control("fault sphere displaced 30 0 0"), Contains("|D| ≤ 20"));
  CHECK_THAT(rig.control("fault camera drop 2"), Contains("error: no camera"));
  CHECK_THAT(rig.control("fault filter detection slow 0.5"), Contains("error: cannot parse"));
  CHECK_THAT(rig.control("launch rockets"), Contains("error: unknown command"));
  CHECK_THAT(rig.control("fault clear"), Contains("ok"));
  CHECK_FALSE(rig.wheel().stalled());
  CHECK_THAT(rig.control("status"), Contains("sphere_displacement_mm=0.0000,0.0000,0.0000"));

  // The same over the socket, newline-terminated.
  using namespace brrdf::sim::test;
  TestFd fd = connectLoopback(rig.endpointInfo().controlTcp);
  REQUIRE(sendAll(fd.get(), "status\nhelp\n"));
  const std::string reply = readBytes(fd.get(), 3, 2000ms);
  CHECK(reply == "ok ");
}
