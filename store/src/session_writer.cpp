// session_writer.cpp — SessionWriter: creating a session file, then appending to it and flushing
// every append (SWMR write).
#include "brrdf/store/session_file.hpp"

#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "session_writer_impl.hpp"

namespace brrdf::store {

using namespace detail;

namespace {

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

/// Writes `data` into the hyperslab [start, start + count) of `dset`.
void writeSlab(const Context& ctx, hid_t dset, const char* name, hid_t memType, const std::vector<hsize_t>& start,
               const std::vector<hsize_t>& count, const void* data, std::string_view verb) {
  Id fileSpace = ctx.own(H5Dget_space(dset), H5Sclose, op(verb, name));
  ctx.check(H5Sselect_hyperslab(fileSpace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            op(verb, name));
  Id memSpace = h5::dataspace(ctx, count);
  ctx.check(H5Dwrite(dset, memType, memSpace.get(), fileSpace.get(), H5P_DEFAULT, data), op(verb, name));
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

}  // namespace

void detail::truncateFrames(const Context& ctx, Datasets& ds, hsize_t frames, std::string_view why) {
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

// ---- SessionWriter ----------------------------------------------------------------------------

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

void SessionWriter::appendAudit(const AuditRecord& record) {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  if (!s.ds.audit.valid()) return;
  const AuditRow row = toRow(record);
  appendRows(s.ctx, s.ds.audit.get(), kAudit, s.types.audit.mem.get(), 1, &row);
  s.flushFile("appending to /audit");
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

}  // namespace brrdf::store
