// fuzz_session_file.cpp — opening, reading, resuming and salvaging a damaged session file.
//
// What is fuzzed is what our reader trusts: the values in the file. The target writes one
// small, complete session (frames, steps, states, table, PCA, checks, audit) once, finds where
// HDF5 keeps each dataset's raw data (contiguous or chunk by chunk), and for every input
// overwrites bytes inside those regions only (and optionally truncates the file, as a kill -9
// mid-write can), then opens the result as brrdfd and `brrdfctl report` do, or resumes or
// salvages it as brrdfd does after a crash. Every outcome must be data or a StoreError; an
// abort, a leak, an out-of-bounds access or an allocation sized by a damaged count is a
// finding. Byte-level damage to HDF5's own metadata (object headers, B-trees, heaps) is not
// fuzzed: its parsing is libhdf5's, outside this tree (docs/fuzzing.md).
//
// Input: one flag byte (bits 0–1: 0 read, 1 resume, 2 salvage; bit 2: truncate), then patches
// of (region u16, offset u32, length u8 1…16, bytes), then for a truncation its length u32.
#include <hdf5.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "brrdf/store/session_file.hpp"
#include "fuzz_support.hpp"

namespace {
namespace st = brrdf::store;
namespace fs = std::filesystem;

constexpr int kW = 4, kH = 3;

struct Region {
  std::uint64_t offset = 0, size = 0;
};

struct Seed {
  fs::path dir;
  std::vector<char> bytes;
  std::vector<Region> regions;
};

st::SessionMetadata metadata() {
  st::SessionMetadata m;
  m.sessionId = "s-fuzz";
  m.name = "fuzz session";
  m.material = "fluorescent-orange";
  m.softwareVersion = "0.1.0";
  m.createdUtc = "2026-12-18T08:00:00Z";
  m.planJson = R"({"strategy":"FULL","turntableDeg":[20,50]})";
  m.rigConfigToml = "[camera]\nuri = \"gige://127.0.0.1\"\n";
  m.devices = {{"camera", "SimCam", "SN1", "1.0", "gige://127.0.0.1"}};
  m.excitationNm = {400.0, 500.0};
  m.emissionNm = {450.0, 500.0};
  m.anglesDeg = {20.0, 50.0};
  m.tableResolution = 2;
  m.frameWidthPx = kW;
  m.frameHeightPx = kH;
  return m;
}

void writeSeed(const fs::path& file) {
  st::SessionWriter w = st::SessionWriter::create(file, metadata());
  w.appendState({1, 0.0, 1.8e9, "created"});
  w.appendState({2, 0.0, 1.8e9, "started by operator"});
  std::uint64_t frame = 0;
  for (std::uint64_t step = 0; step < 3; ++step) {
    const std::int32_t pair = static_cast<std::int32_t>(step) - 1;  // step 0: the dark series
    const std::uint64_t first = frame;
    for (int i = 0; i < 2; ++i, ++frame) {
      st::FrameRecord r;
      r.step = step;
      r.pairIndex = pair;
      r.dark = pair < 0;
      r.turntableDeg = 20.0;
      r.exposureUs = 1000.0 * (i + 1);
      r.cameraFrameId = 100 + frame;
      r.rigTimeS = 0.5 * static_cast<double>(frame);
      r.ledSlot = 1;
      std::vector<std::uint16_t> px(kW * kH);
      for (std::size_t k = 0; k < px.size(); ++k) px[k] = static_cast<std::uint16_t>(frame * 977 + k * 31);
      w.appendFrame(r, px);
    }
    if (pair >= 0) {
      st::TableSlab slab;
      slab.mean.assign(8, 0.25f);
      slab.variance.assign(8, 0.01f);
      slab.count.assign(8, 3);
      slab.state.assign(8, 1);
      w.writeTableSlab(static_cast<std::size_t>(pair), slab);
    }
    w.appendStep({step, pair, 20.0, first, 2, static_cast<double>(step), static_cast<double>(step) + 0.9, 8});
  }
  w.appendDecision("k = 1 pairs per angle");
  w.appendNotice("camera: temperature 12 °C");
  st::GeometricCheck check;
  check.step = 1;
  check.turntableDeg = 20.0;
  check.verdict = st::GeometricCheck::Verdict::kWithin;
  w.appendCheck(check);
  w.appendAudit({1.8e9, 1.0, "alice", "operator", "ipv4:127.0.0.1:5000", "PauseSession", "lunch"});
  w.writePca({{0.1, 0.2}, {0.7, 0.7}, {1.0}, {1}});
}

/// Where each dataset's raw data lies in the file (not compact ones, not variable-length ones:
/// their raw data are heap addresses, i.e. HDF5 metadata).
std::vector<Region> rawDataRegions(const fs::path& file) {
  std::vector<Region> out;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  brrdf::fuzz::require(f >= 0, "the seed session file opens");
  const auto visit = [](hid_t root, const char* name, const H5O_info_t* info, void* data) -> herr_t {
    if (info->type != H5O_TYPE_DATASET) return 0;
    auto& regions = *static_cast<std::vector<Region>*>(data);
    const hid_t d = H5Dopen2(root, name, H5P_DEFAULT);
    const hid_t type = H5Dget_type(d);
    const hid_t dcpl = H5Dget_create_plist(d);
    const bool variable = H5Tdetect_class(type, H5T_VLEN) > 0 || H5Tis_variable_str(type) > 0 ||
                          H5Tdetect_class(type, H5T_REFERENCE) > 0;
    if (!variable) {
      if (H5Pget_layout(dcpl) == H5D_CONTIGUOUS) {
        const haddr_t at = H5Dget_offset(d);
        const hsize_t size = H5Dget_storage_size(d);
        if (at != HADDR_UNDEF && size > 0) regions.push_back({at, size});
      } else if (H5Pget_layout(dcpl) == H5D_CHUNKED) {
        hsize_t chunks = 0;
        const hid_t space = H5Dget_space(d);  // HDF5 1.10.8 refuses H5S_ALL here
        H5Dget_num_chunks(d, space, &chunks);
        for (hsize_t i = 0; i < chunks; ++i) {
          hsize_t corner[H5S_MAX_RANK] = {};
          unsigned mask = 0;
          haddr_t at = HADDR_UNDEF;
          hsize_t size = 0;
          if (H5Dget_chunk_info(d, space, i, corner, &mask, &at, &size) >= 0 && at != HADDR_UNDEF && size > 0)
            regions.push_back({at, size});
        }
        H5Sclose(space);
      }
    }
    H5Pclose(dcpl);
    H5Tclose(type);
    H5Dclose(d);
    return 0;
  };
  H5Ovisit(f, H5_INDEX_NAME, H5_ITER_NATIVE, visit, &out);
  H5Fclose(f);
  return out;
}

const Seed& seed() {
  static const Seed s = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    Seed made;
    const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    made.dir = base / ("brrdf-fuzz-session-" + std::to_string(::getpid()));
    fs::remove_all(made.dir);
    fs::create_directories(made.dir);
    const fs::path file = made.dir / "seed.h5";
    writeSeed(file);
    std::ifstream in(file, std::ios::binary);
    made.bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    made.regions = rawDataRegions(file);
    brrdf::fuzz::require(!made.regions.empty(), "the seed file has raw data to damage");
    std::uint64_t raw = 0;
    for (const Region& r : made.regions) raw += r.size;
    std::fprintf(stderr, "fuzz_session_file: seed %zu bytes, %zu raw-data regions (%llu bytes) to damage\n", made.bytes.size(),
                 made.regions.size(), static_cast<unsigned long long>(raw));
    fs::remove(file);
    std::atexit([] { std::error_code ec; fs::remove_all(seed().dir, ec); });
    return made;
  }();
  return s;
}

void readEverything(const fs::path& file) {
  st::SessionReader reader = st::SessionReader::open(file, 1);
  const st::SessionSummary summary = reader.summary();
  const std::vector<st::FrameRecord> frames = reader.frameRecords();
  for (std::uint64_t i = 0; i < frames.size() && i < 16; ++i) (void)reader.framePixels(i);
  for (std::size_t p = 0; p < summary.metadata.excitationNm.size() && p < 16; ++p) (void)reader.tableSlab(p);
  (void)reader.decisions();
  (void)reader.notices();
  (void)reader.checks();
  (void)reader.audit();
  (void)reader.pca();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Seed& s = seed();
  brrdf::fuzz::Bytes input(data, size);
  const std::uint8_t flags = input.byte();
  std::vector<char> bytes = s.bytes;
  while (input.left() > (flags & 4 ? 4u : 0u) + 7) {
    const Region& r = s.regions[input.u16() % s.regions.size()];
    const std::uint64_t at = r.offset + input.u32() % r.size;
    const std::size_t n = 1 + input.byte() % 16;
    const std::string patch = input.take(n);
    for (std::size_t k = 0; k < patch.size() && at + k < r.offset + r.size && at + k < bytes.size(); ++k)
      bytes[at + k] = patch[k];
  }
  if (flags & 4) bytes.resize(input.u32() % (bytes.size() + 1));

  const fs::path file = s.dir / "case.h5";
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  try {
    switch (flags & 3) {
      case 0: readEverything(file); break;
      case 1: {
        st::SessionWriter w = st::SessionWriter::resume(file);
        (void)w.summary();
        break;
      }
      default: {
        st::SessionWriter w = st::SessionWriter::salvage(file, "fuzz: damaged on purpose");
        (void)w.summary();
        break;
      }
    }
  } catch (const st::StoreError&) {
  }
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(s.dir, ec)) fs::remove(entry.path(), ec);
  return 0;
}
