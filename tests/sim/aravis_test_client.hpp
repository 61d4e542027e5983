// aravis_test_client.hpp — an Aravis GigE Vision client for tests, as the daemon's driver is one.
#pragma once

#include <catch2/catch.hpp>

#include <arv.h>

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace brrdf::sim::testing {

using SteadyClock = std::chrono::steady_clock;

inline std::string takeError(GError*& error) {
  std::string message = error != nullptr ? error->message : "";
  g_clear_error(&error);
  return message;
}

/// An Aravis client, as the daemon's driver is one: ArvCamera + ArvStream, owned here.
class Client {
public:
  explicit Client(const std::string& address) {
    GError* error = nullptr;
    camera_ = arv_camera_new(address.c_str(), &error);
    INFO("arv_camera_new(" << address << "): " << takeError(error));
    REQUIRE(camera_ != nullptr);
  }
  ~Client() {
    if (stream_ != nullptr) {
      arv_camera_stop_acquisition(camera_, nullptr);
      g_object_unref(stream_);
    }
    if (camera_ != nullptr) g_object_unref(camera_);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  [[nodiscard]] ArvCamera* camera() const { return camera_; }
  [[nodiscard]] bool isController() const {
    return arv_gv_device_is_controller(ARV_GV_DEVICE(arv_camera_get_device(camera_)));
  }

  void set(const char* feature, const char* value) {
    GError* error = nullptr;
    arv_camera_set_string(camera_, feature, value, &error);
    INFO(feature << " = " << value << ": " << takeError(error));
    REQUIRE(error == nullptr);
  }
  void setExposureUs(double us) {
    GError* error = nullptr;
    arv_camera_set_float(camera_, "ExposureTime", us, &error);
    INFO("ExposureTime: " << takeError(error));
    REQUIRE(error == nullptr);
  }
  /// Tries a feature read; false if the camera did not answer.
  bool readExposureUs(double& us) {
    GError* error = nullptr;
    us = arv_camera_get_float(camera_, "ExposureTime", &error);
    return takeError(error).empty();
  }
  bool trigger() {
    GError* error = nullptr;
    arv_camera_execute_command(camera_, "TriggerSoftware", &error);
    return takeError(error).empty();
  }

  /// Creates the stream with the fixed 4 MB socket buffer of docs/architecture.md §4 (the packet socket needs
  /// CAP_NET_RAW; without it a default-sized buffer drops packets of large frames) and no
  /// packet resend (the simulated camera does not implement PACKETRESEND), then starts acquiring.
  void start(int nBuffers = 4) {
    GError* error = nullptr;
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
    INFO("create stream: " << takeError(error));
    REQUIRE(stream_ != nullptr);
    g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 4 * 1024 * 1024, "packet-resend", ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    const auto payload = arv_camera_get_payload(camera_, &error);
    REQUIRE(error == nullptr);
    for (int i = 0; i < nBuffers; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
    arv_camera_start_acquisition(camera_, &error);
    INFO("AcquisitionStart: " << takeError(error));
    REQUIRE(error == nullptr);
  }

  /// A received frame (buffer recycled into the stream), or nothing within the timeout.
  struct Frame {
    ArvBufferStatus status;
    ArvPixelFormat format;
    int width, height;
    std::vector<std::uint8_t> bytes;
    std::chrono::milliseconds waited;
  };
  std::optional<Frame> pop(std::chrono::milliseconds timeout) {
    const auto t0 = SteadyClock::now();
    ArvBuffer* buffer = nullptr;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::microseconds>(t0 + timeout - SteadyClock::now());
      if (left.count() <= 0) return std::nullopt;
      buffer = arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(left.count()));
      if (buffer == nullptr) return std::nullopt;
      // Under load Aravis 0.8.26 occasionally hands back a buffer it never filled (status
      // CLEARED, no image part) right after acquisition starts: that is no frame at all, so it
      // goes back into the stream and the wait goes on. Every frame that did arrive is still
      // checked for SUCCESS by the tests.
      if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_CLEARED) break;
      arv_stream_push_buffer(stream_, buffer);
    }
    Frame f{arv_buffer_get_status(buffer), arv_buffer_get_image_pixel_format(buffer),
            arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer), {},
            std::chrono::duration_cast<std::chrono::milliseconds>(SteadyClock::now() - t0)};
    size_t size = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &size));
    f.bytes.assign(data, data + size);
    arv_stream_push_buffer(stream_, buffer);
    return f;
  }

private:
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
};


}  // namespace brrdf::sim::testing
