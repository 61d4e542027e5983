// rig_config.cpp — the virtual rig's parameters: defaults and the strict TOML reader.
#include "brrdf/sim/rig_config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <toml++/toml.h>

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
  for (const auto* f : {&illuminationFilter, &detectionFilter}) {
    const char* name = f == &illuminationFilter ? "illumination_filter" : "detection_filter";
    if (!(f->maxNm > f->minNm)) fail(std::string(name) + ": max_nm must exceed min_nm");
    if (!(f->fwhmAtMinNm > 0 && f->fwhmAtMaxNm > 0)) fail(std::string(name) + ": FWHM must be > 0");
    if (!(f->peakTransmission > 0 && f->peakTransmission <= 1))
      fail(std::string(name) + ": peak_transmission must lie in (0, 1]");
    if (!(f->leakage >= 0 && f->leakage < 1)) fail(std::string(name) + ": leakage must lie in [0, 1)");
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

/// Reads one TOML table, remembering which keys were used so leftovers (typos) are refused.
class Section {
public:
  Section(const toml::table* table, std::string path, std::string source)
      : table_(table), path_(std::move(path)), source_(std::move(source)) {}

  template <typename T>
  void read(std::string_view key, T& into) {
    used_.insert(std::string(key));
    if (!table_) return;
    const toml::node* node = table_->get(key);
    if (!node) return;
    if constexpr (std::is_same_v<T, std::string>) {
      if (!node->is_string()) fail(key, "must be a string");
      into = **node->as_string();
    } else if constexpr (std::is_same_v<T, std::filesystem::path>) {
      if (!node->is_string()) fail(key, "must be a string");
      into = std::filesystem::path(**node->as_string());
    } else if constexpr (std::is_integral_v<T>) {
      if (!node->is_integer()) fail(key, "must be an integer");
      into = static_cast<T>(**node->as_integer());
    } else {
      const auto v = node->value<double>();  // integers are accepted where reals are expected
      if (!v) fail(key, "must be a number");
      if (!std::isfinite(*v)) fail(key, "must be finite");
      into = *v;
    }
  }

  /// A spectrum as [[nm, value], …].
  void readSpectrum(std::string_view key, SampledSpectrum& into) {
    used_.insert(std::string(key));
    if (!table_) return;
    const toml::node* node = table_->get(key);
    if (!node) return;
    const toml::array* rows = node->as_array();
    if (!rows) fail(key, "must be an array of [nm, value] pairs");
    std::vector<double> nm, values;
    for (const toml::node& row : *rows) {
      const toml::array* pair = row.as_array();
      if (!pair || pair->size() != 2 || !(*pair)[0].value<double>() || !(*pair)[1].value<double>())
        fail(key, "must be an array of [nm, value] pairs");
      nm.push_back(*(*pair)[0].value<double>());
      values.push_back(*(*pair)[1].value<double>());
    }
    try {
      into = SampledSpectrum(std::move(nm), std::move(values));
    } catch (const std::exception& e) {
      fail(key, e.what());
    }
  }

  [[nodiscard]] Section child(std::string_view key) {
    used_.insert(std::string(key));
    const toml::table* sub = table_ ? table_->get_as<toml::table>(key) : nullptr;
    if (table_ && table_->get(key) && !sub) fail(key, "must be a table");
    return Section(sub, path_.empty() ? std::string(key) : path_ + "." + std::string(key), source_);
  }

  [[nodiscard]] const toml::array* array(std::string_view key) {
    used_.insert(std::string(key));
    if (!table_ || !table_->get(key)) return nullptr;
    const toml::array* a = table_->get_as<toml::array>(key);
    if (!a) fail(key, "must be an array");
    return a;
  }

  void refuseUnknownKeys() const {
    if (!table_) return;
    for (const auto& [key, node] : *table_)
      if (!used_.count(std::string(key.str())))
        fail(key.str(), "is not a known key here (a typo?)");
  }

  [[noreturn]] void fail(std::string_view key, const std::string& why) const {
    throw RigConfigError(source_ + ": " + (path_.empty() ? "" : path_ + ".") + std::string(key) +
                         ": " + why);
  }

  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] const std::string& path() const { return path_; }

private:
  const toml::table* table_;
  std::string path_;
  std::string source_;
  std::set<std::string> used_;
};

void readFilter(Section s, TunableFilterConfig& f) {
  s.read("min_nm", f.minNm);
  s.read("max_nm", f.maxNm);
  s.read("fwhm_at_min_nm", f.fwhmAtMinNm);
  s.read("fwhm_at_max_nm", f.fwhmAtMaxNm);
  s.read("peak_transmission", f.peakTransmission);
  s.read("leakage", f.leakage);
  s.read("settle_min_s", f.settleMinS);
  s.read("settle_max_s", f.settleMaxS);
  s.refuseUnknownKeys();
}

}  // namespace

SimRigConfig parseSimRigConfig(std::string_view text, std::string_view sourceName) {
  const std::string source(sourceName);
  toml::table root;
  try {
    root = toml::parse(text, sourceName);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << source << ":" << e.source().begin.line << ":" << e.source().begin.column << ": "
        << e.description();
    throw RigConfigError(msg.str());
  }
  SimRigConfig c = SimRigConfig::defaults();
  Section top(&root, "", source);

  Section g = top.child("geometry");
  double cameraDistanceMm = c.geometry.sphereCentreMm.z();
  g.read("sphere_radius_mm", c.geometry.sphereRadiusMm);
  g.read("camera_distance_mm", cameraDistanceMm);
  g.read("light_distance_mm", c.geometry.lightDistanceMm);
  g.read("light_elevation_deg", c.geometry.lightElevationDeg);
  g.read("focal_px", c.geometry.camera.focalPx);
  g.refuseUnknownKeys();
  c.geometry.sphereCentreMm.z() = cameraDistanceMm;

  Section cam = top.child("camera");
  cam.read("width_px", c.sensor.widthPx);
  cam.read("height_px", c.sensor.heightPx);
  cam.read("conversion_gain_dn_per_electron", c.sensor.conversionGainDnPerElectron);
  cam.read("read_noise_dn", c.sensor.readNoiseDn);
  cam.read("dark_current_e_per_s", c.sensor.darkCurrentEPerS);
  cam.read("full_well_electrons", c.sensor.fullWellElectrons);
  cam.read("black_level_dn", c.sensor.blackLevelDn);
  cam.read("readout_s", c.sensor.readoutS);
  cam.read("prnu_rms", c.sensor.prnuRms);
  cam.read("vignetting_at_corner", c.sensor.vignettingAtCorner);
  cam.readSpectrum("quantum_efficiency", c.sensor.quantumEfficiency);
  cam.refuseUnknownKeys();
  // The image is the sensor: intrinsics follow its size, and the focal length scales with the
  // width (unless given) so a reduced-resolution rig sees the same scene.
  {
    const double focalPx = c.geometry.camera.focalPx;
    const bool focalGiven = root["geometry"]["focal_px"].is_value();
    c.geometry.camera = c.geometry.camera.resizedTo(c.sensor.widthPx, c.sensor.heightPx);
    if (focalGiven) c.geometry.camera.focalPx = focalPx;
  }

  Section src = top.child("source");
  src.readSpectrum("xenon_spectrum", c.xenonSpectrum);
  src.read("electrons_per_s_per_unit", c.electronsPerSPerUnit);
  src.refuseUnknownKeys();

  readFilter(top.child("illumination_filter"), c.illuminationFilter);
  readFilter(top.child("detection_filter"), c.detectionFilter);

  if (const toml::array* leds = top.array("leds")) {
    c.leds.clear();
    for (std::size_t i = 0; i < leds->size(); ++i) {
      const toml::table* t = (*leds)[i].as_table();
      if (!t) top.fail("leds", "entries must be tables ([[leds]])");
      Section s(t, "leds[" + std::to_string(i) + "]", source);
      LedConfig led;
      s.read("slot", led.slot);
      s.read("peak_nm", led.peakNm);
      s.read("fwhm_nm", led.fwhmNm);
      s.read("relative_power", led.relativePower);
      s.refuseUnknownKeys();
      c.leds.push_back(led);
    }
  }

  Section tt = top.child("turntable");
  tt.read("min_deg", c.turntable.minDeg);
  tt.read("max_deg", c.turntable.maxDeg);
  tt.read("home_deg", c.turntable.homeDeg);
  tt.read("initial_deg", c.turntable.initialDeg);
  tt.read("max_speed_deg_per_s", c.turntable.maxSpeedDegS);
  tt.read("home_speed_deg_per_s", c.turntable.homeSpeedDegS);
  tt.read("home_accel_deg_per_s2", c.turntable.homeAccelDegS2);
  tt.refuseUnknownKeys();

  Section w = top.child("wheel");
  w.read("slots", c.wheel.slotCount);
  w.read("open_slot", c.wheel.openSlot);
  w.read("slot_move_s_fast", c.wheel.slotMoveSFast);
  w.read("slot_move_s_slow", c.wheel.slotMoveSSlow);
  w.refuseUnknownKeys();

  Section p = top.child("ports");
  p.read("modbus_tcp", c.ports.modbusTcp);
  p.read("illumination_filter_tcp", c.ports.illuminationFilterTcp);
  p.read("detection_filter_tcp", c.ports.detectionFilterTcp);
  p.read("wheel_tcp", c.ports.wheelTcp);
  p.read("camera_interface", c.ports.cameraInterface);
  p.read("pty_link_dir", c.ports.ptyLinkDir);
  p.refuseUnknownKeys();

  top.refuseUnknownKeys();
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
