// fuzz_link.hpp — a ByteLink whose device is the fuzz input: each write() takes the next
// chunk (chunks end at 0xFF). A chunk's first byte says how the device answers: bit 0 set, it
// echoes what was written first (as VariSpec and FW102C do, so the driver gets past the echo
// check and into the answer's parser); bits 1–3, the size of the pieces the answer arrives in
// (0: all at once); the rest of the chunk is the answer. An empty chunk is silence (the driver
// times out). When the input is used up the device is gone (kDisconnected), so every program
// ends quickly.
#pragma once

#include <deque>

#include "brrdf/hal/byte_link.hpp"
#include "fuzz_support.hpp"

namespace brrdf::fuzz {

class FuzzDeviceLink : public hal::ByteLink {
public:
  explicit FuzzDeviceLink(Bytes& input) : input_(input) {}

  hal::Status write(std::string_view bytes) override {
    if (input_.empty()) return hal::Error{hal::ErrorCode::kDisconnected, "fuzz link", "the device is gone"};
    const std::string chunk = input_.until(0xFF);
    if (chunk.empty()) return hal::ok();  // silence
    const auto mode = static_cast<std::uint8_t>(chunk[0]);
    std::string answer = (mode & 1) ? std::string(bytes) : std::string();
    answer += chunk.substr(1);
    const std::size_t piece = (mode >> 1) & 7;
    for (std::size_t at = 0; at < answer.size(); at += piece ? piece : answer.size())
      pending_.push_back(answer.substr(at, piece ? piece : answer.size()));
    return hal::ok();
  }
  hal::Result<std::string> readSome(std::chrono::milliseconds) override {
    if (!pending_.empty()) {
      std::string out = std::move(pending_.front());
      pending_.pop_front();
      return out;
    }
    if (input_.empty()) return hal::Error{hal::ErrorCode::kDisconnected, "fuzz link", "the device is gone"};
    return std::string();  // a timeout: the driver's deadline decides what that means
  }
  void drain() override { pending_.clear(); }
  [[nodiscard]] std::string describe() const override { return "fuzz://device"; }

private:
  Bytes& input_;
  std::deque<std::string> pending_;
};

/// Every driver error names the device it came from (options.name first, then the link).
inline void requireNamesDevice(const hal::Error& e, std::string_view device) {
  require(e.device.rfind(device, 0) == 0, "a driver error names the device");
}

}  // namespace brrdf::fuzz
