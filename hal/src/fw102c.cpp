// fw102c.cpp — FW102C-style wheel driver. The firmware echoes every byte; a query's answer line
// ends with CR; every command ends with the prompt "> ". pos=N prompts only when the move has
// ended, and the wheel reads nothing while it moves (docs/sim-protocols.md §5).
#include "brrdf/hal/fw102c.hpp"

#include <charconv>

#include "ascii_exchange.hpp"

namespace brrdf::hal {
namespace {
using SteadyClock = std::chrono::steady_clock;
using TimePoint = SteadyClock::time_point;

constexpr std::string_view kPrompt = "> ";
constexpr std::string_view kCommandError = "Command error";

std::optional<int> parseSlot(std::string_view s) {
  if (s.empty() || s.size() > 3) return std::nullopt;
  int v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

}  // namespace

struct Fw102cWheel::Impl {
  AsciiExchange io;
  Fw102cOptions options;
  int slots = 0;
  DeviceIdentity identity;
  /// A pos=N timed out: if the wheel was only slow, its prompt arrives before the next echo.
  bool promptOwed = false;

  Impl(std::unique_ptr<ByteLink> link, std::string device, Fw102cOptions o)
      : io(std::move(link), std::move(device), o.resyncQuiet), options(std::move(o)) {}

  Error fail(ErrorCode code, std::string message) const { return io.fail(code, std::move(message)); }
  TimePoint replyDeadline() const { return SteadyClock::now() + options.replyTimeout; }

  /// Writes `cmd` CR and checks its echo; an owed prompt from a slow move may precede it. It
  /// stays owed while no echo has been read (a "> " before an echo is never the echo).
  Status sendAndEcho(const std::string& cmd, TimePoint deadline) {
    Status s = io.sendLine(cmd, deadline, promptOwed ? kPrompt : std::string_view());
    if (s || s.error().code == ErrorCode::kProtocol) promptOwed = false;
    return s;
  }

  /// What precedes the prompt: "" (a set command), "answer\r", or "Command error …\r".
  Result<std::string> untilPrompt(const std::string& cmd, TimePoint deadline, const std::string& timeoutMessage) {
    Result<std::string> body = io.readUntil(kPrompt, deadline, timeoutMessage);
    if (!body) return body.error();
    std::string& b = body.value();
    if (b.rfind(kCommandError, 0) == 0) {
      if (b.back() == '\r') b.pop_back();
      return fail(ErrorCode::kDeviceError, "'" + cmd + "': the wheel answered " + quoted(b));
    }
    return body;
  }

  /// A query: echo, one answer line, prompt.
  Result<std::string> query(const std::string& cmd) {
    const TimePoint deadline = replyDeadline();
    if (Status s = sendAndEcho(cmd, deadline); !s) return s.error();
    Result<std::string> body =
        untilPrompt(cmd, deadline, "'" + cmd + "': no answer and prompt within " + std::to_string(options.replyTimeout.count()) + " ms");
    if (!body) return body.error();
    const std::string& b = body.value();
    if (b.size() < 2 || b.back() != '\r' || b.find('\r') != b.size() - 1 || b.find('\n') != std::string::npos)
      return io.broken(fail(ErrorCode::kProtocol, "'" + cmd + "': expected one answer line before the prompt, got " + quoted(b)));
    return b.substr(0, b.size() - 1);
  }

  Result<int> readPosition() {
    Result<std::string> answer = query("pos?");
    if (!answer) return answer.error();
    const auto slot = parseSlot(answer.value());
    if (!slot || *slot < 1 || *slot > slots)
      return io.broken(fail(ErrorCode::kProtocol, "'pos?': expected a slot 1…" + std::to_string(slots) + ", got " + quoted(answer.value())));
    return *slot;
  }
};

Fw102cWheel::Fw102cWheel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Fw102cWheel::~Fw102cWheel() = default;

Result<std::unique_ptr<Fw102cWheel>> Fw102cWheel::open(std::unique_ptr<ByteLink> link, Fw102cOptions options) {
  if (!link) return Error{ErrorCode::kConfig, options.name, "no byte link"};
  std::string device = options.name + " (" + link->describe() + ")";
  auto impl = std::make_unique<Impl>(std::move(link), std::move(device), options);
  Impl& d = *impl;

  // Whatever another program left half-typed in the wheel's line buffer would prefix our first
  // command ("Command error"): a lone CR ends that line; its answer is discarded.
  if (Status s = d.io.write("\r"); !s) return s.error();
  d.io.resync();
  Result<std::string> idn = d.query("*idn?");
  if (!idn) return idn.error();
  const std::string& text = idn.value();
  if (text.empty()) return d.fail(ErrorCode::kProtocol, "'*idn?': empty identity");
  // "THORLABS FW102C/FW212C Filter Wheel version 1.04"
  d.identity.uri = d.io.link().describe();
  d.identity.model = text;
  if (const auto v = text.rfind(" version "); v != std::string::npos) {
    d.identity.model = text.substr(0, v);
    d.identity.firmware = text.substr(v + 9);
  }
  Result<std::string> count = d.query("pcount?");
  if (!count) return count.error();
  const auto slots = parseSlot(count.value());
  if (!slots || (*slots != 6 && *slots != 12))
    return d.fail(ErrorCode::kProtocol, "'pcount?': expected 6 or 12, got " + quoted(count.value()));
  d.slots = *slots;
  return std::unique_ptr<Fw102cWheel>(new Fw102cWheel(std::move(impl)));
}

Result<DeviceIdentity> Fw102cWheel::identity() { return impl_->identity; }

int Fw102cWheel::slotCount() const { return impl_->slots; }

Status Fw102cWheel::select(int slot, Milliseconds timeout) {
  Impl& d = *impl_;
  if (slot < 1 || slot > d.slots)
    return d.fail(ErrorCode::kOutOfRange, "slot " + std::to_string(slot) + " is outside 1…" + std::to_string(d.slots) + " (pcount?); not sent");
  const std::string cmd = "pos=" + std::to_string(slot);
  const TimePoint deadline = SteadyClock::now() + timeout;
  if (Status s = d.sendAndEcho(cmd, std::min(deadline, d.replyDeadline())); !s) return s.error();
  Result<std::string> body = d.untilPrompt(cmd, deadline, "");
  if (!body) {
    if (body.error().code != ErrorCode::kTimeout) return body.error();
    // No prompt: stalled (the wheel still reads commands) or still moving (its prompt is owed).
    d.promptOwed = true;
    std::string where = "the wheel does not answer 'pos?' either";
    if (Result<int> at = d.readPosition(); at) where = "the wheel reports slot " + std::to_string(at.value());
    return d.fail(ErrorCode::kTimeout, "the move to slot " + std::to_string(slot) + " did not end within " +
                                           std::to_string(timeout.count()) + " ms (no prompt after '" + cmd + "'; " + where +
                                           "; jammed?)");
  }
  if (!body.value().empty())
    return d.io.broken(d.fail(ErrorCode::kProtocol, "'" + cmd + "': expected only the prompt, got " + quoted(body.value())));
  return ok();
}

Result<int> Fw102cWheel::position() { return impl_->readPosition(); }

}  // namespace brrdf::hal
