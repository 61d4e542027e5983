// varispec.cpp — VariSpec-style LCTF driver. The controller echoes every byte; a command line
// ends with CR and its answer (if any) follows the echoed CR; '!' and '@' are answered at once
// with one byte and need no CR. Errors send no text: they latch a code (R?) and status bit 0x20,
// so every command that can fail is followed by '@' (as Micro-Manager's VarispecLCTF does).
#include "brrdf/hal/varispec.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include "ascii_exchange.hpp"
#include "brrdf/hal/transports.hpp"

namespace brrdf::hal {
namespace {
using SteadyClock = std::chrono::steady_clock;
using TimePoint = SteadyClock::time_point;

constexpr unsigned char kStatusInitialised = 0x01;
constexpr unsigned char kStatusError = 0x20;

std::vector<std::string> splitSpaces(std::string_view s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && s[i] == ' ') ++i;
    const std::size_t start = i;
    while (i < s.size() && s[i] != ' ') ++i;
    if (i > start) out.emplace_back(s.substr(start, i - start));
  }
  return out;
}

/// A plain decimal ("550.000", "400.00", "12"): digits, at most one '.', nothing else.
std::optional<double> parseDecimal(std::string_view s) {
  if (s.empty() || s.front() == '.' || s.back() == '.') return std::nullopt;
  int dots = 0;
  for (const char c : s) {
    if (c == '.') ++dots;
    else if (c < '0' || c > '9') return std::nullopt;
  }
  if (dots > 1) return std::nullopt;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::string formatNm(double nm) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3f", nm);
  return text;
}

}  // namespace

struct VariSpecFilter::Impl {
  AsciiExchange io;
  VariSpecOptions options;
  WavelengthRange range;
  DeviceIdentity identity;

  Impl(std::unique_ptr<ByteLink> link, std::string device, VariSpecOptions o)
      : io(std::move(link), std::move(device), o.resyncQuiet), options(std::move(o)) {}

  Error fail(ErrorCode code, std::string message) const { return io.fail(code, std::move(message)); }

  /// Sends `cmd` + CR, checks the echo byte for byte, and returns the answer line (without
  /// its CR) if `answered`.
  Result<std::string> line(const std::string& cmd, bool answered, TimePoint deadline) {
    const long long allowed = msLeft(deadline);
    if (Status s = io.sendLine(cmd, deadline); !s) return s.error();
    if (!answered) return std::string();
    return io.readUntil("\r", deadline, "'" + printableBytes(cmd) + "': no complete answer within " + std::to_string(allowed) + " ms");
  }

  /// '!' or '@': the echoed character and one answer byte.
  Result<unsigned char> instant(char c, TimePoint deadline) {
    const long long allowed = msLeft(deadline);
    if (Status s = io.send(std::string(1, c)); !s) return s.error();
    if (Status s = io.fill(2, deadline); !s)
      return io.timedOut(s.error(), "no answer to '" + std::string(1, c) + "' within " + std::to_string(allowed) + " ms");
    const std::string& got = io.buffer();
    if (got[0] != c || got.size() != 2)
      return io.broken(fail(ErrorCode::kProtocol, "'" + std::string(1, c) + "': expected the echo and one byte, got " + quoted(got)));
    const auto answer = static_cast<unsigned char>(got[1]);
    io.buffer().clear();
    return answer;
  }

  TimePoint replyDeadline() const { return SteadyClock::now() + options.replyTimeout; }

  /// Polls '!' until '>' (ready) or the deadline.
  Status waitReady(TimePoint deadline, Milliseconds total, const std::string& what) {
    for (;;) {
      // Each poll gets a full reply timeout: the settle deadline is checked between polls, so
      // a settle that outlasts it is named as such, not as an unanswered '!'.
      Result<unsigned char> busy = instant('!', replyDeadline());
      if (!busy) return busy.error();
      if (busy.value() == '>') return ok();
      if (busy.value() != '<')
        return io.broken(fail(ErrorCode::kProtocol, "'!': expected '>' (ready) or '<' (busy), got " +
                                                     quoted(std::string(1, static_cast<char>(busy.value())))));
      if (SteadyClock::now() + options.pollInterval >= deadline)
        return fail(ErrorCode::kTimeout, what + " not finished within " + std::to_string(total.count()) + " ms (the filter still answers '!<')");
      std::this_thread::sleep_for(options.pollInterval);
    }
  }

  /// '@'; with the error bit set, reads the code (R?), clears it (R1) and returns kDeviceError.
  Result<unsigned char> checkStatus(const std::string& after) {
    Result<unsigned char> status = instant('@', replyDeadline());
    if (!status) return status.error();
    if ((status.value() & kStatusError) == 0) return status.value();
    Result<std::string> code = line("R?", true, replyDeadline());
    if (!code) return code.error();
    const std::vector<std::string> words = splitSpaces(code.value());
    const bool normal = words.size() == 2 && words[0] == "r";
    const std::string number = normal ? words[1] : (words.size() == 1 ? words[0] : std::string());
    const auto value = parseDecimal(number);
    if (!value || number.find('.') != std::string::npos)
      return fail(ErrorCode::kProtocol, "'R?': expected \"r <code>\", got " + quoted(code.value()));
    Result<std::string> cleared = line("R1", false, replyDeadline());
    if (!cleared) return cleared.error();
    return fail(ErrorCode::kDeviceError, after + ": the filter latched error " + number + " (R?); cleared with R1");
  }
};

VariSpecFilter::VariSpecFilter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
VariSpecFilter::~VariSpecFilter() = default;

Result<std::unique_ptr<VariSpecFilter>> VariSpecFilter::open(std::unique_ptr<ByteLink> link, VariSpecOptions options) {
  if (!link) return Error{ErrorCode::kConfig, options.name, "no byte link"};
  std::string device = options.name + " (" + link->describe() + ")";
  auto impl = std::make_unique<Impl>(std::move(link), std::move(device), options);
  Impl& d = *impl;

  // ESC discards a partial line another program may have left in the controller; R1 clears an
  // error it may have latched, so '@' after I1 speaks about this session only.
  if (Status s = d.io.send("\x1b"); !s) return s.error();
  if (Status s = d.io.fill(1, d.replyDeadline()); !s || d.io.buffer() != "\x1b") {
    if (!s && s.error().code != ErrorCode::kTimeout) return s.error();
    return d.io.broken(d.fail(s ? ErrorCode::kProtocol : ErrorCode::kTimeout,
                              "no VariSpec answering: ESC should be echoed within " + std::to_string(options.replyTimeout.count()) +
                                  " ms, got " + quoted(d.io.buffer())));
  }
  d.io.buffer().clear();
  if (Result<std::string> r = d.line("R1", false, d.replyDeadline()); !r) return r.error();
  if (Result<std::string> r = d.line("I1", false, d.replyDeadline()); !r) return r.error();
  if (Status s = d.waitReady(SteadyClock::now() + options.initialiseTimeout, options.initialiseTimeout, "initialisation (I1)"); !s)
    return s.error();
  Result<unsigned char> status = d.checkStatus("initialisation (I1)");
  if (!status) return status.error();
  if ((status.value() & kStatusInitialised) == 0)
    return d.fail(ErrorCode::kNotInitialised, "I1 finished but the status byte is " + quoted(std::string(1, static_cast<char>(status.value()))) +
                                                  " (bit 0x01 'initialised' clear)");

  // V? → "v   100  400.00  720.00 50001" (normal) or "100 400.00 720.00 50001" (brief, B1).
  Result<std::string> version = d.line("V?", true, d.replyDeadline());
  if (!version) return version.error();
  std::vector<std::string> words = splitSpaces(version.value());
  if (!words.empty() && words[0] == "v") words.erase(words.begin());
  const auto badVersion = [&] {
    return d.fail(ErrorCode::kProtocol, "'V?': expected \"v <firmware> <min nm> <max nm> <serial>\", got " + quoted(version.value()));
  };
  if (words.size() != 4) return badVersion();
  const auto minNm = parseDecimal(words[1]);
  const auto maxNm = parseDecimal(words[2]);
  if (!minNm || !maxNm || !parseDecimal(words[0]) || *minNm <= 0.0 || *maxNm <= *minNm) return badVersion();
  d.range = WavelengthRange{*minNm, *maxNm};
  d.identity = DeviceIdentity{"VariSpec LCTF " + words[1] + "-" + words[2] + " nm", words[3], words[0], d.io.link().describe()};
  return std::unique_ptr<VariSpecFilter>(new VariSpecFilter(std::move(impl)));
}

Result<DeviceIdentity> VariSpecFilter::identity() { return impl_->identity; }

WavelengthRange VariSpecFilter::range() const { return impl_->range; }

Status VariSpecFilter::tune(double wavelengthNm, Milliseconds timeout) {
  Impl& d = *impl_;
  // Checked here, never by the controller: a real adapter crashed on an out-of-range W.
  if (!std::isfinite(wavelengthNm) || wavelengthNm < d.range.minNm || wavelengthNm > d.range.maxNm)
    return d.fail(ErrorCode::kOutOfRange, formatNm(wavelengthNm) + " nm is outside the filter's range " + formatNm(d.range.minNm) +
                                              "–" + formatNm(d.range.maxNm) + " nm (from V?); not sent");
  const std::string target = formatNm(wavelengthNm);
  const std::string cmd = "W " + target;
  const TimePoint deadline = SteadyClock::now() + timeout;
  if (Result<std::string> r = d.line(cmd, false, std::min(deadline, d.replyDeadline())); !r) return r.error();
  if (Status s = d.waitReady(deadline, timeout, "settling to " + target + " nm"); !s) return s.error();
  // After the settle the status exchanges get their own reply timeout, so a settle that ends
  // right at the deadline is still checked rather than reported as a timeout.
  Result<unsigned char> status = d.checkStatus("tune '" + cmd + "'");
  if (!status) return status.error();
  if ((status.value() & kStatusInitialised) == 0)
    return d.fail(ErrorCode::kNotInitialised, "after '" + cmd + "' the filter reports it is not initialised (power cycled?); reopen it");
  return ok();
}

Result<double> VariSpecFilter::wavelengthNm() {
  Impl& d = *impl_;
  Result<std::string> answer = d.line("W?", true, d.replyDeadline());
  if (!answer) return answer.error();
  // "w 550.000" (normal) or "550.000" (brief).
  const std::vector<std::string> words = splitSpaces(answer.value());
  std::optional<double> nm;
  if (words.size() == 2 && words[0] == "w" && answer.value().rfind("w ", 0) == 0) nm = parseDecimal(words[1]);
  else if (words.size() == 1 && answer.value() == words[0]) nm = parseDecimal(words[0]);
  if (!nm) {
    d.io.resync();
    return d.fail(ErrorCode::kProtocol, "'W?': expected \"w <nm>\", got " + quoted(answer.value()));
  }
  return *nm;
}

}  // namespace brrdf::hal
