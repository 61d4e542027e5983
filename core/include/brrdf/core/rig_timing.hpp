// rig_timing.hpp — how long the rig's actions take: the one rig-time model. The simulator's
// device models charge their virtual clock with these functions, and the acquisition library's
// plan estimates and ETAs walk a plan with them, so an estimate and the simulator's clock can
// only differ in what is configured, never in how it is computed.
#pragma once

#include <vector>

namespace brrdf::timing {

/// A symmetric-or-not trapezoidal move of |distanceDeg|: accelerate at accelDegS2 to speedDegS,
/// cruise, decelerate at decelDegS2; triangular when the ramps meet first. 0 for no distance.
[[nodiscard]] double trapezoidMoveS(double distanceDeg, double speedDegS, double accelDegS2, double decelDegS2);

/// A liquid-crystal filter re-tune by deltaNm: settleMinS + (settleMaxS − settleMinS) ·
/// min(1, |Δλ| / spanNm). A VariSpec charges settleMinS even for Δλ = 0.
[[nodiscard]] double filterSettleS(double deltaNm, double settleMinS, double settleMaxS, double spanNm);

/// A filter wheel's move from one slot to another the shortest way round a slotCount-slot
/// wheel, slotS per slot.
[[nodiscard]] double wheelMoveS(int fromSlot, int toSlot, int slotCount, double slotS);

/// One camera frame: its exposure, then its readout (frames expose one after another).
[[nodiscard]] inline double frameS(double exposureUs, double readoutS) { return exposureUs * 1e-6 + readoutS; }

/// A series of frames taken one after another: Σ frameS.
[[nodiscard]] inline double framesS(const std::vector<double>& exposuresUs, double readoutS) {
  double s = 0.0;
  for (double us : exposuresUs) s += frameS(us, readoutS);
  return s;
}

}  // namespace brrdf::timing
