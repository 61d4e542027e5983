// aravis_camera.cpp — the GenICam camera driver on Aravis: open, Mono16 software-triggered snaps,
// re-trigger on a lost frame, re-open and re-push settings after a lost link.
#include "brrdf/hal/aravis_camera.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace brrdf::hal {
namespace {

using SteadyClock = std::chrono::steady_clock;

constexpr const char* kPixelFormat = "Mono16";

std::string uriFor(const std::string& device) {
  in_addr addr{};
  if (device.empty()) return "aravis://";
  if (::inet_pton(AF_INET, device.c_str(), &addr) == 1) return "gige://" + device;
  return "aravis://" + device;
}

std::string copyString(const char* s) { return s != nullptr ? std::string(s) : std::string(); }

const char* statusName(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout (not all packets arrived)";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch";
    case ARV_BUFFER_STATUS_FILLING: return "still filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    case ARV_BUFFER_STATUS_UNKNOWN: break;
  }
  return "unknown";
}

/// Which category a GLib error from Aravis falls in. Anything that means "the camera did not
/// answer or no longer lets us control it" is kDisconnected: the next call re-opens.
ErrorCode classify(const GError* error) {
  if (error == nullptr) return ErrorCode::kDisconnected;
  if (error->domain == ARV_DEVICE_ERROR) {
    switch (static_cast<ArvDeviceError>(error->code)) {
      case ARV_DEVICE_ERROR_WRONG_FEATURE:
      case ARV_DEVICE_ERROR_FEATURE_NOT_FOUND:
      case ARV_DEVICE_ERROR_INVALID_PARAMETER:
      case ARV_DEVICE_ERROR_GENICAM_NOT_FOUND:
      case ARV_DEVICE_ERROR_NO_STREAM_CHANNEL: return ErrorCode::kConfig;
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_NOT_IMPLEMENTED:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_INVALID_PARAMETER:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_INVALID_ADDRESS:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_WRITE_PROTECT:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_BAD_ALIGNMENT:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_ACCESS_DENIED:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_BUSY: return ErrorCode::kDeviceError;
      default: return ErrorCode::kDisconnected;  // timeout, not connected, transfer, not controller
    }
  }
  if (error->domain == ARV_GC_ERROR) {
    return static_cast<ArvGcError>(error->code) == ARV_GC_ERROR_OUT_OF_RANGE ? ErrorCode::kOutOfRange
                                                                              : ErrorCode::kConfig;
  }
  return ErrorCode::kDisconnected;
}

/// Owns a GError out-parameter for one call.
class GErrorSlot {
public:
  GErrorSlot() = default;
  ~GErrorSlot() { g_clear_error(&error_); }
  GErrorSlot(const GErrorSlot&) = delete;
  GErrorSlot& operator=(const GErrorSlot&) = delete;
  GError** out() {
    g_clear_error(&error_);
    return &error_;
  }
  [[nodiscard]] bool failed() const { return error_ != nullptr; }
  [[nodiscard]] const GError* get() const { return error_; }
  [[nodiscard]] std::string message() const { return error_ != nullptr ? error_->message : "no error"; }

private:
  GError* error_ = nullptr;
};

std::string ms(Milliseconds t) { return std::to_string(t.count()) + " ms"; }

std::string us(double v) {
  if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 1e15)
    return std::to_string(static_cast<long long>(v)) + " µs";
  return std::to_string(v) + " µs";
}

}  // namespace

struct AravisCamera::Impl {
  AravisCameraOptions options;
  std::string uri;
  std::string label;  // "camera (gige://127.0.0.1)", the Error::device of every error

  mutable std::mutex mutex;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  ArvDevice* signalDevice = nullptr;
  gulong controlLostHandler = 0;
  /// Set by Aravis' heartbeat thread when the camera no longer grants us control.
  std::atomic<bool> controlLost{false};
  /// A wire call failed as if the camera were gone: the next call re-opens.
  bool linkLost = false;

  DeviceIdentity identity;
  SensorInfo sensor;
  std::size_t payloadBytes = 0;
  double exposureUs = 0.0;  // as the camera keeps it (read back)
  std::optional<double> requestedExposureUs;  // the last setExposureUs, re-pushed on re-open
  std::uint64_t snapCount = 0;
  int reopenCount = 0;
  /// Threads releasing cameras whose link died (joined at destruction).
  std::vector<std::thread> reapers;

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {
    release(!linkLost && !controlLost.load());
    for (auto& t : reapers)
      if (t.joinable()) t.join();
  }

  [[nodiscard]] Error error(ErrorCode code, std::string message) const {
    return Error{code, label, std::move(message)};
  }
  /// An Error from a failed Aravis call; a lost link is remembered so the next call re-opens.
  Error wireError(const GErrorSlot& slot, const std::string& what) {
    const ErrorCode code = classify(slot.get());
    if (code == ErrorCode::kDisconnected) linkLost = true;
    return error(code, what + ": " + slot.message());
  }

  static void onControlLost(ArvDevice* /*device*/, gpointer self) {
    // Thread context: Aravis' heartbeat thread. Only flag it; the next call re-opens.
    static_cast<Impl*>(self)->controlLost.store(true);
  }

  [[nodiscard]] bool isGv() const { return camera != nullptr && arv_camera_is_gv_device(camera) != FALSE; }
  [[nodiscard]] ArvGvDevice* gvDevice() const {
    // ARV_GV_DEVICE() is a C cast; arv_camera_is_gv_device() has already checked the type.
    return reinterpret_cast<ArvGvDevice*>(arv_camera_get_device(camera));
  }

  /// Drops stream and camera. `graceful`: the link is up, so stop acquisition first (Aravis
  /// then also releases the control privilege); on a dead link that would only time out.
  void release(bool graceful) {
    if (camera != nullptr && stream != nullptr && graceful) {
      GErrorSlot e;
      arv_camera_stop_acquisition(camera, e.out());
    }
    if (signalDevice != nullptr && controlLostHandler != 0) g_signal_handler_disconnect(signalDevice, controlLostHandler);
    signalDevice = nullptr;
    controlLostHandler = 0;
    if (stream != nullptr) g_object_unref(stream);
    stream = nullptr;
    if (camera != nullptr) g_object_unref(camera);
    camera = nullptr;
  }

  /// Drops a camera whose link died without waiting for it: releasing it joins Aravis'
  /// heartbeat thread and writes the control register, ~10 s of retries on a dead link
  /// (measured), which would otherwise be charged to the call that re-opens.
  void releaseInBackground() {
    if (signalDevice != nullptr && controlLostHandler != 0) g_signal_handler_disconnect(signalDevice, controlLostHandler);
    signalDevice = nullptr;
    controlLostHandler = 0;
    ArvStream* deadStream = std::exchange(stream, nullptr);
    ArvCamera* deadCamera = std::exchange(camera, nullptr);
    if (deadStream == nullptr && deadCamera == nullptr) return;
    try {
      reapers.emplace_back([deadStream, deadCamera] {
        if (deadStream != nullptr) g_object_unref(deadStream);
        if (deadCamera != nullptr) g_object_unref(deadCamera);
      });
    } catch (const std::system_error&) {  // no thread to be had: pay the wait here
      if (deadStream != nullptr) g_object_unref(deadStream);
      if (deadCamera != nullptr) g_object_unref(deadCamera);
    }
  }

  /// arv_camera_new with the control privilege, retried while a crashed controller's 3 s
  /// heartbeat window may still be running, up to options.controlTimeout.
  Status openWithControl() {
    const auto deadline = SteadyClock::now() + options.controlTimeout;
    int attempts = 0;
    for (;;) {
      ++attempts;
      GErrorSlot e;
      camera = arv_camera_new(options.device.empty() ? nullptr : options.device.c_str(), e.out());
      if (camera == nullptr) {
        return error(ErrorCode::kDisconnected,
                     "cannot open '" + options.device + "': " + (e.failed() ? e.message() : "not found"));
      }
      // Only GigE Vision has a control privilege to check; USB3 Vision opens exclusively.
      if (!isGv() || arv_gv_device_is_controller(gvDevice()) != FALSE) return ok();
      g_object_unref(camera);
      camera = nullptr;
      const auto now = SteadyClock::now();
      if (now >= deadline)
        return error(ErrorCode::kDisconnected,
                     "opened '" + options.device + "' but did not get the control privilege after " +
                         std::to_string(attempts) + " attempt(s) within " + ms(options.controlTimeout) +
                         " (another controller holds it, or one crashed less than 3 s ago)");
      spdlog::warn("{}: no control privilege (attempt {}), retrying after the heartbeat window", label, attempts);
      std::this_thread::sleep_for(std::min<SteadyClock::duration>(std::chrono::seconds(1), deadline - now));
    }
  }

  /// Opens, reads identity and sensor, pushes every setting, creates the stream, starts.
  Status connect() {
    if (auto s = openWithControl(); !s) return s;
    GErrorSlot e;
    const auto fail = [&](const std::string& what) -> Status {
      Error err = wireError(e, what);
      releaseInBackground();
      return err;
    };

    identity.model = copyString(arv_camera_get_vendor_name(camera, e.out()));
    if (e.failed()) return fail("reading DeviceVendorName");
    const std::string model = copyString(arv_camera_get_model_name(camera, e.out()));
    if (e.failed()) return fail("reading DeviceModelName");
    identity.model = identity.model.empty() ? model : identity.model + " " + model;
    identity.serial = copyString(arv_camera_get_device_serial_number(camera, e.out()));
    if (e.failed()) return fail("reading DeviceSerialNumber");
    identity.firmware.clear();
    for (const char* feature : {"DeviceFirmwareVersion", "DeviceVersion"}) {
      if (arv_camera_is_feature_available(camera, feature, e.out()) == FALSE) continue;
      identity.firmware = copyString(arv_camera_get_string(camera, feature, e.out()));
      if (!e.failed() && !identity.firmware.empty()) break;
    }
    identity.uri = uri;

    // A client that died (kill -9, a crash) may have left the camera acquiring: stop it before
    // configuring, so the stream set up below is the one the camera sends to.
    arv_camera_stop_acquisition(camera, nullptr);
    // Settings, in the order GenICam cameras expect: format, acquisition mode, trigger.
    arv_camera_set_pixel_format_from_string(camera, kPixelFormat, e.out());
    if (e.failed()) return fail(std::string("setting PixelFormat=") + kPixelFormat);
    arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, e.out());
    if (e.failed()) return fail("setting AcquisitionMode=Continuous");
    if (arv_camera_is_feature_available(camera, "TriggerSelector", e.out()) != FALSE) {
      arv_camera_set_string(camera, "TriggerSelector", "FrameStart", e.out());
      if (e.failed()) return fail("setting TriggerSelector=FrameStart");
    }
    arv_camera_set_string(camera, "TriggerMode", "On", e.out());
    if (e.failed()) return fail("setting TriggerMode=On");
    arv_camera_set_string(camera, "TriggerSource", "Software", e.out());
    if (e.failed()) return fail("setting TriggerSource=Software");

    double minUs = 0.0, maxUs = 0.0;
    arv_camera_get_exposure_time_bounds(camera, &minUs, &maxUs, e.out());
    if (e.failed()) return fail("reading the ExposureTime bounds");
    if (requestedExposureUs) {
      arv_camera_set_exposure_time(camera, *requestedExposureUs, e.out());
      if (e.failed()) return fail("re-pushing ExposureTime=" + us(*requestedExposureUs));
    }
    exposureUs = arv_camera_get_exposure_time(camera, e.out());
    if (e.failed()) return fail("reading ExposureTime");

    gint x = 0, y = 0, width = 0, height = 0;
    arv_camera_get_region(camera, &x, &y, &width, &height, e.out());
    if (e.failed()) return fail("reading the region (Width/Height)");
    sensor = SensorInfo{width, height, kPixelFormat, minUs, maxUs};
    const guint payload = arv_camera_get_payload(camera, e.out());
    if (e.failed()) return fail("reading PayloadSize");
    payloadBytes = payload;
    const auto frameBytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 2u;
    if (width <= 0 || height <= 0 || payloadBytes < frameBytes) {
      release(true);
      return error(ErrorCode::kDeviceError, "PayloadSize " + std::to_string(payloadBytes) + " bytes is less than " +
                                                std::to_string(width) + "×" + std::to_string(height) + " Mono16");
    }

    // The stream. As root Aravis would receive GVSP through a packet socket, which sees
    // nothing of loopback traffic; a UDP socket with a fixed 4 MB buffer receives whole
    // frames. No packet resend: simple cameras (and Aravis' fake camera) never answer it.
    if (isGv()) arv_gv_device_set_stream_options(gvDevice(), ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
    stream = arv_camera_create_stream(camera, nullptr, nullptr, e.out());
    if (stream == nullptr) return fail("creating the stream");
    if (isGv()) {
      g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   options.socketBufferBytes, "packet-resend", ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    }
    for (int i = 0; i < options.streamBufferCount; ++i) arv_stream_push_buffer(stream, arv_buffer_new(payloadBytes, nullptr));

    controlLost.store(false);
    signalDevice = arv_camera_get_device(camera);
    controlLostHandler = g_signal_connect_data(signalDevice, "control-lost", reinterpret_cast<GCallback>(&onControlLost),
                                               this, nullptr, GConnectFlags{});

    arv_camera_start_acquisition(camera, e.out());
    if (e.failed()) return fail("AcquisitionStart");
    linkLost = false;
    return ok();
  }

  /// Before every call: a lost link (control-lost, a failed GVCP access, a camera that no
  /// longer counts us as controller) is re-opened here, with every setting re-pushed.
  Status ensureConnected() {
    if (controlLost.load()) linkLost = true;
    if (camera != nullptr && !linkLost && isGv() && arv_gv_device_is_controller(gvDevice()) == FALSE) linkLost = true;
    if (camera != nullptr && !linkLost) return ok();
    spdlog::warn("{}: link lost, re-opening and re-pushing the settings", label);
    releaseInBackground();
    if (auto s = connect(); !s) {
      linkLost = true;
      return s;
    }
    ++reopenCount;
    spdlog::info("{}: re-opened (exposure {})", label, us(exposureUs));
    return ok();
  }

  /// Gives back every frame already waiting: a late frame of an earlier snap is not this one.
  void drainStale() {
    while (ArvBuffer* stale = arv_stream_try_pop_buffer(stream)) arv_stream_push_buffer(stream, stale);
  }

  Result<Frame> snap(Milliseconds timeout) {
    if (timeout.count() <= 0) timeout = options.frameTimeout;
    if (auto s = ensureConnected(); !s) return s.error();
    drainStale();
    const std::uint64_t snapNumber = ++snapCount;
    std::string problems;
    for (int attempt = 0; attempt < 2; ++attempt) {  // the trigger, then ONE re-trigger
      GErrorSlot e;
      arv_camera_software_trigger(camera, e.out());
      if (e.failed()) return wireError(e, "TriggerSoftware for snap #" + std::to_string(snapNumber));
      ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(timeout.count()) * 1000u);
      if (buffer == nullptr) {
        problems += (problems.empty() ? "" : "; ") + std::string("no frame within ") + ms(timeout);
        continue;
      }
      Result<Frame> frame = take(buffer, snapNumber);
      arv_stream_push_buffer(stream, buffer);
      if (frame.ok() || frame.error().code != ErrorCode::kTimeout) return frame;
      problems += (problems.empty() ? "" : "; ") + frame.error().message;
    }
    if (controlLost.load()) {
      linkLost = true;
      return error(ErrorCode::kDisconnected, "snap #" + std::to_string(snapNumber) + " at exposure " + us(exposureUs) +
                                                 ": camera lost (control-lost) — " + problems);
    }
    return error(ErrorCode::kTimeout, "snap #" + std::to_string(snapNumber) + " at exposure " + us(exposureUs) +
                                          ": frame lost, re-triggered once: " + problems);
  }

  /// The frame in a popped buffer; kTimeout for an incomplete one (worth a re-trigger),
  /// kProtocol for one that can never be right (format, size).
  Result<Frame> take(ArvBuffer* buffer, std::uint64_t snapNumber) const {
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS)
      return error(ErrorCode::kTimeout, std::string("incomplete frame (") + statusName(status) + ")");
    const std::string which = "snap #" + std::to_string(snapNumber);
    if (arv_buffer_get_image_pixel_format(buffer) != ARV_PIXEL_FORMAT_MONO_16)
      return error(ErrorCode::kProtocol, which + ": frame is not Mono16 (pixel format 0x" +
                                             [&] {
                                               char hex[16];
                                               std::snprintf(hex, sizeof hex, "%08x",
                                                             static_cast<unsigned>(arv_buffer_get_image_pixel_format(buffer)));
                                               return std::string(hex);
                                             }() + ")");
    const int width = arv_buffer_get_image_width(buffer);
    const int height = arv_buffer_get_image_height(buffer);
    if (width != sensor.widthPx || height != sensor.heightPx)
      return error(ErrorCode::kProtocol, which + ": frame is " + std::to_string(width) + "×" + std::to_string(height) +
                                             ", expected " + std::to_string(sensor.widthPx) + "×" +
                                             std::to_string(sensor.heightPx));
    std::size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    const std::size_t count = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    if (data == nullptr || size < count * 2u)
      return error(ErrorCode::kProtocol, which + ": frame holds " + std::to_string(size) + " bytes, expected " +
                                             std::to_string(count * 2u));
    Frame frame;
    frame.widthPx = width;
    frame.heightPx = height;
    frame.exposureUs = exposureUs;
    frame.frameId = arv_buffer_get_frame_id(buffer);
    frame.pixels.resize(count);
    // Mono16 is little-endian on the wire (GenICam PFNC).
    std::memcpy(frame.pixels.data(), data, count * 2u);
    if constexpr (std::endian::native == std::endian::big)
      for (auto& px : frame.pixels) px = static_cast<std::uint16_t>((px >> 8) | (px << 8));
    return frame;
  }
};

namespace {
/// Runs a driver call; nothing thrown inside (an allocation failure, a library surprise)
/// may leave the HAL.
template <typename Fn>
auto guarded(const std::string& device, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const std::exception& ex) {
    return Error{ErrorCode::kIo, device, std::string("unexpected exception: ") + ex.what()};
  } catch (...) {
    return Error{ErrorCode::kIo, device, "unexpected exception"};
  }
}
}  // namespace

AravisCamera::AravisCamera(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AravisCamera::~AravisCamera() = default;

Result<std::unique_ptr<AravisCamera>> AravisCamera::open(const AravisCameraOptions& options) {
  const std::string uri = uriFor(options.device);
  return guarded("camera (" + uri + ")", [&]() -> Result<std::unique_ptr<AravisCamera>> {
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    impl->uri = uri;
    impl->label = "camera (" + uri + ")";
    if (options.streamBufferCount < 1 || options.streamBufferCount > 64)
      return impl->error(ErrorCode::kConfig, "stream buffer count " + std::to_string(options.streamBufferCount) +
                                                 " outside 1…64");
    if (options.socketBufferBytes < 64 * 1024)
      return impl->error(ErrorCode::kConfig, "socket buffer " + std::to_string(options.socketBufferBytes) +
                                                 " bytes is too small for a frame burst");
    if (options.frameTimeout.count() <= 0 || options.controlTimeout.count() < 0)
      return impl->error(ErrorCode::kConfig, "timeouts must be positive");
    std::lock_guard lock(impl->mutex);
    if (auto s = impl->connect(); !s) return s.error();
    return std::unique_ptr<AravisCamera>(new AravisCamera(std::move(impl)));
  });
}

Result<DeviceIdentity> AravisCamera::identity() {
  return guarded(impl_->label, [&]() -> Result<DeviceIdentity> {
    std::lock_guard lock(impl_->mutex);
    return impl_->identity;
  });
}

Result<SensorInfo> AravisCamera::sensorInfo() {
  return guarded(impl_->label, [&]() -> Result<SensorInfo> {
    std::lock_guard lock(impl_->mutex);
    return impl_->sensor;
  });
}

Status AravisCamera::setExposureUs(double exposureUs) {
  return guarded(impl_->label, [&]() -> Status {
    std::lock_guard lock(impl_->mutex);
    auto& d = *impl_;
    if (!std::isfinite(exposureUs) || exposureUs < d.sensor.minExposureUs || exposureUs > d.sensor.maxExposureUs)
      return d.error(ErrorCode::kOutOfRange, "exposure " + us(exposureUs) + " outside the camera's " +
                                                 us(d.sensor.minExposureUs) + " … " + us(d.sensor.maxExposureUs));
    // Remembered first: if the link is down now, the re-open pushes it.
    d.requestedExposureUs = exposureUs;
    if (auto s = d.ensureConnected(); !s) return s;
    GErrorSlot e;
    arv_camera_set_exposure_time(d.camera, exposureUs, e.out());
    if (e.failed()) return d.wireError(e, "setting ExposureTime=" + us(exposureUs));
    d.exposureUs = arv_camera_get_exposure_time(d.camera, e.out());
    if (e.failed()) return d.wireError(e, "reading back ExposureTime");
    return ok();
  });
}

Result<Frame> AravisCamera::snap(Milliseconds timeout) {
  return guarded(impl_->label, [&]() -> Result<Frame> {
    std::lock_guard lock(impl_->mutex);
    return impl_->snap(timeout);
  });
}

Result<std::optional<double>> AravisCamera::temperatureC() {
  return guarded(impl_->label, [&]() -> Result<std::optional<double>> {
    std::lock_guard lock(impl_->mutex);
    auto& d = *impl_;
    if (auto s = d.ensureConnected(); !s) return s.error();
    GErrorSlot e;
    if (arv_camera_is_feature_available(d.camera, "DeviceTemperature", e.out()) == FALSE) {
      if (e.failed()) return d.wireError(e, "looking up DeviceTemperature");
      return std::optional<double>{};
    }
    const double celsius = arv_camera_get_float(d.camera, "DeviceTemperature", e.out());
    if (e.failed()) return d.wireError(e, "reading DeviceTemperature");
    return std::optional<double>{celsius};
  });
}

double AravisCamera::exposureUs() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->exposureUs;
}

int AravisCamera::reopenCount() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->reopenCount;
}

}  // namespace brrdf::hal
