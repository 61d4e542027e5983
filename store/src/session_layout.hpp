// session_layout.hpp — the session file's layout, private to brrdf::store: its sizes and format
// versions, the in-memory rows of its compound datasets and their HDF5 types, its dataset paths,
// the per-frame attributes, and the handles of the datasets that change during a session. The
// writer, the reader and resume share it; session_layout.cpp creates and reads the layout.
// Every function here must be called with g_hdf5 held (session_process.hpp).
#pragma once

#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "brrdf/store/session_file.hpp"
#include "h5_util.hpp"

namespace brrdf::store::detail {

using namespace h5;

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

constexpr std::size_t kAuditNameBytes = 128;  ///< token name, role, peer, action of /audit

struct AuditRow {
  double unixTimeS;
  double rigTimeS;
  char tokenName[kAuditNameBytes];
  char role[kAuditNameBytes];
  char peer[kAuditNameBytes];
  char action[kAuditNameBytes];
  char detail[kTextBytes];
};

struct DeviceRow {
  char role[kDeviceBytes];
  char model[kDeviceBytes];
  char serial[kDeviceBytes];
  char firmware[kDeviceBytes];
  char uri[kDeviceBytes];
};

/// A compound type pair: `mem` matches the C++ row, `file` is packed little-endian.
struct Compound {
  Id mem;
  Id file;
};

struct Types {
  Compound frame, step, state, device, check, audit;
  Compound stateV1;       ///< format 1's /states: the state as a plain int32
  Id sessionState;        ///< enum over int32: brrdf.v1.SessionState's names and values
  Id binState;            ///< enum over uint8: a table bin's state
  Id text;  ///< fixed 1024-byte string
};

Types makeTypes(const Context& ctx);

inline FrameRow toRow(const FrameRecord& r) {
  return FrameRow{r.step, r.pairIndex, r.turntableDeg, r.exposureUs,
                  static_cast<std::uint8_t>(r.dark ? 1 : 0), r.cameraFrameId, r.rigTimeS};
}
inline FrameRecord fromRow(const FrameRow& r) {
  return FrameRecord{.step = r.step, .pairIndex = r.pairIndex, .turntableDeg = r.turntableDeg,
                     .exposureUs = r.exposureUs, .dark = r.dark != 0, .cameraFrameId = r.cameraFrameId,
                     .rigTimeS = r.rigTimeS};
}
inline StepRow toRow(const StepRecord& r) {
  return StepRow{r.step, r.pairIndex, r.turntableDeg, r.firstFrame, r.frameCount,
                 r.rigTimeStartS, r.rigTimeEndS, r.samples};
}
inline StepRecord fromRow(const StepRow& r) {
  return StepRecord{r.step, r.pairIndex, r.turntableDeg, r.firstFrame, r.frameCount,
                    r.rigTimeStartS, r.rigTimeEndS, r.samples};
}
inline StateRow toRow(const StateRecord& r) {
  StateRow row{};
  row.state = r.state;
  row.rigTimeS = r.rigTimeS;
  row.unixTimeS = r.unixTimeS;
  h5::copyFixed(r.reason, row.reason, kTextBytes);
  return row;
}
inline StateRecord fromRow(const StateRow& r) {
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
constexpr const char* kAudit = "/audit";

inline CheckRow toRow(const GeometricCheck& c) {
  return CheckRow{c.step, c.turntableDeg, static_cast<std::uint8_t>(c.kind), static_cast<std::uint8_t>(c.verdict),
                  c.measuredDeg, c.errorDeg, c.sigmaDeg, c.toleranceDeg, c.points, c.fitQuality, c.lateralOffsetPx,
                  c.depthOffsetMm, c.rigTimeS};
}
inline GeometricCheck fromRow(const CheckRow& r) {
  return GeometricCheck{r.step, r.turntableDeg, static_cast<GeometricCheck::Kind>(r.kind),
                        static_cast<GeometricCheck::Verdict>(r.verdict), r.measuredDeg, r.errorDeg, r.sigmaDeg,
                        r.toleranceDeg, r.points, r.fitQuality, r.lateralOffsetPx, r.depthOffsetMm, r.rigTimeS};
}
inline AuditRow toRow(const AuditRecord& r) {
  AuditRow row{};
  row.unixTimeS = r.unixTimeS;
  row.rigTimeS = r.rigTimeS;
  h5::copyFixed(r.tokenName, row.tokenName, kAuditNameBytes);
  h5::copyFixed(r.role, row.role, kAuditNameBytes);
  h5::copyFixed(r.peer, row.peer, kAuditNameBytes);
  h5::copyFixed(r.action, row.action, kAuditNameBytes);
  h5::copyFixed(r.detail, row.detail, kTextBytes);
  return row;
}
inline AuditRecord fromRow(const AuditRow& r) {
  return AuditRecord{r.unixTimeS, r.rigTimeS, h5::fromFixed(r.tokenName, kAuditNameBytes), h5::fromFixed(r.role, kAuditNameBytes),
                     h5::fromFixed(r.peer, kAuditNameBytes), h5::fromFixed(r.action, kAuditNameBytes),
                     h5::fromFixed(r.detail, kTextBytes)};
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
inline const std::array<FrameAttribute, 5> kFrameAttributeSet{{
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

/// hdf5-blosc's registered filter id (blosc_filter.h FILTER_BLOSC).
constexpr H5Z_filter_t kBloscFilter = 32001;

/// Fails unless the blosc filter is registered or its plugin can be loaded (H5Zfilter_avail
/// tries the plugin path, by default /usr/lib/x86_64-linux-gnu/hdf5/serial/plugins on Debian).
void requireBlosc(const Context& ctx);

inline void readSlab(const Context& ctx, hid_t dset, const char* name, hid_t memType, const std::vector<hsize_t>& start,
                     const std::vector<hsize_t>& count, void* data) {
  Id fileSpace = ctx.own(H5Dget_space(dset), H5Sclose, op("reading", name));
  ctx.check(H5Sselect_hyperslab(fileSpace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            op("reading", name));
  Id memSpace = h5::dataspace(ctx, count);
  ctx.check(H5Dread(dset, memType, memSpace.get(), fileSpace.get(), H5P_DEFAULT, data), op("reading", name));
}

// ---- the layout -----------------------------------------------------------------------------

inline std::size_t binCount(int n) {
  const auto N = static_cast<std::size_t>(n);
  return N * N * N;
}

/// Pair `pair`'s row of a /table dataset: (P, B) in format 1, (P, N, N, N) in format 2.
inline std::pair<std::vector<hsize_t>, std::vector<hsize_t>> tableRow(std::size_t rank, std::size_t pair, int n) {
  const auto N = static_cast<hsize_t>(n);
  if (rank == 2) return {{static_cast<hsize_t>(pair), 0}, {1, N * N * N}};
  return {{static_cast<hsize_t>(pair), 0, 0, 0}, {1, N, N, N}};
}

/// Creates every group, dataset and attribute of a new session file (before SWMR writing starts).
void writeLayout(const Context& ctx, hid_t file, const SessionMetadata& m, const CreateOptions& options,
                 const Types& types);
/// Reads the metadata back and checks the file is a brrdf session of a supported format_version.
SessionMetadata readMetadata(const Context& ctx, hid_t file, const Types& types, int& formatVersion);

/// Handles of every dataset that changes during a session.
struct Datasets {
  Id pixels, index, steps, states, decisions, notices;
  Id tableMean, tableVariance, tableCount, tableState;
  Id pcaMean, pcaBasis, pcaEigenvalues, pcaSelected;
  std::array<Id, kFrameAttributeSet.size()> frameAttributes;  ///< empty Ids in format 1 files
  Id checks;                                                   ///< empty in format 1 files
  Id audit;                                                    ///< empty in files written before it

  void open(const Context& ctx, hid_t file) {
    if (H5Lexists(file, kChecks, H5P_DEFAULT) > 0) checks = openDataset(ctx, file, kChecks);
    if (H5Lexists(file, kAudit, H5P_DEFAULT) > 0) audit = openDataset(ctx, file, kAudit);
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
    audit.reset();
  }
};

/// The memory types a file of `formatVersion` is read and written with where the formats differ.
struct VersionTypes {
  hid_t state;      ///< /states rows
  hid_t binState;   ///< /table/state values
};
inline VersionTypes versionTypes(const Types& t, int formatVersion) {
  if (formatVersion == 1) return {t.stateV1.mem.get(), H5T_NATIVE_UINT8};
  return {t.state.mem.get(), t.binState.get()};
}

/// Fills the per-frame attributes of records[k] = frame first + k from /frames/attributes. Rows a
/// SWMR reader does not see yet (the writer appends them after /frames/index) and format 1
/// files leave the records' "unknown" values.
inline void readFrameAttributes(const Context& ctx, const Datasets& ds, hsize_t first, std::span<FrameRecord> records) {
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

/// File access properties of every open and create: the latest format (SWMR needs it).
Id fileAccess(const Context& ctx);

}  // namespace brrdf::store::detail
