// session_salvage.cpp — SessionWriter::resume: re-opening a file a dead writer left (clearing its
// SWMR status flags, dropping the frames of the step it did not complete), and salvaging what
// still reads back when the file's structure is damaged.
#include "brrdf/store/session_file.hpp"

#include <hdf5.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

#include "session_writer_impl.hpp"

extern char** environ;

namespace brrdf::store {

using namespace detail;

namespace {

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
      for (const AuditRecord& a : reader.audit()) out.appendAudit(a);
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

std::uint64_t SessionWriter::framesDroppedOnResume() const { return impl_->framesDroppedOnResume; }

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
    impl->framesDroppedOnResume = std::max(pixelDims[0], indexDims[0]) - end;
  }
  impl->startSwmr();
  return SessionWriter(std::move(impl));
}

}  // namespace brrdf::store
