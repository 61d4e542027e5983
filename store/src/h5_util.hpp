// h5_util.hpp — small RAII and error helpers over the HDF5 C API, private to brrdf::store.
// Every function here must be called with the module's HDF5 mutex held (see session_file.cpp).
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <cstring>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "brrdf/store/session_file.hpp"

namespace brrdf::store::h5 {

/// Owns one HDF5 identifier and closes it with the matching H5?close.
class Id {
public:
  using Closer = herr_t (*)(hid_t);
  Id() = default;
  Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Id(Id&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)), closer_(other.closer_) {}
  Id& operator=(Id&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
      closer_ = other.closer_;
    }
    return *this;
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() { reset(); }

  void reset() noexcept {
    if (id_ >= 0 && closer_ != nullptr) closer_(id_);
    id_ = H5I_INVALID_HID;
  }
  [[nodiscard]] hid_t get() const noexcept { return id_; }
  [[nodiscard]] bool valid() const noexcept { return id_ >= 0; }

private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

/// The innermost (most specific) message of the current HDF5 error stack, or "" if none.
inline std::string innermostError() {
  std::string message;
  auto walker = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    if (n == 0 && err != nullptr) {
      auto* out = static_cast<std::string*>(data);
      if (err->func_name != nullptr) *out = std::string(err->func_name) + "(): ";
      if (err->desc != nullptr) *out += err->desc;
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walker, &message);
  return message;
}

/// Names the file and the operation in every error.
struct Context {
  std::string path;

  [[noreturn]] void fail(std::string_view what) const {
    std::string message = path + ": " + std::string(what);
    const std::string inner = innermostError();
    message += ": " + (inner.empty() ? std::string("HDF5 call failed") : inner);
    H5Eclear2(H5E_DEFAULT);
    throw StoreError(message);
  }
  /// An error that is ours (bad argument, inconsistent file), not HDF5's.
  [[noreturn]] void reject(std::string_view what) const {
    throw StoreError(path + ": " + std::string(what));
  }
  Id own(hid_t id, Id::Closer closer, std::string_view what) const {
    if (id < 0) fail(what);
    return Id(id, closer);
  }
  void check(herr_t status, std::string_view what) const {
    if (status < 0) fail(what);
  }
};

inline Id dataspace(const Context& ctx, const std::vector<hsize_t>& dims,
                    const std::vector<hsize_t>& maxDims = {}) {
  if (dims.empty()) return ctx.own(H5Screate(H5S_SCALAR), H5Sclose, "creating a dataspace");
  return ctx.own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(),
                                  maxDims.empty() ? nullptr : maxDims.data()),
                 H5Sclose, "creating a dataspace");
}

/// A fixed-length, null-padded UTF-8 string type of `size` bytes.
inline Id fixedString(const Context& ctx, std::size_t size) {
  Id type = ctx.own(H5Tcopy(H5T_C_S1), H5Tclose, "creating a string type");
  ctx.check(H5Tset_size(type.get(), size == 0 ? 1 : size), "sizing a string type");
  ctx.check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "padding a string type");
  ctx.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "setting a string charset");
  return type;
}

/// Copies `text` into `out` (size bytes, zero-filled), cut to at most size − 1 bytes on a UTF-8
/// code point boundary.
inline void copyFixed(std::string_view text, char* out, std::size_t size) {
  std::memset(out, 0, size);
  std::size_t n = text.size();
  if (n > size - 1) {
    n = size - 1;
    while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0U) == 0x80U) --n;
  }
  std::memcpy(out, text.data(), n);
}

inline std::string fromFixed(const char* data, std::size_t size) {
  std::size_t n = 0;
  while (n < size && data[n] != '\0') ++n;
  return std::string(data, n);
}

}  // namespace brrdf::store::h5
