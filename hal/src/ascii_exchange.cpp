// ascii_exchange.cpp — see ascii_exchange.hpp.
#include "ascii_exchange.hpp"

#include <algorithm>

#include "brrdf/hal/transports.hpp"

namespace brrdf::hal {
namespace {
using SteadyClock = std::chrono::steady_clock;
}  // namespace

long long msLeft(SteadyClock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - SteadyClock::now()).count();
  return left > 0 ? left : 0;
}

std::string quoted(std::string_view bytes) { return "\"" + printableBytes(bytes) + "\""; }

AsciiExchange::AsciiExchange(std::unique_ptr<ByteLink> link, std::string device, Milliseconds resyncQuiet)
    : link_(std::move(link)), device_(std::move(device)), resyncQuiet_(resyncQuiet) {}

Error AsciiExchange::fail(ErrorCode code, std::string message) const { return Error{code, device_, std::move(message)}; }

Status AsciiExchange::write(std::string_view bytes) {
  Status s = link_->write(bytes);
  if (!s) return fail(s.error().code, s.error().message);
  return ok();
}

Status AsciiExchange::send(std::string_view bytes) {
  // Nothing is expected before a command: anything pending is stale (a reply that came after
  // its timeout) and would be misread as this command's echo.
  buffer_.clear();
  link_->drain();
  return write(bytes);
}

Status AsciiExchange::fill(std::size_t n, TimePoint deadline) {
  while (buffer_.size() < n) {
    const long long left = msLeft(deadline);
    if (left == 0) return fail(ErrorCode::kTimeout, "");
    Result<std::string> chunk = link_->readSome(std::chrono::milliseconds(left));
    if (!chunk) return fail(chunk.error().code, chunk.error().message);
    buffer_ += chunk.value();
  }
  return ok();
}

void AsciiExchange::resync() {
  const auto hardStop = SteadyClock::now() + resyncQuiet_ * 10;
  while (SteadyClock::now() < hardStop) {
    Result<std::string> chunk = link_->readSome(resyncQuiet_);
    if (!chunk || chunk.value().empty()) break;
  }
  link_->drain();
  buffer_.clear();
}

Error AsciiExchange::broken(Error e) {
  if (e.code != ErrorCode::kDisconnected) resync();
  return e;
}

Error AsciiExchange::timedOut(const Error& e, const std::string& message) {
  if (e.code != ErrorCode::kTimeout) return broken(e);
  return broken(fail(ErrorCode::kTimeout, message + " (got " + quoted(buffer_) + ")"));
}

Status AsciiExchange::sendLine(std::string_view cmd, TimePoint deadline, std::string_view owed) {
  const std::string expected = std::string(cmd) + "\r";
  const long long allowed = msLeft(deadline);
  if (Status s = send(expected); !s) return s.error();
  const auto noEcho = [&](const Status& s) {
    return timedOut(s.error(), "no echo of '" + printableBytes(cmd) + "' within " + std::to_string(allowed) + " ms");
  };
  bool owing = !owed.empty();
  for (;;) {
    if (owing && !buffer_.empty()) {
      if (buffer_[0] != owed[0]) {
        owing = false;
      } else if (buffer_.size() < owed.size()) {
        if (Status s = readMore(deadline); !s) return noEcho(s);
        continue;
      } else {
        if (buffer_.compare(0, owed.size(), owed) == 0) buffer_.erase(0, owed.size());
        owing = false;
      }
    }
    // (Here the buffer is empty or owes nothing.) Checked as it arrives, so a wrong echo is named at once rather than waited out.
    const std::size_t n = std::min(buffer_.size(), expected.size());
    if (buffer_.compare(0, n, expected, 0, n) != 0)
      return broken(fail(ErrorCode::kProtocol, "'" + printableBytes(cmd) + "': expected the echo " + quoted(expected) +
                                                   ", got " + quoted(buffer_)));
    if (n == expected.size()) break;
    if (Status s = readMore(deadline); !s) return noEcho(s);
  }
  buffer_.erase(0, expected.size());
  return ok();
}

Result<std::string> AsciiExchange::readUntil(std::string_view delimiter, TimePoint deadline, const std::string& timeoutMessage) {
  for (;;) {
    if (const auto at = buffer_.find(delimiter); at != std::string::npos) {
      std::string body = buffer_.substr(0, at);
      buffer_.erase(0, at + delimiter.size());
      return body;
    }
    if (Status s = readMore(deadline); !s) return timedOut(s.error(), timeoutMessage);
  }
}

}  // namespace brrdf::hal
