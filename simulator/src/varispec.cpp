// varispec.cpp — VariSpec-style LCTF serial protocol: character echo, CR-terminated commands,
// immediate `!`/`@`, error latch, settling on rig time.
#include "brrdf/sim/varispec.hpp"

#include "brrdf/core/rig_timing.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace brrdf::sim {

namespace {

constexpr std::size_t kMaxLine = 64;  // longer lines are refused (kCommandTooLong)
constexpr char kEsc = '\x1b';

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

/// Whole-string parse of a plain decimal number ("550", "550.000", "+550.5"); no exponent.
bool parseNumber(const std::string& s, double& out) {
  if (s.empty()) return false;
  std::size_t start = (s[0] == '+') ? 1 : 0;
  if (start == s.size()) return false;
  for (std::size_t i = start; i < s.size(); ++i)
    if (!(std::isdigit(static_cast<unsigned char>(s[i])) || s[i] == '.' || (i == 0 && s[i] == '-')))
      return false;
  const char* first = s.data() + start;
  const char* last = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(first, last, out, std::chars_format::fixed);
  return ec == std::errc() && ptr == last && std::isfinite(out);
}

bool parseInt(const std::string& s, long& out) {
  if (s.empty()) return false;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

}  // namespace

VariSpec::VariSpec(VirtualClock& clock, VariSpecConfig config)
    : clock_(clock), config_(std::move(config)), wavelengthNm_(config_.powerUpNm),
      jumpNm_(config_.jumpNm) {}

AsciiEngine VariSpec::engine() {
  return [this](std::string_view bytes) { return AsciiReply{feed(bytes), {}, 0.0}; };
}

double VariSpec::settleTimeS(double deltaNm) const {
  return timing::filterSettleS(deltaNm, config_.settleMinS, config_.settleMaxS, config_.maxNm - config_.minNm);
}

bool VariSpec::initialisedLocked(double nowS) const {
  return initialisedAtS_ >= 0.0 && nowS >= initialisedAtS_;
}

std::uint8_t VariSpec::statusLocked(double nowS) const {
  std::uint8_t s = varispec_status::kExercised;
  if (initialisedLocked(nowS)) s |= varispec_status::kInitialised;
  if (error_ != varispec_error::kNone) s |= varispec_status::kError;
  return s;
}

std::string VariSpec::queryReplyLocked(char letter, const std::string& value) const {
  // Normal format: the command letter in lower case, then the value right-aligned in a
  // 6-character field, at least one space between (the manual's `b     0`, `c     0`).
  // Brief format (B1): the value alone.
  if (brief_ == 1) return value + "\r";
  const std::size_t pad = value.size() < 6 ? 6 - value.size() : 1;
  return std::string(1, static_cast<char>(letter - 'A' + 'a')) + std::string(pad, ' ') + value + "\r";
}

void VariSpec::tuneLocked(double targetNm) {
  const double now = clock_.nowS();
  const double settle = settleTimeS(targetNm - wavelengthNm_) * settleFactor_;
  wavelengthNm_ = targetNm;
  // A change while still settling restarts the settle from now.
  busyUntilS_ = std::max(busyUntilS_, now + settle);
  clock_.busyUntil(busyUntilS_);
}

std::string VariSpec::executeLocked(const std::string& line) {
  if (overflow_) {
    errorLocked(varispec_error::kCommandTooLong);
    return {};
  }
  if (line.empty()) return {};
  const char letter = line[0];
  std::string arg = line.substr(1);
  const auto notSpace = [](char c) { return c != ' '; };
  arg.erase(arg.begin(), std::find_if(arg.begin(), arg.end(), notSpace));
  arg.erase(std::find_if(arg.rbegin(), arg.rend(), notSpace).base(), arg.end());
  const bool query = arg == "?";
  const double now = clock_.nowS();
  long n = 0;

  switch (letter) {
    case 'V':
      if (!query) break;
      if (brief_ == 1)
        return config_.firmwareRevision + " " + fixed(config_.minNm, 2) + " " +
               fixed(config_.maxNm, 2) + " " + config_.serialNumber + "\r";
      // Manual: "v_ _ _ rrr_ _bbbb.bb_ _tttt.tt_sssss", one space per underscore.
      return "v   " + config_.firmwareRevision + "  " + fixed(config_.minNm, 2) + "  " +
             fixed(config_.maxNm, 2) + " " + config_.serialNumber + "\r";
    case 'W': {
      if (query) return queryReplyLocked('W', fixed(wavelengthNm_, 3));
      double target = 0.0;
      if (arg == ">")
        target = wavelengthNm_ + jumpNm_;
      else if (arg == "<")
        target = wavelengthNm_ - jumpNm_;
      else if (!parseNumber(arg, target)) {
        errorLocked(varispec_error::kIllegalArgument);
        return {};
      }
      if (!initialisedLocked(now)) {
        errorLocked(varispec_error::kNotInitialised);
        return {};
      }
      // Range as reported by V? (2 decimals): a request at the printed limit is legal.
      if (target < config_.minNm - 1e-9 || target > config_.maxNm + 1e-9) {
        errorLocked(varispec_error::kOutOfRange);
        return {};
      }
      if (failTunes_ > 0) {
        --failTunes_;
        errorLocked(varispec_error::kTuneFailed);
        return {};
      }
      tuneLocked(target);
      return {};
    }
    case 'I':
      if (query) return queryReplyLocked('I', initialisedLocked(now) ? "1" : "0");
      if (!parseInt(arg, n) || n < 0) break;
      if (n != 0) {
        busyUntilS_ = std::max(busyUntilS_, now + config_.initialiseS);
        initialisedAtS_ = busyUntilS_;
        clock_.busyUntil(busyUntilS_);
      }
      return {};
    case 'R':
      if (query) return queryReplyLocked('R', std::to_string(error_));
      if (!parseInt(arg, n) || n < 0) break;
      if (n != 0) error_ = varispec_error::kNone;
      return {};
    case 'B':
      if (query) return queryReplyLocked('B', std::to_string(brief_));
      if (!parseInt(arg, n) || (n != 0 && n != 1)) break;
      brief_ = static_cast<int>(n);
      return {};
    case 'G':
      if (query) return queryReplyLocked('G', std::to_string(ttlPulses_));
      if (!parseInt(arg, n) || n < 0 || n > 255) break;
      ttlPulses_ = static_cast<int>(n);
      return {};
    case 'J': {
      if (query) return queryReplyLocked('J', fixed(jumpNm_, 2));
      double j = 0.0;
      if (!parseNumber(arg, j) || !(j > 0.0) || j > config_.maxNm - config_.minNm) break;
      jumpNm_ = j;
      return {};
    }
    default:
      errorLocked(varispec_error::kUnknownCommand);
      return {};
  }
  errorLocked(varispec_error::kIllegalArgument);
  return {};
}

std::string VariSpec::feed(std::string_view bytes) {
  std::lock_guard lock(mutex_);
  std::string out;
  for (const char c : bytes) {
    switch (c) {
      case '!':
        out += '!';
        out += busyLocked(clock_.nowS()) ? '<' : '>';
        break;
      case '@':
        out += '@';
        out += static_cast<char>(statusLocked(clock_.nowS()));
        break;
      case kEsc:
        out += c;
        line_.clear();
        overflow_ = false;
        break;
      case '\r':
        out += '\r';
        out += executeLocked(line_);
        line_.clear();
        overflow_ = false;
        break;
      case '\n':
        out += c;  // echoed, not part of a command (terminals that send CR LF)
        break;
      default:
        out += c;
        if (line_.size() < kMaxLine)
          line_ += c;
        else
          overflow_ = true;
    }
  }
  return out;
}

double VariSpec::wavelengthNm() const {
  std::lock_guard lock(mutex_);
  return wavelengthNm_;
}

bool VariSpec::settling() const {
  std::lock_guard lock(mutex_);
  return busyLocked(clock_.nowS());
}

bool VariSpec::initialised() const {
  std::lock_guard lock(mutex_);
  return initialisedLocked(clock_.nowS());
}

int VariSpec::errorCode() const {
  std::lock_guard lock(mutex_);
  return error_;
}

std::uint8_t VariSpec::statusByte() const {
  std::lock_guard lock(mutex_);
  return statusLocked(clock_.nowS());
}

double VariSpec::busyUntilS() const {
  std::lock_guard lock(mutex_);
  return busyUntilS_;
}

void VariSpec::failNextTunes(int count) {
  std::lock_guard lock(mutex_);
  failTunes_ = std::max(count, 0);
}

void VariSpec::setSettleFactor(double factor) {
  std::lock_guard lock(mutex_);
  settleFactor_ = factor > 0.0 ? factor : 1.0;
}

void VariSpec::clearFaults() {
  std::lock_guard lock(mutex_);
  failTunes_ = 0;
  settleFactor_ = 1.0;
}

}  // namespace brrdf::sim
