// pipeline.cpp — merge, calibrate, divide by the geometric factor, bin.
#include "brrdf/acquisition/pipeline.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace brrdf::acquisition {

StepPipeline::StepPipeline(const hal::GeometrySection& geometry, int widthPx, int heightPx,
                           const AngularBinning& binning, const SensorNoiseModel& noise)
    : geometry_(geometry), widthPx_(widthPx), heightPx_(heightPx), binning_(binning), noise_(noise) {}

CameraIntrinsics cameraFor(const hal::GeometrySection& geometry, int widthPx, int heightPx) {
  // The config gives the intrinsics at the sensor's size; a read-out of another size (binning, a
  // reduced test rig) sees the same scene scaled by its width.
  const int sensorW = geometry.sensorWidthPx > 0 ? geometry.sensorWidthPx : widthPx;
  const int sensorH = geometry.sensorHeightPx > 0 ? geometry.sensorHeightPx
                                                  : static_cast<int>(std::lround(heightPx * static_cast<double>(sensorW) / widthPx));
  const CameraIntrinsics sensor{.focalPx = geometry.focalPx,
                                .principalXPx = std::isnan(geometry.principalXPx) ? sensorW / 2.0 : geometry.principalXPx,
                                .principalYPx = std::isnan(geometry.principalYPx) ? sensorH / 2.0 : geometry.principalYPx,
                                .widthPx = sensorW,
                                .heightPx = sensorH};
  if (sensorW == widthPx && sensorH == heightPx) return sensor;
  return sensor.resizedTo(widthPx, heightPx);
}

RigGeometry StepPipeline::rigAt(double deg) const {
  return RigGeometry{.sphereRadiusMm = geometry_.sphereRadiusMm,
                        .sphereCentreMm = Eigen::Vector3d(0, 0, geometry_.cameraDistanceMm),
                        .camera = cameraFor(geometry_, widthPx_, heightPx_),
                        .lightDistanceMm = geometry_.lightDistanceMm,
                        .lightElevationDeg = geometry_.lightElevationDeg,
                        .betaDeg = deg};
}

const AngleGeometry& StepPipeline::at(double deg) {
  if (view_.deg == deg) return view_;
  const RigGeometry rig = rigAt(deg);
  AngleGeometry g;
  g.deg = deg;
  g.bins = computeBinIndexImage(rig, binning_);
  g.geometric = computeGeometricFactor(rig, computeSphereView(rig));
  for (std::size_t i = 0; i < g.bins.bin.size(); ++i) {
    if (!(g.geometric[i] > 0)) g.bins.bin[i] = -1;  // the rim the factor leaves out is no sample
    if (g.bins.bin[i] >= 0) ++g.samples;
    else g.geometric[i] = 0.0f;
  }
  view_ = std::move(g);
  return view_;
}

HdrImage StepPipeline::merge(std::span<const std::vector<std::uint16_t>> frames, std::span<const double> exposuresUs,
                             const std::map<double, std::vector<std::uint16_t>>& darks) const {
  HdrMerger merger(widthPx_, heightPx_, noise_);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    auto dark = darks.find(exposuresUs[i]);
    if (dark == darks.end()) throw std::out_of_range("no dark frame of " + std::to_string(exposuresUs[i]) + " µs was taken");
    merger.add(frames[i], dark->second, exposuresUs[i]);
  }
  return merger.result();
}

PairImage StepPipeline::image(double deg, std::size_t pair, const HdrImage& hdr) {
  const AngleGeometry& g = at(deg);
  const double scale = calibration_ ? calibration_(pair) : 1.0;
  PairImage image;
  image.f.assign(hdr.radianceDnPerS.size(), 0.0f);
  image.variance.assign(hdr.radianceDnPerS.size(), std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < image.f.size(); ++i) {
    if (!(g.geometric[i] > 0)) continue;
    const double response = flat_.empty() ? 1.0 : double{flat_[i]};
    if (!(response > 0)) continue;  // a dead pixel
    const double denom = scale * g.geometric[i] * response;
    image.f[i] = static_cast<float>(hdr.radianceDnPerS[i] / denom);
    // A clipped pixel's value is only a lower bound: unusable. A pixel below the noise floor is
    // a dim measurement with a large variance — the weights say how little it counts.
    if (!(hdr.flags[i] & kHdrClipped)) image.variance[i] = static_cast<float>(hdr.varianceDn2PerS2[i] / (denom * denom));
  }
  return image;
}

}  // namespace brrdf::acquisition
