// test_varispec.cpp — the VariSpec-style filter byte for byte: echo, answers, error latch, settling.
#include <catch2/catch.hpp>

#include <thread>

#include "brrdf/sim/varispec.hpp"

using brrdf::sim::VariSpec;
using brrdf::sim::VariSpecConfig;
using brrdf::sim::VirtualClock;
namespace err = brrdf::sim::varispec_error;

namespace {

void waitRigUntil(const VirtualClock& clock, double untilS) {
  while (clock.nowS() < untilS) std::this_thread::sleep_for(clock.wallDurationUntil(untilS));
}

/// A filter past I1, settled.
void initialise(VirtualClock& clock, VariSpec& f) {
  REQUIRE(f.feed("I1\r") == "I1\r");
  waitRigUntil(clock, f.busyUntilS());
  REQUIRE(f.feed("!") == "!>");
}

}  // namespace

TEST_CASE("version and range, status at power-up", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  CHECK(f.feed("V?\r") == "V?\rv   100  400.00  720.00 50001\r");
  CHECK(f.feed("@") == std::string("@\x02"));  // exercised, not initialised
  CHECK(f.feed("I?\r") == "I?\ri     0\r");
  CHECK(f.feed("R?\r") == "R?\rr     0\r");
  CHECK(f.feed("!") == "!>");
}

TEST_CASE("I1 initialises: busy, then ready and status 0x03", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  const double t0 = clock.nowS();
  CHECK(f.feed("I1\r") == "I1\r");
  CHECK(f.feed("!") == "!<");
  CHECK(f.busyUntilS() - t0 == Approx(1.0).margin(0.01));
  waitRigUntil(clock, f.busyUntilS());
  CHECK(f.feed("!") == "!>");
  CHECK(f.feed("@") == std::string("@\x03"));
  CHECK(f.feed("I?\r") == "I?\ri     1\r");
}

TEST_CASE("tune: echo only, '<' while settling then '>', W? answers", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  const double t0 = clock.nowS();
  CHECK(f.feed("W 720.000\r") == "W 720.000\r");
  CHECK(f.feed("!") == "!<");
  // 550 → 720 nm: 170/320 of the way from 50 to 200 ms.
  const double settle = 0.050 + 0.150 * 170.0 / 320.0;
  CHECK(f.settleTimeS(170.0) == Approx(settle));
  CHECK(f.busyUntilS() - t0 == Approx(settle).margin(0.005));
  CHECK(clock.busyUntilS() >= f.busyUntilS());
  waitRigUntil(clock, f.busyUntilS());
  CHECK(f.feed("!") == "!>");
  CHECK(f.feed("W?\r") == "W?\rw 720.000\r");
  CHECK(f.wavelengthNm() == 720.0);
  CHECK(f.feed("W 400\r") == "W 400\r");  // integer form accepted, printed with 3 decimals
  CHECK(f.feed("W?\r") == "W?\rw 400.000\r");
  CHECK(f.settleTimeS(320.0) == Approx(0.200));
}

TEST_CASE("out-of-range tune: echo only, error bit and code, wavelength unchanged",
          "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  CHECK(f.feed("W 800.000\r") == "W 800.000\r");
  CHECK(f.feed("!") == "!>");  // nothing to settle
  CHECK(f.feed("@") == std::string("@\x23"));
  CHECK(f.feed("R?\r") == "R?\rr    12\r");
  CHECK(f.feed("W?\r") == "W?\rw 550.000\r");
  CHECK(f.feed("W 399.999\r") == "W 399.999\r");
  CHECK(f.errorCode() == err::kOutOfRange);
  CHECK(f.feed("R1\r") == "R1\r");
  CHECK(f.feed("@") == std::string("@\x03"));
  CHECK(f.feed("R?\r") == "R?\rr     0\r");
}

TEST_CASE("tune before I1 is refused", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  CHECK(f.feed("W 600.000\r") == "W 600.000\r");
  CHECK(f.feed("@") == std::string("@\x22"));
  CHECK(f.feed("R?\r") == "R?\rr    13\r");
  CHECK(f.wavelengthNm() == 550.0);
}

TEST_CASE("malformed commands latch an error and never crash", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  CHECK(f.feed("W abc\r") == "W abc\r");
  CHECK(f.errorCode() == err::kIllegalArgument);
  CHECK(f.feed("X\r") == "X\r");
  CHECK(f.errorCode() == err::kUnknownCommand);
  CHECK(f.feed("w 600\r") == "w 600\r");  // commands are upper case
  CHECK(f.errorCode() == err::kUnknownCommand);
  CHECK(f.feed("V 1\r") == "V 1\r");  // V is query-only
  CHECK(f.errorCode() == err::kIllegalArgument);
  CHECK(f.feed("W 1e3\r") == "W 1e3\r");
  CHECK(f.errorCode() == err::kIllegalArgument);
  const std::string longLine(100, 'W');
  CHECK(f.feed(longLine + "\r") == longLine + "\r");
  CHECK(f.errorCode() == err::kCommandTooLong);
  std::string garbage;
  for (int c = 0; c < 256; ++c)
    if (c != '!' && c != '@' && c != '\r') garbage += static_cast<char>(c);
  CHECK(f.feed(garbage) == garbage);  // all echoed, ESC discarded the line so far
  CHECK(f.feed("\r") == "\r");
  CHECK(f.feed("\r") == "\r");  // an empty line is no error
  CHECK(f.feed("R1\r") == "R1\r");
  CHECK(f.errorCode() == err::kNone);
  CHECK(f.wavelengthNm() == 550.0);
}

TEST_CASE("! and @ act mid-line, ESC discards a partial line, chunking does not matter",
          "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  CHECK(f.feed("W 5!60\r") == "W 5!>60\r");
  CHECK(f.wavelengthNm() == 560.0);
  CHECK(f.feed("W 6\x1bW 600\r") == "W 6\x1bW 600\r");
  CHECK(f.wavelengthNm() == 600.0);
  std::string out;
  for (const char c : std::string("W?\r")) out += f.feed(std::string(1, c));
  CHECK(out == "W?\rw 600.000\r");
  CHECK(f.feed("W?\r\n") == "W?\rw 600.000\r\n");  // LF echoed, ignored
}

TEST_CASE("brief format, jump steps, TTL setting", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  CHECK(f.feed("B1\r") == "B1\r");
  CHECK(f.feed("W?\r") == "W?\r550.000\r");
  CHECK(f.feed("V?\r") == "V?\r100 400.00 720.00 50001\r");
  CHECK(f.feed("B?\r") == "B?\r1\r");
  CHECK(f.feed("B0\r") == "B0\r");
  CHECK(f.feed("J?\r") == "J?\rj  5.00\r");
  CHECK(f.feed("W >\r") == "W >\r");
  CHECK(f.wavelengthNm() == 555.0);
  CHECK(f.feed("W <\r") == "W <\r");
  CHECK(f.wavelengthNm() == 550.0);
  CHECK(f.feed("G0\r") == "G0\r");
  CHECK(f.errorCode() == err::kNone);
}

TEST_CASE("faults: failing tunes and slow settles", "[sim][varispec]") {
  VirtualClock clock(10.0);
  VariSpec f(clock, VariSpecConfig{});
  initialise(clock, f);
  f.failNextTunes(1);
  CHECK(f.feed("W 600.000\r") == "W 600.000\r");
  CHECK(f.errorCode() == err::kTuneFailed);
  CHECK(f.feed("@") == std::string("@\x23"));
  CHECK(f.wavelengthNm() == 550.0);
  CHECK(f.feed("R1\r") == "R1\r");
  CHECK(f.feed("W 600.000\r") == "W 600.000\r");  // only the next one failed
  CHECK(f.errorCode() == err::kNone);
  CHECK(f.wavelengthNm() == 600.0);
  waitRigUntil(clock, f.busyUntilS());

  f.setSettleFactor(10.0);
  const double t0 = clock.nowS();
  CHECK(f.feed("W 700.000\r") == "W 700.000\r");
  CHECK(f.busyUntilS() - t0 == Approx(10.0 * f.settleTimeS(100.0)).margin(0.01));
  CHECK(f.feed("!") == "!<");
  f.clearFaults();
  waitRigUntil(clock, f.busyUntilS());
  const double t1 = clock.nowS();
  CHECK(f.feed("W 710.000\r") == "W 710.000\r");
  CHECK(f.busyUntilS() - t1 == Approx(f.settleTimeS(10.0)).margin(0.01));
}
