// Format 2 of the session file as another tool sees it (HDF5's own API, no brrdf reader): the
// table's shape, dimension scales and NeXus attributes, enum types, units on every numeric
// dataset, the per-frame attributes; and a format 1 file (a fixture written by the format 1
// writer) still reads and resumes.
#include <catch2/catch.hpp>

#include <hdf5.h>
#include <hdf5_hl.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "brrdf/store/session_file.hpp"
#include "fresh_path.hpp"

namespace st = brrdf::store;
namespace fs = std::filesystem;
using brrdf::store::test::freshPath;

namespace {

st::SessionMetadata smallMetadata() {
  st::SessionMetadata m;
  m.sessionId = "format-2";
  m.name = "format 2";
  m.material = "spectralon";
  m.softwareVersion = "0.1.0-test";
  m.softwareCommit = "0123456789abcdef0123456789abcdef01234567";
  m.host = "rig-pc-7";
  m.createdUtc = "2026-12-18T00:00:00Z";
  m.planJson = "{}";
  m.rigConfigToml = "[rig]\n";
  m.devices = {{"camera", "SimCam", "SN1", "1.0", "gige://127.0.0.1"}};
  m.excitationNm = {450.0, 550.0, 650.0};
  m.emissionNm = {450.0, 600.0, 650.0};
  m.anglesDeg = {30.0};
  m.tableResolution = 3;
  m.frameWidthPx = 4;
  m.frameHeightPx = 2;
  return m;
}

st::FrameRecord readBack(std::uint64_t step, std::int32_t pair, int k) {
  st::FrameRecord r;
  r.step = step;
  r.pairIndex = pair;
  r.dark = pair < 0;
  r.exposureUs = 1000.0 * (k + 1);
  r.cameraFrameId = static_cast<std::uint64_t>(k);
  r.exposureSetUs = 1000.0 * (k + 1) + 0.5;  // what the camera kept (a grid of its own)
  r.cameraTemperatureC = 31.25 + k;
  r.illuminationNm = 450.0 + 0.01 * k;
  r.detectionNm = 600.0 - 0.01 * k;
  r.ledSlot = k + 1;
  return r;
}

struct H5File {
  explicit H5File(const fs::path& p) : id(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) { REQUIRE(id >= 0); }
  ~H5File() { H5Fclose(id); }
  hid_t id;
};

std::string stringAttr(hid_t obj, const char* name) {
  const hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  if (a < 0) return "<absent>";
  const hid_t t = H5Aget_type(a);
  std::string out(H5Tget_size(t), '\0');
  H5Aread(a, t, out.data());
  H5Tclose(t);
  H5Aclose(a);
  return out.substr(0, out.find('\0'));
}

/// The name a dataset's enum type (or its compound `field`'s, when not null) gives `value`;
/// "<not an enum>" when the type is none.
template <typename T>
std::string enumName(hid_t file, const char* path, const char* field, T value) {
  const hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  const hid_t type = H5Dget_type(d);
  const hid_t e = field ? H5Tget_member_type(type, static_cast<unsigned>(H5Tget_member_index(type, field))) : H5Tcopy(type);
  char name[32] = {};
  const bool isEnum = H5Tget_class(e) == H5T_ENUM && H5Tenum_nameof(e, &value, name, sizeof name) >= 0;
  H5Tclose(e);
  H5Tclose(type);
  H5Dclose(d);
  return isEnum ? std::string(name) : "<not an enum>";
}

/// Every dataset of the file, by path, with its type class.
std::vector<std::pair<std::string, H5T_class_t>> datasetsOf(hid_t file) {
  std::vector<std::pair<std::string, H5T_class_t>> out;
  H5Ovisit2(
      file, H5_INDEX_NAME, H5_ITER_INC,
      [](hid_t root, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        if (info->type != H5O_TYPE_DATASET) return 0;
        const hid_t d = H5Dopen2(root, name, H5P_DEFAULT);
        const hid_t t = H5Dget_type(d);
        static_cast<std::vector<std::pair<std::string, H5T_class_t>>*>(data)->emplace_back(std::string("/") + name,
                                                                                          H5Tget_class(t));
        H5Tclose(t);
        H5Dclose(d);
        return 0;
      },
      &out, H5O_INFO_BASIC);
  return out;
}

}  // namespace

TEST_CASE("format 2: the per-frame attributes read back, unknown ones as NaN and -1", "[store][format]") {
  const fs::path file = freshPath("format2_attributes.h5");
  {
    auto w = st::SessionWriter::create(file, smallMetadata());
    const std::vector<std::uint16_t> px(8, 7);
    w.appendFrame(readBack(0, -1, 0), px);
    w.appendStep({.step = 0, .pairIndex = -1, .firstFrame = 0, .frameCount = 1});
    w.appendFrame(readBack(1, 1, 1), px);
    st::FrameRecord unknown{.step = 1, .pairIndex = 1, .exposureUs = 500.0};
    w.appendFrame(unknown, px);
    w.appendStep({.step = 1, .pairIndex = 1, .firstFrame = 1, .frameCount = 2});
    CHECK(w.frameRecord(1).cameraTemperatureC == 32.25);
    // An interrupted step's frames go, their attributes with them.
    w.appendFrame(readBack(2, 2, 3), px);
    CHECK(w.discardIncompleteStep() == 1);
    w.appendFrame(readBack(2, 2, 4), px);
    w.appendStep({.step = 2, .pairIndex = 2, .firstFrame = 3, .frameCount = 1});
  }
  st::SessionReader r = st::SessionReader::open(file);
  CHECK(r.summary().formatVersion == 2);
  CHECK(r.summary().metadata.softwareCommit == smallMetadata().softwareCommit);
  CHECK(r.summary().metadata.host == "rig-pc-7");
  const std::vector<st::FrameRecord> frames = r.frameRecords();
  REQUIRE(frames.size() == 4);
  CHECK(frames[1].exposureSetUs == 2000.5);
  CHECK(frames[1].cameraTemperatureC == 32.25);
  CHECK(frames[1].illuminationNm == 450.01);
  CHECK(frames[1].detectionNm == 599.99);
  CHECK(frames[1].ledSlot == 2);
  CHECK(std::isnan(frames[2].exposureSetUs));
  CHECK(std::isnan(frames[2].cameraTemperatureC));
  CHECK(std::isnan(frames[2].illuminationNm));
  CHECK(frames[2].ledSlot == -1);
  CHECK(frames[3].ledSlot == 5);  // frame k = 4: the dropped k = 3 left no row behind
  H5File f(file);
  for (const char* name : {"/frames/attributes/exposure_time_us", "/frames/attributes/led_slot"}) {
    const hid_t d = H5Dopen2(f.id, name, H5P_DEFAULT);
    const hid_t space = H5Dget_space(d);
    hsize_t n = 0;
    H5Sget_simple_extent_dims(space, &n, nullptr);
    CHECK(n == 4);
    CHECK(stringAttr(d, "NDAttrSourceType") == "NDAttrSourceDriver");
    H5Sclose(space);
    H5Dclose(d);
  }
}

TEST_CASE("format 2: a (P, N, N, N) table with dimension scales and NXdata, enums, units on every numeric dataset",
          "[store][format]") {
  const fs::path file = freshPath("format2_layout.h5");
  st::TableSlab slab;
  for (int b = 0; b < 27; ++b) {
    slab.mean.push_back(0.01F * static_cast<float>(b));
    slab.variance.push_back(0.0F);
    slab.count.push_back(static_cast<std::uint32_t>(b));
    slab.state.push_back(static_cast<std::uint8_t>(b % 4));
  }
  {
    auto w = st::SessionWriter::create(file, smallMetadata());
    w.writeTableSlab(2, slab);
    w.appendState({.state = 2, .reason = "running"});
    w.appendState({.state = 6, .reason = "cancelled"});
  }
  {
    auto w = st::SessionWriter::resume(file);
    w.appendCheck({.step = 3, .turntableDeg = 60, .kind = st::GeometricCheck::Kind::kTurntableAngle,
                   .verdict = st::GeometricCheck::Verdict::kOff, .measuredDeg = 60.31, .errorDeg = 0.31, .sigmaDeg = 0.02,
                   .toleranceDeg = 0.1, .points = 471, .fitQuality = 1.05, .rigTimeS = 12.5});
    w.appendCheck({.step = 4, .turntableDeg = 60, .kind = st::GeometricCheck::Kind::kSpherePosition,
                   .verdict = st::GeometricCheck::Verdict::kWithin, .measuredDeg = 0.01, .errorDeg = 0.01, .sigmaDeg = 0.04,
                   .toleranceDeg = 0.1, .points = 86, .fitQuality = 0.04, .lateralOffsetPx = 0.02, .depthOffsetMm = 1.5});
  }
  {
    st::SessionReader r = st::SessionReader::open(file);
    const std::vector<st::GeometricCheck> checks = r.checks();
    REQUIRE(checks.size() == 2);
    CHECK(checks[0].verdict == st::GeometricCheck::Verdict::kOff);
    CHECK(checks[0].errorDeg == 0.31);
    CHECK(checks[0].points == 471);
    CHECK(std::isnan(checks[0].lateralOffsetPx));
    CHECK(checks[1].kind == st::GeometricCheck::Kind::kSpherePosition);
    CHECK(checks[1].depthOffsetMm == 1.5);
    const st::TableSlab back = r.tableSlab(2);
    CHECK(back.mean == slab.mean);
    CHECK(back.state == slab.state);
    CHECK(r.summary().states.back().state == 6);
  }
  H5File f(file);
  CHECK(stringAttr(f.id, "NX_class") == "NXroot");
  CHECK(stringAttr(f.id, "default") == "table");
  const hid_t table = H5Gopen2(f.id, "/table", H5P_DEFAULT);
  CHECK(stringAttr(table, "NX_class") == "NXdata");
  CHECK(stringAttr(table, "signal") == "mean");
  for (const char* axis : {"excitation_nm", "emission_nm", "theta_h_deg", "theta_d_deg", "phi_d_deg"})
    CHECK(H5Lexists(table, axis, H5P_DEFAULT) > 0);  // NeXus finds the axes beside the signal
  H5Gclose(table);

  const hid_t mean = H5Dopen2(f.id, "/table/mean", H5P_DEFAULT);
  const hid_t space = H5Dget_space(mean);
  REQUIRE(H5Sget_simple_extent_ndims(space) == 4);
  hsize_t dims[4] = {};
  H5Sget_simple_extent_dims(space, dims, nullptr);
  CHECK(std::vector<hsize_t>(dims, dims + 4) == std::vector<hsize_t>{3, 3, 3, 3});
  // Pair 2's bin (ih, id, iphi) = (1, 0, 2) is flat bin 1·9 + 0·3 + 2 = 11.
  float v = 0;
  const hsize_t start[4] = {2, 1, 0, 2}, one[4] = {1, 1, 1, 1};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, one, nullptr);
  const hid_t scalar = H5Screate_simple(4, one, nullptr);
  REQUIRE(H5Dread(mean, H5T_NATIVE_FLOAT, scalar, space, H5P_DEFAULT, &v) >= 0);
  CHECK(v == slab.mean[11]);
  H5Sclose(scalar);
  H5Sclose(space);
  const std::vector<std::pair<const char*, unsigned>> scales{{"/axes/excitation_nm", 0}, {"/axes/emission_nm", 0},
                                                             {"/axes/theta_h_deg", 1}, {"/axes/theta_d_deg", 2},
                                                             {"/axes/phi_d_deg", 3}};
  for (const auto& [path, dim] : scales) {
    const hid_t scale = H5Dopen2(f.id, path, H5P_DEFAULT);
    INFO(path);
    CHECK(H5DSis_scale(scale) > 0);
    CHECK(H5DSis_attached(mean, scale, dim) > 0);
    CHECK(H5DSis_attached(mean, scale, dim == 0 ? 1 : 0) == 0);
    H5Dclose(scale);
  }
  char label[16] = {};
  H5DSget_label(mean, 0, label, sizeof label);
  CHECK(std::string(label) == "pair");
  H5Dclose(mean);

  // Enums: the names a reader sees.
  CHECK(enumName(f.id, "/table/state", nullptr, std::uint8_t{3}) == "reconstructed");
  CHECK(enumName(f.id, "/states", "state", std::int32_t{6}) == "CANCELLED");
  CHECK(enumName(f.id, "/checks", "verdict", std::uint8_t{1}) == "off");

  // Units on every numeric dataset, raw frames included; a description on every dataset.
  std::set<std::string> seen;
  for (const auto& [path, cls] : datasetsOf(f.id)) {
    INFO(path);
    seen.insert(path);
    const hid_t d = H5Dopen2(f.id, path.c_str(), H5P_DEFAULT);
    CHECK(stringAttr(d, "description") != "<absent>");
    if (cls == H5T_INTEGER || cls == H5T_FLOAT) CHECK(stringAttr(d, "units") != "<absent>");
    H5Dclose(d);
  }
  CHECK(seen.count("/frames/pixels") == 1);
  CHECK(seen.count("/frames/attributes/camera_temperature_degC") == 1);
  const hid_t pixels = H5Dopen2(f.id, "/frames/pixels", H5P_DEFAULT);
  CHECK(stringAttr(pixels, "units") == "DN");
  H5Dclose(pixels);
}

TEST_CASE("a format 1 file still reads, and resumes as format 1", "[store][format]") {
  // The fixture was written by the format 1 writer: two frames (a dark one), two steps, pair 1's
  // table row, two states, a notice (tests/store/data/README.md).
  const fs::path file = freshPath("format1_session.h5");
  const std::string unpack = "gzip -dc '" + std::string(BRRDF_STORE_FORMAT1_FIXTURE) + "' > '" + file.string() + "'";
  REQUIRE(std::system(unpack.c_str()) == 0);
  {
    st::SessionReader r = st::SessionReader::open(file);
    const st::SessionSummary s = r.summary();
    CHECK(s.formatVersion == 1);
    CHECK(s.metadata.sessionId == "v1-fixture");
    CHECK(s.metadata.softwareCommit.empty());
    CHECK(s.steps.size() == 2);
    REQUIRE(s.states.size() == 2);
    CHECK(s.states[1].state == 4);
    CHECK(s.states[1].reason == "done");
    const std::vector<st::FrameRecord> frames = r.frameRecords();
    REQUIRE(frames.size() == 2);
    CHECK(frames[1].exposureUs == 2000.0);
    CHECK(std::isnan(frames[1].exposureSetUs));  // format 1 did not record it
    CHECK(frames[1].ledSlot == -1);
    CHECK(r.framePixels(1) == std::vector<std::uint16_t>{101, 102, 103, 104, 105, 106});
    const st::TableSlab slab = r.tableSlab(1);
    REQUIRE(slab.mean.size() == 8);
    CHECK(slab.mean[0] == 0.5F);
    CHECK(slab.mean[7] == 0.25F);
    CHECK(slab.state[7] == 3);
    CHECK(r.notices() == std::vector<std::string>{"a format-1 notice"});
  }
  {
    auto w = st::SessionWriter::resume(file);
    CHECK(w.summary().formatVersion == 1);
    CHECK(w.summary().states.back().state == 4);
    w.appendFrame({.step = 2, .pairIndex = 0, .exposureUs = 4000.0, .cameraTemperatureC = 30.0},
                  std::vector<std::uint16_t>(6, 9));
    w.appendStep({.step = 2, .pairIndex = 0, .firstFrame = 2, .frameCount = 1});
    st::TableSlab slab;
    slab.mean.assign(8, 0.125F), slab.variance.assign(8, 0.0F), slab.count.assign(8, 1), slab.state.assign(8, 1);
    w.writeTableSlab(0, slab);
    w.appendState({.state = 2, .reason = "resumed"});
    w.appendCheck({.step = 2, .turntableDeg = 30});  // format 1 has no /checks: nothing to write to
  }
  st::SessionReader r = st::SessionReader::open(file);
  CHECK(r.summary().formatVersion == 1);
  CHECK(r.summary().states.back().reason == "resumed");
  CHECK(r.summary().states.back().state == 2);
  CHECK(r.frameRecords().size() == 3);
  CHECK(std::isnan(r.frameRecords()[2].cameraTemperatureC));  // no place for it in format 1
  CHECK(r.tableSlab(0).mean[5] == 0.125F);
  CHECK(r.tableSlab(1).mean[0] == 0.5F);
  CHECK(r.checks().empty());
}
