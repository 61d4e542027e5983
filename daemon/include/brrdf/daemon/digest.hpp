// digest.hpp — SHA-256 (OpenSSL EVP) of a buffer, as bytes or lowercase hex: token digests
// (auth), calibration file identities (calibrations), one implementation.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace brrdf::daemon {

[[nodiscard]] std::array<unsigned char, 32> sha256(const void* data, std::size_t size);
[[nodiscard]] inline std::array<unsigned char, 32> sha256(std::string_view text) { return sha256(text.data(), text.size()); }
[[nodiscard]] std::string sha256Hex(const void* data, std::size_t size);
[[nodiscard]] inline std::string sha256Hex(const std::vector<std::uint8_t>& bytes) { return sha256Hex(bytes.data(), bytes.size()); }
[[nodiscard]] inline std::string sha256Hex(const std::string& text) { return sha256Hex(text.data(), text.size()); }

}  // namespace brrdf::daemon
