// gvcp.hpp — GigE Vision Control Protocol (GVCP) on the simulated camera's register model.
//
// handlePacket() is the whole device side of GVCP for one datagram: it parses and validates
// the command (GigE Vision 2.0 §15–16), reads or writes the register model and returns the
// acknowledge to send. It has no sockets, no clock and no thread: GigeCamera calls it from its
// serving thread, a fuzz target with arbitrary bytes. Who may write (the controller / anyone
// while no controller holds the channel) is the caller's decision, passed in as Access.
//
// The register model is Aravis' ArvFakeCamera: 64 KiB of registers from 0x0000 (the GigE Vision
// bootstrap registers and the camera's own, arvfakecamera.h) and the GenICam XML from 0x10000
// (the "Local:" URL at 0x200 names that address and the size). docs/sim-camera.md has the table
// of what is validated and which status answers what.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

// Aravis' type (arvfakecamera.h declares the same typedef); no Aravis header needed here.
typedef struct _ArvFakeCamera ArvFakeCamera;  // NOLINT(modernize-use-using): must match Aravis' C typedef

namespace brrdf::sim::gvcp {

inline constexpr std::uint16_t kPort = 3956;           ///< UDP port of the device's control channel
inline constexpr std::uint8_t kKeyCode = 0x42;         ///< first byte of every command
inline constexpr std::uint8_t kFlagAckRequired = 0x01; ///< command flag: the sender wants an acknowledge
inline constexpr std::size_t kHeaderBytes = 8;         ///< command and acknowledge header
/// Largest READMEM / WRITEMEM data block: what fits, with the GVCP header and the address, in
/// a 576-byte IP datagram (576 − 20 IP − 8 UDP − 8 GVCP − 4 address).
inline constexpr std::uint32_t kMaxMemoryBlock = 536;
/// Largest READREG / WRITEREG payload: 576 − 20 − 8 − 8 bytes (135 reads, 67 writes).
inline constexpr std::uint32_t kMaxRegisterPayload = 540;
/// Largest acknowledge handlePacket() returns: a full READMEM_ACK or READREG_ACK.
inline constexpr std::size_t kMaxAckBytes = kHeaderBytes + 4 + kMaxMemoryBlock;

/// Command codes (GigE Vision 2.0 §16; the acknowledge of each is the command + 1).
enum class Command : std::uint16_t {
  kDiscovery = 0x0002,
  kForceIp = 0x0004,
  kPacketResend = 0x0040,
  kReadReg = 0x0080,
  kWriteReg = 0x0082,
  kReadMem = 0x0084,
  kWriteMem = 0x0086,
};

/// GEV status codes, the first 16 bits of an acknowledge (Aravis' arvgvcpprivate.h ArvGvcpError
/// is the low byte, e.g. ARV_GVCP_ERROR_INVALID_ACCESS 0x03 = GEV_STATUS_INVALID_ADDRESS).
enum class Status : std::uint16_t {
  kSuccess = 0x0000,
  kNotImplemented = 0x8001,    ///< unknown or unsupported command
  kInvalidParameter = 0x8002,  ///< a count of 0, more than the spec allows, a payload of the wrong size
  kInvalidAddress = 0x8003,    ///< an address (or address + count) outside the registers and the XML
  kWriteProtect = 0x8004,      ///< a write to a read-only register or to the XML
  kBadAlignment = 0x8005,      ///< an address or a count that is not a multiple of 4
  kAccessDenied = 0x8006,      ///< a write from an application that is not the controller
  kBusy = 0x8007,
  kInvalidHeader = 0x800E,     ///< the header's length field disagrees with the datagram
  kError = 0x8FFF,
};

/// What the sender of a datagram may do, decided by whoever tracks the controller.
enum class Access {
  kReadWrite,  ///< the controller (holds the control channel), or anyone while nobody holds it
  kReadOnly,   ///< a monitor: another application holds the control channel
  kNone,       ///< another application holds exclusive access: DISCOVERY only
};

/// Aravis' fake-camera memory as GVCP addresses it. Borrows the camera (it must outlive this).
/// Readable: registers [0, 0x10000) and the XML [0x10000, 0x10000 + size rounded up to 4)
/// (the padding reads 0: Aravis rounds every READMEM up to 4 bytes, so the XML's last block
/// reads up to 3 bytes past its end). Writable: the registers except the read-only bootstrap
/// fields (version, MAC, addresses, names, URLs, capabilities, tick frequency) and the camera's
/// read-only SensorWidth/SensorHeight/DeviceTemperature; never the XML.
class RegisterModel {
public:
  static constexpr std::uint32_t kRegisterBytes = 0x10000;  ///< ARV_FAKE_CAMERA_MEMORY_SIZE
  static constexpr std::uint32_t kXmlAddress = kRegisterBytes;
  /// The bootstrap block DISCOVERY_ACK carries: version … user-defined name (0x0000–0x00f7).
  static constexpr std::uint32_t kDiscoveryDataBytes = 0xf8;

  explicit RegisterModel(ArvFakeCamera* camera);

  [[nodiscard]] ArvFakeCamera* camera() const noexcept { return camera_; }
  [[nodiscard]] std::size_t xmlBytes() const noexcept { return xmlSize_; }
  /// True if every byte of [address, address + size) can be read (size 0: false).
  [[nodiscard]] bool readable(std::uint32_t address, std::uint32_t size) const noexcept;
  /// True if every byte of [address, address + size) may be written (size 0: false).
  [[nodiscard]] bool writable(std::uint32_t address, std::uint32_t size) const noexcept;
  /// Copies [address, address + out.size()) into out. Returns false (out untouched) unless readable().
  bool read(std::uint32_t address, std::span<std::uint8_t> out) const;
  /// Stores data at address. Returns false (nothing written) unless writable().
  bool write(std::uint32_t address, std::span<const std::uint8_t> data);
  /// A 32-bit big-endian register, 0 if not readable.
  [[nodiscard]] std::uint32_t readRegister(std::uint32_t address) const;

private:
  ArvFakeCamera* camera_;
  const char* xml_ = nullptr;
  std::size_t xmlSize_ = 0;
};

/// An ArvFakeCamera of its own with its RegisterModel — no sockets, no thread: for fuzz targets
/// and tests. The GenICam file defaults to the built-in one (builtinGenicamFile()). Throws
/// std::runtime_error if the file is missing or the serial number is not 1…15 characters.
class OwnedRegisterModel {
public:
  explicit OwnedRegisterModel(const std::string& serialNumber = "BRRDF-GVCP-0001",
                              const std::string& genicamFile = {});
  ~OwnedRegisterModel();
  OwnedRegisterModel(const OwnedRegisterModel&) = delete;
  OwnedRegisterModel& operator=(const OwnedRegisterModel&) = delete;

  [[nodiscard]] RegisterModel& model() noexcept { return *model_; }
  [[nodiscard]] ArvFakeCamera* camera() const noexcept { return camera_; }

private:
  ArvFakeCamera* camera_ = nullptr;
  std::optional<RegisterModel> model_;
};

/// The camera's built-in GenICam description (simulator/data/brrdf-sim-camera.xml): looked up as
/// $BRRDF_SIM_CAMERA_XML, then BRRDF_SIM_DATA_DIR, then the source tree. Throws if none exists.
std::string builtinGenicamFile();

/// Handles one received GVCP datagram: validates it, performs the command on the model and
/// returns the acknowledge bytes to send back to its sender, or nothing (no acknowledge is
/// sent for a datagram shorter than a header, one without the 0x42 key code, or a command that
/// did not ask for one). Safe for every input: it never reads outside `datagram` nor touches
/// memory outside the model's space, answers at most kMaxAckBytes and does no I/O. The
/// acknowledge echoes the request id; its acknowledge code is the command's + 1.
///
/// Validation, in order: header (length field = datagram size − 8, a multiple of 4, else
/// INVALID_HEADER) → command (NOT_IMPLEMENTED) → payload size (INVALID_PARAMETER) → access
/// (ACCESS_DENIED) → per address: alignment (BAD_ALIGNMENT), space (INVALID_ADDRESS), write
/// permission (WRITE_PROTECT). READREG/WRITEREG with several addresses stop at the first
/// failing one: READREG_ACK carries the values read before it, WRITEREG_ACK's index the number
/// of writes done.
[[nodiscard]] std::optional<std::vector<std::uint8_t>> handlePacket(std::span<const std::uint8_t> datagram,
                                                                    Access access, RegisterModel& model);

/// The status of an acknowledge (its first 16 bits), or nullopt if `ack` is shorter than a header.
[[nodiscard]] std::optional<Status> ackStatus(std::span<const std::uint8_t> ack);

}  // namespace brrdf::sim::gvcp
