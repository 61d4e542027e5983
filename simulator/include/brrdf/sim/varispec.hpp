// varispec.hpp — a VariSpec-style liquid-crystal tunable filter: the serial protocol engine and
// its state (wavelength, settling on rig time, error latch), byte in → bytes out.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>

#include "brrdf/sim/ascii_engine.hpp"
#include "brrdf/sim/clock.hpp"

namespace brrdf::sim {

/// Error codes read with `R?`. The CRi manual documents the latch and `R?` but not the numbers
/// in the material we have, so these are the simulator's own (docs/sim-protocols.md).
namespace varispec_error {
inline constexpr int kNone = 0;
inline constexpr int kUnknownCommand = 10;
inline constexpr int kIllegalArgument = 11;
inline constexpr int kOutOfRange = 12;       ///< W outside the tuning range
inline constexpr int kNotInitialised = 13;   ///< W before I1
inline constexpr int kCommandTooLong = 14;
inline constexpr int kTuneFailed = 20;       ///< injected fault
}  // namespace varispec_error

/// Status byte bits answered to `@` (as the Micro-Manager VarispecLCTF adapter reads them).
namespace varispec_status {
inline constexpr std::uint8_t kInitialised = 0x01;
inline constexpr std::uint8_t kExercised = 0x02;  ///< always set: the simulated LCs need no exercise
inline constexpr std::uint8_t kError = 0x20;
}  // namespace varispec_status

struct VariSpecConfig {
  double minNm = 400.0;                 ///< VIS model: 400–720 nm
  double maxNm = 720.0;
  std::string firmwareRevision = "100"; ///< rrr of the V? reply
  std::string serialNumber = "50001";   ///< sssss of the V? reply
  double powerUpNm = 550.0;
  /// Settle per change: settleMinS for a tiny step up to settleMaxS across the whole range
  /// (VariSpec: ~50–200 ms, docs/architecture.md §1), linear in |Δλ|.
  double settleMinS = 0.050;
  double settleMaxS = 0.200;
  double initialiseS = 1.0;             ///< I1 keeps the filter busy this long
  double jumpNm = 5.0;                  ///< step of `W >` / `W <` (power-up J value, manual)
};

/// The filter's protocol engine and state. Every byte is echoed as it arrives; a command line
/// ends with CR and its answer (if any) follows the echo of the CR; `!` (busy) and `@` (status)
/// act the moment they arrive, without CR, even inside a line; ESC discards a partial line.
/// Errors send no text: they latch an error code (`R?`) and the status error bit, as the real
/// controller lights its LED red. Thread-safe.
class VariSpec {
public:
  explicit VariSpec(VirtualClock& clock, VariSpecConfig config = {});

  /// Bytes from the host in, bytes to the host out.
  std::string feed(std::string_view bytes);
  /// The same as an AsciiServer engine (never defers: settling is polled with `!`).
  [[nodiscard]] AsciiEngine engine();

  [[nodiscard]] double wavelengthNm() const;   ///< the wavelength tuned to (or settling to)
  [[nodiscard]] bool settling() const;         ///< busy: settling or initialising
  [[nodiscard]] bool initialised() const;
  [[nodiscard]] int errorCode() const;
  [[nodiscard]] std::uint8_t statusByte() const;
  [[nodiscard]] double busyUntilS() const;
  [[nodiscard]] const VariSpecConfig& config() const { return config_; }
  /// Settle time of a change of |Δλ| (before any slow-settle fault factor).
  [[nodiscard]] double settleTimeS(double deltaNm) const;

  // Faults (item 6), for the control socket.
  /// The next `count` tunes fail: echo only, wavelength unchanged, error kTuneFailed latched.
  void failNextTunes(int count);
  /// Multiplies every settle time from now on (1 = normal).
  void setSettleFactor(double factor);
  void clearFaults();

private:
  [[nodiscard]] bool busyLocked(double nowS) const { return nowS < busyUntilS_; }
  [[nodiscard]] bool initialisedLocked(double nowS) const;
  [[nodiscard]] std::uint8_t statusLocked(double nowS) const;
  std::string executeLocked(const std::string& line);
  [[nodiscard]] std::string queryReplyLocked(char letter, const std::string& value) const;
  void errorLocked(int code) { error_ = code; }
  void tuneLocked(double targetNm);

  VirtualClock& clock_;
  VariSpecConfig config_;
  mutable std::mutex mutex_;
  std::string line_;
  bool overflow_ = false;
  double wavelengthNm_;
  double busyUntilS_ = 0.0;
  double initialisedAtS_ = -1.0;  // < 0: never initialised
  int error_ = varispec_error::kNone;
  int brief_ = 0;
  int ttlPulses_ = 0;
  double jumpNm_;
  int failTunes_ = 0;
  double settleFactor_ = 1.0;
};

}  // namespace brrdf::sim
