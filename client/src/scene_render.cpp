// scene_render.cpp — illuminants and scenes from names and files, ground-truth tables, the
// representation choice and comparison sheets (scene_render.hpp).
#include "brrdf/client/scene_render.hpp"

#include "brrdf/client/output.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <toml++/toml.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/still_life.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/store/session_file.hpp"
#include "figure_set.hpp"
#include "png_image.hpp"

namespace brrdf::client {
namespace {

double parseNumber(const std::string& text, const std::string& what) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || !std::isfinite(v)) throw std::runtime_error(what + ": '" + text + "' is not a number");
  return v;
}

std::vector<std::string> split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string part; std::getline(in, part, c);) out.push_back(part);
  return out;
}


std::string bytesText(std::size_t b) {
  if (b >= 1000000) return formatFixed(static_cast<double>(b) / 1e6, 2) + " MB";
  return formatFixed(static_cast<double>(b) / 1e3, 1) + " kB";
}

}  // namespace

RowRunner threadedRows(unsigned threads) {
  return [threads](int rows, const std::function<void(int, int)>& render) {
    unsigned n = threads ? threads : std::max(1u, std::thread::hardware_concurrency());
    n = std::min<unsigned>(n, static_cast<unsigned>(rows));
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < n; ++t)
      pool.emplace_back(render, static_cast<int>(t * static_cast<unsigned>(rows) / n), static_cast<int>((t + 1) * static_cast<unsigned>(rows) / n));
    render(0, static_cast<int>(static_cast<unsigned>(rows) / n));
    for (std::thread& t : pool) t.join();
  };
}

SampledSpectrum readSpectrumFile(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("spectral file " + file.string() + " cannot be read");
  std::vector<double> nm, value;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    line.erase(std::remove_if(line.begin(), line.end(), [](char c) { return c == ' ' || c == '\t' || c == '\r'; }), line.end());
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line, ',');
    const std::string where = file.string() + " line " + std::to_string(number);
    if (cells.size() != 2) throw std::runtime_error(where + ": expected 'wavelength_nm,value', got '" + line + "'");
    if (nm.empty() && value.empty() && !std::isdigit(static_cast<unsigned char>(cells[0].front()))) continue;  // a header
    nm.push_back(parseNumber(cells[0], where + " wavelength"));
    value.push_back(parseNumber(cells[1], where + " value"));
    if (value.back() < 0) throw std::runtime_error(where + ": a spectral power of " + cells[1] + " is negative");
    if (nm.size() > 1 && !(nm.back() > nm[nm.size() - 2]))
      throw std::runtime_error(where + ": wavelengths must increase (" + cells[0] + " nm after " + formatFixed(nm[nm.size() - 2], 1) + " nm)");
  }
  if (nm.size() < 2) throw std::runtime_error("spectral file " + file.string() + " holds fewer than 2 samples");
  return SampledSpectrum(std::move(nm), std::move(value));
}

SampledSpectrum illuminantByName(const std::string& spec) {
  try {
    if (spec == "d65") return cieD65();
    if (spec == "a") return cieIlluminantA();
    if (spec == "f11") return cieIlluminantF11();
    if (spec == "e") return SampledSpectrum({300.0, 830.0}, {1.0, 1.0});
    if (spec == "white-led") return whiteLedIlluminant();
    if (spec == "uva") return uvaBlackLight();
    const std::vector<std::string> parts = split(spec, ':');
    if (parts.size() == 2 && parts[0] == "planck") return blackbodyIlluminant(parseNumber(parts[1], "planck temperature"));
    if (parts.size() == 3 && parts[0] == "led")
      return ledIlluminant(parseNumber(parts[1], "LED peak"), parseNumber(parts[2], "LED FWHM"));
    if (spec.rfind("file:", 0) == 0) return readSpectrumFile(spec.substr(5));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("illuminant '" + spec + "': " + e.what());
  }
  if (std::filesystem::exists(spec)) return readSpectrumFile(spec);
  throw std::runtime_error("illuminant '" + spec +
                           "': not one of d65, a, f11, e, white-led, uva, planck:KELVIN, led:PEAK:FWHM, nor a spectral file");
}

RenderScene builtinScene(const std::string& name, int sizePx) {
  RenderScene s;
  s.name = name;
  s.sizePx = sizePx;
  const auto single = [&](SampledSpectrum light) {
    s.illuminants = {std::move(light)};
    s.lights = {rigLight(30.0)};
  };
  if (name == "daylight") {
    // A D65 sky (a horizontal white under it: Y = 0.3) and a D65 sun at 40° from the camera.
    s.illuminants = {cieD65()};
    s.lights = skyEnvironment(400, 0, 0, 0.3, 0.2);
    s.lights.push_back(rigLight(40.0, 0, 1.0));
  } else if (name == "incandescent") {
    single(cieIlluminantA());
  } else if (name == "uva") {
    single(uvaBlackLight());
  } else if (name == "fluorescent") {
    single(cieIlluminantF11());
  } else if (name == "white-led") {
    single(whiteLedIlluminant());
  } else {
    throw std::runtime_error("scene '" + name + "': not a scene file nor one of daylight, incandescent, uva, fluorescent, white-led");
  }
  return s;
}

RenderScene readSceneFile(const std::filesystem::path& file) {
  toml::table t;
  try {
    t = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    throw std::runtime_error("scene file " + file.string() + ": " + std::string(e.description()));
  }
  const std::string where = "scene file " + file.string();
  // Every key known: a typo must not pass as a default.
  const auto known = [&](const toml::table& table, std::initializer_list<std::string_view> keys, const std::string& at) {
    for (const auto& [key, node] : table)
      if (std::find(keys.begin(), keys.end(), key.str()) == keys.end())
        throw std::runtime_error(where + ": unknown key '" + (at.empty() ? "" : at + ".") + std::string(key.str()) + "'");
  };
  known(t, {"name", "size_px", "illuminant", "light", "area_light", "environment"}, "");
  for (const char* list : {"illuminant", "light", "area_light"})
    if (const toml::array* a = t[list].as_array())
      for (std::size_t i = 0; i < a->size(); ++i)
        if (const toml::table* e = a->get(i)->as_table())
          known(*e,
                std::string(list) == "illuminant" ? std::initializer_list<std::string_view>{"name", "spectrum"}
                : std::string(list) == "light"    ? std::initializer_list<std::string_view>{"illuminant", "beta_deg", "direction", "scale"}
                                                  : std::initializer_list<std::string_view>{"illuminant", "position", "radius", "scale", "samples"},
                std::string(list) + "[" + std::to_string(i) + "]");
  if (const toml::table* env = t["environment"].as_table())
    known(*env, {"sky", "ground", "samples", "sky_scale", "ground_albedo"}, "environment");
  RenderScene s;
  s.name = t["name"].value_or(file.stem().string());
  s.sizePx = static_cast<int>(t["size_px"].value_or(int64_t{256}));
  if (s.sizePx < 8 || s.sizePx > 8192) throw std::runtime_error(where + ": size_px = " + std::to_string(s.sizePx) + " must lie in 8…8192");
  std::vector<std::string> names;
  if (const toml::array* list = t["illuminant"].as_array()) {
    for (std::size_t i = 0; i < list->size(); ++i) {
      const toml::table* entry = list->get(i)->as_table();
      const std::string key = "illuminant[" + std::to_string(i) + "]";
      if (!entry) throw std::runtime_error(where + ": " + key + " must be a table");
      const std::optional<std::string> name = (*entry)["name"].value<std::string>();
      const std::optional<std::string> spectrum = (*entry)["spectrum"].value<std::string>();
      if (!name || !spectrum) throw std::runtime_error(where + ": " + key + " needs name and spectrum");
      std::string spec = *spectrum;
      // A spectral file is relative to the scene file.
      if (!std::filesystem::exists(spec) && std::filesystem::exists(file.parent_path() / spec)) spec = (file.parent_path() / spec).string();
      try {
        s.illuminants.push_back(illuminantByName(spec));
      } catch (const std::exception& e) {
        throw std::runtime_error(where + ": " + key + ".spectrum: " + e.what());
      }
      names.push_back(*name);
    }
  }
  if (names.empty()) throw std::runtime_error(where + ": no [[illuminant]]");
  const auto indexOf = [&](const std::string& name, const std::string& key) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw std::runtime_error(where + ": " + key + " names illuminant '" + name + "', which is not defined");
    return static_cast<std::size_t>(it - names.begin());
  };
  if (const toml::array* list = t["light"].as_array()) {
    for (std::size_t i = 0; i < list->size(); ++i) {
      const toml::table* entry = list->get(i)->as_table();
      const std::string key = "light[" + std::to_string(i) + "]";
      if (!entry) throw std::runtime_error(where + ": " + key + " must be a table");
      const std::size_t illuminant = indexOf((*entry)["illuminant"].value_or(names.front()), key + ".illuminant");
      const double scale = (*entry)["scale"].value_or(1.0);
      if (!(scale >= 0)) throw std::runtime_error(where + ": " + key + ".scale must be ≥ 0");
      if (const std::optional<double> beta = (*entry)["beta_deg"].value<double>()) {
        s.lights.push_back(rigLight(*beta, illuminant, scale));
      } else if (const toml::array* d = (*entry)["direction"].as_array(); d && d->size() == 3) {
        Eigen::Vector3d v(d->get(0)->value_or(0.0), d->get(1)->value_or(0.0), d->get(2)->value_or(0.0));
        if (!(v.norm() > 0)) throw std::runtime_error(where + ": " + key + ".direction must not be 0");
        s.lights.push_back({v.normalized(), illuminant, scale});
      } else {
        throw std::runtime_error(where + ": " + key + " needs beta_deg or direction = [x, y, z]");
      }
    }
  }
  if (const toml::array* list = t["area_light"].as_array()) {
    for (std::size_t i = 0; i < list->size(); ++i) {
      const toml::table* entry = list->get(i)->as_table();
      const std::string key = "area_light[" + std::to_string(i) + "]";
      if (!entry) throw std::runtime_error(where + ": " + key + " must be a table");
      AreaLight a;
      a.illuminant = indexOf((*entry)["illuminant"].value_or(names.front()), key + ".illuminant");
      const toml::array* position = (*entry)["position"].as_array();
      if (!position || position->size() != 3) throw std::runtime_error(where + ": " + key + " needs position = [x, y, z] (world, +y up)");
      a.centre = {position->get(0)->value_or(0.0), position->get(1)->value_or(0.0), position->get(2)->value_or(0.0)};
      a.radius = (*entry)["radius"].value_or(0.75);
      a.scale = (*entry)["scale"].value_or(1.0);
      a.samples = static_cast<int>((*entry)["samples"].value_or(int64_t{24}));
      if (!(a.centre.norm() > 1e-9)) throw std::runtime_error(where + ": " + key + ".position must not be the origin");
      if (!(a.radius >= 0)) throw std::runtime_error(where + ": " + key + ".radius must be ≥ 0");
      if (!(a.scale >= 0)) throw std::runtime_error(where + ": " + key + ".scale must be ≥ 0");
      if (a.samples < 1 || a.samples > 4096) throw std::runtime_error(where + ": " + key + ".samples must lie in 1…4096");
      s.areaLights.push_back(a);
    }
  }
  if (const toml::table* env = t["environment"].as_table()) {
    const std::size_t sky = indexOf((*env)["sky"].value_or(names.front()), "environment.sky");
    const std::size_t ground = indexOf((*env)["ground"].value_or((*env)["sky"].value_or(names.front())), "environment.ground");
    const auto samples = static_cast<std::size_t>((*env)["samples"].value_or(int64_t{128}));
    if (samples < 8 || samples > 100000) throw std::runtime_error(where + ": environment.samples must lie in 8…100000");
    for (DirectionalLight& l : skyEnvironment(samples, sky, ground, (*env)["sky_scale"].value_or(1.0), (*env)["ground_albedo"].value_or(0.2)))
      s.lights.push_back(l);
  }
  if (s.lights.empty() && s.areaLights.empty()) throw std::runtime_error(where + ": no [[light]], [[area_light]] or [environment]");
  return s;
}

RenderScene sceneByName(const std::string& nameOrFile, int sizePx) {
  if (std::filesystem::exists(nameOrFile)) return readSceneFile(nameOrFile);
  return builtinScene(nameOrFile, sizePx);
}

TableData materialTruthTable(const std::string& nameOrFile, int resolution) {
  sim::Material material = [&] {
    try {
      return sim::loadMaterial(nameOrFile);
    } catch (const std::exception& e) {
      throw std::runtime_error("material '" + nameOrFile + "': " + e.what());
    }
  }();
  const PairSet pairs;
  // Box bands of the grid step: the table's own units (docs/calibration.md "Units").
  const auto box = [](double centreNm, double widthNm) {
    return SampledSpectrum({centreNm - 0.5 * widthNm - 0.5, centreNm - 0.5 * widthNm + 0.5, centreNm + 0.5 * widthNm - 0.5,
                            centreNm + 0.5 * widthNm + 0.5},
                           {0.0, 1.0, 1.0, 0.0});
  };
  BandSet bands;
  for (double nm : pairs.excitationGrid().wavelengthsNm()) bands.illumination.push_back(box(nm, pairs.excitationGrid().stepNm()));
  for (double nm : pairs.emissionGrid().wavelengthsNm()) bands.detection.push_back(box(nm, pairs.emissionGrid().stepNm()));
  const sim::GroundTruth truth(std::move(material), pairs, bands, sim::TruthCrosstalk::kCrosstalkRemoved);
  const BinnedTable table = truth.table(AngularBinning(resolution));
  TableData t;
  t.resolution = resolution;
  for (std::size_t p = 0; p < pairs.size(); ++p) t.means.push_back(table.means(p));
  t.hasData.resize(table.binCount());
  for (std::size_t b = 0; b < table.binCount(); ++b) t.hasData[b] = table.state(0, b) != BinState::kEmpty;
  return t;
}

std::optional<WavelengthGrid> uniformGridThrough(std::vector<double> wavelengthsNm) {
  const std::vector<double> nm = detail::distinct(std::move(wavelengthsNm));
  if (nm.empty()) return std::nullopt;
  if (nm.size() == 1) return WavelengthGrid(nm.front(), nm.front(), 20.0);
  const double step = nm[1] - nm[0];
  for (std::size_t i = 2; i < nm.size(); ++i)
    if (std::abs(nm[i] - nm[i - 1] - step) > 1e-6) return std::nullopt;
  return WavelengthGrid(nm.front(), nm.back(), step);
}

SessionTable sessionTable(const store::SessionMetadata& m, std::span<const store::TableSlab> slabs, bool includeFilled) {
  if (m.excitationNm.empty() || m.emissionNm.size() != m.excitationNm.size()) throw std::runtime_error("it has no wavelength pairs (/pairs is empty)");
  if (slabs.size() != m.excitationNm.size())
    throw std::runtime_error("/table has " + std::to_string(slabs.size()) + " slabs for " + std::to_string(m.excitationNm.size()) + " pairs");
  const std::optional<WavelengthGrid> ex = uniformGridThrough(m.excitationNm), em = uniformGridThrough(m.emissionNm);
  if (!ex || !em) throw std::runtime_error("its wavelengths lie on no uniform grid: the renderer's bands are the grid steps");
  SessionTable out{PairSet(*ex, *em), TableData{}, m.anglesDeg};
  TableData& t = out.table;
  t.resolution = static_cast<int>(m.tableResolution);
  const std::size_t bins = AngularBinning(t.resolution).binCount();
  t.hasData.assign(bins, 0);
  t.means.assign(out.pairs.size(), {});
  std::size_t entries = 0;
  for (std::size_t p = 0; p < m.excitationNm.size(); ++p) {
    const std::optional<std::size_t> at = out.pairs.indexOf(m.excitationNm[p], m.emissionNm[p]);
    if (!at) throw std::runtime_error("pair " + std::to_string(p) + " (" + formatFixed(m.excitationNm[p], 1) + "/" + formatFixed(m.emissionNm[p], 1) + " nm) has λo < λi");
    const store::TableSlab& slab = slabs[p];
    if (slab.mean.size() != bins || slab.state.size() != bins)
      throw std::runtime_error("/table slab of pair " + std::to_string(p) + " has " + std::to_string(slab.mean.size()) + " bins, expected " +
                               std::to_string(bins));
    std::vector<float>& mean = t.means[*at];
    mean = slab.mean;
    for (std::size_t b = 0; b < bins; ++b) {
      const bool has = slab.state[b] != 0 && (includeFilled || slab.state[b] != 2) && std::isfinite(slab.mean[b]);
      if (!has) mean[b] = 0.0f;
      t.hasData[b] |= has ? 1 : 0;
      entries += has ? 1 : 0;
    }
  }
  if (entries == 0) throw std::runtime_error("it has no measured bins yet: is the capture still at its first step?");
  return out;
}

SessionTable sessionTable(const std::filesystem::path& file, bool includeFilled) {
  try {
    store::SessionReader reader = store::SessionReader::open(file);
    const store::SessionMetadata& m = reader.summary().metadata;
    std::vector<store::TableSlab> slabs;
    for (std::size_t p = 0; p < m.excitationNm.size(); ++p) slabs.push_back(reader.tableSlab(p));
    return sessionTable(m, slabs, includeFilled);
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

double middleAngleDeg(const SessionTable& session) {
  const std::vector<double> angles = detail::distinct(session.anglesDeg);
  return angles.empty() ? 40.0 : angles[angles.size() / 2];
}

SphereImage rigSphere(const SessionTable& session, const SampledSpectrum& illuminant, double betaDeg, int sizePx) {
  const std::vector<XyzTable> tables{xyzTableOf(session.pairs, session.table, nullptr, pairWeights(session.pairs, illuminant))};
  const std::vector<DirectionalLight> light{rigLight(betaDeg)};
  return brrdf::renderSphere(tables, light, sizePx, threadedRows());
}

namespace {

/// XYZ × exposure as an 8-bit sRGB pixel (negative and non-finite channels black, clipped at 1).
detail::Rgb srgb8(const Eigen::Vector3f& xyz, double exposure) {
  const Eigen::Vector3d rgb = xyzToLinearSrgb(xyz.cast<double>() * exposure);
  detail::Rgb px{};
  for (int k = 0; k < 3; ++k) px[static_cast<std::size_t>(k)] = encodeSrgb8(std::isfinite(rgb[k]) ? std::max(0.0, rgb[k]) : 0.0);
  return px;
}

/// One sphere drawn into `out` at (x0, y0): see writeSpherePng.
void drawSphere(detail::RgbImage& out, int x0, int y0, const SphereImage& img, double exposure) {
  for (int y = 0; y < img.sizePx; ++y)
    for (int x = 0; x < img.sizePx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * img.sizePx + x);
      if (!img.onSphere[i]) continue;
      detail::Rgb px = srgb8(img.xyz[i], exposure);
      if (img.coverage[i] < 0.5f && ((x / 4 + y / 4) % 2 == 0)) px = {255, 0, 255};  // no data near: said so
      out.set(x0 + x, y0 + y, px);
    }
}

}  // namespace

SpectralPlanes renderSpectralPlanes(const PairSet& pairs, const TableData& table, const SampledSpectrum& illuminant,
                                    std::span<const DirectionalLight> lights, int sizePx) {
  const PairWeights w = pairWeights(pairs, illuminant);
  const double meanE = w.excitation.size() > 0 ? w.excitation.mean() : 0.0;
  if (!(meanE > 0)) throw std::runtime_error("spectral channels: the illuminant has no power in the excitation bands");
  const WavelengthGrid& ex = pairs.excitationGrid();
  const WavelengthGrid& em = pairs.emissionGrid();
  SpectralPlanes out;
  out.wavelengthsNm = em.wavelengthsNm();
  const std::size_t bands = em.size(), pixels = static_cast<std::size_t>(sizePx) * static_cast<std::size_t>(sizePx);
  for (std::size_t first = 0; first < bands; first += 3) {
    // Three emission bands at a time through the renderer: row k picks band first + k.
    Eigen::Matrix3Xd weights = Eigen::Matrix3Xd::Zero(3, static_cast<Eigen::Index>(pairs.size()));
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const std::size_t o = *em.indexOf(pairs[p].emissionNm), i = *ex.indexOf(pairs[p].excitationNm);
      if (o >= first && o < first + 3)
        weights(static_cast<Eigen::Index>(o - first), static_cast<Eigen::Index>(p)) = std::numbers::pi * w.excitation[static_cast<Eigen::Index>(i)] / meanE;
    }
    const std::vector<XyzTable> tables{XyzTable(weights, table.means, table.hasData, table.resolution)};
    const SphereImage img = brrdf::renderSphere(tables, lights, sizePx, threadedRows());
    for (std::size_t k = 0; k < 3 && first + k < bands; ++k) {
      std::vector<float> plane(pixels);
      for (std::size_t px = 0; px < pixels; ++px) plane[px] = img.xyz[px][static_cast<Eigen::Index>(k)];
      out.planes.push_back(std::move(plane));
    }
  }
  return out;
}

namespace {

/// "S0.550nm", "S0.552,5nm": Fichet et al.'s emissive channel name (a comma for the decimal point).
std::string spectralChannelName(double nm) {
  std::string v = formatFixed(nm, 3);
  while (!v.empty() && v.back() == '0') v.pop_back();
  if (!v.empty() && v.back() == '.') v.pop_back();
  std::replace(v.begin(), v.end(), '.', ',');
  return "S0." + v + "nm";
}

}  // namespace

void writeSphereExr(const SphereImage& image, const std::filesystem::path& file, const SpectralPlanes* spectral) {
  const int n = image.sizePx;
  const auto pixels = static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  std::vector<std::string> names{"X", "Y", "Z", "R", "G", "B", "coverage"};
  std::vector<std::vector<float>> planes(7, std::vector<float>(pixels, 0.0f));
  for (std::size_t i = 0; i < pixels; ++i) {
    const Eigen::Vector3f& xyz = image.xyz[i];
    const Eigen::Vector3d rgb = xyzToLinearSrgb(xyz.cast<double>());
    for (int c = 0; c < 3; ++c) planes[c][i] = xyz[c], planes[3 + c][i] = static_cast<float>(rgb[c]);
    planes[6][i] = image.onSphere[i] ? image.coverage[i] : 0.0f;
  }
  if (spectral) {
    if (spectral->planes.size() != spectral->wavelengthsNm.size())
      throw std::runtime_error("cannot write " + file.string() + ": spectral planes and wavelengths differ in number");
    for (std::size_t k = 0; k < spectral->planes.size(); ++k) {
      if (spectral->planes[k].size() != pixels)
        throw std::runtime_error("cannot write " + file.string() + ": a spectral plane is not the sphere's size");
      names.push_back(spectralChannelName(spectral->wavelengthsNm[k]));
      planes.push_back(spectral->planes[k]);
    }
  }
  try {
    Imf::Header header(n, n);
    if (spectral) header.insert("spectralLayoutVersion", Imf::StringAttribute("1.0"));
    Imf::FrameBuffer frame;
    for (std::size_t c = 0; c < names.size(); ++c) {
      header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
      frame.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(planes[c].data()), sizeof(float),
                                        sizeof(float) * static_cast<std::size_t>(n)));
    }
    Imf::OutputFile out(file.string().c_str(), header);
    out.setFrameBuffer(frame);
    out.writePixels(n);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot write " + file.string() + ": " + e.what());
  }
}

void writeSpherePng(const SphereImage& image, double exposure, const std::filesystem::path& file) {
  detail::RgbImage out(image.sizePx, image.sizePx);
  drawSphere(out, 0, 0, image, exposure);
  detail::writePng(file, out);
}

StillLifeResult writeStillLife(const PairSet& pairs, const TableData& table, const std::vector<Representation>& candidates,
                               const std::vector<std::string>& shown, const RenderScene& scene, int widthPx,
                               const std::filesystem::path& png) {
  if (shown.empty()) throw std::runtime_error("a still life needs at least one representation to show");
  std::vector<PairWeights> weights;
  std::vector<Eigen::Vector3d> whites;
  for (const SampledSpectrum& il : scene.illuminants) {
    weights.push_back(pairWeights(pairs, il));
    whites.push_back(weights.back().whiteXyz);
  }
  std::vector<std::vector<XyzTable>> materials;
  for (const std::string& name : shown) {
    const auto it = std::find_if(candidates.begin(), candidates.end(), [&](const Representation& r) { return r.name() == name; });
    if (it == candidates.end() && name != "bispectral")
      throw std::runtime_error("still life: no representation '" + name + "' among the candidates");
    std::vector<XyzTable> tables;
    for (const PairWeights& w : weights) tables.push_back(xyzTableOf(pairs, table, it != candidates.end() ? &*it : nullptr, w));
    materials.push_back(std::move(tables));
  }
  StillLife life = sphereRow(shown.size(), widthPx);
  // The rig's lights lie in the turntable plane, level with a lone sphere: on the ground they would
  // graze it and throw each sphere's shadow onto its neighbour. Raised 35° (same azimuth), they light
  // the ground and cast the shadows onto it. Lights above or below the plane (an environment) stay.
  constexpr double kRaise = 35.0 * std::numbers::pi / 180.0;
  for (DirectionalLight l : scene.lights) {
    if (std::abs(l.towardsLight.y()) < 1e-9)
      l.towardsLight = (std::cos(kRaise) * l.towardsLight + std::sin(kRaise) * Eigen::Vector3d::UnitY()).normalized();
    life.lights.push_back(l);
  }
  life.areaLights = scene.areaLights;
  const StillLifeImage image = renderStillLife(life, materials, whites, threadedRows());
  const double exposure = stillLifeExposure(image);
  detail::RgbImage out(image.widthPx, image.heightPx, {0, 0, 0});
  StillLifeResult result{png, shown, image.widthPx, image.heightPx, 0, std::vector<double>(shown.size(), 0.0)};
  std::vector<std::size_t> spherePixels(shown.size(), 0);
  for (int y = 0; y < image.heightPx; ++y)
    for (int x = 0; x < image.widthPx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(image.widthPx) + static_cast<std::size_t>(x);
      if (image.object[i] == 0) {
        out.set(x, y, {38, 40, 46});  // no sky drawn: a neutral backdrop
        continue;
      }
      if (image.object[i] >= 2) {
        const std::size_t k = image.object[i] - 2u;
        result.meanY[k] += static_cast<double>(image.xyz[i].y());
        ++spherePixels[k];
      }
      const bool uncovered = image.object[i] >= 2 && image.coverage[i] < 0.5f;
      result.uncoveredPixels += uncovered;
      out.set(x, y, uncovered && ((x / 4 + y / 4) % 2 == 0) ? detail::Rgb{255, 0, 255} : srgb8(image.xyz[i], exposure));
    }
  for (std::size_t k = 0; k < shown.size(); ++k)
    if (spherePixels[k] > 0) result.meanY[k] /= static_cast<double>(spherePixels[k]);
  detail::writePng(png, out);
  return result;
}


std::vector<Representation> candidateRepresentations(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed,
                                                     std::size_t maxTerms) {
  std::vector<Representation> out{rgbRepresentation(pairs, table, assumed), rgbXrgbRepresentation(pairs, table, assumed),
                                  spectralRepresentation(pairs, table, assumed)};
  // n terms of P pairs: n < P (at P the model is the table itself, the bispectral candidate).
  const std::size_t terms = std::min(maxTerms, pairs.size() > 1 ? pairs.size() - 1 : std::size_t{0});
  for (std::size_t n = 1; n <= terms; ++n) out.push_back(pcaRepresentation(pairs, table, n));
  for (std::size_t n = 1; n <= terms; ++n) out.push_back(separableRepresentation(pairs, table, n));
  out.push_back(bispectralRepresentation(pairs, table));
  return out;
}

std::string papersChoice(const RepresentationChoice& choice) {
  const RepresentationScore* best = nullptr;
  for (const RepresentationScore& s : choice.scores)
    if ((s.name == "RGB" || s.name == "RGB×RGB" || s.name == "spectral") && s.withinTolerance && (!best || s.bytes < best->bytes)) best = &s;
  return best ? best->name : "bispectral";
}

SheetResult writeComparisonSheet(const PairSet& pairs, const TableData& table, const std::vector<Representation>& candidates,
                                 const std::string& title, const std::vector<RenderScene>& scenes,
                                 const std::filesystem::path& prefix, const DeltaETolerance& tolerance) {
  if (scenes.empty()) throw std::runtime_error("a comparison sheet needs at least one scene");
  // The sheet's columns: the paper's comparison (Fig. 14) and the choice.
  const std::vector<std::string> shown{"bispectral", "RGB×RGB", "spectral", "RGB"};
  const int tile = scenes.front().sizePx;
  const int columns = static_cast<int>(shown.size()) + 1;
  detail::RgbImage sheet(columns * tile, static_cast<int>(scenes.size()) * 2 * tile + tile / 8, {24, 24, 24});
  SheetResult result;
  std::ostringstream md;
  md << "# " << title << "\n\n"
     << "Each scene: a row of spheres — bispectral | RGB×RGB | spectral | RGB | the representation the scene chose — exposed "
        "alike (the bispectral one's 99th-percentile brightest sRGB channel at display white), and under it the CIEDE2000 map of each "
        "against the bispectral one (colour bar at the bottom: ΔE00 0 → 10, clipped). The reduced ones fold the "
        "fluorescence in under D65. Tolerance: mean ≤ "
     << tolerance.mean << ", 99th percentile ≤ " << tolerance.p99 << ".\n\n![" << title << "](" << prefix.filename().string()
     << ".png)\n\n";
  for (std::size_t row = 0; row < scenes.size(); ++row) {
    const RenderScene& scene = scenes[row];
    if (scene.sizePx != tile) throw std::runtime_error("the scenes of one sheet must share one size");
    std::vector<SphereImage> images;
    const RepresentationChoice choice = chooseRepresentation(pairs, table, candidates, scene, tolerance, &images, threadedRows());
    result.sceneNames.push_back(scene.name);
    result.choices.push_back(choice);
    const double exposure = displayExposure(images.front());
    const auto imageOf = [&](const std::string& name) -> const SphereImage* {
      for (std::size_t k = 0; k < candidates.size(); ++k)
        if (choice.scores[k].name == name) return &images[1 + k];
      return &images.front();  // the bispectral table itself
    };
    std::vector<std::string> names = shown;
    names.push_back(choice.chosen < candidates.size() ? choice.scores[choice.chosen].name : "bispectral");
    for (int c = 0; c < columns; ++c) {
      const SphereImage* img = imageOf(names[static_cast<std::size_t>(c)]);
      const ImageDifference d = deltaE00(images.front(), *img);
      drawSphere(sheet, c * tile, static_cast<int>(row) * 2 * tile, *img, exposure);
      for (int y = 0; y < tile; ++y)
        for (int x = 0; x < tile; ++x) {
          const float e = d.perPixel[static_cast<std::size_t>(y * tile + x)];
          if (std::isfinite(e)) sheet.set(c * tile + x, static_cast<int>(row) * 2 * tile + tile + y, detail::sequentialColour(std::min(1.0, double{e} / 10.0)));
        }
    }
    md << "## " << scene.name << "\n\nchosen: **" << choice.chosenName << "**; among the paper's four (RGB, RGB×RGB, spectral, bispectral): **"
       << papersChoice(choice) << "**\n\n| representation | bytes | mean ΔE00 | 99th pct | max | within |\n|---|---|---|---|---|---|\n";
    for (const RepresentationScore& s : choice.scores)
      md << "| " << s.name << " | " << bytesText(s.bytes) << " | " << formatFixed(s.meanDeltaE, 3) << " | " << formatFixed(s.p99DeltaE, 3) << " | "
         << formatFixed(s.maxDeltaE, 3) << " | " << (s.withinTolerance ? "yes" : "no") << " |\n";
    md << "\n";
  }
  for (int x = 0; x < sheet.width; ++x)  // the colour bar: ΔE00 0 → 10
    for (int y = sheet.height - tile / 8; y < sheet.height; ++y) sheet.set(x, y, detail::sequentialColour(static_cast<double>(x) / (sheet.width - 1)));
  std::filesystem::create_directories(prefix.parent_path().empty() ? "." : prefix.parent_path());
  result.png = prefix;
  result.png += ".png";
  result.markdown = prefix;
  result.markdown += ".md";
  detail::writePng(result.png, sheet);
  // The paper's comparison extended, as a chart: every candidate's size against its error.
  const std::string chartName = prefix.filename().string() + "-chart";
  md << "## Size against error\n\n![size against mean ΔE00](" << chartName << ".png) (also [PDF](" << chartName << ".pdf), [SVG]("
     << chartName << ".svg))\n";
  std::ofstream(result.markdown) << md.str();
  report_detail::FigureSet chart(prefix.parent_path().empty() ? "." : prefix.parent_path(), chartName + ".json");
  chart.add(chartName, "scatter", title + ": size against rendering error",
            report_detail::choiceScatterFields(result.sceneNames, result.choices, tolerance.mean), "");
  chart.write();
  (void)chart.draw();
  result.chart = prefix;
  result.chart += "-chart.png";
  return result;
}

}  // namespace brrdf::client
