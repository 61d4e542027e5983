// test_rig_config.cpp — the rig config reads what it says and refuses what it cannot use.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "brrdf/sim/rig_config.hpp"

using namespace brrdf::sim;
using Catch::Matchers::Contains;

TEST_CASE("a rig config overrides defaults and scales the optics with the sensor", "[sim][rig-config]") {
  const SimRigConfig c = parseSimRigConfig(R"(
[camera]
width_px = 340
height_px = 256
read_noise_dn = 3.0

[detection_filter]
fwhm_at_min_nm = 12
settle_max_s = 0.3

[[leds]]
slot = 3
peak_nm = 380
fwhm_nm = 10
relative_power = 2.5

[ports]
modbus_tcp = 15020
)", "test.toml");
  CHECK(c.sensor.widthPx == 340);
  CHECK(c.geometry.camera.widthPx == 340);
  CHECK(c.geometry.camera.principalXPx == 170.0);
  CHECK(c.geometry.camera.focalPx == Approx(SimRigConfig::defaults().geometry.camera.focalPx / 4));
  CHECK(c.sensor.readNoiseDn == 3.0);
  CHECK(c.detectionFilter.settleMaxS == 0.3);
  REQUIRE(c.leds.size() == 1);
  CHECK(c.ledInSlot(3)->peakNm == 380.0);
  CHECK(c.ledInSlot(1) == nullptr);
  CHECK(c.ports.modbusTcp == 15020);
  // The Lyot band widens linearly from 12 nm at 400 to 20 nm at 720.
  CHECK(c.detectionFilter.bandAt(560).fwhmNm == Approx(16.0));
  CHECK_THROWS_WITH(c.detectionFilter.bandAt(380), Contains("outside its range"));
}

TEST_CASE("rig config errors name the file, the key and the reason", "[sim][rig-config][bad-input]") {
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nread_nosie_dn = 3\n", "rig.toml"),
                    Contains("rig.toml: camera.read_nosie_dn: is not a known key"));
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nwidth_px = \"wide\"\n", "rig.toml"),
                    Contains("camera.width_px: must be an integer"));
  CHECK_THROWS_WITH(parseSimRigConfig("[illumination_filter]\npeak_transmission = 1.4\n", "rig.toml"),
                    Contains("peak_transmission must lie in (0, 1]"));
  CHECK_THROWS_WITH(parseSimRigConfig("[[leds]]\nslot = 1\n", "rig.toml"), Contains("open slot"));
  CHECK_THROWS_WITH(parseSimRigConfig("[camera\n", "rig.toml"), Contains("rig.toml:1:"));
  CHECK_THROWS_WITH(parseSimRigConfig("[source]\nxenon_spectrum = [[500, 1], [400, 1]]\n", "rig.toml"),
                    Contains("strictly increasing"));
  CHECK_THROWS_WITH(loadSimRigConfig("/nonexistent/rig.toml"), Contains("cannot open"));
}

TEST_CASE("the example rig config of docs/simulator.md parses", "[sim][rig-config]") {
  std::ifstream in(std::filesystem::path(BRRDF_MATERIALS_DIR).parent_path().parent_path() / "docs" / "simulator.md");
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  const std::string doc = text.str();
  const auto section = doc.find("## Rig config");
  REQUIRE(section != std::string::npos);
  const auto begin = doc.find("```toml\n", section);
  const auto end = doc.find("```", begin + 8);
  REQUIRE(end != std::string::npos);
  const SimRigConfig c = parseSimRigConfig(doc.substr(begin + 8, end - begin - 8), "docs/simulator.md");
  CHECK(c.sensor.widthPx == 340);
  CHECK(c.ledInSlot(2)->peakNm == 380.0);
  CHECK(c.slotForExcitation(380.0) == 2);
  CHECK(c.slotForExcitation(560.0) == 1);
  CHECK(c.slotForExcitation(390.0) == -1);
}

TEST_CASE("the sim rig config refuses integers that do not fit, an empty sensor, NaN and deep nesting",
          "[sim][rig-config][bad-input]") {
  // Integers were narrowed to int: 2^32 + 340 read as 340.
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nwidth_px = 4294967636\n", "rig.toml"),
                    Contains("rig.toml: camera.width_px: = 4294967636 must lie in [1, 65536]"));
  // A zero-pixel sensor threw InvalidInput (not RigConfigError) from the intrinsics.
  CHECK_THROWS_AS(parseSimRigConfig("[camera]\nwidth_px = 0\n", "rig.toml"), RigConfigError);
  CHECK_THROWS_WITH(parseSimRigConfig("[ports]\nmodbus_tcp = 70000\n", "rig.toml"),
                    Contains("ports.modbus_tcp: = 70000 must lie in [0, 65535]"));
  CHECK_THROWS_WITH(parseSimRigConfig("[camera]\nread_noise_dn = nan\n", "rig.toml"), Contains("camera.read_noise_dn: = nan must be finite"));
  CHECK_THROWS_WITH(parseSimRigConfig("[source]\nxenon_spectrum = [[400, -1], [500, 1]]\n", "rig.toml"),
                    Contains("source.xenon_spectrum: value -1 at 400 nm must be ≥ 0"));
  CHECK_THROWS_WITH(parseSimRigConfig("[[leds]]\nslot = 2\n[leds]\n", "rig.toml"), Contains("rig.toml:3:"));
  std::string deep;
  for (int i = 0; i < 200000; ++i) deep += "a.";
  CHECK_THROWS_WITH(parseSimRigConfig(deep + "a = 1\n", "rig.toml"), Contains("nested more than 128 levels deep"));
  CHECK_THROWS_AS(parseSimRigConfig(std::string(100000, '{'), "rig.toml"), RigConfigError);
}
