// test_gvcp.cpp — the simulated camera's GVCP handler, byte for byte (no sockets), and the
// packets that used to crash Aravis' ArvGvFakeCamera sent to a running GigeCamera over UDP.
//
// The handler cases use a register model of their own (gvcp::OwnedRegisterModel: Aravis'
// ArvFakeCamera with the built-in GenICam file, no network); only the "[gige]" case opens port
// 3956 on 127.0.0.1 (ctest RESOURCE_LOCK gige).
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "aravis_test_client.hpp"
#include "brrdf/sim/gige_camera.hpp"
#include "brrdf/sim/gvcp.hpp"

namespace gvcp = brrdf::sim::gvcp;
using Bytes = std::vector<std::uint8_t>;
using namespace std::chrono_literals;
using brrdf::sim::testing::Client;
using brrdf::sim::testing::takeError;

namespace {

void append16(Bytes& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v >> 8));
  b.push_back(static_cast<std::uint8_t>(v & 0xff));
}
void append32(Bytes& b, std::uint32_t v) {
  append16(b, static_cast<std::uint16_t>(v >> 16));
  append16(b, static_cast<std::uint16_t>(v & 0xffff));
}

/// A command: 0x42, flags (ack required), command, length = 4 × words, request id, the words.
Bytes command(std::uint16_t code, std::uint16_t id, std::initializer_list<std::uint32_t> words,
              std::uint8_t flags = gvcp::kFlagAckRequired) {
  Bytes b{gvcp::kKeyCode, flags};
  append16(b, code);
  append16(b, static_cast<std::uint16_t>(words.size() * 4));
  append16(b, id);
  for (const auto w : words) append32(b, w);
  return b;
}

/// An acknowledge as the spec lays it out: status, acknowledge code, length, ack id, payload words.
Bytes ack(std::uint16_t status, std::uint16_t code, std::uint16_t id, std::initializer_list<std::uint32_t> words) {
  Bytes b;
  append16(b, status);
  append16(b, code);
  append16(b, static_cast<std::uint16_t>(words.size() * 4));
  append16(b, id);
  for (const auto w : words) append32(b, w);
  return b;
}

std::uint16_t statusOf(const std::optional<Bytes>& a) {
  REQUIRE(a.has_value());
  REQUIRE(a->size() >= gvcp::kHeaderBytes);
  return static_cast<std::uint16_t>(((*a)[0] << 8) | (*a)[1]);
}

std::uint32_t word(const Bytes& b, std::size_t at) {
  return (static_cast<std::uint32_t>(b[at]) << 24) | (static_cast<std::uint32_t>(b[at + 1]) << 16) |
         (static_cast<std::uint32_t>(b[at + 2]) << 8) | static_cast<std::uint32_t>(b[at + 3]);
}

constexpr std::uint16_t kReadReg = 0x0080, kReadRegAck = 0x0081;
constexpr std::uint16_t kWriteReg = 0x0082, kWriteRegAck = 0x0083;
constexpr std::uint16_t kReadMem = 0x0084, kReadMemAck = 0x0085;
constexpr std::uint16_t kWriteMem = 0x0086, kWriteMemAck = 0x0087;
constexpr std::uint16_t kDiscovery = 0x0002, kDiscoveryAck = 0x0003;

constexpr std::uint16_t kSuccess = 0x0000, kNotImplemented = 0x8001, kInvalidParameter = 0x8002,
                        kInvalidAddress = 0x8003, kWriteProtect = 0x8004, kBadAlignment = 0x8005,
                        kAccessDenied = 0x8006, kInvalidHeader = 0x800E;

constexpr std::uint32_t kTestRegister = 0x1f0;  // ARV_FAKE_CAMERA_REGISTER_TEST, 0x12345678
constexpr std::uint32_t kExposureRegister = 0x120;

std::uintmax_t builtinXmlSize() { return std::filesystem::file_size(gvcp::builtinGenicamFile()); }
std::uint32_t xmlEndPadded() { return 0x10000u + ((static_cast<std::uint32_t>(builtinXmlSize()) + 3u) & ~3u); }

}  // namespace

TEST_CASE("GVCP handler - READREG answers the registers' values, several addresses in one packet", "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned;
  const auto reply = gvcp::handlePacket(command(kReadReg, 0x1234, {kTestRegister, 0x11c}), gvcp::Access::kReadWrite,
                                        owned.model());
  REQUIRE(reply.has_value());
  // The fake camera's test register and its default SensorWidth (2048).
  CHECK(*reply == ack(kSuccess, kReadRegAck, 0x1234, {0x12345678, 2048}));
  // A monitor may read too.
  CHECK(gvcp::handlePacket(command(kReadReg, 7, {kTestRegister}), gvcp::Access::kReadOnly, owned.model()) ==
        ack(kSuccess, kReadRegAck, 7, {0x12345678}));
  // Request id 0 (Aravis' camera locate uses it) is echoed like any other.
  CHECK(gvcp::handlePacket(command(kReadReg, 0, {kTestRegister}), gvcp::Access::kReadOnly, owned.model()) ==
        ack(kSuccess, kReadRegAck, 0, {0x12345678}));
}

TEST_CASE("GVCP handler - READMEM of the XML URL, and the XML up to its 4-byte padding", "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned;
  const auto reply =
      gvcp::handlePacket(command(kReadMem, 0x0101, {0x200, 64}), gvcp::Access::kReadWrite, owned.model());
  REQUIRE(reply.has_value());
  std::array<char, 64> url{};
  std::snprintf(url.data(), url.size(), "Local:arv-fake-camera.xml;10000;%jx", builtinXmlSize());
  Bytes expected = ack(kSuccess, kReadMemAck, 0x0101, {0x200});
  expected[5] = 4 + 64;  // length: the address and 64 bytes
  expected.insert(expected.end(), url.begin(), url.end());
  CHECK(*reply == expected);

  // The XML itself, at 0x10000: its first bytes, then its last block read past the end up to
  // the 4-byte boundary (Aravis rounds every READMEM up to 4), padded with zeros.
  std::ifstream file(gvcp::builtinGenicamFile(), std::ios::binary);
  const Bytes xml((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  const auto head = gvcp::handlePacket(command(kReadMem, 2, {0x10000, 16}), gvcp::Access::kReadOnly, owned.model());
  REQUIRE(statusOf(head) == kSuccess);
  CHECK(Bytes(head->begin() + 12, head->end()) == Bytes(xml.begin(), xml.begin() + 16));
  const std::uint32_t lastBlock = xmlEndPadded() - 8;
  const auto tail = gvcp::handlePacket(command(kReadMem, 3, {lastBlock, 8}), gvcp::Access::kReadOnly, owned.model());
  REQUIRE(statusOf(tail) == kSuccess);
  Bytes expectedTail(xml.begin() + (lastBlock - 0x10000), xml.end());
  expectedTail.resize(8, 0);
  CHECK(Bytes(tail->begin() + 12, tail->end()) == expectedTail);
  // The largest block the spec allows is served, one more word is not.
  CHECK(statusOf(gvcp::handlePacket(command(kReadMem, 4, {0x10000, 536}), gvcp::Access::kReadOnly, owned.model())) ==
        kSuccess);
}

TEST_CASE("GVCP handler - WRITEREG from the controller writes and acknowledges, from a monitor it is ACCESS_DENIED",
          "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned;
  auto& model = owned.model();
  CHECK(gvcp::handlePacket(command(kWriteReg, 0x0042, {kExposureRegister, 5000}), gvcp::Access::kReadWrite, model) ==
        ack(kSuccess, kWriteRegAck, 0x0042, {1}));  // reserved 0, index = 1 write done
  guint32 value = 0;
  arv_fake_camera_read_register(owned.camera(), kExposureRegister, &value);
  CHECK(value == 5000);

  CHECK(gvcp::handlePacket(command(kWriteReg, 0x0043, {kExposureRegister, 7777}), gvcp::Access::kReadOnly, model) ==
        ack(kAccessDenied, kWriteRegAck, 0x0043, {0}));
  CHECK(gvcp::handlePacket(command(kWriteMem, 0x0044, {kExposureRegister, 7777}), gvcp::Access::kReadOnly, model) ==
        ack(kAccessDenied, kWriteMemAck, 0x0044, {0}));
  arv_fake_camera_read_register(owned.camera(), kExposureRegister, &value);
  CHECK(value == 5000);  // untouched
  // Under another application's exclusive access not even reads are allowed; DISCOVERY is.
  CHECK(statusOf(gvcp::handlePacket(command(kReadReg, 5, {kTestRegister}), gvcp::Access::kNone, model)) ==
        kAccessDenied);
  CHECK(statusOf(gvcp::handlePacket(command(kDiscovery, 6, {}), gvcp::Access::kNone, model)) == kSuccess);

  // Several writes in one packet, WRITEMEM, and a write that asked for no acknowledge.
  CHECK(gvcp::handlePacket(command(kWriteReg, 9, {0x300, 1, 0x304, 1}), gvcp::Access::kReadWrite, model) ==
        ack(kSuccess, kWriteRegAck, 9, {2}));
  CHECK(gvcp::handlePacket(command(kWriteMem, 10, {0x130, 8, 16}), gvcp::Access::kReadWrite, model) ==
        ack(kSuccess, kWriteMemAck, 10, {8}));  // index = 8 bytes written
  CHECK(gvcp::handlePacket(command(kReadMem, 11, {0x130, 8}), gvcp::Access::kReadOnly, model) ==
        Bytes{0, 0, 0, 0x85, 0, 12, 0, 11, 0, 0, 0x01, 0x30, 0, 0, 0, 8, 0, 0, 0, 16});
  CHECK_FALSE(gvcp::handlePacket(command(kWriteReg, 12, {kExposureRegister, 6000}, 0), gvcp::Access::kReadWrite, model)
                  .has_value());
  arv_fake_camera_read_register(owned.camera(), kExposureRegister, &value);
  CHECK(value == 6000);  // done, silently
}

TEST_CASE("GVCP handler - DISCOVERY answers the bootstrap block with the identity", "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned("BRRDF-DISC-01");
  const auto reply = gvcp::handlePacket(command(kDiscovery, 0xffff, {}), gvcp::Access::kReadOnly, owned.model());
  REQUIRE(reply.has_value());
  REQUIRE(reply->size() == 8 + 0xf8);
  CHECK(Bytes(reply->begin(), reply->begin() + 8) == Bytes{0, 0, 0, kDiscoveryAck, 0, 0xf8, 0xff, 0xff});
  CHECK(std::string(reinterpret_cast<const char*>(reply->data()) + 8 + 0xd8) == "BRRDF-DISC-01");
  CHECK(std::string(reinterpret_cast<const char*>(reply->data()) + 8 + 0x48) == "Aravis");  // the model's vendor
}

TEST_CASE("GVCP handler - malformed and out-of-range commands get the spec's status, the request id echoed", "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned;
  auto& model = owned.model();
  const auto handle = [&](const Bytes& b) { return gvcp::handlePacket(b, gvcp::Access::kReadWrite, model); };

  SECTION("shorter than a header, or without the 0x42 key: no answer at all") {
    CHECK_FALSE(handle(Bytes{}).has_value());
    CHECK_FALSE(handle(Bytes{0x42, 0x01, 0x00, 0x80}).has_value());
    CHECK_FALSE(handle(Bytes{0x42, 0x01, 0x00, 0x80, 0x00, 0x00, 0x00}).has_value());
    Bytes noKey = command(kReadReg, 1, {kTestRegister});
    noKey[0] = 0x43;
    CHECK_FALSE(handle(noKey).has_value());
    CHECK_FALSE(handle(ack(kSuccess, kReadRegAck, 1, {0})).has_value());  // an acknowledge bounced back
  }
  SECTION("a truncated READREG: the header promises an address the datagram does not carry") {
    Bytes truncated = command(kReadReg, 0x0a0b, {kTestRegister});
    truncated.resize(8);
    CHECK(handle(truncated) == ack(kInvalidHeader, kReadRegAck, 0x0a0b, {}));
    // …and one that says so honestly (length 0) has no address to read.
    CHECK(handle(command(kReadReg, 0x0a0c, {})) == ack(kInvalidParameter, kReadRegAck, 0x0a0c, {}));
  }
  SECTION("the header's length lies in either direction, or is not a multiple of 4") {
    Bytes longer = command(kReadMem, 0x11, {0x200, 4});
    longer.push_back(0);
    longer.push_back(0);
    longer.push_back(0);
    longer.push_back(0);
    CHECK(handle(longer) == ack(kInvalidHeader, kReadMemAck, 0x11, {}));
    Bytes shorter = command(kReadMem, 0x12, {0x200, 4});
    shorter.pop_back();
    CHECK(handle(shorter) == ack(kInvalidHeader, kReadMemAck, 0x12, {}));
    Bytes odd{0x42, 0x01, 0x00, 0x80, 0x00, 0x02, 0x00, 0x13, 0x01, 0xf0};
    CHECK(handle(odd) == ack(kInvalidHeader, kReadRegAck, 0x13, {}));
  }
  SECTION("READMEM past the XML, or wrapping around 32 bits: INVALID_ADDRESS") {
    CHECK(handle(command(kReadMem, 0x21, {xmlEndPadded() - 4, 8})) == ack(kInvalidAddress, kReadMemAck, 0x21, {}));
    CHECK(handle(command(kReadMem, 0x22, {0x20000, 512})) == ack(kInvalidAddress, kReadMemAck, 0x22, {}));
    CHECK(handle(command(kReadMem, 0x23, {0xfffffffc, 8})) == ack(kInvalidAddress, kReadMemAck, 0x23, {}));
    CHECK(handle(command(kReadMem, 0x24, {xmlEndPadded(), 4})) == ack(kInvalidAddress, kReadMemAck, 0x24, {}));
    CHECK(handle(command(kReadReg, 0x25, {0x00100000})) == ack(kInvalidAddress, kReadRegAck, 0x25, {}));
  }
  SECTION("READMEM of 0 bytes, or of more than 536: INVALID_PARAMETER") {
    CHECK(handle(command(kReadMem, 0x31, {0x200, 0})) == ack(kInvalidParameter, kReadMemAck, 0x31, {}));
    CHECK(handle(command(kReadMem, 0x32, {0x200, 540})) == ack(kInvalidParameter, kReadMemAck, 0x32, {}));
    CHECK(handle(command(kReadMem, 0x33, {0x200, 0x00010004})) == ack(kInvalidParameter, kReadMemAck, 0x33, {}));
    CHECK(handle(command(kReadMem, 0x34, {0x200})) == ack(kInvalidParameter, kReadMemAck, 0x34, {}));
  }
  SECTION("unaligned addresses and sizes: BAD_ALIGNMENT") {
    CHECK(handle(command(kReadMem, 0x41, {0x201, 4})) == ack(kBadAlignment, kReadMemAck, 0x41, {}));
    CHECK(handle(command(kReadMem, 0x42, {0x200, 6})) == ack(kBadAlignment, kReadMemAck, 0x42, {}));
    CHECK(handle(command(kReadReg, 0x43, {0x102})) == ack(kBadAlignment, kReadRegAck, 0x43, {}));
    CHECK(handle(command(kWriteReg, 0x44, {0x102, 1})) == ack(kBadAlignment, kWriteRegAck, 0x44, {0}));
    CHECK(handle(command(kWriteMem, 0x45, {0x131, 1})) == ack(kBadAlignment, kWriteMemAck, 0x45, {0}));
  }
  SECTION("unknown and unsupported commands: NOT_IMPLEMENTED") {
    CHECK(handle(command(0x1234, 0x51, {})) == ack(kNotImplemented, 0x1235, 0x51, {}));
    CHECK(handle(command(0x0040, 0x52, {0, 1, 2})) == ack(kNotImplemented, 0x0041, 0x52, {}));  // PACKETRESEND
    CHECK(handle(command(0x0004, 0x53, {})) == ack(kNotImplemented, 0x0005, 0x53, {}));        // FORCEIP
  }
  SECTION("writes to read-only registers and the XML: WRITE_PROTECT, nothing written") {
    CHECK(handle(command(kWriteReg, 0x61, {0x48, 0x41414141})) == ack(kWriteProtect, kWriteRegAck, 0x61, {0}));
    CHECK(handle(command(kWriteReg, 0x62, {0x10000, 0})) == ack(kWriteProtect, kWriteRegAck, 0x62, {0}));
    CHECK(handle(command(kWriteMem, 0x63, {0x1fc, 1, 2})) == ack(kWriteProtect, kWriteMemAck, 0x63, {0}));
    CHECK(handle(command(kWriteReg, 0x64, {0x00100000, 0})) == ack(kInvalidAddress, kWriteRegAck, 0x64, {0}));
    CHECK(handle(command(kWriteMem, 0x65, {0xfffffffc, 1, 2})) == ack(kInvalidAddress, kWriteMemAck, 0x65, {0}));
    CHECK(handle(command(kWriteMem, 0x66, {0x200})) == ack(kInvalidParameter, kWriteMemAck, 0x66, {0}));
    CHECK(handle(command(kReadMem, 0x67, {0x48, 8})) == Bytes{0, 0, 0, 0x85, 0, 12, 0, 0x67, 0, 0, 0, 0x48, 'A', 'r',
                                                              'a', 'v', 'i', 's', 0, 0});
    CHECK(handle(command(kReadMem, 0x68, {0x1fc, 4})) == Bytes{0, 0, 0, 0x85, 0, 8, 0, 0x68, 0, 0, 0x01, 0xfc, 0, 0,
                                                               0, 0});
  }
  SECTION("several addresses: the ones before the failing one are done, the ack says how many") {
    CHECK(handle(command(kReadReg, 0x71, {kTestRegister, 0x00100000, kTestRegister})) ==
          ack(kInvalidAddress, kReadRegAck, 0x71, {0x12345678}));
    CHECK(handle(command(kWriteReg, 0x72, {kExposureRegister, 4321, 0x48, 0, 0x300, 1})) ==
          ack(kWriteProtect, kWriteRegAck, 0x72, {1}));
    guint32 value = 0;
    arv_fake_camera_read_register(owned.camera(), kExposureRegister, &value);
    CHECK(value == 4321);
    arv_fake_camera_read_register(owned.camera(), 0x300, &value);
    CHECK(value == 0);  // after the failing write: not done
    // More than 135 registers (540 bytes) in one READREG, more than 67 writes: INVALID_PARAMETER.
    Bytes many{0x42, 0x01, 0x00, 0x80, 0x02, 0x20, 0x00, 0x73};  // length 544
    many.resize(8 + 544, 0);
    CHECK(handle(many) == ack(kInvalidParameter, kReadRegAck, 0x73, {}));
  }
}

TEST_CASE("GVCP handler - every input is answered safely, with its request id and a consistent length", "[sim][gvcp]") {
  gvcp::OwnedRegisterModel owned;
  auto& model = owned.model();
  std::mt19937 random(20240611);
  const std::array<gvcp::Access, 3> accesses{gvcp::Access::kReadWrite, gvcp::Access::kReadOnly, gvcp::Access::kNone};
  const std::array<std::uint16_t, 8> commands{kDiscovery, kReadReg, kWriteReg, kReadMem, kWriteMem, 0x0040, 0x0004, 0x00c0};
  std::size_t answered = 0;
  for (int i = 0; i < 20000; ++i) {
    // Mostly plausible headers (key, a known command, a length near the truth), then random bytes.
    Bytes b(random() % 64);
    for (auto& x : b) x = static_cast<std::uint8_t>(random());
    if (b.size() >= 8 && random() % 4 != 0) {
      b[0] = gvcp::kKeyCode;
      b[1] |= gvcp::kFlagAckRequired;
      const std::uint16_t c = commands[random() % commands.size()];
      b[2] = static_cast<std::uint8_t>(c >> 8);
      b[3] = static_cast<std::uint8_t>(c & 0xff);
      const std::size_t length = random() % 2 == 0 ? b.size() - 8 : random() % 64;
      b[4] = static_cast<std::uint8_t>(length >> 8);
      b[5] = static_cast<std::uint8_t>(length & 0xff);
      if (b.size() >= 12 && random() % 2 == 0) {  // an address near the end of the space
        const std::uint32_t a = xmlEndPadded() - static_cast<std::uint32_t>(random() % 16) * 4;
        b[8] = static_cast<std::uint8_t>(a >> 24);
        b[9] = static_cast<std::uint8_t>(a >> 16);
        b[10] = static_cast<std::uint8_t>(a >> 8);
        b[11] = static_cast<std::uint8_t>(a);
      }
    }
    const auto reply = gvcp::handlePacket(b, accesses[random() % accesses.size()], model);
    if (!reply) continue;
    ++answered;
    REQUIRE(reply->size() >= 8);
    REQUIRE(reply->size() <= gvcp::kMaxAckBytes);
    CHECK(((*reply)[4] << 8 | (*reply)[5]) == static_cast<int>(reply->size() - 8));
    CHECK((*reply)[6] == b[6]);
    CHECK((*reply)[7] == b[7]);
  }
  CHECK(answered > 1000);
  // The model still answers as before.
  CHECK(gvcp::handlePacket(command(kReadReg, 1, {kTestRegister}), gvcp::Access::kReadOnly, model) ==
        ack(kSuccess, kReadRegAck, 1, {0x12345678}));
}

namespace {

/// A raw GVCP client on 127.0.0.1: sends bytes to port 3956, returns the answer to that request id.
class RawSocket {
public:
  RawSocket() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    REQUIRE(fd_ >= 0);
    timeval tv{0, 200'000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawSocket() { ::close(fd_); }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;

  std::optional<Bytes> exchange(const Bytes& datagram) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(gvcp::kPort);
    inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
    sockaddr dest{};
    std::memcpy(&dest, &to, sizeof to);
    if (::sendto(fd_, datagram.data(), datagram.size(), 0, &dest, sizeof to) != static_cast<ssize_t>(datagram.size()))
      return std::nullopt;
    Bytes reply(1024);
    for (;;) {  // an answer to this request (the id), or nothing within 200 ms
      const ssize_t n = ::recv(fd_, reply.data(), reply.size(), 0);
      if (n < 8) return std::nullopt;
      if (datagram.size() >= 8 && reply[6] == datagram[6] && reply[7] == datagram[7]) {
        reply.resize(static_cast<std::size_t>(n));
        return reply;
      }
    }
  }

private:
  int fd_ = -1;
};

}  // namespace

TEST_CASE("the packets that crashed Aravis' fake camera get error acknowledges, and an Aravis client still works",
          "[sim][gige]") {
  brrdf::sim::GigeCameraOptions options;
  options.interfaceName = "lo";
  options.widthPx = 64;
  options.heightPx = 48;
  brrdf::sim::GigeCamera cam(options, [](const brrdf::sim::FrameRequest&, std::span<std::uint16_t> pixels) {
    for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::uint16_t>(i * 7);
  });
  REQUIRE(cam.running());

  RawSocket raw;
  // ArvGvFakeCamera read past the XML (memcpy of "size − address" bytes) or past its 64 KiB.
  CHECK(statusOf(raw.exchange(command(kReadMem, 0x101, {0x20000, 512}))) == kInvalidAddress);
  CHECK(statusOf(raw.exchange(command(kReadMem, 0x102, {xmlEndPadded() - 4, 8}))) == kInvalidAddress);
  CHECK(statusOf(raw.exchange(command(kReadMem, 0x103, {0xfffffff0, 512}))) == kInvalidAddress);
  CHECK(statusOf(raw.exchange(command(kReadReg, 0x104, {0x00100000}))) == kInvalidAddress);
  CHECK(statusOf(raw.exchange(command(kReadMem, 0x105, {0x200, 0xffff}))) == kInvalidParameter);
  CHECK(statusOf(raw.exchange(command(kReadMem, 0x106, {0x200, 0}))) == kInvalidParameter);
  CHECK(statusOf(raw.exchange(command(kWriteMem, 0x107, {0xfffffffc, 1, 2}))) == kInvalidAddress);
  CHECK(statusOf(raw.exchange(command(kWriteReg, 0x108, {0xfffffff0, 1}))) == kInvalidAddress);
  Bytes truncated = command(kReadReg, 0x109, {kTestRegister});
  truncated.resize(8);
  CHECK(statusOf(raw.exchange(truncated)) == kInvalidHeader);
  CHECK_FALSE(raw.exchange(Bytes{0x42, 0x01, 0x00, 0x84}).has_value());  // 4 bytes: no answer
  CHECK(statusOf(raw.exchange(command(0x00c0, 0x10a, {1, 2, 3}))) == kNotImplemented);
  REQUIRE(cam.running());

  // Unicast DISCOVERY names the camera.
  const auto discovery = raw.exchange(command(kDiscovery, 0x10b, {}));
  REQUIRE(statusOf(discovery) == kSuccess);
  REQUIRE(discovery->size() == 8 + 0xf8);
  CHECK(std::string(reinterpret_cast<const char*>(discovery->data()) + 8 + 0x68) == "SimCam");
  CHECK(word(*discovery, 8 + 0x24) == 0x7f000001);  // current IP address 127.0.0.1

  // A real client: opens, is controller, reads the model name and gets a frame.
  Client client(cam.address());
  REQUIRE(client.isController());
  GError* error = nullptr;
  const char* model = arv_camera_get_model_name(client.camera(), &error);
  INFO(takeError(error));
  REQUIRE(model != nullptr);
  CHECK(std::string(model) == "SimCam");
  // The raw socket is a monitor now: its write is refused, its read answered.
  CHECK(statusOf(raw.exchange(command(kWriteReg, 0x10c, {kExposureRegister, 1234}))) == kAccessDenied);
  CHECK(statusOf(raw.exchange(command(kReadReg, 0x10d, {kExposureRegister}))) == kSuccess);
  client.set("TriggerMode", "On");
  client.setExposureUs(12345.0);
  client.start();
  REQUIRE(client.trigger());
  const auto frame = client.pop(2s);
  REQUIRE(frame.has_value());
  CHECK(frame->status == ARV_BUFFER_STATUS_SUCCESS);
  CHECK(frame->width == 64);
  CHECK(frame->height == 48);
  REQUIRE(frame->bytes.size() == 64u * 48u * 2u);
  CHECK(frame->bytes[2 * 5] == 35);  // pixel 5 = 35, little-endian Mono16
  CHECK(cam.framesSent() == 1);
}
