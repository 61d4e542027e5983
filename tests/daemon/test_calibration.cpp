// test_calibration.cpp — calibration through brrdfd against brrdf-sim over the real protocols:
// a session before any calibration is refused unless its plan says uncalibrated (then it runs and
// says so); a CALIBRATION plan on the Spectralon
// writes a calibration file; the next session references it (path, SHA-256, a copy) and its
// table is in sr⁻¹ (the Spectralon's diagonal at ρ/π with no fitted scale); a daemon with
// another rig config warns about the calibration naming both digests, and one made long ago with
// another camera warns with both dates and both serials; a CALIBRATION plan measures where the
// light stands and warns naming the config keys when the lamp moved.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <numbers>

#include "brrdf/daemon/calibrations.hpp"
#include "brrdf/store/calibration_file.hpp"
#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;

namespace {

bool hasNotice(const v1::Session& s, const std::string& text) {
  for (const v1::Notice& n : s.notices())
    if (n.message().find(text) != std::string::npos) return true;
  return false;
}

bool hasDecision(const v1::Session& s, const std::string& prefix) {
  for (const std::string& d : s.decisions())
    if (d.rfind(prefix, 0) == 0) return true;
  return false;
}

v1::Session runToEnd(Clients& c, const v1::Plan& plan, const std::string& name) {
  grpc::Status status;
  const v1::Session created = c.create(plan, name, &status);
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, created.id()).ok());
  const v1::Session done = c.waitFor(created.id(), [](const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED; }, 300);
  INFO(done.state_reason());
  REQUIRE(done.state() == v1::DONE);
  return done;
}

}  // namespace

TEST_CASE("brrdfd calibrates on the Spectralon, and the next session's table is in sr^-1", "[daemon][gige][calibration]") {
  // 170×128 keeps the sensor's 85:64 aspect (the figures in docs/calibration.md were taken at it;
  // the daemon scales the sensor's intrinsics to any read-out size, 136×102 too).
  sim::SimRigOptions options = smallSimOptions();
  options.config = sim::SimRigConfig::defaults().withResolution(170, 128);
  DaemonFixture f("calibration", options, "spectralon");
  v1::Plan capture = smallFullPlan({40}, {2000, 16000, 128000, 1024000});
  capture.set_uncalibrated(false);

  // Before any calibration: refused, naming the flag that would allow it and what to run.
  {
    grpc::Status refused;
    (void)f.clients->create(capture, "refused", &refused);
    INFO(refused.error_message());
    CHECK(refused.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
    CHECK_THAT(refused.error_message(), Catch::Contains("plan.uncalibrated: no calibration in") &&
                                            Catch::Contains("--plan calibration") && Catch::Contains("--uncalibrated"));
  }
  // … unless the plan says uncalibrated: it runs, says so, and the file says so.
  v1::Plan uncalibrated = capture;
  uncalibrated.set_uncalibrated(true);
  const v1::Session before = runToEnd(*f.clients, uncalibrated, "before");
  CHECK(hasNotice(before, "uncalibrated: the plan says so"));
  {
    store::SessionReader r = store::SessionReader::open(before.file_path());
    CHECK(r.summary().metadata.calibrationPath.empty());
  }

  v1::Plan calibrate = capture;
  calibrate.set_strategy(v1::Plan::CALIBRATION);
  const v1::Session cal = runToEnd(*f.clients, calibrate, "calibration");
  CHECK(hasDecision(cal, "calibration: 6 pairs on spectralon"));
  CHECK(hasNotice(cal, "calibration written to"));
  const std::filesystem::path calFile = f.dir / "sessions" / "calibrations" / (cal.id() + ".h5");
  REQUIRE(std::filesystem::exists(calFile));
  const store::CalibrationRecord record = store::readCalibrationFile(calFile);
  CHECK(record.sessionId == cal.id());
  CHECK(record.targetName == "spectralon");
  CHECK(record.scale.size() == 6);
  CHECK(record.devices.size() == 5);

  const v1::Session after = runToEnd(*f.clients, capture, "after");
  CHECK(hasNotice(after, "calibration " + calFile.string()));
  CHECK_FALSE(hasNotice(after, "uncalibrated"));
  CHECK(hasDecision(after, "crosstalk:"));
  std::ifstream in(calFile, std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  store::SessionReader r = store::SessionReader::open(after.file_path());
  const store::SessionMetadata meta = r.summary().metadata;
  CHECK(meta.calibrationPath == calFile.string());
  CHECK(meta.calibrationSha256 == daemon::sha256Hex(bytes));
  CHECK(meta.calibrationFile == bytes);  // the copy, byte for byte
  // The Spectralon's diagonal in sr⁻¹: ρ/π over the well-sampled bins, no fitted scale.
  double worst = 0;
  std::size_t bins = 0;
  for (std::size_t p = 0; p < meta.excitationNm.size(); ++p) {
    if (meta.excitationNm[p] != meta.emissionNm[p]) continue;
    const store::TableSlab slab = r.tableSlab(p);
    for (std::size_t b = 0; b < slab.mean.size(); ++b) {
      if (slab.state[b] != 1 || slab.count[b] < 8) continue;
      worst = std::max(worst, std::abs(slab.mean[b] / (0.99 / std::numbers::pi) - 1.0));
      ++bins;
    }
  }
  INFO("diagonal bins " << bins << ", worst relative error " << worst);
  CHECK(bins > 20);
  CHECK(worst < 0.01);  // every well-sampled bin within 1 % of ρ/π

  // Another rig config: the calibration still applies, with a warning naming both digests.
  f.stopDaemon();
  {
    std::ofstream rig(f.dir / "rig.toml", std::ios::app);
    rig << "# changed after the calibration\n";
  }
  f.startDaemon();
  grpc::Status status;
  const v1::Session changed = f.clients->create(capture, "changed", &status);
  REQUIRE(status.ok());
  v1::Session now;
  REQUIRE(f.clients->getSession(changed.id(), now).ok());
  CHECK(hasNotice(now, "was made with another rig config (SHA-256 " + record.rigConfigSha256.substr(0, 12)));

  // A calibration made long ago with another camera (its file doctored so, the newest by name):
  // the session runs with it and warns about both, naming both sides.
  store::CalibrationRecord old = record;
  old.createdUtc = "2026-01-05T08:00:00Z";
  for (store::DeviceRecord& d : old.devices)
    if (d.role == "camera") d.serial = "CAM-RETIRED-7";
  store::writeCalibrationFile(f.dir / "sessions" / "calibrations" / "99991231-235959-9999.h5", old);
  const v1::Session aged = f.clients->create(capture, "aged", &status);
  REQUIRE(status.ok());
  REQUIRE(f.clients->getSession(aged.id(), now).ok());
  CHECK(hasNotice(now, "days old (made 2026-01-05T08:00:00Z"));
  CHECK(hasNotice(now, "camera serial \"CAM-RETIRED-7\", the rig now has \"BRRDF-SIM-0001\""));

  // The calibration's own uncertainty reaches the table's variance: with σ_s / s = 10 % (a
  // doctored file) every measured bin's variance is at least (0.1 f)², far above its noise.
  store::CalibrationRecord uncertain = record;
  for (std::size_t p = 0; p < uncertain.scale.size(); ++p) uncertain.scaleVariance[p] = 0.01 * uncertain.scale[p] * uncertain.scale[p];
  store::writeCalibrationFile(f.dir / "sessions" / "calibrations" / "99991231-235959-99999.h5", uncertain);
  const v1::Session wide = runToEnd(*f.clients, capture, "uncertain");
  store::SessionReader w = store::SessionReader::open(wide.file_path());
  std::size_t checked = 0;
  for (std::size_t p = 0; p < meta.excitationNm.size(); ++p) {
    if (meta.excitationNm[p] != meta.emissionNm[p]) continue;
    const store::TableSlab slab = w.tableSlab(p);
    const store::TableSlab tight = r.tableSlab(p);  // the same capture with the real calibration
    for (std::size_t b = 0; b < slab.mean.size(); ++b) {
      if (slab.state[b] != 1 || slab.count[b] < 8) continue;
      CHECK(slab.variance[b] >= 0.0099 * slab.mean[b] * slab.mean[b]);
      CHECK(tight.variance[b] < 0.001 * tight.mean[b] * tight.mean[b]);
      ++checked;
    }
  }
  CHECK(checked > 20);
}

TEST_CASE("calibrationWarnings: age, rig config digest and device serials, each naming both sides", "[daemon][calibration]") {
  store::CalibrationRecord r;
  r.sessionId = "20261201-090000-0001";
  r.createdUtc = "2026-12-01T09:00:00Z";
  const std::string rigToml = "[turntable]\nuri = \"modbus-tcp://127.0.0.1:1502\"\n";
  r.rigConfigSha256 = daemon::sha256Hex(rigToml);
  r.devices = {{"camera", "Fake", "CAM-7", "0.8", ""}, {"turntable", "TT", "TT-1", "1", ""}};
  const std::vector<store::DeviceRecord> same{{"camera", "Fake", "CAM-7", "0.8", "gige://"}, {"turntable", "TT", "TT-1", "1", ""}};
  // Fresh, same rig, same devices: nothing to say.
  CHECK(daemon::calibrationWarnings(r, rigToml, same, 30, "2026-12-17T09:00:00Z").empty());
  // Too old: both dates and the limit.
  const std::vector<std::string> old = daemon::calibrationWarnings(r, rigToml, same, 10, "2026-12-17T09:00:00Z");
  REQUIRE(old.size() == 1);
  CHECK_THAT(old[0], Catch::Matchers::Contains("is 16.0 days old (made 2026-12-01T09:00:00Z, now 2026-12-17T09:00:00Z; "
                                               "calibration.max_age_days = 10)"));
  // Another camera.
  std::vector<store::DeviceRecord> swapped = same;
  swapped[0].serial = "CAM-9";
  const std::vector<std::string> serial = daemon::calibrationWarnings(r, rigToml, swapped, 30, "2026-12-02T09:00:00Z");
  REQUIRE(serial.size() == 1);
  CHECK_THAT(serial[0], Catch::Matchers::Contains("camera serial \"CAM-7\", the rig now has \"CAM-9\""));
  // Another rig config: both digests' first 12 hex digits.
  const std::vector<std::string> rig = daemon::calibrationWarnings(r, rigToml + "# moved\n", same, 30, "2026-12-02T09:00:00Z");
  REQUIRE(rig.size() == 1);
  CHECK_THAT(rig[0], Catch::Matchers::Contains(r.rigConfigSha256.substr(0, 12)));
  CHECK_THAT(rig[0], Catch::Matchers::Contains(daemon::sha256Hex(rigToml + "# moved\n").substr(0, 12)));
  // A crosstalk model that does not explain its reference (> 3 σ RMS): the figure and what to check.
  store::CalibrationRecord unexplained = r;
  unexplained.crosstalkResidualSigma = 87.2;
  unexplained.crosstalkPairsUsed = 153;
  const std::vector<std::string> crosstalk = daemon::calibrationWarnings(unexplained, rigToml, same, 30, "2026-12-02T09:00:00Z");
  REQUIRE(crosstalk.size() == 1);
  CHECK_THAT(crosstalk[0], Catch::Matchers::Contains("calibration 20261201-090000-0001: the reference's off-diagonal entries stand 87.2 σ RMS "
                                                     "from the crosstalk model over 153 pairs"));
  CHECK_THAT(crosstalk[0], Catch::Matchers::Contains("[spectral]"));
  unexplained.crosstalkResidualSigma = 2.9;  // explained
  CHECK(daemon::calibrationWarnings(unexplained, rigToml, same, 30, "2026-12-02T09:00:00Z").empty());
  // The calibration found the light off, and the rig config is the same: both positions.
  store::CalibrationRecord moved = r;
  moved.lightPosition = store::LightPositionRecord{.images = 9, .angles = 3, .elevationDeg = 0.5, .elevationSigmaDeg = 0.006,
                                                   .distanceMm = 997, .distanceSigmaMm = 8, .capDeg = 2.3, .capSigmaDeg = 0.02,
                                                   .configuredElevationDeg = 0, .configuredDistanceMm = 1500, .toleranceDeg = 0.1,
                                                   .elevationVerdict = "off", .distanceVerdict = "off"};
  const std::vector<std::string> light = daemon::calibrationWarnings(moved, rigToml, same, 30, "2026-12-02T09:00:00Z");
  REQUIRE(light.size() == 1);
  CHECK_THAT(light[0], Catch::Matchers::Contains("found the light at elevation 0.50° ± 0.01° and 997 ± 8 mm") &&
                           Catch::Matchers::Contains("says 0.00° and 1500 mm"));
  moved.lightPosition->elevationVerdict = moved.lightPosition->distanceVerdict = "within";
  CHECK(daemon::calibrationWarnings(moved, rigToml, same, 30, "2026-12-02T09:00:00Z").empty());
  // SHA-256 itself: the standard test vector.
  CHECK(daemon::sha256Hex(std::string("abc")) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

namespace {

/// A CALIBRATION plan at 50/90/130° (three diagonal pairs each) on a simulator whose lamp stands
/// at `elevationDeg`, `distanceMm`; the rig config says 0°, 1500 mm.
struct LightRun {
  v1::Session session;
  store::CalibrationRecord record;
  std::vector<store::GeometricCheck> checks;
};

LightRun calibrateWithLampAt(const std::string& name, double elevationDeg, double distanceMm) {
  sim::SimRigOptions options = smallSimOptions();
  options.config = sim::SimRigConfig::defaults().withResolution(170, 128);
  options.config.geometry.lightElevationDeg = elevationDeg;
  options.config.geometry.lightDistanceMm = distanceMm;
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f(name, options, "spectralon");
  v1::Plan plan = smallFullPlan({50, 90, 130}, {2000, 16000, 128000, 1024000});
  plan.set_strategy(v1::Plan::CALIBRATION);
  plan.set_uncalibrated(false);
  LightRun run;
  run.session = runToEnd(*f.clients, plan, "calibration");
  run.record = store::readCalibrationFile(f.dir / "sessions" / "calibrations" / (run.session.id() + ".h5"));
  store::SessionReader r = store::SessionReader::open(run.session.file_path());
  run.checks = r.checks();
  return run;
}

}  // namespace

TEST_CASE("a CALIBRATION plan measures where the light stands, and warns naming the key when the lamp moved", "[daemon][gige][calibration]") {
  using Kind = store::GeometricCheck::Kind;
  using Verdict = store::GeometricCheck::Verdict;
  SECTION("the lamp where the rig config has it: within, no warning") {
    const LightRun run = calibrateWithLampAt("light-clean", 0.0, 1500.0);
    CHECK(hasDecision(run.session, "light position: "));
    for (const v1::Notice& n : run.session.notices()) CHECK(n.message().find("the light does not stand") == std::string::npos);
    REQUIRE(run.record.lightPosition.has_value());
    const store::LightPositionRecord& l = *run.record.lightPosition;
    INFO("elevation " << l.elevationDeg << " ± " << l.elevationSigmaDeg << ", distance " << l.distanceMm << " ± " << l.distanceSigmaMm
                      << ", cap " << l.capDeg << " ± " << l.capSigmaDeg << " over " << l.images << " images");
    CHECK(l.angles == 3);
    CHECK(l.images >= 6);
    CHECK(l.elevationVerdict == "within");
    CHECK(l.distanceVerdict != "off");
    CHECK(std::abs(l.elevationDeg) < 4.0 * l.elevationSigmaDeg);
    CHECK(std::abs(l.distanceMm - 1500.0) < 4.0 * l.distanceSigmaMm);
    CHECK(l.configuredDistanceMm == 1500.0);
    // /checks: a row per image and kind, and the combined rows with turntable_deg NaN.
    std::size_t perImage = 0, combined = 0;
    for (const store::GeometricCheck& c : run.checks) {
      if (c.kind != Kind::kLightElevation && c.kind != Kind::kLightDistance) continue;
      (std::isnan(c.turntableDeg) ? combined : perImage) += 1;
      CHECK(c.verdict != Verdict::kOff);
    }
    CHECK(perImage == 2 * l.images);
    CHECK(combined == 2);
  }
  SECTION("the lamp 0.5° higher and at 1000 mm: both off, measured, and a warning naming both keys") {
    const LightRun run = calibrateWithLampAt("light-moved", 0.5, 1000.0);
    REQUIRE(run.record.lightPosition.has_value());
    const store::LightPositionRecord& l = *run.record.lightPosition;
    INFO("elevation " << l.elevationDeg << " ± " << l.elevationSigmaDeg << ", distance " << l.distanceMm << " ± " << l.distanceSigmaMm);
    CHECK(l.elevationVerdict == "off");
    CHECK(l.distanceVerdict == "off");
    CHECK(std::abs(l.elevationDeg - 0.5) < 0.05);
    CHECK(std::abs(l.distanceMm - 1000.0) < 100.0);
    bool warned = false;
    for (const v1::Notice& n : run.session.notices())
      if (n.severity() == v1::Notice::WARNING && n.message().find("the light does not stand") != std::string::npos) {
        warned = true;
        CHECK_THAT(n.message(), Catch::Contains("light_elevation_deg = 0.5") && Catch::Contains("light_distance_mm = ") &&
                                    Catch::Contains("light_tolerance_deg"));
      }
    CHECK(warned);
    bool combinedOff = false;
    for (const store::GeometricCheck& c : run.checks)
      if (c.kind == Kind::kLightElevation && std::isnan(c.turntableDeg)) combinedOff = c.verdict == Verdict::kOff;
    CHECK(combinedOff);
  }
}
