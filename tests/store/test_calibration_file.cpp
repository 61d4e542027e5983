// test_calibration_file.cpp — the calibration file round trips exactly, refuses what it is not,
// and a session file carries its calibration (path, SHA-256, the copy) or says it has none.
#include <catch2/catch.hpp>

#include <hdf5.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "brrdf/store/calibration_file.hpp"
#include "brrdf/store/session_file.hpp"
#include "fresh_path.hpp"

namespace st = brrdf::store;
namespace fs = std::filesystem;
using Catch::Matchers::Contains;

using brrdf::store::test::freshPath;

namespace {

st::CalibrationRecord sample() {
  st::CalibrationRecord r;
  r.createdUtc = "2026-12-17T10:00:00Z";
  r.sessionId = "20261217-100000-0001";
  r.targetName = "spectralon";
  r.softwareVersion = "0.1.0";
  r.rigConfigSha256 = std::string(64, 'a');
  r.devices = {{"turntable", "BRRDF-SIM TT", "TT-1", "1.0", ""}, {"camera", "Fake", "CAM-7", "0.8", ""}};
  r.excitationNm = {400, 400, 560};
  r.emissionNm = {400, 560, 560};
  r.scale = {1000.5, 812.25, 1200.0};
  r.scaleVariance = {1.5, 1.25, 2.0};
  r.diagonalNm = {400, 560};
  r.crosstalk = {0, 0, 0.0831, 0.0042, 0, 0};
  r.targetReflectance = {{300, 0.99}, {830, 0.99}};
  r.leakage = 9.9e-4;
  r.nominalLeakage = 1e-4;
  r.crosstalkResidualSigma = 0.8;
  r.crosstalkPairsUsed = 1;
  return r;
}

}  // namespace

TEST_CASE("a calibration file round trips exactly", "[store][calibration]") {
  const fs::path file = freshPath("calibration.h5");
  const st::CalibrationRecord r = sample();
  st::writeCalibrationFile(file, r);
  CHECK_FALSE(fs::exists(file.string() + ".part"));  // written aside, then renamed
  const st::CalibrationRecord back = st::readCalibrationFile(file);
  CHECK(back.createdUtc == r.createdUtc);
  CHECK(back.sessionId == r.sessionId);
  CHECK(back.targetName == r.targetName);
  CHECK(back.rigConfigSha256 == r.rigConfigSha256);
  CHECK(back.excitationNm == r.excitationNm);
  CHECK(back.emissionNm == r.emissionNm);
  CHECK(back.scale == r.scale);
  CHECK(back.scaleVariance == r.scaleVariance);
  CHECK(back.diagonalNm == r.diagonalNm);
  CHECK(back.crosstalk == r.crosstalk);
  CHECK(back.targetReflectance == r.targetReflectance);
  CHECK(back.leakage == r.leakage);
  CHECK(back.nominalLeakage == r.nominalLeakage);
  CHECK(back.crosstalkResidualSigma == r.crosstalkResidualSigma);
  CHECK(back.crosstalkPairsUsed == 1);
  REQUIRE(back.devices.size() == 2);
  CHECK(back.devices[1].role == "camera");
  CHECK(back.devices[1].serial == "CAM-7");
  CHECK(back.devices[1].firmware == "0.8");
}

TEST_CASE("a calibration over every pair (format 2) names its inputs, one without them reads the diagonal pairs", "[store][calibration]") {
  st::CalibrationRecord r = sample();
  r.crosstalkInputs = {0, 1, 2};
  r.crosstalk = {0, 0, 0, 0.0831, -0.002, 0.0042, 0, 0, 0};
  const fs::path file = freshPath("calibration_joint.h5");
  st::writeCalibrationFile(file, r);
  const st::CalibrationRecord back = st::readCalibrationFile(file);
  CHECK(back.crosstalkInputs == r.crosstalkInputs);
  CHECK(back.crosstalk == r.crosstalk);
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  std::int64_t version = 0;
  const hid_t a = H5Aopen(f, "format_version", H5P_DEFAULT);
  H5Aread(a, H5T_NATIVE_INT64, &version);
  H5Aclose(a);
  CHECK(version == 2);
  H5Fclose(f);
  // The camera maps: flat field and dark model, (H, W) each.
  r.flatWidthPx = 3, r.flatHeightPx = 2;
  r.flatField = {1.01f, 0.99f, 1.0f, 0.98f, 1.02f, 1.0f};
  r.flatPixels = 4, r.flatRms = 0.014;
  r.darkOffsetDn = {100, 101, 99, 100, 100.5f, 100};
  r.darkRateDnPerS = {0.5f, 0.5f, 7.0f, 0.5f, 0.5f, 0.5f};
  const fs::path maps = freshPath("calibration_maps.h5");
  st::writeCalibrationFile(maps, r);
  const st::CalibrationRecord withMaps = st::readCalibrationFile(maps);
  CHECK(withMaps.flatWidthPx == 3);
  CHECK(withMaps.flatHeightPx == 2);
  CHECK(withMaps.flatField == r.flatField);
  CHECK(withMaps.flatPixels == 4);
  CHECK(withMaps.flatRms == 0.014);
  CHECK(withMaps.darkOffsetDn == r.darkOffsetDn);
  CHECK(withMaps.darkRateDnPerS == r.darkRateDnPerS);
  r.darkRateDnPerS.pop_back();
  CHECK_THROWS_WITH(st::writeCalibrationFile(freshPath("bad_maps.h5"), r), Contains("must each hold 3 × 2 values"));
  CHECK(back.flatField.empty());  // not measured: no maps
  CHECK_FALSE(back.lightPosition.has_value());
  // Where the calibration's images put the light.
  r.darkRateDnPerS.push_back(0.5f);
  r.lightPosition = st::LightPositionRecord{.images = 9, .angles = 3, .elevationDeg = 0.499, .elevationSigmaDeg = 0.006,
                                            .distanceMm = 996.9, .distanceSigmaMm = 7.6, .capDeg = 2.30, .capSigmaDeg = 0.018,
                                            .configuredElevationDeg = 0.0, .configuredDistanceMm = 1500.0, .toleranceDeg = 0.1,
                                            .elevationVerdict = "off", .distanceVerdict = "inconclusive"};
  const fs::path light = freshPath("calibration_light.h5");
  st::writeCalibrationFile(light, r);
  const st::CalibrationRecord withLight = st::readCalibrationFile(light);
  REQUIRE(withLight.lightPosition.has_value());
  CHECK(withLight.lightPosition->images == 9);
  CHECK(withLight.lightPosition->angles == 3);
  CHECK(withLight.lightPosition->elevationDeg == 0.499);
  CHECK(withLight.lightPosition->distanceSigmaMm == 7.6);
  CHECK(withLight.lightPosition->capDeg == 2.30);
  CHECK(withLight.lightPosition->configuredDistanceMm == 1500.0);
  CHECK(withLight.lightPosition->elevationVerdict == "off");
  CHECK(withLight.lightPosition->distanceVerdict == "inconclusive");
  // Without inputs (what format 1 wrote): (P, J) over the diagonal wavelengths.
  const fs::path old = freshPath("calibration_diagonal.h5");
  st::writeCalibrationFile(old, sample());
  const st::CalibrationRecord diagonal = st::readCalibrationFile(old);
  CHECK(diagonal.crosstalkInputs.empty());
  CHECK(diagonal.crosstalk.size() == 6);
}

TEST_CASE("a calibration file refuses inconsistent input and files that are not calibrations", "[store][calibration]") {
  st::CalibrationRecord r = sample();
  r.crosstalk.pop_back();
  CHECK_THROWS_WITH(st::writeCalibrationFile(freshPath("bad.h5"), r), Contains("5 crosstalk entries for 2 inputs"));
  r = sample();
  r.crosstalkInputs = {0, 1, 7};
  r.crosstalk.assign(9, 0.0);
  CHECK_THROWS_WITH(st::writeCalibrationFile(freshPath("bad.h5"), r), Contains("crosstalk input 7 is not a pair row"));
  CHECK_THROWS_WITH(st::readCalibrationFile(freshPath("missing.h5")), Contains("no such calibration file"));
  const fs::path notOurs = freshPath("other.h5");
  H5Fclose(H5Fcreate(notOurs.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  CHECK_THROWS_WITH(st::readCalibrationFile(notOurs), Contains("not a calibration file"));
}

TEST_CASE("a session file carries its calibration, or says it is uncalibrated", "[store][calibration]") {
  st::SessionMetadata m;
  m.sessionId = "s1";
  m.name = "n";
  m.createdUtc = "2026-12-17T10:00:00Z";
  m.excitationNm = {400};
  m.emissionNm = {400};
  m.anglesDeg = {30};
  m.tableResolution = 4;
  m.frameWidthPx = 4;
  m.frameHeightPx = 2;
  {
    const fs::path file = freshPath("uncalibrated.h5");
    { st::SessionWriter w = st::SessionWriter::create(file, m); }
    CHECK(st::SessionReader::open(file).summary().metadata.calibrationPath.empty());
    const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    CHECK(H5Aexists(f, "calibration") > 0);
    CHECK(H5Lexists(f, "/calibration", H5P_DEFAULT) == 0);
    H5Fclose(f);
  }
  m.calibrationPath = "/var/lib/brrdf/sessions/calibrations/x.h5";
  m.calibrationSha256 = std::string(64, 'b');
  m.calibrationFile = {0x89, 'H', 'D', 'F', 0, 1, 2, 255};
  const fs::path file = freshPath("calibrated.h5");
  { st::SessionWriter w = st::SessionWriter::create(file, m); }
  const st::SessionMetadata back = st::SessionReader::open(file).summary().metadata;
  {
    const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t d = H5Dopen2(f, "/table/mean", H5P_DEFAULT);
    const hid_t a = H5Aopen(d, "units", H5P_DEFAULT);
    const hid_t t = H5Aget_type(a);
    std::string units(H5Tget_size(t), '\0');
    H5Aread(a, t, units.data());
    CHECK(units.rfind("sr^-1", 0) == 0);  // a calibrated table is in sr⁻¹
    H5Tclose(t), H5Aclose(a), H5Dclose(d), H5Fclose(f);
  }
  CHECK(back.calibrationPath == m.calibrationPath);
  CHECK(back.calibrationSha256 == m.calibrationSha256);
  CHECK(back.calibrationFile == m.calibrationFile);
}

TEST_CASE("a calibration reads back from its bytes as from its file", "[store][calibration]") {
  const fs::path file = freshPath("image.h5");
  st::writeCalibrationFile(file, sample());
  std::ifstream in(file, std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const st::CalibrationRecord fromFile = st::readCalibrationFile(file), fromBytes = st::readCalibrationImage(bytes, "copy");
  CHECK(fromBytes.sessionId == fromFile.sessionId);
  CHECK(fromBytes.scale == fromFile.scale);
  CHECK(fromBytes.crosstalk == fromFile.crosstalk);
  CHECK(fromBytes.devices.size() == fromFile.devices.size());
  CHECK_THROWS_WITH(st::readCalibrationImage({}, "copy"), Contains("copy: the calibration copy is empty"));
  const std::vector<std::uint8_t> garbage(512, 0x5a);
  CHECK_THROWS_WITH(st::readCalibrationImage(garbage, "copy"), Contains("copy: opening the copy"));
}
