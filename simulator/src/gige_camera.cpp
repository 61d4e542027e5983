// gige_camera.cpp — the rig camera as a GigE Vision device: Aravis' ArvGvFakeCamera + our renderer.
//
// How the fake camera works (Aravis 0.8.26, src/arvgvfakecamera.c): one thread polls the GVCP
// socket (port 3956 on the interface address) and, while a controller holds the control channel
// and AcquisitionStart was written, wakes every frame period (free-run: AcquisitionFramePeriod;
// trigger mode: 1/trigger_frequency) and sends a frame if free-running or if TriggerSoftware
// was written since the last tick. Sending = arv_fake_camera_fill_buffer() (which calls our fill
// callback) followed by leader, payload and trailer GVSP packets, each dropped with probability
// "gvsp-lost-ratio". Everything here hangs off those two hooks; the wire is Aravis' own.
#include "brrdf/sim/gige_camera.hpp"

#include <arv.h>
#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cerrno>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

namespace brrdf::sim {
namespace {

// GigE Vision 2.0 bootstrap registers (spec table 28-1); Aravis keeps its names for them private.
constexpr guint32 kManufacturerNameAddr = 0x0048;  // 32 bytes
constexpr guint32 kModelNameAddr = 0x0068;         // 32 bytes
constexpr guint32 kManufacturerInfoAddr = 0x00a8;  // 48 bytes
constexpr std::size_t kSerialNumberSize = 16;
constexpr guint16 kGvcpPort = 3956;

constexpr const char* kVendorName = "brrdf";
constexpr const char* kModelName = "SimCam";

// Registers of brrdf-sim-camera.xml (Aravis' arvfakecamera.h, plus 0x140 of ours).
constexpr guint32 kRegWidth = ARV_FAKE_CAMERA_REGISTER_WIDTH;
constexpr guint32 kRegHeight = ARV_FAKE_CAMERA_REGISTER_HEIGHT;
constexpr guint32 kRegSensorWidth = ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH;
constexpr guint32 kRegSensorHeight = ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT;
constexpr guint32 kRegPixelFormat = ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT;
constexpr guint32 kRegTriggerSource = ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE;
constexpr guint32 kRegTemperature = 0x140;  // IEEE float, big-endian
constexpr guint32 kRegExposureUs = ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US;
/// ExposureTime's range in the GenICam file (Min / Max): what the camera accepts.
constexpr guint32 kMinExposureUs = 10, kMaxExposureUs = 60'000'000;

// The camera's settings — what survives a link loss. Not the acquisition command, the
// software-trigger latch, or the bootstrap control/stream channel registers: those belong to
// the controller session the link loss ends.
constexpr std::array<guint32, 14> kSettingsRegisters = {
    ARV_FAKE_CAMERA_REGISTER_WIDTH,          ARV_FAKE_CAMERA_REGISTER_HEIGHT,
    ARV_FAKE_CAMERA_REGISTER_X_OFFSET,       ARV_FAKE_CAMERA_REGISTER_Y_OFFSET,
    ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH,   ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT,
    ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT,   ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US,
    ARV_FAKE_CAMERA_REGISTER_ACQUISITION_MODE, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
    ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE,   ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE,
    ARV_FAKE_CAMERA_REGISTER_TRIGGER_ACTIVATION, kRegTemperature};

// How often the fake camera looks at the TriggerSoftware latch in trigger mode. Aravis'
// default is 25 Hz, i.e. up to 40 ms between TriggerSoftware and the exposure; 200 Hz keeps
// that under 5 ms for the cost of an idle wake-up every 5 ms while acquiring.
constexpr double kTriggerPollHz = 500.0;

constexpr double kDefaultTemperatureC = -10.0;

/// The IPv4 address of an interface given by name ("lo") or address ("127.0.0.1").
std::string resolveInterface(const std::string& nameOrAddress) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0)
    throw std::runtime_error(std::string("GigeCamera: getifaddrs failed: ") + std::strerror(errno));
  std::string found;
  for (ifaddrs* it = list; it != nullptr && found.empty(); it = it->ifa_next) {
    if (it->ifa_addr == nullptr || it->ifa_addr->sa_family != AF_INET) continue;
    sockaddr_in in{};
    std::memcpy(&in, it->ifa_addr, sizeof in);
    std::array<char, INET_ADDRSTRLEN> text{};
    if (inet_ntop(AF_INET, &in.sin_addr, text.data(), text.size()) == nullptr) continue;
    if (nameOrAddress == it->ifa_name || nameOrAddress == text.data()) found = text.data();
  }
  freeifaddrs(list);
  if (found.empty())
    throw std::runtime_error("GigeCamera: no IPv4 network interface with name or address '" +
                             nameOrAddress + "'");
  return found;
}

/// Aravis' fake camera ignores a failed GVCP bind and still reports itself running, so a
/// second camera on the same address would be a silent zombie. Probe the port first.
void requireGvcpPortFree(const std::string& address) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0)
    throw std::runtime_error(std::string("GigeCamera: cannot create a UDP socket: ") +
                             std::strerror(errno));
  sockaddr_in in{};
  in.sin_family = AF_INET;
  in.sin_port = htons(kGvcpPort);
  inet_pton(AF_INET, address.c_str(), &in.sin_addr);
  sockaddr probe{};
  std::memcpy(&probe, &in, sizeof in);
  const int rc = ::bind(fd, &probe, sizeof in);
  const int err = errno;
  ::close(fd);
  if (rc != 0)
    throw std::runtime_error("GigeCamera: cannot serve GVCP on " + address + ":" +
                             std::to_string(kGvcpPort) + " (" + std::strerror(err) +
                             ") — another GigE Vision camera already answers on that address; "
                             "there is one camera per IP address on a host");
}

/// The built-in GenICam file: simulator/data/brrdf-sim-camera.xml.
std::string builtinGenicamPath() {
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
  throw std::runtime_error("GigeCamera: built-in GenICam file not found (tried " + tried +
                           "; set BRRDF_SIM_CAMERA_XML)");
}

void writeString(ArvFakeCamera* fake, guint32 address, std::size_t fieldSize, const std::string& s) {
  std::vector<char> field(fieldSize, '\0');
  std::copy_n(s.begin(), std::min(s.size(), fieldSize - 1), field.begin());
  arv_fake_camera_write_memory(fake, address, static_cast<guint32>(fieldSize), field.data());
}

}  // namespace

struct GigeCamera::Impl {
  GigeCameraOptions options;
  FrameRenderer renderer;
  std::string address;
  std::string genicamPath;

  mutable std::mutex lifecycleMutex;  // serialises start/stop of the Aravis object
  std::atomic<ArvGvFakeCamera*> gv{nullptr};
  std::mutex gvMutex;  // fill() vs stop(): see fill()
  std::array<guint32, kSettingsRegisters.size()> savedSettings{};

  std::atomic<int> framesToDrop{0};
  std::atomic<std::int64_t> delayMs{0};
  std::atomic<std::uint64_t> exposed{0};
  std::atomic<std::uint64_t> sent{0};

  // Lets stop() cut a late frame's wait short instead of joining a sleeping thread.
  std::mutex waitMutex;
  std::condition_variable waitCv;
  bool stopping = false;

  std::vector<std::uint16_t> scratch;  // Mono8 conversion; only the Aravis thread touches it

  /// The exposure register as the camera enforces its range: a client that writes the register
  /// raw (GVCP WRITEREG bypasses the GenICam Min/Max) gets the nearest value the camera can do —
  /// negative values (as int32) and zero the shortest — and reads it back.
  guint32 exposureInRange(guint32 raw) {
    const auto asSigned = static_cast<std::int32_t>(raw);
    const guint32 used = asSigned < static_cast<std::int32_t>(kMinExposureUs) ? kMinExposureUs
                         : raw > kMaxExposureUs                              ? kMaxExposureUs
                                                                             : raw;
    if (used != raw) {
      spdlog::warn("sim camera: exposure register {} ({} as signed) is outside {}…{} µs; exposing {} µs and reading that back",
                   raw, asSigned, kMinExposureUs, kMaxExposureUs, used);
      std::lock_guard lock(gvMutex);
      if (ArvGvFakeCamera* camera = gv.load())
        arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(camera), kRegExposureUs, used);
    }
    return used;
  }

  static void fillPattern(ArvBuffer* buffer, void* self, guint32 exposureUs, guint32 gain,
                          ArvPixelFormat format) {
    static_cast<Impl*>(self)->fill(buffer, exposureUs, gain, format);
  }

  /// Thread context: the fake camera's thread, between the trigger and the GVSP send.
  void fill(ArvBuffer* buffer, guint32 exposureRegister, guint32 /*gain*/, ArvPixelFormat format) {
    const guint32 exposureUs = exposureInRange(exposureRegister);
    const FrameRequest request{arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer),
                               static_cast<double>(exposureUs), exposed.fetch_add(1)};
    const auto nPixels = static_cast<std::size_t>(request.widthPx) * static_cast<std::size_t>(request.heightPx);
    // arv_buffer_get_data() reports the received size, still 0 while the camera fills the
    // buffer; fill_buffer() has already checked the allocation holds width × height × bpp.
    size_t unusedSize = 0;
    auto* data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &unusedSize)));

    try {
      if (format == ARV_PIXEL_FORMAT_MONO_16) {
        // g_malloc'ed, so aligned for uint16_t; GigE Vision Mono16 is little-endian like the host.
        renderer(request, std::span<std::uint16_t>(reinterpret_cast<std::uint16_t*>(data), nPixels));
      } else if (format == ARV_PIXEL_FORMAT_MONO_8) {
        scratch.assign(nPixels, 0);
        renderer(request, scratch);
        for (std::size_t i = 0; i < nPixels; ++i) data[i] = static_cast<std::uint8_t>(scratch[i] >> 8);
      } else {
        spdlog::warn("sim camera: pixel format 0x{:08x} not served, frame {} left black",
                     static_cast<unsigned>(format), request.frameIndex);
        std::memset(data, 0, nPixels * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8);
      }
    } catch (const std::exception& e) {
      // Nothing may unwind into Aravis' C thread; a failing renderer yields a black frame.
      spdlog::error("sim camera: renderer failed on frame {}: {}", request.frameIndex, e.what());
      std::memset(data, 0, nPixels * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8);
    } catch (...) {
      spdlog::error("sim camera: renderer failed on frame {}", request.frameIndex);
      std::memset(data, 0, nPixels * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8);
    }

    // The sender right after us drops every packet of this frame when the ratio is 1
    // (g_random_double() < 1 always); this callback is the only writer, on the sender's thread.
    int toDrop = framesToDrop.load();
    while (toDrop > 0 && !framesToDrop.compare_exchange_weak(toDrop, toDrop - 1)) {
    }
    const bool drop = toDrop > 0;
    {
      // stop() clears gv under this lock before it unrefs the camera: touching an object that is
      // being finalized would re-enter its finalizer on this thread, which joins this thread.
      std::lock_guard lock(gvMutex);
      ArvGvFakeCamera* camera = gv.load();
      if (camera == nullptr) return;
      g_object_set(camera, "gvsp-lost-ratio", drop ? 1.0 : 0.0, nullptr);
    }
    if (drop) return;

    // A late frame: exposed now (the rig state at trigger time), delivered later.
    if (const auto late = std::chrono::milliseconds(delayMs.load()); late.count() > 0) {
      std::unique_lock lock(waitMutex);
      waitCv.wait_for(lock, late, [this] { return stopping; });
    }
    sent.fetch_add(1);
  }

  void start() {
    ArvGvFakeCamera* camera =
        arv_gv_fake_camera_new_full(address.c_str(), options.serialNumber.c_str(), genicamPath.c_str());
    if (camera == nullptr) throw std::runtime_error("GigeCamera: Aravis refused to create the fake camera");
    if (!arv_gv_fake_camera_is_running(camera)) {
      g_object_unref(camera);
      throw std::runtime_error("GigeCamera: Aravis' fake camera did not start on " + address);
    }
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera);
    gv.store(camera);
    // Identity as Aravis lists it: "<vendor>-<model>-<serial>".
    writeString(fake, kManufacturerNameAddr, 32, kVendorName);
    writeString(fake, kModelNameAddr, 32, kModelName);
    writeString(fake, kManufacturerInfoAddr, 48, "brrdf-sim virtual rig camera");
    arv_fake_camera_set_trigger_frequency(fake, kTriggerPollHz);
    arv_fake_camera_set_fill_pattern(fake, &Impl::fillPattern, this);
  }

  void applyDefaults() {
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv.load());
    const auto w = static_cast<guint32>(options.widthPx);
    const auto h = static_cast<guint32>(options.heightPx);
    arv_fake_camera_write_register(fake, kRegSensorWidth, w);
    arv_fake_camera_write_register(fake, kRegSensorHeight, h);
    arv_fake_camera_write_register(fake, kRegWidth, w);
    arv_fake_camera_write_register(fake, kRegHeight, h);
    arv_fake_camera_write_register(fake, kRegPixelFormat, ARV_PIXEL_FORMAT_MONO_16);
    // Software is the only source the GenICam file offers; Aravis' default register value 0
    // would read back as an invalid enumeration entry.
    arv_fake_camera_write_register(fake, kRegTriggerSource, 1);
    writeTemperature(kDefaultTemperatureC);
  }

  void writeTemperature(double celsius) {
    if (ArvGvFakeCamera* camera = gv.load())
      arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(camera), kRegTemperature,
                                     std::bit_cast<guint32>(static_cast<float>(celsius)));
  }

  void stop() {
    ArvGvFakeCamera* camera = gv.load();
    if (camera == nullptr) return;
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera);
    for (std::size_t i = 0; i < kSettingsRegisters.size(); ++i)
      arv_fake_camera_read_register(fake, kSettingsRegisters[i], &savedSettings[i]);
    {
      std::lock_guard lock(waitMutex);
      stopping = true;
    }
    waitCv.notify_all();
    {
      std::lock_guard lock(gvMutex);
      gv.store(nullptr);
    }
    g_object_unref(camera);  // joins the camera thread, closes its sockets
    std::lock_guard lock(waitMutex);
    stopping = false;
  }

  void restoreSettings() {
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv.load());
    for (std::size_t i = 0; i < kSettingsRegisters.size(); ++i)
      arv_fake_camera_write_register(fake, kSettingsRegisters[i], savedSettings[i]);
  }
};

GigeCamera::GigeCamera(GigeCameraOptions options, FrameRenderer renderer) : impl_(std::make_unique<Impl>()) {
  if (!renderer) throw std::runtime_error("GigeCamera: no frame renderer given");
  if (options.serialNumber.empty() || options.serialNumber.size() >= kSerialNumberSize)
    throw std::runtime_error("GigeCamera: serial number must have 1…15 characters, got '" +
                             options.serialNumber + "'");
  if (options.widthPx < 1 || options.heightPx < 1 || options.widthPx > 16384 || options.heightPx > 16384)
    throw std::runtime_error("GigeCamera: sensor size " + std::to_string(options.widthPx) + "×" +
                             std::to_string(options.heightPx) + " out of range 1…16384");
  impl_->address = resolveInterface(options.interfaceName);
  impl_->genicamPath = options.genicamFile.empty() ? builtinGenicamPath() : options.genicamFile;
  {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(impl_->genicamPath, ec))
      throw std::runtime_error("GigeCamera: GenICam file '" + impl_->genicamPath + "' not found");
  }
  impl_->options = std::move(options);
  impl_->renderer = std::move(renderer);
  requireGvcpPortFree(impl_->address);
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->start();
  impl_->applyDefaults();
}

GigeCamera::~GigeCamera() {
  if (!impl_) return;
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->stop();
}

GigeCamera::GigeCamera(GigeCamera&&) noexcept = default;
GigeCamera& GigeCamera::operator=(GigeCamera&&) noexcept = default;

bool GigeCamera::running() const { return impl_->gv.load() != nullptr; }

std::string GigeCamera::deviceId() const {
  return std::string(kVendorName) + "-" + kModelName + "-" + impl_->options.serialNumber;
}

std::string GigeCamera::address() const { return impl_->address; }

void GigeCamera::clearFaults() {
  impl_->framesToDrop.store(0);
  impl_->delayMs.store(0);
}

void GigeCamera::dropNextFrames(int n) {
  if (n < 0) throw std::invalid_argument("GigeCamera::dropNextFrames: negative count");
  impl_->framesToDrop.fetch_add(n);
}

void GigeCamera::delayFrames(std::chrono::milliseconds extra) {
  if (extra.count() < 0 || extra > maxFrameDelay)
    throw std::invalid_argument("GigeCamera::delayFrames: " + std::to_string(extra.count()) +
                                " ms outside 0…" + std::to_string(maxFrameDelay.count()) +
                                " ms (the camera thread also serves GVCP and the 3 s heartbeat)");
  impl_->delayMs.store(extra.count());
}

void GigeCamera::disconnect() {
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->stop();
}

void GigeCamera::reconnect() {
  std::lock_guard lock(impl_->lifecycleMutex);
  if (impl_->gv.load() != nullptr) return;
  requireGvcpPortFree(impl_->address);
  impl_->start();
  impl_->restoreSettings();
}

std::uint64_t GigeCamera::framesSent() const { return impl_->sent.load(); }
std::uint64_t GigeCamera::framesExposed() const { return impl_->exposed.load(); }

void GigeCamera::setDeviceTemperatureC(double celsius) {
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->writeTemperature(celsius);
  // Kept for a reconnect as well.
  impl_->savedSettings.back() = std::bit_cast<guint32>(static_cast<float>(celsius));
}

}  // namespace brrdf::sim
