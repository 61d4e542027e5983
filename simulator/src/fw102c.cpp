// fw102c.cpp — FW102C-style filter wheel protocol: echo, answer, "> " prompt after the move.
#include "brrdf/sim/fw102c.hpp"

#include "brrdf/core/rig_timing.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdlib>

namespace brrdf::sim {

namespace {

constexpr std::size_t kMaxLine = 64;
// The server wakes on the clock reaching the due time; allow for rounding in that wake-up.
constexpr double kDueToleranceS = 1e-6;

bool parseInt(const std::string& s, int& out) {
  if (s.empty()) return false;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

}  // namespace

Fw102c::Fw102c(VirtualClock& clock, Fw102cConfig config)
    : clock_(clock), config_(std::move(config)), position_(config_.initialPosition),
      pcount_(config_.positionCount), speed_(config_.speedMode) {}

AsciiEngine Fw102c::engine() {
  return [this](std::string_view bytes) { return feed(bytes); };
}

double Fw102c::moveTimeLocked(int fromSlot, int toSlot) const {
  return timing::wheelMoveS(fromSlot, toSlot, pcount_, speed_ == 1 ? config_.slotTimeFastS : config_.slotTimeSlowS);
}

void Fw102c::commitLocked(double nowS) {
  if (pending_ && nowS + kDueToleranceS >= moveEndS_) {
    position_ = target_;
    pending_ = false;
  }
}

int Fw102c::positionLocked(double nowS) const {
  return (pending_ && nowS + kDueToleranceS >= moveEndS_) ? target_ : position_;
}

Fw102c::Result Fw102c::errorLocked(const char* what) const {
  return {std::string("Command error ") + what + "\r" + config_.prompt, false};
}

Fw102c::Result Fw102c::executeLocked(const std::string& rawLine, double nowS) {
  if (overflow_) return errorLocked("CMD_NOT_DEFINED");
  std::string line = rawLine;
  std::transform(line.begin(), line.end(), line.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const std::string& prompt = config_.prompt;
  auto answer = [&](const std::string& v) { return Result{v + "\r" + prompt, false}; };

  if (line == "*idn?") return answer(config_.identity);
  if (line == "save") return {prompt, false};
  if (!line.empty() && line.back() == '?') {
    const std::string key = line.substr(0, line.size() - 1);
    if (key == "pos") return answer(std::to_string(position_));
    if (key == "pcount") return answer(std::to_string(pcount_));
    if (key == "speed") return answer(std::to_string(speed_));
    if (key == "trig") return answer(std::to_string(trig_));
    if (key == "sensors") return answer(std::to_string(sensors_));
    if (key == "baud") return answer(std::to_string(baud_));
    return errorLocked("CMD_NOT_DEFINED");
  }
  const auto eq = line.find('=');
  if (eq == std::string::npos) return errorLocked("CMD_NOT_DEFINED");
  const std::string key = line.substr(0, eq);
  int v = 0;
  const bool isInt = parseInt(line.substr(eq + 1), v);
  auto setFlag = [&](int& field) -> Result {
    if (!isInt || (v != 0 && v != 1)) return errorLocked("CMD_ARG_INVALID");
    field = v;
    return {prompt, false};
  };
  if (key == "pos") {
    if (!isInt || v < 1 || v > pcount_) return errorLocked("CMD_ARG_INVALID");
    if (v == position_) return {prompt, false};
    if (stalled_) return {"", false};  // motor stalls: no prompt, the wheel stays
    target_ = v;
    pending_ = true;
    moveEndS_ = nowS + moveTimeLocked(position_, v);
    clock_.busyUntil(moveEndS_);
    return {prompt, true};
  }
  if (key == "pcount") {
    if (!isInt || (v != 6 && v != 12)) return errorLocked("CMD_ARG_INVALID");
    pcount_ = v;
    if (position_ > pcount_) position_ = 1;
    return {prompt, false};
  }
  if (key == "speed") return setFlag(speed_);
  if (key == "trig") return setFlag(trig_);
  if (key == "sensors") return setFlag(sensors_);
  if (key == "baud") return setFlag(baud_);
  return errorLocked("CMD_NOT_DEFINED");
}

AsciiReply Fw102c::feed(std::string_view bytes) {
  std::lock_guard lock(mutex_);
  input_.append(bytes);
  AsciiReply reply;
  const double now = clock_.nowS();
  // While the wheel moves it reads nothing: input waits for the move's end.
  if (pending_ && now + kDueToleranceS < moveEndS_) return reply;
  commitLocked(now);
  std::size_t used = 0;
  while (used < input_.size()) {
    const char c = input_[used++];
    reply.now += c;  // echo
    if (c == '\n') continue;
    if (c != '\r') {
      if (line_.size() < kMaxLine)
        line_ += c;
      else
        overflow_ = true;
      continue;
    }
    // Thorlabs firmware answers an empty line like any unknown command (Kurios manual §5.3).
    Result r = executeLocked(line_, now);
    line_.clear();
    overflow_ = false;
    if (r.deferred) {
      reply.later = std::move(r.text);
      reply.laterAtS = moveEndS_;
      break;
    }
    reply.now += r.text;
  }
  input_.erase(0, used);
  return reply;
}

int Fw102c::position() const {
  std::lock_guard lock(mutex_);
  return positionLocked(clock_.nowS());
}

bool Fw102c::moving() const {
  std::lock_guard lock(mutex_);
  return pending_ && clock_.nowS() + kDueToleranceS < moveEndS_;
}

int Fw102c::positionCount() const {
  std::lock_guard lock(mutex_);
  return pcount_;
}

int Fw102c::speedMode() const {
  std::lock_guard lock(mutex_);
  return speed_;
}

double Fw102c::moveTimeS(int fromSlot, int toSlot) const {
  std::lock_guard lock(mutex_);
  return moveTimeLocked(fromSlot, toSlot);
}

void Fw102c::setStalled(bool stalled) {
  std::lock_guard lock(mutex_);
  stalled_ = stalled;
}

bool Fw102c::stalled() const {
  std::lock_guard lock(mutex_);
  return stalled_;
}

void Fw102c::clearFaults() { setStalled(false); }

}  // namespace brrdf::sim
