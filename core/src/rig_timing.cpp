// rig_timing.cpp — the one rig-time model (rig_timing.hpp).
#include "brrdf/core/rig_timing.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace brrdf::timing {

double trapezoidMoveS(double distanceDeg, double speedDegS, double accelDegS2, double decelDegS2) {
  const double d = std::abs(distanceDeg);
  if (d <= 0.0) return 0.0;
  const double rampDeg = speedDegS * speedDegS / (2.0 * accelDegS2) + speedDegS * speedDegS / (2.0 * decelDegS2);
  if (rampDeg <= d) return speedDegS / accelDegS2 + speedDegS / decelDegS2 + (d - rampDeg) / speedDegS;
  // Triangular: the peak speed where the acceleration and deceleration ramps meet.
  const double peak = std::sqrt(2.0 * d * accelDegS2 * decelDegS2 / (accelDegS2 + decelDegS2));
  return peak / accelDegS2 + peak / decelDegS2;
}

double filterSettleS(double deltaNm, double settleMinS, double settleMaxS, double spanNm) {
  const double f = std::clamp(std::abs(deltaNm) / std::max(spanNm, 1e-9), 0.0, 1.0);
  return settleMinS + (settleMaxS - settleMinS) * f;
}

double wheelMoveS(int fromSlot, int toSlot, int slotCount, double slotS) {
  const int d = std::abs(toSlot - fromSlot);
  return static_cast<double>(std::min(d, slotCount - d)) * slotS;
}

}  // namespace brrdf::timing
