// h5_util.hpp — small RAII and error helpers over the HDF5 C API, private to brrdf::store.
// Every function here must be called with the module's HDF5 mutex held (see session_process.hpp).
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <cstring>
#include <mutex>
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

// ---- attributes and small datasets (shared by the session and the calibration file) -----------

/// The one process-wide lock every HDF5 call of brrdf::store holds (session_process.hpp: g_hdf5).
std::mutex& hdf5Mutex();
/// Turns HDF5's own error printing off (errors become StoreError); call under hdf5Mutex().
void initHdf5Once();

inline std::string op(std::string_view verb, std::string_view dataset) {
  return std::string(verb) + " " + std::string(dataset);
}


inline void writeStringAttr(const Context& ctx, hid_t obj, const char* name, std::string_view value) {
  Id type = fixedString(ctx, value.size());
  Id space = dataspace(ctx, {});
  Id attr = ctx.own(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    H5Aclose, op("creating attribute", name));
  std::string buf(value);
  if (buf.empty()) buf.push_back('\0');
  ctx.check(H5Awrite(attr.get(), type.get(), buf.data()), op("writing attribute", name));
}

inline void writeIntAttr(const Context& ctx, hid_t obj, const char* name, std::int64_t value) {
  Id space = dataspace(ctx, {});
  Id attr = ctx.own(H5Acreate2(obj, name, H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    H5Aclose, op("creating attribute", name));
  ctx.check(H5Awrite(attr.get(), H5T_NATIVE_INT64, &value), op("writing attribute", name));
}

inline void writeDoubleAttr(const Context& ctx, hid_t obj, const char* name, double value) {
  Id space = dataspace(ctx, {});
  Id attr = ctx.own(H5Acreate2(obj, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    H5Aclose, op("creating attribute", name));
  ctx.check(H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value), op("writing attribute", name));
}

/// An attribute added after format version 1 first shipped: files written before lack it.
inline double readOptionalDoubleAttr(const Context& ctx, hid_t obj, const char* name, double absent) {
  if (H5Aexists(obj, name) <= 0) return absent;
  Id attr = ctx.own(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose, op("opening attribute", name));
  double value = absent;
  ctx.check(H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value), op("reading attribute", name));
  return value;
}

inline std::string readStringAttr(const Context& ctx, hid_t obj, const char* name) {
  Id attr = ctx.own(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose, op("opening attribute", name));
  Id type = ctx.own(H5Aget_type(attr.get()), H5Tclose, op("reading attribute", name));
  if (H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) != 0)
    ctx.reject(op("attribute is not a fixed-length string:", name));
  const std::size_t size = H5Tget_size(type.get());
  std::vector<char> buf(size + 1, '\0');
  ctx.check(H5Aread(attr.get(), type.get(), buf.data()), op("reading attribute", name));
  return fromFixed(buf.data(), size);
}

inline std::int64_t readIntAttr(const Context& ctx, hid_t obj, const char* name) {
  Id attr = ctx.own(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose, op("opening attribute", name));
  std::int64_t value = 0;
  ctx.check(H5Aread(attr.get(), H5T_NATIVE_INT64, &value), op("reading attribute", name));
  return value;
}

inline void describe(const Context& ctx, hid_t dset, std::string_view description,
              std::string_view units = {}) {
  writeStringAttr(ctx, dset, "description", description);
  if (!units.empty()) writeStringAttr(ctx, dset, "units", units);
}

inline Id makeGroup(const Context& ctx, hid_t file, const char* name) {
  return ctx.own(H5Gcreate2(file, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                 op("creating group", name));
}

/// A fixed-shape contiguous dataset, written at once.
inline Id makeFixed(const Context& ctx, hid_t file, const char* name, hid_t fileType, hid_t memType,
             const std::vector<hsize_t>& dims, const void* data) {
  Id space = dataspace(ctx, dims);
  Id dset = ctx.own(H5Dcreate2(file, name, fileType, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                    H5Dclose, op("creating", name));
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  if (total > 0) ctx.check(H5Dwrite(dset.get(), memType, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), op("writing", name));
  return dset;
}

inline Id makeScalarString(const Context& ctx, hid_t file, const char* name, std::string_view value) {
  Id type = fixedString(ctx, value.size());
  std::string buf(value);
  if (buf.empty()) buf.push_back('\0');
  return makeFixed(ctx, file, name, type.get(), type.get(), {}, buf.data());
}

inline std::string readScalarString(const Context& ctx, hid_t file, const char* name) {
  Id dset = ctx.own(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose, op("opening", name));
  Id type = ctx.own(H5Dget_type(dset.get()), H5Tclose, op("reading", name));
  const std::size_t size = H5Tget_size(type.get());
  std::vector<char> buf(size + 1, '\0');
  ctx.check(H5Dread(dset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), op("reading", name));
  return fromFixed(buf.data(), size);
}

inline Id openDataset(const Context& ctx, hid_t file, const char* name) {
  return ctx.own(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose, op("opening", name));
}

inline std::vector<hsize_t> extent(const Context& ctx, hid_t dset, const char* name) {
  Id space = ctx.own(H5Dget_space(dset), H5Sclose, op("reading the extent of", name));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) ctx.fail(op("reading the extent of", name));
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0)
    ctx.fail(op("reading the extent of", name));
  return dims;
}

/// Reads a whole 1-D dataset of `T` rows.
template <typename T>
std::vector<T> readRows(const Context& ctx, hid_t dset, const char* name, hid_t memType) {
  const std::vector<hsize_t> dims = extent(ctx, dset, name);
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  std::vector<T> rows(static_cast<std::size_t>(total));
  if (total > 0)
    ctx.check(H5Dread(dset, memType, H5S_ALL, H5S_ALL, H5P_DEFAULT, rows.data()), op("reading", name));
  return rows;
}


}  // namespace brrdf::store::h5
