// test_gige_camera.cpp — the simulated camera seen through a real Aravis client on 127.0.0.1.
//
// Every test case here opens GigE Vision port 3956 on 127.0.0.1: they must not run in parallel
// (ctest RESOURCE_LOCK gige on the "[gige]" cases). The camera and the Aravis client live in
// this one process: the camera has its own serving thread and the client its stream and heartbeat
// threads, so no GLib main loop is needed. Every wait is bounded.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "aravis_test_client.hpp"
#include "brrdf/sim/gige_camera.hpp"

using brrdf::sim::FrameRenderer;
using brrdf::sim::FrameRequest;
using brrdf::sim::GigeCamera;
using brrdf::sim::GigeCameraOptions;
using namespace std::chrono_literals;
using brrdf::sim::testing::Client;
using brrdf::sim::testing::SteadyClock;
using brrdf::sim::testing::takeError;

namespace {

/// A pattern that changes with every field of the request, so a frame rendered for the wrong
/// exposure, size or frame shows up as a pixel mismatch.
std::uint16_t patternPixel(const FrameRequest& r, int x, int y) {
  const auto e = static_cast<std::uint64_t>(r.exposureUs);
  return static_cast<std::uint16_t>((static_cast<std::uint64_t>(x) * 31u + static_cast<std::uint64_t>(y) * 977u +
                                     e * 7u + r.frameIndex * 1009u + static_cast<std::uint64_t>(r.widthPx)) &
                                    0xffffu);
}

std::vector<std::uint16_t> patternFrame(const FrameRequest& r) {
  std::vector<std::uint16_t> px(static_cast<std::size_t>(r.widthPx) * static_cast<std::size_t>(r.heightPx));
  for (int y = 0; y < r.heightPx; ++y)
    for (int x = 0; x < r.widthPx; ++x)
      px[static_cast<std::size_t>(y) * static_cast<std::size_t>(r.widthPx) + static_cast<std::size_t>(x)] =
          patternPixel(r, x, y);
  return px;
}

/// Renders the pattern and remembers every request, as the lead's renderer would see them.
struct RecordingRenderer {
  std::mutex mutex;
  std::vector<FrameRequest> requests;

  FrameRenderer fn() {
    return [this](const FrameRequest& r, std::span<std::uint16_t> pixels) {
      const auto expected = patternFrame(r);
      std::copy(expected.begin(), expected.end(), pixels.begin());
      std::lock_guard lock(mutex);
      requests.push_back(r);
    };
  }
  std::optional<FrameRequest> find(std::uint64_t frameIndex) {
    std::lock_guard lock(mutex);
    for (const auto& r : requests)
      if (r.frameIndex == frameIndex) return r;
    return std::nullopt;
  }
  std::optional<FrameRequest> last() {
    std::lock_guard lock(mutex);
    if (requests.empty()) return std::nullopt;
    return requests.back();
  }
};

GigeCameraOptions smallCamera() {
  GigeCameraOptions o;
  o.interfaceName = "lo";
  o.widthPx = 64;
  o.heightPx = 48;
  return o;
}

/// The first frame index whose pattern matches the received Mono16 bytes; the frame index is
/// what ties a received frame to the request the renderer saw.
void requireFrameMatches(const Client::Frame& f, RecordingRenderer& renderer, double exposureUs,
                         std::uint64_t frameIndex) {
  REQUIRE(f.status == ARV_BUFFER_STATUS_SUCCESS);
  REQUIRE(f.format == ARV_PIXEL_FORMAT_MONO_16);
  const auto request = renderer.find(frameIndex);
  REQUIRE(request.has_value());
  CHECK(request->exposureUs == exposureUs);
  CHECK(request->widthPx == f.width);
  CHECK(request->heightPx == f.height);
  const auto expected = patternFrame(*request);
  REQUIRE(f.bytes.size() == expected.size() * 2);
  CHECK(std::memcmp(f.bytes.data(), expected.data(), f.bytes.size()) == 0);
}

/// Runs a shell command with a hard timeout; its stdout+stderr, or nullopt if it can't run.
std::optional<std::string> run(const std::string& command) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return std::nullopt;
  std::string out;
  std::array<char, 4096> chunk{};
  while (std::fgets(chunk.data(), static_cast<int>(chunk.size()), pipe) != nullptr) out += chunk.data();
  const int status = ::pclose(pipe);
  if (status != 0 && out.find("not found") != std::string::npos) return std::nullopt;
  return out;
}

/// A GVCP controller that takes control and then dies without a word — a crashed client.
/// Raw GVCP (GigE Vision 2.0 §15): 8-byte header 0x42, flags, command, length, request id.
class RawGvcp {
public:
  RawGvcp() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    REQUIRE(fd_ >= 0);
    timeval tv{0, 100'000};  // 100 ms per ack
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawGvcp() { ::close(fd_); }
  RawGvcp(const RawGvcp&) = delete;
  RawGvcp& operator=(const RawGvcp&) = delete;

  /// WRITEREG_CMD (0x0082) with ack requested: the status of the camera's acknowledge (0 =
  /// success, 0x8006 = ACCESS_DENIED …), or nullopt if none came within 100 ms.
  std::optional<std::uint16_t> writeRegister(std::uint32_t address, std::uint32_t value) {
    const std::uint16_t id = ++requestId_;
    std::array<std::uint8_t, 16> cmd{0x42, 0x01, 0x00, 0x82, 0x00, 0x08,
                                     static_cast<std::uint8_t>(id >> 8), static_cast<std::uint8_t>(id & 0xff)};
    const std::uint32_t a = htonl(address), v = htonl(value);
    std::memcpy(cmd.data() + 8, &a, 4);
    std::memcpy(cmd.data() + 12, &v, 4);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(3956);
    inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
    sockaddr dest{};
    std::memcpy(&dest, &to, sizeof to);
    if (::sendto(fd_, cmd.data(), cmd.size(), 0, &dest, sizeof to) != static_cast<ssize_t>(cmd.size()))
      return std::nullopt;
    std::array<std::uint8_t, 64> ack{};
    for (;;) {  // skip stale acks of earlier, timed-out requests
      const ssize_t n = ::recv(fd_, ack.data(), ack.size(), 0);
      if (n < 8) return std::nullopt;
      if (ack[2] == 0x00 && ack[3] == 0x83 && ack[6] == (id >> 8) && ack[7] == (id & 0xff))
        return static_cast<std::uint16_t>((ack[0] << 8) | ack[1]);
    }
  }

private:
  int fd_ = -1;
  std::uint16_t requestId_ = 0;
};

constexpr std::uint32_t kCcpRegister = 0x0a00;  // Control Channel Privilege
constexpr std::uint32_t kCcpControl = 0x2;
constexpr std::uint16_t kGevSuccess = 0x0000;
constexpr std::uint16_t kGevAccessDenied = 0x8006;

}  // namespace

TEST_CASE("the simulated camera is discoverable on loopback, by Aravis and by arv-tool", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  REQUIRE(cam.running());
  CHECK(cam.address() == "127.0.0.1");
  CHECK(cam.deviceId() == "brrdf-SimCam-BRRDF-SIM-0001");

  arv_update_device_list();
  bool found = false;
  for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
    if (std::string(arv_get_device_id(i)) != cam.deviceId()) continue;
    found = true;
    CHECK(std::string(arv_get_device_address(i)) == "127.0.0.1");
    CHECK(std::string(arv_get_device_serial_nbr(i)) == "BRRDF-SIM-0001");
    CHECK(std::string(arv_get_device_protocol(i)) == "GigEVision");
  }
  CHECK(found);

  const auto listing = run("timeout 10 arv-tool-0.8");
  if (!listing) {
    WARN("arv-tool-0.8 not installed (Debian aravis-tools-cli); listing check skipped");
  } else {
    INFO(*listing);
    CHECK(listing->find(cam.deviceId() + " (127.0.0.1)") != std::string::npos);
    const auto values =
        run("timeout 10 arv-tool-0.8 -a 127.0.0.1 control PixelFormat Width Height ExposureTime "
            "TriggerSource DeviceTemperature DeviceSerialNumber");
    REQUIRE(values);
    INFO(*values);
    CHECK(values->find("PixelFormat = Mono16") != std::string::npos);
    CHECK(values->find("Width = 64") != std::string::npos);
    CHECK(values->find("TriggerSource = Software") != std::string::npos);
    CHECK(values->find("DeviceTemperature = -10") != std::string::npos);
    CHECK(values->find("DeviceSerialNumber = BRRDF-SIM-0001") != std::string::npos);
  }
}

TEST_CASE("a second camera on the same address is refused, naming the port", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera first(smallCamera(), renderer.fn());
  auto opts = smallCamera();
  opts.serialNumber = "BRRDF-SIM-0002";
  opts.interfaceName = "127.0.0.1";
  CHECK_THROWS_WITH(GigeCamera(opts, renderer.fn()), Catch::Contains("127.0.0.1:3956"));
  opts.interfaceName = "no-such-if0";
  CHECK_THROWS_WITH(GigeCamera(opts, renderer.fn()), Catch::Contains("no-such-if0"));
}

TEST_CASE("a software-triggered Mono16 frame carries the renderer's pixels for the client's exposure",
          "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  Client client(cam.address());
  REQUIRE(client.isController());
  client.set("PixelFormat", "Mono16");
  client.setExposureUs(12345.0);
  double readBack = 0.0;
  REQUIRE(client.readExposureUs(readBack));
  CHECK(readBack == 12345.0);
  client.set("TriggerMode", "On");
  client.set("TriggerSource", "Software");
  client.start();

  // Trigger mode: nothing comes without a trigger.
  CHECK_FALSE(client.pop(300ms).has_value());
  const auto before = cam.framesExposed();
  REQUIRE(client.trigger());
  const auto frame = client.pop(2s);
  REQUIRE(frame.has_value());
  CHECK(frame->width == 64);
  CHECK(frame->height == 48);
  requireFrameMatches(*frame, renderer, 12345.0, before);
  CHECK(cam.framesSent() == 1);

  // The exposure follows the client between frames.
  client.setExposureUs(1'000'000.0);
  REQUIRE(client.trigger());
  const auto second = client.pop(2s);
  REQUIRE(second.has_value());
  requireFrameMatches(*second, renderer, 1'000'000.0, before + 1);
}

TEST_CASE("an exposure register written out of range is exposed as the nearest the camera can do, and read back so", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  Client client(cam.address());
  REQUIRE(client.isController());
  client.set("PixelFormat", "Mono16");
  client.set("TriggerMode", "On");
  client.set("TriggerSource", "Software");
  client.start();
  ArvDevice* device = arv_camera_get_device(client.camera());
  const auto rawWrite = [&](guint32 value) {
    GError* error = nullptr;
    arv_device_write_register(device, ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US, value, &error);
    INFO(takeError(error));
    REQUIRE(error == nullptr);
  };
  // GVCP WRITEREG bypasses the GenICam file's Min/Max: −5 as an int32 was exposed as 4.29e9 µs.
  const std::uint64_t before = cam.framesExposed();
  rawWrite(static_cast<guint32>(-5));
  REQUIRE(client.trigger());
  const auto shortest = client.pop(2s);
  REQUIRE(shortest.has_value());
  requireFrameMatches(*shortest, renderer, 10.0, before);
  double readBack = 0.0;
  REQUIRE(client.readExposureUs(readBack));
  CHECK(readBack == 10.0);
  rawWrite(100'000'000u);  // 100 s, beyond the 60 s maximum
  REQUIRE(client.trigger());
  const auto longest = client.pop(2s);
  REQUIRE(longest.has_value());
  requireFrameMatches(*longest, renderer, 60'000'000.0, before + 1);
  REQUIRE(client.readExposureUs(readBack));
  CHECK(readBack == 60'000'000.0);
}

TEST_CASE("free-run acquisition renders every frame period without triggers", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  Client client(cam.address());
  client.set("TriggerMode", "Off");
  client.setExposureUs(2000.0);
  GError* error = nullptr;
  arv_camera_set_float(client.camera(), "AcquisitionFrameRate", 50.0, &error);
  REQUIRE(takeError(error).empty());
  client.start();
  std::uint64_t lastIndex = 0;
  for (int i = 0; i < 3; ++i) {
    const auto frame = client.pop(2s);
    REQUIRE(frame.has_value());
    REQUIRE(frame->status == ARV_BUFFER_STATUS_SUCCESS);
    // Which frame index this is: the one whose pattern matches.
    const auto candidates = cam.framesExposed();
    std::optional<std::uint64_t> matched;
    for (std::uint64_t k = 0; k < candidates && !matched; ++k) {
      const auto r = renderer.find(k);
      if (r && patternFrame(*r).size() * 2 == frame->bytes.size() &&
          std::memcmp(patternFrame(*r).data(), frame->bytes.data(), frame->bytes.size()) == 0)
        matched = k;
    }
    REQUIRE(matched.has_value());
    if (i > 0) CHECK(*matched > lastIndex);
    lastIndex = *matched;
    CHECK(renderer.find(*matched)->exposureUs == 2000.0);
  }
}

TEST_CASE("a full 1360x1024 Mono16 frame arrives byte-exact over loopback", "[sim][gige]") {
  RecordingRenderer renderer;
  auto opts = smallCamera();
  opts.widthPx = 1360;
  opts.heightPx = 1024;
  GigeCamera cam(opts, renderer.fn());
  Client client(cam.address());
  client.set("TriggerMode", "On");
  client.setExposureUs(12345.0);
  client.start(2);
  for (int i = 0; i < 3; ++i) {
    const auto index = cam.framesExposed();
    REQUIRE(client.trigger());
    const auto frame = client.pop(3s);
    REQUIRE(frame.has_value());
    CHECK(frame->width == 1360);
    CHECK(frame->height == 1024);
    requireFrameMatches(*frame, renderer, 12345.0, index);
  }
}

TEST_CASE("a dropped frame times out at the client and a re-trigger gets the next one", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  Client client(cam.address());
  client.set("TriggerMode", "On");
  client.setExposureUs(12345.0);
  client.start();

  cam.dropNextFrames(1);
  REQUIRE(client.trigger());
  CHECK_FALSE(client.pop(500ms).has_value());  // the client's bounded wait is what notices
  CHECK(cam.framesExposed() == 1);             // exposed…
  CHECK(cam.framesSent() == 0);                // …but never sent

  REQUIRE(client.trigger());
  const auto frame = client.pop(2s);
  REQUIRE(frame.has_value());
  requireFrameMatches(*frame, renderer, 12345.0, 1);
  CHECK(cam.framesSent() == 1);
}

TEST_CASE("late frames arrive after the injected delay", "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  Client client(cam.address());
  client.set("TriggerMode", "On");
  client.setExposureUs(12345.0);
  client.start();
  CHECK_THROWS_AS(cam.delayFrames(5s), std::invalid_argument);

  cam.delayFrames(600ms);
  const auto t0 = SteadyClock::now();
  REQUIRE(client.trigger());
  CHECK_FALSE(client.pop(300ms).has_value());  // not yet
  const auto frame = client.pop(3s);
  REQUIRE(frame.has_value());
  CHECK(SteadyClock::now() - t0 >= 600ms);
  requireFrameMatches(*frame, renderer, 12345.0, 0);

  cam.delayFrames(0ms);
  const auto t1 = SteadyClock::now();
  REQUIRE(client.trigger());
  REQUIRE(client.pop(2s).has_value());
  CHECK(SteadyClock::now() - t1 < 400ms);
}

TEST_CASE("disconnect: the client sees errors and timeouts, after reconnect a new client works",
          "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  std::atomic<bool> controlLost{false};
  {
    Client client(cam.address());
    client.set("TriggerMode", "On");
    client.setExposureUs(12345.0);
    client.start();
    g_signal_connect_data(arv_camera_get_device(client.camera()), "control-lost",
                          reinterpret_cast<GCallback>(+[](ArvDevice*, gpointer flag) {
                            static_cast<std::atomic<bool>*>(flag)->store(true);
                          }),
                          &controlLost, nullptr, GConnectFlags{});
    REQUIRE(client.trigger());
    REQUIRE(client.pop(2s).has_value());

    cam.disconnect();
    CHECK_FALSE(cam.running());
    const auto t0 = SteadyClock::now();
    double us = 0.0;
    CHECK_FALSE(client.readExposureUs(us));  // GVCP: no answer, after Aravis' retries
    const auto gvcpFailure = SteadyClock::now() - t0;
    CHECK(gvcpFailure < 5s);
    CHECK_FALSE(client.trigger());
    CHECK_FALSE(client.pop(300ms).has_value());
    // Aravis retries the heartbeat read for 5 s (each read itself 5 × 500 ms), then emits
    // control-lost: 5…8.5 s after the link died. That signal is the daemon's cue.
    const auto deadline = t0 + 10s;
    while (!controlLost.load() && SteadyClock::now() < deadline) std::this_thread::sleep_for(50ms);
    CHECK(controlLost.load());

    cam.reconnect();
    REQUIRE(cam.running());
  }  // the old client is released only now: while the link is down its own cleanup would time out

  Client fresh(cam.address());
  REQUIRE(fresh.isController());
  double us = 0.0;
  REQUIRE(fresh.readExposureUs(us));
  CHECK(us == 12345.0);  // settings survive the link loss
  fresh.start();         // trigger mode kept too
  const auto index = cam.framesExposed();
  REQUIRE(fresh.trigger());
  const auto frame = fresh.pop(2s);
  REQUIRE(frame.has_value());
  requireFrameMatches(*frame, renderer, 12345.0, index);
}

TEST_CASE("after a controller crashes, a new controller is refused until the 3 s heartbeat expires",
          "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  SteadyClock::time_point crashedAt;
  {
    RawGvcp crashed;
    REQUIRE(crashed.writeRegister(kCcpRegister, kCcpControl) == kGevSuccess);
    crashedAt = SteadyClock::now();
  }  // gone without releasing control or sending a heartbeat

  RawGvcp next;
  CHECK(next.writeRegister(kCcpRegister, kCcpControl) == kGevAccessDenied);  // refused, at once
  std::optional<SteadyClock::duration> grantedAfter;
  while (!grantedAfter && SteadyClock::now() - crashedAt < 6s) {
    if (next.writeRegister(kCcpRegister, kCcpControl) == kGevSuccess)
      grantedAfter = SteadyClock::now() - crashedAt;
    else
      std::this_thread::sleep_for(10ms);
  }
  REQUIRE(grantedAfter.has_value());
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(*grantedAfter).count();
  INFO("control granted " << ms << " ms after the crash");
  CHECK(ms >= 2900);
  CHECK(ms <= 3500);
  REQUIRE(next.writeRegister(kCcpRegister, 0) == kGevSuccess);  // release, so Aravis can take over

  Client client(cam.address());
  CHECK(client.isController());
}

TEST_CASE("an Aravis client opened right after a controller crash comes up without control",
          "[sim][gige]") {
  RecordingRenderer renderer;
  GigeCamera cam(smallCamera(), renderer.fn());
  {
    RawGvcp crashed;
    REQUIRE(crashed.writeRegister(kCcpRegister, kCcpControl) == kGevSuccess);
  }
  const auto t0 = SteadyClock::now();
  {
    // arv_camera_new() still succeeds: take-control is answered ACCESS_DENIED at once (inside
    // the 3 s heartbeat) and its failure is only a warning. A driver must check, not assume,
    // control.
    Client early(cam.address());
    CHECK(SteadyClock::now() - t0 < 2s);
    CHECK_FALSE(early.isController());
  }
  std::this_thread::sleep_until(t0 + 3200ms);
  Client late(cam.address());
  CHECK(late.isController());
  late.set("TriggerMode", "On");
  late.setExposureUs(12345.0);
  late.start();
  REQUIRE(late.trigger());
  const auto frame = late.pop(2s);
  REQUIRE(frame.has_value());
  requireFrameMatches(*frame, renderer, 12345.0, 0);
}
