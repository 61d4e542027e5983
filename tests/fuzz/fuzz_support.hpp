// fuzz_support.hpp — what the fuzz targets share: a property check that stops the run (so
// libFuzzer keeps the input as a crash), and a reader that carves a fuzz input into parts.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

namespace brrdf::fuzz {

/// A property every input must keep; a broken one aborts with the message (a finding).
inline void require(bool holds, std::string_view what) {
  if (holds) return;
  std::fprintf(stderr, "fuzz property broken: %.*s\n", static_cast<int>(what.size()), what.data());
  std::abort();
}

/// Reads a fuzz input front to back: fixed-size values, then byte runs; past the end every
/// read gives zeros / empty, so a short input is still a valid (short) program.
class Bytes {
public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  [[nodiscard]] bool empty() const { return at_ >= size_; }
  [[nodiscard]] std::size_t left() const { return at_ < size_ ? size_ - at_ : 0; }
  std::uint8_t byte() { return at_ < size_ ? data_[at_++] : 0; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(byte() | (byte() << 8)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(u16()) | (static_cast<std::uint32_t>(u16()) << 16); }
  /// The next `n` bytes (fewer at the end).
  std::string take(std::size_t n) {
    const std::size_t k = n < left() ? n : left();
    std::string out(reinterpret_cast<const char*>(data_ + at_), k);
    at_ += k;
    return out;
  }
  /// Bytes up to (not including) `separator`, which is consumed; the rest if there is none.
  std::string until(std::uint8_t separator) {
    std::string out;
    while (at_ < size_ && data_[at_] != separator) out.push_back(static_cast<char>(data_[at_++]));
    if (at_ < size_) ++at_;
    return out;
  }
  std::string rest() { return take(left()); }

private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

inline std::string_view textOf(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace brrdf::fuzz
