// inprocess_rig.cpp — the HAL's device interfaces on the simulator's models, called directly,
// with what each protocol server and HAL driver between them would do: the same units, the same
// bytes to the ASCII engines, the same observation points on the stepped clock.
#include "brrdf/hal/drive_units.hpp"
#include "brrdf/sim/inprocess_rig.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

namespace brrdf::sim {
namespace {

using hal::Error;
using hal::ErrorCode;
using hal::Status;

constexpr const char* kTurntableUri = "inprocess://turntable";
constexpr const char* kIlluminationFilterUri = "inprocess://illumination-filter";
constexpr const char* kDetectionFilterUri = "inprocess://detection-filter";
constexpr const char* kLedWheelUri = "inprocess://led-wheel";
constexpr const char* kCameraUri = "inprocess://camera";

std::string fixed(double v, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

/// A value as it reaches a driver printed with `decimals` places (V?, W?), parsed back.
double asPrinted(double v, int decimals) {
  const std::string text = fixed(v, decimals);
  double parsed = 0.0;
  std::from_chars(text.data(), text.data() + text.size(), parsed);
  return parsed;
}

using hal::toCenti;  // the drive's 0.01° units, converted exactly as the Modbus driver does

std::optional<int> parseInt(std::string_view s) {
  int v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::string degText(double deg) { return fixed(deg, 2) + "°"; }

std::string hexByte(unsigned code) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%02X", code);
  return text;
}

/// The alarms the turntable model raises, named as the AZ manual (and the Modbus driver) names them.
const char* describeAlarm(std::uint16_t code) {
  switch (code) {
    case turntable_alarm::kHardwareOvertravel: return "hardware overtravel";
    case turntable_alarm::kSoftwareOvertravel: return "software overtravel";
    case turntable_alarm::kOperationDataError: return "operation data error";
    default: return "alarm raised on the simulator";
  }
}

// ---------------------------------------------------------------------------------------------

/// The Modbus turntable driver and the simulator's register map, folded into direct calls.
class InProcessTurntable final : public hal::Turntable {
public:
  /// The profile in the drive's units; the soft limits are the stage's (the rig config's).
  InProcessTurntable(RigModel& model, std::int32_t speedCenti, std::int32_t accelCenti)
      : model_(model), table_(model.turntable()), speedCenti_(speedCenti), accelCenti_(accelCenti),
        minDeg_(model.config().turntable.minDeg), maxDeg_(model.config().turntable.maxDeg) {}

  hal::Result<hal::DeviceIdentity> identity() override {
    observe();
    return hal::DeviceIdentity{"simulated AZ turntable (in-process)", "", "", kTurntableUri};
  }

  Status home() override {
    if (Status s = requireNoAlarm(); !s) return s;
    static_cast<void>(table_.home());  // ZHOME's rising edge
    return checkStartedWithoutAlarm("return to home");
  }

  Status moveTo(double angleDeg) override {
    const auto target = toCenti(angleDeg);
    if (!target) return fail(ErrorCode::kOutOfRange, "target is not a representable angle");
    if (angleDeg < minDeg_ || angleDeg > maxDeg_)
      return fail(ErrorCode::kOutOfRange,
                  "target " + degText(angleDeg) + " outside the limits " + degText(minDeg_) + "…" + degText(maxDeg_));
    if (Status s = requireNoAlarm(); !s) return s;
    // Direct data in the drive's units, as the register map divides them back (0x005A…0x0063).
    static_cast<void>(table_.moveAbsolute(*target / 100.0, speedCenti_ / 100.0, accelCenti_ / 100.0,
                                          accelCenti_ / 100.0));
    return checkStartedWithoutAlarm("move");
  }

  Status stop() override {
    observe();
    table_.stop();  // STOP's rising edge
    return hal::ok();
  }

  Status waitUntilInPosition(hal::Milliseconds timeout) override {
    observe();  // the poll: on a stepped clock the motion is done now
    if (const std::uint16_t alarm = table_.alarmCode(); alarm != turntable_alarm::kNone) return alarmError(alarm, "");
    if (table_.moving())
      return fail(ErrorCode::kTimeout, "not in position after " + std::to_string(timeout.count()) + " ms (at " +
                                           degText(centi(table_.positionDeg()) / 100.0) + ")");
    return hal::ok();
  }

  hal::Result<hal::TurntableState> state() override {
    observe();
    hal::TurntableState s;
    const bool moving = table_.moving();
    const std::uint16_t alarm = table_.alarmCode();
    s.positionDeg = centi(table_.positionDeg()) / 100.0;  // feedback position, 0.01° (0x0120)
    s.moving = moving;
    s.inPosition = !moving && alarm == turntable_alarm::kNone;
    s.ready = s.inPosition;  // STOP is never held: the driver releases it at once
    s.alarmCode = alarm;
    // Register 0x0200: rig time in ms, 32 bits, wrapping.
    s.rigTimeMs = static_cast<std::uint32_t>(
        static_cast<std::uint64_t>(std::llround(model_.clock().nowS() * 1000.0)) & 0xFFFFFFFFu);
    return s;
  }

  Status resetAlarm() override {
    observe();
    table_.resetAlarm();  // ALM-RST's rising edge
    if (const std::uint16_t alarm = table_.alarmCode(); alarm != turntable_alarm::kNone)
      return alarmError(alarm, "ALM-RST did not clear ");
    return hal::ok();
  }

private:
  static std::int32_t centi(double deg) { return static_cast<std::int32_t>(std::lround(deg * 100.0)); }

  /// What every request to the drive does first (TurntableRegisterMap): on the stepped clock the
  /// motion in progress is taken as waited for.
  void observe() { model_.clock().observe(table_.moveEndS()); }

  [[nodiscard]] Error fail(ErrorCode code, std::string message) const {
    return Error{code, std::string("turntable (") + kTurntableUri + ")", std::move(message)};
  }
  [[nodiscard]] Error alarmError(std::uint16_t code, const std::string& context) const {
    return fail(ErrorCode::kAlarm, context + "alarm " + hexByte(code) + " (" + describeAlarm(code) + ")");
  }
  Status requireNoAlarm() {
    observe();
    if (const std::uint16_t alarm = table_.alarmCode(); alarm != turntable_alarm::kNone)
      return alarmError(alarm, "drive is in ");
    return hal::ok();
  }
  Status checkStartedWithoutAlarm(const char* what) {
    observe();  // the driver reads the status right after the command
    if (const std::uint16_t alarm = table_.alarmCode(); alarm != turntable_alarm::kNone)
      return alarmError(alarm, std::string(what) + " refused: ");
    return hal::ok();
  }

  RigModel& model_;
  sim::Turntable& table_;  // (Turntable alone names the hal interface in here)
  std::int32_t speedCenti_;
  std::int32_t accelCenti_;
  double minDeg_;
  double maxDeg_;
};

// ---------------------------------------------------------------------------------------------

/// The VariSpec driver and the filter's ASCII server, folded into calls of the model's engine.
class InProcessFilter final : public hal::TunableFilter {
public:
  InProcessFilter(RigModel& model, VariSpec& filter, std::string role, const char* uri)
      : model_(model), filter_(filter), device_(std::move(role) + " (" + uri + ")"), uri_(uri) {}

  /// As VariSpecFilter::open: ESC, R1, I1, wait until ready, the status, the range from V?.
  Status open() {
    feed("\x1b");
    feed("R1\r");
    feed("I1\r");
    if (Status s = waitReady("initialisation (I1)", hal::Milliseconds(10000)); !s) return s;
    const hal::Result<std::uint8_t> status = checkStatus("initialisation (I1)");
    if (!status) return status.error();
    if ((status.value() & varispec_status::kInitialised) == 0)
      return fail(ErrorCode::kNotInitialised, "I1 finished but the status byte has bit 0x01 'initialised' clear");
    const VariSpecConfig& c = filter_.config();
    range_ = hal::WavelengthRange{asPrinted(c.minNm, 2), asPrinted(c.maxNm, 2)};
    identity_ = hal::DeviceIdentity{"VariSpec LCTF " + fixed(c.minNm, 2) + "-" + fixed(c.maxNm, 2) + " nm",
                                    c.serialNumber, c.firmwareRevision, uri_};
    return hal::ok();
  }

  hal::Result<hal::DeviceIdentity> identity() override { return identity_; }
  [[nodiscard]] hal::WavelengthRange range() const override { return range_; }

  Status tune(double wavelengthNm, hal::Milliseconds timeout) override {
    if (!std::isfinite(wavelengthNm) || wavelengthNm < range_.minNm || wavelengthNm > range_.maxNm)
      return fail(ErrorCode::kOutOfRange, fixed(wavelengthNm, 3) + " nm is outside the filter's range " +
                                              fixed(range_.minNm, 3) + "–" + fixed(range_.maxNm, 3) +
                                              " nm (from V?); not sent");
    const std::string target = fixed(wavelengthNm, 3);
    const std::string cmd = "W " + target;
    feed(cmd + "\r");
    if (Status s = waitReady("settling to " + target + " nm", timeout); !s) return s;
    const hal::Result<std::uint8_t> status = checkStatus("tune '" + cmd + "'");
    if (!status) return status.error();
    if ((status.value() & varispec_status::kInitialised) == 0)
      return fail(ErrorCode::kNotInitialised,
                  "after '" + cmd + "' the filter reports it is not initialised (power cycled?); reopen it");
    return hal::ok();
  }

  hal::Result<double> wavelengthNm() override {
    observe();  // "W?" is an exchange with the filter; its answer has 3 decimals
    return asPrinted(filter_.wavelengthNm(), 3);
  }

private:
  /// One exchange with the filter, as its server serves it: the filter is observed first.
  std::string feed(std::string_view bytes) {
    observe();
    return filter_.feed(bytes);
  }
  void observe() { model_.clock().observe(filter_.busyUntilS()); }

  /// '!' until '>'; on the stepped clock the first poll finds the settle done.
  Status waitReady(const std::string& what, hal::Milliseconds total) {
    const std::string answer = feed("!");
    if (answer == "!>") return hal::ok();
    return fail(ErrorCode::kTimeout, what + " not finished within " + std::to_string(total.count()) +
                                         " ms (the filter still answers '!<')");
  }

  /// '@'; with the error bit set, reads the code (R?), clears it (R1), and fails kDeviceError.
  hal::Result<std::uint8_t> checkStatus(const std::string& after) {
    const std::string answer = feed("@");
    if (answer.size() != 2 || answer[0] != '@')
      return fail(ErrorCode::kProtocol, "'@': expected the echo and one byte, got \"" + answer + "\"");
    const auto status = static_cast<std::uint8_t>(answer[1]);
    if ((status & varispec_status::kError) == 0) return status;
    const int code = filter_.errorCode();
    feed("R?\r");
    feed("R1\r");
    return fail(ErrorCode::kDeviceError,
                after + ": the filter latched error " + std::to_string(code) + " (R?); cleared with R1");
  }

  [[nodiscard]] Error fail(ErrorCode code, std::string message) const { return Error{code, device_, std::move(message)}; }

  RigModel& model_;
  VariSpec& filter_;
  std::string device_;
  const char* uri_;
  hal::WavelengthRange range_;
  hal::DeviceIdentity identity_;
};

// ---------------------------------------------------------------------------------------------

/// The FW102C driver and the wheel's ASCII server, folded into calls of the model's engine.
class InProcessWheel final : public hal::LedWheel {
public:
  explicit InProcessWheel(RigModel& model) : model_(model), wheel_(model.wheel()) {}

  /// As Fw102cWheel::open: the identity (*idn?) and the slot count (pcount?).
  Status open() {
    hal::Result<std::string> idn = query("*idn?");
    if (!idn) return idn.error();
    const std::string& text = idn.value();
    identity_.uri = kLedWheelUri;
    identity_.model = text;
    if (const auto v = text.rfind(" version "); v != std::string::npos) {
      identity_.model = text.substr(0, v);
      identity_.firmware = text.substr(v + 9);
    }
    hal::Result<std::string> count = query("pcount?");
    if (!count) return count.error();
    slots_ = parseInt(count.value()).value_or(0);
    if (slots_ != 6 && slots_ != 12)
      return fail(ErrorCode::kProtocol, "'pcount?': expected 6 or 12, got \"" + count.value() + "\"");
    return hal::ok();
  }

  hal::Result<hal::DeviceIdentity> identity() override { return identity_; }
  [[nodiscard]] int slotCount() const override { return slots_; }

  Status select(int slot, hal::Milliseconds timeout) override {
    if (slot < 1 || slot > slots_)
      return fail(ErrorCode::kOutOfRange,
                  "slot " + std::to_string(slot) + " is outside 1…" + std::to_string(slots_) + " (pcount?); not sent");
    const std::string cmd = "pos=" + std::to_string(slot);
    hal::Result<std::string> body = exchange(cmd);
    if (!body) return body.error();
    if (body.value() == kNoPrompt) {
      std::string where = "the wheel does not answer 'pos?' either";
      if (hal::Result<int> at = position(); at) where = "the wheel reports slot " + std::to_string(at.value());
      return fail(ErrorCode::kTimeout, "the move to slot " + std::to_string(slot) + " did not end within " +
                                           std::to_string(timeout.count()) + " ms (no prompt after '" + cmd + "'; " +
                                           where + "; jammed?)");
    }
    if (!body.value().empty())
      return fail(ErrorCode::kProtocol, "'" + cmd + "': expected only the prompt, got \"" + body.value() + "\"");
    return hal::ok();
  }

  hal::Result<int> position() override {
    hal::Result<std::string> answer = query("pos?");
    if (!answer) return answer.error();
    const int slot = parseInt(answer.value()).value_or(0);
    if (slot < 1 || slot > slots_)
      return fail(ErrorCode::kProtocol, "'pos?': expected a slot 1…" + std::to_string(slots_) + ", got \"" +
                                            answer.value() + "\"");
    return slot;
  }

private:
  static constexpr std::string_view kPrompt = "> ";
  static constexpr const char* kNoPrompt = "\x01no prompt";

  /// `cmd` CR to the engine, as the wheel's server pumps it: a prompt due later (the end of a
  /// move) is waited for on the clock — on the stepped clock at once, the clock then at the
  /// move's end — and the engine continued. Returns what precedes the prompt, kNoPrompt when
  /// none comes (a stalled wheel), kDeviceError for "Command error …".
  hal::Result<std::string> exchange(const std::string& cmd) {
    const std::string echo = cmd + "\r";
    AsciiReply reply = wheel_.feed(echo);
    std::string text = reply.now;
    while (!reply.later.empty()) {
      static_cast<void>(model_.clock().wallDurationUntil(reply.laterAtS));
      text += reply.later;
      reply = wheel_.feed({});
      text += reply.now;
    }
    if (text.compare(0, echo.size(), echo) != 0)
      return fail(ErrorCode::kProtocol, "'" + cmd + "': expected the echo, got \"" + text + "\"");
    text.erase(0, echo.size());
    const auto at = text.find(kPrompt);
    if (at == std::string::npos) return std::string(kNoPrompt);
    std::string body = text.substr(0, at);
    if (body.rfind("Command error", 0) == 0) {
      if (!body.empty() && body.back() == '\r') body.pop_back();
      return fail(ErrorCode::kDeviceError, "'" + cmd + "': the wheel answered \"" + body + "\"");
    }
    return body;
  }

  /// A query: one answer line before the prompt.
  hal::Result<std::string> query(const std::string& cmd) {
    hal::Result<std::string> body = exchange(cmd);
    if (!body) return body.error();
    const std::string& b = body.value();
    if (b == kNoPrompt || b.size() < 2 || b.back() != '\r' || b.find('\r') != b.size() - 1)
      return fail(ErrorCode::kProtocol, "'" + cmd + "': expected one answer line before the prompt");
    return b.substr(0, b.size() - 1);
  }

  [[nodiscard]] Error fail(ErrorCode code, std::string message) const {
    return Error{code, std::string("LED wheel (") + kLedWheelUri + ")", std::move(message)};
  }

  RigModel& model_;
  Fw102c& wheel_;
  int slots_ = 0;
  hal::DeviceIdentity identity_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

struct InProcessRig::CameraState {
  std::mutex mutex;
  double exposureUs = kCameraPowerUpExposureUs;  ///< the ExposureTime register: whole µs
  std::uint64_t framesExposed = 0;               ///< the next frame's index (FrameRequest::frameIndex)
};

namespace {

/// The frame id the Aravis driver reports for the GigE camera's frame of this index: GVSP's 16-bit
/// block id, 0 skipped (it means "none"), counted from Aravis' fake-camera start value 65400 —
/// measured through the driver: 65401, 65402 … 65535, 1, 2 …
std::uint64_t gvspBlockId(std::uint64_t frameIndex) { return (65400u + frameIndex) % 65535u + 1u; }

/// The Aravis driver and the GigE camera, folded into RigModel::exposeAndRender.
class InProcessCamera final : public hal::Camera {
public:
  InProcessCamera(RigModel& model, InProcessRig::CameraState& state, std::string serial)
      : model_(model), state_(state), serial_(std::move(serial)) {}

  hal::Result<hal::DeviceIdentity> identity() override {
    return hal::DeviceIdentity{"brrdf SimCam", serial_, "", kCameraUri};
  }

  hal::Result<hal::SensorInfo> sensorInfo() override {
    const SensorConfig& sensor = model_.config().sensor;
    return hal::SensorInfo{sensor.widthPx, sensor.heightPx, "Mono16", kCameraMinExposureUs, kCameraMaxExposureUs};
  }

  Status setExposureUs(double exposureUs) override {
    if (!std::isfinite(exposureUs) || exposureUs < kCameraMinExposureUs || exposureUs > kCameraMaxExposureUs)
      return fail(ErrorCode::kOutOfRange, "exposure " + us(exposureUs) + " outside the camera's " +
                                              us(kCameraMinExposureUs) + " … " + us(kCameraMaxExposureUs));
    std::lock_guard lock(state_.mutex);
    // ExposureTime is a GenICam converter onto a 32-bit integer register of µs: the fraction is
    // cut off (Aravis converts the float with a C cast), and that is what the frame exposes.
    state_.exposureUs = std::trunc(exposureUs);
    return hal::ok();
  }

  hal::Result<hal::Frame> snap(hal::Milliseconds /*timeout*/) override {
    const SensorConfig& sensor = model_.config().sensor;
    std::lock_guard lock(state_.mutex);
    hal::Frame frame;
    frame.widthPx = sensor.widthPx;
    frame.heightPx = sensor.heightPx;
    frame.exposureUs = state_.exposureUs;
    const std::uint64_t index = state_.framesExposed++;
    frame.frameId = gvspBlockId(index);
    frame.pixels.resize(static_cast<std::size_t>(sensor.widthPx) * static_cast<std::size_t>(sensor.heightPx));
    model_.exposeAndRender(state_.exposureUs, index, frame.pixels);
    return frame;
  }

  hal::Result<std::optional<double>> temperatureC() override { return std::optional<double>{kCameraTemperatureC}; }

private:
  static std::string us(double v) {
    if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 1e15)
      return std::to_string(static_cast<long long>(v)) + " µs";
    return std::to_string(v) + " µs";
  }
  [[nodiscard]] Error fail(ErrorCode code, std::string message) const {
    return Error{code, std::string("camera (") + kCameraUri + ")", std::move(message)};
  }

  RigModel& model_;
  InProcessRig::CameraState& state_;
  std::string serial_;
};

/// The 0.01° units the HAL sends a profile value in; refused as ModbusTurntable::open refuses it.
std::int32_t profileCenti(double value, const char* what) {
  const auto c = toCenti(value);
  if (!c || *c <= 0)
    throw std::invalid_argument(std::string("in-process rig: turntable ") + what + " must be positive (≥ 0.01 units), got " +
                                std::to_string(value));
  return *c;
}

SimRigConfig validated(SimRigConfig config) {
  config.validate();
  return config;
}

}  // namespace

InProcessRig::InProcessRig(Material material, SimRigConfig config, std::uint64_t seed, InProcessRigOptions options)
    : options_(std::move(options)),
      model_(std::move(material), validated(std::move(config)), seed, ClockMode::kStepped),
      camera_(std::make_unique<CameraState>()) {
  static_cast<void>(profileCenti(options_.motion.speedDegS, "speed"));
  static_cast<void>(profileCenti(options_.motion.accelDegS2, "acceleration"));
  model_.turntable().setFaults(options_.turntableFaults);
  model_.setSphereDisplacementMm(options_.sphereDisplacementMm);
}

InProcessRig::~InProcessRig() = default;

hal::Result<std::unique_ptr<hal::Turntable>> InProcessRig::openTurntable() {
  auto table = std::make_unique<InProcessTurntable>(model_, profileCenti(options_.motion.speedDegS, "speed"),
                                                    profileCenti(options_.motion.accelDegS2, "acceleration"));
  // ModbusTurntable::open reads the status once.
  if (hal::Result<hal::TurntableState> s = table->state(); !s) return s.error();
  return std::unique_ptr<hal::Turntable>(std::move(table));
}

hal::Result<std::unique_ptr<hal::TunableFilter>> InProcessRig::openIlluminationFilter() {
  auto filter = std::make_unique<InProcessFilter>(model_, model_.illuminationFilter(), "illumination filter",
                                                  kIlluminationFilterUri);
  if (Status s = filter->open(); !s) return s.error();
  return std::unique_ptr<hal::TunableFilter>(std::move(filter));
}

hal::Result<std::unique_ptr<hal::TunableFilter>> InProcessRig::openDetectionFilter() {
  auto filter =
      std::make_unique<InProcessFilter>(model_, model_.detectionFilter(), "detection filter", kDetectionFilterUri);
  if (Status s = filter->open(); !s) return s.error();
  return std::unique_ptr<hal::TunableFilter>(std::move(filter));
}

hal::Result<std::unique_ptr<hal::LedWheel>> InProcessRig::openLedWheel() {
  auto wheel = std::make_unique<InProcessWheel>(model_);
  if (Status s = wheel->open(); !s) return s.error();
  return std::unique_ptr<hal::LedWheel>(std::move(wheel));
}

hal::Result<std::unique_ptr<hal::Camera>> InProcessRig::openCamera() {
  return std::unique_ptr<hal::Camera>(std::make_unique<InProcessCamera>(model_, *camera_, options_.cameraSerial));
}

std::uint64_t InProcessRig::framesExposed() const {
  std::lock_guard lock(camera_->mutex);
  return camera_->framesExposed;
}

hal::RigConfig InProcessRig::halRigConfig() const {
  const SimRigConfig& c = model_.config();
  hal::RigConfig r;
  r.geometry.sphereRadiusMm = c.geometry.sphereRadiusMm;
  r.geometry.cameraDistanceMm = c.geometry.sphereCentreMm.z();  // the sphere sits on the optical axis
  r.geometry.focalPx = c.geometry.camera.focalPx;  // at the delivered size, with its principal point
  r.geometry.principalXPx = c.geometry.camera.principalXPx;
  r.geometry.principalYPx = c.geometry.camera.principalYPx;
  r.geometry.lightDistanceMm = c.geometry.lightDistanceMm;
  r.geometry.lightElevationDeg = c.geometry.lightElevationDeg;
  r.turntable.uri = kTurntableUri;
  r.turntable.speedDegPerS = options_.motion.speedDegS;
  r.turntable.accelDegPerS2 = options_.motion.accelDegS2;
  r.turntable.minDeg = c.turntable.minDeg;
  r.turntable.maxDeg = c.turntable.maxDeg;
  r.illuminationFilter.uri = kIlluminationFilterUri;
  r.detectionFilter.uri = kDetectionFilterUri;
  r.ledWheel.uri = kLedWheelUri;
  r.ledWheel.openSlot = c.wheel.openSlot;
  r.ledWheel.darkSlot = 0;
  for (int slot = 1; slot <= c.wheel.slotCount && r.ledWheel.darkSlot == 0; ++slot)
    if (slot != c.wheel.openSlot && c.ledInSlot(slot) == nullptr) r.ledWheel.darkSlot = slot;  // renders dark
  for (const LedConfig& led : c.leds) r.ledWheel.leds.push_back(hal::LedSlot{led.slot, led.peakNm, led.fwhmNm, led.relativePower});
  r.camera.uri = kCameraUri;
  // The transmission curves a lab's rig config would state: the simulator's own.
  r.spectral.given = true;
  for (auto [from, to] : {std::pair{&c.illuminationFilter, &r.spectral.illuminationFilter}, std::pair{&c.detectionFilter, &r.spectral.detectionFilter}})
    *to = {from->minNm, from->maxNm, from->fwhmAtMinNm, from->fwhmAtMaxNm, from->peakTransmission, from->leakage};
  const auto table = [](const SampledSpectrum& s) {
    hal::SpectrumTable t;
    for (std::size_t i = 0; i < s.wavelengthsNm().size(); ++i) t.emplace_back(s.wavelengthsNm()[i], s.values()[i]);
    return t;
  };
  r.spectral.source = table(c.xenonSpectrum);
  r.spectral.cameraQe = table(c.sensor.quantumEfficiency);
  return r;
}

}  // namespace brrdf::sim
