// rig_config.hpp — the virtual rig's physical and timing parameters, read from a TOML file.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "brrdf/core/band.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/sim/sensor.hpp"
#include "brrdf/sim/turntable.hpp"

namespace brrdf::sim {

/// A rig config that cannot be used: names the file, the key and the reason.
class RigConfigError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// A VariSpec-class liquid-crystal tunable filter: its band shape over its range (core's
/// TunableFilterModel, bandAt) and its settle times.
struct TunableFilterConfig : TunableFilterModel {
  double settleMinS = 0.05;        ///< settle after the smallest change (VariSpec: 50 ms) …
  double settleMaxS = 0.20;        ///< … and after a full-range jump (200 ms)
};

/// One LED on the wheel, for excitation below the filters' range (paper: 370–420 nm): slot,
/// peak, FWHM and spectral power at the peak relative to xenon's at 560 nm (core's LedModel).
using LedConfig = LedModel;

struct WheelConfig {
  int slotCount = 6;
  int openSlot = 1;                ///< the empty slot: the xenon path
  double slotMoveSFast = 0.25;     ///< per slot, speed=1
  double slotMoveSSlow = 0.6;      ///< per slot, speed=0
};

/// Where the simulator serves its devices (all on 127.0.0.1).
struct PortsConfig {
  int modbusTcp = 1502;
  int illuminationFilterTcp = 7101;
  int detectionFilterTcp = 7102;
  int wheelTcp = 7103;
  std::string cameraInterface = "lo";
  std::filesystem::path ptyLinkDir = "";  ///< if set, symlinks to the ptys are made here
};

/// The light source over a night (a xenon arc ageing and wandering, an LED's junction warming):
/// what reaches the sample at rig time t is × (1 + perHour · t / 3600 + wanderAmplitude ·
/// sin(2π t / wanderPeriodS)), the same for every wavelength and slot. Off by default; a xenon
/// lamp drifts 0.1–1 % per hour and wanders by a few 0.1 %.
struct SourceDriftConfig {
  double perHour = 0.0;
  double wanderAmplitude = 0.0;
  double wanderPeriodS = 900.0;

  /// The factor at rig time t (1 when off).
  [[nodiscard]] double powerAt(double rigTimeS) const;
};

struct SimRigConfig {
  RigGeometry geometry = RigGeometry::defaultRig(0.0);
  SensorConfig sensor;
  /// Relative spectral power of the xenon source at the sample (flat, weak in the blue/UV).
  SampledSpectrum xenonSpectrum;
  /// Photo-electrons per second per pixel for f = 1 sr⁻¹, cosθi = 1, and a band-integrated
  /// source·filter·filter·QE product of 1 nm: the rig's photometric scale.
  double electronsPerSPerUnit = 8.0e5;
  SourceDriftConfig sourceDrift;
  /// Veiling glare: this fraction of the light the sample sends into the lens spreads evenly
  /// over the sensor (reflections between lens surfaces and in the housing) — every pixel gains
  /// strayLightFraction × the frame's mean signal, off the sphere too. Off by default; a good
  /// lens in a blackened enclosure has 10⁻⁴–10⁻³.
  double strayLightFraction = 0.0;
  TunableFilterConfig illuminationFilter;
  TunableFilterConfig detectionFilter;
  std::vector<LedConfig> leds;
  TurntableConfig turntable;  ///< limits, home, top speed (turntable.hpp)
  WheelConfig wheel;
  PortsConfig ports;

  /// This rig with its camera read out at another resolution (CI runs 340×256): sensor size
  /// and camera intrinsics change together.
  [[nodiscard]] SimRigConfig withResolution(int widthPx, int heightPx) const;
  /// The built-in rig (what brrdf-sim uses without --rig): paper-like values throughout.
  [[nodiscard]] static SimRigConfig defaults();
  /// The wheel slot that provides excitation at λi: the open slot (xenon through the
  /// illumination filter) inside the filter's range, else the LED peaking at λi (±0.5 nm);
  /// −1 when neither does.
  [[nodiscard]] int slotForExcitation(double excitationNm) const;
  /// The LED in a wheel slot, or nullptr for the open slot / an empty one.
  [[nodiscard]] const LedConfig* ledInSlot(int slot) const;
  /// The transmission curves of this rig (source, filters, LEDs, QE) as core models them: what
  /// the renderer forms images with, and what a lab's rig config would state for calibration.
  [[nodiscard]] SpectralModel spectralModel() const;
  /// Throws RigConfigError naming the field for anything non-physical.
  void validate() const;
};

/// Reads a rig config; every key is optional (defaults above), unknown keys are refused.
[[nodiscard]] SimRigConfig loadSimRigConfig(const std::filesystem::path& file);
[[nodiscard]] SimRigConfig parseSimRigConfig(std::string_view toml, std::string_view sourceName);

}  // namespace brrdf::sim
