// pipeline.hpp — what every measured step goes through, in one place: the HDR merge of its
// frames against the dark frames of their exposures, the calibration hook (a per-pair scale from
// a calibration session; identity until one is given), the geometric factor cosθi (d₀/d)² of the
// rig at the step's angle (core, computed once per angle), and the bin of every pixel.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <vector>

#include "brrdf/core/geometry.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/hal/rig_config.hpp"

namespace brrdf::acquisition {

/// One angle's merged, calibrated, geometry-corrected image of one pair: f per pixel (0 where
/// not a sample), its variance (+inf where unusable: clipped, or no sample; a pixel below the
/// noise floor keeps its large variance).
struct PairImage {
  std::vector<float> f;
  std::vector<float> variance;
  template <class Archive>
  void visitState(Archive& a) {
    a(f, variance);
  }
};

/// The per-pair scale applied after the merge: f = rate / (scale · geometric factor). The
/// uncalibrated default is 1 (the table is then in DN/s per unit of the geometric factor).
using CalibrationHook = std::function<double(std::size_t pairIndex)>;

/// The rig's geometry at one turntable angle, as the pipeline uses it.
struct AngleGeometry {
  double deg = std::nan("");
  BinIndexImage bins;             ///< −1 where the pixel is no sample (rim cut included)
  std::vector<float> geometric;   ///< cosθi · (d₀/d)²; 0 = not a sample
  std::size_t samples = 0;        ///< pixels with a bin
};

/// The camera intrinsics the rig config gives (focal length and principal point at its
/// sensor_width_px × sensor_height_px, the principal point at the sensor's centre unless given)
/// for a camera delivering widthPx × heightPx: scaled by the width when the sizes differ.
[[nodiscard]] CameraIntrinsics cameraFor(const hal::GeometrySection& geometry, int widthPx, int heightPx);

class StepPipeline {
public:
  StepPipeline(const hal::GeometrySection& geometry, int widthPx, int heightPx, const AngularBinning& binning,
               const SensorNoiseModel& noise);

  void setCalibration(CalibrationHook hook) { calibration_ = std::move(hook); }
  /// The camera's relative response per pixel (the calibration's flat field; row-major at this
  /// pipeline's size): each pixel's rate is divided by it. Empty: none (every pixel 1).
  void setFlatField(std::vector<float> response) { flat_ = std::move(response); }

  /// The rig config's geometry at turntable angle `deg`, at this camera's size (cameraFor).
  [[nodiscard]] RigGeometry rigAt(double deg) const;
  /// The geometry at `deg` (computed on the first use of an angle, then cached).
  const AngleGeometry& at(double deg);

  /// Merges frames (row-major Mono16, each with its exposure) against `darks` (exposure → dark
  /// frame). Throws std::out_of_range naming the exposure when a dark frame is missing.
  [[nodiscard]] HdrImage merge(std::span<const std::vector<std::uint16_t>> frames, std::span<const double> exposuresUs,
                               const std::map<double, std::vector<std::uint16_t>>& darks) const;

  /// The calibrated, geometry-corrected image of `pair` at `deg` from its merge.
  [[nodiscard]] PairImage image(double deg, std::size_t pair, const HdrImage& hdr);

  [[nodiscard]] int widthPx() const { return widthPx_; }
  [[nodiscard]] int heightPx() const { return heightPx_; }
  [[nodiscard]] const SensorNoiseModel& noise() const { return noise_; }

private:
  hal::GeometrySection geometry_;
  int widthPx_, heightPx_;
  AngularBinning binning_;
  SensorNoiseModel noise_;
  CalibrationHook calibration_;
  std::vector<float> flat_;
  AngleGeometry view_;  // the angle last used: steps come angle by angle
};

}  // namespace brrdf::acquisition
