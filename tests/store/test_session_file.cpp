// The session file: exact round trips, checksums and compression, SWMR reading while a writer
// appends (in this process and from another), argument errors, and crash + resume.
#include <catch2/catch.hpp>

#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/store/session_file.hpp"
#include "fresh_path.hpp"

namespace st = brrdf::store;
namespace fs = std::filesystem;

namespace {

constexpr int kW = 6;
constexpr int kH = 4;
constexpr std::size_t kPx = static_cast<std::size_t>(kW * kH);
constexpr H5Z_filter_t kBloscFilter = 32001;  ///< hdf5-blosc (blosc_filter.h FILTER_BLOSC)

using brrdf::store::test::freshPath;

st::SessionMetadata metadata() {
  st::SessionMetadata m;
  m.sessionId = "s-42";
  m.name = "test session";
  m.material = "PTFE ✓";
  m.softwareVersion = "0.1.0-test";
  m.createdUtc = "2026-12-13T12:00:00Z";
  m.planJson = R"({"pairs":[1,2]})";
  m.rigConfigToml = "[camera]\nuri = \"sim://\"\n";
  m.daemonConfigToml = "[rig]\nconfig = \"rig.toml\"\n[sensor]\ngain_e_per_dn = 0.5\n";
  m.devices = {{"camera", "SimCam", "SN1", "fw 1.2", "sim://camera"},
               {"turntable", "SimTT", "SN2", "fw 3", "sim://turntable"}};
  m.excitationNm = {400.0, 500.0, 600.0};
  m.emissionNm = {450.0, 550.5, 650.25};
  m.anglesDeg = {0.0, 15.0, 30.0};
  m.tableResolution = 3;
  m.frameWidthPx = kW;
  m.frameHeightPx = kH;
  return m;
}

std::vector<std::uint16_t> framePixels(std::uint64_t seed) {
  std::vector<std::uint16_t> px(kPx);
  for (std::size_t i = 0; i < kPx; ++i) px[i] = static_cast<std::uint16_t>((seed * 7919U + i * 131U) & 0xFFFFU);
  px[0] = 0xFFFF;  // saturated
  px[1] = 0;
  return px;
}

st::FrameRecord frameRecord(std::uint64_t step, std::int32_t pair, std::uint64_t id) {
  st::FrameRecord r;
  r.step = step;
  r.pairIndex = pair;
  r.dark = pair < 0;
  r.turntableDeg = 15.0 * static_cast<double>(step);
  r.exposureUs = 1000.0 + static_cast<double>(id);
  r.cameraFrameId = 1000 + id;
  r.rigTimeS = 0.25 * static_cast<double>(id);
  return r;
}

/// Runs `write` in a forked child that then dies by SIGKILL with the writer `write` returns
/// still open: a crash right after it.
template <class Write>
void writeThenKill(Write write) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    try {
      st::SessionWriter open = write();
      ::raise(SIGKILL);
    } catch (...) {
    }
    ::_exit(1);
  }
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);
}

/// Appends `count` frames of step `step` and (when `complete`) its step record.
void writeStep(st::SessionWriter& w, std::uint64_t step, std::int32_t pair, std::uint32_t count, bool complete) {
  const std::uint64_t first = w.summary().frameCount;
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint64_t id = first + i;
    REQUIRE(w.appendFrame(frameRecord(step, pair, id), framePixels(id)) == id);
  }
  if (!complete) return;
  st::StepRecord s;
  s.step = step;
  s.pairIndex = pair;
  s.turntableDeg = 15.0 * static_cast<double>(step);
  s.firstFrame = first;
  s.frameCount = count;
  s.rigTimeStartS = static_cast<double>(step);
  s.rigTimeEndS = static_cast<double>(step) + 0.5;
  s.samples = 10 * step + 1;
  w.appendStep(s);
}

void requireSameStep(const st::StepRecord& a, const st::StepRecord& b) {
  CHECK(a.step == b.step);
  CHECK(a.pairIndex == b.pairIndex);
  CHECK(a.turntableDeg == b.turntableDeg);
  CHECK(a.firstFrame == b.firstFrame);
  CHECK(a.frameCount == b.frameCount);
  CHECK(a.rigTimeStartS == b.rigTimeStartS);
  CHECK(a.rigTimeEndS == b.rigTimeEndS);
  CHECK(a.samples == b.samples);
}

void requireSameFrame(const st::FrameRecord& a, const st::FrameRecord& b) {
  CHECK(a.step == b.step);
  CHECK(a.pairIndex == b.pairIndex);
  CHECK(a.turntableDeg == b.turntableDeg);
  CHECK(a.exposureUs == b.exposureUs);
  CHECK(a.dark == b.dark);
  CHECK(a.cameraFrameId == b.cameraFrameId);
  CHECK(a.rigTimeS == b.rigTimeS);
}

/// The filters on a dataset's creation property list, by id.
std::vector<H5Z_filter_t> filtersOf(const fs::path& file, const char* dataset) {
  std::vector<H5Z_filter_t> out;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, dataset, H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hid_t dcpl = H5Dget_create_plist(d);
  const int n = H5Pget_nfilters(dcpl);
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0;
    std::size_t nvalues = 0;
    unsigned filterConfig = 0;
    out.push_back(H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &nvalues, nullptr, 0, nullptr,
                                 &filterConfig));
  }
  H5Pclose(dcpl);
  H5Dclose(d);
  H5Fclose(f);
  return out;
}

/// The cd_values of filter `index` of a dataset's creation property list.
std::vector<unsigned> filterValues(const fs::path& file, const char* dataset, unsigned index) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, dataset, H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hid_t dcpl = H5Dget_create_plist(d);
  unsigned flags = 0;
  std::size_t nvalues = 16;
  std::vector<unsigned> values(nvalues);
  unsigned filterConfig = 0;
  CHECK(H5Pget_filter2(dcpl, index, &flags, &nvalues, values.data(), 0, nullptr, &filterConfig) >= 0);
  values.resize(std::min<std::size_t>(nvalues, 16));
  H5Pclose(dcpl);
  H5Dclose(d);
  H5Fclose(f);
  return values;
}

/// The bytes chunk `frame` of a (N, H, W) dataset takes in the file (after its filters).
std::uint64_t chunkBytes(const fs::path& file, const char* dataset, hsize_t frame) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, dataset, H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hsize_t offset[3] = {frame, 0, 0};
  hsize_t bytes = 0;
  CHECK(H5Dget_chunk_storage_size(d, offset, &bytes) >= 0);
  H5Dclose(d);
  H5Fclose(f);
  return bytes;
}

std::vector<double> readDoubles(const fs::path& file, const char* dataset) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, dataset, H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hid_t space = H5Dget_space(d);
  const auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(space));
  std::vector<double> out(n);
  CHECK(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
  return out;
}

}  // namespace

TEST_CASE("the /axes datasets are the bin centres of brrdf::core's angular binning", "[store]") {
  const fs::path file = freshPath("axes.h5");
  st::SessionMetadata m = metadata();
  m.tableResolution = 8;
  { auto w = st::SessionWriter::create(file, m); }
  const brrdf::AngularBinning binning(8);
  const std::vector<double> thetaH = readDoubles(file, "/axes/theta_h_deg");
  const std::vector<double> thetaD = readDoubles(file, "/axes/theta_d_deg");
  const std::vector<double> phiD = readDoubles(file, "/axes/phi_d_deg");
  REQUIRE(thetaH.size() == 8);
  REQUIRE(thetaD.size() == 8);
  REQUIRE(phiD.size() == 8);
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  for (int i = 0; i < 8; ++i) {
    const auto k = static_cast<std::size_t>(i);
    CHECK(thetaH[k] == Approx(binning.binCentre(binning.indexOf(i, 0, 0)).thetaHRad * kDeg));
    CHECK(thetaD[k] == Approx(binning.binCentre(binning.indexOf(0, i, 0)).thetaDRad * kDeg));
    CHECK(phiD[k] == Approx(binning.binCentre(binning.indexOf(0, 0, i)).phiDRad * kDeg));
  }
}

TEST_CASE("a session round trips exactly: metadata, frames, steps, table, states, texts, PCA", "[store]") {
  const fs::path file = freshPath("roundtrip.h5");
  const st::SessionMetadata m = metadata();
  const std::size_t B = 27;
  st::TableSlab slab;
  for (std::size_t i = 0; i < B; ++i) {
    slab.mean.push_back(0.5F * static_cast<float>(i) + 0.125F);
    slab.variance.push_back(1e-6F * static_cast<float>(i));
    slab.count.push_back(static_cast<std::uint32_t>(i * 3));
    slab.state.push_back(static_cast<std::uint8_t>(i % 3));
  }
  st::PcaRecord pca{{1.0, 2.0, 3.0}, {0.1, 0.2, 0.3, -0.4, 0.5, -0.6}, {9.0, 0.5}, {2, 0}};
  const std::string longReason(2000, 'x');
  std::vector<st::StepRecord> written;
  {
    auto w = st::SessionWriter::create(file, m);
    writeStep(w, 0, -1, 2, true);
    writeStep(w, 1, 0, 3, true);
    writeStep(w, 2, 2, 1, true);
    w.writeTableSlab(1, slab);
    w.appendState({1, 0.5, 1.7e9, "running"});
    w.appendState({2, 1.5, 1.7e9 + 1.0, longReason});
    w.appendDecision("select pairs 0 and 2");
    w.appendNotice("lamp warm-up");
    w.appendNotice("");
    w.writePca(pca);
    CHECK(w.summary().frameCount == 6);
    CHECK(w.summary().steps.size() == 3);
    CHECK(w.path() == file);
    written = w.summary().steps;
  }
  auto r = st::SessionReader::open(file);
  const st::SessionSummary s = r.summary();
  const st::SessionMetadata& g = s.metadata;
  CHECK(g.sessionId == m.sessionId);
  CHECK(g.name == m.name);
  CHECK(g.material == m.material);
  CHECK(g.softwareVersion == m.softwareVersion);
  CHECK(g.createdUtc == m.createdUtc);
  CHECK(g.planJson == m.planJson);
  CHECK(g.rigConfigToml == m.rigConfigToml);
  CHECK(g.daemonConfigToml == m.daemonConfigToml);
  REQUIRE(g.devices.size() == 2);
  CHECK(g.devices[1].role == "turntable");
  CHECK(g.devices[1].model == "SimTT");
  CHECK(g.devices[1].serial == "SN2");
  CHECK(g.devices[1].firmware == "fw 3");
  CHECK(g.devices[1].uri == "sim://turntable");
  CHECK(g.excitationNm == m.excitationNm);
  CHECK(g.emissionNm == m.emissionNm);
  CHECK(g.anglesDeg == m.anglesDeg);
  CHECK(g.tableResolution == 3);
  CHECK(g.frameWidthPx == kW);
  CHECK(g.frameHeightPx == kH);

  CHECK(s.frameCount == 6);
  REQUIRE(s.steps.size() == 3);
  CHECK(s.steps[0].pairIndex == -1);
  CHECK(s.steps[1].firstFrame == 2);
  CHECK(s.steps[1].frameCount == 3);
  CHECK(s.steps[2].samples == 21);
  CHECK(s.steps[2].rigTimeEndS == 2.5);
  for (std::size_t i = 0; i < 3; ++i) requireSameStep(s.steps[i], written[i]);
  REQUIRE(s.states.size() == 2);
  CHECK(s.states[0].state == 1);
  CHECK(s.states[0].reason == "running");
  CHECK(s.states[1].unixTimeS == 1.7e9 + 1.0);
  CHECK(s.states[1].reason == std::string(1023, 'x'));

  const std::vector<st::FrameRecord> frames = r.frameRecords();
  REQUIRE(frames.size() == 6);
  requireSameFrame(frames[0], frameRecord(0, -1, 0));
  requireSameFrame(frames[4], frameRecord(1, 0, 4));
  requireSameFrame(frames[5], frameRecord(2, 2, 5));
  for (std::uint64_t i = 0; i < 6; ++i) CHECK(r.framePixels(i) == framePixels(i));
  CHECK_THROWS_AS(r.framePixels(6), st::StoreError);

  const st::TableSlab back = r.tableSlab(1);
  CHECK(back.mean == slab.mean);
  CHECK(back.variance == slab.variance);
  CHECK(back.count == slab.count);
  CHECK(back.state == slab.state);
  const st::TableSlab empty = r.tableSlab(0);
  CHECK(empty.mean == std::vector<float>(B, 0.0F));
  CHECK(empty.count == std::vector<std::uint32_t>(B, 0U));

  CHECK(r.decisions() == std::vector<std::string>{"select pairs 0 and 2"});
  CHECK(r.notices() == std::vector<std::string>{"lamp warm-up", ""});
  const st::PcaRecord p = r.pca();
  CHECK(p.mean == pca.mean);
  CHECK(p.basis == pca.basis);
  CHECK(p.eigenvalues == pca.eigenvalues);
  CHECK(p.selectedPairs == pca.selectedPairs);
}

TEST_CASE("a writer without a daemon config writes no /metadata/daemon_config_toml, and it reads back empty", "[store]") {
  const auto file = freshPath("no-daemon-config.h5");
  st::SessionMetadata m = metadata();
  m.daemonConfigToml.clear();  // an in-process run, or a file from before it was recorded
  { auto w = st::SessionWriter::create(file, m); }
  CHECK(st::SessionReader::open(file).summary().metadata.daemonConfigToml.empty());
  CHECK(st::SessionReader::open(file).summary().metadata.rigConfigToml == m.rigConfigToml);
}

TEST_CASE("rewriting every pair's table slab after each step wastes no file space", "[store]") {
  // The engine rewrites a pair's /table slab after every step of it (a paper-scale OURS plan:
  // ~3 000 rewrites). A chunk that changes size on each rewrite (a compressed one) gets new
  // space each time, which the file never gets back: ~0.4 GB per paper-length file. Written
  // once vs 40 times with changing values, the two files must be the same size to 2 %.
  st::SessionMetadata m = metadata();
  m.tableResolution = 16;
  m.excitationNm.assign(8, 500.0);
  m.emissionNm.assign(8, 500.0);
  const std::size_t B = 16 * 16 * 16;
  auto slabOf = [&](std::uint32_t round) {
    st::TableSlab slab;
    std::uint64_t x = 0x9E3779B97F4A7C15ULL * (round + 1);
    for (std::size_t i = 0; i < B; ++i) {
      x ^= x << 13, x ^= x >> 7, x ^= x << 17;  // noise: its compressed size changes every round
      slab.mean.push_back(static_cast<float>(x % 100000) * 1e-3F);
      slab.variance.push_back(static_cast<float>((x >> 20) % 1000) * 1e-6F);
      slab.count.push_back(static_cast<std::uint32_t>(round + (x >> 40) % 3));
      slab.state.push_back(1);
    }
    return slab;
  };
  auto write = [&](const fs::path& file, std::uint32_t rounds) {
    auto w = st::SessionWriter::create(file, m);
    writeStep(w, 0, -1, 2, true);
    for (std::uint32_t r = 0; r < rounds; ++r) {
      writeStep(w, r + 1, static_cast<std::int32_t>(r % 8), 1, true);
      for (std::size_t p = 0; p < 8; ++p) w.writeTableSlab(p, slabOf(r));
    }
  };
  const fs::path once = freshPath("table-once.h5");
  const fs::path often = freshPath("table-often.h5");
  write(once, 1);
  write(often, 40);
  const auto onceBytes = static_cast<double>(fs::file_size(once));
  const auto oftenBytes = static_cast<double>(fs::file_size(often));
  INFO("written once: " << onceBytes << " bytes, 40 times: " << oftenBytes << " bytes");
  CHECK(oftenBytes < 1.02 * onceBytes + 64 * 1024);  // + the 39 extra steps' frames and records
}

TEST_CASE("/audit round trips: who changed the session, from where, and why", "[store]") {
  const fs::path file = freshPath("audit.h5");
  const std::string longDetail(3000, 'r');
  {
    auto w = st::SessionWriter::create(file, metadata());
    w.appendAudit({1.7e9, 0.0, "anna", "operator", "ipv4:127.0.0.1:41234", "CreateSession", "name \"night 1\""});
    w.appendAudit({1.7e9 + 5, 2.5, "", "admin", "unix:/var/lib/brrdf/sessions/brrdfd.sock", "PauseSession", longDetail});
  }
  auto r = st::SessionReader::open(file);
  const std::vector<st::AuditRecord> audit = r.audit();
  REQUIRE(audit.size() == 2);
  CHECK(audit[0].unixTimeS == 1.7e9);
  CHECK(audit[0].tokenName == "anna");
  CHECK(audit[0].role == "operator");
  CHECK(audit[0].peer == "ipv4:127.0.0.1:41234");
  CHECK(audit[0].action == "CreateSession");
  CHECK(audit[0].detail == "name \"night 1\"");
  CHECK(audit[1].rigTimeS == 2.5);
  CHECK(audit[1].tokenName.empty());
  CHECK(audit[1].detail == longDetail.substr(0, 1023));  // cut to the field, never overflowing it
}

TEST_CASE("writePca replaces the previous PCA, also with fewer components, while SWMR writing", "[store]") {
  const fs::path file = freshPath("pca.h5");
  auto w = st::SessionWriter::create(file, metadata());
  auto r = st::SessionReader::open(file);
  CHECK(r.pca().mean.empty());
  w.writePca({{1.0, 2.0, 3.0}, {0.1, 0.2, 0.3, -0.4, 0.5, -0.6, 0.7, 0.8, 0.9}, {9.0, 0.5, 0.1}, {2, 0, 1}});
  CHECK(r.pca().eigenvalues.size() == 3);
  const st::PcaRecord smaller{{4.0, 5.0, 6.0}, {1.0, 0.0, 0.0}, {2.0}, {1}};
  w.writePca(smaller);
  const st::PcaRecord p = r.pca();
  CHECK(p.mean == smaller.mean);
  CHECK(p.basis == smaller.basis);
  CHECK(p.eigenvalues == smaller.eigenvalues);
  CHECK(p.selectedPairs == smaller.selectedPairs);
}

TEST_CASE("frames carry Fletcher32, the gzip variant adds shuffle + deflate and round trips", "[store]") {
  const fs::path plain = freshPath("plain.h5");
  const fs::path packed = freshPath("packed.h5");
  {
    auto a = st::SessionWriter::create(plain, metadata());
    auto b = st::SessionWriter::create(packed, metadata(), {.frameCompression = st::FrameCompression::kGzip});
    writeStep(a, 0, 1, 3, true);
    writeStep(b, 0, 1, 3, true);
  }
  CHECK(filtersOf(plain, "/frames/pixels") == std::vector<H5Z_filter_t>{H5Z_FILTER_FLETCHER32});
  CHECK(filtersOf(packed, "/frames/pixels") ==
        std::vector<H5Z_filter_t>{H5Z_FILTER_SHUFFLE, H5Z_FILTER_DEFLATE, H5Z_FILTER_FLETCHER32});
  // The table is never filtered (rewritten in place after every step), whatever the frames use.
  CHECK(filtersOf(packed, "/table/mean").empty());
  auto r = st::SessionReader::open(packed);
  for (std::uint64_t i = 0; i < 3; ++i) CHECK(r.framePixels(i) == framePixels(i));
}

TEST_CASE("the blosc variant carries filter 32001 (lz4, byte shuffle) + Fletcher32 and round trips", "[store][blosc]") {
  const fs::path packed = freshPath("blosc.h5");
  {
    auto w = st::SessionWriter::create(packed, metadata(), {.frameCompression = st::FrameCompression::kBlosc});
    writeStep(w, 0, 1, 3, true);
  }
  CHECK(filtersOf(packed, "/frames/pixels") == std::vector<H5Z_filter_t>{kBloscFilter, H5Z_FILTER_FLETCHER32});
  CHECK(filtersOf(packed, "/table/mean").empty());
  const std::vector<unsigned> cd = filterValues(packed, "/frames/pixels", 0);
  REQUIRE(cd.size() == 7);
  CHECK(cd[2] == 2);                 // bytes per element (set_local)
  CHECK(cd[3] == kPx * 2);           // chunk bytes (set_local)
  CHECK(cd[4] == 5);                 // clevel
  CHECK(cd[5] == 1);                 // byte shuffle
  CHECK(cd[6] == 1);                 // lz4
  auto r = st::SessionReader::open(packed);
  CHECK(r.summary().frameCount == 3);
  for (std::uint64_t i = 0; i < 3; ++i) CHECK(r.framePixels(i) == framePixels(i));
}

TEST_CASE("a realistic frame (noise around a level) is stored smaller than raw, bit-exactly", "[store][blosc]") {
  constexpr int kBigW = 320;
  constexpr int kBigH = 240;
  st::SessionMetadata m = metadata();
  m.frameWidthPx = kBigW;
  m.frameHeightPx = kBigH;
  // Dark level ~1200 DN with shot + read noise of ~±20 DN (sum of 4 uniforms ≈ Gaussian) and a
  // gentle gradient: what a camera frame of a diffuse sample looks like, not a run of zeros.
  std::vector<std::uint16_t> px(static_cast<std::size_t>(kBigW * kBigH));
  std::uint64_t state = 0x9E3779B97F4A7C15ULL;
  const auto uniform = [&state] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / static_cast<double>(1ULL << 53);
  };
  for (int y = 0; y < kBigH; ++y)
    for (int x = 0; x < kBigW; ++x) {
      const double noise = (uniform() + uniform() + uniform() + uniform() - 2.0) * 35.0;
      px[static_cast<std::size_t>(y * kBigW + x)] = static_cast<std::uint16_t>(1200.0 + 0.5 * x + 0.25 * y + noise);
    }
  const std::uint64_t raw = px.size() * sizeof(std::uint16_t);
  for (const auto mode : {st::FrameCompression::kGzip, st::FrameCompression::kBlosc}) {
    const std::string name(st::frameCompressionName(mode));
    INFO("frame_compression = " << name);
    const fs::path file = freshPath("realistic-" + name + ".h5");
    {
      auto w = st::SessionWriter::create(file, m, {.frameCompression = mode});
      w.appendFrame(frameRecord(0, 0, 0), px);
    }
    const std::uint64_t stored = chunkBytes(file, "/frames/pixels", 0);
    INFO("stored " << stored << " of " << raw << " bytes");
    CHECK(stored > 0);
    CHECK(stored < raw * 4 / 5);  // both reach ~0.6 on this frame
    auto r = st::SessionReader::open(file);
    CHECK(r.framePixels(0) == px);
  }
}

TEST_CASE("blosc without its plugin fails naming the plugin and the Debian package, writing nothing",
          "[store][errors]") {
  // Unload the filter and stop HDF5 from loading plugins: what a machine without the package sees.
  REQUIRE(H5Zfilter_avail(kBloscFilter) > 0);  // loads it if nothing has yet
  unsigned loading = 0;
  REQUIRE(H5PLget_loading_state(&loading) >= 0);
  REQUIRE(H5PLset_loading_state(0) >= 0);
  REQUIRE(H5Zunregister(kBloscFilter) >= 0);
  const fs::path file = freshPath("no_plugin.h5");
  std::string message = "no StoreError";
  try {
    (void)st::SessionWriter::create(file, metadata(), {.frameCompression = st::FrameCompression::kBlosc});
  } catch (const st::StoreError& e) {
    message = e.what();
  }
  H5PLset_loading_state(loading);
  CHECK(H5Zfilter_avail(kBloscFilter) > 0);  // loaded again
  CHECK_THAT(message, Catch::Contains("blosc") && Catch::Contains("hdf5-filter-plugin-blosc-serial") &&
                          Catch::Contains("32001") && Catch::Contains(file.string()));
  CHECK_FALSE(fs::exists(file));
}

TEST_CASE("frame_compression names round trip", "[store]") {
  CHECK(st::frameCompressionName(st::FrameCompression::kNone) == "none");
  CHECK(st::frameCompressionName(st::FrameCompression::kGzip) == "gzip");
  CHECK(st::frameCompressionName(st::FrameCompression::kBlosc) == "blosc");
}

TEST_CASE("a corrupted frame chunk fails its Fletcher32 check instead of returning bad pixels", "[store]") {
  const fs::path file = freshPath("corrupt.h5");
  {
    auto w = st::SessionWriter::create(file, metadata());
    std::vector<std::uint16_t> px(kPx, 0xBEEF);
    w.appendFrame(frameRecord(0, 0, 0), px);
  }
  // Flip one byte of the (unique) 0xBEEF run: the raw chunk, stored uncompressed.
  std::string bytes;
  {
    std::FILE* f = std::fopen(file.c_str(), "rb");
    REQUIRE(f != nullptr);
    char buf[4096];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) bytes.append(buf, n);
    std::fclose(f);
  }
  std::string pattern;
  for (std::size_t i = 0; i < kPx; ++i) pattern += "\xEF\xBE";
  const std::size_t at = bytes.find(pattern);
  REQUIRE(at != std::string::npos);
  bytes[at + 5] = '\x00';
  {
    std::FILE* f = std::fopen(file.c_str(), "r+b");
    REQUIRE(f != nullptr);
    std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
  }
  auto r = st::SessionReader::open(file);
  CHECK_THROWS_AS(r.framePixels(0), st::StoreError);
}

TEST_CASE("a reader in the same process sees each append while the writer is open", "[store][swmr]") {
  const fs::path file = freshPath("swmr_inproc.h5");
  auto w = st::SessionWriter::create(file, metadata());
  auto r = st::SessionReader::open(file);
  CHECK(r.summary().frameCount == 0);
  for (std::uint64_t i = 0; i < 4; ++i) {
    w.appendFrame(frameRecord(0, 1, i), framePixels(i));
    CHECK(r.summary().frameCount == i + 1);
    CHECK(r.frameRecords().size() == i + 1);
    CHECK(r.framePixels(i) == framePixels(i));
  }
  w.appendStep({0, 1, 0.0, 0, 4, 0.0, 1.0, 5});
  w.appendDecision("d");
  CHECK(r.summary().steps.size() == 1);
  CHECK(r.decisions().size() == 1);
}

TEST_CASE("a reader thread and a writer thread can use the module at the same time", "[store][swmr]") {
  const fs::path file = freshPath("threads.h5");
  auto w = st::SessionWriter::create(file, metadata());
  auto r = st::SessionReader::open(file);
  constexpr std::uint64_t kFrames = 60;
  std::thread writer([&] {
    for (std::uint64_t i = 0; i < kFrames; ++i) {
      w.appendFrame(frameRecord(0, 0, i), framePixels(i));
      if (i % 10 == 9) w.appendNotice("frame " + std::to_string(i));
    }
  });
  std::uint64_t seen = 0;
  bool consistent = true;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (seen < kFrames && std::chrono::steady_clock::now() < deadline) {
    const std::uint64_t n = r.summary().frameCount;
    consistent = consistent && n >= seen;
    seen = n;
    if (n > 0) consistent = consistent && r.framePixels(n - 1) == framePixels(n - 1);
    (void)r.notices();
  }
  writer.join();
  CHECK(seen == kFrames);
  CHECK(consistent);
  CHECK(r.frameRecords().size() == kFrames);
  CHECK(r.notices().size() == kFrames / 10);
}

TEST_CASE("a reader in another process sees each append while the writer is open (SWMR)", "[store][swmr]") {
  const fs::path file = freshPath("swmr_xproc.h5");
  int toChild[2];
  int toParent[2];
  REQUIRE(::pipe(toChild) == 0);
  REQUIRE(::pipe(toParent) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    // Writer: create, then one frame per "go" byte from the parent; acknowledge each. EOF from
    // the parent (it failed and closed its end) ends the child.
    ::close(toChild[1]);
    ::close(toParent[0]);
    int code = 0;
    try {
      auto w = st::SessionWriter::create(file, metadata());
      char c = 1;
      if (::write(toParent[1], &c, 1) != 1) ::_exit(3);
      for (std::uint64_t i = 0; i < 5; ++i) {
        if (::read(toChild[0], &c, 1) != 1) ::_exit(4);
        w.appendFrame(frameRecord(0, 2, i), framePixels(i));
        if (::write(toParent[1], &c, 1) != 1) ::_exit(5);
      }
      if (::read(toChild[0], &c, 1) != 1) ::_exit(6);  // parent done reading: close
    } catch (...) {
      code = 2;
    }
    ::_exit(code);
  }
  ::close(toChild[0]);
  ::close(toParent[1]);
  // However this test ends, the child sees EOF and is reaped (a failed REQUIRE must not hang).
  struct Reaper {
    pid_t pid;
    int fd;
    int status = -1;
    void finish() {
      if (fd >= 0) ::close(fd);
      fd = -1;
      if (pid > 0) ::waitpid(pid, &status, 0);
      pid = -1;
    }
    ~Reaper() { finish(); }
  } reaper{pid, toChild[1]};
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closeRead{toParent[0]};

  char c = 0;
  REQUIRE(::read(toParent[0], &c, 1) == 1);  // created
  {
    auto r = st::SessionReader::open(file);
    CHECK(r.summary().frameCount == 0);
    for (std::uint64_t i = 0; i < 5; ++i) {
      REQUIRE(::write(toChild[1], &c, 1) == 1);
      REQUIRE(::read(toParent[0], &c, 1) == 1);
      CHECK(r.summary().frameCount == i + 1);
      const std::vector<st::FrameRecord> frames = r.frameRecords();
      REQUIRE(frames.size() == i + 1);
      requireSameFrame(frames[i], frameRecord(0, 2, i));
      CHECK(r.framePixels(i) == framePixels(i));
    }
  }
  REQUIRE(::write(toChild[1], &c, 1) == 1);
  reaper.finish();
  CHECK(WIFEXITED(reaper.status));
  CHECK(WEXITSTATUS(reaper.status) == 0);
}

TEST_CASE("creating over an existing file fails naming the path", "[store][errors]") {
  const fs::path file = freshPath("exists.h5");
  { auto w = st::SessionWriter::create(file, metadata()); }
  const auto size = fs::file_size(file);
  try {
    (void)st::SessionWriter::create(file, metadata());
    FAIL("create over an existing file succeeded");
  } catch (const st::StoreError& e) {
    CHECK_THAT(e.what(), Catch::Contains(file.string()));
    CHECK_THAT(e.what(), Catch::Contains("exists"));
  }
  CHECK(fs::file_size(file) == size);
  CHECK_NOTHROW(st::SessionReader::open(file));
}

TEST_CASE("bad arguments fail with a StoreError naming the field", "[store][errors]") {
  const fs::path file = freshPath("bad_args.h5");
  auto w = st::SessionWriter::create(file, metadata());
  auto message = [](auto&& fn) -> std::string {
    try {
      fn();
    } catch (const st::StoreError& e) {
      return e.what();
    }
    return "no StoreError";
  };
  const std::string shortFrame =
      message([&] { w.appendFrame(frameRecord(0, 0, 0), std::vector<std::uint16_t>(kPx - 1)); });
  CHECK_THAT(shortFrame, Catch::Contains("pixels") && Catch::Contains(file.string()) && Catch::Contains("24"));
  const std::string badPair = message([&] { w.appendFrame(frameRecord(0, 3, 0), framePixels(0)); });
  CHECK_THAT(badPair, Catch::Contains("pairIndex") && Catch::Contains("3"));
  st::FrameRecord darkWithPair = frameRecord(0, 1, 0);
  darkWithPair.dark = true;
  CHECK_THAT(message([&] { w.appendFrame(darkWithPair, framePixels(0)); }), Catch::Contains("pairIndex"));
  CHECK_THAT(message([&] { w.writeTableSlab(3, st::TableSlab{}); }), Catch::Contains("pair 3"));
  st::TableSlab shortSlab{std::vector<float>(27), std::vector<float>(27), std::vector<std::uint32_t>(26),
                          std::vector<std::uint8_t>(27)};
  CHECK_THAT(message([&] { w.writeTableSlab(0, shortSlab); }), Catch::Contains("slab.count"));
  CHECK_THAT(message([&] { w.appendStep({0, 0, 0.0, 0, 1, 0.0, 0.0, 0}); }), Catch::Contains("frameCount"));
  CHECK_THAT(message([&] { w.appendStep({0, 7, 0.0, 0, 0, 0.0, 0.0, 0}); }), Catch::Contains("pairIndex"));
  CHECK_THAT(message([&] { w.writePca({{1.0}, {}, {}, {}}); }), Catch::Contains("pca.mean"));
  // Nothing was written by the rejected calls.
  CHECK(w.summary().frameCount == 0);
  auto r = st::SessionReader::open(file);
  CHECK(r.summary().frameCount == 0);
  CHECK(r.summary().steps.empty());

  st::SessionMetadata noPairs = metadata();
  noPairs.emissionNm.pop_back();
  CHECK_THAT(message([&] { (void)st::SessionWriter::create(freshPath("bad_meta.h5"), noPairs); }),
             Catch::Contains("emissionNm"));
  CHECK_FALSE(fs::exists(freshPath("bad_meta.h5")));
  CHECK_THAT(message([&] { (void)st::SessionReader::open(freshPath("missing.h5")); }),
             Catch::Contains("missing.h5"));
  CHECK_THAT(message([&] { (void)st::SessionWriter::resume(freshPath("missing.h5")); }),
             Catch::Contains("missing.h5"));
}

TEST_CASE("an HDF5 failure names the file, the operation and HDF5's own message", "[store][errors]") {
  const fs::path file = freshPath("not_hdf5.h5");
  {
    std::FILE* f = std::fopen(file.c_str(), "wb");
    REQUIRE(f != nullptr);
    std::fputs("this is not an HDF5 file\n", f);
    std::fclose(f);
  }
  try {
    (void)st::SessionReader::open(file);
    FAIL("opened a non-HDF5 file");
  } catch (const st::StoreError& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Catch::StartsWith(file.string() + ": opening"));
    CHECK_THAT(what, Catch::Contains("signature"));  // HDF5's innermost message
  }
  try {
    (void)st::SessionWriter::resume(file);
    FAIL("resumed a non-HDF5 file");
  } catch (const st::StoreError& e) {
    CHECK_THAT(e.what(), Catch::StartsWith(file.string() + ": resuming") && Catch::Contains("signature"));
  }
}

TEST_CASE("after kill -9 the file opens, resumes without the unfinished step, and never duplicates a frame",
          "[store][crash]") {
  const fs::path file = freshPath("crash.h5");
  writeThenKill([&] {
    auto w = st::SessionWriter::create(file, metadata());
    writeStep(w, 0, -1, 2, true);   // dark series: frames 0, 1
    writeStep(w, 1, 0, 3, true);    // frames 2..4
    w.appendState({1, 0.0, 0.0, "running"});
    writeStep(w, 2, 1, 4, false);   // frames 5..8, no step record: interrupted
    return w;
  });

  {
    // A reader opens the crashed file as it is: all 9 frames, 2 steps.
    auto r = st::SessionReader::open(file);
    const st::SessionSummary s = r.summary();
    CHECK(s.frameCount == 9);
    CHECK(s.steps.size() == 2);
    CHECK(r.framePixels(8) == framePixels(8));
  }
  {
    // The dead writer left the superblock's SWMR status flags set: a plain read-write open fails
    // (this is what resume() has to clear).
    const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, fapl);
    CHECK(f < 0);
    if (f >= 0) H5Fclose(f);
    H5Pclose(fapl);
  }
  {
    auto w = st::SessionWriter::resume(file);
    const st::SessionSummary& s = w.summary();
    CHECK(s.frameCount == 5);
    CHECK(w.framesDroppedOnResume() == 4);  // the interrupted step's frames 5..8, counted for the notice
    CHECK(w.salvageNote().empty());
    REQUIRE(s.steps.size() == 2);
    CHECK(s.steps[1].firstFrame == 2);
    REQUIRE(s.states.size() == 1);
    CHECK(s.states[0].reason == "running");
    CHECK(s.metadata.sessionId == "s-42");
    // A reader sees the truncation while the resumed writer is open.
    auto r = st::SessionReader::open(file);
    CHECK(r.summary().frameCount == 5);
    writeStep(w, 2, 1, 4, true);  // measured again: frames 5..8
    writeStep(w, 3, 2, 1, true);  // frame 9
    CHECK(w.summary().frameCount == 10);
    CHECK(r.summary().frameCount == 10);
  }
  // Crash a second time, now right after complete steps: resume keeps everything.
  {
    auto r = st::SessionReader::open(file);
    const st::SessionSummary s = r.summary();
    CHECK(s.frameCount == 10);
    REQUIRE(s.steps.size() == 4);
    std::uint64_t expectedFirst = 0;
    for (const st::StepRecord& step : s.steps) {
      CHECK(step.firstFrame == expectedFirst);  // contiguous, no overlap, no gap
      expectedFirst += step.frameCount;
    }
    CHECK(expectedFirst == s.frameCount);
    const std::vector<st::FrameRecord> frames = r.frameRecords();
    REQUIRE(frames.size() == 10);
    std::vector<std::uint64_t> ids;
    for (std::uint64_t i = 0; i < frames.size(); ++i) {
      requireSameFrame(frames[i], frameRecord(frames[i].step, frames[i].pairIndex, i));
      CHECK(r.framePixels(i) == framePixels(i));
      ids.push_back(frames[i].cameraFrameId);
    }
    std::sort(ids.begin(), ids.end());
    CHECK(std::adjacent_find(ids.begin(), ids.end()) == ids.end());
    CHECK(frames[5].step == 2);
    CHECK(frames[8].step == 2);
    CHECK(frames[9].step == 3);
  }
  // Resume of a cleanly closed file changes nothing.
  {
    auto w = st::SessionWriter::resume(file);
    CHECK(w.summary().frameCount == 10);
    CHECK(w.summary().steps.size() == 4);
  }
}

TEST_CASE("resume after a crash with frames written but no step at all drops them all", "[store][crash]") {
  const fs::path file = freshPath("crash_early.h5");
  writeThenKill([&] {
    auto w = st::SessionWriter::create(file, metadata());
    writeStep(w, 0, 0, 2, false);
    return w;
  });
  auto w = st::SessionWriter::resume(file);
  CHECK(w.summary().frameCount == 0);
  CHECK(w.summary().steps.empty());
  CHECK(w.appendFrame(frameRecord(0, 0, 0), framePixels(0)) == 0);
}

TEST_CASE("a crashed file whose tail never reached the disk is salvaged: the readable steps kept, nothing broken",
          "[store][crash]") {
  // HDF5 1.10 SWMR files killed mid-flush can reference metadata beyond what reached the disk
  // ("addr overflow" on the in-place resume: seen in the daemon's kill -9 test). Cutting the
  // crashed file's tail at many points reproduces every such state: each must resume (in place
  // or salvaged) to a file whose steps are contiguous and whose frames read back exactly, or
  // fail with a StoreError naming the file — and the salvage path must be exercised.
  const fs::path pristine = freshPath("salvage_pristine.h5");
  writeThenKill([&] {
    auto w = st::SessionWriter::create(pristine, metadata());
    w.appendState({1, 0.0, 0.0, "running"});
    for (std::uint64_t step = 0; step < 6; ++step) writeStep(w, step, static_cast<std::int32_t>(step % 3), 2, true);
    w.appendDecision("kept decision");
    writeStep(w, 6, 0, 2, false);
    return w;
  });
  const std::uintmax_t size = fs::file_size(pristine);
  int salvaged = 0, refused = 0;
  // 40 cuts over the file's second half (prime-ish stride: they land on every kind of block).
  for (std::uintmax_t cut = 61; cut < size / 2; cut += size / 80 + 7) {
    const fs::path file = freshPath("salvage.h5");
    fs::remove(fs::path(file.string() + ".damaged"));
    fs::copy_file(pristine, file);
    fs::resize_file(file, size - cut);
    try {
      auto w = st::SessionWriter::resume(file);
      if (!w.salvageNote().empty()) {
        ++salvaged;
        CHECK(w.salvageNote().find("salvage.h5.damaged") != std::string::npos);
        CHECK(fs::exists(fs::path(file.string() + ".damaged")));
      }
      const st::SessionSummary s = w.summary();
      CHECK(s.steps.size() <= 6);
      CHECK(s.states.size() == 1);
      std::uint64_t expectedFirst = 0;
      for (std::size_t i = 0; i < s.steps.size(); ++i) {
        CHECK(s.steps[i].step == i);
        CHECK(s.steps[i].firstFrame == expectedFirst);
        expectedFirst += s.steps[i].frameCount;
      }
      CHECK(s.frameCount == expectedFirst);
      for (std::uint64_t i = 0; i < s.frameCount; ++i) CHECK(w.framePixels(i) == framePixels(i));
      // The resumed file takes new steps after the kept ones.
      writeStep(w, s.steps.size(), 0, 1, true);
      CHECK(w.summary().frameCount == s.frameCount + 1);
    } catch (const st::StoreError& e) {
      ++refused;
      CHECK(std::string(e.what()).find("salvage.h5") != std::string::npos);
    }
  }
  INFO(salvaged << " salvaged, " << refused << " refused");
  CHECK(salvaged > 0);
}
