// test_rig.cpp — a rig config against the whole simulator: every device opens and reports.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "brrdf/hal/rig.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/rig.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

sim::SimRigOptions simOptions() {
  sim::SimRigOptions o;
  o.config = sim::SimRigConfig::defaults().withResolution(136, 102);
  o.timeScale = 1000;
  o.anyPorts = true;
  o.servePtys = true;
  return o;
}

std::string rigToml(const sim::SimRigEndpoints& at, const std::string& detectionUri) {
  return "[turntable]\nuri = \"modbus-tcp://127.0.0.1:" + std::to_string(at.modbusTcp) + "?unit=1\"\n"
         "[illumination_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.illuminationFilterTcp) + "\"\n"
         "[detection_filter]\nuri = \"" + detectionUri + "\"\n"
         "[led_wheel]\nuri = \"tty://" + at.wheelPty + "?baud=115200\"\n"
         "[[led_wheel.leds]]\nslot = 2\nnominal_nm = 380\n"
         "[camera]\nuri = \"gige://127.0.0.1\"\nframe_timeout_s = 5\n";
}

}  // namespace

TEST_CASE("a rig config opens all four simulated devices and probes them", "[hal][rig][gige]") {
  sim::SimRig simulator(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), simOptions());
  const sim::SimRigEndpoints at = simulator.endpointInfo();
  const std::string detection = "tty://" + at.detectionFilterPty + "?baud=115200";
  const hal::Result<hal::RigConfig> config = hal::parseRigConfig(rigToml(at, detection), "test-rig.toml");
  REQUIRE(config.ok());
  hal::Rig rig = hal::Rig::open(config.value());
  for (const hal::DeviceReport& r : rig.reports()) INFO(r.role << ": " << r.detail);
  REQUIRE(rig.allOpen());
  const auto& reports = rig.probe();
  REQUIRE(reports.size() == 5);
  for (const hal::DeviceReport& r : reports) {
    INFO(r.role << ": " << r.detail);
    CHECK(r.ok);
  }
  CHECK_THAT(reports[0].detail, Contains("at 0.00°"));
  CHECK_THAT(reports[1].detail, Contains("range 400.0–720.0 nm"));
  CHECK_THAT(reports[2].detail, Contains("range 400.0–720.0 nm"));
  CHECK_THAT(reports[3].detail, Contains("6 slots") && Contains("at slot 1"));
  CHECK_THAT(reports[4].detail, Contains("136×102 Mono16"));
  // The devices work through the interfaces: a move, a tune, a frame.
  REQUIRE(rig.turntable()->moveTo(30.0).ok());
  REQUIRE(rig.turntable()->waitUntilInPosition(std::chrono::seconds(5)).ok());
  CHECK(simulator.turntable().positionDeg() == Approx(30.0));
  REQUIRE(rig.detectionFilter()->tune(600.0, std::chrono::seconds(5)).ok());
  CHECK(simulator.detectionFilter().wavelengthNm() == Approx(600.0));
  REQUIRE(rig.camera()->setExposureUs(50000).ok());
  const hal::Result<hal::Frame> frame = rig.camera()->snap(std::chrono::seconds(5));
  REQUIRE(frame.ok());
  CHECK(frame->pixels.size() == 136u * 102u);
}

// [gige]: Rig::open still tries gige://127.0.0.1 — it must not grab another test's camera.
TEST_CASE("a device that does not answer is named, the others still open", "[hal][rig][gige]") {
  sim::SimRigOptions options = simOptions();
  options.serveCamera = false;
  sim::SimRig simulator(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), options);
  const sim::SimRigEndpoints at = simulator.endpointInfo();
  // Port 9 (discard) on loopback: nothing listens there in a test sandbox.
  const hal::Result<hal::RigConfig> config = hal::parseRigConfig(rigToml(at, "tcp://127.0.0.1:9"), "test-rig.toml");
  REQUIRE(config.ok());
  hal::Rig rig = hal::Rig::open(config.value());
  CHECK_FALSE(rig.allOpen());
  const auto& reports = rig.reports();
  CHECK(reports[0].ok);   // turntable
  CHECK(reports[1].ok);   // illumination filter
  CHECK_FALSE(reports[2].ok);
  CHECK_THAT(reports[2].detail, Contains("127.0.0.1:9"));
  CHECK(reports[3].ok);   // wheel on its pty
  CHECK_FALSE(reports[4].ok);  // no camera served
  CHECK(rig.detectionFilter() == nullptr);
}
