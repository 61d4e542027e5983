// ascii_exchange.hpp — the request/reply exchange of an ASCII line protocol over a ByteLink
// (VariSpec, FW102C): a receive buffer, reads until a deadline, the echo of a command checked as
// it arrives, reads up to a delimiter, and resynchronisation after a failure.
// What it guarantees:
//  * an exchange that fails leaves the line resynchronised (read until quiet, drained, buffer
//    cleared) unless the link is gone (kDisconnected), so the next command starts clean;
//  * a stale reply is never taken for the next command's echo: send() discards whatever is
//    pending first, and the echo is compared byte for byte as it arrives;
//  * every error names the device; a timeout says what had arrived ("(got …)").
// Internal to brrdf_hal; what each device's protocol means stays in its driver.
#pragma once

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

#include "brrdf/hal/byte_link.hpp"
#include "brrdf/hal/devices.hpp"
#include "brrdf/hal/result.hpp"

namespace brrdf::hal {

/// Milliseconds from now until `deadline`, 0 once it has passed.
long long msLeft(std::chrono::steady_clock::time_point deadline);

/// `bytes` printable and in double quotes, for messages: "W 550.000\r".
std::string quoted(std::string_view bytes);

class AsciiExchange {
public:
  using TimePoint = std::chrono::steady_clock::time_point;

  AsciiExchange(std::unique_ptr<ByteLink> link, std::string device, Milliseconds resyncQuiet);

  ByteLink& link() { return *link_; }
  [[nodiscard]] const std::string& device() const { return device_; }
  /// Bytes received and not yet consumed.
  std::string& buffer() { return buffer_; }

  /// An error naming the device.
  [[nodiscard]] Error fail(ErrorCode code, std::string message) const;

  /// Writes `bytes` as they are (nothing discarded first).
  Status write(std::string_view bytes);
  /// Discards anything pending (buffered or on the line), then writes `bytes`.
  Status send(std::string_view bytes);

  /// Reads until the buffer holds at least `n` bytes; kTimeout with an empty message when the
  /// deadline passes first.
  Status fill(std::size_t n, TimePoint deadline);
  /// Reads until at least one more byte has arrived.
  Status readMore(TimePoint deadline) { return fill(buffer_.size() + 1, deadline); }

  /// Discards what a late or garbled reply left behind: reads until the line has been quiet
  /// for resyncQuiet (at most 10× it), drains and clears the buffer.
  void resync();
  /// A failed exchange: resync unless the link is gone, and pass the error on.
  Error broken(Error e);
  /// A read that failed: a timeout becomes kTimeout with `message` + " (got …)", anything
  /// else is passed on; either way through broken().
  Error timedOut(const Error& e, const std::string& message);

  /// Sends `cmd` CR and checks its echo byte for byte as it arrives. `owed`: bytes a previous
  /// exchange may still owe (a prompt after a slow move); if the first byte to arrive starts
  /// them they are awaited and dropped before the echo.
  Status sendLine(std::string_view cmd, TimePoint deadline, std::string_view owed = {});
  /// What arrives before `delimiter`, which is consumed; on a timeout, timedOut(message).
  Result<std::string> readUntil(std::string_view delimiter, TimePoint deadline, const std::string& timeoutMessage);

private:
  std::unique_ptr<ByteLink> link_;
  std::string device_;
  Milliseconds resyncQuiet_;
  std::string buffer_;
};

}  // namespace brrdf::hal
