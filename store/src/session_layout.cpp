// session_layout.cpp — the session file's layout on the HDF5 C API: its types, creating a new
// file's groups, datasets and attributes, and reading its metadata back (session_layout.hpp).
#include "session_layout.hpp"

#include <hdf5_hl.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>
#include <initializer_list>
#include <mutex>

#include "session_process.hpp"

namespace brrdf::store {

std::mutex& h5::hdf5Mutex() { return detail::g_hdf5; }

void h5::initHdf5Once() {
  static const bool done = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
}

namespace detail {

// ---- types ------------------------------------------------------------------------------------

namespace {

struct Field {
  const char* name;
  std::size_t offset;
  hid_t memType;
  hid_t fileType;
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

}  // namespace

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
  Id auditName = h5::fixedString(ctx, kAuditNameBytes);
  t.audit = makeCompound(ctx, sizeof(AuditRow),
                         {{"unix_time_s", offsetof(AuditRow, unixTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"rig_time_s", offsetof(AuditRow, rigTimeS), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE},
                          {"token_name", offsetof(AuditRow, tokenName), auditName.get(), auditName.get()},
                          {"role", offsetof(AuditRow, role), auditName.get(), auditName.get()},
                          {"peer", offsetof(AuditRow, peer), auditName.get(), auditName.get()},
                          {"action", offsetof(AuditRow, action), auditName.get(), auditName.get()},
                          {"detail", offsetof(AuditRow, detail), t.text.get(), t.text.get()}});
  t.device = makeCompound(ctx, sizeof(DeviceRow),
                          {{"role", offsetof(DeviceRow, role), deviceText.get(), deviceText.get()},
                           {"model", offsetof(DeviceRow, model), deviceText.get(), deviceText.get()},
                           {"serial", offsetof(DeviceRow, serial), deviceText.get(), deviceText.get()},
                           {"firmware", offsetof(DeviceRow, firmware), deviceText.get(), deviceText.get()},
                           {"uri", offsetof(DeviceRow, uri), deviceText.get(), deviceText.get()}});
  return t;
}

// ---- creating the layout ----------------------------------------------------------------------

namespace {

struct ChunkedSpec {
  std::vector<hsize_t> dims, maxDims, chunk;
  bool fletcher32 = false;
  FrameCompression compression = FrameCompression::kNone;
};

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

}  // namespace

void requireBlosc(const Context& ctx) {
  if (H5Zfilter_avail(kBloscFilter) > 0) return;
  ctx.reject("creating: frame compression \"blosc\" needs the HDF5 blosc filter plugin (filter id 32001, "
             "libH5Zblosc.so; Debian package hdf5-filter-plugin-blosc-serial), which HDF5 could not load "
             "(plugin path: HDF5_PLUGIN_PATH or the library default)");
}

void writeLayout(const Context& ctx, hid_t file, const SessionMetadata& m, const CreateOptions& options,
                 const Types& types) {
  const auto P = static_cast<hsize_t>(m.excitationNm.size());
  const auto N = static_cast<hsize_t>(m.tableResolution);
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

  {
    Id audit = makeChunked(ctx, file, kAudit, types.audit.file.get(), {{0}, {unlimited}, {kRecordChunk}, false});
    describe(ctx, audit.get(),
             "Every state-changing API call brrdfd took for this session (create, start, pause, resume, cancel): when, the "
             "caller's token name and role ([auth]; empty name when brrdfd has no [auth]), its address, the call, and the "
             "reason given.");
    writeStringAttr(ctx, audit.get(), "field_units", "unix_time_s: s since 1970-01-01T00:00:00Z; rig_time_s: s");
  }

  // Not compressed: the engine rewrites a pair's slab after every step of it, and a rewritten
  // compressed chunk of another size gets new space the file never gets back (~0.4 GB per
  // paper-length file when these were deflated, for a table of 72 MB raw that deflate shrank
  // by ~1.3×). An unfiltered chunk is rewritten in place; a pair never written takes no space.
  const ChunkedSpec table{{P, N, N, N}, {P, N, N, N}, {1, N, N, N}, false, FrameCompression::kNone};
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

// ---- reading it -------------------------------------------------------------------------------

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

Id fileAccess(const Context& ctx) {
  Id fapl = ctx.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "creating file access properties");
  ctx.check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST),
            "setting library version bounds");
  return fapl;
}

}  // namespace detail

std::string_view frameCompressionName(FrameCompression c) {
  switch (c) {
    case FrameCompression::kNone: return "none";
    case FrameCompression::kGzip: return "gzip";
    case FrameCompression::kBlosc: return "blosc";
  }
  return "unknown";
}

}  // namespace brrdf::store
