// digest.cpp — SHA-256 through OpenSSL's EVP.
#include "brrdf/daemon/digest.hpp"

#include <openssl/evp.h>

#include <stdexcept>

namespace brrdf::daemon {

std::array<unsigned char, 32> sha256(const void* data, std::size_t size) {
  std::array<unsigned char, 32> digest{};
  unsigned length = 0;
  if (EVP_Digest(data, size, digest.data(), &length, EVP_sha256(), nullptr) != 1 || length != digest.size())
    throw std::runtime_error("SHA-256: OpenSSL's EVP_Digest failed");
  return digest;
}

std::string sha256Hex(const void* data, std::size_t size) {
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (const unsigned char c : sha256(data, size)) out += kHex[c >> 4], out += kHex[c & 0xf];
  return out;
}

}  // namespace brrdf::daemon
