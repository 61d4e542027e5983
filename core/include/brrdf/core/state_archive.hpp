// state_archive.hpp — a run's in-memory state as bytes and back (the resume checkpoint,
// docs/file-format.md "Resume checkpoints"): StateWriter appends values to a byte buffer, StateReader
// reads them back in the same order, bounds-checked. No I/O: where the bytes go is the store's.
//
// A type takes part by a member `template <class Archive> void visitState(Archive& a)` that
// names its fields once — `a(count_, mean_, ...)` — for both directions (the writer only reads
// them; `if constexpr (Archive::kReading)` rebuilds what is derived after a read). Arithmetic
// types and enums, std::string, vectors (trivially copyable elements in one copy), maps, sets,
// pairs, optionals of default-constructible types and Eigen matrices are built in.
//
// The layout is the host's (little-endian x86-64 here, checked by the header's byte-order mark):
// a checkpoint is a cache of the session file, rebuilt from the frames when it cannot be read.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/error.hpp"

namespace brrdf {

class StateWriter;
class StateReader;

template <class T>
concept VisitsState = requires(T& t, StateWriter& w) { t.visitState(w); };

/// Element types a vector of which is copied as one block of bytes: arithmetic types, enums and
/// the plain structs that say so (no padding, so the bytes are the same for equal values).
template <class T>
inline constexpr bool kStateAsBytes = std::is_arithmetic_v<T> || std::is_enum_v<T>;

template <class T>
struct IsEigenDense : std::false_type {};
template <class Scalar, int R, int C, int O, int MR, int MC>
struct IsEigenDense<Eigen::Matrix<Scalar, R, C, O, MR, MC>> : std::true_type {};

class StateWriter {
public:
  static constexpr bool kReading = false;

  template <class... T>
  void operator()(const T&... values) {
    (put(values), ...);
  }
  [[nodiscard]] const std::vector<std::uint8_t>& bytes() const { return bytes_; }
  [[nodiscard]] std::vector<std::uint8_t> release() { return std::move(bytes_); }
  /// Raw bytes (a block the reader takes back with StateReader::raw).
  void raw(const void* data, std::size_t size) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    bytes_.insert(bytes_.end(), p, p + size);
  }

private:
  template <class T>
  void put(const T& v) {
    if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      put(static_cast<std::uint64_t>(v.size()));
      raw(v.data(), v.size());
    } else if constexpr (std::is_same_v<T, std::vector<bool>>) {
      put(static_cast<std::uint64_t>(v.size()));
      for (bool b : v) put(static_cast<std::uint8_t>(b));
    } else if constexpr (IsEigenDense<T>::value) {
      put(static_cast<std::int64_t>(v.rows())), put(static_cast<std::int64_t>(v.cols()));
      raw(v.data(), static_cast<std::size_t>(v.size()) * sizeof(typename T::Scalar));
    } else if constexpr (VisitsState<T>) {
      const_cast<T&>(v).visitState(*this);  // a writer only reads the fields it is shown
    } else {
      putContainer(v);
    }
  }
  template <class T>
  void putContainer(const std::vector<T>& v) {
    put(static_cast<std::uint64_t>(v.size()));
    if constexpr (kStateAsBytes<T>) raw(v.data(), v.size() * sizeof(T));
    else
      for (const T& e : v) put(e);
  }
  template <class K, class V>
  void putContainer(const std::map<K, V>& m) {
    put(static_cast<std::uint64_t>(m.size()));
    for (const auto& [k, v] : m) put(k), put(v);
  }
  template <class K>
  void putContainer(const std::set<K>& s) {
    put(static_cast<std::uint64_t>(s.size()));
    for (const K& k : s) put(k);
  }
  template <class A, class B>
  void putContainer(const std::pair<A, B>& p) {
    put(p.first), put(p.second);
  }
  template <class T>
  void putContainer(const std::optional<T>& o) {
    put(static_cast<std::uint8_t>(o.has_value()));
    if (o) put(*o);
  }

  std::vector<std::uint8_t> bytes_;
};

class StateReader {
public:
  static constexpr bool kReading = true;

  explicit StateReader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}

  template <class... T>
  void operator()(T&... values) {
    (get(values), ...);
  }
  [[nodiscard]] bool atEnd() const { return pos_ == bytes_.size(); }
  [[nodiscard]] std::size_t position() const { return pos_; }
  void raw(void* data, std::size_t size) {
    if (size > bytes_.size() - pos_)
      throw InvalidInput("checkpoint: truncated (" + std::to_string(size) + " bytes wanted at offset " + std::to_string(pos_) +
                         " of " + std::to_string(bytes_.size()) + ")");
    if (size > 0) std::memcpy(data, bytes_.data() + pos_, size);
    pos_ += size;
  }

private:
  /// A length read back, bounded by what is left (so a corrupt length cannot allocate terabytes).
  std::size_t length(std::size_t elementSize) {
    std::uint64_t n = 0;
    get(n);
    if (elementSize > 0 && n > (bytes_.size() - pos_) / elementSize)
      throw InvalidInput("checkpoint: a length of " + std::to_string(n) + " at offset " + std::to_string(pos_) +
                         " runs past its end");
    return static_cast<std::size_t>(n);
  }

  template <class T>
  void get(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      std::uint8_t b = 0;  // not memcpy'd into a bool: only 0 and 1 are values of one
      raw(&b, 1);
      if (b > 1) throw InvalidInput("checkpoint: a boolean of value " + std::to_string(b) + " at offset " + std::to_string(pos_ - 1));
      v = b != 0;
    } else if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      v.resize(length(1));
      raw(v.data(), v.size());
    } else if constexpr (std::is_same_v<T, std::vector<bool>>) {
      v.assign(length(1), false);
      for (std::size_t i = 0; i < v.size(); ++i) {
        std::uint8_t b = 0;
        get(b);
        v[i] = b != 0;
      }
    } else if constexpr (IsEigenDense<T>::value) {
      std::int64_t rows = 0, cols = 0;
      get(rows), get(cols);
      using Scalar = typename T::Scalar;
      if (rows < 0 || cols < 0 || (cols > 0 && static_cast<std::uint64_t>(rows) >
                                                   (bytes_.size() - pos_) / sizeof(Scalar) / static_cast<std::uint64_t>(cols)))
        throw InvalidInput("checkpoint: a " + std::to_string(rows) + "×" + std::to_string(cols) + " matrix at offset " +
                           std::to_string(pos_) + " runs past its end");
      if ((T::RowsAtCompileTime != Eigen::Dynamic && rows != T::RowsAtCompileTime) ||
          (T::ColsAtCompileTime != Eigen::Dynamic && cols != T::ColsAtCompileTime))
        throw InvalidInput("checkpoint: a " + std::to_string(rows) + "×" + std::to_string(cols) + " matrix at offset " +
                           std::to_string(pos_) + " where a vector of fixed shape belongs");
      v.resize(rows, cols);
      raw(v.data(), static_cast<std::size_t>(v.size()) * sizeof(Scalar));
    } else if constexpr (VisitsState<T>) {
      v.visitState(*this);
    } else {
      getContainer(v);
    }
  }
  template <class T>
  void getContainer(std::vector<T>& v) {
    if constexpr (kStateAsBytes<T>) {
      v.resize(length(sizeof(T)));
      raw(v.data(), v.size() * sizeof(T));
    } else {
      v.clear();
      v.resize(length(1));
      for (T& e : v) get(e);
    }
  }
  template <class K, class V>
  void getContainer(std::map<K, V>& m) {
    m.clear();
    const std::size_t n = length(1);
    for (std::size_t i = 0; i < n; ++i) {
      K k{};
      V v{};  // here, not in the map: a type may keep its default constructor for StateReader alone
      get(k), get(v);
      m.insert_or_assign(std::move(k), std::move(v));
    }
  }
  template <class K>
  void getContainer(std::set<K>& s) {
    s.clear();
    const std::size_t n = length(1);
    for (std::size_t i = 0; i < n; ++i) {
      K k{};
      get(k);
      s.insert(std::move(k));
    }
  }
  template <class A, class B>
  void getContainer(std::pair<A, B>& p) {
    get(p.first), get(p.second);
  }
  template <class T>
  void getContainer(std::optional<T>& o) {
    std::uint8_t present = 0;
    get(present);
    if (!present) {
      o.reset();
      return;
    }
    T v{};
    get(v);
    o = std::move(v);
  }

  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
};

}  // namespace brrdf
