// session_process.hpp — what every session writer and reader of this process shares, private to
// brrdf::store: the HDF5 lock and the files open for write.
//
// Debian's libhdf5 is the serial, non-thread-safe build: every HDF5 call in this module runs
// under g_hdf5 (one process-wide mutex). Public entry points take the lock; helpers assume it.
#pragma once

#include <filesystem>
#include <mutex>
#include <set>
#include <string>
#include <system_error>

namespace brrdf::store::detail {

/// h5::hdf5Mutex() (session_layout.cpp) hands it to the calibration file too.
inline std::mutex g_hdf5;

/// Files a SessionWriter of this process holds open (guarded by g_hdf5). HDF5 shares one file
/// and one dataset object between every handle of a process, and H5Drefresh re-opens that
/// shared object: a reader refreshing a dataset the writer (or another reader) also holds
/// corrupts the other's view (HDF5 1.10.8: a later read of frame 10 returned frame 0). So a
/// reader opens its datasets per call, and refreshes only when no writer of this process has
/// the file — then the shared object already is the writer's current one.
inline std::multiset<std::string> g_openForWrite;

inline std::string canonicalKey(const std::filesystem::path& file) {
  std::error_code ec;
  const std::filesystem::path c = std::filesystem::weakly_canonical(file, ec);
  return ec ? file.string() : c.string();
}

}  // namespace brrdf::store::detail
