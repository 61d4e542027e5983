// fuzz_sim_modbus.cpp — brrdf-sim's Modbus TCP server (the turntable) on arbitrary bytes from
// one client connection; the server is the real one, listening on 127.0.0.1, and keeps its
// state from input to input as a running brrdf-sim does. Property: whatever a connection sent,
// the server is still up afterwards and answers a well-formed read of the drive's alarm and
// output-status registers on another connection (brrdfd's, which must never be blocked by a
// stranger's garbage).
#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <memory>

#include "brrdf/sim/clock.hpp"
#include "brrdf/sim/modbus_server.hpp"
#include "brrdf/sim/turntable.hpp"
#include "fuzz_support.hpp"

namespace {
using brrdf::fuzz::require;

struct Server {
  brrdf::sim::VirtualClock clock = brrdf::sim::VirtualClock::stepped();
  brrdf::sim::Turntable table{clock};
  brrdf::sim::ModbusServer server{table, brrdf::sim::ModbusServerOptions{}};
  modbus_t* checker = nullptr;

  Server() {
    checker = modbus_new_tcp("127.0.0.1", server.tcpPort());
    require(checker != nullptr && modbus_connect(checker) == 0, "the checking client connects");
    modbus_set_slave(checker, 1);
    modbus_set_response_timeout(checker, 2, 0);
  }
};

Server& server() {
  static Server s;
  return s;
}

void sendAsStranger(std::uint16_t port, const std::uint8_t* data, std::size_t size) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  require(fd >= 0, "a socket");
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) == 0) {
    (void)!::send(fd, data, size, MSG_NOSIGNAL);
    ::shutdown(fd, SHUT_WR);
    // Read what it answers until it closes or goes quiet (a partial frame gets no answer).
    std::array<char, 512> reply{};
    pollfd p{fd, POLLIN, 0};
    while (::poll(&p, 1, 20) > 0 && ::recv(fd, reply.data(), reply.size(), 0) > 0) {
    }
  }
  ::close(fd);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Server& s = server();
  sendAsStranger(s.server.tcpPort(), data, size);
  std::array<std::uint16_t, 4> regs{};
  const int n = modbus_read_registers(s.checker, brrdf::sim::az_reg::kOutputStatus, 4, regs.data());
  require(n == 4, "the server still answers brrdfd's read of the output status and alarm");
  return 0;
}
