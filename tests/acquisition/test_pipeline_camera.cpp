// test_pipeline_camera.cpp — the camera the pipeline bins with: the rig config's intrinsics at
// its sensor size, scaled to what the camera delivers, and the same as the simulator's.
#include <catch2/catch.hpp>

#include <cmath>

#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/sim/inprocess_rig.hpp"
#include "brrdf/sim/rig_config.hpp"

using namespace brrdf;
using brrdf::acquisition::cameraFor;

TEST_CASE("the rig config's intrinsics scale from the sensor to the delivered size", "[acquisition][geometry]") {
  hal::GeometrySection g;
  g.focalPx = 10000.0;
  SECTION("no sensor size: as delivered, the principal point at the image centre") {
    const CameraIntrinsics c = cameraFor(g, 255, 192);
    CHECK(c.focalPx == 10000.0);
    CHECK(c.principalXPx == 127.5);
    CHECK(c.principalYPx == 96.0);
  }
  SECTION("a 1360×1024 sensor read out at 136×102: scaled by the width, the centre kept where the sensor has it") {
    g.sensorWidthPx = 1360, g.sensorHeightPx = 1024;
    const CameraIntrinsics c = cameraFor(g, 136, 102);
    CHECK(c.focalPx == Approx(1000.0));
    CHECK(c.principalXPx == Approx(68.0));
    CHECK(c.principalYPx == Approx(51.2));  // not the image centre (51): the aspect differs
    CHECK(c.widthPx == 136);
    CHECK(c.heightPx == 102);
  }
  SECTION("a principal point off the sensor's centre scales with it") {
    g.sensorWidthPx = 1360, g.sensorHeightPx = 1024;
    g.principalXPx = 690.0, g.principalYPx = 500.0;
    const CameraIntrinsics c = cameraFor(g, 340, 256);
    CHECK(c.principalXPx == Approx(172.5));
    CHECK(c.principalYPx == Approx(125.0));
    const CameraIntrinsics full = cameraFor(g, 1360, 1024);
    CHECK(full.principalXPx == 690.0);
    CHECK(full.focalPx == 10000.0);
  }
}

TEST_CASE("the simulator's camera at a reduced size is the one the daemon derives from the sensor's", "[acquisition][geometry]") {
  for (const auto& [w, h] : {std::pair{136, 102}, std::pair{170, 128}, std::pair{255, 192}}) {
    const sim::SimRigConfig sim = sim::SimRigConfig::defaults().withResolution(w, h);
    hal::GeometrySection g;
    g.focalPx = 10000.0, g.sensorWidthPx = 1360, g.sensorHeightPx = 1024;  // deploy/rig/sim.toml
    const CameraIntrinsics c = cameraFor(g, w, h);
    INFO(w << "×" << h);
    CHECK(c.focalPx == Approx(sim.geometry.camera.focalPx));
    CHECK(c.principalXPx == Approx(sim.geometry.camera.principalXPx));
    CHECK(c.principalYPx == Approx(sim.geometry.camera.principalYPx));
  }
}
