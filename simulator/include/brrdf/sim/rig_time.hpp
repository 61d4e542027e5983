// rig_time.hpp — an in-process model of the rig time (the simulator's VirtualClock) a measurement
// plan takes, charged from the same device models and config values the simulator uses, without
// running any server.
#pragma once

#include <memory>
#include <span>

#include "brrdf/sim/rig_config.hpp"

namespace brrdf::sim {

/// Rig time of a sequence of operations, split by what it was spent on (all seconds).
struct RigTimeBreakdown {
  double motionS = 0.0;        ///< turntable moves (trapezoids)
  double filterSettleS = 0.0;  ///< VariSpec settles (illumination and detection)
  double wheelS = 0.0;         ///< LED wheel moves
  double exposureS = 0.0;      ///< light-frame exposures
  double readoutS = 0.0;       ///< light-frame readouts
  double darkS = 0.0;          ///< dark frames: their exposure and readout together

  [[nodiscard]] double totalS() const;
  RigTimeBreakdown& operator+=(const RigTimeBreakdown& other);
};

[[nodiscard]] RigTimeBreakdown operator+(RigTimeBreakdown a, const RigTimeBreakdown& b);

/// How the run engine drives the turntable: the HAL's TurntableSection defaults
/// (hal/rig_config.hpp: speed_deg_per_s 20, accel_deg_per_s2 40; hal/rig.cpp uses the
/// acceleration for the deceleration too).
struct MotionProfile {
  double speedDegS = 20.0;
  double accelDegS2 = 40.0;  ///< acceleration and deceleration
};

/// Whether the two filters' settles overlap.
enum class FilterSettling {
  /// One filter tunes and settles, then the other (hal::TunableFilter::tune blocks until the
  /// liquid crystals have settled, so an engine that calls it filter after filter gets this).
  kSequential,
  /// Both are commanded, then both waited for: the settle is the longer of the two (the
  /// simulator's clock lets busy intervals of different devices overlap).
  kConcurrent,
};

/// Charges operations in order, as the simulator's clock would, keeping the device state
/// (turntable angle, both filters' wavelengths, wheel slot). Starts in the simulator's power-up
/// state: the table at turntable.initialDeg, both filters at the VariSpec power-up wavelength,
/// the wheel at the open slot in its fast speed mode (the HAL never changes it).
///
/// Operations do not overlap one another (move, then wheel, then filters, then expose — what a
/// run engine that waits for each device does); only the two filters may overlap each other
/// (FilterSettling). Client think time (merging, planning) and wire round trips are not rig
/// time the devices declare and are not counted; nor is the filters' one-off initialisation.
/// Not thread-safe; copies are independent.
class RigTimeLedger {
public:
  /// Throws std::invalid_argument for a non-positive profile or one faster than the stage
  /// allows (turntable.maxSpeedDegS: the drive would refuse it).
  explicit RigTimeLedger(const SimRigConfig& config, MotionProfile motion = {},
                         FilterSettling settling = FilterSettling::kSequential);

  /// A turntable move from the current angle. The angle goes to the drive in 0.01° units, as
  /// the HAL sends it. Throws std::invalid_argument outside the stage's software limits (the
  /// drive would alarm).
  void moveTo(double betaDeg);
  /// Sets up a (λi, λo) pair: the wheel to the slot for λi (SimRigConfig::slotForExcitation;
  /// throws RigConfigError naming λi if none), then the illumination filter to λi — only on the
  /// xenon path (open slot); an LED needs no illumination filter — and the detection filter to
  /// λo (throws RigConfigError outside its range). Unchanged devices cost nothing.
  void selectPair(double excitationNm, double emissionNm);
  /// One light frame: exposure plus readout (frames expose one after another, SimRig).
  void expose(double exposureUs);
  /// One dark frame: the same cost, booked as darkS.
  void darkFrame(double exposureUs);

  [[nodiscard]] const RigTimeBreakdown& breakdown() const { return breakdown_; }
  [[nodiscard]] double totalS() const { return breakdown_.totalS(); }

  [[nodiscard]] double angleDeg() const { return angleDeg_; }
  [[nodiscard]] double illuminationNm() const { return illuminationNm_; }
  [[nodiscard]] double detectionNm() const { return detectionNm_; }
  [[nodiscard]] int wheelSlot() const { return wheelSlot_; }
  [[nodiscard]] const MotionProfile& motion() const { return motion_; }

  /// Rig time of single operations from the current state (nothing is charged).
  [[nodiscard]] double moveTimeS(double betaDeg) const;
  [[nodiscard]] double wheelTimeS(int toSlot) const;
  [[nodiscard]] double illuminationSettleS(double toNm) const;
  [[nodiscard]] double detectionSettleS(double toNm) const;
  [[nodiscard]] double frameTimeS(double exposureUs) const;

  struct Devices;  // the simulator's own device models, used for their timing functions only

private:
  SimRigConfig config_;
  MotionProfile motion_;
  FilterSettling settling_;
  std::shared_ptr<const Devices> devices_;
  double angleDeg_;
  double illuminationNm_;
  double detectionNm_;
  int wheelSlot_;
  RigTimeBreakdown breakdown_;
};

/// The rig time of one HDR bracket at a fixed state: Σ (exposure + readout).
[[nodiscard]] double bracketTimeS(const SimRigConfig& config, std::span<const double> exposuresUs);

}  // namespace brrdf::sim
