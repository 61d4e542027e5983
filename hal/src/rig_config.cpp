// rig_config.cpp — the strict TOML reader of the rig config: known keys only, typed, named errors.
#include "brrdf/hal/rig_config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <toml++/toml.h>

namespace brrdf::hal {
namespace {

/// Thrown inside the parser only and turned into an Error at its boundary.
struct ConfigProblem {
  std::string message;
};

class Table {
public:
  Table(const toml::table* table, std::string path) : table_(table), path_(std::move(path)) {}

  void number(std::string_view key, double& into, double min, double max) {
    const toml::node* node = take(key);
    if (!node) return;
    const auto v = node->value<double>();
    if (!v || !std::isfinite(*v)) fail(key, "must be a number");
    if (*v < min || *v > max) fail(key, "= " + std::to_string(*v) + " must lie in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
    into = *v;
  }
  void integer(std::string_view key, int& into, int min, int max) {
    const toml::node* node = take(key);
    if (!node) return;
    if (!node->is_integer()) fail(key, "must be an integer");
    const auto v = **node->as_integer();
    if (v < min || v > max) fail(key, "= " + std::to_string(v) + " must lie in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
    into = static_cast<int>(v);
  }
  void string(std::string_view key, std::string& into) {
    const toml::node* node = take(key);
    if (!node) return;
    if (!node->is_string()) fail(key, "must be a string");
    into = **node->as_string();
    if (into.empty()) fail(key, "must not be empty");
  }
  /// An array of [nm, value] rows, nm strictly ascending, values in [min, max].
  void spectrum(std::string_view key, SpectrumTable& into, double min, double max) {
    const toml::node* node = take(key);
    if (!node) return;
    const toml::array* rows = node->as_array();
    if (!rows || rows->size() < 2) fail(key, "must be an array of at least two [nm, value] rows");
    into.clear();
    for (const toml::node& row : *rows) {
      const toml::array* pair = row.as_array();
      if (!pair || pair->size() != 2 || !(*pair)[0].value<double>() || !(*pair)[1].value<double>())
        fail(key, "must be an array of [nm, value] rows");
      const double nm = *(*pair)[0].value<double>(), v = *(*pair)[1].value<double>();
      if (!into.empty() && !(nm > into.back().first)) fail(key, "wavelengths must ascend (" + std::to_string(nm) + " nm after " + std::to_string(into.back().first) + ")");
      if (!(v >= min && v <= max)) fail(key, "value " + std::to_string(v) + " at " + std::to_string(nm) + " nm must lie in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
      into.emplace_back(nm, v);
    }
  }
  [[nodiscard]] bool has(std::string_view key) const { return table_ && table_->get(key); }
  [[nodiscard]] Table child(std::string_view key) {
    const toml::node* node = take(key);
    if (node && !node->is_table()) fail(key, "must be a table");
    return Table(node ? node->as_table() : nullptr, qualified(key));
  }
  [[nodiscard]] std::vector<Table> tables(std::string_view key) {
    std::vector<Table> out;
    const toml::node* node = take(key);
    if (!node) return out;
    const toml::array* array = node->as_array();
    if (!array) fail(key, "must be an array of tables ([[" + qualified(key) + "]])");
    for (std::size_t i = 0; i < array->size(); ++i) {
      const toml::table* t = (*array)[i].as_table();
      if (!t) fail(key, "must be an array of tables");
      out.emplace_back(t, qualified(key) + "[" + std::to_string(i) + "]");
    }
    return out;
  }
  void refuseUnknownKeys() const {
    if (!table_) return;
    for (const auto& [key, node] : *table_)
      if (!used_.count(std::string(key.str()))) fail(key.str(), "is not a known key (a typo?)");
  }
  [[noreturn]] void fail(std::string_view key, const std::string& why) const {
    throw ConfigProblem{qualified(key) + ": " + why};
  }

private:
  const toml::node* take(std::string_view key) {
    used_.insert(std::string(key));
    return table_ ? table_->get(key) : nullptr;
  }
  [[nodiscard]] std::string qualified(std::string_view key) const {
    return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
  }
  const toml::table* table_;
  std::string path_;
  std::set<std::string> used_;
};

constexpr double kNoLimit = 1e9;

}  // namespace

Result<int> RigConfig::slotForExcitation(double excitationNm, double filterMinNm) const {
  if (excitationNm >= filterMinNm - 1e-9) return ledWheel.openSlot;
  for (const LedSlot& led : ledWheel.leds)
    if (std::abs(led.nominalNm - excitationNm) <= 0.5) return led.slot;
  return Error{ErrorCode::kConfig, "rig config",
               "no LED on the wheel provides excitation at " + std::to_string(excitationNm) +
                   " nm (below the illumination filter's " + std::to_string(filterMinNm) + " nm)"};
}

Result<RigConfig> parseRigConfig(std::string_view text, std::string_view sourceName) {
  const std::string source(sourceName);
  toml::table root;
  try {
    root = toml::parse(text, sourceName);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << "line " << e.source().begin.line << ", column " << e.source().begin.column << ": " << e.description();
    return Error{ErrorCode::kConfig, source, msg.str()};
  }
  RigConfig c;
  try {
    Table top(&root, "");
    Table g = top.child("geometry");
    g.number("sphere_radius_mm", c.geometry.sphereRadiusMm, 1, 1000);
    g.number("camera_distance_mm", c.geometry.cameraDistanceMm, 10, 100000);
    g.number("focal_px", c.geometry.focalPx, 10, 1e6);
    g.number("light_distance_mm", c.geometry.lightDistanceMm, 10, 100000);
    g.number("light_elevation_deg", c.geometry.lightElevationDeg, -89, 89);
    g.integer("sensor_width_px", c.geometry.sensorWidthPx, 0, 100000);
    g.integer("sensor_height_px", c.geometry.sensorHeightPx, 0, 100000);
    g.number("principal_x_px", c.geometry.principalXPx, -1e5, 1e5);
    g.number("principal_y_px", c.geometry.principalYPx, -1e5, 1e5);
    g.number("sphere_tolerance_deg", c.geometry.sphereToleranceDeg, 0, 10);
    g.number("light_tolerance_deg", c.geometry.lightToleranceDeg, 0, 10);
    g.refuseUnknownKeys();
    if (!(c.geometry.cameraDistanceMm > c.geometry.sphereRadiusMm)) g.fail("camera_distance_mm", "must exceed the sphere radius");
    if (!(c.geometry.lightDistanceMm > c.geometry.sphereRadiusMm)) g.fail("light_distance_mm", "must exceed the sphere radius");

    Table t = top.child("turntable");
    t.string("uri", c.turntable.uri);
    t.number("speed_deg_per_s", c.turntable.speedDegPerS, 0.01, 360);
    t.number("accel_deg_per_s2", c.turntable.accelDegPerS2, 0.01, 3600);
    t.number("min_deg", c.turntable.minDeg, -360, 360);
    t.number("max_deg", c.turntable.maxDeg, -360, 360);
    t.number("move_timeout_s", c.turntable.moveTimeoutS, 0.1, 3600);
    t.number("angle_tolerance_deg", c.turntable.angleToleranceDeg, 0, 10);
    t.refuseUnknownKeys();
    if (!(c.turntable.maxDeg > c.turntable.minDeg)) t.fail("max_deg", "must exceed min_deg");

    for (auto [key, section] : {std::pair{"illumination_filter", &c.illuminationFilter},
                                std::pair{"detection_filter", &c.detectionFilter}}) {
      Table f = top.child(key);
      f.string("uri", section->uri);
      f.number("settle_timeout_s", section->settleTimeoutS, 0.01, 600);
      f.refuseUnknownKeys();
    }

    Table w = top.child("led_wheel");
    w.string("uri", c.ledWheel.uri);
    w.integer("open_slot", c.ledWheel.openSlot, 1, 12);
    w.number("move_timeout_s", c.ledWheel.moveTimeoutS, 0.1, 600);
    w.integer("dark_slot", c.ledWheel.darkSlot, 0, 12);
    if (c.ledWheel.darkSlot == c.ledWheel.openSlot) w.fail("dark_slot", "is the open slot");
    std::set<int> slots{c.ledWheel.openSlot};
    if (c.ledWheel.darkSlot != 0) slots.insert(c.ledWheel.darkSlot);
    for (Table& led : w.tables("leds")) {
      LedSlot s;
      led.integer("slot", s.slot, 1, 12);
      led.number("nominal_nm", s.nominalNm, 200, 1100);
      led.number("fwhm_nm", s.fwhmNm, 0.1, 200);
      led.number("relative_power", s.relativePower, 1e-6, 1e6);
      led.refuseUnknownKeys();
      if (s.slot == 0) led.fail("slot", "is required");
      if (s.nominalNm == 0.0) led.fail("nominal_nm", "is required");
      if (!slots.insert(s.slot).second) led.fail("slot", "= " + std::to_string(s.slot) + " is used twice (or is the open or the dark slot)");
      c.ledWheel.leds.push_back(s);
    }
    w.refuseUnknownKeys();

    Table cam = top.child("camera");
    cam.string("uri", c.camera.uri);
    cam.number("frame_timeout_s", c.camera.frameTimeoutS, 0.1, kNoLimit);
    cam.refuseUnknownKeys();

    c.spectral.given = top.has("spectral");
    Table sp = top.child("spectral");
    for (auto [key, f] : {std::pair{"illumination_filter", &c.spectral.illuminationFilter},
                          std::pair{"detection_filter", &c.spectral.detectionFilter}}) {
      Table b = sp.child(key);
      b.number("min_nm", f->minNm, 200, 1100);
      b.number("max_nm", f->maxNm, 200, 1100);
      b.number("fwhm_at_min_nm", f->fwhmAtMinNm, 0.1, 200);
      b.number("fwhm_at_max_nm", f->fwhmAtMaxNm, 0.1, 200);
      b.number("peak_transmission", f->peakTransmission, 1e-6, 1);
      b.number("leakage", f->leakage, 0, 0.5);
      b.refuseUnknownKeys();
      if (!(f->maxNm >= f->minNm)) b.fail("max_nm", "must not be below min_nm");
    }
    sp.spectrum("source", c.spectral.source, 0, 1e9);
    sp.spectrum("camera_qe", c.spectral.cameraQe, 0, 1);
    sp.refuseUnknownKeys();

    Table ct = top.child("calibration_target");
    ct.string("name", c.calibrationTarget.name);
    ct.number("reflectance", c.calibrationTarget.reflectance, 0.01, 1.2);
    ct.spectrum("reflectance_spectrum", c.calibrationTarget.reflectanceSpectrum, 0.01, 1.2);
    ct.refuseUnknownKeys();
    top.refuseUnknownKeys();
  } catch (const ConfigProblem& p) {
    return Error{ErrorCode::kConfig, source, p.message};
  }
  return c;
}

Result<RigConfig> loadRigConfig(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return Error{ErrorCode::kConfig, file.string(), "cannot open the rig config"};
  std::ostringstream text;
  text << in.rdbuf();
  return parseRigConfig(text.str(), file.string());
}

}  // namespace brrdf::hal
