// daemon_bench.cpp — brrdfd's figures (docs/performance.md, "brrdfd: data path, control latency,
// memory"): frames → flushed HDF5, control-call latency while a capture runs and 20 clients
// watch, and the process RSS over a full plan. A plain timed run, printed as tables; nothing is
// asserted. It serves the simulator's GigE camera on 127.0.0.1: do not run it while a [gige]
// test runs.
//
//   build/bench/brrdf-daemon-bench [--only store|latency|memory|resume|abuse] [--frames 60] [--dirs /tmp,/dev/shm]
//       [--resume-at 50,5000 --resume-angles 30 --resume-plan full|ours]
//       [--calls 250] [--watchers 20] [--pace-ms 10] [--after-steps 0] [--width 340 --height 256] [--time-scale 200] [--angles 6]
#include <fcntl.h>
#include <hdf5.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include "brrdf/daemon/config.hpp"
#include "brrdf/daemon/services.hpp"
#include "brrdf/daemon/session_manager.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig.hpp"
#include "brrdf/store/resume_checkpoint.hpp"
#include "brrdf/store/session_file.hpp"
#include "brrdf/v1/plan.grpc.pb.h"
#include "brrdf/v1/rig.grpc.pb.h"
#include "brrdf/v1/session.grpc.pb.h"

namespace {

namespace v1 = brrdf::v1;
namespace sim = brrdf::sim;
namespace store = brrdf::store;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

std::filesystem::path freshDir(const std::filesystem::path& parent, const std::string& name) {
  static std::mt19937 random{std::random_device{}()};
  const auto dir = parent / ("brrdf-bench-" + name + "-" + std::to_string(random()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// =============================================================================================
// 1. Frames → flushed HDF5
// =============================================================================================

constexpr int kFullW = 1360, kFullH = 1024;
constexpr std::size_t kFullPixels = static_cast<std::size_t>(kFullW) * kFullH;
constexpr double kFrameBytes = 2.0 * kFullPixels;  // 2.79 MB
constexpr double kGigeBytesPerS = 125e6;            // 1 Gbit/s

/// A bracket of full frames as the simulator renders them: spectralon on the sphere at 45°,
/// 560 nm → 560 nm, exposures 1 ms / 20 ms / 400 ms (black level 100, read and shot noise,
/// the saturated specular core in the long one). What the compressed path really sees.
std::vector<std::vector<std::uint16_t>> renderedFrames() {
  const sim::Renderer renderer(sim::SimRigConfig::defaults(), sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), 7);
  std::vector<std::vector<std::uint16_t>> frames;
  std::uint64_t index = 0;
  for (double exposureUs : {1000.0, 20000.0, 400000.0}) {
    sim::FrameState s;
    s.betaDeg = 45;
    s.illuminationNm = 560;
    s.detectionNm = 560;
    s.exposureUs = exposureUs;
    for (int k = 0; k < 2; ++k) {  // two noise realisations each: no append sees the same bytes twice in a row
      s.frameIndex = ++index;
      std::vector<std::uint16_t> f(kFullPixels);
      renderer.render(s, f);
      frames.push_back(std::move(f));
    }
  }
  return frames;
}

store::SessionMetadata benchMetadata(int w, int h) {
  store::SessionMetadata m;
  m.sessionId = "bench";
  m.name = "bench";
  m.material = "spectralon";
  m.softwareVersion = "bench";
  m.createdUtc = "2026-12-13T00:00:00Z";
  m.planJson = "{}";
  m.rigConfigToml = "";
  for (int i = 0; i < 45; ++i) m.excitationNm.push_back(400 + 40 * (i % 9)), m.emissionNm.push_back(720);
  m.anglesDeg = {30, 60};
  m.tableResolution = 16;
  m.frameWidthPx = w;
  m.frameHeightPx = h;
  return m;
}

/// The table's name of a frame compression, and its target (docs/performance.md).
const char* compressionLabel(store::FrameCompression c) {
  switch (c) {
    case store::FrameCompression::kNone: return "plain";
    case store::FrameCompression::kGzip: return "shuffle+gz1";
    case store::FrameCompression::kBlosc: return "blosc-lz4";
  }
  return "?";
}
double compressionTarget(store::FrameCompression c) { return c == store::FrameCompression::kNone ? 500 : 120; }
constexpr store::FrameCompression kAllCompressions[] = {store::FrameCompression::kNone, store::FrameCompression::kGzip,
                                                        store::FrameCompression::kBlosc};

struct StoreFigure {
  std::string where;
  store::FrameCompression compression = store::FrameCompression::kNone;
  int frames = 0;
  double seconds = 0;
  double medianMs = 0, p90Ms = 0, maxMs = 0;
  double fileBytes = 0;
};

StoreFigure benchAppend(const std::filesystem::path& parent, store::FrameCompression compression, int frames,
                        const std::vector<std::vector<std::uint16_t>>& content) {
  const std::filesystem::path dir = freshDir(parent, "store");
  const std::filesystem::path file = dir / "session.h5";
  StoreFigure out;
  out.where = parent.string();
  out.compression = compression;
  out.frames = frames;
  std::vector<double> each;
  {
    store::SessionWriter w = store::SessionWriter::create(file, benchMetadata(kFullW, kFullH), {.frameCompression = compression});
    // Two warm-up frames (first chunk allocations, page-cache growth) are not counted.
    store::FrameRecord r;
    r.pairIndex = 0;
    for (int k = 0; k < 2; ++k) w.appendFrame(r, content[static_cast<std::size_t>(k) % content.size()]);
    const auto t0 = Clock::now();
    for (int i = 0; i < frames; ++i) {
      r.step = static_cast<std::uint64_t>(i / 3);
      r.exposureUs = 1000.0 * (i % 3);
      const auto t = Clock::now();
      w.appendFrame(r, content[static_cast<std::size_t>(i) % content.size()]);
      each.push_back(1e3 * secondsSince(t));
    }
    out.seconds = secondsSince(t0);
  }
  out.fileBytes = static_cast<double>(std::filesystem::file_size(file));
  out.medianMs = quantile(each, 0.5);
  out.p90Ms = quantile(each, 0.9);
  out.maxMs = *std::max_element(each.begin(), each.end());
  std::filesystem::remove_all(dir);
  return out;
}

/// The same append with the HDF5 C API, timed per call: H5Dset_extent + H5Dwrite (filters:
/// Fletcher32, shuffle + gzip or blosc), H5Dflush, H5Fflush — where an append's time goes. Same layout
/// (chunk (1, H, W), latest format, SWMR write) as store/src/session_layout.cpp.
struct Breakdown {
  double writeMs = 0, dflushMs = 0, fflushMs = 0, rawWriteMs = 0, rawSyncMs = 0;
};

Breakdown breakdownAppend(const std::filesystem::path& parent, store::FrameCompression compression, int frames,
                          const std::vector<std::vector<std::uint16_t>>& content) {
  const std::filesystem::path dir = freshDir(parent, "h5raw");
  const std::string file = (dir / "raw.h5").string();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl);
  const hsize_t dims[3] = {0, kFullH, kFullW}, maxDims[3] = {H5S_UNLIMITED, kFullH, kFullW}, chunk[3] = {1, kFullH, kFullW};
  const hid_t space = H5Screate_simple(3, dims, maxDims);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 3, chunk);
  if (compression == store::FrameCompression::kGzip) H5Pset_shuffle(dcpl), H5Pset_deflate(dcpl, 1);
  if (compression == store::FrameCompression::kBlosc) {
    const unsigned cd[7] = {0, 0, 0, 0, 5, 1, 1};  // as session_layout.cpp: clevel 5, byte shuffle, lz4
    H5Pset_filter(dcpl, 32001, H5Z_FLAG_OPTIONAL, 7, cd);
  }
  H5Pset_fletcher32(dcpl);
  const hid_t d = H5Dcreate2(f, "/pixels", H5T_STD_U16LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  H5Fstart_swmr_write(f);
  std::vector<double> w, df, ff;
  for (int i = 0; i < frames + 2; ++i) {
    auto t = Clock::now();
    const hsize_t grown[3] = {static_cast<hsize_t>(i + 1), kFullH, kFullW};
    H5Dset_extent(d, grown);
    const hid_t fs = H5Dget_space(d);
    const hsize_t start[3] = {static_cast<hsize_t>(i), 0, 0}, count[3] = {1, kFullH, kFullW};
    H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
    const hid_t ms = H5Screate_simple(3, count, nullptr);
    H5Dwrite(d, H5T_NATIVE_UINT16, ms, fs, H5P_DEFAULT, content[static_cast<std::size_t>(i) % content.size()].data());
    H5Sclose(ms), H5Sclose(fs);
    const double a = secondsSince(t);
    t = Clock::now();
    H5Dflush(d);
    const double b = secondsSince(t);
    t = Clock::now();
    H5Fflush(f, H5F_SCOPE_GLOBAL);
    const double c = secondsSince(t);
    if (i >= 2) w.push_back(1e3 * a), df.push_back(1e3 * b), ff.push_back(1e3 * c);
  }
  H5Dclose(d), H5Pclose(dcpl), H5Sclose(space), H5Fclose(f), H5Pclose(fapl);
  // The OS ceiling: the same bytes with plain write(2) into a file in the same folder.
  std::vector<double> raw, synced;
  {
    const std::string rawFile = (dir / "raw.bin").string();
    const int fd = ::open(rawFile.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    for (int i = 0; i < frames + 2; ++i) {
      const auto t = Clock::now();
      const auto& px = content[static_cast<std::size_t>(i) % content.size()];
      const char* p = reinterpret_cast<const char*>(px.data());
      std::size_t left = px.size() * 2;
      while (left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n <= 0) break;
        p += n, left -= static_cast<std::size_t>(n);
      }
      if (i >= 2) raw.push_back(1e3 * secondsSince(t));
      // And durable: fdatasync after each frame (what the store does NOT do: H5Fflush hands
      // the bytes to the page cache, which survives kill -9 but not a power cut).
      ::fdatasync(fd);
      if (i >= 2) synced.push_back(1e3 * secondsSince(t));
    }
    ::close(fd);
  }
  std::filesystem::remove_all(dir);
  return {quantile(w, 0.5), quantile(df, 0.5), quantile(ff, 0.5), quantile(raw, 0.5), quantile(synced, 0.5)};
}

/// Fletcher32 alone over a frame, as HDF5's filter computes it (16-bit words, 360-word blocks,
/// big-endian byte order) — a lower bound of what the filter costs per frame.
double fletcherMs(const std::vector<std::uint16_t>& frame) {
  const auto* data = reinterpret_cast<const std::uint8_t*>(frame.data());
  const std::size_t len = frame.size() * 2;
  volatile std::uint32_t sink = 0;
  const auto t = Clock::now();
  constexpr int kReps = 20;
  for (int rep = 0; rep < kReps; ++rep) {
    std::size_t words = len / 2;
    std::uint32_t s1 = 0, s2 = 0;
    const std::uint8_t* p = data;
    while (words > 0) {
      std::size_t n = std::min<std::size_t>(words, 360);
      words -= n;
      do {
        s1 += static_cast<std::uint32_t>((p[0] << 8) | p[1]);
        s2 += s1;
        p += 2;
      } while (--n);
      s1 = (s1 & 0xffff) + (s1 >> 16);
      s2 = (s2 & 0xffff) + (s2 >> 16);
    }
    sink = sink + ((s2 << 16) | s1);
  }
  return 1e3 * secondsSince(t) / kReps;
}

/// The compressed path's stages alone, per frame (medians of 10): HDF5's shuffle (bytes of each
/// 16-bit word split into two planes), zlib deflate level 1 of the shuffled frame on one thread,
/// and the same deflate split in two halves on two threads (pigz-style: full-flushed blocks
/// concatenate into one valid zlib stream) — what a parallel compressor would reach here.
struct CompressStages {
  double shuffleMs = 0, deflateMs = 0, deflate2Ms = 0, ratio = 0;
};

CompressStages compressStages(const std::vector<std::uint16_t>& frame) {
  const std::size_t bytes = frame.size() * 2;
  std::vector<unsigned char> shuffled(bytes), out(compressBound(static_cast<uLong>(bytes)) + 64);
  std::vector<double> sh, de, de2;
  uLongf outLen = 0;
  for (int rep = 0; rep < 10; ++rep) {
    auto t = Clock::now();
    const auto* src = reinterpret_cast<const unsigned char*>(frame.data());
    for (std::size_t i = 0; i < frame.size(); ++i) shuffled[i] = src[2 * i], shuffled[frame.size() + i] = src[2 * i + 1];
    sh.push_back(1e3 * secondsSince(t));
    t = Clock::now();
    outLen = static_cast<uLongf>(out.size());
    compress2(out.data(), &outLen, shuffled.data(), static_cast<uLong>(bytes), 1);
    de.push_back(1e3 * secondsSince(t));
    t = Clock::now();
    std::vector<unsigned char> halves[2];
    auto half = [&](int k) {
      z_stream z{};
      deflateInit2(&z, 1, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY);
      const std::size_t from = k == 0 ? 0 : bytes / 2, to = k == 0 ? bytes / 2 : bytes;
      halves[k].resize(deflateBound(&z, static_cast<uLong>(to - from)) + 16);
      z.next_in = shuffled.data() + from;
      z.avail_in = static_cast<uInt>(to - from);
      z.next_out = halves[k].data();
      z.avail_out = static_cast<uInt>(halves[k].size());
      deflate(&z, k == 0 ? Z_FULL_FLUSH : Z_FINISH);
      halves[k].resize(halves[k].size() - z.avail_out);
      deflateEnd(&z);
    };
    std::thread other(half, 1);
    half(0);
    other.join();
    de2.push_back(1e3 * secondsSince(t));
  }
  return {quantile(sh, 0.5), quantile(de, 0.5), quantile(de2, 0.5), static_cast<double>(outLen) / static_cast<double>(bytes)};
}

void runStore(int frames, const std::vector<std::string>& dirs) {
  std::printf("\n== 1. Frames -> flushed HDF5 (SessionWriter::appendFrame, 1360x1024 Mono16 = %.2f MB, each append flushed) ==\n",
              kFrameBytes / 1e6);
  const auto t0 = Clock::now();
  const auto content = renderedFrames();
  std::printf("content: 6 simulator frames (spectralon, 45 deg, 1/20/400 ms), rendered in %.2f s\n", secondsSince(t0));
  std::printf("\n%-10s %-12s %7s %10s %8s %9s %9s %9s %9s %10s\n", "folder", "frames", "n", "MB/s", "x GigE",
              "target", "med ms", "p90 ms", "max ms", "ratio");
  for (const std::string& dir : dirs) {
    for (const store::FrameCompression compression : kAllCompressions) {
      const StoreFigure s = benchAppend(dir, compression, frames, content);
      const double mbs = frames * kFrameBytes / s.seconds / 1e6;
      const double target = compressionTarget(compression);
      std::printf("%-10s %-12s %7d %10.0f %8.2f %8.0f%s %9.2f %9.2f %9.2f %9.2f\n", s.where.c_str(),
                  compressionLabel(compression), frames, mbs, mbs * 1e6 / kGigeBytesPerS, target,
                  mbs >= target ? "+" : "-", s.medianMs, s.p90Ms, s.maxMs,
                  s.fileBytes / ((frames + 2) * kFrameBytes));
    }
  }
  std::printf("(x GigE = MB/s / 125 MB/s; target + met, - missed; ratio = file size / raw pixel bytes)\n");
  std::printf("\nWhere an append goes (HDF5 C API, same layout, medians in ms; write(2) = the same bytes, no HDF5):\n");
  std::printf("%-10s %-12s %14s %10s %10s %10s %16s %12s\n", "folder", "frames", "set_ext+write", "H5Dflush", "H5Fflush",
              "write(2)", "write+fdatasync", "Fletcher32");
  const double fl = fletcherMs(content[2]);
  for (const std::string& dir : dirs)
    for (const store::FrameCompression compression : kAllCompressions) {
      const Breakdown b = breakdownAppend(dir, compression, std::max(10, frames / 2), content);
      std::printf("%-10s %-12s %14.2f %10.2f %10.2f %10.2f %16.2f %12.2f\n", dir.c_str(), compressionLabel(compression),
                  b.writeMs, b.dflushMs, b.fflushMs, b.rawWriteMs, b.rawSyncMs, fl);
    }
  std::printf("\nThe compressed path's stages alone, per frame (zlib %s; medians of 10, ms):\n", zlibVersion());
  std::printf("%-10s %10s %10s %14s %16s %16s\n", "exposure", "shuffle", "deflate-1", "deflate-1 x2thr", "1-thread MB/s",
              "2-thread MB/s");
  const char* names[3] = {"1 ms", "20 ms", "400 ms"};
  for (int k = 0; k < 3; ++k) {
    const CompressStages c = compressStages(content[static_cast<std::size_t>(2 * k)]);
    const double one = kFrameBytes / ((c.shuffleMs + c.deflateMs + fl) * 1e-3) / 1e6;
    const double two = kFrameBytes / ((c.shuffleMs + c.deflate2Ms + fl) * 1e-3) / 1e6;
    std::printf("%-10s %10.2f %10.2f %14.2f %16.0f %16.0f   (deflated to %.2f)\n", names[k], c.shuffleMs, c.deflateMs,
                c.deflate2Ms, one, two, c.ratio);
  }
  std::printf("(MB/s = frame bytes / (shuffle + deflate + Fletcher32): the ceiling of a compressed append, before I/O)\n");
}

// =============================================================================================
// The in-process rig: brrdf-sim + brrdfd (as tests/daemon/daemon_fixture.hpp, any camera size)
// =============================================================================================

std::string rigToml(const sim::SimRigEndpoints& at, int widthPx) {
  static_cast<void>(widthPx);  // the daemon scales the sensor's intrinsics to the delivered size
  return "[geometry]\nfocal_px = 10000\nsensor_width_px = 1360\nsensor_height_px = 1024\n"
         "[turntable]\nuri = \"modbus-tcp://127.0.0.1:" + std::to_string(at.modbusTcp) + "?unit=1\"\nmove_timeout_s = 20\n"
         "[illumination_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.illuminationFilterTcp) + "\"\n"
         "[detection_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.detectionFilterTcp) + "\"\n"
         "[led_wheel]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.wheelTcp) + "\"\nopen_slot = 1\ndark_slot = 6\nmove_timeout_s = 3\n"
         "[[led_wheel.leds]]\nslot = 2\nnominal_nm = 380\n"
         "[camera]\nuri = \"gige://127.0.0.1\"\nframe_timeout_s = 3\n";
}

void writeText(const std::filesystem::path& file, const std::string& text) { std::ofstream(file) << text; }

/// The bench's brrdfd.toml: sessions in `sessions/`, its socket there; `tcp` adds a TCP port (any free one).
std::string benchDaemonToml(int tableResolution, bool tcp) {
  return std::string("[rig]\nconfig = \"rig.toml\"\n[storage]\ndir = \"sessions\"\nmin_free_mb = 1\n") +
         (tcp ? "[listen]\ntcp = \"127.0.0.1:0\"\n" : "") + "[capture]\ntable_resolution = " + std::to_string(tableResolution) +
         "\nretries = 2\n[sensor]\nread_noise_dn = 2.42\nblack_level_dn = 100\nsaturation_dn = 57100\n";
}

/// `angles` turntable angles spread evenly over 20…160°.
std::vector<double> spreadAngles(int angles) {
  std::vector<double> out;
  for (int i = 0; i < angles; ++i) out.push_back(20.0 + 140.0 * i / std::max(1, angles - 1));
  return out;
}

struct Rig {
  Rig(const std::string& name, int w, int h, double timeScale, int tableResolution = 16,
      const std::string& material = "spectralon")
      : sim(sim::loadMaterial(material, BRRDF_MATERIALS_DIR), options(w, h, timeScale)),
        dir(freshDir(std::filesystem::temp_directory_path(), name)) {
    writeText(dir / "rig.toml", rigToml(sim.endpointInfo(), w));
    writeText(dir / "brrdfd.toml", benchDaemonToml(tableResolution, true));
    daemon = std::make_unique<brrdf::daemon::Daemon>(brrdf::daemon::loadDaemonConfig(dir / "brrdfd.toml"));
    address = daemon->addresses().front();
  }
  ~Rig() {
    daemon.reset();
    std::filesystem::remove_all(dir);
  }
  static sim::SimRigOptions options(int w, int h, double timeScale) {
    sim::SimRigOptions o;
    o.config = sim::SimRigConfig::defaults().withResolution(w, h);
    o.timeScale = timeScale;
    o.anyPorts = true;
    o.servePtys = false;
    o.controlPort = 0;
    return o;
  }
  sim::SimRig sim;
  std::filesystem::path dir;
  std::unique_ptr<brrdf::daemon::Daemon> daemon;
  std::string address;
};

struct Channel {
  explicit Channel(const std::string& address)
      : channel(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), distinct())),
        rig(v1::Rig::NewStub(channel)),
        sessions(v1::Sessions::NewStub(channel)) {}
  /// A channel argument unique to this object, so that gRPC does not share one subchannel (one
  /// TCP connection) between the channels of this process: each client is its own connection.
  static grpc::ChannelArguments distinct() {
    static std::atomic<int> n{0};
    grpc::ChannelArguments a;
    a.SetInt("brrdf.bench.channel", n++);
    return a;
  }
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Rig::Stub> rig;
  std::unique_ptr<v1::Sessions::Stub> sessions;
};

/// The long FULL plan: angles × pairs of a 40 nm grid 400…720 nm (45 pairs) × 3 exposures.
v1::Plan fullPlan(const std::vector<double>& angles) {
  v1::Plan plan;
  plan.set_strategy(v1::Plan::FULL);
  for (double a : angles) plan.add_turntable_deg(a);
  plan.mutable_bracket()->set_kind(v1::Bracket::FIXED);
  for (double t : {1000.0, 20000.0, 400000.0}) plan.mutable_bracket()->add_exposures_us(t);
  v1::PairGrid* g = plan.mutable_grid();
  g->set_excitation_first_nm(400), g->set_excitation_last_nm(720), g->set_excitation_step_nm(40);
  g->set_emission_first_nm(400), g->set_emission_last_nm(720), g->set_emission_step_nm(40);
  plan.set_uncalibrated(true);  // the bench's daemon has no calibration
  return plan;
}

v1::Session createAndStart(Channel& c, const v1::Plan& plan, const std::string& name) {
  v1::Session s;
  {
    grpc::ClientContext context;
    v1::CreateSessionRequest r;
    r.set_name(name);
    r.set_material("spectralon");
    *r.mutable_plan() = plan;
    const grpc::Status st = c.sessions->CreateSession(&context, r, &s);
    if (!st.ok()) throw std::runtime_error("CreateSession: " + st.error_message());
  }
  grpc::ClientContext context;
  v1::SessionRequest r;
  r.set_id(s.id());
  const grpc::Status st = c.sessions->StartSession(&context, r, &s);
  if (!st.ok()) throw std::runtime_error("StartSession: " + st.error_message());
  return s;
}

v1::Session getSession(Channel& c, const std::string& id) {
  grpc::ClientContext context;
  v1::SessionRequest r;
  r.set_id(id);
  v1::Session s;
  c.sessions->GetSession(&context, r, &s);
  return s;
}

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }

void cancel(Channel& c, const std::string& id) {
  grpc::ClientContext context;
  v1::CancelSessionRequest r;
  r.set_id(id);
  r.set_reason("benchmark over");
  v1::Session s;
  c.sessions->CancelSession(&context, r, &s);
}

// =============================================================================================
// 2. Control calls while a capture runs and 20 clients watch
// =============================================================================================

void runLatency(int w, int h, double timeScale, int calls, int watchers, int paceMs, int angles, int afterSteps) {
  std::printf("\n== 2. Control-call latency: FULL capture running (%dx%d camera, time scale %.0f), %d WatchSession "
              "clients on their own channels ==\n",
              w, h, timeScale, watchers);
  Rig rig("latency", w, h, timeScale);
  Channel control(rig.address);
  const std::vector<double> anglesDeg = spreadAngles(angles);
  const v1::Session session = createAndStart(control, fullPlan(anglesDeg), "latency");
  const std::string id = session.id();

  std::atomic<long> events{0};
  std::vector<std::unique_ptr<Channel>> watcherChannels;
  std::vector<std::unique_ptr<grpc::ClientContext>> watcherContexts;
  for (int i = 0; i < watchers; ++i) {
    watcherChannels.push_back(std::make_unique<Channel>(rig.address));
    watcherContexts.push_back(std::make_unique<grpc::ClientContext>());
  }
  std::vector<std::thread> threads;
  for (int i = 0; i < watchers; ++i)
    threads.emplace_back([&, i] {
      v1::SessionRequest r;
      r.set_id(id);
      auto reader = watcherChannels[static_cast<std::size_t>(i)]->sessions->WatchSession(watcherContexts[static_cast<std::size_t>(i)].get(), r);
      v1::SessionEvent ev;
      while (reader->Read(&ev)) events.fetch_add(1, std::memory_order_relaxed);
      reader->Finish();
    });
  // Let every watcher connect and receive its snapshot, and the capture get going.
  const auto connectUntil = Clock::now() + std::chrono::seconds(10);
  while (events.load() < watchers && Clock::now() < connectUntil) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  // Optionally let the capture run on first (the daemon's per-session event log fills up).
  if (afterSteps > 0) {
    const auto warmStart = Clock::now();
    while (getSession(control, id).progress().steps_done() < static_cast<std::uint64_t>(afterSteps))
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::printf("waited %.1f s for step %d before timing\n", secondsSince(warmStart), afterSteps);
  }
  const std::uint64_t stepsBefore = getSession(control, id).progress().steps_done();

  struct Series {
    std::string name;
    std::vector<double> ms;
    int failed = 0;
    std::string firstError;
  };
  std::vector<Series> series;
  for (const char* name : {"GetSession", "GetStatus", "ListSessions", "AcquireLock", "ReleaseLock", "Acquire+Release"})
    series.push_back(Series{name, {}, 0, {}});
  auto timed = [](Series& s, const std::function<grpc::Status()>& f) {
    const auto t = Clock::now();
    const grpc::Status st = f();
    const double ms = 1e3 * secondsSince(t);
    s.ms.push_back(ms);
    if (!st.ok() && s.failed++ == 0) s.firstError = st.error_message();
    return ms;
  };
  const auto t0 = Clock::now();
  int runningAtEnd = 0;
  for (int i = 0; i < calls; ++i) {
    timed(series[0], [&] {
      grpc::ClientContext context;
      v1::SessionRequest r;
      r.set_id(id);
      v1::Session out;
      return control.sessions->GetSession(&context, r, &out);
    });
    timed(series[1], [&] {
      grpc::ClientContext context;
      v1::GetStatusRequest r;
      v1::RigStatus out;
      return control.rig->GetStatus(&context, r, &out);
    });
    timed(series[2], [&] {
      grpc::ClientContext context;
      v1::ListSessionsRequest r;
      v1::ListSessionsResponse out;
      return control.sessions->ListSessions(&context, r, &out);
    });
    std::string lease;
    const double a = timed(series[3], [&] {
      grpc::ClientContext context;
      v1::AcquireLockRequest r;
      r.set_client_name("bench");
      r.set_lease_s(30);
      v1::AcquireLockResponse out;
      const grpc::Status st = control.rig->AcquireLock(&context, r, &out);
      lease = out.lease_id();
      return st;
    });
    const double b = timed(series[4], [&] {
      grpc::ClientContext context;
      v1::ReleaseLockRequest r;
      r.set_lease_id(lease);
      v1::ReleaseLockResponse out;
      return control.rig->ReleaseLock(&context, r, &out);
    });
    series[5].ms.push_back(a + b);
    // Spread the rounds over the capture (step boundaries, HDF5 flushes, renders), not a burst.
    std::this_thread::sleep_for(std::chrono::milliseconds(paceMs));
    if (i == calls - 1) runningAtEnd = getSession(control, id).state() == v1::RUNNING;
  }
  const double wall = secondsSince(t0);
  // A watcher joining now: the time to its first event (the snapshot). The daemon copies the
  // session's whole event log (up to 2000 events) under its manager mutex to find where "now" is.
  Series join{"WatchSession join", {}, 0, {}};
  for (int i = 0; i < 20; ++i) {
    const auto t = Clock::now();
    grpc::ClientContext context;
    v1::SessionRequest r;
    r.set_id(id);
    auto reader = control.sessions->WatchSession(&context, r);
    v1::SessionEvent ev;
    const bool got = reader->Read(&ev);
    join.ms.push_back(1e3 * secondsSince(t));
    if (!got) ++join.failed;
    context.TryCancel();
    reader->Finish();
  }
  series.push_back(std::move(join));
  const v1::Session after = getSession(control, id);
  const long eventsSeen = events.load();

  std::printf("%d calls of each, one round every ~%d ms, in %.2f s; capture %s throughout (steps %llu -> %llu of %llu); watchers received %ld events\n",
              calls, paceMs, wall, runningAtEnd ? "RUNNING" : "NOT running", static_cast<unsigned long long>(stepsBefore),
              static_cast<unsigned long long>(after.progress().steps_done()),
              static_cast<unsigned long long>(after.progress().steps_total()), eventsSeen);
  std::printf("\n%-18s %6s %9s %9s %9s %9s %9s %8s %10s\n", "call", "n", "median", "p90", "p99", "max", "mean", "failed",
              "vs 5 ms");
  for (const Series& s : series) {
    double mean = 0;
    for (double v : s.ms) mean += v;
    mean /= static_cast<double>(s.ms.size());
    const double med = quantile(s.ms, 0.5);
    std::printf("%-18s %6zu %9.3f %9.3f %9.3f %9.3f %9.3f %8d %9.1fx\n", s.name.c_str(), s.ms.size(), med,
                quantile(s.ms, 0.9), quantile(s.ms, 0.99), *std::max_element(s.ms.begin(), s.ms.end()), mean, s.failed,
                5.0 / med);
    if (s.failed > 0) std::printf("    first error: %s\n", s.firstError.c_str());
  }
  std::printf("(ms; 'vs 5 ms' = target / median: > 1 meets it)\n");
  // The slowest calls, in order, to see whether outliers cluster.
  {
    std::vector<std::pair<double, std::string>> all;
    for (const Series& s : series)
      if (s.name != "Acquire+Release" && s.name != "WatchSession join")
        for (std::size_t i = 0; i < s.ms.size(); ++i) all.emplace_back(s.ms[i], s.name + "#" + std::to_string(i));
    std::sort(all.rbegin(), all.rend());
    std::printf("slowest 5:");
    for (std::size_t i = 0; i < std::min<std::size_t>(5, all.size()); ++i)
      std::printf(" %s %.2f ms;", all[i].second.c_str(), all[i].first);
    std::printf("\n");
  }

  cancel(control, id);
  for (auto& c : watcherContexts) c->TryCancel();
  for (std::thread& t : threads) t.join();
}

// =============================================================================================
// 3. RSS over a full plan
// =============================================================================================

double rssKiB() {
  std::ifstream statm("/proc/self/statm");
  long size = 0, resident = 0;
  statm >> size >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1024.0;
}

void runMemory(int w, int h, double timeScale, int angles) {
  std::printf("\n== 3. RSS over a FULL plan (%dx%d camera, time scale %.0f, %d angles x 45 pairs x 3 exposures) ==\n",
              w, h, timeScale, angles);
  Rig rig("memory", w, h, timeScale);
  Channel control(rig.address);
  const std::vector<double> anglesDeg = spreadAngles(angles);
  const double rssStart = rssKiB();
  const auto t0 = Clock::now();
  const v1::Session session = createAndStart(control, fullPlan(anglesDeg), "memory");
  std::vector<std::pair<std::uint64_t, double>> samples;  // (steps done, RSS KiB)
  std::uint64_t total = session.progress().steps_total();
  {
    grpc::ClientContext context;
    v1::SessionRequest r;
    r.set_id(session.id());
    auto reader = control.sessions->WatchSession(&context, r);
    v1::SessionEvent ev;
    while (reader->Read(&ev)) {
      if (ev.has_progress()) {
        total = ev.progress().steps_total();
        samples.emplace_back(ev.progress().steps_done(), rssKiB());
      } else if (ev.has_snapshot() && terminal(ev.snapshot())) {
        break;
      }
    }
    context.TryCancel();
    reader->Finish();
  }
  const double wall = secondsSince(t0);
  const v1::Session done = getSession(control, session.id());
  const std::uint64_t frames = static_cast<std::uint64_t>(angles) * 45 * 3;
  std::printf("session %s in %.1f s wall, %llu/%llu steps, ~%llu frames of %.0f KB (file %.1f MB); %zu RSS samples\n",
              v1::SessionState_Name(done.state()).c_str(), wall, static_cast<unsigned long long>(done.progress().steps_done()),
              static_cast<unsigned long long>(total), static_cast<unsigned long long>(frames), 2.0 * w * h / 1e3,
              std::filesystem::exists(done.file_path()) ? static_cast<double>(std::filesystem::file_size(done.file_path())) / 1e6 : 0.0,
              samples.size());
  if (samples.size() < 4) return;
  auto at = [&](double fraction) {
    const auto target = static_cast<std::uint64_t>(std::ceil(fraction * static_cast<double>(total)));
    for (const auto& s : samples)
      if (s.first >= target) return s;
    return samples.back();
  };
  std::printf("\n%-14s %10s %12s\n", "point", "step", "RSS MiB");
  std::printf("%-14s %10s %12.1f\n", "before start", "-", rssStart / 1024.0);
  for (double f : {0.1, 0.5, 1.0}) {
    const auto s = at(f);
    std::printf("%-13.0f%% %10llu %12.1f\n", 100 * f, static_cast<unsigned long long>(s.first), s.second / 1024.0);
  }
  // Least-squares slope over the samples from 10 % on (the first steps warm caches and pools).
  double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0, lo = 1e300, hi = 0;
  for (const auto& [step, kib] : samples) {
    if (static_cast<double>(step) < 0.1 * static_cast<double>(total)) continue;
    const double x = static_cast<double>(step);
    sx += x, sy += kib, sxx += x * x, sxy += x * kib, n += 1;
    lo = std::min(lo, kib), hi = std::max(hi, kib);
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  std::printf("sizeof(daemon::SessionEvent) = %zu B (+ the heap of its default SessionInfo); the per-session event log keeps up to 2000\n",
              sizeof(brrdf::daemon::SessionEvent));
  std::printf("slope from 10 %% to 100 %%: %.2f KiB/step (%.3f KiB/frame; one frame is %.0f KiB); range %.1f..%.1f MiB\n",
              slope, slope / 3.0, 2.0 * w * h / 1024.0, lo / 1024.0, hi / 1024.0);
}

// =============================================================================================
// 4. Resume: from the checkpoint, and by replaying every step's frames
// =============================================================================================

/// The paper's FULL plan at `angles` angles 5° apart from 5° (the default grid: 170 pairs), one
/// exposure per step so that a 5 000-step file stays ~0.5 GB at 255×192.
v1::Plan paperLengthPlan(int angles, bool ours) {
  v1::Plan plan;
  plan.set_strategy(ours ? v1::Plan::OURS : v1::Plan::FULL);
  for (int i = 0; i < angles; ++i) plan.add_turntable_deg(5.0 + 5.0 * i);
  if (ours) {
    // The paper's basis angles; brackets metered on the paper's ladder 1 ms … 16.4 s at what
    // BuildPlan gives OURS (SNR 300, floor 0.5 of the diffuse level).
    plan.add_basis_deg(5.0), plan.add_basis_deg(5.0 + 5.0 * ((angles - 1) / 2)), plan.add_basis_deg(5.0 + 5.0 * (angles - 1));
    plan.mutable_bracket()->set_kind(v1::Bracket::METERED);
    for (double us = 1000.0; us <= 16.384e6 * 1.0001; us *= 2.0) plan.mutable_bracket()->add_exposures_us(us);
    plan.mutable_bracket()->set_snr(300), plan.mutable_bracket()->set_floor_fraction(0.5);
  } else {
    plan.mutable_bracket()->set_kind(v1::Bracket::FIXED);
    plan.mutable_bracket()->add_exposures_us(20000);
  }
  plan.set_uncalibrated(true);
  return plan;
}

void sessionCall(Channel& c, grpc::Status (v1::Sessions::Stub::*call)(grpc::ClientContext*, const v1::SessionRequest&, v1::Session*),
                 const std::string& id) {
  grpc::ClientContext context;
  v1::SessionRequest r;
  r.set_id(id);
  v1::Session s;
  const grpc::Status st = ((*c.sessions).*call)(&context, r, &s);
  if (!st.ok()) throw std::runtime_error(st.error_message());
}

v1::Session waitUntil(Channel& c, const std::string& id, const std::function<bool(const v1::Session&)>& done) {
  for (;;) {
    const v1::Session s = getSession(c, id);
    if (done(s) || terminal(s)) return s;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

struct ResumeFigure {
  std::uint64_t step = 0;
  double rebuildS = NAN;     // the engine's own figure: state rebuilt (the resume notice)
  double toNextStepS = NAN;  // ResumeSession → the next step done (re-homing and the step included)
  std::string how;
};

/// Pauses the session, optionally deletes its checkpoint, resumes it and times the resume.
ResumeFigure pauseAndResume(Channel& c, const std::string& id, const std::filesystem::path& file, bool dropCheckpoint) {
  sessionCall(c, &v1::Sessions::Stub::PauseSession, id);
  const v1::Session paused = waitUntil(c, id, [](const v1::Session& s) { return s.state() == v1::PAUSED; });
  ResumeFigure f;
  f.step = paused.progress().steps_done();
  if (dropCheckpoint) std::filesystem::remove(store::checkpointPathFor(file));
  grpc::ClientContext context;
  v1::SessionRequest r;
  r.set_id(id);
  auto reader = c.sessions->WatchSession(&context, r);
  v1::SessionEvent ev;
  reader->Read(&ev);  // the snapshot: the watch is open before the resume
  const auto t0 = Clock::now();
  sessionCall(c, &v1::Sessions::Stub::ResumeSession, id);
  while (reader->Read(&ev)) {
    if (ev.has_notice() && ev.notice().message().find("resuming at step") != std::string::npos) {
      const std::string& m = ev.notice().message();
      const auto in = m.rfind(" in ");
      f.rebuildS = in == std::string::npos ? NAN : std::stod(m.substr(in + 4));
      const auto colon = m.find(": ");
      f.how = m.substr(colon + 2, in - colon - 2);
    }
    if (ev.has_progress() && ev.progress().steps_done() > f.step) {
      f.toNextStepS = secondsSince(t0);
      break;
    }
    if (ev.has_snapshot() && terminal(ev.snapshot())) break;
  }
  context.TryCancel();
  reader->Finish();
  return f;
}

void runResume(int w, int h, double timeScale, int angles, const std::vector<std::uint64_t>& atSteps, bool ours) {
  std::printf("\n== 4. Resume: %s of %d angles x 170 pairs (%dx%d camera, time scale %.0f), paused at steps",
              ours ? "OURS (fluorescent-orange, basis first/middle/last)" : "a FULL plan (spectralon, 1 exposure per step)", angles, w, h,
              timeScale);
  for (std::uint64_t s : atSteps) std::printf(" %llu", static_cast<unsigned long long>(s));
  std::printf(" ==\n");
  Rig rig("resume", w, h, timeScale, 32, ours ? "fluorescent-orange" : "spectralon");  // the paper's table
  Channel control(rig.address);
  const auto t0 = Clock::now();
  const v1::Session session = createAndStart(control, paperLengthPlan(angles, ours), "resume");
  std::printf("%llu steps planned\n", static_cast<unsigned long long>(session.progress().steps_total()));
  std::printf("\n%8s %11s %13s %12s  %s\n", "step", "file MB", "rebuild s", "to next s", "how");
  for (std::uint64_t target : atSteps) {
    const v1::Session s = waitUntil(control, session.id(), [&](const v1::Session& x) { return x.progress().steps_done() >= target; });
    if (terminal(s)) throw std::runtime_error("the session ended before step " + std::to_string(target));
    for (bool drop : {false, true}) {
      const ResumeFigure f = pauseAndResume(control, session.id(), session.file_path(), drop);
      const std::filesystem::path checkpoint = store::checkpointPathFor(session.file_path());
      std::printf("%8llu %11.1f %13.3f %12.3f  %s\n", static_cast<unsigned long long>(f.step),
                  static_cast<double>(std::filesystem::file_size(session.file_path())) / 1e6, f.rebuildS, f.toNextStepS, f.how.c_str());
      if (!drop && std::filesystem::exists(checkpoint))
        std::printf("%8s checkpoint %.1f MB\n", "", static_cast<double>(std::filesystem::file_size(checkpoint)) / 1e6);
    }
  }
  cancel(control, session.id());
  std::printf("(%.0f s wall)\n", secondsSince(t0));
}

// =============================================================================================
// 5. The same capture with and without abusive clients
// =============================================================================================

extern "C" char** environ;

/// brrdfd as a child process on a simulator of this one, listening on its Unix socket.
struct SpawnedDaemon {
  SpawnedDaemon(const std::string& name, int w, int h, double timeScale)
      : sim(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), Rig::options(w, h, timeScale)),
        dir(freshDir(std::filesystem::temp_directory_path(), name)) {
    writeText(dir / "rig.toml", rigToml(sim.endpointInfo(), w));
    writeText(dir / "brrdfd.toml", benchDaemonToml(16, false));
    std::filesystem::create_directories(dir / "sessions");
    const std::string config = (dir / "brrdfd.toml").string(), log = (dir / "brrdfd.log").string();
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    char* argv[] = {const_cast<char*>(BRRDF_BRRDFD), const_cast<char*>("--config"), const_cast<char*>(config.c_str()), nullptr};
    if (posix_spawn(&pid, BRRDF_BRRDFD, &actions, nullptr, argv, environ) != 0) throw std::runtime_error("cannot start brrdfd");
    posix_spawn_file_actions_destroy(&actions);
    address = "unix:" + (dir / "sessions" / "brrdfd.sock").string();
    Channel c(address);
    for (int i = 0; i < 300; ++i) {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
      v1::GetStatusRequest r;
      v1::RigStatus s;
      if (c.rig->GetStatus(&context, r, &s).ok()) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    throw std::runtime_error("brrdfd did not come up (log: " + log + ")");
  }
  ~SpawnedDaemon() {
    ::kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
    std::filesystem::remove_all(dir);
  }
  /// brrdfd's resident memory (VmRSS, MiB).
  [[nodiscard]] double rssMiB() const {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    for (std::string line; std::getline(in, line);)
      if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    return NAN;
  }
  sim::SimRig sim;
  std::filesystem::path dir;
  pid_t pid = -1;
  std::string address;
};

struct CaptureFigure {
  double wallS = 0, rigS = 0, rssStartMiB = 0, rssPeakMiB = 0, rssEndMiB = 0;
  std::vector<double> statusMs;  // GetStatus latency sampled every 100 ms meanwhile
  std::string state;
};

/// One FULL capture to its end; brrdfd's RSS and the status call's latency sampled every 100 ms.
CaptureFigure timedCapture(Channel& control, const SpawnedDaemon& daemon, const v1::Plan& plan, const std::string& name) {
  const std::string& address = daemon.address;
  CaptureFigure f;
  f.rssStartMiB = daemon.rssMiB();
  const auto t0 = Clock::now();
  const v1::Session s = createAndStart(control, plan, name);
  Channel probe(address);
  for (;;) {
    const auto c0 = Clock::now();
    grpc::ClientContext context;
    v1::GetStatusRequest r;
    v1::RigStatus status;
    probe.rig->GetStatus(&context, r, &status);
    f.statusMs.push_back(secondsSince(c0) * 1e3);
    f.rssPeakMiB = std::max(f.rssPeakMiB, daemon.rssMiB());
    const v1::Session now = getSession(control, s.id());
    if (terminal(now)) {
      f.state = v1::SessionState_Name(now.state());
      f.rigS = now.progress().rig_time_spent_s();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  f.wallS = secondsSince(t0);
  f.rssEndMiB = daemon.rssMiB();
  return f;
}

void runAbuse(int w, int h, double timeScale, int angles) {
  std::printf("\n== 5. A FULL capture (%dx%d camera, time scale %.0f, %d angles x 45 pairs x 3 exposures) alone, then beside "
              "abusive clients ==\n",
              w, h, timeScale, angles);
  SpawnedDaemon rig("abuse", w, h, timeScale);
  Channel control(rig.address);
  const std::vector<double> anglesDeg = spreadAngles(angles);
  const v1::Plan plan = fullPlan(anglesDeg);
  const CaptureFigure alone = timedCapture(control, rig, plan, "alone");

  // The abusers: 200 idle connections (one call each), every watcher slot of this client held by
  // a stream nobody reads, a 64 MiB request every 200 ms, plan calls as fast as one thread sends.
  std::atomic<bool> stop{false};
  std::atomic<long> bigRefused{0}, plansServed{0}, plansRefused{0};
  std::vector<std::unique_ptr<Channel>> idle;
  for (int i = 0; i < 200; ++i) {
    idle.push_back(std::make_unique<Channel>(rig.address));
    grpc::ClientContext context;
    v1::GetStatusRequest r;
    v1::RigStatus s;
    idle.back()->rig->GetStatus(&context, r, &s);
  }
  std::vector<std::unique_ptr<Channel>> watcherChannels;
  std::vector<std::unique_ptr<grpc::ClientContext>> watcherContexts;
  std::vector<std::unique_ptr<grpc::ClientReader<v1::RigStatus>>> watchers;
  for (int i = 0; i < 8; ++i) {
    watcherChannels.push_back(std::make_unique<Channel>(rig.address));
    watcherContexts.push_back(std::make_unique<grpc::ClientContext>());
    v1::WatchStatusRequest r;
    r.set_heartbeat_s(0.05);
    watchers.push_back(watcherChannels.back()->rig->WatchStatus(watcherContexts.back().get(), r));
  }
  std::thread big([&] {
    Channel c(rig.address);
    v1::CreateSessionRequest r;
    r.set_name(std::string(64u << 20, 'x'));
    while (!stop) {
      grpc::ClientContext context;
      v1::Session out;
      if (c.sessions->CreateSession(&context, r, &out).error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++bigRefused;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  std::thread planner([&] {
    Channel c(rig.address);
    auto plans = v1::Plans::NewStub(c.channel);
    v1::BuildPlanRequest r;
    r.set_strategy(v1::Plan::FULL);
    r.set_first_deg(5), r.set_last_deg(150), r.set_step_deg(5);
    while (!stop) {
      grpc::ClientContext context;
      v1::Plan out;
      (plans->BuildPlan(&context, r, &out).ok() ? plansServed : plansRefused)++;
    }
  });
  const CaptureFigure abused = timedCapture(control, rig, plan, "abused");
  stop = true;
  big.join(), planner.join();
  for (auto& c : watcherContexts) c->TryCancel();
  for (auto& reader : watchers) (void)reader->Finish();

  std::printf("\n%-10s %8s %9s %9s %12s %12s %12s %14s %14s\n", "capture", "state", "wall s", "rig s", "brrdfd RSS MiB", "peak MiB",
              "end MiB", "status p50 ms", "status p99 ms");
  for (const auto& [label, f] : {std::pair<const char*, const CaptureFigure&>{"alone", alone}, {"abused", abused}})
    std::printf("%-10s %8s %9.2f %9.1f %12.1f %12.1f %12.1f %14.2f %14.2f\n", label, f.state.c_str(), f.wallS, f.rigS, f.rssStartMiB,
                f.rssPeakMiB, f.rssEndMiB, quantile(f.statusMs, 0.5), quantile(f.statusMs, 0.99));
  std::printf("wall abused / alone: %.3f; 64 MiB requests refused: %ld; plan calls served %ld, refused %ld (rate limit)\n",
              abused.wallS / alone.wallS, bigRefused.load(), plansServed.load(), plansRefused.load());
}

}  // namespace

int main(int argc, char** argv) {
  int afterSteps = 0, paceMs = 10, frames = 60, calls = 250, watchers = 20, angles = 6, w = 340, h = 256;
  double timeScale = 200;
  std::string only;
  std::vector<std::string> dirs{"/tmp", "/dev/shm"};
  std::vector<std::uint64_t> resumeAt{50, 5000};
  int resumeAngles = 30;
  bool resumeOurs = false;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--frames") frames = std::stoi(v);
    else if (a == "--calls") calls = std::stoi(v);
    else if (a == "--watchers") watchers = std::stoi(v);
    else if (a == "--after-steps") afterSteps = std::stoi(v);
    else if (a == "--pace-ms") paceMs = std::stoi(v);
    else if (a == "--width") w = std::stoi(v);
    else if (a == "--height") h = std::stoi(v);
    else if (a == "--angles") angles = std::stoi(v);
    else if (a == "--time-scale") timeScale = std::stod(v);
    else if (a == "--only") only = v;
    else if (a == "--resume-at") {
      resumeAt.clear();
      std::stringstream ss(v);
      for (std::string d; std::getline(ss, d, ',');) resumeAt.push_back(std::stoull(d));
    } else if (a == "--resume-angles") resumeAngles = std::stoi(v);
    else if (a == "--resume-plan") resumeOurs = v == "ours";
    else if (a == "--dirs") {
      dirs.clear();
      std::stringstream ss(v);
      for (std::string d; std::getline(ss, d, ',');) dirs.push_back(d);
    } else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }
  spdlog::set_level(spdlog::level::warn);  // the daemon logs every lock and step at info
  std::printf("brrdf-daemon-bench: %u hardware threads\n", std::thread::hardware_concurrency());
  try {
    if (only.empty() || only == "store") runStore(frames, dirs);
    if (only.empty() || only == "latency") runLatency(w, h, timeScale, calls, watchers, paceMs, angles, afterSteps);
    if (only.empty() || only == "memory") runMemory(w, h, timeScale, angles);
    if (only == "resume") runResume(w, h, timeScale, resumeAngles, resumeAt, resumeOurs);  // ~3 min: only when asked
    if (only == "abuse") runAbuse(w, h, timeScale, angles);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
