// session_writer_impl.hpp — SessionWriter's state, private to brrdf::store: shared by the writer
// (session_writer.cpp) and by resume and salvage (session_salvage.cpp), which build one from a
// file a dead writer left.
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "brrdf/store/session_file.hpp"
#include "h5_util.hpp"
#include "session_layout.hpp"
#include "session_process.hpp"

namespace brrdf::store {

struct SessionWriter::Impl {
  std::filesystem::path path;
  std::string key;  // in g_openForWrite while the file is open
  h5::Context ctx;
  h5::Id file;  // declared before the datasets: destroyed after them
  detail::Types types;
  detail::Datasets ds;
  SessionSummary summary;
  std::size_t pixelsPerFrame = 0;
  std::size_t pairs = 0;
  std::size_t bins = 0;
  std::string salvageNote;  // set when resume() had to rebuild the file
  std::uint64_t framesDroppedOnResume = 0;  // written after the last completed step, dropped by resume()
  detail::VersionTypes vt{};  // by the file's format version (a resumed format 1 file stays format 1)

  ~Impl() {
    ds.close();
    types = detail::Types{};
    file.reset();
    if (!key.empty()) detail::g_openForWrite.erase(detail::g_openForWrite.find(key));
  }

  void startSwmr() {
    key = detail::canonicalKey(path);
    detail::g_openForWrite.insert(key);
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
    bins = detail::binCount(m.tableResolution);
  }
};

namespace detail {

/// Cuts /frames/pixels, /frames/index and every per-frame attribute back to `frames` rows.
void truncateFrames(const Context& ctx, Datasets& ds, hsize_t frames, std::string_view why);

}  // namespace detail

}  // namespace brrdf::store
