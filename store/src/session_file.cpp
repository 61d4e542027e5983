// session_file.cpp — the session journal on the HDF5 C API (SWMR writer, SWMR reader, resume).
//
// Debian's libhdf5 is the serial, non-thread-safe build: every HDF5 call in this module runs
// under g_hdf5 (one process-wide mutex). Public entry points take the lock; helpers assume it.
#include "brrdf/store/session_file.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstddef>
#include <cstring>
#include <mutex>
#include <set>
#include <tuple>
#include <utility>

#include "h5_util.hpp"

extern char** environ;

namespace brrdf::store {
namespace {

using h5::Context;
using h5::Id;

std::mutex g_hdf5;

}  // namespace

std::mutex& h5::hdf5Mutex() { return g_hdf5; }

void h5::initHdf5Once() {
  static const bool done = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
}

namespace {

using namespace h5;

/// Files a SessionWriter of this process holds open (guarded by g_hdf5). HDF5 shares one file
/// and one dataset object between every handle of a process, and H5Drefresh re-opens that
/// shared object: a reader refreshing a dataset the writer (or another reader) also holds
/// corrupts the other's view (HDF5 1.10.8: a later read of frame 10 returned frame 0). So a
/// reader opens its datasets per call, and refreshes only when no writer of this process has
/// the file — then the shared object already is the writer's current one.
std::multiset<std::string> g_openForWrite;

std::string canonicalKey(const std::filesystem::path& file) {
  std::error_code ec;
  const std::filesystem::path c = std::filesystem::weakly_canonical(file, ec);
  return ec ? file.string() : c.string();
}

constexpr std::size_t kTextBytes = 1024;    ///< decisions, notices, state reasons
constexpr std::size_t kDeviceBytes = 256;   ///< each field of /metadata/devices
constexpr hsize_t kRecordChunk = 256;       ///< rows per chunk of the 1-D record datasets
constexpr int kFormatVersion = 2;
constexpr int kOldestFormatVersion = 1;  ///< format 1: no /frames/attributes, a (P, B) table, integer states

// ---- in-memory rows of the compound datasets -----------------------------------------------

struct FrameRow {
  std::uint64_t step;
  std::int32_t pairIndex;
  double turntableDeg;
  double exposureUs;
  std::uint8_t dark;
  std::uint64_t cameraFrameId;
  double rigTimeS;
};

struct StepRow {
  std::uint64_t step;
  std::int32_t pairIndex;
  double turntableDeg;
  std::uint64_t firstFrame;
  std::uint32_t frameCount;
  double rigTimeStartS;
  double rigTimeEndS;
  std::uint64_t samples;
};

struct StateRow {
  std::int32_t state;
  double rigTimeS;
  double unixTimeS;
  char reason[kTextBytes];
};

struct CheckRow {
  std::uint64_t step;
  double turntableDeg;
  std::uint8_t kind;
  std::uint8_t verdict;
  double measuredDeg, errorDeg, sigmaDeg, toleranceDeg;
  std::uint64_t points;
  double fitQuality, lateralOffsetPx, depthOffsetMm, rigTimeS;
};

struct DeviceRow {
  char role[kDeviceBytes];
  char model[kDeviceBytes];
  char serial[kDeviceBytes];
  char firmware[kDeviceBytes];
  char uri[kDeviceBytes];
};

struct Field {
  const char* name;
  std::size_t offset;
  hid_t memType;
  hid_t fileType;
};

/// A compound type pair: `mem` matches the C++ row, `file` is packed little-endian.
struct Compound {
  Id mem;
  Id file;
};

Compound makeCompound(const Context& ctx, std::size_t rowSize, const std::vector<Field>& fields) {
  Compound c;
  c.mem = ctx.own(H5Tcreate(H5T_COMPOUND, rowSize), H5Tclose, "creating a compound type");
  std::size_t fileSize = 0;
  for (const Field& f : fields) fileSize += H5Tget_size(f.fileType);
  c.file = ctx.own(H5Tcreate(H5T_COMPOUND, fileSize), H5Tclose, "creating a compound type");
  std::size_t fileOffset = 0;
  for (const Field& f : fields) {
    ctx.check(H5Tinsert(c.mem.get(), f.name, f.offset, f.memType), "building a compound type");
    ctx.check(H5Tinsert(c.file.get(), f.name, fileOffset, f.fileType), "building a compound type");
    fileOffset += H5Tget_size(f.fileType);
  }
  return c;
}

struct Types {
  Compound frame, step, state, device, check;
  Compound stateV1;       ///< format 1's /states: the state as a plain int32
  Id sessionState;        ///< enum over int32: brrdf.v1.SessionState's names and values
  Id binState;            ///< enum over uint8: a table bin's state
  Id text;  ///< fixed 1024-byte string
};

/// An HDF5 enum over `base` with these (name, value) members.
template <typename T>
Id makeEnum(const Context& ctx, hid_t base, std::initializer_list<std::pair<const char*, T>> members) {
  Id type = ctx.own(H5Tenum_create(base), H5Tclose, "creating an enum type");
  for (const auto& [name, value] : members) {
    T v = value;
    ctx.check(H5Tenum_insert(type.get(), name, &v), "building an enum type");
  }
  return type;
}

Types makeTypes(const Context& ctx) {
  Types t;
  t.text = h5::fixedString(ctx, kTextBytes);
  Id deviceText = h5::fixedString(ctx, kDeviceBytes);
  t.frame = makeCompound(ctx, sizeof(FrameRow),
                         {{"step", offsetof(FrameRow, step), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                          {"pair_index", offsetof(FrameRow, pairIndex), H5T_NATIVE_INT32, H5T_STD_I32LE},
                          {"turntable_deg", offsetof(FrameRow, turntableDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"exposure_us", offsetof(FrameRow, exposureUs), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"dark", offsetof(FrameRow, dark), H5T_NATIVE_UINT8, H5T_STD_U8LE},
                          {"camera_frame_id", offsetof(FrameRow, cameraFrameId), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                          {"rig_time_s", offsetof(FrameRow, rigTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE}});
  t.step = makeCompound(ctx, sizeof(StepRow),
                        {{"step", offsetof(StepRow, step), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                         {"pair_index", offsetof(StepRow, pairIndex), H5T_NATIVE_INT32, H5T_STD_I32LE},
                         {"turntable_deg", offsetof(StepRow, turntableDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                         {"first_frame", offsetof(StepRow, firstFrame), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                         {"frame_count", offsetof(StepRow, frameCount), H5T_NATIVE_UINT32, H5T_STD_U32LE},
                         {"rig_time_start_s", offsetof(StepRow, rigTimeStartS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                         {"rig_time_end_s", offsetof(StepRow, rigTimeEndS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                         {"samples", offsetof(StepRow, samples), H5T_NATIVE_UINT64, H5T_STD_U64LE}});
  // brrdf.v1.SessionState (proto/brrdf/v1/session.proto) and /table/state's codes, as names
  // h5py and h5dump show. HDF5 converts between enums by name only (never to or from a plain
  // integer), so each is read and written with an enum memory type of the same members.
  t.sessionState = makeEnum<std::int32_t>(ctx, H5T_NATIVE_INT32,
                                          {{"SESSION_STATE_UNSPECIFIED", 0}, {"CREATED", 1}, {"RUNNING", 2}, {"PAUSED", 3},
                                           {"DONE", 4}, {"FAILED", 5}, {"CANCELLED", 6}});
  t.binState = makeEnum<std::uint8_t>(ctx, H5T_NATIVE_UINT8,
                                      {{"empty", 0}, {"measured", 1}, {"filled", 2}, {"reconstructed", 3}});
  Id checkKind = makeEnum<std::uint8_t>(ctx, H5T_NATIVE_UINT8, {{"turntable_angle", 0}, {"sphere_position", 1}, {"light_elevation", 2}, {"light_distance", 3}});
  Id checkVerdict = makeEnum<std::uint8_t>(ctx, H5T_NATIVE_UINT8, {{"within", 0}, {"off", 1}, {"inconclusive", 2}});
  t.check = makeCompound(ctx, sizeof(CheckRow),
                         {{"step", offsetof(CheckRow, step), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                          {"turntable_deg", offsetof(CheckRow, turntableDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"kind", offsetof(CheckRow, kind), checkKind.get(), checkKind.get()},
                          {"verdict", offsetof(CheckRow, verdict), checkVerdict.get(), checkVerdict.get()},
                          {"measured_deg", offsetof(CheckRow, measuredDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"error_deg", offsetof(CheckRow, errorDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"sigma_deg", offsetof(CheckRow, sigmaDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"tolerance_deg", offsetof(CheckRow, toleranceDeg), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"points", offsetof(CheckRow, points), H5T_NATIVE_UINT64, H5T_STD_U64LE},
                          {"fit_quality", offsetof(CheckRow, fitQuality), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"lateral_offset_px", offsetof(CheckRow, lateralOffsetPx), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"depth_offset_mm", offsetof(CheckRow, depthOffsetMm), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"rig_time_s", offsetof(CheckRow, rigTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE}});
  t.stateV1 = makeCompound(ctx, sizeof(StateRow),
                           {{"state", offsetof(StateRow, state), H5T_NATIVE_INT32, H5T_STD_I32LE},
                            {"rig_time_s", offsetof(StateRow, rigTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                            {"unix_time_s", offsetof(StateRow, unixTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                            {"reason", offsetof(StateRow, reason), t.text.get(), t.text.get()}});
  t.state = makeCompound(ctx, sizeof(StateRow),
                         {{"state", offsetof(StateRow, state), t.sessionState.get(), t.sessionState.get()},
                          {"rig_time_s", offsetof(StateRow, rigTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"unix_time_s", offsetof(StateRow, unixTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"reason", offsetof(StateRow, reason), t.text.get(), t.text.get()}});
  t.device = makeCompound(ctx, sizeof(DeviceRow),
                          {{"role", offsetof(DeviceRow, role), deviceText.get(), deviceText.get()},
                           {"model", offsetof(DeviceRow, model), deviceText.get(), deviceText.get()},
                           {"serial", offsetof(DeviceRow, serial), deviceText.get(), deviceText.get()},
                           {"firmware", offsetof(DeviceRow, firmware), deviceText.get(), deviceText.get()},
                           {"uri", offsetof(DeviceRow, uri), deviceText.get(), deviceText.get()}});
  return t;
}

FrameRow toRow(const FrameRecord& r) {
  return FrameRow{r.step, r.pairIndex, r.turntableDeg, r.exposureUs,
                  static_cast<std::uint8_t>(r.dark ? 1 : 0), r.cameraFrameId, r.rigTimeS};
}
FrameRecord fromRow(const FrameRow& r) {
  return FrameRecord{.step = r.step, .pairIndex = r.pairIndex, .turntableDeg = r.turntableDeg,
                     .exposureUs = r.exposureUs, .dark = r.dark != 0, .cameraFrameId = r.cameraFrameId,
                     .rigTimeS = r.rigTimeS};
}
StepRow toRow(const StepRecord& r) {
  return StepRow{r.step, r.pairIndex, r.turntableDeg, r.firstFrame, r.frameCount,
                 r.rigTimeStartS, r.rigTimeEndS, r.samples};
}
StepRecord fromRow(const StepRow& r) {
  return StepRecord{r.step, r.pairIndex, r.turntableDeg, r.firstFrame, r.frameCount,
                    r.rigTimeStartS, r.rigTimeEndS, r.samples};
}
StateRow toRow(const StateRecord& r) {
  StateRow row{};
  row.state = r.state;
  row.rigTimeS = r.rigTimeS;
  row.unixTimeS = r.unixTimeS;
  h5::copyFixed(r.reason, row.reason, kTextBytes);
  return row;
}
StateRecord fromRow(const StateRow& r) {
  return StateRecord{r.state, r.rigTimeS, r.unixTimeS, h5::fromFixed(r.reason, kTextBytes)};
}

// ---- dataset paths ----------------------------------------------------------------------------

constexpr const char* kPixels = "/frames/pixels";
constexpr const char* kIndex = "/frames/index";
constexpr const char* kSteps = "/steps";
constexpr const char* kStates = "/states";
constexpr const char* kDecisions = "/decisions";
constexpr const char* kNotices = "/notices";
constexpr const char* kTableMean = "/table/mean";
constexpr const char* kTableVariance = "/table/variance";
constexpr const char* kTableCount = "/table/count";
constexpr const char* kTableState = "/table/state";
constexpr const char* kPcaMean = "/pca/mean";
constexpr const char* kPcaBasis = "/pca/basis";
constexpr const char* kPcaEigenvalues = "/pca/eigenvalues";
constexpr const char* kPcaSelected = "/pca/selected_pairs";
constexpr const char* kFrameAttributes = "/frames/attributes";
constexpr const char* kChecks = "/checks";

CheckRow toRow(const GeometricCheck& c) {
  return CheckRow{c.step, c.turntableDeg, static_cast<std::uint8_t>(c.kind), static_cast<std::uint8_t>(c.verdict),
                  c.measuredDeg, c.errorDeg, c.sigmaDeg, c.toleranceDeg, c.points, c.fitQuality, c.lateralOffsetPx,
                  c.depthOffsetMm, c.rigTimeS};
}
GeometricCheck fromRow(const CheckRow& r) {
  return GeometricCheck{r.step, r.turntableDeg, static_cast<GeometricCheck::Kind>(r.kind),
                        static_cast<GeometricCheck::Verdict>(r.verdict), r.measuredDeg, r.errorDeg, r.sigmaDeg,
                        r.toleranceDeg, r.points, r.fitQuality, r.lateralOffsetPx, r.depthOffsetMm, r.rigTimeS};
}

/// The per-frame attributes (format 2), one 1-D dataset each under /frames/attributes, as
/// areaDetector's NDFileHDF5 keeps NDAttributes: a row per frame, with the attribute's
/// NDAttrName / NDAttrDescription / NDAttrSource / NDAttrSourceType and its units.
struct FrameAttribute {
  const char* path;
  const char* ndName;
  const char* units;
  const char* description;
  const char* source;
  bool integer;  ///< int32 (else float64)
  double FrameRecord::*real;
  std::int32_t FrameRecord::*whole;
};
const std::array<FrameAttribute, 5> kFrameAttributeSet{{
    {"/frames/attributes/exposure_time_us", "ExposureTime", "us",
     "The exposure the camera reports it used (read back after setting it); /frames/index exposure_us is the one asked for.",
     "camera: GenICam ExposureTime", false, &FrameRecord::exposureSetUs, nullptr},
    {"/frames/attributes/camera_temperature_degC", "Temperature", "degC",
     "The camera's sensor temperature when the frame was taken; NaN when the camera has no temperature sensor.",
     "camera: GenICam DeviceTemperature", false, &FrameRecord::cameraTemperatureC, nullptr},
    {"/frames/attributes/illumination_nm", "IlluminationWavelength", "nm",
     "The illumination filter's wavelength as the filter reports it (read back once per step); NaN if it could not say.",
     "illumination filter: wavelength query", false, &FrameRecord::illuminationNm, nullptr},
    {"/frames/attributes/detection_nm", "DetectionWavelength", "nm",
     "The detection filter's wavelength as the filter reports it (read back once per step); NaN if it could not say.",
     "detection filter: wavelength query", false, &FrameRecord::detectionNm, nullptr},
    {"/frames/attributes/led_slot", "LedSlot", "1",
     "The LED wheel's slot (1-based) as the wheel reports it (read back once per step); -1 if it could not say.",
     "LED wheel: position query", true, nullptr, &FrameRecord::ledSlot},
}};

struct ChunkedSpec {
  std::vector<hsize_t> dims, maxDims, chunk;
  bool fletcher32 = false;
  FrameCompression compression = FrameCompression::kNone;
};

/// hdf5-blosc's registered filter id (blosc_filter.h FILTER_BLOSC).
constexpr H5Z_filter_t kBloscFilter = 32001;

/// Fails unless the blosc filter is registered or its plugin can be loaded (H5Zfilter_avail
/// tries the plugin path, by default /usr/lib/x86_64-linux-gnu/hdf5/serial/plugins on Debian).
void requireBlosc(const Context& ctx) {
  if (H5Zfilter_avail(kBloscFilter) > 0) return;
  ctx.reject("creating: frame compression \"blosc\" needs the HDF5 blosc filter plugin (filter id 32001, "
             "libH5Zblosc.so; Debian package hdf5-filter-plugin-blosc-serial), which HDF5 could not load "
             "(plugin path: HDF5_PLUGIN_PATH or the library default)");
}

Id makeChunked(const Context& ctx, hid_t file, const char* name, hid_t fileType, const ChunkedSpec& spec) {
  Id space = h5::dataspace(ctx, spec.dims, spec.maxDims);
  Id dcpl = ctx.own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, op("creating", name));
  ctx.check(H5Pset_chunk(dcpl.get(), static_cast<int>(spec.chunk.size()), spec.chunk.data()), op("chunking", name));
  switch (spec.compression) {
    case FrameCompression::kNone:
      break;
    case FrameCompression::kGzip:
      ctx.check(H5Pset_shuffle(dcpl.get()), op("setting shuffle on", name));
      ctx.check(H5Pset_deflate(dcpl.get(), 1), op("setting deflate on", name));
      break;
    case FrameCompression::kBlosc: {
      // hdf5-blosc cd_values: [0] filter revision, [1] blosc version, [2] type size, [3] chunk
      // bytes (all four filled in by the filter's set_local), [4] clevel, [5] shuffle (0 none,
      // 1 byte, 2 bit), [6] compressor (0 blosclz, 1 lz4, 2 lz4hc, 3 snappy, 4 zlib, 5 zstd).
      // Optional, as deflate is: blosc fails on a chunk it cannot shrink (tiny or pure-noise
      // frames), and HDF5 then stores that chunk raw with the filter's bit set in its mask.
      // requireBlosc() ran first, so "optional" never means "silently absent".
      const std::array<unsigned, 7> cd{0, 0, 0, 0, 5, 1, 1};
      ctx.check(H5Pset_filter(dcpl.get(), kBloscFilter, H5Z_FLAG_OPTIONAL, cd.size(), cd.data()),
                op("setting the blosc filter on", name));
      break;
    }
  }
  if (spec.fletcher32) ctx.check(H5Pset_fletcher32(dcpl.get()), op("setting Fletcher32 on", name));
  return ctx.own(H5Dcreate2(file, name, fileType, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose,
                 op("creating", name));
}

/// Writes `data` into the hyperslab [start, start + count) of `dset`.
void writeSlab(const Context& ctx, hid_t dset, const char* name, hid_t memType, const std::vector<hsize_t>& start,
               const std::vector<hsize_t>& count, const void* data, std::string_view verb) {
  Id fileSpace = ctx.own(H5Dget_space(dset), H5Sclose, op(verb, name));
  ctx.check(H5Sselect_hyperslab(fileSpace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            op(verb, name));
  Id memSpace = h5::dataspace(ctx, count);
  ctx.check(H5Dwrite(dset, memType, memSpace.get(), fileSpace.get(), H5P_DEFAULT, data), op(verb, name));
}

void readSlab(const Context& ctx, hid_t dset, const char* name, hid_t memType, const std::vector<hsize_t>& start,
              const std::vector<hsize_t>& count, void* data) {
  Id fileSpace = ctx.own(H5Dget_space(dset), H5Sclose, op("reading", name));
  ctx.check(H5Sselect_hyperslab(fileSpace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            op("reading", name));
  Id memSpace = h5::dataspace(ctx, count);
  ctx.check(H5Dread(dset, memType, memSpace.get(), fileSpace.get(), H5P_DEFAULT, data), op("reading", name));
}

/// Grows `dset` by `rows` along its first dimension, writes them there and flushes the dataset.
/// Returns the index of the first new row.
hsize_t appendRows(const Context& ctx, hid_t dset, const char* name, hid_t memType, hsize_t rows,
                   const void* data) {
  std::vector<hsize_t> dims = extent(ctx, dset, name);
  const hsize_t first = dims[0];
  dims[0] += rows;
  ctx.check(H5Dset_extent(dset, dims.data()), op("appending to", name));
  std::vector<hsize_t> start(dims.size(), 0);
  start[0] = first;
  std::vector<hsize_t> count = dims;
  count[0] = rows;
  writeSlab(ctx, dset, name, memType, start, count, data, "appending to");
  ctx.check(H5Dflush(dset), op("flushing", name));
  return first;
}

std::vector<std::string> readTexts(const Context& ctx, hid_t dset, const char* name, hid_t textType) {
  const std::vector<hsize_t> dims = extent(ctx, dset, name);
  const std::size_t n = static_cast<std::size_t>(dims.at(0));
  std::vector<char> buf(n * kTextBytes);
  if (n > 0)
    ctx.check(H5Dread(dset, textType, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), op("reading", name));
  std::vector<std::string> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back(h5::fromFixed(buf.data() + i * kTextBytes, kTextBytes));
  return out;
}

// ---- the layout -----------------------------------------------------------------------------

std::size_t binCount(int n) {
  const auto N = static_cast<std::size_t>(n);
  return N * N * N;
}

/// Pair `pair`'s row of a /table dataset: (P, B) in format 1, (P, N, N, N) in format 2.
std::pair<std::vector<hsize_t>, std::vector<hsize_t>> tableRow(std::size_t rank, std::size_t pair, int n) {
  const auto N = static_cast<hsize_t>(n);
  if (rank == 2) return {{static_cast<hsize_t>(pair), 0}, {1, N * N * N}};
  return {{static_cast<hsize_t>(pair), 0, 0, 0}, {1, N, N, N}};
}

/// A 1-D attribute of fixed-length strings (NeXus' `axes`).
void writeStringListAttr(const Context& ctx, hid_t obj, const char* name, const std::vector<std::string>& values) {
  std::size_t width = 1;
  for (const std::string& v : values) width = std::max(width, v.size() + 1);
  Id type = h5::fixedString(ctx, width);
  Id space = h5::dataspace(ctx, {static_cast<hsize_t>(values.size())});
  std::vector<char> buf(width * values.size(), '\0');
  for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(buf.data() + i * width, values[i].data(), values[i].size());
  Id attr = ctx.own(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                    op("creating attribute", name));
  ctx.check(H5Awrite(attr.get(), type.get(), buf.data()), op("writing attribute", name));
}

/// The table as NeXus NXdata with HDF5 dimension scales: /axes/excitation_nm and emission_nm on
/// dimension 0 (the pair), the bin centres on 1–3; the axes linked into /table so NeXus readers
/// find them beside the signal. Before SWMR writing starts: it adds attributes to both sides.
void scaleTable(const Context& ctx, hid_t file) {
  struct Scale {
    const char* path;
    const char* link;
    const char* label;
    unsigned dim;
  };
  const std::array<Scale, 5> scales{{{"/axes/excitation_nm", "/table/excitation_nm", "excitation_nm", 0},
                                     {"/axes/emission_nm", "/table/emission_nm", "emission_nm", 0},
                                     {"/axes/theta_h_deg", "/table/theta_h_deg", "theta_h_deg", 1},
                                     {"/axes/theta_d_deg", "/table/theta_d_deg", "theta_d_deg", 2},
                                     {"/axes/phi_d_deg", "/table/phi_d_deg", "phi_d_deg", 3}}};
  const std::array<const char*, 4> dimLabels{"pair", "theta_h", "theta_d", "phi_d"};
  std::vector<Id> axes;
  for (const Scale& sc : scales) {
    axes.push_back(openDataset(ctx, file, sc.path));
    ctx.check(H5DSset_scale(axes.back().get(), sc.label), op("making a dimension scale of", sc.path));
    ctx.check(H5Lcreate_hard(file, sc.path, file, sc.link, H5P_DEFAULT, H5P_DEFAULT), op("linking", sc.link));
  }
  for (const char* name : {kTableMean, kTableVariance, kTableCount, kTableState}) {
    Id dset = openDataset(ctx, file, name);
    for (std::size_t i = 0; i < scales.size(); ++i)
      ctx.check(H5DSattach_scale(dset.get(), axes[i].get(), scales[i].dim), op("attaching dimension scales to", name));
    for (unsigned d = 0; d < dimLabels.size(); ++d)
      ctx.check(H5DSset_label(dset.get(), d, dimLabels[d]), op("labelling the dimensions of", name));
  }
  Id table = ctx.own(H5Gopen2(file, "/table", H5P_DEFAULT), H5Gclose, "opening /table");
  writeStringAttr(ctx, table.get(), "NX_class", "NXdata");
  writeStringAttr(ctx, table.get(), "signal", "mean");
  writeStringListAttr(ctx, table.get(), "axes", {"excitation_nm", "theta_h_deg", "theta_d_deg", "phi_d_deg"});
  for (const Scale& sc : scales) {
    const std::string indices = std::string(sc.label) + "_indices";
    writeIntAttr(ctx, table.get(), indices.c_str(), sc.dim);
  }
}

void validateMetadata(const Context& ctx, const SessionMetadata& m) {
  if (m.excitationNm.empty()) ctx.reject("creating: metadata.excitationNm is empty (a session needs ≥ 1 pair)");
  if (m.excitationNm.size() != m.emissionNm.size())
    ctx.reject("creating: metadata.excitationNm and metadata.emissionNm differ in length (" +
               std::to_string(m.excitationNm.size()) + " vs " + std::to_string(m.emissionNm.size()) + ")");
  if (m.tableResolution < 2 || m.tableResolution > 256)  // brrdf::core::AngularBinning's range
    ctx.reject("creating: metadata.tableResolution " + std::to_string(m.tableResolution) + " is out of range [2, 256]");
  if (m.frameWidthPx < 1 || m.frameHeightPx < 1)
    ctx.reject("creating: metadata.frameWidthPx × metadata.frameHeightPx (" + std::to_string(m.frameWidthPx) + " × " +
               std::to_string(m.frameHeightPx) + ") must be positive");
}

void writeLayout(const Context& ctx, hid_t file, const SessionMetadata& m, const CreateOptions& options,
                 const Types& types) {
  const auto P = static_cast<hsize_t>(m.excitationNm.size());
  const auto N = static_cast<hsize_t>(m.tableResolution);
  const auto B = static_cast<hsize_t>(binCount(m.tableResolution));
  const auto H = static_cast<hsize_t>(m.frameHeightPx);
  const auto W = static_cast<hsize_t>(m.frameWidthPx);
  const hsize_t unlimited = H5S_UNLIMITED;

  writeStringAttr(ctx, file, "format", "brrdf-session");
  writeIntAttr(ctx, file, "format_version", kFormatVersion);
  writeStringAttr(ctx, file, "session_id", m.sessionId);
  writeStringAttr(ctx, file, "name", m.name);
  writeStringAttr(ctx, file, "material", m.material);
  writeStringAttr(ctx, file, "software_version", m.softwareVersion);
  writeStringAttr(ctx, file, "software_commit", m.softwareCommit);
  writeStringAttr(ctx, file, "host", m.host);
  writeStringAttr(ctx, file, "created_utc", m.createdUtc);
  // NeXus-style entry points (no NXentry: the layout is this project's, documented in
  // docs/file-format.md): a NeXus viewer follows `default` to /table, an NXdata.
  writeStringAttr(ctx, file, "NX_class", "NXroot");
  writeStringAttr(ctx, file, "default", "table");
  writeIntAttr(ctx, file, "pair_count", static_cast<std::int64_t>(P));
  writeIntAttr(ctx, file, "table_resolution", m.tableResolution);
  writeIntAttr(ctx, file, "frame_width_px", m.frameWidthPx);
  writeIntAttr(ctx, file, "frame_height_px", m.frameHeightPx);
  writeDoubleAttr(ctx, file, "estimated_rig_time_s", m.estimatedRigTimeS);
  writeDoubleAttr(ctx, file, "full_plan_rig_time_s", m.fullPlanRigTimeS);

  for (const char* g : {"/metadata", "/axes", "/frames", kFrameAttributes, "/table", "/pca"}) makeGroup(ctx, file, g);

  describe(ctx, makeScalarString(ctx, file, "/metadata/plan_json", m.planJson).get(),
           "The acquisition plan (brrdf.v1.Plan) as protobuf JSON.");
  describe(ctx, makeScalarString(ctx, file, "/metadata/rig_config_toml", m.rigConfigToml).get(),
           "The rig configuration the daemon ran with, verbatim TOML.");
  if (!m.daemonConfigToml.empty())
    describe(ctx, makeScalarString(ctx, file, "/metadata/daemon_config_toml", m.daemonConfigToml).get(),
             "The daemon configuration (brrdfd.toml) the session ran with, verbatim TOML: its [sensor] section is "
             "the noise model the HDR merge weighted the frames with.");
  if (m.calibrationPath.empty()) {
    writeStringAttr(ctx, file, "calibration", "uncalibrated");
  } else {
    writeStringAttr(ctx, file, "calibration", "calibrated");
    Id g = makeGroup(ctx, file, "/calibration");
    writeStringAttr(ctx, g.get(), "path", m.calibrationPath);
    writeStringAttr(ctx, g.get(), "sha256", m.calibrationSha256);
    describe(ctx,
             makeFixed(ctx, file, "/calibration/file", H5T_STD_U8LE, H5T_NATIVE_UINT8,
                       {static_cast<hsize_t>(m.calibrationFile.size())}, m.calibrationFile.data())
                 .get(),
             "The calibration file (HDF5, format brrdf-calibration) this session used, byte for byte.");
  }
  {
    std::vector<DeviceRow> rows(m.devices.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const DeviceRecord& d = m.devices[i];
      h5::copyFixed(d.role, rows[i].role, kDeviceBytes);
      h5::copyFixed(d.model, rows[i].model, kDeviceBytes);
      h5::copyFixed(d.serial, rows[i].serial, kDeviceBytes);
      h5::copyFixed(d.firmware, rows[i].firmware, kDeviceBytes);
      h5::copyFixed(d.uri, rows[i].uri, kDeviceBytes);
    }
    describe(ctx,
             makeFixed(ctx, file, "/metadata/devices", types.device.file.get(), types.device.mem.get(),
                       {static_cast<hsize_t>(rows.size())}, rows.data())
                 .get(),
             "The devices as they identified themselves when the session started.");
  }
  {
    std::vector<double> pairs(static_cast<std::size_t>(2 * P));
    for (std::size_t p = 0; p < m.excitationNm.size(); ++p) {
      pairs[2 * p] = m.excitationNm[p];
      pairs[2 * p + 1] = m.emissionNm[p];
    }
    describe(ctx, makeFixed(ctx, file, "/pairs", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P, 2}, pairs.data()).get(),
             "Bispectral pairs: row p is [excitation_nm, emission_nm] of pair p.", "nm");
    describe(ctx, makeFixed(ctx, file, "/axes/excitation_nm", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P}, m.excitationNm.data()).get(),
             "Excitation wavelength of each pair (the table's first dimension; /pairs column 0).", "nm");
    describe(ctx, makeFixed(ctx, file, "/axes/emission_nm", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P}, m.emissionNm.data()).get(),
             "Emission wavelength of each pair (the table's first dimension; /pairs column 1).", "nm");
  }
  describe(ctx,
           makeFixed(ctx, file, "/angles_deg", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                     {static_cast<hsize_t>(m.anglesDeg.size())}, m.anglesDeg.data())
               .get(),
           "The turntable angles the plan visits.", "deg");
  {
    // Bin centres as brrdf::core::AngularBinning defines them: θh uses MERL's square-root mapping
    // (centre of bin i is ((i + ½)/N)² · 90°); θd and φd are uniform over [0, 90°) and [0, 180°).
    struct Axis {
      const char* name;
      double range;
      bool squareRoot;
      const char* description;
    };
    const std::array<Axis, 3> axes{{
        {"/axes/theta_h_deg", 90.0, true,
         "Bin centres of the Rusinkiewicz half-vector elevation theta_h over [0, 90) deg, square-root mapped: "
         "centre i = ((i + 0.5) / N)^2 * 90."},
        {"/axes/theta_d_deg", 90.0, false,
         "Bin centres of the Rusinkiewicz difference elevation theta_d, uniform over [0, 90) deg."},
        {"/axes/phi_d_deg", 180.0, false,
         "Bin centres of the Rusinkiewicz difference azimuth phi_d (mirror-folded), uniform over [0, 180) deg."},
    }};
    for (const Axis& a : axes) {
      std::vector<double> centres(static_cast<std::size_t>(N));
      for (std::size_t i = 0; i < centres.size(); ++i) {
        const double u = (static_cast<double>(i) + 0.5) / static_cast<double>(N);
        centres[i] = (a.squareRoot ? u * u : u) * a.range;
      }
      describe(ctx, makeFixed(ctx, file, a.name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {N}, centres.data()).get(),
               a.description, "deg");
    }
  }

  describe(ctx,
           makeChunked(ctx, file, kPixels, H5T_STD_U16LE,
                       {{0, H, W}, {unlimited, H, W}, {1, H, W}, true, options.frameCompression})
               .get(),
           "Raw Mono16 camera frames, one per row; /frames/index row i describes frame i.", "DN");
  describe(ctx,
           makeChunked(ctx, file, kIndex, types.frame.file.get(), {{0}, {unlimited}, {kRecordChunk}, false}).get(),
           "One record per frame of /frames/pixels: its step, pair, angle, exposure and times.");
  for (const FrameAttribute& a : kFrameAttributeSet) {
    Id dset = makeChunked(ctx, file, a.path, a.integer ? H5T_STD_I32LE : H5T_IEEE_F64LE,
                          {{0}, {unlimited}, {kRecordChunk}, false});
    describe(ctx, dset.get(), a.description, a.units);
    writeStringAttr(ctx, dset.get(), "NDAttrName", a.ndName);
    writeStringAttr(ctx, dset.get(), "NDAttrDescription", a.description);
    writeStringAttr(ctx, dset.get(), "NDAttrSource", a.source);
    writeStringAttr(ctx, dset.get(), "NDAttrSourceType", "NDAttrSourceDriver");
  }
  {
    Id g = ctx.own(H5Gopen2(file, kFrameAttributes, H5P_DEFAULT), H5Gclose, op("opening", kFrameAttributes));
    writeStringAttr(ctx, g.get(), "NX_class", "NXcollection");
  }
  describe(ctx,
           makeChunked(ctx, file, kSteps, types.step.file.get(), {{0}, {unlimited}, {kRecordChunk}, false}).get(),
           "Completed steps; a step is done iff it is here; its frames are [first_frame, first_frame + frame_count).");
  describe(ctx,
           makeChunked(ctx, file, kStates, types.state.file.get(), {{0}, {unlimited}, {kRecordChunk}, false}).get(),
           "Session state changes (brrdf.v1.SessionState values); the last row is the current state.");
  describe(ctx,
           makeChunked(ctx, file, kDecisions, types.text.get(), {{0}, {unlimited}, {kRecordChunk}, false}).get(),
           "Decisions of the adaptive plan, one UTF-8 line each.");
  describe(ctx,
           makeChunked(ctx, file, kNotices, types.text.get(), {{0}, {unlimited}, {kRecordChunk}, false}).get(),
           "Notices (warnings, operator-relevant events), one UTF-8 line each.");
  {
    Id checks = makeChunked(ctx, file, kChecks, types.check.file.get(), {{0}, {unlimited}, {kRecordChunk}, false});
    describe(ctx, checks.get(),
             "Every fit of the geometric checks the run engine makes from a step's merged image: the turntable angle from "
             "the terminator, the sphere's position from its lit outline, and in a CALIBRATION plan the light's elevation "
             "and distance from the terminator (per image, then over all angles with turntable_deg NaN); with the verdict "
             "against the tolerance.");
    writeStringAttr(ctx, checks.get(), "field_units",
                    "turntable_deg, measured_deg, error_deg, sigma_deg, tolerance_deg: deg; points: 1; fit_quality: 1 "
                    "(turntable_angle, light_*: chi2/dof) or px (sphere_position: RMS outline residual); lateral_offset_px: px; "
                    "depth_offset_mm: mm (sphere_position: along the line of sight; light_distance: measured - configured "
                    "distance); rig_time_s: s");
  }

  // Not compressed: the engine rewrites a pair's slab after every step of it, and a rewritten
  // compressed chunk of another size gets new space the file never gets back (~0.4 GB per
  // paper-length file when these were deflated, for a table of 72 MB raw that deflate shrank
  // by ~1.3×). An unfiltered chunk is rewritten in place; a pair never written takes no space.
  const ChunkedSpec table{{P, N, N, N}, {P, N, N, N}, {1, N, N, N}, false, FrameCompression::kNone};
  (void)B;
  const bool calibrated = !m.calibrationPath.empty();
  describe(ctx, makeChunked(ctx, file, kTableMean, H5T_IEEE_F32LE, table).get(),
           calibrated ? "Per pair (row) and Rusinkiewicz bin (column = (i_theta_h * N + i_theta_d) * N + i_phi_d), the mean sample: "
                        "merged dark-subtracted radiance / (cos theta_i * (d0/d)^2) / the calibration's per-pair scale s; when the "
                        "session is done, the off-diagonal entries less the crosstalk of the bin's diagonal (/calibration). "
                        "Fluorescent entries per band as measured."
                      : "Per pair (row) and Rusinkiewicz bin (column = (i_theta_h * N + i_theta_d) * N + i_phi_d), the mean sample: "
                        "merged dark-subtracted radiance / (cos theta_i * (d0/d)^2), uncalibrated (f up to a per-pair scale).",
           calibrated ? "sr^-1" : "DN/s");
  describe(ctx, makeChunked(ctx, file, kTableVariance, H5T_IEEE_F32LE, table).get(),
           calibrated ? "Per pair and bin, the sample variance; when the session is done, plus mean^2 * (sigma_s / s)^2, the "
                        "calibration's scale uncertainty (common to the pair's bins), and for a corrected off-diagonal entry "
                        "the crosstalk's share of the diagonal's variance."
                      : "Per pair and bin, the sample variance.",
           calibrated ? "sr^-2" : "(DN/s)^2");
  describe(ctx, makeChunked(ctx, file, kTableCount, H5T_STD_U32LE, table).get(),
           "Per pair and bin, the number of samples.", "1");
  describe(ctx, makeChunked(ctx, file, kTableState, types.binState.get(), table).get(),
           "Per pair and bin (an enum): 0 empty, 1 measured, 2 filled by interpolation, 3 reconstructed from the PCA model only.");

  describe(ctx, makeChunked(ctx, file, kPcaMean, H5T_IEEE_F64LE, {{0}, {P}, {P}, false}).get(),
           "Mean spectrum over pairs of the PCA, in the saturated domain of /table/mean at the scale the first "
           "/decisions line gives (dimensionless); empty until the adaptive plan decides.", "1");
  describe(ctx, makeChunked(ctx, file, kPcaBasis, H5T_IEEE_F64LE, {{0, P}, {P, P}, {1, P}, false}).get(),
           "PCA basis: row c is principal component c over the pairs (unit vectors).", "1");
  describe(ctx, makeChunked(ctx, file, kPcaEigenvalues, H5T_IEEE_F64LE, {{0}, {P}, {P}, false}).get(),
           "PCA eigenvalue of each row of /pca/basis (saturated domain, dimensionless).", "1");
  describe(ctx, makeChunked(ctx, file, kPcaSelected, H5T_STD_I32LE, {{0}, {P}, {P}, false}).get(),
           "Rows of /pairs the adaptive plan selected to measure.", "1");
  scaleTable(ctx, file);
}

SessionMetadata readMetadata(const Context& ctx, hid_t file, const Types& types, int& formatVersion) {
  if (H5Aexists(file, "format") <= 0 || readStringAttr(ctx, file, "format") != "brrdf-session")
    ctx.reject("opening: not a brrdf session file (root attribute format is not \"brrdf-session\")");
  const std::int64_t version = readIntAttr(ctx, file, "format_version");
  if (version < kOldestFormatVersion || version > kFormatVersion)
    ctx.reject("opening: unsupported format_version " + std::to_string(version) + " (this brrdf reads " +
               std::to_string(kOldestFormatVersion) + "–" + std::to_string(kFormatVersion) + ")");
  formatVersion = static_cast<int>(version);
  SessionMetadata m;
  m.sessionId = readStringAttr(ctx, file, "session_id");
  m.name = readStringAttr(ctx, file, "name");
  m.material = readStringAttr(ctx, file, "material");
  m.softwareVersion = readStringAttr(ctx, file, "software_version");
  if (H5Aexists(file, "software_commit") > 0) m.softwareCommit = readStringAttr(ctx, file, "software_commit");
  if (H5Aexists(file, "host") > 0) m.host = readStringAttr(ctx, file, "host");
  m.createdUtc = readStringAttr(ctx, file, "created_utc");
  m.tableResolution = static_cast<int>(readIntAttr(ctx, file, "table_resolution"));
  m.frameWidthPx = static_cast<int>(readIntAttr(ctx, file, "frame_width_px"));
  m.frameHeightPx = static_cast<int>(readIntAttr(ctx, file, "frame_height_px"));
  m.estimatedRigTimeS = readOptionalDoubleAttr(ctx, file, "estimated_rig_time_s", 0.0);
  m.fullPlanRigTimeS = readOptionalDoubleAttr(ctx, file, "full_plan_rig_time_s", 0.0);
  m.planJson = readScalarString(ctx, file, "/metadata/plan_json");
  m.rigConfigToml = readScalarString(ctx, file, "/metadata/rig_config_toml");
  if (H5Lexists(file, "/metadata/daemon_config_toml", H5P_DEFAULT) > 0)
    m.daemonConfigToml = readScalarString(ctx, file, "/metadata/daemon_config_toml");
  if (H5Lexists(file, "/calibration", H5P_DEFAULT) > 0) {
    Id g = ctx.own(H5Gopen2(file, "/calibration", H5P_DEFAULT), H5Gclose, "opening /calibration");
    m.calibrationPath = readStringAttr(ctx, g.get(), "path");
    m.calibrationSha256 = readStringAttr(ctx, g.get(), "sha256");
    Id dset = openDataset(ctx, file, "/calibration/file");
    m.calibrationFile = readRows<std::uint8_t>(ctx, dset.get(), "/calibration/file", H5T_NATIVE_UINT8);
  }
  {
    Id dset = openDataset(ctx, file, "/metadata/devices");
    for (const DeviceRow& r : readRows<DeviceRow>(ctx, dset.get(), "/metadata/devices", types.device.mem.get()))
      m.devices.push_back(DeviceRecord{h5::fromFixed(r.role, kDeviceBytes), h5::fromFixed(r.model, kDeviceBytes),
                                       h5::fromFixed(r.serial, kDeviceBytes), h5::fromFixed(r.firmware, kDeviceBytes),
                                       h5::fromFixed(r.uri, kDeviceBytes)});
  }
  {
    Id dset = openDataset(ctx, file, "/pairs");
    const std::vector<double> pairs = readRows<double>(ctx, dset.get(), "/pairs", H5T_NATIVE_DOUBLE);
    for (std::size_t i = 0; i + 1 < pairs.size(); i += 2) {
      m.excitationNm.push_back(pairs[i]);
      m.emissionNm.push_back(pairs[i + 1]);
    }
  }
  {
    Id dset = openDataset(ctx, file, "/angles_deg");
    m.anglesDeg = readRows<double>(ctx, dset.get(), "/angles_deg", H5T_NATIVE_DOUBLE);
  }
  return m;
}

/// Handles of every dataset that changes during a session.
struct Datasets {
  Id pixels, index, steps, states, decisions, notices;
  Id tableMean, tableVariance, tableCount, tableState;
  Id pcaMean, pcaBasis, pcaEigenvalues, pcaSelected;
  std::array<Id, kFrameAttributeSet.size()> frameAttributes;  ///< empty Ids in format 1 files
  Id checks;                                                   ///< empty in format 1 files

  void open(const Context& ctx, hid_t file) {
    if (H5Lexists(file, kChecks, H5P_DEFAULT) > 0) checks = openDataset(ctx, file, kChecks);
    for (std::size_t i = 0; i < kFrameAttributeSet.size(); ++i)
      if (H5Lexists(file, kFrameAttributes, H5P_DEFAULT) > 0 && H5Lexists(file, kFrameAttributeSet[i].path, H5P_DEFAULT) > 0)
        frameAttributes[i] = openDataset(ctx, file, kFrameAttributeSet[i].path);
    pixels = openDataset(ctx, file, kPixels);
    index = openDataset(ctx, file, kIndex);
    steps = openDataset(ctx, file, kSteps);
    states = openDataset(ctx, file, kStates);
    decisions = openDataset(ctx, file, kDecisions);
    notices = openDataset(ctx, file, kNotices);
    tableMean = openDataset(ctx, file, kTableMean);
    tableVariance = openDataset(ctx, file, kTableVariance);
    tableCount = openDataset(ctx, file, kTableCount);
    tableState = openDataset(ctx, file, kTableState);
    pcaMean = openDataset(ctx, file, kPcaMean);
    pcaBasis = openDataset(ctx, file, kPcaBasis);
    pcaEigenvalues = openDataset(ctx, file, kPcaEigenvalues);
    pcaSelected = openDataset(ctx, file, kPcaSelected);
  }
  /// Closes in reverse order of declaration (before the file).
  void close() {
    for (Id* id : {&pcaSelected, &pcaEigenvalues, &pcaBasis, &pcaMean, &tableState, &tableCount, &tableVariance,
                   &tableMean, &notices, &decisions, &states, &steps, &index, &pixels})
      id->reset();
    for (Id& id : frameAttributes) id.reset();
    checks.reset();
  }
};

/// The memory types a file of `formatVersion` is read and written with where the formats differ.
struct VersionTypes {
  hid_t state;      ///< /states rows
  hid_t binState;   ///< /table/state values
};
VersionTypes versionTypes(const Types& t, int formatVersion) {
  if (formatVersion == 1) return {t.stateV1.mem.get(), H5T_NATIVE_UINT8};
  return {t.state.mem.get(), t.binState.get()};
}

/// Cuts /frames/pixels, /frames/index and every per-frame attribute back to `frames` rows.
void truncateFrames(const Context& ctx, Datasets& ds, hsize_t frames, std::string_view why) {
  auto cut = [&](hid_t dset, const char* name) {
    std::vector<hsize_t> dims = extent(ctx, dset, name);
    dims[0] = std::min(dims[0], frames);
    ctx.check(H5Dset_extent(dset, dims.data()), std::string(why) + ": truncating " + name);
  };
  cut(ds.pixels.get(), kPixels);
  cut(ds.index.get(), kIndex);
  for (std::size_t i = 0; i < kFrameAttributeSet.size(); ++i)
    if (ds.frameAttributes[i].valid()) cut(ds.frameAttributes[i].get(), kFrameAttributeSet[i].path);
}

/// Fills the per-frame attributes of records[k] = frame first + k from /frames/attributes. Rows a
/// SWMR reader does not see yet (the writer appends them after /frames/index) and format 1
/// files leave the records' "unknown" values.
void readFrameAttributes(const Context& ctx, const Datasets& ds, hsize_t first, std::span<FrameRecord> records) {
  for (std::size_t i = 0; i < kFrameAttributeSet.size(); ++i) {
    const FrameAttribute& a = kFrameAttributeSet[i];
    if (!ds.frameAttributes[i].valid() || records.empty()) continue;
    const hsize_t rows = extent(ctx, ds.frameAttributes[i].get(), a.path)[0];
    if (rows <= first) continue;
    const hsize_t n = std::min<hsize_t>(rows - first, records.size());
    if (a.integer) {
      std::vector<std::int32_t> v(n);
      readSlab(ctx, ds.frameAttributes[i].get(), a.path, H5T_NATIVE_INT32, {first}, {n}, v.data());
      for (hsize_t k = 0; k < n; ++k) records[k].*a.whole = v[k];
    } else {
      std::vector<double> v(n);
      readSlab(ctx, ds.frameAttributes[i].get(), a.path, H5T_NATIVE_DOUBLE, {first}, {n}, v.data());
      for (hsize_t k = 0; k < n; ++k) records[k].*a.real = v[k];
    }
  }
}

Id fileAccess(const Context& ctx) {
  Id fapl = ctx.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "creating file access properties");
  ctx.check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST),
            "setting library version bounds");
  return fapl;
}

/// Runs `h5clear -s file` (the fallback when the library property is unavailable).
bool runH5clear(const std::string& path) {
  std::string prog = "h5clear", flag = "-s", file = path;
  char* argv[] = {prog.data(), flag.data(), file.data(), nullptr};
  pid_t pid = 0;
  if (posix_spawnp(&pid, "h5clear", nullptr, nullptr, argv, environ) != 0) return false;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return false;
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

/// Opens a file left by a (possibly dead) SWMR writer for read-write, clearing the superblock's
/// status flags. HDF5 1.10 registers the file access property "clear_status_flags" (private name
/// H5F_ACS_CLEAR_STATUS_FLAGS_NAME in H5Fprivate.h, the one h5clear -s sets) as an ordinary
/// property of every fapl, so the public H5Pset reaches it and no private header is needed.
/// Running `h5clear -s` is the fallback for a library build that lacks the property.
Id openForResume(const Context& ctx) {
  Id fapl = fileAccess(ctx);
  if (H5Pexist(fapl.get(), "clear_status_flags") > 0) {
    hbool_t clear = true;
    ctx.check(H5Pset(fapl.get(), "clear_status_flags", &clear), "resuming: setting clear_status_flags");
    return ctx.own(H5Fopen(ctx.path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, "resuming: opening for write");
  }
  H5Eclear2(H5E_DEFAULT);
  if (!runH5clear(ctx.path)) ctx.reject("resuming: h5clear -s failed (the file is not a readable HDF5 file?)");
  return ctx.own(H5Fopen(ctx.path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, "resuming: opening for write");
}

}  // namespace

// ---- SessionWriter ----------------------------------------------------------------------------

struct SessionWriter::Impl {
  std::filesystem::path path;
  std::string key;  // in g_openForWrite while the file is open
  Context ctx;
  Id file;  // declared before the datasets: destroyed after them
  Types types;
  Datasets ds;
  SessionSummary summary;
  std::size_t pixelsPerFrame = 0;
  std::size_t pairs = 0;
  std::size_t bins = 0;
  std::string salvageNote;  // set when resume() had to rebuild the file
  VersionTypes vt{};        // by the file's format version (a resumed format 1 file stays format 1)

  ~Impl() {
    ds.close();
    types = Types{};
    file.reset();
    if (!key.empty()) g_openForWrite.erase(g_openForWrite.find(key));
  }

  void startSwmr() {
    key = canonicalKey(path);
    g_openForWrite.insert(key);
    ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "flushing");
    ctx.check(H5Fstart_swmr_write(file.get()), "starting SWMR write");
    ds.open(ctx, file.get());
  }
  void flushFile(std::string_view what) {
    ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), std::string("flushing after ") + std::string(what));
  }
  void deriveSizes() {
    const SessionMetadata& m = summary.metadata;
    pixelsPerFrame = static_cast<std::size_t>(m.frameWidthPx) * static_cast<std::size_t>(m.frameHeightPx);
    pairs = m.excitationNm.size();
    bins = binCount(m.tableResolution);
  }
};

SessionWriter::SessionWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SessionWriter::SessionWriter(SessionWriter&&) noexcept = default;
SessionWriter& SessionWriter::operator=(SessionWriter&& other) noexcept {
  if (this != &other) {
    std::lock_guard lock(g_hdf5);
    impl_ = std::move(other.impl_);
  }
  return *this;
}
SessionWriter::~SessionWriter() {
  std::lock_guard lock(g_hdf5);
  impl_.reset();
}

SessionWriter SessionWriter::create(const std::filesystem::path& file, const SessionMetadata& metadata,
                                    const CreateOptions& options) {
  std::lock_guard lock(g_hdf5);
  initHdf5Once();
  auto impl = std::make_unique<Impl>();
  impl->path = file;
  impl->ctx.path = file.string();
  const Context& ctx = impl->ctx;
  validateMetadata(ctx, metadata);
  std::error_code ec;
  if (std::filesystem::exists(file, ec)) ctx.reject("creating: the file already exists");
  if (options.frameCompression == FrameCompression::kBlosc) requireBlosc(ctx);
  impl->types = makeTypes(ctx);
  Id fapl = fileAccess(ctx);
  impl->file = ctx.own(H5Fcreate(ctx.path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get()), H5Fclose, "creating");
  try {
    writeLayout(ctx, impl->file.get(), metadata, options, impl->types);
    impl->summary.metadata = metadata;
    impl->summary.formatVersion = kFormatVersion;
    impl->vt = versionTypes(impl->types, kFormatVersion);
    impl->deriveSizes();
    impl->startSwmr();
  } catch (...) {
    impl.reset();
    std::filesystem::remove(file, ec);
    throw;
  }
  return SessionWriter(std::move(impl));
}

namespace {

/// How an existing file's /frames/pixels is compressed (a salvaged copy keeps it).
FrameCompression frameCompressionOf(const std::filesystem::path& file) {
  std::lock_guard lock(g_hdf5);
  Context ctx;
  ctx.path = file.string();
  Id fapl = fileAccess(ctx);
  Id f = ctx.own(H5Fopen(ctx.path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get()), H5Fclose, "opening for read");
  Id pixels = openDataset(ctx, f.get(), kPixels);
  Id dcpl = ctx.own(H5Dget_create_plist(pixels.get()), H5Pclose, "reading /frames/pixels' filters");
  FrameCompression c = FrameCompression::kNone;
  for (int i = 0, n = H5Pget_nfilters(dcpl.get()); i < n; ++i) {
    unsigned flags = 0, config = 0;
    std::size_t elements = 0;
    const H5Z_filter_t id = H5Pget_filter2(dcpl.get(), static_cast<unsigned>(i), &flags, &elements, nullptr, 0, nullptr, &config);
    if (id == H5Z_FILTER_DEFLATE) c = FrameCompression::kGzip;
    if (id == kBloscFilter) c = FrameCompression::kBlosc;
  }
  return c;
}

}  // namespace

SessionWriter SessionWriter::resume(const std::filesystem::path& file) {
  try {
    return resumeInPlace(file);
  } catch (const StoreError& e) {
    if (!std::filesystem::exists(file)) throw;
    try {
      return salvage(file, e.what());
    } catch (const StoreError& salvaging) {
      // Both failed (not a session file at all, say): the first error is the one that names
      // what is wrong with the file; the second says the salvage found nothing to keep.
      throw StoreError(std::string(e.what()) + "; salvaging it failed too: " + salvaging.what());
    }
  }
}

SessionWriter SessionWriter::salvage(const std::filesystem::path& file, const std::string& why) {
  // Everything a reader can still read goes into a fresh file: metadata, states, every step
  // whose frames all read back (checksums verified), their frames, decisions, notices, PCA,
  // table slabs. What follows the first unreadable step is dropped: it is measured again.
  // No writer will ever finish what is half-written here: a bad checksum is final at once
  // (a live SWMR reader retries it, for a writer mid-flush, 100 times with back-off).
  SessionReader reader = SessionReader::open(file, 1);
  const SessionSummary old = reader.summary();
  const std::vector<FrameRecord> records = reader.frameRecords();
  std::filesystem::path fresh = file;
  fresh += ".salvaging";
  std::filesystem::remove(fresh);
  std::uint64_t keptSteps = 0, keptFrames = 0;
  {
    SessionWriter out = create(fresh, old.metadata, {.frameCompression = frameCompressionOf(file)});
    // Rows past the end of what reached the disk read back as zeros: a record is kept only
    // while it continues the ones before it (states 1…6; step k is the k-th, its frames follow
    // the previous step's and carry its step and pair).
    for (const StateRecord& st : old.states) {
      if (st.state < 1 || st.state > 6) break;
      out.appendState(st);
    }
    for (const StepRecord& step : old.steps) {
      if (step.step != keptSteps || step.firstFrame != keptFrames || step.frameCount == 0 ||
          step.firstFrame + step.frameCount > records.size())
        break;
      bool consistent = true;
      for (std::uint64_t i = step.firstFrame; i < step.firstFrame + step.frameCount; ++i)
        consistent = consistent && records[i].step == step.step && records[i].pairIndex == step.pairIndex;
      if (!consistent) break;
      std::vector<std::vector<std::uint16_t>> frames;
      try {
        for (std::uint64_t i = step.firstFrame; i < step.firstFrame + step.frameCount; ++i) frames.push_back(reader.framePixels(i));
      } catch (const StoreError&) {
        break;
      }
      for (std::size_t i = 0; i < frames.size(); ++i) out.appendFrame(records[step.firstFrame + i], frames[i]);
      out.appendStep(step);
      keptFrames += frames.size();
      ++keptSteps;
    }
    try {
      for (const std::string& d : reader.decisions()) out.appendDecision(d);
      for (const std::string& n : reader.notices()) out.appendNotice(n);
      for (const GeometricCheck& c : reader.checks()) out.appendCheck(c);
      const PcaRecord pca = reader.pca();
      if (!pca.basis.empty()) out.writePca(pca);
      for (std::size_t p = 0; p < old.metadata.excitationNm.size(); ++p) out.writeTableSlab(p, reader.tableSlab(p));
    } catch (const StoreError&) {
      // Texts past the damage are lost (the engine notes its resumption again); the table is
      // rebuilt from the frames on resume.
    }
  }
  // The damaged file stays beside the session (an extension the daemon's scan skips).
  std::filesystem::path damaged = file;
  damaged += ".damaged";
  for (int n = 2; std::filesystem::exists(damaged); ++n) (damaged = file) += ".damaged-" + std::to_string(n);
  std::filesystem::rename(file, damaged);
  std::filesystem::rename(fresh, file);
  SessionWriter w = resumeInPlace(file);
  w.impl_->salvageNote = "the file could not be resumed in place (" + why + "); rebuilt from its readable part: " +
                         std::to_string(keptSteps) + " of " + std::to_string(old.steps.size()) + " steps, " +
                         std::to_string(keptFrames) + " frames kept; the damaged file is " + damaged.filename().string();
  return w;
}

const std::string& SessionWriter::salvageNote() const { return impl_->salvageNote; }

SessionWriter SessionWriter::resumeInPlace(const std::filesystem::path& file) {
  std::lock_guard lock(g_hdf5);
  initHdf5Once();
  auto impl = std::make_unique<Impl>();
  impl->path = file;
  impl->ctx.path = file.string();
  const Context& ctx = impl->ctx;
  if (!std::filesystem::exists(file)) ctx.reject("resuming: the file does not exist");
  impl->types = makeTypes(ctx);
  impl->file = openForResume(ctx);
  const hid_t f = impl->file.get();
  // A writer killed mid-flush can leave metadata the file references beyond the superblock's
  // end of allocation (HDF5 1.10 SWMR); the next flush that rewrites it then fails with "addr
  // overflow … eoa = …" (seen in the daemon's kill -9 test). h5clear --increment's remedy:
  // EOA = max(EOA, EOF) + 1 MiB, a hole the library never reads.
  ctx.check(H5Fincrement_filesize(f, 1 << 20), "resuming: moving the end of allocation past what the dead writer left");
  impl->summary.metadata = readMetadata(ctx, f, impl->types, impl->summary.formatVersion);
  impl->vt = versionTypes(impl->types, impl->summary.formatVersion);
  impl->deriveSizes();
  {
    Id steps = openDataset(ctx, f, kSteps);
    for (const StepRow& r : readRows<StepRow>(ctx, steps.get(), kSteps, impl->types.step.mem.get()))
      impl->summary.steps.push_back(fromRow(r));
    Id states = openDataset(ctx, f, kStates);
    for (const StateRow& r : readRows<StateRow>(ctx, states.get(), kStates, impl->vt.state))
      impl->summary.states.push_back(fromRow(r));

    std::uint64_t end = 0;
    for (const StepRecord& s : impl->summary.steps) end = std::max(end, s.firstFrame + s.frameCount);
    Id pixels = openDataset(ctx, f, kPixels);
    Id index = openDataset(ctx, f, kIndex);
    std::vector<hsize_t> pixelDims = extent(ctx, pixels.get(), kPixels);
    std::vector<hsize_t> indexDims = extent(ctx, index.get(), kIndex);
    const hsize_t present = std::min(pixelDims[0], indexDims[0]);
    if (end > present)
      ctx.reject("resuming: /steps refers to frames up to " + std::to_string(end) + " but only " +
                 std::to_string(present) + " frames are in /frames");
    pixels.reset();
    index.reset();
    Datasets frames;
    frames.open(ctx, f);
    truncateFrames(ctx, frames, end, "resuming");
    frames.close();
    impl->summary.frameCount = end;
  }
  impl->startSwmr();
  return SessionWriter(std::move(impl));
}

std::uint64_t SessionWriter::appendFrame(const FrameRecord& record, std::span<const std::uint16_t> pixels) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Context& ctx = s.ctx;
  if (pixels.size() != s.pixelsPerFrame)
    ctx.reject("appending to /frames/pixels: pixels has " + std::to_string(pixels.size()) +
               " values, expected frameWidthPx × frameHeightPx = " + std::to_string(s.pixelsPerFrame));
  if (record.dark ? record.pairIndex != -1
                  : (record.pairIndex < 0 || static_cast<std::size_t>(record.pairIndex) >= s.pairs))
    ctx.reject("appending to /frames/index: record.pairIndex " + std::to_string(record.pairIndex) +
               (record.dark ? " must be -1 for a dark frame"
                            : " is out of range [0, " + std::to_string(s.pairs) + ")"));
  const hsize_t index = appendRows(ctx, s.ds.pixels.get(), kPixels, H5T_NATIVE_UINT16, 1, pixels.data());
  const FrameRow row = toRow(record);
  const hsize_t indexRow = appendRows(ctx, s.ds.index.get(), kIndex, s.types.frame.mem.get(), 1, &row);
  if (indexRow != index)
    ctx.reject("appending to /frames/index: /frames/index has " + std::to_string(indexRow) +
               " rows but /frames/pixels had " + std::to_string(index));
  for (std::size_t i = 0; i < kFrameAttributeSet.size(); ++i) {
    const FrameAttribute& a = kFrameAttributeSet[i];
    if (!s.ds.frameAttributes[i].valid()) continue;  // a format 1 file resumed: it has none
    if (a.integer) {
      const std::int32_t v = record.*a.whole;
      appendRows(ctx, s.ds.frameAttributes[i].get(), a.path, H5T_NATIVE_INT32, 1, &v);
    } else {
      const double v = record.*a.real;
      appendRows(ctx, s.ds.frameAttributes[i].get(), a.path, H5T_NATIVE_DOUBLE, 1, &v);
    }
  }
  s.flushFile("appending to /frames");
  s.summary.frameCount = index + 1;
  return index;
}

void SessionWriter::appendStep(const StepRecord& record) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Context& ctx = s.ctx;
  if (record.pairIndex < -1 || (record.pairIndex >= 0 && static_cast<std::size_t>(record.pairIndex) >= s.pairs))
    ctx.reject("appending to /steps: record.pairIndex " + std::to_string(record.pairIndex) +
               " is out of range [-1, " + std::to_string(s.pairs) + ")");
  if (record.firstFrame + record.frameCount > s.summary.frameCount)
    ctx.reject("appending to /steps: record.firstFrame + record.frameCount = " +
               std::to_string(record.firstFrame + record.frameCount) + " exceeds the " +
               std::to_string(s.summary.frameCount) + " frames written");
  const StepRow row = toRow(record);
  appendRows(ctx, s.ds.steps.get(), kSteps, s.types.step.mem.get(), 1, &row);
  s.flushFile("appending to /steps");
  s.summary.steps.push_back(record);
}

void SessionWriter::writeTableSlab(std::size_t pair, const TableSlab& slab) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Context& ctx = s.ctx;
  if (pair >= s.pairs)
    ctx.reject("writing /table: pair " + std::to_string(pair) + " is out of range [0, " + std::to_string(s.pairs) + ")");
  auto checkSize = [&](std::size_t size, const char* field) {
    if (size != s.bins)
      ctx.reject(std::string("writing /table: slab.") + field + " has " + std::to_string(size) +
                 " values, expected N³ = " + std::to_string(s.bins));
  };
  checkSize(slab.mean.size(), "mean");
  checkSize(slab.variance.size(), "variance");
  checkSize(slab.count.size(), "count");
  checkSize(slab.state.size(), "state");
  const auto [start, count] =
      tableRow(extent(ctx, s.ds.tableMean.get(), kTableMean).size(), pair, s.summary.metadata.tableResolution);
  const std::array<std::tuple<hid_t, const char*, hid_t, const void*>, 4> parts{{
      {s.ds.tableMean.get(), kTableMean, H5T_NATIVE_FLOAT, slab.mean.data()},
      {s.ds.tableVariance.get(), kTableVariance, H5T_NATIVE_FLOAT, slab.variance.data()},
      {s.ds.tableCount.get(), kTableCount, H5T_NATIVE_UINT32, slab.count.data()},
      {s.ds.tableState.get(), kTableState, s.vt.binState, slab.state.data()},
  }};
  for (const auto& [dset, name, type, data] : parts) {
    writeSlab(ctx, dset, name, type, start, count, data, "writing");
    ctx.check(H5Dflush(dset), op("flushing", name));
  }
  s.flushFile("writing /table");
}

void SessionWriter::appendState(const StateRecord& record) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const StateRow row = toRow(record);
  appendRows(s.ctx, s.ds.states.get(), kStates, s.vt.state, 1, &row);
  s.flushFile("appending to /states");
  s.summary.states.push_back(fromRow(row));
}

void SessionWriter::appendDecision(std::string_view text) {
  std::lock_guard lock(g_hdf5);
  std::array<char, kTextBytes> buf{};
  h5::copyFixed(text, buf.data(), kTextBytes);
  appendRows(impl_->ctx, impl_->ds.decisions.get(), kDecisions, impl_->types.text.get(), 1, buf.data());
  impl_->flushFile("appending to /decisions");
}

void SessionWriter::appendNotice(std::string_view text) {
  std::lock_guard lock(g_hdf5);
  std::array<char, kTextBytes> buf{};
  h5::copyFixed(text, buf.data(), kTextBytes);
  appendRows(impl_->ctx, impl_->ds.notices.get(), kNotices, impl_->types.text.get(), 1, buf.data());
  impl_->flushFile("appending to /notices");
}

void SessionWriter::appendCheck(const GeometricCheck& check) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  if (!s.ds.checks.valid()) return;
  const CheckRow row = toRow(check);
  appendRows(s.ctx, s.ds.checks.get(), kChecks, s.types.check.mem.get(), 1, &row);
  s.flushFile("appending to /checks");
}

void SessionWriter::writePca(const PcaRecord& pca) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Context& ctx = s.ctx;
  const std::size_t P = s.pairs;
  const std::size_t n = pca.eigenvalues.size();
  if (pca.mean.size() != P)
    ctx.reject("writing /pca: pca.mean has " + std::to_string(pca.mean.size()) + " values, expected P = " +
               std::to_string(P));
  if (n > P) ctx.reject("writing /pca: pca.eigenvalues has " + std::to_string(n) + " values, more than P = " + std::to_string(P));
  if (pca.basis.size() != n * P)
    ctx.reject("writing /pca: pca.basis has " + std::to_string(pca.basis.size()) + " values, expected n × P = " +
               std::to_string(n * P));
  if (pca.selectedPairs.size() > P)
    ctx.reject("writing /pca: pca.selectedPairs has " + std::to_string(pca.selectedPairs.size()) +
               " entries, more than P = " + std::to_string(P));
  for (std::int32_t p : pca.selectedPairs)
    if (p < 0 || static_cast<std::size_t>(p) >= P)
      ctx.reject("writing /pca: pca.selectedPairs entry " + std::to_string(p) + " is out of range [0, " +
                 std::to_string(P) + ")");
  auto write = [&](hid_t dset, const char* name, hid_t type, std::vector<hsize_t> dims, const void* data) {
    ctx.check(H5Dset_extent(dset, dims.data()), op("resizing", name));
    hsize_t total = 1;
    for (hsize_t d : dims) total *= d;
    if (total > 0) writeSlab(ctx, dset, name, type, std::vector<hsize_t>(dims.size(), 0), dims, data, "writing");
    ctx.check(H5Dflush(dset), op("flushing", name));
  };
  write(s.ds.pcaMean.get(), kPcaMean, H5T_NATIVE_DOUBLE, {static_cast<hsize_t>(P)}, pca.mean.data());
  write(s.ds.pcaBasis.get(), kPcaBasis, H5T_NATIVE_DOUBLE, {static_cast<hsize_t>(n), static_cast<hsize_t>(P)},
        pca.basis.data());
  write(s.ds.pcaEigenvalues.get(), kPcaEigenvalues, H5T_NATIVE_DOUBLE, {static_cast<hsize_t>(n)},
        pca.eigenvalues.data());
  write(s.ds.pcaSelected.get(), kPcaSelected, H5T_NATIVE_INT32, {static_cast<hsize_t>(pca.selectedPairs.size())},
        pca.selectedPairs.data());
  s.flushFile("writing /pca");
}

std::uint64_t SessionWriter::discardIncompleteStep() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  std::uint64_t end = 0;
  for (const StepRecord& step : s.summary.steps) end = std::max(end, step.firstFrame + step.frameCount);
  const std::uint64_t dropped = s.summary.frameCount - end;
  if (dropped == 0) return 0;
  truncateFrames(s.ctx, s.ds, end, "dropping an interrupted step");
  s.flushFile("dropping an interrupted step");
  s.summary.frameCount = end;
  return dropped;
}

FrameRecord SessionWriter::frameRecord(std::uint64_t index) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  if (index >= s.summary.frameCount)
    s.ctx.reject("reading /frames/index: frame index " + std::to_string(index) + " is out of range [0, " +
                 std::to_string(s.summary.frameCount) + ")");
  FrameRow row{};
  readSlab(s.ctx, s.ds.index.get(), kIndex, s.types.frame.mem.get(), {index}, {1}, &row);
  FrameRecord out = fromRow(row);
  readFrameAttributes(s.ctx, s.ds, index, std::span<FrameRecord>(&out, 1));
  return out;
}

std::vector<std::uint16_t> SessionWriter::framePixels(std::uint64_t index) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  if (index >= s.summary.frameCount)
    s.ctx.reject("reading /frames/pixels: frame index " + std::to_string(index) + " is out of range [0, " +
                 std::to_string(s.summary.frameCount) + ")");
  const auto h = static_cast<hsize_t>(s.summary.metadata.frameHeightPx), w = static_cast<hsize_t>(s.summary.metadata.frameWidthPx);
  std::vector<std::uint16_t> out(s.pixelsPerFrame);
  readSlab(s.ctx, s.ds.pixels.get(), kPixels, H5T_NATIVE_UINT16, {index, 0, 0}, {1, h, w}, out.data());
  return out;
}

const SessionSummary& SessionWriter::summary() const { return impl_->summary; }
const std::filesystem::path& SessionWriter::path() const { return impl_->path; }

// ---- SessionReader ----------------------------------------------------------------------------

struct SessionReader::Impl {
  Context ctx;
  Id file;
  Types types;
  Datasets ds;
  SessionMetadata metadata;
  int formatVersion = 0;
  VersionTypes vt{};

  ~Impl() {
    ds.close();
    types = Types{};
    file.reset();
  }
  void refresh(const Id& dset, const char* name) {
    if (g_openForWrite.count(key) == 0) ctx.check(H5Drefresh(dset.get()), op("refreshing", name));
  }
  /// Dataset handles for one call only, closed when it returns (see g_openForWrite).
  struct CallScope {
    explicit CallScope(Impl& impl) : s(impl) { s.ds.open(s.ctx, s.file.get()); }
    ~CallScope() { s.ds.close(); }
    CallScope(const CallScope&) = delete;
    CallScope& operator=(const CallScope&) = delete;
    Impl& s;
  };
  std::string key;
};

SessionReader::SessionReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SessionReader::SessionReader(SessionReader&&) noexcept = default;
SessionReader& SessionReader::operator=(SessionReader&& other) noexcept {
  if (this != &other) {
    std::lock_guard lock(g_hdf5);
    impl_ = std::move(other.impl_);
  }
  return *this;
}
SessionReader::~SessionReader() {
  std::lock_guard lock(g_hdf5);
  impl_.reset();
}

SessionReader SessionReader::open(const std::filesystem::path& file) { return open(file, 0); }

SessionReader SessionReader::open(const std::filesystem::path& file, unsigned metadataReadAttempts) {
  std::lock_guard lock(g_hdf5);
  initHdf5Once();
  auto impl = std::make_unique<Impl>();
  impl->ctx.path = file.string();
  const Context& ctx = impl->ctx;
  if (!std::filesystem::exists(file)) ctx.reject("opening: the file does not exist");
  impl->types = makeTypes(ctx);
  Id fapl = fileAccess(ctx);
  if (metadataReadAttempts > 0)
    ctx.check(H5Pset_metadata_read_attempts(fapl.get(), metadataReadAttempts), "setting metadata read attempts");
  impl->file = ctx.own(H5Fopen(ctx.path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get()), H5Fclose,
                       "opening for SWMR read");
  impl->metadata = readMetadata(ctx, impl->file.get(), impl->types, impl->formatVersion);
  impl->vt = versionTypes(impl->types, impl->formatVersion);
  impl->key = canonicalKey(file);
  return SessionReader(std::move(impl));
}

SessionSummary SessionReader::summary() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  SessionSummary out;
  out.metadata = s.metadata;
  out.formatVersion = s.formatVersion;
  s.refresh(s.ds.steps, kSteps);
  for (const StepRow& r : readRows<StepRow>(s.ctx, s.ds.steps.get(), kSteps, s.types.step.mem.get()))
    out.steps.push_back(fromRow(r));
  s.refresh(s.ds.states, kStates);
  for (const StateRow& r : readRows<StateRow>(s.ctx, s.ds.states.get(), kStates, s.vt.state))
    out.states.push_back(fromRow(r));
  s.refresh(s.ds.pixels, kPixels);
  s.refresh(s.ds.index, kIndex);
  out.frameCount = std::min(extent(s.ctx, s.ds.pixels.get(), kPixels)[0], extent(s.ctx, s.ds.index.get(), kIndex)[0]);
  return out;
}

std::vector<FrameRecord> SessionReader::frameRecords() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  s.refresh(s.ds.index, kIndex);
  std::vector<FrameRecord> out;
  for (const FrameRow& r : readRows<FrameRow>(s.ctx, s.ds.index.get(), kIndex, s.types.frame.mem.get()))
    out.push_back(fromRow(r));
  for (const Id& a : s.ds.frameAttributes)
    if (a.valid()) s.refresh(a, kFrameAttributes);
  readFrameAttributes(s.ctx, s.ds, 0, out);
  return out;
}

std::vector<std::uint16_t> SessionReader::framePixels(std::uint64_t index) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  s.refresh(s.ds.pixels, kPixels);
  const std::vector<hsize_t> dims = extent(s.ctx, s.ds.pixels.get(), kPixels);
  if (index >= dims[0])
    s.ctx.reject("reading /frames/pixels: frame index " + std::to_string(index) + " is out of range [0, " +
                 std::to_string(dims[0]) + ")");
  std::vector<std::uint16_t> out(static_cast<std::size_t>(dims[1] * dims[2]));
  readSlab(s.ctx, s.ds.pixels.get(), kPixels, H5T_NATIVE_UINT16, {index, 0, 0}, {1, dims[1], dims[2]}, out.data());
  return out;
}

TableSlab SessionReader::tableSlab(std::size_t pair) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  const std::size_t P = s.metadata.excitationNm.size();
  if (pair >= P)
    s.ctx.reject("reading /table: pair " + std::to_string(pair) + " is out of range [0, " + std::to_string(P) + ")");
  const std::size_t B = binCount(s.metadata.tableResolution);
  TableSlab slab;
  slab.mean.resize(B);
  slab.variance.resize(B);
  slab.count.resize(B);
  slab.state.resize(B);
  const auto [start, count] =
      tableRow(extent(s.ctx, s.ds.tableMean.get(), kTableMean).size(), pair, s.metadata.tableResolution);
  s.refresh(s.ds.tableMean, kTableMean);
  readSlab(s.ctx, s.ds.tableMean.get(), kTableMean, H5T_NATIVE_FLOAT, start, count, slab.mean.data());
  s.refresh(s.ds.tableVariance, kTableVariance);
  readSlab(s.ctx, s.ds.tableVariance.get(), kTableVariance, H5T_NATIVE_FLOAT, start, count, slab.variance.data());
  s.refresh(s.ds.tableCount, kTableCount);
  readSlab(s.ctx, s.ds.tableCount.get(), kTableCount, H5T_NATIVE_UINT32, start, count, slab.count.data());
  s.refresh(s.ds.tableState, kTableState);
  readSlab(s.ctx, s.ds.tableState.get(), kTableState, s.vt.binState, start, count, slab.state.data());
  return slab;
}

std::vector<std::string> SessionReader::decisions() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  s.refresh(s.ds.decisions, kDecisions);
  return readTexts(s.ctx, s.ds.decisions.get(), kDecisions, s.types.text.get());
}

std::vector<std::string> SessionReader::notices() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  s.refresh(s.ds.notices, kNotices);
  return readTexts(s.ctx, s.ds.notices.get(), kNotices, s.types.text.get());
}

std::vector<GeometricCheck> SessionReader::checks() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  std::vector<GeometricCheck> out;
  if (!s.ds.checks.valid()) return out;
  s.refresh(s.ds.checks, kChecks);
  for (const CheckRow& r : readRows<CheckRow>(s.ctx, s.ds.checks.get(), kChecks, s.types.check.mem.get())) out.push_back(fromRow(r));
  return out;
}

PcaRecord SessionReader::pca() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  PcaRecord out;
  s.refresh(s.ds.pcaMean, kPcaMean);
  out.mean = readRows<double>(s.ctx, s.ds.pcaMean.get(), kPcaMean, H5T_NATIVE_DOUBLE);
  s.refresh(s.ds.pcaBasis, kPcaBasis);
  out.basis = readRows<double>(s.ctx, s.ds.pcaBasis.get(), kPcaBasis, H5T_NATIVE_DOUBLE);
  s.refresh(s.ds.pcaEigenvalues, kPcaEigenvalues);
  out.eigenvalues = readRows<double>(s.ctx, s.ds.pcaEigenvalues.get(), kPcaEigenvalues, H5T_NATIVE_DOUBLE);
  s.refresh(s.ds.pcaSelected, kPcaSelected);
  out.selectedPairs = readRows<std::int32_t>(s.ctx, s.ds.pcaSelected.get(), kPcaSelected, H5T_NATIVE_INT32);
  return out;
}

std::string_view frameCompressionName(FrameCompression c) {
  switch (c) {
    case FrameCompression::kNone: return "none";
    case FrameCompression::kGzip: return "gzip";
    case FrameCompression::kBlosc: return "blosc";
  }
  return "unknown";
}

}  // namespace brrdf::store
