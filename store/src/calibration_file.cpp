// calibration_file.cpp — write and read a radiometric calibration (HDF5, no SWMR: written once).
#include "brrdf/store/calibration_file.hpp"

#include <hdf5.h>

#include <limits>
#include <sstream>
#include <system_error>

#include "h5_util.hpp"

namespace brrdf::store {
namespace {

using namespace h5;

constexpr const char* kFormat = "brrdf-calibration";
constexpr int kFormatVersion = 2;  // 2: /crosstalk over every pair (/crosstalk_inputs)

std::vector<double> readDoubles(const Context& ctx, hid_t file, const char* name, std::vector<hsize_t>& dims) {
  Id dset = openDataset(ctx, file, name);
  dims = extent(ctx, dset.get(), name);
  return readRows<double>(ctx, dset.get(), name, H5T_NATIVE_DOUBLE);
}

std::string devicesText(const std::vector<DeviceRecord>& devices) {
  std::string out;
  for (const DeviceRecord& d : devices) out += d.role + "\t" + d.model + "\t" + d.serial + "\t" + d.firmware + "\n";
  return out;
}

std::vector<DeviceRecord> devicesFrom(const std::string& text) {
  std::vector<DeviceRecord> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::size_t start = 0;
    for (std::size_t tab; (tab = line.find('\t', start)) != std::string::npos; start = tab + 1) f.push_back(line.substr(start, tab - start));
    f.push_back(line.substr(start));
    f.resize(4);
    out.push_back(DeviceRecord{f[0], f[1], f[2], f[3], ""});
  }
  return out;
}

}  // namespace

void writeCalibrationFile(const std::filesystem::path& file, const CalibrationRecord& r) {
  std::lock_guard lock(hdf5Mutex());
  initHdf5Once();
  const Context ctx{file.string()};
  const std::size_t P = r.excitationNm.size(), J = r.diagonalNm.size();
  const std::size_t C = r.crosstalkInputs.empty() ? J : r.crosstalkInputs.size();
  if (r.emissionNm.size() != P || r.scale.size() != P || r.scaleVariance.size() != P || r.crosstalk.size() != P * C || P == 0)
    ctx.reject("writing a calibration: " + std::to_string(P) + " pairs, " + std::to_string(r.scale.size()) + " scales, " +
               std::to_string(r.crosstalk.size()) + " crosstalk entries for " + std::to_string(C) + " inputs");
  for (const std::int64_t q : r.crosstalkInputs)
    if (q < 0 || static_cast<std::size_t>(q) >= P)
      ctx.reject("writing a calibration: crosstalk input " + std::to_string(q) + " is not a pair row (0…" + std::to_string(P - 1) + ")");
  const std::filesystem::path tmp = file.string() + ".part";
  {
    Id h = ctx.own(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, "creating");
    const hid_t f = h.get();
    writeStringAttr(ctx, f, "format", kFormat);
    writeIntAttr(ctx, f, "format_version", kFormatVersion);
    writeStringAttr(ctx, f, "created_utc", r.createdUtc);
    writeStringAttr(ctx, f, "session_id", r.sessionId);
    writeStringAttr(ctx, f, "target_name", r.targetName);
    writeStringAttr(ctx, f, "software_version", r.softwareVersion);
    writeStringAttr(ctx, f, "rig_config_sha256", r.rigConfigSha256);
    writeDoubleAttr(ctx, f, "leakage", r.leakage);
    writeDoubleAttr(ctx, f, "nominal_leakage", r.nominalLeakage);
    writeDoubleAttr(ctx, f, "side_lobe_level", r.sideLobeLevel);
    writeDoubleAttr(ctx, f, "side_lobe_offset_fwhm", r.sideLobeOffsetFwhm);
    writeDoubleAttr(ctx, f, "nominal_side_lobe_level", r.nominalSideLobeLevel);
    writeDoubleAttr(ctx, f, "crosstalk_residual_sigma", r.crosstalkResidualSigma);
    writeIntAttr(ctx, f, "crosstalk_pairs_used", static_cast<std::int64_t>(r.crosstalkPairsUsed));
    std::vector<double> pairs;
    for (std::size_t p = 0; p < P; ++p) pairs.push_back(r.excitationNm[p]), pairs.push_back(r.emissionNm[p]);
    Id d = makeFixed(ctx, f, "/pairs", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P, 2}, pairs.data());
    describe(ctx, d.get(), "The calibrated pairs [excitation_nm, emission_nm].", "nm");
    d = makeFixed(ctx, f, "/scale", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P}, r.scale.data());
    describe(ctx, d.get(), "s per pair: the table entry (rate over the geometric factor) a 1 sr^-1 entry gives.", "DN s^-1 sr");
    d = makeFixed(ctx, f, "/scale_variance", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P}, r.scaleVariance.data());
    describe(ctx, d.get(), "Variance of s from the reference's noise.", "(DN s^-1 sr)^2");
    d = makeFixed(ctx, f, "/diagonal_nm", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {J}, r.diagonalNm.data());
    describe(ctx, d.get(), "The diagonal wavelengths the crosstalk correction reads.", "nm");
    if (!r.crosstalkInputs.empty()) {
      d = makeFixed(ctx, f, "/crosstalk_inputs", H5T_STD_I64LE, H5T_NATIVE_INT64, {C}, r.crosstalkInputs.data());
      describe(ctx, d.get(), "The row of /pairs each column of /crosstalk reads.", "1");
    }
    d = makeFixed(ctx, f, "/crosstalk", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {P, C}, r.crosstalk.data());
    describe(ctx, d.get(),
             "f[p] -= sum_c crosstalk[p, c] * f[crosstalk_inputs[c]]: the reflected light the filters leak into pair p, "
             "from the joint solve for reflectance and fluorescence.",
             "1");
    std::vector<double> rho;
    for (const auto& [nm, v] : r.targetReflectance) rho.push_back(nm), rho.push_back(v);
    d = makeFixed(ctx, f, "/target_reflectance", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {r.targetReflectance.size(), 2}, rho.data());
    describe(ctx, d.get(), "The calibration target's certified reflectance [nm, rho].", "nm, 1");
    const std::size_t pixels = static_cast<std::size_t>(r.flatWidthPx) * static_cast<std::size_t>(std::max(r.flatHeightPx, 0));
    const std::vector<hsize_t> image{static_cast<hsize_t>(r.flatHeightPx), static_cast<hsize_t>(r.flatWidthPx)};
    if (!r.flatField.empty()) {
      if (r.flatField.size() != pixels || r.darkOffsetDn.size() != pixels || r.darkRateDnPerS.size() != pixels)
        ctx.reject("writing a calibration: flat field and dark maps must each hold " + std::to_string(r.flatWidthPx) + " × " +
                   std::to_string(r.flatHeightPx) + " values");
      d = makeFixed(ctx, f, "/flat_field", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, image, r.flatField.data());
      describe(ctx, d.get(),
               "The camera's relative response per pixel (PRNU, vignetting), from the target's images: mean 1 over the pixels "
               "measured, 1 elsewhere. A session divides each pixel's rate by it.",
               "1");
      writeIntAttr(ctx, d.get(), "pixels", static_cast<std::int64_t>(r.flatPixels));
      writeDoubleAttr(ctx, d.get(), "rms", r.flatRms);
      d = makeFixed(ctx, f, "/dark_offset_dn", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, image, r.darkOffsetDn.data());
      describe(ctx, d.get(), "Dark model: the dark frame at zero exposure, per pixel (black level and bias pattern).", "DN");
      d = makeFixed(ctx, f, "/dark_rate_dn_per_s", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, image, r.darkRateDnPerS.data());
      describe(ctx, d.get(), "Dark model: the dark signal's growth with exposure, per pixel (dark current, hot pixels).", "DN/s");
    }
    if (r.lightPosition) {
      const LightPositionRecord& l = *r.lightPosition;
      Id g = makeGroup(ctx, f, "/light_position");
      writeStringAttr(ctx, g.get(), "description",
                      "Where the calibration's images put the light (the terminator fit per image, combined over the angles), "
                      "against the rig config's [geometry] light_elevation_deg and light_distance_mm. cap_deg = asin(r / distance): "
                      "its error is the largest error in the incident direction the distance makes on the sphere.");
      writeStringAttr(ctx, g.get(), "units", "elevation, cap, tolerance: deg; distance: mm; images, angles: 1");
      writeIntAttr(ctx, g.get(), "images", static_cast<std::int64_t>(l.images));
      writeIntAttr(ctx, g.get(), "angles", static_cast<std::int64_t>(l.angles));
      writeDoubleAttr(ctx, g.get(), "elevation_deg", l.elevationDeg);
      writeDoubleAttr(ctx, g.get(), "elevation_sigma_deg", l.elevationSigmaDeg);
      writeDoubleAttr(ctx, g.get(), "distance_mm", l.distanceMm);
      writeDoubleAttr(ctx, g.get(), "distance_sigma_mm", l.distanceSigmaMm);
      writeDoubleAttr(ctx, g.get(), "cap_deg", l.capDeg);
      writeDoubleAttr(ctx, g.get(), "cap_sigma_deg", l.capSigmaDeg);
      writeDoubleAttr(ctx, g.get(), "configured_elevation_deg", l.configuredElevationDeg);
      writeDoubleAttr(ctx, g.get(), "configured_distance_mm", l.configuredDistanceMm);
      writeDoubleAttr(ctx, g.get(), "tolerance_deg", l.toleranceDeg);
      writeStringAttr(ctx, g.get(), "elevation_verdict", l.elevationVerdict);
      writeStringAttr(ctx, g.get(), "distance_verdict", l.distanceVerdict);
    }
    Id s = makeScalarString(ctx, f, "/devices", devicesText(r.devices));
    describe(ctx, s.get(), "The devices of the calibration session: role, model, serial, firmware (tab-separated lines).");
    ctx.check(H5Fflush(f, H5F_SCOPE_GLOBAL), "flushing");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) ctx.reject("renaming " + tmp.string() + " into place: " + ec.message());
}

namespace {

/// Everything of an open calibration file (under the HDF5 lock).
CalibrationRecord readOpen(const Context& ctx, hid_t f) {
  if (H5Aexists(f, "format") <= 0 || readStringAttr(ctx, f, "format") != kFormat)
    ctx.reject("not a calibration file (no format \"brrdf-calibration\" attribute)");
  if (readIntAttr(ctx, f, "format_version") > kFormatVersion)
    ctx.reject("calibration format version " + std::to_string(readIntAttr(ctx, f, "format_version")) + " is newer than this software reads");
  CalibrationRecord r;
  r.createdUtc = readStringAttr(ctx, f, "created_utc");
  r.sessionId = readStringAttr(ctx, f, "session_id");
  r.targetName = readStringAttr(ctx, f, "target_name");
  r.softwareVersion = readStringAttr(ctx, f, "software_version");
  r.rigConfigSha256 = readStringAttr(ctx, f, "rig_config_sha256");
  r.leakage = readOptionalDoubleAttr(ctx, f, "leakage", 0.0);
  r.nominalLeakage = readOptionalDoubleAttr(ctx, f, "nominal_leakage", 0.0);
  r.sideLobeLevel = readOptionalDoubleAttr(ctx, f, "side_lobe_level", 0.0);
  r.sideLobeOffsetFwhm = readOptionalDoubleAttr(ctx, f, "side_lobe_offset_fwhm", 0.0);
  r.nominalSideLobeLevel = readOptionalDoubleAttr(ctx, f, "nominal_side_lobe_level", 0.0);
  r.crosstalkResidualSigma = readOptionalDoubleAttr(ctx, f, "crosstalk_residual_sigma", 0.0);
  r.crosstalkPairsUsed = static_cast<std::uint64_t>(readIntAttr(ctx, f, "crosstalk_pairs_used"));
  std::vector<hsize_t> dims;
  const std::vector<double> pairs = readDoubles(ctx, f, "/pairs", dims);
  if (dims.size() != 2 || dims[1] != 2) ctx.reject("/pairs must be (P, 2)");
  for (std::size_t p = 0; p < dims[0]; ++p) r.excitationNm.push_back(pairs[2 * p]), r.emissionNm.push_back(pairs[2 * p + 1]);
  const std::size_t P = r.excitationNm.size();
  r.scale = readDoubles(ctx, f, "/scale", dims);
  r.scaleVariance = readDoubles(ctx, f, "/scale_variance", dims);
  r.diagonalNm = readDoubles(ctx, f, "/diagonal_nm", dims);
  r.crosstalk = readDoubles(ctx, f, "/crosstalk", dims);
  if (H5Lexists(f, "/crosstalk_inputs", H5P_DEFAULT) > 0) {
    Id in = openDataset(ctx, f, "/crosstalk_inputs");
    r.crosstalkInputs = readRows<std::int64_t>(ctx, in.get(), "/crosstalk_inputs", H5T_NATIVE_INT64);
    for (const std::int64_t q : r.crosstalkInputs)
      if (q < 0 || static_cast<std::size_t>(q) >= P) ctx.reject("/crosstalk_inputs holds " + std::to_string(q) + ", not a pair row");
  }
  const std::size_t C = r.crosstalkInputs.empty() ? r.diagonalNm.size() : r.crosstalkInputs.size();
  if (r.scale.size() != P || r.scaleVariance.size() != P || r.crosstalk.size() != P * C)
    ctx.reject("/scale, /scale_variance or /crosstalk does not match the " + std::to_string(P) + " pairs");
  const std::vector<double> rho = readDoubles(ctx, f, "/target_reflectance", dims);
  for (std::size_t k = 0; k + 1 < rho.size(); k += 2) r.targetReflectance.emplace_back(rho[k], rho[k + 1]);
  r.devices = devicesFrom(readScalarString(ctx, f, "/devices"));
  if (H5Lexists(f, "/light_position", H5P_DEFAULT) > 0) {
    Id g = ctx.own(H5Gopen2(f, "/light_position", H5P_DEFAULT), H5Gclose, "opening /light_position");
    LightPositionRecord l;
    l.images = static_cast<std::uint64_t>(readIntAttr(ctx, g.get(), "images"));
    l.angles = static_cast<std::uint64_t>(readIntAttr(ctx, g.get(), "angles"));
    const double nan = std::numeric_limits<double>::quiet_NaN();
    l.elevationDeg = readOptionalDoubleAttr(ctx, g.get(), "elevation_deg", nan);
    l.elevationSigmaDeg = readOptionalDoubleAttr(ctx, g.get(), "elevation_sigma_deg", nan);
    l.distanceMm = readOptionalDoubleAttr(ctx, g.get(), "distance_mm", nan);
    l.distanceSigmaMm = readOptionalDoubleAttr(ctx, g.get(), "distance_sigma_mm", nan);
    l.capDeg = readOptionalDoubleAttr(ctx, g.get(), "cap_deg", nan);
    l.capSigmaDeg = readOptionalDoubleAttr(ctx, g.get(), "cap_sigma_deg", nan);
    l.configuredElevationDeg = readOptionalDoubleAttr(ctx, g.get(), "configured_elevation_deg", nan);
    l.configuredDistanceMm = readOptionalDoubleAttr(ctx, g.get(), "configured_distance_mm", nan);
    l.toleranceDeg = readOptionalDoubleAttr(ctx, g.get(), "tolerance_deg", nan);
    l.elevationVerdict = readStringAttr(ctx, g.get(), "elevation_verdict");
    l.distanceVerdict = readStringAttr(ctx, g.get(), "distance_verdict");
    r.lightPosition = l;
  }
  if (H5Lexists(f, "/flat_field", H5P_DEFAULT) > 0) {
    const auto readImage = [&](const char* name) {
      Id dset = openDataset(ctx, f, name);
      dims = extent(ctx, dset.get(), name);
      if (dims.size() != 2) ctx.reject(std::string(name) + " must be (H, W)");
      return readRows<float>(ctx, dset.get(), name, H5T_NATIVE_FLOAT);
    };
    r.flatField = readImage("/flat_field");
    r.flatHeightPx = static_cast<int>(dims[0]);
    r.flatWidthPx = static_cast<int>(dims[1]);
    Id flat = openDataset(ctx, f, "/flat_field");
    r.flatPixels = static_cast<std::uint64_t>(readIntAttr(ctx, flat.get(), "pixels"));
    r.flatRms = readOptionalDoubleAttr(ctx, flat.get(), "rms", 0.0);
    r.darkOffsetDn = readImage("/dark_offset_dn");
    r.darkRateDnPerS = readImage("/dark_rate_dn_per_s");
    if (r.darkOffsetDn.size() != r.flatField.size() || r.darkRateDnPerS.size() != r.flatField.size())
      ctx.reject("/dark_offset_dn or /dark_rate_dn_per_s is not the size of /flat_field");
  }
  return r;
}

}  // namespace

CalibrationRecord readCalibrationFile(const std::filesystem::path& file) {
  std::lock_guard lock(hdf5Mutex());
  initHdf5Once();
  const Context ctx{file.string()};
  if (!std::filesystem::exists(file)) ctx.reject("no such calibration file");
  Id h = ctx.own(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "opening");
  return readOpen(ctx, h.get());
}

CalibrationRecord readCalibrationImage(std::span<const std::uint8_t> bytes, const std::string& name) {
  std::lock_guard lock(hdf5Mutex());
  initHdf5Once();
  const Context ctx{name};
  if (bytes.empty()) ctx.reject("the calibration copy is empty");
  // The in-memory ("core") driver opens the bytes as a file; HDF5 copies them.
  Id fapl = ctx.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "opening the copy");
  ctx.check(H5Pset_fapl_core(fapl.get(), 1 << 16, 0), "opening the copy");
  ctx.check(H5Pset_file_image(fapl.get(), const_cast<std::uint8_t*>(bytes.data()), bytes.size()), "opening the copy");
  Id h = ctx.own(H5Fopen(name.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose, "opening the copy");
  return readOpen(ctx, h.get());
}

}  // namespace brrdf::store
