// fuzz_gvcp.cpp — brrdf-sim's GVCP handler (the simulated camera's control channel) on
// arbitrary datagrams, with the access a controller, a monitor or a stranger has (the first
// input byte). The register model is kept from input to input, as a running camera keeps its
// registers. Properties: an acknowledge is never longer than the largest the spec allows
// (DISCOVERY aside), is the acknowledge of the command sent (command + 1) and echoes its request
// id; a stranger without access changes no register; and whatever was sent, a well-formed READREG
// of the image width still succeeds.
#include <algorithm>
#include <array>

#include "brrdf/sim/gvcp.hpp"
#include "fuzz_support.hpp"

namespace {
using namespace brrdf::sim;
using brrdf::fuzz::require;

gvcp::RegisterModel& model() {
  static gvcp::OwnedRegisterModel owned;
  return owned.model();
}

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

/// READREG of one address (the GenICam Width register of the fake camera at 0x100).
std::array<std::uint8_t, 12> readWidth() {
  return {gvcp::kKeyCode, gvcp::kFlagAckRequired, 0x00, 0x80, 0x00, 0x04, 0x12, 0x34, 0x00, 0x00, 0x01, 0x00};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  gvcp::RegisterModel& m = model();
  const gvcp::Access access = data[0] % 3 == 0 ? gvcp::Access::kReadWrite : data[0] % 3 == 1 ? gvcp::Access::kReadOnly : gvcp::Access::kNone;
  const std::span<const std::uint8_t> datagram(data + 1, size - 1);

  std::vector<std::uint8_t> before;
  if (access != gvcp::Access::kReadWrite) {
    before.resize(gvcp::RegisterModel::kRegisterBytes);
    require(m.read(0, before), "the whole register space reads");
  }
  const std::optional<std::vector<std::uint8_t>> ack = gvcp::handlePacket(datagram, access, m);
  if (ack) {
    require(ack->size() >= gvcp::kHeaderBytes, "an acknowledge has a header");
    require(datagram.size() >= gvcp::kHeaderBytes, "only a datagram with a header is acknowledged");
    const std::uint16_t command = be16(datagram.data() + 2);
    const std::uint16_t answered = be16(ack->data() + 2);
    if (command != static_cast<std::uint16_t>(gvcp::Command::kDiscovery))
      require(ack->size() <= gvcp::kHeaderBytes + 4 + gvcp::kMaxMemoryBlock, "an acknowledge fits one 576-byte datagram");
    if (gvcp::ackStatus(*ack) == gvcp::Status::kSuccess)
      require(answered == command + 1, "a successful acknowledge answers the command sent");
    require(be16(ack->data() + 6) == be16(datagram.data() + 6), "an acknowledge echoes the request id");
  }
  if (access != gvcp::Access::kReadWrite) {
    std::vector<std::uint8_t> after(gvcp::RegisterModel::kRegisterBytes);
    require(m.read(0, after), "the whole register space reads");
    require(std::equal(before.begin(), before.end(), after.begin()), "a sender without write access changes no register");
  }
  const auto probe = readWidth();
  const auto width = gvcp::handlePacket(probe, gvcp::Access::kReadWrite, m);
  require(width && gvcp::ackStatus(*width) == gvcp::Status::kSuccess, "a READREG of Width still succeeds");
  return 0;
}
