// rig_config.cpp — the virtual rig's parameters: defaults and the strict TOML reader.
#include "brrdf/sim/rig_config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "brrdf/hal/strict_toml.hpp"

namespace brrdf::sim {

SimRigConfig SimRigConfig::defaults() {
  SimRigConfig c;
  c.sensor.quantumEfficiency = SensorConfig::defaultQuantumEfficiency();
  // Xenon arc through a light guide: flat in the visible, weak towards blue and UV (paper §4.1).
  c.xenonSpectrum = SampledSpectrum({300, 350, 380, 400, 450, 500, 560, 650, 720, 800, 850},
                                    {0.05, 0.15, 0.30, 0.45, 0.80, 0.95, 1.00, 1.00, 0.97, 0.90, 0.85});
  // Near-UV LEDs, 370–420 nm in 10 nm steps would need 7 slots; a 6-slot wheel carries the
  // ones the 20 nm pair grid uses below and at the LCTF's lower end, a spare, and slot 6
  // blank: an opaque plate for dark frames (an empty LED slot renders dark).
  c.leds = {{2, 380.0, 12.0, 3.0}, {3, 370.0, 12.0, 3.0}, {4, 390.0, 12.0, 3.0},
            {5, 400.0, 14.0, 3.0}};
  return c;
}

int SimRigConfig::slotForExcitation(double excitationNm) const {
  return brrdf::slotForExcitation(illuminationFilter, leds, wheel.openSlot, excitationNm);
}

SimRigConfig SimRigConfig::withResolution(int widthPx, int heightPx) const {
  SimRigConfig c = *this;
  c.geometry.camera = geometry.camera.resizedTo(widthPx, heightPx);
  c.sensor.widthPx = widthPx;
  c.sensor.heightPx = heightPx;
  return c;
}

SpectralModel SimRigConfig::spectralModel() const {
  SpectralModel m;
  m.illuminationFilter = illuminationFilter;
  m.detectionFilter = detectionFilter;
  m.source = xenonSpectrum;
  m.cameraQe = sensor.quantumEfficiency;
  m.leds = leds;
  m.openSlot = wheel.openSlot;
  return m;
}

const LedConfig* SimRigConfig::ledInSlot(int slot) const { return brrdf::ledInSlot(leds, slot); }

double SourceDriftConfig::powerAt(double rigTimeS) const {
  if (perHour == 0.0 && wanderAmplitude == 0.0) return 1.0;
  return 1.0 + perHour * rigTimeS / 3600.0 + wanderAmplitude * std::sin(6.283185307179586 * rigTimeS / wanderPeriodS);
}

void SimRigConfig::validate() const {
  const auto fail = [](const std::string& what) { throw RigConfigError("rig config: " + what); };
  try {
    geometry.validate();
    sensor.validate();
  } catch (const std::exception& e) {
    fail(e.what());
  }
  if (xenonSpectrum.empty()) fail("source.xenon_spectrum is empty");
  for (double v : xenonSpectrum.values())
    if (v < 0) fail("source.xenon_spectrum has a negative value");
  if (!(electronsPerSPerUnit > 0)) fail("source.electrons_per_s_per_unit must be > 0");
  // A drift that could turn the source off or negative within a week of rig time is a typo.
  if (!(std::abs(sourceDrift.perHour) <= 0.005)) fail("source.drift_per_hour must lie in [−0.005, 0.005]");
  if (!(sourceDrift.wanderAmplitude >= 0 && sourceDrift.wanderAmplitude <= 0.1))
    fail("source.wander_amplitude must lie in [0, 0.1]");
  if (!(sourceDrift.wanderPeriodS >= 1 && sourceDrift.wanderPeriodS <= 1e6)) fail("source.wander_period_s must lie in [1, 1e6]");
  if (!(strayLightFraction >= 0 && strayLightFraction <= 0.05)) fail("camera.stray_light_fraction must lie in [0, 0.05]");
  for (const auto* f : {&illuminationFilter, &detectionFilter}) {
    const char* name = f == &illuminationFilter ? "illumination_filter" : "detection_filter";
    if (!(f->maxNm > f->minNm)) fail(std::string(name) + ": max_nm must exceed min_nm");
    if (!(f->fwhmAtMinNm > 0 && f->fwhmAtMaxNm > 0)) fail(std::string(name) + ": FWHM must be > 0");
    if (!(f->peakTransmission > 0 && f->peakTransmission <= 1))
      fail(std::string(name) + ": peak_transmission must lie in (0, 1]");
    if (!(f->leakage >= 0 && f->leakage < 1)) fail(std::string(name) + ": leakage must lie in [0, 1)");
    if (!(f->sideLobeLevel >= 0 && f->sideLobeLevel <= 0.2)) fail(std::string(name) + ": side_lobe_level must lie in [0, 0.2]");
    if (!(f->sideLobeOffsetFwhm >= 1 && f->sideLobeOffsetFwhm <= 20))
      fail(std::string(name) + ": side_lobe_offset_fwhm must lie in [1, 20]");
    if (f->settleMinS < 0 || f->settleMaxS < f->settleMinS)
      fail(std::string(name) + ": need 0 ≤ settle_min_s ≤ settle_max_s");
  }
  std::set<int> slots;
  for (const LedConfig& led : leds) {
    if (led.slot < 1 || led.slot > wheel.slotCount)
      fail("leds: slot " + std::to_string(led.slot) + " is not on a " +
           std::to_string(wheel.slotCount) + "-slot wheel");
    if (led.slot == wheel.openSlot) fail("leds: slot " + std::to_string(led.slot) + " is the open slot");
    if (!slots.insert(led.slot).second) fail("leds: two LEDs in slot " + std::to_string(led.slot));
    if (!(led.fwhmNm > 0) || !(led.relativePower >= 0)) fail("leds: FWHM must be > 0, power ≥ 0");
  }
  if (wheel.slotCount != 6 && wheel.slotCount != 12) fail("wheel.slots must be 6 or 12 (FW102C / FW212C)");
  if (wheel.openSlot < 1 || wheel.openSlot > wheel.slotCount) fail("wheel.open_slot is not on the wheel");
  if (!(turntable.maxDeg > turntable.minDeg)) fail("turntable: max_deg must exceed min_deg");
  if (!(turntable.maxSpeedDegS > 0 && turntable.homeSpeedDegS > 0 && turntable.homeAccelDegS2 > 0))
    fail("turntable: speeds and acceleration must be > 0");
}

// ---------------------------------------------------------------------------------------------
namespace {

using toml_reader::Table;

/// A spectrum as [[nm, value], …], values within [min, max].
void readSpectrum(Table& t, std::string_view key, SampledSpectrum& into, double min, double max) {
  const auto rows = t.rows(key, toml_reader::RowRule{min, max, "", 2});
  if (!rows) return;
  std::vector<double> nm, values;
  for (const toml_reader::Row& r : *rows) nm.push_back(r.nm), values.push_back(r.value);
  into = SampledSpectrum(std::move(nm), std::move(values));  // cannot throw: the rows were checked
}

void readFilter(Table s, TunableFilterConfig& f) {
  s.number("min_nm", f.minNm);
  s.number("max_nm", f.maxNm);
  s.number("fwhm_at_min_nm", f.fwhmAtMinNm);
  s.number("fwhm_at_max_nm", f.fwhmAtMaxNm);
  s.number("peak_transmission", f.peakTransmission);
  s.number("leakage", f.leakage);
  s.number("side_lobe_level", f.sideLobeLevel);
  s.number("side_lobe_offset_fwhm", f.sideLobeOffsetFwhm);
  s.number("settle_min_s", f.settleMinS);
  s.number("settle_max_s", f.settleMaxS);
  s.refuseUnknownKeys();
}

/// The sections of the file into `c` (defaults where a key is absent).
void readSections(const toml::table& root, const std::string& source, SimRigConfig& c) {
  Table top(root, source);

  Table g = top.child("geometry");
  double cameraDistanceMm = c.geometry.sphereCentreMm.z();
  g.number("sphere_radius_mm", c.geometry.sphereRadiusMm);
  g.number("camera_distance_mm", cameraDistanceMm);
  g.number("light_distance_mm", c.geometry.lightDistanceMm);
  g.number("light_elevation_deg", c.geometry.lightElevationDeg);
  const bool focalGiven = g.number("focal_px", c.geometry.camera.focalPx);
  g.refuseUnknownKeys();
  c.geometry.sphereCentreMm.z() = cameraDistanceMm;

  Table cam = top.child("camera");
  // At least a pixel (resizedTo below refuses less), at most 2^16 on a side.
  cam.integer("width_px", c.sensor.widthPx, 1, 1 << 16);
  cam.integer("height_px", c.sensor.heightPx, 1, 1 << 16);
  cam.number("conversion_gain_dn_per_electron", c.sensor.conversionGainDnPerElectron);
  cam.number("read_noise_dn", c.sensor.readNoiseDn);
  cam.number("dark_current_e_per_s", c.sensor.darkCurrentEPerS);
  cam.number("full_well_electrons", c.sensor.fullWellElectrons);
  cam.number("black_level_dn", c.sensor.blackLevelDn);
  cam.number("readout_s", c.sensor.readoutS);
  cam.number("prnu_rms", c.sensor.prnuRms);
  cam.number("vignetting_at_corner", c.sensor.vignettingAtCorner);
  cam.number("dsnu_rms", c.sensor.dsnuRms);
  cam.number("hot_pixel_fraction", c.sensor.hotPixelFraction);
  cam.number("hot_pixel_dark_current_e_per_s", c.sensor.hotPixelDarkCurrentEPerS);
  cam.number("warm_up_kelvin", c.sensor.warmUpKelvin);
  cam.number("warm_up_time_constant_s", c.sensor.warmUpTimeConstantS);
  cam.number("black_level_dn_per_kelvin", c.sensor.blackLevelDnPerKelvin);
  cam.number("dark_current_doubling_kelvin", c.sensor.darkCurrentDoublingKelvin);
  cam.number("stray_light_fraction", c.strayLightFraction);
  readSpectrum(cam, "quantum_efficiency", c.sensor.quantumEfficiency, 0, 1);
  cam.refuseUnknownKeys();
  // The image is the sensor: intrinsics follow its size, and the focal length scales with the
  // width (unless given) so a reduced-resolution rig sees the same scene.
  {
    const double focalPx = c.geometry.camera.focalPx;
    c.geometry.camera = c.geometry.camera.resizedTo(c.sensor.widthPx, c.sensor.heightPx);
    if (focalGiven) c.geometry.camera.focalPx = focalPx;
  }

  Table src = top.child("source");
  readSpectrum(src, "xenon_spectrum", c.xenonSpectrum, 0, toml_reader::kAny);
  src.number("electrons_per_s_per_unit", c.electronsPerSPerUnit);
  src.number("drift_per_hour", c.sourceDrift.perHour);
  src.number("wander_amplitude", c.sourceDrift.wanderAmplitude);
  src.number("wander_period_s", c.sourceDrift.wanderPeriodS);
  src.refuseUnknownKeys();

  readFilter(top.child("illumination_filter"), c.illuminationFilter);
  readFilter(top.child("detection_filter"), c.detectionFilter);

  if (top.has("leds")) {
    c.leds.clear();
    for (Table& s : top.tables("leds")) {
      LedConfig led;
      s.integer("slot", led.slot);
      s.number("peak_nm", led.peakNm);
      s.number("fwhm_nm", led.fwhmNm);
      s.number("relative_power", led.relativePower);
      s.refuseUnknownKeys();
      c.leds.push_back(led);
    }
  }

  Table tt = top.child("turntable");
  tt.number("min_deg", c.turntable.minDeg);
  tt.number("max_deg", c.turntable.maxDeg);
  tt.number("home_deg", c.turntable.homeDeg);
  tt.number("initial_deg", c.turntable.initialDeg);
  tt.number("max_speed_deg_per_s", c.turntable.maxSpeedDegS);
  tt.number("home_speed_deg_per_s", c.turntable.homeSpeedDegS);
  tt.number("home_accel_deg_per_s2", c.turntable.homeAccelDegS2);
  tt.refuseUnknownKeys();

  Table w = top.child("wheel");
  w.integer("slots", c.wheel.slotCount);
  w.integer("open_slot", c.wheel.openSlot);
  w.number("slot_move_s_fast", c.wheel.slotMoveSFast);
  w.number("slot_move_s_slow", c.wheel.slotMoveSSlow);
  w.refuseUnknownKeys();

  Table p = top.child("ports");
  p.integer("modbus_tcp", c.ports.modbusTcp, 0, 65535);
  p.integer("illumination_filter_tcp", c.ports.illuminationFilterTcp, 0, 65535);
  p.integer("detection_filter_tcp", c.ports.detectionFilterTcp, 0, 65535);
  p.integer("wheel_tcp", c.ports.wheelTcp, 0, 65535);
  p.string("camera_interface", c.ports.cameraInterface);
  std::string ptyLinkDir = c.ports.ptyLinkDir.string();
  if (p.string("pty_link_dir", ptyLinkDir, Table::Empty::kAllowed)) c.ports.ptyLinkDir = ptyLinkDir;
  p.refuseUnknownKeys();

  top.refuseUnknownKeys();
}

}  // namespace

SimRigConfig parseSimRigConfig(std::string_view text, std::string_view sourceName) {
  const std::string source(sourceName);
  SimRigConfig c = SimRigConfig::defaults();
  try {
    readSections(toml_reader::parse(text, source), source, c);
  } catch (const toml_reader::Problem& p) {
    if (p.kind == toml_reader::Problem::Kind::kSyntax)
      throw RigConfigError(source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column) + ": " + p.reason);
    throw RigConfigError(source + ": " + p.text());
  }
  try {
    c.validate();
  } catch (const RigConfigError& e) {
    throw RigConfigError(source + ": " + e.what());
  }
  return c;
}

SimRigConfig loadSimRigConfig(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw RigConfigError(file.string() + ": cannot open the rig config");
  std::ostringstream text;
  text << in.rdbuf();
  return parseSimRigConfig(text.str(), file.string());
}

}  // namespace brrdf::sim
