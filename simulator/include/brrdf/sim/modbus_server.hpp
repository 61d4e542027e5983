// modbus_server.hpp — the turntable on the wire: AZ-style register map, Modbus TCP and RTU-over-pty.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "brrdf/sim/turntable.hpp"

namespace brrdf::sim {

/// Holding-register addresses (Oriental Motor AZ "direct data operation" layout, docs/architecture.md §4).
/// Every value is 32 bits in two registers, upper word at the even address. Units: 0.01°,
/// 0.01°/s, 0.01°/s². The full table with access rights is in docs/sim-protocols.md.
namespace az_reg {
inline constexpr std::uint16_t kOperationDataNo = 0x0058;   ///< R/W, stored only
inline constexpr std::uint16_t kOperationType = 0x005A;     ///< R/W: 1 absolute, 2/3 incremental
inline constexpr std::uint16_t kTargetPosition = 0x005C;    ///< R/W, signed, 0.01°
inline constexpr std::uint16_t kSpeed = 0x005E;             ///< R/W, 0.01°/s
inline constexpr std::uint16_t kAccel = 0x0060;             ///< R/W, 0.01°/s²
inline constexpr std::uint16_t kDecel = 0x0062;             ///< R/W, 0.01°/s²
inline constexpr std::uint16_t kCurrent = 0x0064;           ///< R/W, 0.1 %, stored only
inline constexpr std::uint16_t kTrigger = 0x0066;           ///< R/W: 32-bit value 1 starts, reads 0
inline constexpr std::uint16_t kForwarding = 0x0068;        ///< R/W, stored only
inline constexpr std::uint16_t kInputCommand = 0x007C;      ///< R/W; bits in the lower word 0x007D
inline constexpr std::uint16_t kOutputStatus = 0x007E;      ///< R; bits in the lower word 0x007F
inline constexpr std::uint16_t kAlarmCode = 0x0080;         ///< R: present alarm
inline constexpr std::uint16_t kFeedbackPosition = 0x0120;  ///< R, signed, 0.01°
inline constexpr std::uint16_t kCommandPosition = 0x0122;   ///< R, signed, 0.01°
inline constexpr std::uint16_t kRigTimeMs = 0x0200;         ///< R: simulator rig time, ms (wraps)
}  // namespace az_reg

/// Bits of the input command (0x007D) and output status (0x007F) lower words.
namespace az_bit {
inline constexpr std::uint16_t kStart = 1u << 3;     ///< input, rising edge: start direct data
inline constexpr std::uint16_t kZhome = 1u << 4;     ///< input, rising edge: return to home
inline constexpr std::uint16_t kStop = 1u << 5;      ///< input, rising edge stops; held: no moves
inline constexpr std::uint16_t kAlmRst = 1u << 7;    ///< input, rising edge: alarm reset
inline constexpr std::uint16_t kHomeEnd = 1u << 4;   ///< output: at home after return-to-home
inline constexpr std::uint16_t kReady = 1u << 5;     ///< output: at rest, no alarm, STOP not held
inline constexpr std::uint16_t kAlmA = 1u << 7;      ///< output: alarm present
inline constexpr std::uint16_t kMove = 1u << 13;     ///< output: moving
inline constexpr std::uint16_t kInPos = 1u << 14;    ///< output: positioning complete
}  // namespace az_bit

/// The register map in front of a Turntable, independent of framing: the Modbus server and tests
/// call it. Returns Modbus exception codes (0 = success). Every request first observes the
/// turntable on its clock (VirtualClock::observe: on a stepped clock the motion in progress is
/// taken as waited for). Thread-safe.
class TurntableRegisterMap {
public:
  explicit TurntableRegisterMap(Turntable& table);

  /// Function 0x03. Every address in [address, address+out.size()) must exist, else 0x02.
  [[nodiscard]] std::uint8_t read(std::uint16_t address, std::span<std::uint16_t> out) const;
  /// Functions 0x06/0x10. Every address must be writable, else 0x02 (nothing is written);
  /// a trigger value other than 0 or 1 gives 0x03. Side effects (start, home, stop, alarm reset)
  /// run after all values of the request are stored, so one write can carry data and trigger.
  [[nodiscard]] std::uint8_t write(std::uint16_t address, std::span<const std::uint16_t> values);

  [[nodiscard]] Turntable& turntable() const { return table_; }

private:
  enum class Access { kNone, kRead, kReadWrite };
  [[nodiscard]] static Access accessOf(std::uint16_t address);
  struct Snapshot {
    std::uint16_t status = 0;
    std::uint16_t alarm = 0;
    std::int32_t positionCenti = 0;
    std::uint32_t rigMs = 0;
  };
  void observeLocked() const;
  [[nodiscard]] Snapshot snapshotLocked() const;
  [[nodiscard]] std::uint16_t readOneLocked(std::uint16_t address, const Snapshot& s) const;
  [[nodiscard]] std::int32_t directLocked(std::uint16_t address) const;
  void startDirectLocked();

  static constexpr std::uint16_t kDirectFirst = az_reg::kOperationDataNo;
  static constexpr std::size_t kDirectCount = 18;  // 0x0058 … 0x0069

  Turntable& table_;
  mutable std::mutex mutex_;
  std::array<std::uint16_t, kDirectCount> direct_{};
  std::uint16_t inputUpper_ = 0;
  std::uint16_t inputBits_ = 0;
};

struct ModbusServerOptions {
  bool tcp = true;
  std::uint16_t tcpPort = 0;       ///< 0: any free port (read it back with tcpPort())
  bool rtu = false;                ///< serve RTU on a fresh pty
  std::string rtuLinkPath;         ///< optional symlink to the pty slave (replaced if a symlink)
  int unitId = 1;
};

/// Modbus TCP server on 127.0.0.1 (any number of clients, one select() loop, as libmodbus'
/// examples) and Modbus RTU server on a pty master, both in front of one register map.
/// Starts serving in the constructor (throws std::runtime_error when a socket or pty cannot be
/// set up); stops in stop() or the destructor.
class ModbusServer {
public:
  ModbusServer(Turntable& table, ModbusServerOptions options);
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  void stop();
  [[nodiscard]] std::uint16_t tcpPort() const;
  [[nodiscard]] std::string rtuSlavePath() const;  ///< e.g. /dev/pts/7; empty without RTU
  [[nodiscard]] TurntableRegisterMap& registers();

  /// Fault: the next `count` requests get no reply and are not executed (lost on the line);
  /// count < 0: every request until clearFaults().
  void dropReplies(int count);
  void clearFaults();
  [[nodiscard]] long droppedRequests() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace brrdf::sim
