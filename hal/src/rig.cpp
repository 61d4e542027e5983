// rig.cpp — URI → driver + transport, for every device of a rig config, with per-device reports.
#include "brrdf/hal/rig.hpp"

#include <cstdio>
#include <functional>
#include <sstream>

#include "brrdf/hal/aravis_camera.hpp"
#include "brrdf/hal/device_instance.hpp"
#include "brrdf/hal/device_uri.hpp"
#include "brrdf/hal/fw102c.hpp"
#include "brrdf/hal/modbus_turntable.hpp"
#include "brrdf/hal/transports.hpp"
#include "brrdf/hal/varispec.hpp"

namespace brrdf::hal {
namespace {

Error wrongScheme(const std::string& role, const DeviceUri& uri, const char* expected) {
  return Error{ErrorCode::kConfig, role + " (" + uri.text + ")",
               std::string("a ") + role + " is reached by " + expected + ", not " + uri.schemeName() + "://"};
}

std::string fixed(double v, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, v);
  return text;
}

std::string describe(const Result<DeviceIdentity>& id) {
  if (!id) return "identity unavailable (" + id.error().what() + ")";
  std::string s = id->model;
  if (!id->serial.empty()) s += ", serial " + id->serial;
  if (!id->firmware.empty()) s += ", firmware " + id->firmware;
  return s;
}

template <typename T>
void report(std::vector<DeviceReport>& out, std::string role, const std::string& uri, const Result<T>& opened) {
  out.push_back({std::move(role), uri, opened.ok(), opened.ok() ? "open" : opened.error().what()});
}

}  // namespace

Result<std::unique_ptr<Turntable>> openTurntable(const TurntableSection& section) {
  Result<DeviceUri> uri = parseDeviceUri(section.uri);
  if (!uri) return uri.error();
  ModbusTurntableOptions o;
  if (uri->scheme == UriScheme::kModbusTcp) {
    o.transport = ModbusTurntableOptions::Transport::kTcp;
    o.host = uri->host;
    o.port = uri->port;
  } else if (uri->scheme == UriScheme::kModbusRtu) {
    o.transport = ModbusTurntableOptions::Transport::kRtu;
    o.device = uri->path;
    o.baud = uri->baud();
    o.parity = uri->parity();
    o.dataBits = uri->dataBits();
    o.stopBits = uri->stopBits();
  } else {
    return wrongScheme("turntable", uri.value(), "modbus-tcp:// or modbus-rtu://");
  }
  o.unitId = uri->unit();
  o.speedDegS = section.speedDegPerS;
  o.accelDegS2 = o.decelDegS2 = section.accelDegPerS2;
  o.minDeg = section.minDeg;
  o.maxDeg = section.maxDeg;
  Result<std::unique_ptr<ModbusTurntable>> table = ModbusTurntable::open(o);
  if (!table) return table.error();
  return std::unique_ptr<Turntable>(std::move(table).value());
}

Result<std::unique_ptr<TunableFilter>> openTunableFilter(const FilterSection& section, const std::string& role) {
  Result<DeviceUri> uri = parseDeviceUri(section.uri);
  if (!uri) return uri.error();
  Result<std::unique_ptr<ByteLink>> link = openByteLink(uri.value());
  if (!link) return link.error();
  VariSpecOptions o;
  o.name = role;
  Result<std::unique_ptr<VariSpecFilter>> filter = VariSpecFilter::open(std::move(link).value(), o);
  if (!filter) return filter.error();
  return std::unique_ptr<TunableFilter>(std::move(filter).value());
}

Result<std::unique_ptr<LedWheel>> openLedWheel(const WheelSection& section) {
  Result<DeviceUri> uri = parseDeviceUri(section.uri);
  if (!uri) return uri.error();
  Result<std::unique_ptr<ByteLink>> link = openByteLink(uri.value());
  if (!link) return link.error();
  Result<std::unique_ptr<Fw102cWheel>> wheel = Fw102cWheel::open(std::move(link).value(), Fw102cOptions{});
  if (!wheel) return wheel.error();
  return std::unique_ptr<LedWheel>(std::move(wheel).value());
}

Result<std::unique_ptr<Camera>> openCamera(const CameraSection& section) {
  Result<DeviceUri> uri = parseDeviceUri(section.uri);
  if (!uri) return uri.error();
  AravisCameraOptions o;
  if (uri->scheme == UriScheme::kGige) o.device = uri->host;
  else if (uri->scheme == UriScheme::kAravis) o.device = uri->deviceId;
  else return wrongScheme("camera", uri.value(), "gige:// or aravis://");
  o.frameTimeout = std::chrono::milliseconds(static_cast<long>(section.frameTimeoutS * 1000));
  Result<std::unique_ptr<AravisCamera>> camera = AravisCamera::open(o);
  if (!camera) return camera.error();
  return std::unique_ptr<Camera>(std::move(camera).value());
}

namespace {

/// Wraps a driver factory in its framework instance (state, locking, logging, retries, re-open
/// after a disconnect) and opens it once now; the report says whether that first open worked.
template <typename Instance, typename Interface, typename Factory>
std::unique_ptr<Interface> openInstance(std::vector<DeviceReport>& reports, const std::string& role,
                                        const std::string& uri, Factory factory) {
  auto instance = std::make_unique<Instance>(role, std::move(factory));
  const Status opened = instance->initialise();
  report(reports, role, uri, opened);
  if (!opened) return nullptr;
  return instance;
}

}  // namespace

Rig Rig::open(const RigConfig& config) {
  Rig rig;
  rig.config_ = config;
  const RigConfig& c = config;  // the factories copy their section: they outlive this call
  rig.turntable_ = openInstance<TurntableInstance, Turntable>(
      rig.reports_, "turntable", c.turntable.uri, [s = c.turntable] { return openTurntable(s); });
  rig.illuminationFilter_ = openInstance<TunableFilterInstance, TunableFilter>(
      rig.reports_, "illumination filter", c.illuminationFilter.uri,
      [s = c.illuminationFilter] { return openTunableFilter(s, "illumination filter"); });
  rig.detectionFilter_ = openInstance<TunableFilterInstance, TunableFilter>(
      rig.reports_, "detection filter", c.detectionFilter.uri,
      [s = c.detectionFilter] { return openTunableFilter(s, "detection filter"); });
  rig.ledWheel_ = openInstance<LedWheelInstance, LedWheel>(rig.reports_, "LED wheel", c.ledWheel.uri,
                                                           [s = c.ledWheel] { return openLedWheel(s); });
  rig.camera_ = openInstance<CameraInstance, Camera>(rig.reports_, "camera", c.camera.uri,
                                                     [s = c.camera] { return openCamera(s); });
  return rig;
}

namespace {

/// A factory that hands out one given device, once: there is nothing to re-open it from.
template <typename Interface>
std::function<Result<std::unique_ptr<Interface>>()> givenOnce(std::unique_ptr<Interface> device, std::string role) {
  auto held = std::make_shared<std::unique_ptr<Interface>>(std::move(device));
  return [held, role = std::move(role)]() -> Result<std::unique_ptr<Interface>> {
    if (!*held)
      return Error{ErrorCode::kDisconnected, role,
                   "a device given to Rig::fromDevices cannot be re-opened after a disconnect"};
    return std::move(*held);
  };
}

/// Wraps a given device in its framework instance; the report says who it is.
template <typename Instance, typename Interface>
std::unique_ptr<Interface> adopt(std::vector<DeviceReport>& reports, const std::string& role,
                                 std::unique_ptr<Interface> device) {
  if (!device) {
    reports.push_back({role, "", false, "no device given"});
    return nullptr;
  }
  auto instance = std::make_unique<Instance>(role, givenOnce<Interface>(std::move(device), role));
  if (const Status opened = instance->initialise(); !opened) {
    reports.push_back({role, "", false, opened.error().what()});
    return nullptr;
  }
  const Result<DeviceIdentity> id = instance->identity();
  reports.push_back({role, id ? id->uri : std::string(), id.ok(), describe(id)});
  return instance;
}

}  // namespace

Rig Rig::fromDevices(RigConfig config, std::unique_ptr<Turntable> turntable,
                     std::unique_ptr<TunableFilter> illuminationFilter, std::unique_ptr<TunableFilter> detectionFilter,
                     std::unique_ptr<LedWheel> ledWheel, std::unique_ptr<Camera> camera) {
  Rig rig;
  rig.config_ = std::move(config);
  rig.turntable_ = adopt<TurntableInstance>(rig.reports_, "turntable", std::move(turntable));
  rig.illuminationFilter_ =
      adopt<TunableFilterInstance>(rig.reports_, "illumination filter", std::move(illuminationFilter));
  rig.detectionFilter_ = adopt<TunableFilterInstance>(rig.reports_, "detection filter", std::move(detectionFilter));
  rig.ledWheel_ = adopt<LedWheelInstance>(rig.reports_, "LED wheel", std::move(ledWheel));
  rig.camera_ = adopt<CameraInstance>(rig.reports_, "camera", std::move(camera));
  return rig;
}

bool Rig::allOpen() const {
  for (const DeviceReport& r : reports_)
    if (!r.ok) return false;
  return true;
}

const std::vector<DeviceReport>& Rig::probe() {
  for (DeviceReport& r : reports_) {
    if (!r.ok) continue;
    std::ostringstream d;
    if (r.role == "turntable") {
      d << describe(turntable_->identity());
      const Result<TurntableState> s = turntable_->state();
      if (s) {
        d << "; at " << fixed(s->positionDeg, 2) << "°" << (s->moving ? ", moving" : "")
          << (s->alarmCode ? ", ALARM 0x" + std::to_string(s->alarmCode) : std::string(", no alarm"));
        if (s->rigTimeMs) d << ", rig time " << fixed(s->rigTimeMs / 1000.0, 1) << " s";
      } else {
        d << "; state unavailable (" << s.error().what() << ")";
        r.ok = false;
      }
    } else if (r.role == "camera") {
      d << describe(camera_->identity());
      const Result<SensorInfo> s = camera_->sensorInfo();
      if (s)
        d << "; " << s->widthPx << "×" << s->heightPx << " " << s->pixelFormat << ", exposure "
          << fixed(s->minExposureUs, 0) << "–" << fixed(s->maxExposureUs, 0) << " µs";
      else {
        d << "; sensor unavailable (" << s.error().what() << ")";
        r.ok = false;
      }
      const Result<std::optional<double>> t = camera_->temperatureC();
      if (t && t.value()) d << ", " << fixed(*t.value(), 1) << " °C";
    } else if (r.role == "LED wheel") {
      d << describe(ledWheel_->identity()) << "; " << ledWheel_->slotCount() << " slots";
      const Result<int> p = ledWheel_->position();
      if (p) d << ", at slot " << p.value();
      else {
        d << ", position unavailable (" << p.error().what() << ")";
        r.ok = false;
      }
    } else {
      TunableFilter* f = r.role == "illumination filter" ? illuminationFilter_.get() : detectionFilter_.get();
      d << describe(f->identity()) << "; range " << fixed(f->range().minNm, 1) << "–" << fixed(f->range().maxNm, 1)
        << " nm";
      const Result<double> w = f->wavelengthNm();
      if (w) d << ", tuned to " << fixed(w.value(), 3) << " nm";
      else {
        d << ", wavelength unavailable (" << w.error().what() << ")";
        r.ok = false;
      }
    }
    r.detail = d.str();
  }
  return reports_;
}

}  // namespace brrdf::hal
