// session_reader.cpp — SessionReader: reading a session file, also while a writer appends to it
// (SWMR read).
#include "brrdf/store/session_file.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "h5_util.hpp"
#include "session_layout.hpp"
#include "session_process.hpp"

namespace brrdf::store {

using namespace detail;

namespace {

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

}  // namespace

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

std::vector<AuditRecord> SessionReader::audit() {
  std::lock_guard lock(g_hdf5);
  Impl& s = *impl_;
  const Impl::CallScope scope(s);
  std::vector<AuditRecord> out;
  if (!s.ds.audit.valid()) return out;
  s.refresh(s.ds.audit, kAudit);
  for (const AuditRow& r : readRows<AuditRow>(s.ctx, s.ds.audit.get(), kAudit, s.types.audit.mem.get())) out.push_back(fromRow(r));
  return out;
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

}  // namespace brrdf::store
