// test_ascii_server.cpp — the filter and wheel engines served over TCP and a pty, byte for byte,
// with the wheel's prompt delivered when its move ends on the rig clock.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <thread>

#include "brrdf/sim/ascii_server.hpp"
#include "brrdf/sim/fw102c.hpp"
#include "brrdf/sim/varispec.hpp"
#include "protocol_test_util.hpp"

using brrdf::sim::AsciiServer;
using brrdf::sim::AsciiServerOptions;
using brrdf::sim::Fw102c;
using brrdf::sim::Fw102cConfig;
using brrdf::sim::VariSpec;
using brrdf::sim::VariSpecConfig;
using brrdf::sim::VirtualClock;
using namespace brrdf::sim::test;
using namespace std::chrono_literals;

namespace {

/// Sends `command` and expects exactly `reply` back (bounded wait).
void exchange(int fd, std::string_view command, std::string_view reply) {
  REQUIRE(sendAll(fd, command));
  CHECK(readLike(fd, reply) == reply);
}

}  // namespace

TEST_CASE("VariSpec over TCP, byte for byte", "[sim][ascii]") {
  VirtualClock clock(10.0);
  VariSpec filter(clock, VariSpecConfig{});
  AsciiServer server(clock, filter.engine(), AsciiServerOptions{"lctf", true, 0, false, {}});
  TestFd fd = connectLoopback(server.tcpPort());
  REQUIRE(fd.valid());
  exchange(fd.get(), "V?\r", "V?\rv   100  400.00  720.00 50001\r");
  exchange(fd.get(), "I1\r", "I1\r");
  exchange(fd.get(), "!", "!<");
  std::this_thread::sleep_for(clock.wallDurationUntil(filter.busyUntilS()) + 2ms);
  exchange(fd.get(), "!", "!>");
  exchange(fd.get(), "W 600.000\r", "W 600.000\r");
  exchange(fd.get(), "W?\r", "W?\rw 600.000\r");
  exchange(fd.get(), "@", "@\x03");
}

TEST_CASE("FW102C over TCP: the prompt comes when the move ends", "[sim][ascii]") {
  VirtualClock clock(10.0);
  Fw102c wheel(clock, Fw102cConfig{});
  AsciiServer server(clock, wheel.engine(), AsciiServerOptions{"wheel", true, 0, false, {}});
  TestFd fd = connectLoopback(server.tcpPort());
  REQUIRE(fd.valid());
  exchange(fd.get(), "*idn?\r", "*idn?\rTHORLABS FW102C/FW212C Filter Wheel version 1.04\r> ");
  const double t0 = clock.nowS();
  REQUIRE(sendAll(fd.get(), "pos=4\r"));
  CHECK(readLike(fd.get(), "pos=4\r") == "pos=4\r");
  // 1.5 s of rig time = 150 ms of wall at 10×; nothing else arrives before.
  CHECK(readBytes(fd.get(), 2, 1ms).empty());
  CHECK(readLike(fd.get(), "> ") == "> ");
  CHECK(clock.nowS() - t0 >= 1.5 - 1e-3);
  exchange(fd.get(), "pos?\r", "pos?\r4\r> ");
  // Pipelined: the second command is read only after the move.
  REQUIRE(sendAll(fd.get(), "pos=1\rpos?\r"));
  CHECK(readLike(fd.get(), "pos=1\r> pos?\r1\r> ") == "pos=1\r> pos?\r1\r> ");
  exchange(fd.get(), "bogus\r", "bogus\rCommand error CMD_NOT_DEFINED\r> ");
}

TEST_CASE("FW102C over a pty, with a symlink", "[sim][ascii]") {
  VirtualClock clock(1000.0);
  Fw102c wheel(clock, Fw102cConfig{});
  const auto link =
      std::filesystem::temp_directory_path() / ("brrdf-sim-wheel-" + std::to_string(::getpid()));
  AsciiServer server(clock, wheel.engine(),
                     AsciiServerOptions{"wheel", false, 0, true, link.string()});
  REQUIRE_FALSE(server.ptySlavePath().empty());
  CHECK(std::filesystem::read_symlink(link).string() == server.ptySlavePath());
  TestFd tty = openRawTty(link.string());
  REQUIRE(tty.valid());
  exchange(tty.get(), "pcount?\r", "pcount?\r6\r> ");
  exchange(tty.get(), "pos=6\r", "pos=6\r> ");
  exchange(tty.get(), "pos?\r", "pos?\r6\r> ");
  exchange(tty.get(), "pos=9\r", "pos=9\rCommand error CMD_ARG_INVALID\r> ");
}

TEST_CASE("VariSpec over a pty", "[sim][ascii]") {
  VirtualClock clock(1000.0);
  VariSpec filter(clock, VariSpecConfig{});
  AsciiServer server(clock, filter.engine(), AsciiServerOptions{"lctf", false, 0, true, {}});
  TestFd tty = openRawTty(server.ptySlavePath());
  REQUIRE(tty.valid());
  exchange(tty.get(), "V?\r", "V?\rv   100  400.00  720.00 50001\r");
  exchange(tty.get(), "@", "@\x02");
}

TEST_CASE("one TCP client at a time, like a serial line", "[sim][ascii]") {
  VirtualClock clock(1000.0);
  Fw102c wheel(clock, Fw102cConfig{});
  AsciiServer server(clock, wheel.engine(), AsciiServerOptions{"wheel", true, 0, false, {}});
  TestFd first = connectLoopback(server.tcpPort());
  exchange(first.get(), "pos?\r", "pos?\r1\r> ");
  TestFd second = connectLoopback(server.tcpPort());
  REQUIRE(second.valid());
  REQUIRE(sendAll(second.get(), "speed?\r"));
  CHECK(readBytes(second.get(), 1, 100ms).empty());  // waits in the backlog
  first.close();
  CHECK(readLike(second.get(), "speed?\r1\r> ") == "speed?\r1\r> ");
}

TEST_CASE("stop() returns promptly while a reply is deferred, a stall never prompts",
          "[sim][ascii]") {
  VirtualClock clock(1.0);  // a real-time 1.5 s move
  Fw102c wheel(clock, Fw102cConfig{});
  auto server = std::make_unique<AsciiServer>(clock, wheel.engine(),
                                              AsciiServerOptions{"wheel", true, 0, false, {}});
  TestFd fd = connectLoopback(server->tcpPort());
  REQUIRE(sendAll(fd.get(), "pos=4\r"));
  CHECK(readLike(fd.get(), "pos=4\r") == "pos=4\r");
  const auto t0 = std::chrono::steady_clock::now();
  server.reset();
  CHECK(std::chrono::steady_clock::now() - t0 < 500ms);

  VirtualClock fast(1000.0);
  Fw102c stalled(fast, Fw102cConfig{});
  stalled.setStalled(true);
  AsciiServer s2(fast, stalled.engine(), AsciiServerOptions{"wheel", true, 0, false, {}});
  TestFd fd2 = connectLoopback(s2.tcpPort());
  REQUIRE(sendAll(fd2.get(), "pos=3\r"));
  CHECK(readBytes(fd2.get(), 64, 200ms) == "pos=3\r");
  exchange(fd2.get(), "pos?\r", "pos?\r1\r> ");
}
