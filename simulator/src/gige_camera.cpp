// gige_camera.cpp — the rig camera as a GigE Vision device: our GVCP/GVSP server on Aravis'
// ArvFakeCamera register model, and our renderer.
//
// Aravis' ArvFakeCamera (arvfakecamera.c) is the register model and the frame source: its 64 KiB
// of registers + the GenICam XML, its frame timing (get_sleep_time_for_next_frame) and
// fill_buffer(), which calls our fill callback. Aravis' ArvGvFakeCamera, which served it on the
// network, is not used: its GVCP handler checked neither the datagram length nor addresses and
// sizes (Aravis 0.8.26), and one short well-formed packet to port 3956 crashed brrdf-sim. Here
// one thread polls the GVCP socket, hands each datagram to gvcp::handlePacket() (gvcp.cpp,
// validated, socket-free), tracks the controller and its heartbeat, and — while a controller
// holds the channel and AcquisitionStart was written — wakes every frame period to send a frame
// (free-run: AcquisitionFramePeriod; trigger mode: as soon as TriggerSoftware is written, the
// latch also read every 1/kTriggerPollHz) as GVSP leader, payload packets of the SCPS packet size, and trailer.
#include "brrdf/sim/gige_camera.hpp"

#include "serve_util.hpp"

#include <arv.h>
#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/uio.h>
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
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include "brrdf/sim/gvcp.hpp"

namespace brrdf::sim {
namespace {

using SteadyClock = std::chrono::steady_clock;

// GigE Vision 2.0 bootstrap registers (spec table 28-1); Aravis keeps its names for them private.
constexpr guint32 kManufacturerNameAddr = 0x0048;  // 32 bytes
constexpr guint32 kModelNameAddr = 0x0068;         // 32 bytes
constexpr guint32 kManufacturerInfoAddr = 0x00a8;  // 48 bytes
constexpr guint32 kCcpAddr = 0x0a00;               // control channel privilege
constexpr guint32 kCcpExclusive = 1u << 0;
constexpr guint32 kScpAddr = 0x0d00;   // stream channel 0: host port (bits 0–15)
constexpr guint32 kScpsAddr = 0x0d04;  // stream channel 0: packet size (bits 0–15) + flags
constexpr guint32 kScdaAddr = 0x0d18;  // stream channel 0: destination IPv4 address
constexpr std::size_t kSerialNumberSize = 16;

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

// How often the camera looks at the TriggerSoftware latch in trigger mode besides after every
// GVCP write it serves (the idle wake-up while acquiring: every 2 ms).
constexpr double kTriggerPollHz = 500.0;

constexpr double kDefaultTemperatureC = -10.0;

// GVSP (GigE Vision 2.0 §21–25): 8-byte header (status, block id, packet format | packet id),
// then a leader (44 bytes in all), payload data or a trailer (16 bytes in all).
constexpr std::uint8_t kGvspLeader = 0x01, kGvspTrailer = 0x02, kGvspPayload = 0x03;
constexpr std::uint16_t kPayloadTypeImage = 0x0001;
/// IP (20) + UDP (8) + GVSP header (8): what a packet of SCPS bytes carries besides pixel data.
constexpr std::uint32_t kGvspOverhead = 20 + 8 + 8;
/// The SCPS packet size the camera accepts (a raw WRITEREG bypasses GenICam's Min/Max): at least
/// the 576-byte datagram every IPv4 host takes, at most what fits a UDP datagram (16-bit field).
constexpr std::uint32_t kMinPacketSize = 576, kMaxPacketSize = 0xffff;
/// Largest frame the camera allocates (a 16384² Mono16 sensor is 512 MiB).
constexpr std::size_t kMaxPayloadBytes = std::size_t{1} << 30;
/// Heartbeat timeouts below the spec's 500 ms minimum are taken as 500 ms.
constexpr guint32 kMinHeartbeatMs = 500;
/// Datagrams served per socket per wake-up before the frame clock gets a look again.
constexpr int kMaxDatagramsPerWake = 64;

using detail::Fd;  // serve_util.hpp's, as the ASCII and Modbus servers use

/// The interface served on: its IPv4 address and, if it has one, its broadcast address.
struct Interface {
  std::string address;
  in_addr ip{};
  std::optional<in_addr> broadcast;
};

/// The IPv4 address of an interface given by name ("lo") or address ("127.0.0.1").
Interface resolveInterface(const std::string& nameOrAddress) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0)
    throw std::runtime_error(std::string("GigeCamera: getifaddrs failed: ") + std::strerror(errno));
  std::optional<Interface> found;
  for (ifaddrs* it = list; it != nullptr && !found; it = it->ifa_next) {
    if (it->ifa_addr == nullptr || it->ifa_addr->sa_family != AF_INET) continue;
    sockaddr_in in{};
    std::memcpy(&in, it->ifa_addr, sizeof in);
    std::array<char, INET_ADDRSTRLEN> text{};
    if (inet_ntop(AF_INET, &in.sin_addr, text.data(), text.size()) == nullptr) continue;
    if (nameOrAddress != it->ifa_name && nameOrAddress != text.data()) continue;
    Interface iface{text.data(), in.sin_addr, std::nullopt};
    if ((it->ifa_flags & IFF_BROADCAST) != 0 && it->ifa_broadaddr != nullptr &&
        it->ifa_broadaddr->sa_family == AF_INET) {
      sockaddr_in b{};
      std::memcpy(&b, it->ifa_broadaddr, sizeof b);
      if (b.sin_addr.s_addr != in.sin_addr.s_addr) iface.broadcast = b.sin_addr;
    }
    found = iface;
  }
  freeifaddrs(list);
  if (!found)
    throw std::runtime_error("GigeCamera: no IPv4 network interface with name or address '" +
                             nameOrAddress + "'");
  return *found;
}

sockaddr_in socketAddress(in_addr ip, std::uint16_t port) {
  sockaddr_in in{};
  in.sin_family = AF_INET;
  in.sin_port = htons(port);
  in.sin_addr = ip;
  return in;
}

/// A UDP socket bound to ip:port, or an invalid Fd (errno set).
Fd bindUdp(in_addr ip, std::uint16_t port, bool reuseAddress) {
  Fd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (!fd.valid()) return fd;
  if (reuseAddress) {
    const int on = 1;
    ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  }
  const sockaddr_in in = socketAddress(ip, port);
  sockaddr any{};
  std::memcpy(&any, &in, sizeof in);
  if (::bind(fd.get(), &any, sizeof in) != 0) {
    const int err = errno;
    fd.reset();
    errno = err;
  }
  return fd;
}

/// The GVCP socket on address:3956, bound without address reuse: one camera per address. A
/// taken port is an error that says so (Aravis' own server ignored a failed bind and kept
/// "running" as a silent zombie).
Fd requireGvcpPortFree(const Interface& iface) {
  Fd fd = bindUdp(iface.ip, gvcp::kPort, false);
  if (!fd.valid()) {
    const int err = errno;
    throw std::runtime_error("GigeCamera: cannot serve GVCP on " + iface.address + ":" +
                             std::to_string(gvcp::kPort) + " (" + std::strerror(err) +
                             ") — another GigE Vision camera already answers on that address; "
                             "there is one camera per IP address on a host");
  }
  return fd;
}

void writeString(ArvFakeCamera* fake, guint32 address, std::size_t fieldSize, const std::string& s) {
  std::vector<char> field(fieldSize, '\0');
  std::copy_n(s.begin(), std::min(s.size(), fieldSize - 1), field.begin());
  arv_fake_camera_write_memory(fake, address, static_cast<guint32>(fieldSize), field.data());
}

bool sameSocket(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

std::string describe(const sockaddr_in& a) {
  std::array<char, INET_ADDRSTRLEN> text{};
  inet_ntop(AF_INET, &a.sin_addr, text.data(), text.size());
  return std::string(text.data()) + ":" + std::to_string(ntohs(a.sin_port));
}

void put16(std::uint8_t* at, std::uint16_t v) {
  at[0] = static_cast<std::uint8_t>(v >> 8);
  at[1] = static_cast<std::uint8_t>(v & 0xff);
}
void put32(std::uint8_t* at, std::uint32_t v) {
  put16(at, static_cast<std::uint16_t>(v >> 16));
  put16(at + 2, static_cast<std::uint16_t>(v & 0xffff));
}
/// The 8-byte GVSP header: status 0, block (frame) id, packet format and 24-bit packet id.
void gvspHeader(std::uint8_t* at, std::uint16_t blockId, std::uint8_t format, std::uint32_t packetId) {
  put16(at, 0);
  put16(at + 2, blockId);
  put32(at + 4, (static_cast<std::uint32_t>(format) << 24) | (packetId & 0x00ffffffu));
}

}  // namespace

struct GigeCamera::Impl {
  GigeCameraOptions options;
  FrameRenderer renderer;
  Interface iface;
  std::string genicamPath;

  mutable std::mutex lifecycleMutex;  // serialises start/stop and the calls that touch the model
  std::atomic<bool> up{false};
  // While up: the register model and frame source, its sockets and the serving thread. The
  // pointers change only under lifecycleMutex with the thread stopped.
  ArvFakeCamera* fake = nullptr;
  std::optional<gvcp::RegisterModel> model;
  std::mutex modelMutex;  // the model's memory: GVCP handling vs writeTemperature() from the API
  Fd gvcpSocket, gvspSocket;
  std::vector<Fd> discoverySockets;  // 255.255.255.255:3956 and the subnet broadcast, if bound
  std::thread server;
  std::atomic<bool> cancel{false};
  std::array<guint32, kSettingsRegisters.size()> savedSettings{};

  std::atomic<int> framesToDrop{0};
  std::atomic<std::int64_t> delayMs{0};
  std::atomic<std::uint64_t> exposed{0};
  std::atomic<std::uint64_t> sent{0};

  // Lets stop() cut a late frame's wait short instead of joining a sleeping thread.
  std::mutex waitMutex;
  std::condition_variable waitCv;
  bool stopping = false;

  // The serving thread's own state.
  struct Controller {
    sockaddr_in address;
    SteadyClock::time_point lastSeen;
  };
  std::optional<Controller> controller;
  ArvBuffer* frameBuffer = nullptr;
  std::size_t frameAllocated = 0;
  bool dropThisFrame = false;            // set by fill() for the frame being sent
  std::vector<std::uint16_t> scratch;    // Mono8 conversion
  std::vector<std::uint8_t> packet;      // leader / trailer / header being sent

  /// A register of the model as the camera reads it itself (serving thread, or thread stopped).
  [[nodiscard]] guint32 reg(guint32 address) const {
    guint32 value = 0;
    arv_fake_camera_read_register(fake, address, &value);
    return value;
  }
  void setReg(guint32 address, guint32 value) const { arv_fake_camera_write_register(fake, address, value); }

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
      setReg(kRegExposureUs, used);
    }
    return used;
  }

  static void fillPattern(ArvBuffer* buffer, void* self, guint32 exposureUs, guint32 gain,
                          ArvPixelFormat format) {
    static_cast<Impl*>(self)->fill(buffer, exposureUs, gain, format);
  }

  /// Thread context: the serving thread, inside arv_fake_camera_fill_buffer(), between the
  /// trigger and the GVSP send. Renders, decides a drop, holds a late frame.
  void fill(ArvBuffer* buffer, guint32 exposureRegister, guint32 /*gain*/, ArvPixelFormat format) {
    const guint32 exposureUs = exposureInRange(exposureRegister);
    const FrameRequest request{arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer),
                               static_cast<double>(exposureUs), exposed.fetch_add(1)};
    const auto nPixels = static_cast<std::size_t>(request.widthPx) * static_cast<std::size_t>(request.heightPx);
    // arv_buffer_get_data() reports the received size, still 0 while the camera fills the
    // buffer; sendFrame() allocated width × height × bpp and fill_buffer() checked it.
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
      // Nothing may unwind into Aravis' C code; a failing renderer yields a black frame.
      spdlog::error("sim camera: renderer failed on frame {}: {}", request.frameIndex, e.what());
      std::memset(data, 0, nPixels * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8);
    } catch (...) {
      spdlog::error("sim camera: renderer failed on frame {}", request.frameIndex);
      std::memset(data, 0, nPixels * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8);
    }

    // A dropped frame: rendered, but not one GVSP packet leaves (sendFrame() reads the flag).
    int toDrop = framesToDrop.load();
    while (toDrop > 0 && !framesToDrop.compare_exchange_weak(toDrop, toDrop - 1)) {
    }
    dropThisFrame = toDrop > 0;
    if (dropThisFrame) return;

    // A late frame: exposed now (the rig state at trigger time), delivered later.
    if (const auto late = std::chrono::milliseconds(delayMs.load()); late.count() > 0) {
      std::unique_lock lock(waitMutex);
      waitCv.wait_for(lock, late, [this] { return stopping; });
    }
    sent.fetch_add(1);
  }

  // ---- the serving thread ---------------------------------------------------------------

  [[nodiscard]] bool acquiring() const {
    return arv_fake_camera_get_control_channel_privilege(fake) != 0 &&
           arv_fake_camera_get_acquisition_status(fake) != 0;
  }

  [[nodiscard]] SteadyClock::duration heartbeatTimeout() const {
    return std::chrono::milliseconds(std::max(arv_fake_camera_get_heartbeat_timeout(fake), kMinHeartbeatMs));
  }

  void dropController(const char* why) {
    if (!controller) return;
    spdlog::warn("sim camera: controller {} {}; the control channel is free", describe(controller->address), why);
    controller.reset();
    arv_fake_camera_set_control_channel_privilege(fake, 0);
  }

  void expireController(SteadyClock::time_point now) {
    if (controller && now - controller->lastSeen > heartbeatTimeout())
      dropController("sent nothing for the heartbeat timeout");
  }

  /// One datagram from `from`. On a broadcast socket only DISCOVERY is answered.
  void serveDatagram(std::span<const std::uint8_t> bytes, const sockaddr_in& from, bool viaBroadcast) {
    if (viaBroadcast && (bytes.size() < gvcp::kHeaderBytes || bytes[0] != gvcp::kKeyCode || bytes[2] != 0 ||
                         bytes[3] != static_cast<std::uint8_t>(gvcp::Command::kDiscovery)))
      return;
    const auto now = SteadyClock::now();
    // Any command from the controller is its heartbeat (GigE Vision 2.0 §10.5) — counted before
    // the expiry check, so a datagram that waited in the socket while a frame was rendered
    // still keeps it in control.
    const bool fromController = controller && sameSocket(from, controller->address);
    if (fromController) controller->lastSeen = now;
    expireController(now);
    gvcp::Access access = gvcp::Access::kReadWrite;
    if (controller && !fromController)
      access = (reg(kCcpAddr) & kCcpExclusive) != 0 ? gvcp::Access::kNone : gvcp::Access::kReadOnly;

    std::optional<std::vector<std::uint8_t>> ack;
    {
      std::lock_guard lock(modelMutex);
      ack = gvcp::handlePacket(bytes, access, *model);
    }
    if (ack) {
      sockaddr to{};
      std::memcpy(&to, &from, sizeof from);
      (void)::sendto(gvcpSocket.get(), ack->data(), ack->size(), MSG_DONTWAIT, &to, sizeof from);
    }

    // The control channel after the command: taken by whoever wrote a privilege while it was
    // free, released when the controller wrote 0.
    const guint32 ccp = arv_fake_camera_get_control_channel_privilege(fake);
    if (!controller && ccp != 0) {
      controller = Controller{from, now};
      spdlog::info("sim camera: {} took control", describe(from));
    } else if (controller && ccp == 0) {
      spdlog::info("sim camera: controller {} released control", describe(controller->address));
      controller.reset();
    }
    enforcePacketSize();
  }

  /// The SCPS packet size within what the camera can send, written back so the client reads it.
  void enforcePacketSize() {
    const guint32 scps = reg(kScpsAddr);
    const guint32 size = scps & 0xffffu;
    const guint32 used = std::clamp(size, kMinPacketSize, kMaxPacketSize);
    if (used == size) return;
    spdlog::warn("sim camera: stream packet size {} is outside {}…{} bytes; sending {} and reading that back", size,
                 kMinPacketSize, kMaxPacketSize, used);
    setReg(kScpsAddr, (scps & 0xffff0000u) | used);
  }

  /// Polls the sockets up to timeoutMs and serves what arrived.
  void pollAndServe(int timeoutMs, std::vector<std::uint8_t>& rx) {
    std::array<pollfd, 3> fds{};
    std::size_t n = 0;
    fds[n++] = pollfd{gvcpSocket.get(), POLLIN, 0};
    for (const auto& d : discoverySockets)
      if (n < fds.size()) fds[n++] = pollfd{d.get(), POLLIN, 0};
    if (::poll(fds.data(), n, timeoutMs) <= 0) return;
    for (std::size_t i = 0; i < n; ++i) {
      if ((fds[i].revents & POLLIN) == 0) continue;
      for (int k = 0; k < kMaxDatagramsPerWake; ++k) {
        sockaddr_in from{};
        socklen_t fromLen = sizeof from;
        sockaddr any{};
        const ssize_t got = ::recvfrom(fds[i].fd, rx.data(), rx.size(), MSG_DONTWAIT, &any, &fromLen);
        if (got < 0) break;
        if (any.sa_family != AF_INET) continue;
        std::memcpy(&from, &any, sizeof from);
        serveDatagram(std::span<const std::uint8_t>(rx.data(), static_cast<std::size_t>(got)), from, i > 0);
      }
    }
  }

  /// Width and Height within the sensor (raw WRITEREG bypasses the GenICam Max), written back.
  void enforceRoi() {
    const guint32 sensorW = std::max<guint32>(reg(kRegSensorWidth), 1), sensorH = std::max<guint32>(reg(kRegSensorHeight), 1);
    for (const auto& [address, limit, name] :
         {std::tuple{kRegWidth, sensorW, "Width"}, std::tuple{kRegHeight, sensorH, "Height"}}) {
      const guint32 value = reg(address);
      const guint32 used = std::clamp<guint32>(value, 1, limit);
      if (used == value) continue;
      spdlog::warn("sim camera: {} register {} is outside 1…{}; using {} and reading that back", name, value, limit, used);
      setReg(address, used);
    }
  }

  bool sendPacket(const sockaddr_in& to, const std::uint8_t* head, std::size_t headBytes, const std::uint8_t* data,
                  std::size_t dataBytes) {
    iovec iov[2] = {{const_cast<std::uint8_t*>(head), headBytes}, {const_cast<std::uint8_t*>(data), dataBytes}};
    sockaddr dest{};
    std::memcpy(&dest, &to, sizeof to);
    msghdr msg{};
    msg.msg_name = &dest;
    msg.msg_namelen = sizeof to;
    msg.msg_iov = iov;
    msg.msg_iovlen = dataBytes > 0 ? 2 : 1;
    return ::sendmsg(gvspSocket.get(), &msg, 0) >= 0;
  }

  /// Exposes one frame (the fill callback renders it) and sends it on the stream channel.
  void sendFrame() {
    enforceRoi();
    const std::size_t payload = arv_fake_camera_get_payload(fake);
    if (payload > kMaxPayloadBytes) {
      spdlog::error("sim camera: a frame of {} bytes is beyond the camera's {} bytes; not exposed", payload,
                    kMaxPayloadBytes);
      return;
    }
    if (frameBuffer == nullptr || frameAllocated < payload) {
      if (frameBuffer != nullptr) g_object_unref(frameBuffer);
      frameAllocated = std::max<std::size_t>(payload, 1);
      frameBuffer = arv_buffer_new(frameAllocated, nullptr);
    }
    dropThisFrame = false;
    guint32 packetSize = 0;
    arv_fake_camera_fill_buffer(fake, frameBuffer, &packetSize);
    if (arv_buffer_get_status(frameBuffer) != ARV_BUFFER_STATUS_SUCCESS || dropThisFrame || cancel.load()) return;

    // The stream channel the controller opened (SCP port 0: closed, nothing is sent).
    const auto port = static_cast<std::uint16_t>(reg(kScpAddr) & 0xffffu);
    if (port == 0) return;
    in_addr ip{};
    ip.s_addr = htonl(reg(kScdaAddr));
    const sockaddr_in to = socketAddress(ip, port);
    const std::uint32_t block = std::clamp<std::uint32_t>(packetSize, kMinPacketSize, kMaxPacketSize) - kGvspOverhead;

    const auto frameId = static_cast<std::uint16_t>(arv_buffer_get_frame_id(frameBuffer) & 0xffffu);
    const guint64 timestamp = arv_buffer_get_timestamp(frameBuffer);
    packet.assign(44, 0);
    gvspHeader(packet.data(), frameId, kGvspLeader, 0);
    put16(packet.data() + 8, 0);  // flags
    put16(packet.data() + 10, kPayloadTypeImage);
    put32(packet.data() + 12, static_cast<std::uint32_t>(timestamp >> 32));
    put32(packet.data() + 16, static_cast<std::uint32_t>(timestamp & 0xffffffffu));
    put32(packet.data() + 20, static_cast<std::uint32_t>(arv_buffer_get_image_pixel_format(frameBuffer)));
    put32(packet.data() + 24, static_cast<std::uint32_t>(arv_buffer_get_image_width(frameBuffer)));
    put32(packet.data() + 28, static_cast<std::uint32_t>(arv_buffer_get_image_height(frameBuffer)));
    put32(packet.data() + 32, static_cast<std::uint32_t>(arv_buffer_get_image_x(frameBuffer)));
    put32(packet.data() + 36, static_cast<std::uint32_t>(arv_buffer_get_image_y(frameBuffer)));
    // 40, 42: x and y padding, 0
    sendPacket(to, packet.data(), packet.size(), nullptr, 0);

    size_t unusedSize = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(frameBuffer, &unusedSize));
    std::uint32_t packetId = 1;
    std::array<std::uint8_t, 8> header{};
    for (std::size_t offset = 0; offset < payload; offset += block, ++packetId) {
      gvspHeader(header.data(), frameId, kGvspPayload, packetId);
      sendPacket(to, header.data(), header.size(), data + offset, std::min<std::size_t>(block, payload - offset));
    }

    packet.assign(16, 0);
    gvspHeader(packet.data(), frameId, kGvspTrailer, packetId);
    put16(packet.data() + 10, kPayloadTypeImage);  // 8: reserved
    put32(packet.data() + 12, static_cast<std::uint32_t>(arv_buffer_get_image_height(frameBuffer)));  // size_y
    sendPacket(to, packet.data(), packet.size(), nullptr, 0);
  }

  /// In software-trigger mode, whether TriggerSoftware was written since the last frame (the
  /// latch is cleared: one frame per write).
  bool softwareTriggered() {
    return arv_fake_camera_is_in_software_trigger_mode(fake) && arv_fake_camera_check_and_acknowledge_software_trigger(fake);
  }

  /// The serving thread: GVCP between frames, a frame at each frame-clock tick while acquiring.
  void serve() {
    std::vector<std::uint8_t> rx(65536);
    while (!cancel.load()) {
      // While acquiring, wake at the fake camera's frame clock (free-run period, or the trigger
      // poll); otherwise every 100 ms (GVCP is served as it arrives either way).
      // A change of the acquisition state (AcquisitionStart, a controller lost) ends the wait early.
      const bool wasAcquiring = acquiring();
      guint64 nextUs = 0;
      if (wasAcquiring)
        arv_fake_camera_get_sleep_time_for_next_frame(fake, &nextUs);
      else
        nextUs = static_cast<guint64>(g_get_real_time()) + 100'000;
      // A TriggerSoftware write is answered as soon as it is served, as a camera's trigger
      // input is: the frame clock's tick only bounds the idle wake-ups (it cost a mean 1 ms of
      // latency per frame, a fifth of a metered frame's wall time on loopback).
      bool triggered = false;
      for (;;) {
        const auto leftUs = static_cast<std::int64_t>(nextUs) - static_cast<std::int64_t>(g_get_real_time());
        if (cancel.load() || leftUs <= 0) break;
        pollAndServe(static_cast<int>(std::min<std::int64_t>((leftUs + 999) / 1000, 100)), rx);
        expireController(SteadyClock::now());
        if (acquiring() != wasAcquiring) break;
        if (wasAcquiring && softwareTriggered()) {
          triggered = true;
          break;
        }
      }
      if (cancel.load()) break;
      if (!acquiring()) continue;
      if (triggered || arv_fake_camera_is_in_free_running_mode(fake) || softwareTriggered()) sendFrame();
    }
  }

  // ---- lifecycle (under lifecycleMutex) ---------------------------------------------------

  /// A fresh register model: Aravis' defaults, then our identity and hooks.
  void createModel() {
    fake = arv_fake_camera_new_full(options.serialNumber.c_str(), genicamPath.c_str());
    if (fake == nullptr) throw std::runtime_error("GigeCamera: Aravis refused to create the fake camera");
    GInetAddress* inet = g_inet_address_new_from_bytes(reinterpret_cast<const guint8*>(&iface.ip), G_SOCKET_FAMILY_IPV4);
    arv_fake_camera_set_inet_address(fake, inet);  // the current IP address DISCOVERY reports
    g_object_unref(inet);
    // Identity as Aravis lists it: "<vendor>-<model>-<serial>".
    writeString(fake, kManufacturerNameAddr, 32, kVendorName);
    writeString(fake, kModelNameAddr, 32, kModelName);
    writeString(fake, kManufacturerInfoAddr, 48, "brrdf-sim virtual rig camera");
    arv_fake_camera_set_trigger_frequency(fake, kTriggerPollHz);
    arv_fake_camera_set_fill_pattern(fake, &Impl::fillPattern, this);
    model.emplace(fake);
  }

  /// Opens the sockets and starts serving. Throws (and leaves nothing behind) if the GVCP port is taken.
  void startServing() {
    try {
      gvcpSocket = requireGvcpPortFree(iface);
      gvspSocket = bindUdp(iface.ip, 0, false);
      if (!gvspSocket.valid())
        throw std::runtime_error(std::string("GigeCamera: cannot open the GVSP socket: ") + std::strerror(errno));
    } catch (...) {
      releaseModel();
      throw;
    }
    // Discovery: Aravis broadcasts DISCOVERY to 255.255.255.255 (then to the subnet broadcast);
    // both are shared with other cameras on the host, hence address reuse. Optional: unicast
    // DISCOVERY and arv_camera_new("<address>") work without them.
    discoverySockets.clear();
    in_addr global{};
    global.s_addr = htonl(INADDR_BROADCAST);
    std::vector<in_addr> broadcasts;
    if (iface.ip.s_addr != global.s_addr) broadcasts.push_back(global);
    if (iface.broadcast) broadcasts.push_back(*iface.broadcast);
    for (const in_addr& b : broadcasts) {
      Fd fd = bindUdp(b, gvcp::kPort, true);
      if (fd.valid())
        discoverySockets.push_back(std::move(fd));
      else
        spdlog::info("sim camera: no broadcast discovery on {} ({})", describe(socketAddress(b, gvcp::kPort)),
                     std::strerror(errno));
    }
    controller.reset();
    cancel.store(false);
    server = std::thread([this] { serve(); });
    up.store(true);
  }

  void releaseModel() {
    gvcpSocket.reset();
    gvspSocket.reset();
    discoverySockets.clear();
    if (frameBuffer != nullptr) g_object_unref(frameBuffer);
    frameBuffer = nullptr;
    frameAllocated = 0;
    model.reset();
    if (fake != nullptr) g_object_unref(fake);
    fake = nullptr;
  }

  void applyDefaults() {
    const auto w = static_cast<guint32>(options.widthPx);
    const auto h = static_cast<guint32>(options.heightPx);
    setReg(kRegSensorWidth, w);
    setReg(kRegSensorHeight, h);
    setReg(kRegWidth, w);
    setReg(kRegHeight, h);
    setReg(kRegPixelFormat, ARV_PIXEL_FORMAT_MONO_16);
    // Software is the only source the GenICam file offers; Aravis' default register value 0
    // would read back as an invalid enumeration entry.
    setReg(kRegTriggerSource, 1);
    writeTemperature(kDefaultTemperatureC);
  }

  void writeTemperature(double celsius) {
    if (fake == nullptr) return;
    std::lock_guard lock(modelMutex);
    setReg(kRegTemperature, std::bit_cast<guint32>(static_cast<float>(celsius)));
  }

  void stop() {
    if (!up.load()) return;
    {
      std::lock_guard lock(waitMutex);
      stopping = true;
    }
    waitCv.notify_all();
    cancel.store(true);
    if (server.joinable()) server.join();
    for (std::size_t i = 0; i < kSettingsRegisters.size(); ++i) savedSettings[i] = reg(kSettingsRegisters[i]);
    controller.reset();
    releaseModel();  // closes the sockets: port 3956 is free
    up.store(false);
    std::lock_guard lock(waitMutex);
    stopping = false;
  }

  void restoreSettings() {
    for (std::size_t i = 0; i < kSettingsRegisters.size(); ++i) setReg(kSettingsRegisters[i], savedSettings[i]);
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
  impl_->iface = resolveInterface(options.interfaceName);
  try {
    impl_->genicamPath = options.genicamFile.empty() ? gvcp::builtinGenicamFile() : options.genicamFile;
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string("GigeCamera: ") + e.what());
  }
  {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(impl_->genicamPath, ec))
      throw std::runtime_error("GigeCamera: GenICam file '" + impl_->genicamPath + "' not found");
  }
  impl_->options = std::move(options);
  impl_->renderer = std::move(renderer);
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->createModel();
  impl_->applyDefaults();
  impl_->startServing();
}

GigeCamera::~GigeCamera() {
  if (!impl_) return;
  std::lock_guard lock(impl_->lifecycleMutex);
  impl_->stop();
}

GigeCamera::GigeCamera(GigeCamera&&) noexcept = default;
GigeCamera& GigeCamera::operator=(GigeCamera&&) noexcept = default;

bool GigeCamera::running() const { return impl_->up.load(); }

std::string GigeCamera::deviceId() const {
  return std::string(kVendorName) + "-" + kModelName + "-" + impl_->options.serialNumber;
}

std::string GigeCamera::address() const { return impl_->iface.address; }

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
  if (impl_->up.load()) return;
  impl_->createModel();
  impl_->restoreSettings();
  impl_->startServing();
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
