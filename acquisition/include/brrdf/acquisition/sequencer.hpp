// sequencer.hpp — the run engine's hands on the rig: every device call goes through one retry
// policy, and a cache of what each device is known to be at skips the commands that would change
// nothing (a re-tune to the same band still costs a VariSpec settle; a move to where the table
// stands still costs a Modbus round trip).
#pragma once

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/hal/rig.hpp"

namespace brrdf::acquisition {

/// A device fault the engine could not recover from: the session pauses with this reason.
struct Fault {
  std::string device;   ///< "camera", "turntable", …, "store", "" for the engine itself
  std::string message;
};

/// The run was asked to stop (pause or cancel) in the middle of a step.
struct Interrupted {};

class DeviceSequencer {
public:
  /// `warn` is told of every retried failure (device, message); `checkStop` throws Interrupted
  /// when the run is to stop, and is called between retries.
  DeviceSequencer(hal::Rig& rig, const EngineConfig& config,
                  std::function<void(const std::string&, const std::string&)> warn,
                  std::function<void()> checkStop);

  /// Homes the turntable and forgets every cached device state: after a restart nothing about
  /// the devices is known, so the next use of each pushes its setting.
  void home();
  void moveTo(double deg);
  void selectSlot(int slot);
  /// The wheel slot serving λi (xenon through the illumination filter, or an LED), then the
  /// filters: illumination on the xenon path only, detection always.
  void selectPair(const WavelengthPair& pair);
  /// One frame at `exposureUs`; the exposure is set only when it changes. Faults on a frame of
  /// another size than `widthPx` × `heightPx`.
  hal::Frame snap(double exposureUs, int widthPx, int heightPx);

  /// The sensor's size and exposure range (retried like every call).
  hal::SensorInfo sensorInfo();

  /// What the filters and the wheel say they are at, for the file's per-frame attributes: NaN
  /// / −1 for a device that is absent or does not answer (a query that fails is not retried and
  /// faults nothing — the setting it would confirm was already acknowledged).
  struct ReadBack {
    double illuminationNm = kUnknown;
    double detectionNm = kUnknown;
    int ledSlot = -1;
  };
  ReadBack readBack();
  /// The camera's sensor temperature (NaN when it has none or does not answer; not retried).
  double cameraTemperatureC();
  /// Where the turntable is known to be (NaN while unknown).
  [[nodiscard]] double atDeg() const { return atDeg_; }

  /// Runs a device call, retrying recoverable failures (config.retries times) with a warning
  /// each; an alarm is reset before the retry. Throws Fault when it still fails.
  template <typename Call>
  auto call(const std::string& device, const std::string& what, Call&& fn) -> decltype(fn());

private:
  hal::Turntable& turntable();
  hal::TunableFilter& filter(bool illumination);
  hal::LedWheel& wheel();
  hal::Camera& camera();
  [[nodiscard]] std::string reportOf(const std::string& role) const;
  void tune(bool illumination, double nm);

  static constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();
  hal::Rig& rig_;
  const EngineConfig& config_;
  std::function<void(const std::string&, const std::string&)> warn_;
  std::function<void()> checkStop_;
  // What the devices are known to be at; NaN / −1 = unknown, so the next use pushes it.
  double atDeg_ = kUnknown, illuminationNm_ = kUnknown, detectionNm_ = kUnknown, exposureUs_ = kUnknown;
  int wheelSlot_ = -1;
};

template <typename Call>
auto DeviceSequencer::call(const std::string& device, const std::string& what, Call&& fn) -> decltype(fn()) {
  for (int attempt = 0;; ++attempt) {
    auto result = fn();
    if (result.ok()) return result;
    const hal::Error& e = result.error();
    const bool last = attempt >= config_.retries || e.code == hal::ErrorCode::kOutOfRange ||
                      e.code == hal::ErrorCode::kConfig || e.code == hal::ErrorCode::kNotInitialised;
    if (last) throw Fault{device, what + ": " + e.what()};
    if (warn_)
      warn_(device, what + " failed (" + e.what() + "); retry " + std::to_string(attempt + 1) + " of " +
                        std::to_string(config_.retries));
    if (e.code == hal::ErrorCode::kAlarm && rig_.turntable()) (void)rig_.turntable()->resetAlarm();
    if (checkStop_) checkStop_();
  }
}

}  // namespace brrdf::acquisition
