// modbus_turntable.cpp — AZ direct-data moves, status polling, alarm handling and error mapping on libmodbus.
#include "brrdf/hal/drive_units.hpp"
#include "brrdf/hal/modbus_turntable.hpp"

#include <modbus.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

namespace brrdf::hal {

namespace {

// Holding registers of the AZ "direct data operation" map (docs/hardware.md, Turntable,
// docs/sim-protocols.md §3.1). Each is the upper word of a 32-bit pair.
constexpr int kOperationType = 0x005A;  // 1 = absolute
constexpr int kTrigger = 0x0066;        // 32-bit value 1 starts the direct data
constexpr int kInputCommandLower = 0x007D;
constexpr int kOutputStatus = 0x007E;   // read together with the alarm: 0x007E…0x0081
constexpr int kFeedbackPosition = 0x0120;
constexpr int kRigTimeMs = 0x0200;      // brrdf-sim only; a real AZ answers exception 02

constexpr std::uint16_t kInStart [[maybe_unused]] = 1u << 3;
constexpr std::uint16_t kInZhome = 1u << 4;
constexpr std::uint16_t kInStop = 1u << 5;
constexpr std::uint16_t kInAlmRst = 1u << 7;
constexpr std::uint16_t kOutHomeEnd = 1u << 4;
constexpr std::uint16_t kOutReady = 1u << 5;
constexpr std::uint16_t kOutAlmA = 1u << 7;
constexpr std::uint16_t kOutMove = 1u << 13;
constexpr std::uint16_t kOutInPos = 1u << 14;

constexpr std::int32_t kAbsolutePositioning = 1;

using SteadyClock = std::chrono::steady_clock;

std::string hex(unsigned value, int width) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", width, value);
  return buf;
}

std::string degText(double deg) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f°", deg);
  return buf;
}

const char* exceptionName(int code) {
  switch (code) {
    case MODBUS_EXCEPTION_ILLEGAL_FUNCTION: return "ILLEGAL FUNCTION";
    case MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS: return "ILLEGAL DATA ADDRESS";
    case MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE: return "ILLEGAL DATA VALUE";
    case MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE: return "SERVER DEVICE FAILURE";
    case MODBUS_EXCEPTION_ACKNOWLEDGE: return "ACKNOWLEDGE";
    case MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY: return "SERVER DEVICE BUSY";
    case MODBUS_EXCEPTION_NEGATIVE_ACKNOWLEDGE: return "NEGATIVE ACKNOWLEDGE";
    case MODBUS_EXCEPTION_MEMORY_PARITY: return "MEMORY PARITY ERROR";
    case MODBUS_EXCEPTION_GATEWAY_PATH: return "GATEWAY PATH UNAVAILABLE";
    case MODBUS_EXCEPTION_GATEWAY_TARGET: return "GATEWAY TARGET DEVICE FAILED TO RESPOND";
    default: return "unknown exception";
  }
}

bool isDisconnect(int err) {
  switch (err) {
    case ECONNRESET: case EPIPE: case ECONNREFUSED: case ENOTCONN: case ECONNABORTED:
    case EBADF: case EHOSTUNREACH: case ENETUNREACH: case ENETDOWN: case EHOSTDOWN:
    case ENXIO: case ENODEV: case ENOENT: case EIO:
      return true;
    default:
      return false;
  }
}

using hal::toCenti;

struct RawStatus {
  std::uint16_t bits = 0;
  std::uint16_t alarm = 0;
};

}  // namespace

const char* describeAzAlarm(std::uint16_t code) {
  // AZ series operating manual, "Alarm list" (HM-60262); 0x66/0x67/0x70 as the simulator raises them.
  switch (code) {
    case 0x00: return "no alarm";
    case 0x10: return "excessive position deviation";
    case 0x20: return "overcurrent";
    case 0x21: return "main circuit overheat";
    case 0x22: return "overvoltage";
    case 0x25: return "undervoltage";
    case 0x26: return "motor overheat";
    case 0x28: return "sensor error";
    case 0x30: return "overload";
    case 0x31: return "overspeed";
    case 0x41: return "EEPROM error";
    case 0x42: return "initial sensor error";
    case 0x43: return "initial rotor rotation error";
    case 0x44: return "encoder EEPROM error";
    case 0x45: return "motor combination error";
    case 0x4A: return "return-to-home incomplete";
    case 0x60: return "LS logic error";
    case 0x61: return "LS reversal";
    case 0x62: return "return-to-home operation error";
    case 0x63: return "no HOMES";
    case 0x66: return "hardware overtravel";
    case 0x67: return "software overtravel";
    case 0x6A: return "return-to-home operation offset error";
    case 0x70: return "operation data error";
    case 0x71: return "electronic gear setting error";
    case 0x81: return "network bus error";
    case 0x83: return "communication switch setting error";
    case 0x84: return "RS-485 communication error";
    case 0x85: return "RS-485 communication timeout";
    case 0xF0: return "CPU error";
    default: return "unknown alarm";
  }
}

struct ModbusTurntable::Impl {
  ModbusTurntableOptions options;
  std::string endpoint;
  std::string deviceName;
  modbus_t* ctx = nullptr;
  bool hasRigTime = true;
  std::int32_t speedCenti = 0, accelCenti = 0, decelCenti = 0;

  // The move (or homing) waitUntilInPosition() is waiting for; see ModbusTurntableOptions::startGrace.
  bool awaitingStart = false;
  bool homing = false;
  std::optional<std::int32_t> targetCenti;
  SteadyClock::time_point commandAt;

  int lastException = 0;  // Modbus exception code of the last failed request, 0 otherwise

  ~Impl() { drop(); }

  void drop() {
    if (!ctx) return;
    modbus_close(ctx);
    modbus_free(ctx);
    ctx = nullptr;
  }

  [[nodiscard]] Error error(ErrorCode code, std::string message) const {
    return Error{code, deviceName, std::move(message)};
  }

  /// Maps the errno a libmodbus call left behind; drops the connection when it is gone.
  Error fail(const std::string& what) {
    const int err = errno;
    lastException = 0;
    if (err == ETIMEDOUT) {
      // On TCP a late reply would otherwise answer the next request (a gateway may still deliver
      // it): start a fresh connection. On RTU, discard whatever is in the line buffer.
      if (options.transport == ModbusTurntableOptions::Transport::kTcp) {
        drop();
      } else if (ctx) {
        modbus_flush(ctx);
      }
      return error(ErrorCode::kTimeout, what + ": no reply within " +
                                            std::to_string(options.responseTimeout.count()) + " ms");
    }
    if (err > MODBUS_ENOBASE && err <= EMBXGTAR) {
      lastException = err - MODBUS_ENOBASE;
      return error(ErrorCode::kDeviceError, what + ": Modbus exception " +
                                                hex(static_cast<unsigned>(lastException), 2) +
                                                " " + exceptionName(lastException));
    }
    if (err > EMBXGTAR && err <= EMBBADSLAVE) {
      if (ctx) modbus_flush(ctx);
      return error(ErrorCode::kProtocol, what + ": " + modbus_strerror(err));
    }
    if (isDisconnect(err)) {
      if (ctx) spdlog::warn("{}: connection lost ({}); reconnecting on the next call", deviceName,
                            std::strerror(err));
      drop();
      return error(ErrorCode::kDisconnected, what + ": " + std::strerror(err));
    }
    return error(ErrorCode::kIo, what + ": " + modbus_strerror(err));
  }

  Status connect() {
    if (ctx) return ok();
    const bool tcp = options.transport == ModbusTurntableOptions::Transport::kTcp;
    modbus_t* c = tcp ? modbus_new_tcp(options.host.c_str(), options.port)
                      : modbus_new_rtu(options.device.c_str(), options.baud, options.parity,
                                       options.dataBits, options.stopBits);
    if (!c) return error(ErrorCode::kConfig, std::string("cannot create libmodbus context: ") +
                                                 modbus_strerror(errno));
    const auto ms = options.responseTimeout.count();
    const auto sec = static_cast<std::uint32_t>(ms / 1000);
    const auto usec = static_cast<std::uint32_t>((ms % 1000) * 1000);
    if (modbus_set_slave(c, options.unitId) != 0 ||
        modbus_set_response_timeout(c, sec, usec) != 0 ||
        modbus_set_byte_timeout(c, sec, usec) != 0) {
      const int err = errno;
      modbus_free(c);
      return error(ErrorCode::kConfig, std::string("cannot configure libmodbus context: ") +
                                           modbus_strerror(err));
    }
    if (modbus_connect(c) != 0) {
      const int err = errno;
      modbus_free(c);
      errno = err;
      Error e = fail("connect");
      // A refused or unreachable endpoint is a device that is gone, whatever errno said.
      if (e.code == ErrorCode::kIo || e.code == ErrorCode::kTimeout) e.code = ErrorCode::kDisconnected;
      return e;
    }
    ctx = c;
    spdlog::debug("{}: connected", deviceName);
    return ok();
  }

  Status read(int address, int count, std::uint16_t* out, const char* what) {
    if (Status s = connect(); !s) return s;
    if (modbus_read_registers(ctx, address, count, out) != count)
      return fail(std::string("reading ") + what + " (" + hex(static_cast<unsigned>(address), 4) + ")");
    return ok();
  }

  Status write(int address, const std::vector<std::uint16_t>& values, const char* what) {
    if (Status s = connect(); !s) return s;
    const int n = static_cast<int>(values.size());
    if (modbus_write_registers(ctx, address, n, values.data()) != n)
      return fail(std::string("writing ") + what + " (" + hex(static_cast<unsigned>(address), 4) + ")");
    return ok();
  }

  Status writeOne(int address, std::uint16_t value, const char* what) {
    if (Status s = connect(); !s) return s;
    if (modbus_write_register(ctx, address, value) != 1)
      return fail(std::string("writing ") + what + " (" + hex(static_cast<unsigned>(address), 4) + ")");
    return ok();
  }

  Result<RawStatus> readStatus() {
    std::uint16_t r[4] = {};
    if (Status s = read(kOutputStatus, 4, r, "status and alarm"); !s) return s.error();
    return RawStatus{r[1], r[3]};
  }

  Result<std::int32_t> readPositionCenti() {
    std::uint16_t r[2] = {};
    if (Status s = read(kFeedbackPosition, 2, r, "feedback position"); !s) return s.error();
    return modbus_words::joinSigned(r[0], r[1]);
  }

  [[nodiscard]] Error alarmError(std::uint16_t code, const std::string& context) const {
    return error(ErrorCode::kAlarm, context + "alarm " + hex(code, 2) + " (" + describeAzAlarm(code) +
                                        ")");
  }

  /// Refuses a command while an alarm is present: the drive would silently ignore it.
  Status requireNoAlarm() {
    auto st = readStatus();
    if (!st) return st.error();
    if (st->bits & kOutAlmA) return alarmError(st->alarm, "drive is in ");
    return ok();
  }

  /// Input bits act on the rising edge (as the AZ's inputs): set the bit, then write 0 to re-arm.
  Status pulse(std::uint16_t bit, const char* name) {
    const std::string what = std::string("input command ") + name;
    if (Status s = writeOne(kInputCommandLower, bit, what.c_str()); !s) return s;
    const std::string release = what + " release";
    if (Status s = writeOne(kInputCommandLower, 0, release.c_str()); !s) {
      Error e = s.error();
      e.message += " (the bit may still be held on the drive; the next command re-arms it)";
      return e;
    }
    return ok();
  }

  void commandIssued(std::optional<std::int32_t> target, bool isHoming) {
    awaitingStart = true;
    homing = isHoming;
    targetCenti = target;
    commandAt = SteadyClock::now();
  }

  Status checkStartedWithoutAlarm(const char* what) {
    auto st = readStatus();
    if (!st) return st.error();
    if (st->bits & kOutAlmA) {
      awaitingStart = false;
      return alarmError(st->alarm, std::string(what) + " refused: ");
    }
    return ok();
  }
};

ModbusTurntable::ModbusTurntable(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ModbusTurntable::~ModbusTurntable() = default;

Result<std::unique_ptr<ModbusTurntable>> ModbusTurntable::open(const ModbusTurntableOptions& options) {
  try {
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    const bool tcp = options.transport == ModbusTurntableOptions::Transport::kTcp;
    if (tcp) {
      impl->endpoint = "modbus-tcp://" + options.host + ":" + std::to_string(options.port) +
                       "?unit=" + std::to_string(options.unitId);
    } else {
      impl->endpoint = "modbus-rtu://" + options.device + "?baud=" + std::to_string(options.baud) +
                       "&parity=" + std::string(1, options.parity) + "&unit=" +
                       std::to_string(options.unitId);
    }
    impl->deviceName = "turntable (" + impl->endpoint + ")";
    auto config = [&](std::string message) { return impl->error(ErrorCode::kConfig, std::move(message)); };
    if (tcp && options.host.empty()) return config("no host");
    if (!tcp && options.device.empty()) return config("no serial device path");
    if (!tcp && options.parity != 'N' && options.parity != 'E' && options.parity != 'O')
      return config("parity must be N, E or O");
    // 0 is the RTU broadcast address (no reply ever comes); 248…255 are reserved.
    if (options.unitId < 1 || options.unitId > 247) return config("unit id must be 1…247");
    if (options.responseTimeout.count() <= 0) return config("response timeout must be positive");
    if (options.pollInterval.count() <= 0) return config("poll interval must be positive");
    auto positiveCenti = [](double v) -> std::optional<std::int32_t> {
      auto c = toCenti(v);
      if (!c || *c <= 0) return std::nullopt;
      return c;
    };
    auto speed = positiveCenti(options.speedDegS);
    auto accel = positiveCenti(options.accelDegS2);
    auto decel = positiveCenti(options.decelDegS2);
    if (!speed || !accel || !decel)
      return config("speed, acceleration and deceleration must be positive (≥ 0.01 units)");
    if (options.minDeg && options.maxDeg && *options.minDeg > *options.maxDeg)
      return config("minDeg above maxDeg");
    impl->speedCenti = *speed;
    impl->accelCenti = *accel;
    impl->decelCenti = *decel;

    if (auto st = impl->readStatus(); !st) return st.error();
    return std::unique_ptr<ModbusTurntable>(new ModbusTurntable(std::move(impl)));
  } catch (const std::bad_alloc&) {
    return Error{ErrorCode::kIo, "turntable", "out of memory"};
  }
}

const std::string& ModbusTurntable::endpoint() const { return impl_->endpoint; }
bool ModbusTurntable::hasRigTime() const { return impl_->hasRigTime; }

Result<DeviceIdentity> ModbusTurntable::identity() {
  // The AZ map has no model or serial registers; prove the unit answers, then say where it is.
  if (auto st = impl_->readStatus(); !st) return st.error();
  DeviceIdentity id;
  id.model = "Modbus turntable unit " + std::to_string(impl_->options.unitId) + " at " + impl_->endpoint;
  id.uri = impl_->endpoint;
  return id;
}

Status ModbusTurntable::moveTo(double angleDeg) {
  Impl& m = *impl_;
  const auto target = toCenti(angleDeg);
  if (!target) return m.error(ErrorCode::kOutOfRange, "target is not a representable angle");
  if ((m.options.minDeg && angleDeg < *m.options.minDeg) ||
      (m.options.maxDeg && angleDeg > *m.options.maxDeg))
    return m.error(ErrorCode::kOutOfRange,
                   "target " + degText(angleDeg) + " outside the limits " +
                       degText(m.options.minDeg.value_or(-HUGE_VAL)) + "…" +
                       degText(m.options.maxDeg.value_or(HUGE_VAL)));
  if (Status s = m.requireNoAlarm(); !s) return s;

  // One 0x10 request carries type, position, speed, acceleration and deceleration (0x005A…0x0063);
  // the operating current (0x0064) stays as configured on the drive.
  std::vector<std::uint16_t> data;
  for (std::int32_t v : {kAbsolutePositioning, *target, m.speedCenti, m.accelCenti, m.decelCenti}) {
    const auto w = modbus_words::split(v);
    data.insert(data.end(), w.begin(), w.end());
  }
  if (Status s = m.write(kOperationType, data, "direct data"); !s) return s;
  // The trigger is a 32-bit value: writing 1 to 0x0066 alone would make it 0x00010000.
  const auto one = modbus_words::split(1);
  if (Status s = m.write(kTrigger, {one[0], one[1]}, "trigger"); !s) return s;
  m.commandIssued(*target, false);
  return m.checkStartedWithoutAlarm("move");
}

Status ModbusTurntable::home() {
  Impl& m = *impl_;
  if (Status s = m.requireNoAlarm(); !s) return s;
  if (Status s = m.pulse(kInZhome, "ZHOME"); !s) return s;
  m.commandIssued(std::nullopt, true);
  return m.checkStartedWithoutAlarm("return to home");
}

Status ModbusTurntable::stop() {
  Impl& m = *impl_;
  if (Status s = m.pulse(kInStop, "STOP"); !s) return s;
  // The table now decelerates to rest wherever it is; waiting means waiting for that rest.
  m.awaitingStart = false;
  m.targetCenti.reset();
  return ok();
}

Status ModbusTurntable::resetAlarm() {
  Impl& m = *impl_;
  if (Status s = m.pulse(kInAlmRst, "ALM-RST"); !s) return s;
  auto st = m.readStatus();
  if (!st) return st.error();
  if (st->bits & kOutAlmA) return m.alarmError(st->alarm, "ALM-RST did not clear ");
  m.awaitingStart = false;
  return ok();
}

Status ModbusTurntable::waitUntilInPosition(Milliseconds timeout) {
  Impl& m = *impl_;
  const auto deadline = SteadyClock::now() + timeout;
  for (;;) {
    auto st = m.readStatus();
    if (!st) return st.error();
    if (st->bits & kOutAlmA) {
      m.awaitingStart = false;
      return m.alarmError(st->alarm, "");
    }
    const bool moving = (st->bits & kOutMove) != 0;
    const bool inPos = (st->bits & kOutInPos) != 0;
    const auto now = SteadyClock::now();
    if (m.awaitingStart) {
      if (moving || (m.homing && (st->bits & kOutHomeEnd)) || now - m.commandAt >= m.options.startGrace) {
        m.awaitingStart = false;
      } else if (inPos && m.targetCenti) {
        auto pos = m.readPositionCenti();
        if (!pos) return pos.error();
        const double offDeg = std::abs(static_cast<double>(*pos - *m.targetCenti)) / 100.0;
        if (offDeg <= m.options.inPositionToleranceDeg) m.awaitingStart = false;
      }
    }
    if (inPos && !moving && !m.awaitingStart) return ok();
    if (now >= deadline) {
      std::string where;
      if (auto pos = m.readPositionCenti(); pos) where = ", at " + degText(*pos / 100.0);
      return m.error(ErrorCode::kTimeout, "not in position after " + std::to_string(timeout.count()) +
                                              " ms (status " + hex(st->bits, 4) + where + ")");
    }
    const auto left = std::chrono::duration_cast<Milliseconds>(deadline - now);
    std::this_thread::sleep_for(std::min(m.options.pollInterval, left + Milliseconds(1)));
  }
}

Result<TurntableState> ModbusTurntable::state() {
  Impl& m = *impl_;
  auto st = m.readStatus();
  if (!st) return st.error();
  auto pos = m.readPositionCenti();
  if (!pos) return pos.error();
  TurntableState s;
  s.positionDeg = *pos / 100.0;
  s.moving = (st->bits & kOutMove) != 0;
  s.inPosition = (st->bits & kOutInPos) != 0;
  s.ready = (st->bits & kOutReady) != 0;
  s.alarmCode = (st->bits & kOutAlmA) ? st->alarm : 0;
  if (m.hasRigTime) {
    std::uint16_t r[2] = {};
    if (Status rs = m.read(kRigTimeMs, 2, r, "rig time"); rs) {
      s.rigTimeMs = modbus_words::joinUnsigned(r[0], r[1]);
    } else if (rs.error().code == ErrorCode::kDeviceError &&
               m.lastException == MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS) {
      m.hasRigTime = false;  // hardware: no rig clock, never ask again
    } else {
      return rs.error();
    }
  }
  return s;
}

}  // namespace brrdf::hal
