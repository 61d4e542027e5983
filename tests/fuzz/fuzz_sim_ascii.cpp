// fuzz_sim_ascii.cpp — brrdf-sim's VariSpec and FW102C protocol engines after arbitrary bytes
// on their line (the first input byte picks the device; the rest is what a confused program
// typed). Properties: every byte fed is echoed; and the line resynchronises as the drivers
// rely on — after ESC (VariSpec) or a lone CR (FW102C), the next identity query is answered
// exactly as a freshly powered device answers it, whatever was typed before.
#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/varispec.hpp"
#include "fuzz_support.hpp"

namespace {
using brrdf::fuzz::require;
using namespace brrdf::sim;

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

/// What the wheel sends for `bytes`, a move's deferred prompt included (the stepped clock takes
/// the wait to have happened, as brrdf-sim's server does when it delivers it).
std::string exchange(Fw102c& wheel, VirtualClock& clock, std::string_view bytes) {
  AsciiReply reply = wheel.feed(bytes);
  std::string out = reply.now;
  for (int guard = 0; !reply.later.empty() && guard < 10000; ++guard) {
    (void)clock.wallDurationUntil(reply.laterAtS);
    out += reply.later;
    reply = wheel.feed("");
    out += reply.now;
  }
  return out;
}

void varispec(const std::string& garbage) {
  VirtualClock fresh = VirtualClock::stepped();
  VirtualClock clock = VirtualClock::stepped();
  VariSpec reference(fresh);
  VariSpec filter(clock);
  const std::string typed = filter.feed(garbage);
  require(typed.size() >= garbage.size(), "the filter echoes every byte");
  // ESC drops the partial line; brief mode (B1) typed in the garbage stays, so the query is
  // answered in normal format first (B0), as a driver that does not know the mode would do.
  const std::string expected = reference.feed("\x1b" "B0\rV?\r");
  const std::string answer = filter.feed("\x1b" "B0\rV?\r");
  require(answer == expected, "after ESC the filter answers B0 and V? as a fresh one does");
}

void wheel(const std::string& garbage) {
  VirtualClock fresh = VirtualClock::stepped();
  VirtualClock clock = VirtualClock::stepped();
  Fw102c reference(fresh);
  Fw102c wheel(clock);
  const std::string typed = exchange(wheel, clock, garbage);
  require(typed.size() >= garbage.size(), "the wheel echoes every byte");
  (void)exchange(wheel, clock, "\r");
  const std::string expected = exchange(reference, fresh, "*idn?\r");
  const std::string answer = exchange(wheel, clock, "*idn?\r");
  require(endsWith(answer, expected), "after a lone CR the wheel answers *idn? as a fresh one does");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  brrdf::fuzz::Bytes input(data, size);
  const bool isWheel = input.byte() & 1;
  const std::string garbage = input.take(4096);
  if (isWheel) wheel(garbage);
  else varispec(garbage);
  return 0;
}
