// rig_config.cpp — the strict TOML reader of the rig config: known keys only, typed, named errors.
#include "brrdf/hal/rig_config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "brrdf/hal/strict_toml.hpp"

namespace brrdf::hal {
namespace {

using toml_reader::Table;

/// An array of [nm, value] rows, nm strictly ascending, values in [min, max].
void spectrum(Table& t, std::string_view key, SpectrumTable& into, double min, double max) {
  const auto rows = t.rows(key, toml_reader::RowRule{min, max, "", 2});
  if (!rows) return;
  into.clear();
  for (const toml_reader::Row& r : *rows) into.emplace_back(r.nm, r.value);
}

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
  RigConfig c;
  try {
    const toml::table root = toml_reader::parse(text, source);
    Table top(root, source);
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
      b.number("side_lobe_level", f->sideLobeLevel, 0, 0.2);
      b.number("side_lobe_offset_fwhm", f->sideLobeOffsetFwhm, 1, 20);
      b.refuseUnknownKeys();
      if (!(f->maxNm >= f->minNm)) b.fail("max_nm", "must not be below min_nm");
    }
    spectrum(sp, "source", c.spectral.source, 0, 1e9);
    spectrum(sp, "camera_qe", c.spectral.cameraQe, 0, 1);
    sp.refuseUnknownKeys();

    Table ct = top.child("calibration_target");
    ct.string("name", c.calibrationTarget.name);
    ct.number("reflectance", c.calibrationTarget.reflectance, 0.01, 1.2);
    spectrum(ct, "reflectance_spectrum", c.calibrationTarget.reflectanceSpectrum, 0.01, 1.2);
    ct.refuseUnknownKeys();
    top.refuseUnknownKeys();
  } catch (const toml_reader::Problem& p) {
    return Error{ErrorCode::kConfig, source, p.text()};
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
