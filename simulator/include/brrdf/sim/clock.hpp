// clock.hpp — the simulator's rig clock: true rig time, run faster than the wall by --time-scale,
// or stepped from one declared device activity to the next.
#pragma once

#include <chrono>
#include <mutex>

namespace brrdf::sim {

/// How rig time advances.
enum class ClockMode {
  /// Off the wall: busy time at timeScale×, idle time (the client's think time) at 1×.
  kScaled,
  /// Only by the busy intervals devices declare, never by the wall: reproducible to the bit.
  kStepped,
};

/// Rig time in seconds since the simulator started.
///
/// Devices are busy for rig-time intervals (a move, a filter settle, an exposure and readout).
/// Busy intervals of different devices overlap (a filter settles while the table moves), as
/// they do on the rig. Thread-safe. Two modes:
///
/// Scaled (the default, `brrdf-sim --clock scaled`). While any device is busy, rig time runs
/// `timeScale` times faster than the wall clock; while every device is idle it runs at 1× — that
/// is the client's own think time (merging, planning), which costs the same on a real rig and
/// must not be inflated by the scale. So a plan's rig time read from this clock is what the same
/// plan would take on hardware, at any time scale — but it includes the client's think time and
/// the wall's jitter, so two runs never give the same figure.
///
/// Stepped (`VirtualClock::stepped()`, `brrdf-sim --clock stepped`). Rig time advances only by
/// declared busy intervals: the wall, the client's think time and the simulator's rendering do
/// not exist. nowS() is the rig time of the last completed activity. An activity completes when
/// a client waits for it or looks at the device doing it:
///   * wallDurationUntil(t) — a server about to wait (a wheel's prompt, a frame's delivery) —
///     returns zero and moves the clock to t;
///   * observe(endS) — called before every request a device serves (a Modbus register access,
///     a chunk of bytes to a VariSpec), with the end of that device's own activity — moves the
///     clock to endS: the client is taken to have waited for the device before asking.
/// So a client never sees a device in mid-activity: a move it commands and then polls is done at
/// the first poll, at exactly its planned end; the rig time of a sequence of operations each
/// waited for is exactly the sum of their declared intervals (what RigTimeLedger charges), and
/// the same sequence gives the same rig time, bit for bit, in-process and over the protocols.
/// Activities of different devices commanded before either is observed still overlap (each
/// observation only completes its own device's). The clock never moves past busyUntilS(): time
/// no device declared does not pass. Freeze has nothing to stop.
class VirtualClock {
public:
  using WallClock = std::chrono::steady_clock;

  /// A scaled clock; timeScale ≥ 1 (throws std::invalid_argument otherwise).
  explicit VirtualClock(double timeScale = 1.0);
  /// A clock in the given mode; timeScale ≥ 1 is used by kScaled only.
  VirtualClock(ClockMode mode, double timeScale);
  /// A stepped clock (see the class comment).
  [[nodiscard]] static VirtualClock stepped();

  /// Current rig time, s.
  [[nodiscard]] double nowS() const;
  /// Declares a device busy until rig time `untilS` (no effect if already busy longer).
  void busyUntil(double untilS);
  /// Rig time at which every declared busy interval ends.
  [[nodiscard]] double busyUntilS() const;
  /// Wall-clock duration that rig interval [nowS(), untilS] takes, for servers that must block
  /// (a wheel replies '>' only when its move ends). Stepped: zero, and the wait is taken to have
  /// happened — the clock moves to untilS (at most to busyUntilS()).
  [[nodiscard]] WallClock::duration wallDurationUntil(double untilS) const;
  /// A client is served by a device whose own activity ends at rig time `deviceBusyUntilS`.
  /// Stepped: the client is taken to have waited for it — the clock moves there (at most to
  /// busyUntilS(); no effect if it is past). Scaled: no effect (the wall decides what it sees).
  void observe(double deviceBusyUntilS);
  [[nodiscard]] ClockMode mode() const { return mode_; }
  [[nodiscard]] bool isStepped() const { return mode_ == ClockMode::kStepped; }
  [[nodiscard]] double timeScale() const { return timeScale_; }

  /// Stops rig time while the simulator itself computes (rendering a frame): that wall time
  /// belongs to no device and to no client, and a rig would not spend it. Nests and may be held
  /// by several threads; time runs again when the last holder releases. (A stepped clock never
  /// runs off the wall, so there is nothing to stop.)
  class Freeze {
  public:
    explicit Freeze(VirtualClock& clock);
    ~Freeze();
    Freeze(const Freeze&) = delete;
    Freeze& operator=(const Freeze&) = delete;

  private:
    VirtualClock& clock_;
  };

private:
  void advanceLocked(WallClock::time_point wallNow) const;
  /// Stepped: moves rig time forward to toS, never past the declared busy end.
  void stepToLocked(double toS) const;

  ClockMode mode_;
  double timeScale_;
  mutable std::mutex mutex_;
  mutable WallClock::time_point lastWall_;
  mutable double lastRigS_ = 0.0;
  double busyUntilS_ = 0.0;
  int frozen_ = 0;
};

/// "scaled" / "stepped".
[[nodiscard]] const char* toString(ClockMode mode);

}  // namespace brrdf::sim
