// test_rig_config.cpp — the rig config names every device by URI and refuses what it cannot use.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "brrdf/hal/rig_config.hpp"

using namespace brrdf::hal;
using Catch::Matchers::Contains;

TEST_CASE("a rig config lists devices by URI with LED slots", "[hal][rig-config]") {
  const Result<RigConfig> c = parseRigConfig(R"(
[turntable]
uri = "modbus-rtu:///dev/ttyUSB0?baud=115200&unit=2"
speed_deg_per_s = 15

[detection_filter]
uri = "usb://0403:6001?serial=A1B2"

[led_wheel]
uri = "tty:///dev/ttyUSB1?baud=115200"
open_slot = 1
[[led_wheel.leds]]
slot = 2
nominal_nm = 380

[camera]
uri = "aravis://Jenoptik-ProgRes-0042"

[geometry]
sphere_radius_mm = 25.4
light_distance_mm = 1200
)", "rig.toml");
  REQUIRE(c.ok());
  CHECK(c->turntable.uri == "modbus-rtu:///dev/ttyUSB0?baud=115200&unit=2");
  CHECK(c->turntable.speedDegPerS == 15.0);
  CHECK(c->geometry.sphereRadiusMm == 25.4);
  CHECK(c->geometry.lightDistanceMm == 1200.0);
  CHECK(c->geometry.cameraDistanceMm == 1000.0);  // default
  CHECK(c->illuminationFilter.uri == "tcp://127.0.0.1:7101");  // the simulator's default
  CHECK(c->detectionFilter.uri == "usb://0403:6001?serial=A1B2");
  CHECK(c->slotForExcitation(380, 400).value() == 2);
  CHECK(c->slotForExcitation(560, 400).value() == 1);
  const Result<int> none = c->slotForExcitation(390, 400);
  REQUIRE_FALSE(none.ok());
  CHECK_THAT(none.error().message, Contains("no LED on the wheel provides excitation at 390"));
}

TEST_CASE("rig config errors name the file, the key and the reason", "[hal][rig-config][bad-input]") {
  const auto error = [](std::string_view text) {
    const Result<RigConfig> c = parseRigConfig(text, "rig.toml");
    REQUIRE_FALSE(c.ok());
    CHECK(c.error().code == ErrorCode::kConfig);
    return c.error().what();
  };
  CHECK_THAT(error("[camera]\nurl = \"gige://127.0.0.1\"\n"), Contains("rig.toml: configuration error: camera.url: is not a known key"));
  CHECK_THAT(error("[turntable]\nspeed_deg_per_s = -3\n"), Contains("turntable.speed_deg_per_s: = -3"));
  CHECK_THAT(error("[turntable]\nmin_deg = 90\nmax_deg = 10\n"), Contains("max_deg: must exceed min_deg"));
  CHECK_THAT(error("[[led_wheel.leds]]\nslot = 1\nnominal_nm = 380\n"), Contains("used twice (or is the open or the dark slot)"));
  CHECK_THAT(error("[led_wheel]\ndark_slot = 6\n[[led_wheel.leds]]\nslot = 6\nnominal_nm = 380\n"),
             Contains("used twice (or is the open or the dark slot)"));
  CHECK_THAT(error("[led_wheel]\ndark_slot = 1\n"), Contains("led_wheel.dark_slot: is the open slot"));
  CHECK_THAT(error("[led_wheel]\nopen_slot = \"one\"\n"), Contains("led_wheel.open_slot: must be an integer"));
  CHECK_THAT(error("[camera\n"), Contains("line 1"));
  CHECK_THAT(error("[geometry]\nsphere_radius_mm = 50\ncamera_distance_mm = 40\n"),
             Contains("geometry.camera_distance_mm: must exceed the sphere radius"));
  const Result<RigConfig> missing = loadRigConfig("/nonexistent/rig.toml");
  REQUIRE_FALSE(missing.ok());
  CHECK_THAT(missing.error().what(), Contains("cannot open"));
}

TEST_CASE("[geometry]: intrinsics at the sensor's size and the sphere check's tolerance", "[hal][rig-config]") {
  const Result<RigConfig> defaults = parseRigConfig("", "rig.toml");
  REQUIRE(defaults.ok());
  CHECK(defaults->geometry.sensorWidthPx == 0);  // as delivered
  CHECK(std::isnan(defaults->geometry.principalXPx));
  CHECK(defaults->geometry.sphereToleranceDeg == 0.1);
  const Result<RigConfig> c = parseRigConfig(
      "[geometry]\nfocal_px = 10000\nsensor_width_px = 1360\nsensor_height_px = 1024\nprincipal_x_px = 681.5\n"
      "principal_y_px = 510.25\nsphere_tolerance_deg = 0\nlight_tolerance_deg = 0.25\n",
      "rig.toml");
  INFO((c.ok() ? std::string() : c.error().what()));
  REQUIRE(c.ok());
  CHECK(c->geometry.sensorWidthPx == 1360);
  CHECK(c->geometry.sensorHeightPx == 1024);
  CHECK(c->geometry.principalXPx == 681.5);
  CHECK(c->geometry.principalYPx == 510.25);
  CHECK(c->geometry.sphereToleranceDeg == 0.0);
  CHECK(defaults->geometry.lightToleranceDeg == 0.1);
  CHECK(c->geometry.lightToleranceDeg == 0.25);
  const Result<RigConfig> bad = parseRigConfig("[geometry]\nsensor_width_px = -5\n", "rig.toml");
  REQUIRE_FALSE(bad.ok());
  CHECK_THAT(bad.error().what(), Contains("geometry.sensor_width_px: = -5"));
  const Result<RigConfig> badTolerance = parseRigConfig("[geometry]\nsphere_tolerance_deg = 30\n", "rig.toml");
  REQUIRE_FALSE(badTolerance.ok());
  CHECK_THAT(badTolerance.error().what(), Contains("geometry.sphere_tolerance_deg"));
  const Result<RigConfig> badLight = parseRigConfig("[geometry]\nlight_tolerance_deg = -1\n", "rig.toml");
  REQUIRE_FALSE(badLight.ok());
  CHECK_THAT(badLight.error().what(), Contains("geometry.light_tolerance_deg"));
}

TEST_CASE("the example rig config of docs/hardware.md parses", "[hal][rig-config]") {
  std::ifstream in(std::filesystem::path(BRRDF_MATERIALS_DIR).parent_path().parent_path() / "docs" / "hardware.md");
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  const std::string doc = text.str();
  const auto section = doc.find("## The rig config");
  REQUIRE(section != std::string::npos);
  const auto begin = doc.find("```toml\n", section);
  const auto end = doc.find("```", begin + 8);
  REQUIRE(end != std::string::npos);
  const Result<RigConfig> c = parseRigConfig(doc.substr(begin + 8, end - begin - 8), "docs/hardware.md");
  INFO((c.ok() ? std::string() : c.error().what()));
  REQUIRE(c.ok());
  CHECK(c->camera.uri == "gige://192.168.10.20");
  CHECK(c->slotForExcitation(380, 400).value() == 2);
}

TEST_CASE("deploy/rig/sim.toml parses", "[hal][rig-config]") {
  const Result<RigConfig> c =
      loadRigConfig(std::filesystem::path(BRRDF_MATERIALS_DIR).parent_path().parent_path() / "deploy" / "rig" / "sim.toml");
  INFO((c.ok() ? std::string() : c.error().what()));
  REQUIRE(c.ok());
  CHECK(c->ledWheel.leds.size() == 4);
  CHECK(c->ledWheel.darkSlot == 6);  // the simulator's blank slot: dark frames
}

TEST_CASE("[spectral] and [calibration_target]: the transmission curves a calibration needs, checked", "[hal][rig-config]") {
  const Result<RigConfig> none = parseRigConfig("", "rig.toml");
  REQUIRE(none.ok());
  CHECK_FALSE(none->spectral.given);
  CHECK(none->calibrationTarget.name == "spectralon");
  CHECK(none->calibrationTarget.reflectance == 0.99);
  const Result<RigConfig> c = parseRigConfig(
      "[spectral]\nsource = [[300, 0.5], [800, 1.0]]\n[spectral.detection_filter]\nleakage = 2e-3\nfwhm_at_max_nm = 18\n"
      "side_lobe_level = 0.02\nside_lobe_offset_fwhm = 2.5\n"
      "[calibration_target]\nname = \"tile-7\"\nreflectance_spectrum = [[380, 0.97], [720, 0.99]]\n",
      "rig.toml");
  INFO((c.ok() ? std::string() : c.error().what()));
  REQUIRE(c.ok());
  CHECK(c->spectral.given);
  CHECK(c->spectral.source.size() == 2);
  CHECK(c->spectral.cameraQe.empty());
  CHECK(c->spectral.detectionFilter.leakage == 2e-3);
  CHECK(c->spectral.detectionFilter.fwhmAtMaxNm == 18);
  CHECK(c->spectral.illuminationFilter.leakage == 1e-4);
  CHECK(c->spectral.detectionFilter.sideLobeLevel == 0.02);
  CHECK(c->spectral.detectionFilter.sideLobeOffsetFwhm == 2.5);
  CHECK(c->spectral.illuminationFilter.sideLobeLevel == 0.0);
  CHECK(c->calibrationTarget.name == "tile-7");
  CHECK(c->calibrationTarget.reflectanceSpectrum.back().second == 0.99);
  const auto error = [](const std::string& toml) {
    const Result<RigConfig> r = parseRigConfig(toml, "rig.toml");
    return r.ok() ? std::string("(parsed)") : r.error().what();
  };
  CHECK_THAT(error("[spectral]\nsource = [[500, 1], [400, 1]]\n"), Contains("spectral.source: wavelengths must ascend"));
  CHECK_THAT(error("[spectral]\ncamera_qe = [[400, 1.5], [500, 0.5]]\n"), Contains("spectral.camera_qe: value 1.5"));
  CHECK_THAT(error("[spectral.illumination_filter]\nleakge = 1e-3\n"), Contains("spectral.illumination_filter.leakge: is not a known key"));
  CHECK_THAT(error("[calibration_target]\nreflectance = 2\n"), Contains("calibration_target.reflectance"));
  CHECK_THAT(error("[spectral.detection_filter]\nside_lobe_level = 0.5\n"), Contains("spectral.detection_filter.side_lobe_level"));
}

TEST_CASE("the rig config is as strict as every reader: no NaN or infinity, no deep nesting, no key both a table and a value",
          "[hal][rig-config][bad-input]") {
  const auto error = [](const std::string& toml) {
    const Result<RigConfig> r = parseRigConfig(toml, "rig.toml");
    return r.ok() ? std::string("(parsed)") : r.error().what();
  };
  CHECK_THAT(error("[geometry]\nsphere_radius_mm = nan\n"), Contains("geometry.sphere_radius_mm: = nan must be finite"));
  CHECK_THAT(error("[turntable]\nspeed_deg_per_s = inf\n"), Contains("turntable.speed_deg_per_s: = inf must be finite"));
  // A spectrum's wavelengths were not checked for finiteness in the first row, nor infinity after it.
  CHECK_THAT(error("[spectral]\nsource = [[nan, 1], [500, 1]]\n"), Contains("spectral.source: must be finite (row 0"));
  CHECK_THAT(error("[spectral]\nsource = [[400, 1], [inf, 1]]\n"), Contains("spectral.source: must be finite (row 1"));
  CHECK_THAT(error("[spectral]\nsource = [[400, 1], [500, true]]\n"), Contains("each row must be [wavelength in nm, value]"));
  CHECK_THAT(error("[led_wheel]\nopen_slot = 9223372036854775807\n"), Contains("led_wheel.open_slot: = 9223372036854775807 must lie in [1, 12]"));
  CHECK_THAT(error("[camera]\nuri = \"gige://x\"\n[camera.uri]\nx = 1\n"), Contains("rig.toml: configuration error: line 3"));
  // toml++ builds and frees nested tables recursively: this deep would overflow the stack.
  std::string deep;
  for (int i = 0; i < 200000; ++i) deep += "a.";
  CHECK_THAT(error(deep + "a = 1\n"), Contains("nested more than 128 levels deep"));
  CHECK_THAT(error(std::string(300, '[')), Contains("nested more than 128 levels deep"));
  // The nearest known key is suggested.
  CHECK_THAT(error("[camera]\nuir = \"gige://x\"\n"), Contains("camera.uir: is not a known key (did you mean 'uri'?)"));
}
