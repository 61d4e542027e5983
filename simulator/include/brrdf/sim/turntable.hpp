// turntable.hpp — the rotary stage's kinematics on rig time: trapezoidal moves, homing, stop, alarms.
#pragma once

#include <cstdint>
#include <limits>
#include <mutex>
#include <vector>

#include "brrdf/sim/clock.hpp"

namespace brrdf::sim {

/// Alarm codes, numbered as the Oriental Motor AZ series numbers them (AZ operating manual,
/// "Alarm list"); 0 means no alarm.
namespace turntable_alarm {
inline constexpr std::uint16_t kNone = 0x00;
inline constexpr std::uint16_t kHardwareOvertravel = 0x66;
inline constexpr std::uint16_t kSoftwareOvertravel = 0x67;
inline constexpr std::uint16_t kOperationDataError = 0x70;
}  // namespace turntable_alarm

/// Rig parameters of the stage (rig config, docs/architecture.md §1: β about 5°–170°).
struct TurntableConfig {
  double minDeg = 5.0;               ///< software limit, lower; absolute targets below it alarm
  double maxDeg = 170.0;             ///< software limit, upper
  double homeDeg = 0.0;              ///< mechanical home (ZHOME ends here; limits do not apply)
  double homeSpeedDegS = 10.0;       ///< return-to-home speed
  double homeAccelDegS2 = 20.0;      ///< return-to-home acceleration and deceleration
  double initialDeg = 0.0;           ///< position at power-up (the AZ's encoder is absolute)
  double maxSpeedDegS = 90.0;        ///< faster requests are operation-data errors
};

/// Mechanical faults between the motor's encoder (what the drive reports, positionDeg) and the
/// table carrying the light (what the camera sees, loadPositionDeg). Injected to prove that the
/// run engine's turntable-angle check finds them (docs/calibration.md, "Turntable angle").
struct TurntableFaults {
  /// The table stands this far off the encoder at every position, homed or not (a coupling
  /// clamped at the wrong angle): re-homing does not cure it.
  double offsetDeg = 0.0;
  /// A slipping step: the next move that ends at `slipAtDeg` (any move when NaN) ends with the
  /// table `slipDeg` off the encoder, and stays off until the next return to home re-references
  /// it on the home sensor. One-shot: armed again only by another injection.
  double slipDeg = 0.0;
  double slipAtDeg = std::numeric_limits<double>::quiet_NaN();
  /// Play in the gear train: after a move in the negative direction the table trails the
  /// encoder by this much (the zero is referenced approaching from below, as homing ends).
  double backlashDeg = 0.0;
};

/// A point-mass rotary stage whose position is a function of rig time.
///
/// Moves follow a trapezoidal velocity profile (accelerate, cruise, decelerate; triangular when
/// the distance is too short to reach the speed). Every motion declares its end on the rig clock,
/// so the clock runs scaled while the stage moves. State is evaluated lazily from the clock:
/// nothing ticks. Thread-safe (the Modbus server thread commands it, the renderer reads it).
class Turntable {
public:
  explicit Turntable(VirtualClock& clock, TurntableConfig config = {});

  /// Positioning to an absolute angle. Refused — with an alarm, as the drive does — when the
  /// target is outside the software limits (kSoftwareOvertravel), when a parameter is not positive
  /// or the speed exceeds maxSpeedDegS (kOperationDataError); refused without alarm while an alarm
  /// is present. A move requested while moving first decelerates to rest, then starts.
  /// Returns true when the move started.
  bool moveAbsolute(double targetDeg, double speedDegS, double accelDegS2, double decelDegS2);
  /// Return to home: to homeDeg at the home speed, ignoring the software limits.
  bool home();
  /// Deceleration stop with the deceleration of the current move (no-op at rest).
  void stop();
  /// Raises an alarm: motion stops where it is (immediate stop), moves are refused until reset.
  void raiseAlarm(std::uint16_t code);
  /// ALM-RST: clears the alarm.
  void resetAlarm();

  /// Injects (replaces) the mechanical faults; a slip is armed for the next matching move.
  void setFaults(const TurntableFaults& faults);
  [[nodiscard]] double positionDeg() const;   ///< actual (feedback) position at the current rig time
  /// Where the table carrying the light really is: positionDeg plus the faults' error.
  [[nodiscard]] double loadPositionDeg() const;
  [[nodiscard]] double targetDeg() const;     ///< end point of the current or last move
  [[nodiscard]] double velocityDegS() const;
  [[nodiscard]] bool moving() const;
  [[nodiscard]] bool homed() const;           ///< at home after a completed return-to-home
  [[nodiscard]] std::uint16_t alarmCode() const;
  [[nodiscard]] double moveEndS() const;      ///< rig time at which the current motion ends
  [[nodiscard]] const TurntableConfig& config() const { return config_; }
  [[nodiscard]] VirtualClock& clock() const { return clock_; }

  /// Rig time of a rest-to-rest trapezoidal move over `distanceDeg` (≥ 0).
  [[nodiscard]] static double trapezoidDurationS(double distanceDeg, double speedDegS,
                                                 double accelDegS2, double decelDegS2);

private:
  /// Constant-acceleration piece of a motion, valid from t0S.
  struct Segment {
    double t0S, x0Deg, v0DegS, aDegS2;
  };
  struct State {
    double xDeg, vDegS;
  };

  [[nodiscard]] State stateAtLocked(double tS) const;
  [[nodiscard]] bool movingAtLocked(double tS) const;
  void freezeLocked(double tS);
  /// Appends a rest-to-rest trapezoid from segments' end (at rest, at xDeg, time tS).
  double planTrapezoidLocked(double tS, double fromDeg, double toDeg, double speedDegS,
                             double accelDegS2, double decelDegS2);
  bool startLocked(double targetDeg, double speedDegS, double accelDegS2, double decelDegS2,
                   bool homing);

  VirtualClock& clock_;
  TurntableConfig config_;
  mutable std::mutex mutex_;
  std::vector<Segment> segments_;  // the current motion; ends at rest at endS_
  double endS_ = 0.0;
  double restDeg_;                 // where the motion ends
  double decelDegS2_ = 1.0;        // deceleration of the current move (for stop())
  bool homing_ = false;
  TurntableFaults faults_;
  bool slipArmed_ = false;
  double slippedDeg_ = 0.0;        // a slip that happened, until the next homing
  bool lastMoveDown_ = false;      // backlash: the direction the last move went
  std::uint16_t alarm_ = turntable_alarm::kNone;
};

}  // namespace brrdf::sim
