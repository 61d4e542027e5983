// modbus_server.cpp — AZ-style holding registers over libmodbus: TCP (multi-client) and RTU on a pty.
#include "brrdf/sim/modbus_server.hpp"

#include <modbus.h>
#include <poll.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <list>
#include <thread>

#include "serve_util.hpp"

namespace brrdf::sim {

namespace {

constexpr std::uint8_t kOk = 0;
constexpr std::uint8_t kIllegalFunction = MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
constexpr std::uint8_t kIllegalAddress = MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
constexpr std::uint8_t kIllegalValue = MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
constexpr std::uint8_t kGatewayTarget = MODBUS_EXCEPTION_GATEWAY_TARGET;

std::uint16_t upper(std::int32_t v) {
  return static_cast<std::uint16_t>(static_cast<std::uint32_t>(v) >> 16);
}
std::uint16_t lower(std::int32_t v) {
  return static_cast<std::uint16_t>(static_cast<std::uint32_t>(v) & 0xFFFFu);
}
std::int32_t join(std::uint16_t hi, std::uint16_t lo) {
  return static_cast<std::int32_t>((static_cast<std::uint32_t>(hi) << 16) | lo);
}
std::int32_t centi(double v) { return static_cast<std::int32_t>(std::lround(v * 100.0)); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Register map

TurntableRegisterMap::TurntableRegisterMap(Turntable& table) : table_(table) {
  // Power-up direct data: absolute, 10 °/s, 20 °/s², 100 % current.
  auto set = [this](std::uint16_t address, std::int32_t v) {
    direct_[address - kDirectFirst] = upper(v);
    direct_[address - kDirectFirst + 1] = lower(v);
  };
  set(az_reg::kOperationType, 1);
  set(az_reg::kSpeed, 1000);
  set(az_reg::kAccel, 2000);
  set(az_reg::kDecel, 2000);
  set(az_reg::kCurrent, 1000);
}

TurntableRegisterMap::Access TurntableRegisterMap::accessOf(std::uint16_t a) {
  if (a >= kDirectFirst && a < kDirectFirst + kDirectCount) return Access::kReadWrite;
  if (a == az_reg::kInputCommand || a == az_reg::kInputCommand + 1) return Access::kReadWrite;
  if (a == az_reg::kOutputStatus || a == az_reg::kOutputStatus + 1) return Access::kRead;
  if (a == az_reg::kAlarmCode || a == az_reg::kAlarmCode + 1) return Access::kRead;
  if (a >= az_reg::kFeedbackPosition && a < az_reg::kCommandPosition + 2) return Access::kRead;
  if (a == az_reg::kRigTimeMs || a == az_reg::kRigTimeMs + 1) return Access::kRead;
  return Access::kNone;
}

std::int32_t TurntableRegisterMap::directLocked(std::uint16_t address) const {
  return join(direct_[address - kDirectFirst], direct_[address - kDirectFirst + 1]);
}

TurntableRegisterMap::Snapshot TurntableRegisterMap::snapshotLocked() const {
  // One evaluation of the model per request, so both halves of a 32-bit pair agree.
  Snapshot s;
  const bool moving = table_.moving();
  s.alarm = table_.alarmCode();
  const bool alarm = s.alarm != turntable_alarm::kNone;
  const bool stopHeld = (inputBits_ & az_bit::kStop) != 0;
  if (moving) s.status |= az_bit::kMove;
  if (!moving && !alarm) s.status |= az_bit::kInPos;
  if (!moving && !alarm && !stopHeld) s.status |= az_bit::kReady;
  if (alarm) s.status |= az_bit::kAlmA;
  if (table_.homed()) s.status |= az_bit::kHomeEnd;
  // No following error is modelled: feedback and command position agree to 0.01°.
  s.positionCenti = centi(table_.positionDeg());
  s.rigMs = static_cast<std::uint32_t>(
      static_cast<std::uint64_t>(std::llround(table_.clock().nowS() * 1000.0)) & 0xFFFFFFFFu);
  return s;
}

std::uint16_t TurntableRegisterMap::readOneLocked(std::uint16_t a, const Snapshot& s) const {
  if (a >= kDirectFirst && a < kDirectFirst + kDirectCount) return direct_[a - kDirectFirst];
  if (a == az_reg::kInputCommand) return inputUpper_;
  if (a == az_reg::kInputCommand + 1) return inputBits_;
  if (a == az_reg::kOutputStatus + 1) return s.status;
  if (a == az_reg::kAlarmCode + 1) return s.alarm;
  if (a >= az_reg::kFeedbackPosition && a < az_reg::kCommandPosition + 2)
    return (a % 2 == 0) ? upper(s.positionCenti) : lower(s.positionCenti);
  if (a == az_reg::kRigTimeMs) return static_cast<std::uint16_t>(s.rigMs >> 16);
  if (a == az_reg::kRigTimeMs + 1) return static_cast<std::uint16_t>(s.rigMs & 0xFFFFu);
  return 0;  // upper words of 16-bit quantities
}

void TurntableRegisterMap::observeLocked() const {
  // On a stepped clock a request finds the drive done with its motion, as if the client had
  // waited for it: the move a client polls ends at the first poll, at its planned end.
  table_.clock().observe(table_.moveEndS());
}

std::uint8_t TurntableRegisterMap::read(std::uint16_t address, std::span<std::uint16_t> out) const {
  std::lock_guard lock(mutex_);
  observeLocked();
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto a = static_cast<std::uint16_t>(address + i);
    if (address + i > 0xFFFF || accessOf(a) == Access::kNone) return kIllegalAddress;
  }
  const Snapshot s = snapshotLocked();
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = readOneLocked(static_cast<std::uint16_t>(address + i), s);
  return kOk;
}

void TurntableRegisterMap::startDirectLocked() {
  if (inputBits_ & az_bit::kStop) return;  // STOP held: operation forbidden, as on the drive
  const std::int32_t type = directLocked(az_reg::kOperationType);
  const double posDeg = directLocked(az_reg::kTargetPosition) / 100.0;
  const double speed = directLocked(az_reg::kSpeed) / 100.0;
  const double accel = directLocked(az_reg::kAccel) / 100.0;
  const double decel = directLocked(az_reg::kDecel) / 100.0;
  double target = 0.0;
  switch (type) {
    case 1: target = posDeg; break;                          // absolute
    case 2: target = table_.targetDeg() + posDeg; break;     // incremental, from command position
    case 3: target = table_.positionDeg() + posDeg; break;   // incremental, from feedback position
    default:
      table_.raiseAlarm(turntable_alarm::kOperationDataError);
      return;
  }
  (void)table_.moveAbsolute(target, speed, accel, decel);
}

std::uint8_t TurntableRegisterMap::write(std::uint16_t address,
                                         std::span<const std::uint16_t> values) {
  std::lock_guard lock(mutex_);
  observeLocked();
  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto a = static_cast<std::uint16_t>(address + i);
    if (address + i > 0xFFFF || accessOf(a) != Access::kReadWrite) return kIllegalAddress;
  }
  auto written = [&](std::uint16_t a) { return a >= address && a < address + values.size(); };
  auto value = [&](std::uint16_t a, std::uint16_t current) {
    return written(a) ? values[a - address] : current;
  };
  const std::uint16_t trigHi = value(az_reg::kTrigger, direct_[az_reg::kTrigger - kDirectFirst]);
  const std::uint16_t trigLo =
      value(az_reg::kTrigger + 1, direct_[az_reg::kTrigger + 1 - kDirectFirst]);
  const std::int32_t trigger = join(trigHi, trigLo);
  if (trigger != 0 && trigger != 1) return kIllegalValue;

  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto a = static_cast<std::uint16_t>(address + i);
    if (a >= kDirectFirst && a < kDirectFirst + kDirectCount)
      direct_[a - kDirectFirst] = values[i];
  }
  const std::uint16_t oldBits = inputBits_;
  inputUpper_ = value(az_reg::kInputCommand, inputUpper_);
  inputBits_ = value(az_reg::kInputCommand + 1, inputBits_);
  const auto rising = static_cast<std::uint16_t>(inputBits_ & ~oldBits);

  if (rising & az_bit::kAlmRst) table_.resetAlarm();
  if (rising & az_bit::kStop) table_.stop();
  if (rising & az_bit::kZhome && !(inputBits_ & az_bit::kStop)) (void)table_.home();
  if ((rising & az_bit::kStart) || trigger == 1) startDirectLocked();
  // The drive consumes the trigger: it reads back 0 once the operation was started.
  direct_[az_reg::kTrigger - kDirectFirst] = 0;
  direct_[az_reg::kTrigger + 1 - kDirectFirst] = 0;
  return kOk;
}

// ---------------------------------------------------------------------------------------------
// Server

struct ModbusServer::Impl {
  Turntable& table;
  ModbusServerOptions options;
  TurntableRegisterMap map;
  detail::WakePipe wake;
  detail::Fd listenFd;
  std::uint16_t boundPort = 0;
  std::list<detail::Fd> clients;
  detail::Pty pty;
  modbus_t* tcpCtx = nullptr;
  modbus_t* rtuCtx = nullptr;
  modbus_mapping_t* mapping = nullptr;
  std::thread thread;
  std::atomic<bool> stopping{false};
  mutable std::mutex faultMutex;
  int dropCount = 0;
  long dropped = 0;

  Impl(Turntable& t, ModbusServerOptions o) : table(t), options(std::move(o)), map(t) {}
  ~Impl() {
    if (tcpCtx) modbus_free(tcpCtx);
    if (rtuCtx) modbus_free(rtuCtx);
    if (mapping) modbus_mapping_free(mapping);
  }

  void newRtuContext() {
    if (rtuCtx) modbus_free(rtuCtx);
    rtuCtx = modbus_new_rtu(pty.slavePath.c_str(), 115200, 'N', 8, 1);
    if (!rtuCtx) throw std::runtime_error("modbus_new_rtu failed");
    modbus_set_slave(rtuCtx, options.unitId);
    modbus_set_socket(rtuCtx, pty.master.get());
  }

  bool takeDrop() {
    std::lock_guard lock(faultMutex);
    if (dropCount == 0) return false;
    if (dropCount > 0) --dropCount;
    ++dropped;
    return true;
  }

  static std::uint16_t be16(const std::uint8_t* p) {
    return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
  }

  /// Executes one request; returns the exception code (0: normal reply built by modbus_reply).
  std::uint8_t execute(const std::uint8_t* pdu, int pduLength) {
    if (pduLength < 1) return kIllegalFunction;
    const std::uint8_t fc = pdu[0];
    std::vector<std::uint16_t> regs;
    auto readInto = [&](std::uint16_t addr, std::uint16_t n) -> std::uint8_t {
      if (n < 1 || n > MODBUS_MAX_READ_REGISTERS) return kIllegalValue;
      regs.assign(n, 0);
      const std::uint8_t ex = map.read(addr, regs);
      if (ex == kOk)
        for (std::uint16_t i = 0; i < n; ++i) mapping->tab_registers[addr + i] = regs[i];
      return ex;
    };
    auto values = [&](const std::uint8_t* p, std::uint16_t n) {
      std::vector<std::uint16_t> v(n);
      for (std::uint16_t i = 0; i < n; ++i) v[i] = be16(p + 2 * i);
      return v;
    };
    switch (fc) {
      case MODBUS_FC_READ_HOLDING_REGISTERS:
        if (pduLength < 5) return kIllegalValue;
        return readInto(be16(pdu + 1), be16(pdu + 3));
      case MODBUS_FC_WRITE_SINGLE_REGISTER: {
        if (pduLength < 5) return kIllegalValue;
        const std::uint16_t v = be16(pdu + 3);
        return map.write(be16(pdu + 1), std::span<const std::uint16_t>(&v, 1));
      }
      case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: {
        if (pduLength < 6) return kIllegalValue;
        const std::uint16_t n = be16(pdu + 3);
        if (n < 1 || n > MODBUS_MAX_WRITE_REGISTERS || pdu[5] != 2 * n || pduLength < 6 + 2 * n)
          return kIllegalValue;
        return map.write(be16(pdu + 1), values(pdu + 6, n));
      }
      case MODBUS_FC_WRITE_AND_READ_REGISTERS: {
        if (pduLength < 10) return kIllegalValue;
        const std::uint16_t nr = be16(pdu + 3);
        const std::uint16_t nw = be16(pdu + 7);
        if (nw < 1 || nw > MODBUS_MAX_WR_WRITE_REGISTERS || pdu[9] != 2 * nw ||
            pduLength < 10 + 2 * nw || nr < 1 || nr > MODBUS_MAX_WR_READ_REGISTERS)
          return kIllegalValue;
        // Write first, then read (Modbus application protocol, function 0x17).
        const std::uint8_t ex = map.write(be16(pdu + 5), values(pdu + 10, nw));
        if (ex != kOk) return ex;
        return readInto(be16(pdu + 1), nr);
      }
      default:
        return kIllegalFunction;
    }
  }

  void handle(modbus_t* ctx, const std::uint8_t* req, int length, bool tcp) {
    const int header = modbus_get_header_length(ctx);
    const int unit = tcp ? req[header - 1] : req[0];
    if (takeDrop()) {
      spdlog::debug("sim modbus: dropping request (fault)");
      return;
    }
    if (tcp && unit != options.unitId) {
      // What a TCP/RTU gateway in front of an RS-485 drive answers for a silent unit.
      modbus_reply_exception(ctx, req, kGatewayTarget);
      return;
    }
    const bool broadcast = !tcp && unit == MODBUS_BROADCAST_ADDRESS;
    // RTU frames end with a 2-byte CRC the PDU length must not include.
    const int pduLength = length - header - (tcp ? 0 : 2);
    const std::uint8_t ex = execute(req + header, pduLength);
    if (broadcast) return;  // RTU broadcast: executed, never answered
    if (ex != kOk)
      modbus_reply_exception(ctx, req, ex);
    else
      modbus_reply(ctx, req, length, mapping);
  }

  void run() {
    std::uint8_t req[MODBUS_MAX_ADU_LENGTH];
    while (!stopping.load()) {
      std::vector<pollfd> fds;
      fds.push_back({wake.readEnd.get(), POLLIN, 0});
      if (listenFd.valid()) fds.push_back({listenFd.get(), POLLIN, 0});
      if (pty.master.valid()) fds.push_back({pty.master.get(), POLLIN, 0});
      for (auto& c : clients) fds.push_back({c.get(), POLLIN, 0});
      if (::poll(fds.data(), fds.size(), -1) < 0) {
        if (errno == EINTR) continue;
        spdlog::error("sim modbus: poll: {}", std::strerror(errno));
        return;
      }
      if (fds[0].revents) return;
      for (std::size_t i = 1; i < fds.size(); ++i) {
        if (!fds[i].revents) continue;
        const int fd = fds[i].fd;
        if (fd == listenFd.get()) {
          detail::Fd c = detail::acceptClient(fd);
          if (c.valid()) clients.push_back(std::move(c));
        } else if (pty.master.valid() && fd == pty.master.get()) {
          const int rc = modbus_receive(rtuCtx, req);
          if (rc > 0) {
            handle(rtuCtx, req, rc, false);
          } else if (rc == 0) {
            // A frame for another unit. libmodbus would now swallow the next frame as that
            // unit's reply; on this single-drop line there is none, so start afresh.
            newRtuContext();
          } else {
            modbus_flush(rtuCtx);
          }
        } else {
          modbus_set_socket(tcpCtx, fd);
          const int rc = modbus_receive(tcpCtx, req);
          if (rc > 0) {
            handle(tcpCtx, req, rc, true);
          } else if (rc < 0) {
            clients.remove_if([fd](const detail::Fd& c) { return c.get() == fd; });
          }
        }
      }
    }
  }
};

ModbusServer::ModbusServer(Turntable& table, ModbusServerOptions options)
    : impl_(std::make_unique<Impl>(table, std::move(options))) {
  Impl& m = *impl_;
  m.mapping = modbus_mapping_new_start_address(0, 0, 0, 0, 0, az_reg::kRigTimeMs + 2, 0, 0);
  if (!m.mapping) throw std::runtime_error("modbus_mapping_new failed");
  if (m.options.tcp) {
    m.listenFd = detail::listenLoopback(m.options.tcpPort, m.boundPort);
    m.tcpCtx = modbus_new_tcp("127.0.0.1", m.boundPort);
    if (!m.tcpCtx) throw std::runtime_error("modbus_new_tcp failed");
    modbus_set_slave(m.tcpCtx, m.options.unitId);
  }
  if (m.options.rtu) {
    m.pty = detail::openRawPty(m.options.rtuLinkPath);
    m.newRtuContext();
  }
  m.thread = std::thread([&m] { m.run(); });
  spdlog::info("sim modbus: turntable unit {} on tcp 127.0.0.1:{} rtu {}", m.options.unitId,
               m.boundPort, m.pty.slavePath.empty() ? "-" : m.pty.slavePath);
}

ModbusServer::~ModbusServer() { stop(); }

void ModbusServer::stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  impl_->stopping = true;
  impl_->wake.wake();
  impl_->thread.join();
  impl_->clients.clear();
}

std::uint16_t ModbusServer::tcpPort() const { return impl_->boundPort; }
std::string ModbusServer::rtuSlavePath() const { return impl_->pty.slavePath; }
TurntableRegisterMap& ModbusServer::registers() { return impl_->map; }

void ModbusServer::dropReplies(int count) {
  std::lock_guard lock(impl_->faultMutex);
  impl_->dropCount = count;
}

void ModbusServer::clearFaults() {
  std::lock_guard lock(impl_->faultMutex);
  impl_->dropCount = 0;
}

long ModbusServer::droppedRequests() const {
  std::lock_guard lock(impl_->faultMutex);
  return impl_->dropped;
}

}  // namespace brrdf::sim
