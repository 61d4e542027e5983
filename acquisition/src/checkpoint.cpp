// checkpoint.cpp — the checkpoint's identity: build, config digest, step fingerprint.
#include "checkpoint.hpp"

#include <cstring>

#include "brrdf_build_info.hpp"
#include "brrdf/core/state_archive.hpp"

namespace brrdf::acquisition {

std::string checkpointBuild() { return std::string(BRRDF_VERSION) + " " + BRRDF_COMMIT; }

std::uint64_t checkpointConfigDigest(const EngineConfig& config, const store::SessionMetadata& metadata, int tableResolution) {
  StateWriter w;
  const hal::GeometrySection& g = config.rig.geometry;
  w(g.sphereRadiusMm, g.cameraDistanceMm, g.focalPx, g.sensorWidthPx, g.sensorHeightPx, g.principalXPx, g.principalYPx,
    g.lightDistanceMm, g.lightElevationDeg);
  const SensorNoiseModel& n = config.noise;
  w(n.conversionGainDnPerElectron, n.readNoiseDn, n.blackLevelDn, n.saturationDn, n.darkFramesAveraged, n.minSnr);
  const TimingModel& t = config.timing;
  w(t.speedDegPerS, t.accelDegPerS2, t.filterSettleMinS, t.filterSettleMaxS, t.filterSpanNm, t.wheelSlotS, t.readoutS);
  w(tableResolution, metadata.frameWidthPx, metadata.frameHeightPx, metadata.planJson);  // the session id: checked on its own
  const bool calibrated = config.radiometric != nullptr;
  w(calibrated);
  if (calibrated) {
    const RadiometricCalibration& c = *config.radiometric;
    w(c.excitationNm, c.emissionNm, c.scale, c.scaleVariance, c.crosstalk, c.leakage, c.flatWidthPx, c.flatHeightPx, c.flatField,
      c.darkOffsetDn, c.darkRateDnPerS);
  }
  std::uint64_t h = 14695981039346656037ull;
  for (std::uint8_t b : w.bytes()) h = (h ^ b) * 1099511628211ull;
  return h;
}

bool sameStep(const store::StepRecord& a, const store::StepRecord& b) {
  const auto bits = [](double v) {
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof u);
    return u;
  };
  return a.step == b.step && a.pairIndex == b.pairIndex && bits(a.turntableDeg) == bits(b.turntableDeg) &&
         a.firstFrame == b.firstFrame && a.frameCount == b.frameCount && bits(a.rigTimeStartS) == bits(b.rigTimeStartS) &&
         bits(a.rigTimeEndS) == bits(b.rigTimeEndS) && a.samples == b.samples;
}

}  // namespace brrdf::acquisition
