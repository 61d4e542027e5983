// gvcp.cpp — the device side of GVCP, validated, on Aravis' fake-camera register model.
//
// Written from the GigE Vision 2.0 message layouts (command header: key 0x42, flags, command,
// length, req_id; acknowledge header: status, acknowledge, length, ack_id; all big-endian).
// Every field is checked before it is used, and the model is only ever accessed inside the
// ranges RegisterModel::readable()/writable() accept — Aravis' own handler checked neither the
// datagram length nor addresses and sizes, and one short packet crashed the process.
#include "brrdf/sim/gvcp.hpp"

#include <arv.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace brrdf::sim::gvcp {
namespace {

struct Range {
  std::uint32_t begin, end;  // [begin, end)
};

// Registers a client may read but not write (GigE Vision 2.0 bootstrap registers, table 28-1,
// and the camera's read-only features of brrdf-sim-camera.xml).
// The first URL field (0x200–0x3ff) is only read-only up to 0x300: Aravis' fake-camera register
// map, and so ours, puts the trigger registers at 0x300–0x30c inside it.
constexpr std::array<Range, 11> kReadOnly = {{
    {0x0000, 0x0014},  // version, device mode, MAC address, supported IP configuration
    {0x0018, 0x00e8},  // current IP address / subnet / gateway, vendor, model, version, info, serial
    {0x0200, 0x0300},  // first XML URL (the "Local:…;10000;<size>" string and more)
    {0x0400, 0x0600},  // second XML URL
    {0x0600, 0x0604},  // number of network interfaces
    {0x0900, 0x090c},  // number of message channels, stream channels, action signals
    {0x0910, 0x0938},  // active links, stream/message channel capabilities, GVCP capability
    {0x093c, 0x0944},  // timestamp tick frequency (high, low)
    {0x0948, 0x0950},  // latched timestamp value (high, low)
    {0x0118, 0x0120},  // SensorHeight, SensorWidth
    {0x0140, 0x0144},  // DeviceTemperature
}};

std::uint16_t get16(std::span<const std::uint8_t> b, std::size_t at) {
  return static_cast<std::uint16_t>((b[at] << 8) | b[at + 1]);
}
std::uint32_t get32(std::span<const std::uint8_t> b, std::size_t at) {
  return (static_cast<std::uint32_t>(b[at]) << 24) | (static_cast<std::uint32_t>(b[at + 1]) << 16) |
         (static_cast<std::uint32_t>(b[at + 2]) << 8) | static_cast<std::uint32_t>(b[at + 3]);
}
void put16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v >> 8));
  out.push_back(static_cast<std::uint8_t>(v & 0xff));
}
void put32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  put16(out, static_cast<std::uint16_t>(v >> 16));
  put16(out, static_cast<std::uint16_t>(v & 0xffff));
}

/// What a command produced: the status and the acknowledge's payload.
struct Outcome {
  Status status = Status::kSuccess;
  std::vector<std::uint8_t> payload;
};

Outcome fail(Status s) { return Outcome{s, {}}; }

Outcome discovery(std::span<const std::uint8_t> body, const RegisterModel& model) {
  if (!body.empty()) return fail(Status::kInvalidParameter);
  Outcome o;
  o.payload.resize(RegisterModel::kDiscoveryDataBytes);
  model.read(0, o.payload);
  return o;
}

Outcome readRegisters(std::span<const std::uint8_t> body, Access access, const RegisterModel& model) {
  if (body.empty() || body.size() > kMaxRegisterPayload) return fail(Status::kInvalidParameter);
  if (access == Access::kNone) return fail(Status::kAccessDenied);
  Outcome o;
  o.payload.reserve(body.size());
  for (std::size_t at = 0; at < body.size(); at += 4) {
    const std::uint32_t address = get32(body, at);
    if (address % 4 != 0) return Outcome{Status::kBadAlignment, std::move(o.payload)};
    if (!model.readable(address, 4)) return Outcome{Status::kInvalidAddress, std::move(o.payload)};
    put32(o.payload, model.readRegister(address));
  }
  return o;
}

/// WRITEREG_ACK / WRITEMEM_ACK payload: reserved (16 bits), index (16 bits).
Outcome indexAck(Status s, std::size_t index) {
  Outcome o{s, {}};
  put16(o.payload, 0);
  put16(o.payload, static_cast<std::uint16_t>(index));
  return o;
}

Outcome writeRegisters(std::span<const std::uint8_t> body, Access access, RegisterModel& model) {
  // index = writes done; on an error, the index of the failing write (the ones before it stay
  // written, as on a device).
  if (body.empty() || body.size() % 8 != 0 || body.size() > kMaxRegisterPayload)
    return indexAck(Status::kInvalidParameter, 0);
  if (access != Access::kReadWrite) return indexAck(Status::kAccessDenied, 0);
  const std::size_t n = body.size() / 8;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t address = get32(body, i * 8);
    if (address % 4 != 0) return indexAck(Status::kBadAlignment, i);
    if (!model.readable(address, 4)) return indexAck(Status::kInvalidAddress, i);
    if (!model.writable(address, 4)) return indexAck(Status::kWriteProtect, i);
    model.write(address, body.subspan(i * 8 + 4, 4));
  }
  return indexAck(Status::kSuccess, n);
}

Outcome readMemory(std::span<const std::uint8_t> body, Access access, const RegisterModel& model) {
  // address (32 bits), reserved (16 bits), count (16 bits); a nonzero reserved field reads as a
  // count beyond the limit.
  if (body.size() != 8) return fail(Status::kInvalidParameter);
  const std::uint32_t address = get32(body, 0);
  const std::uint32_t count = get32(body, 4);
  if (count == 0 || count > kMaxMemoryBlock) return fail(Status::kInvalidParameter);
  if (access == Access::kNone) return fail(Status::kAccessDenied);
  if (address % 4 != 0 || count % 4 != 0) return fail(Status::kBadAlignment);
  if (!model.readable(address, count)) return fail(Status::kInvalidAddress);
  Outcome o;
  put32(o.payload, address);
  o.payload.resize(4 + count);
  model.read(address, std::span<std::uint8_t>(o.payload).subspan(4));
  return o;
}

Outcome writeMemory(std::span<const std::uint8_t> body, Access access, RegisterModel& model) {
  // address (32 bits), then the data (a multiple of 4 bytes: the header check saw to that);
  // index = bytes written, all or none.
  if (body.size() < 8 || body.size() - 4 > kMaxMemoryBlock) return indexAck(Status::kInvalidParameter, 0);
  if (access != Access::kReadWrite) return indexAck(Status::kAccessDenied, 0);
  const std::uint32_t address = get32(body, 0);
  const auto data = body.subspan(4);
  const auto size = static_cast<std::uint32_t>(data.size());
  if (address % 4 != 0) return indexAck(Status::kBadAlignment, 0);
  if (!model.readable(address, size)) return indexAck(Status::kInvalidAddress, 0);
  if (!model.writable(address, size)) return indexAck(Status::kWriteProtect, 0);
  model.write(address, data);
  return indexAck(Status::kSuccess, size);
}

}  // namespace

RegisterModel::RegisterModel(ArvFakeCamera* camera) : camera_(camera) {
  if (camera_ == nullptr) throw std::invalid_argument("gvcp::RegisterModel: no fake camera");
  size_t size = 0;
  xml_ = arv_fake_camera_get_genicam_xml(camera_, &size);
  xmlSize_ = xml_ != nullptr ? size : 0;
}

bool RegisterModel::readable(std::uint32_t address, std::uint32_t size) const noexcept {
  if (size == 0) return false;
  const std::uint64_t end = static_cast<std::uint64_t>(address) + size;  // no 32-bit wrap
  const std::uint64_t limit = std::uint64_t{kXmlAddress} + ((xmlSize_ + 3u) & ~std::size_t{3});
  return end <= limit;
}

bool RegisterModel::writable(std::uint32_t address, std::uint32_t size) const noexcept {
  if (size == 0) return false;
  const std::uint64_t end = static_cast<std::uint64_t>(address) + size;
  if (end > kRegisterBytes) return false;  // the XML is read-only
  return std::none_of(kReadOnly.begin(), kReadOnly.end(),
                      [&](const Range& r) { return address < r.end && end > r.begin; });
}

bool RegisterModel::read(std::uint32_t address, std::span<std::uint8_t> out) const {
  const auto size = static_cast<std::uint32_t>(out.size());
  if (out.size() > 0xffffffffu || !readable(address, size)) return false;
  std::size_t done = 0;
  if (address < kRegisterBytes) {  // the register part: inside Aravis' 64 KiB
    const std::uint32_t n = std::min<std::uint32_t>(size, kRegisterBytes - address);
    arv_fake_camera_read_memory(camera_, address, n, out.data());
    done = n;
  }
  if (done < out.size()) {  // the XML part, then the zero padding up to the 4-byte boundary
    const std::size_t offset = static_cast<std::size_t>(address) + done - kXmlAddress;
    const std::size_t fromXml = offset < xmlSize_ ? std::min(out.size() - done, xmlSize_ - offset) : 0;
    std::uint8_t* to = out.data() + done;
    if (fromXml > 0) std::memcpy(to, xml_ + offset, fromXml);
    std::memset(to + fromXml, 0, out.size() - done - fromXml);
  }
  return true;
}

bool RegisterModel::write(std::uint32_t address, std::span<const std::uint8_t> data) {
  if (data.size() > 0xffffffffu || !writable(address, static_cast<std::uint32_t>(data.size()))) return false;
  return arv_fake_camera_write_memory(camera_, address, static_cast<guint32>(data.size()), data.data()) != FALSE;
}

std::uint32_t RegisterModel::readRegister(std::uint32_t address) const {
  std::array<std::uint8_t, 4> be{};
  if (!read(address, be)) return 0;
  return get32(be, 0);
}

OwnedRegisterModel::OwnedRegisterModel(const std::string& serialNumber, const std::string& genicamFile) {
  if (serialNumber.empty() || serialNumber.size() >= 16)
    throw std::runtime_error("gvcp::OwnedRegisterModel: serial number must have 1…15 characters");
  const std::string path = genicamFile.empty() ? builtinGenicamFile() : genicamFile;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw std::runtime_error("gvcp::OwnedRegisterModel: GenICam file '" + path + "' not found");
  camera_ = arv_fake_camera_new_full(serialNumber.c_str(), path.c_str());
  if (camera_ == nullptr) throw std::runtime_error("gvcp::OwnedRegisterModel: Aravis refused to create the fake camera");
  model_.emplace(camera_);
}

OwnedRegisterModel::~OwnedRegisterModel() {
  model_.reset();
  if (camera_ != nullptr) g_object_unref(camera_);
}

std::string builtinGenicamFile() {
  std::vector<std::filesystem::path> candidates;
  if (const char* env = std::getenv("BRRDF_SIM_CAMERA_XML")) candidates.emplace_back(env);
#ifdef BRRDF_SIM_DATA_DIR
  candidates.emplace_back(std::filesystem::path(BRRDF_SIM_DATA_DIR) / "brrdf-sim-camera.xml");
#endif
  // The source tree, relative to this file (the build tree runs from it).
  candidates.emplace_back(std::filesystem::path(__FILE__).parent_path().parent_path() / "data" /
                          "brrdf-sim-camera.xml");
  std::string tried;
  for (const auto& path : candidates) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(path, ec)) return path.string();
    tried += (tried.empty() ? "" : ", ") + path.string();
  }
  throw std::runtime_error("built-in GenICam file not found (tried " + tried + "; set BRRDF_SIM_CAMERA_XML)");
}

std::optional<Status> ackStatus(std::span<const std::uint8_t> ack) {
  if (ack.size() < kHeaderBytes) return std::nullopt;
  return static_cast<Status>(get16(ack, 0));
}

std::optional<std::vector<std::uint8_t>> handlePacket(std::span<const std::uint8_t> datagram, Access access,
                                                      RegisterModel& model) {
  // Nothing to answer without a header, nor to a datagram that is not a GVCP command (an
  // acknowledge bounced back, another protocol on the port): no key, no reply.
  if (datagram.size() < kHeaderBytes || datagram[0] != kKeyCode) return std::nullopt;
  const std::uint8_t flags = datagram[1];
  const std::uint16_t command = get16(datagram, 2);
  const std::uint16_t length = get16(datagram, 4);
  const std::uint16_t requestId = get16(datagram, 6);
  const auto body = datagram.subspan(kHeaderBytes);

  Outcome outcome;
  if (length != body.size() || length % 4 != 0) {
    outcome = fail(Status::kInvalidHeader);  // the length field lies, or is not 32-bit aligned
  } else {
    switch (static_cast<Command>(command)) {
      case Command::kDiscovery: outcome = discovery(body, model); break;
      case Command::kReadReg: outcome = readRegisters(body, access, model); break;
      case Command::kWriteReg: outcome = writeRegisters(body, access, model); break;
      case Command::kReadMem: outcome = readMemory(body, access, model); break;
      case Command::kWriteMem: outcome = writeMemory(body, access, model); break;
      default: outcome = fail(Status::kNotImplemented); break;  // PACKETRESEND, FORCEIP, EVENT, ACTION…
    }
  }
  if ((flags & kFlagAckRequired) == 0) return std::nullopt;  // done, and no acknowledge wanted

  std::vector<std::uint8_t> ack;
  ack.reserve(kHeaderBytes + outcome.payload.size());
  put16(ack, static_cast<std::uint16_t>(outcome.status));
  put16(ack, static_cast<std::uint16_t>(command | 1u));  // the acknowledge of a command is command + 1
  put16(ack, static_cast<std::uint16_t>(outcome.payload.size()));
  put16(ack, requestId);
  ack.insert(ack.end(), outcome.payload.begin(), outcome.payload.end());
  return ack;
}

}  // namespace brrdf::sim::gvcp
