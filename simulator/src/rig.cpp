// rig.cpp — wiring the virtual rig: devices on one clock, servers, camera → renderer, control.
#include "brrdf/sim/rig.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "brrdf/sim/ascii_server.hpp"
#include "brrdf/sim/gige_camera.hpp"
#include "brrdf/sim/modbus_server.hpp"

namespace brrdf::sim {
namespace {

/// A filter's protocol engine behind its server: on a stepped clock every chunk of bytes finds
/// the filter done with what it was doing (its settle or initialisation), as if the client had
/// waited for it — so its '!' poll answers '>' at once, at the settle's end.
AsciiEngine observedEngine(VirtualClock& clock, VariSpec& filter) {
  return [&clock, &filter](std::string_view bytes) {
    clock.observe(filter.busyUntilS());
    return AsciiReply{filter.feed(bytes), {}, 0.0};
  };
}

std::vector<std::string> words(std::string_view line) {
  std::vector<std::string> out;
  std::istringstream in{std::string(line)};
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

bool parseNumber(const std::string& text, double& value) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  return ec == std::errc() && end == text.data() + text.size();
}

// The control socket: newline-terminated commands, one reply line each ("ok …" / "error: …").
AsciiEngine controlEngine(SimRig& rig) {
  auto buffer = std::make_shared<std::string>();
  return [&rig, buffer](std::string_view bytes) {
    AsciiReply reply;
    buffer->append(bytes);
    for (std::size_t eol; (eol = buffer->find('\n')) != std::string::npos;) {
      std::string line = buffer->substr(0, eol);
      buffer->erase(0, eol + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) continue;
      reply.now += rig.control(line) + "\n";
    }
    if (buffer->size() > 4096) {
      buffer->clear();
      reply.now += "error: line too long (4096 bytes at most)\n";
    }
    return reply;
  };
}

constexpr const char* kControlHelp =
    "commands: status | help | fault camera drop N | fault camera delay MS | "
    "fault camera disconnect | fault camera reconnect | fault modbus drop N | "
    "fault turntable alarm CODE | fault turntable offset DEG | fault turntable slip DEG [at ANGLE] | "
    "fault turntable backlash DEG | fault filter illumination|detection fail N | "
    "fault filter illumination|detection slow FACTOR | fault wheel stall on|off | "
    "fault sphere displaced DX DY DZ | fault clear";

}  // namespace

SimRig::SimRig(Material material, SimRigOptions options)
    : options_(std::move(options)),
      model_(std::move(material), options_.config, options_.seed, options_.clockMode, options_.timeScale) {
  VirtualClock& rigClock = model_.clock();
  const PortsConfig& ports = options_.config.ports;
  const auto port = [&](int configured) {
    return static_cast<std::uint16_t>(options_.anyPorts ? 0 : configured);
  };
  const auto link = [&](const char* name) {
    return ports.ptyLinkDir.empty() ? std::string() : (ports.ptyLinkDir / name).string();
  };
  if (options_.serveTcp || options_.servePtys) {
    ModbusServerOptions m;
    m.tcp = options_.serveTcp;
    m.tcpPort = port(ports.modbusTcp);
    m.rtu = options_.servePtys;
    m.rtuLinkPath = link("turntable");
    modbus_ = std::make_unique<ModbusServer>(model_.turntable(), m);
    const auto ascii = [&](const char* name, int tcpPort) {
      AsciiServerOptions a;
      a.name = name;
      a.tcp = options_.serveTcp;
      a.tcpPort = port(tcpPort);
      a.pty = options_.servePtys;
      a.ptyLinkPath = link(name);
      return a;
    };
    illuminationServer_ = std::make_unique<AsciiServer>(
        rigClock, observedEngine(rigClock, model_.illuminationFilter()),
        ascii("illumination-filter", ports.illuminationFilterTcp));
    detectionServer_ = std::make_unique<AsciiServer>(
        rigClock, observedEngine(rigClock, model_.detectionFilter()),
        ascii("detection-filter", ports.detectionFilterTcp));
    // The wheel needs no observing: it defers its prompt to the move's end, and the server's wait
    // for it (wallDurationUntil) is what completes the move on a stepped clock.
    wheelServer_ = std::make_unique<AsciiServer>(rigClock, model_.wheel().engine(), ascii("led-wheel", ports.wheelTcp));
  }
  if (options_.serveTcp) {
    AsciiServerOptions c;
    c.name = "control";
    c.tcpPort = options_.anyPorts ? 0 : options_.controlPort;
    controlServer_ = std::make_unique<AsciiServer>(rigClock, controlEngine(*this), c);
  }
  if (options_.serveCamera) {
    GigeCameraOptions g;
    g.interfaceName = ports.cameraInterface;
    g.serialNumber = options_.cameraSerial;
    g.widthPx = options_.config.sensor.widthPx;
    g.heightPx = options_.config.sensor.heightPx;
    camera_ = std::make_unique<GigeCamera>(g, [this](const FrameRequest& request,
                                                     std::span<std::uint16_t> pixels) {
      exposeAndRender(request.exposureUs, request.frameIndex, pixels);
    });
  }
}

SimRig::~SimRig() {
  camera_.reset();
  controlServer_.reset();
  wheelServer_.reset();
  detectionServer_.reset();
  illuminationServer_.reset();
  modbus_.reset();
}

FrameState SimRig::frameState(double exposureUs, std::uint64_t frameIndex) const {
  return model_.frameState(exposureUs, frameIndex);
}

void SimRig::exposeAndRender(double exposureUs, std::uint64_t frameIndex, std::span<std::uint16_t> out) {
  model_.exposeAndRender(exposureUs, frameIndex, out);
}

SimRigEndpoints SimRig::endpointInfo() const {
  SimRigEndpoints e;
  if (modbus_) {
    e.modbusTcp = modbus_->tcpPort();
    e.modbusRtu = modbus_->rtuSlavePath();
  }
  if (illuminationServer_) {
    e.illuminationFilterTcp = illuminationServer_->tcpPort();
    e.illuminationFilterPty = illuminationServer_->ptySlavePath();
    e.detectionFilterTcp = detectionServer_->tcpPort();
    e.detectionFilterPty = detectionServer_->ptySlavePath();
    e.wheelTcp = wheelServer_->tcpPort();
    e.wheelPty = wheelServer_->ptySlavePath();
  }
  if (controlServer_) e.controlTcp = controlServer_->tcpPort();
  if (camera_) {
    e.cameraId = camera_->deviceId();
    e.cameraAddress = camera_->address();
  }
  return e;
}

std::string SimRig::endpoints() const {
  const SimRigEndpoints e = endpointInfo();
  std::ostringstream out;
  const auto line = [&](const char* what, std::uint16_t tcp, const std::string& pty) {
    if (tcp) out << what << " (TCP): 127.0.0.1:" << tcp << "\n";
    if (!pty.empty()) out << what << " (pty): " << pty << "\n";
  };
  line("turntable (Modbus, unit 1)", e.modbusTcp, e.modbusRtu);
  line("illumination filter (VariSpec)", e.illuminationFilterTcp, e.illuminationFilterPty);
  line("detection filter (VariSpec)", e.detectionFilterTcp, e.detectionFilterPty);
  line("LED wheel (FW102C)", e.wheelTcp, e.wheelPty);
  if (!e.cameraId.empty()) out << "camera (GigE Vision): " << e.cameraId << " at " << e.cameraAddress << "\n";
  if (e.controlTcp) out << "control (status, faults): 127.0.0.1:" << e.controlTcp << "\n";
  return out.str();
}

std::string SimRig::statusLine() const {
  const RigModel& m = model_;
  char line[512];
  std::snprintf(line, sizeof line,
                "rig_time_s=%.3f beta_deg=%.3f load_beta_deg=%.3f moving=%d alarm=0x%02x illumination_nm=%.3f "
                "detection_nm=%.3f wheel_slot=%d frames_sent=%llu time_scale=%g clock=%s "
                "frames_rendered=%llu render_wall_s=%.6f delivery_wait_wall_s=%.6f sphere_displacement_mm=%.4f,%.4f,%.4f",
                m.clock().nowS(), m.turntable().positionDeg(), m.turntable().loadPositionDeg(), m.turntable().moving() ? 1 : 0,
                static_cast<unsigned>(m.turntable().alarmCode()), m.illuminationFilter().wavelengthNm(),
                m.detectionFilter().wavelengthNm(), m.wheel().position(),
                static_cast<unsigned long long>(camera_ ? camera_->framesSent() : 0), m.clock().timeScale(),
                toString(m.clock().mode()), static_cast<unsigned long long>(m.framesRendered()),
                m.renderWallS(), m.deliveryWaitWallS(), m.sphereDisplacementMm().x(), m.sphereDisplacementMm().y(),
                m.sphereDisplacementMm().z());
  return line;
}

std::string SimRig::control(std::string_view command) {
  const std::vector<std::string> w = words(command);
  if (w.empty()) return "error: empty command; " + std::string(kControlHelp);
  if (w[0] == "status" && w.size() == 1) return "ok " + statusLine();
  if (w[0] == "help") return std::string("ok ") + kControlHelp;
  if (w[0] != "fault" || w.size() < 2) return "error: unknown command '" + std::string(command) + "'; " + kControlHelp;

  double n = 0;
  const auto number = [&](std::size_t i) { return w.size() == i + 1 && parseNumber(w[i], n); };
  spdlog::info("control: {}", command);
  if (w[1] == "clear" && w.size() == 2) {
    if (modbus_) modbus_->clearFaults();
    model_.illuminationFilter().clearFaults();
    model_.detectionFilter().clearFaults();
    model_.wheel().clearFaults();
    model_.turntable().setFaults({});
    model_.setSphereDisplacementMm(Eigen::Vector3d::Zero());
    if (camera_) {
      camera_->clearFaults();
      camera_->reconnect();
    }
    return "ok faults cleared";
  }
  if (w[1] == "camera" && w.size() >= 3) {
    if (!camera_) return "error: no camera is served (started with --no-camera)";
    if (w[2] == "drop" && number(3) && n >= 0) { camera_->dropNextFrames(static_cast<int>(n)); return "ok"; }
    if (w[2] == "delay" && number(3) && n >= 0) {
      camera_->delayFrames(std::chrono::milliseconds(static_cast<long>(n)));
      return "ok";
    }
    if (w[2] == "disconnect" && w.size() == 3) { camera_->disconnect(); return "ok"; }
    if (w[2] == "reconnect" && w.size() == 3) { camera_->reconnect(); return "ok"; }
  }
  if (w[1] == "modbus" && w.size() == 4 && w[2] == "drop" && number(3) && n >= 0) {
    if (!modbus_) return "error: Modbus is not served";
    modbus_->dropReplies(static_cast<int>(n));
    return "ok";
  }
  if (w[1] == "turntable" && w.size() == 4 && w[2] == "alarm") {
    unsigned code = 0;
    const auto [end, ec] = std::from_chars(w[3].data(), w[3].data() + w[3].size(), code, 0x10);
    if (ec != std::errc() || end != w[3].data() + w[3].size() || code == 0 || code > 0xff)
      return "error: alarm code must be a hex byte 01…ff, got '" + w[3] + "'";
    model_.turntable().raiseAlarm(static_cast<std::uint16_t>(code));
    return "ok";
  }
  if (w[1] == "turntable" && w.size() >= 4 && (w[2] == "offset" || w[2] == "slip" || w[2] == "backlash")) {
    // Mechanical faults (sim::TurntableFaults): each replaces the stage's earlier mechanical ones.
    double deg = 0, at = std::nan("");
    const bool atGiven = w.size() == 6 && w[2] == "slip" && w[4] == "at" && parseNumber(w[5], at) && std::isfinite(at);
    if (!parseNumber(w[3], deg) || !std::isfinite(deg) || std::abs(deg) > 10.0 || (w.size() != 4 && !atGiven))
      return "error: expected 'fault turntable " + w[2] + " DEG" + (w[2] == "slip" ? " [at ANGLE]" : "") +
             "' with |DEG| ≤ 10, got '" + std::string(command) + "'";
    if (w[2] == "backlash" && deg < 0) return "error: backlash must be ≥ 0°, got " + w[3];
    TurntableFaults faults;
    if (w[2] == "offset") faults.offsetDeg = deg;
    if (w[2] == "slip") faults.slipDeg = deg, faults.slipAtDeg = at;
    if (w[2] == "backlash") faults.backlashDeg = deg;
    model_.turntable().setFaults(faults);
    return "ok";
  }
  if (w[1] == "sphere" && w.size() >= 3 && w[2] == "displaced") {
    // The sample mounted off the turntable axis (sim::FrameState::sphereDisplacementMm).
    Eigen::Vector3d d;
    bool ok = w.size() == 6;
    for (int i = 0; ok && i < 3; ++i) ok = parseNumber(w[3 + i], d(i)) && std::isfinite(d(i)) && std::abs(d(i)) <= 20.0;
    if (!ok) return "error: expected 'fault sphere displaced DX DY DZ' in mm with each |D| ≤ 20, got '" + std::string(command) + "'";
    model_.setSphereDisplacementMm(d);
    return "ok";
  }
  if (w[1] == "filter" && w.size() == 5 && (w[2] == "illumination" || w[2] == "detection")) {
    VariSpec& filter = w[2] == "illumination" ? model_.illuminationFilter() : model_.detectionFilter();
    if (w[3] == "fail" && number(4) && n >= 0) { filter.failNextTunes(static_cast<int>(n)); return "ok"; }
    if (w[3] == "slow" && number(4) && n >= 1) { filter.setSettleFactor(n); return "ok"; }
  }
  if (w[1] == "wheel" && w.size() == 4 && w[2] == "stall" && (w[3] == "on" || w[3] == "off")) {
    model_.wheel().setStalled(w[3] == "on");
    return "ok";
  }
  return "error: cannot parse '" + std::string(command) + "'; " + kControlHelp;
}

}  // namespace brrdf::sim
