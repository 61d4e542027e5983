// material_file.cpp — TOML material files: structure, spectra, field paths with lines, library.
#include "brrdf/sim/material_file.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include <toml++/toml.h>

#ifndef BRRDF_MATERIALS_DIR
#define BRRDF_MATERIALS_DIR "simulator/materials"
#endif

namespace brrdf::sim {

namespace {

std::string formatNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      const auto same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (same ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

/// What a spectrum field means physically, for its default extrapolation and range checks.
struct SpectrumKind {
  const char* what;     ///< "a reflectance", …
  double lo;
  double hi;
  bool holdOutside;     ///< a table holds its end values outside its range (else 0)
};
constexpr SpectrumKind kReflectance{"a reflectance", 0.0, 1.0, true};
constexpr SpectrumKind kAbsorption{"an absorbed fraction", 0.0, 1.0, false};
constexpr SpectrumKind kEmission{"an emission spectrum", 0.0, INFINITY, false};

/// One parse: the source name for messages, the line of every field path, the search path for
/// named components.
class Parser {
public:
  Parser(std::string source, std::filesystem::path libraryDir)
      : source_(std::move(source)), libraryDir_(std::move(libraryDir)) {}

  Material parseDocument(std::string_view text) {
    toml::table root;
    try {
      root = toml::parse(text, source_);
    } catch (const toml::parse_error& e) {
      const auto& begin = e.source().begin;
      throw MaterialError(source_ + ":" + std::to_string(begin.line) + ":" +
                              std::to_string(begin.column),
                          "TOML syntax", std::string(e.description()));
    }
    try {
      return parseRoot(root);
    } catch (const MaterialError& e) {
      // Physical checks know the field but not the line: add it from what the parse recorded.
      if (e.source() != source_) throw;
      throw MaterialError(located(e.field()), e.field(), e.reason(), e.value());
    }
  }

private:
  [[noreturn]] void fail(const std::string& path, const toml::node* node, const std::string& reason,
                         const std::string& value = {}) const {
    std::string where = source_;
    if (node && node->source().begin.line > 0)
      where += ":" + std::to_string(node->source().begin.line);
    throw MaterialError(where, path, reason, value);
  }

  std::string located(const std::string& field) const {
    std::string key = field;
    for (const std::string cut : {"(", " + "}) {
      const auto at = key.find(cut);
      if (at != std::string::npos) key.resize(at);
    }
    const auto it = lines_.find(key);
    return it == lines_.end() ? source_ : source_ + ":" + std::to_string(it->second);
  }

  void remember(const std::string& path, const toml::node& node) {
    if (node.source().begin.line > 0) lines_[path] = node.source().begin.line;
  }

  /// Rejects keys outside `allowed` (typos are the commonest error in hand-written files).
  void checkKeys(const toml::table& table, const std::string& prefix,
                 std::initializer_list<std::string_view> allowed) {
    for (const auto& [key, node] : table) {
      const std::string_view k = key.str();
      if (std::find(allowed.begin(), allowed.end(), k) != allowed.end()) continue;
      std::string suggestion;
      std::size_t best = 3;
      for (const std::string_view candidate : allowed) {
        const std::size_t d = editDistance(k, candidate);
        if (d < best) {
          best = d;
          suggestion = candidate;
        }
      }
      std::string reason = "unknown key";
      if (!suggestion.empty()) reason.append(" (did you mean '").append(suggestion).append("'?)");
      reason.append("; allowed here: ");
      bool first = true;
      for (const std::string_view candidate : allowed) {
        if (!first) reason.append(", ");
        reason.append(candidate);
        first = false;
      }
      fail(prefix + std::string(k), &node, reason);
    }
  }

  double number(const toml::node& node, const std::string& path) {
    remember(path, node);
    if (const auto v = node.value<double>(); v && node.is_number()) {
      if (!std::isfinite(*v)) fail(path, &node, "must be finite", formatNumber(*v));
      return *v;
    }
    fail(path, &node, "must be a number");
  }

  double requiredNumber(const toml::table& table, std::string_view key, const std::string& path) {
    const toml::node* node = table.get(key);
    if (!node) fail(path, &table, "missing (required)");
    return number(*node, path);
  }

  std::optional<double> optionalNumber(const toml::table& table, std::string_view key,
                                       const std::string& path) {
    const toml::node* node = table.get(key);
    if (!node) return std::nullopt;
    return number(*node, path);
  }

  std::string string(const toml::node& node, const std::string& path) {
    remember(path, node);
    if (const auto s = node.value<std::string>(); s && node.is_string()) return *s;
    fail(path, &node, "must be a string");
  }

  // ---- spectra -------------------------------------------------------------------------

  /// Any spectrum form, evaluated on materialGrid().
  SampledSpectrum spectrum(const toml::node& node, const std::string& path, const SpectrumKind& kind) {
    remember(path, node);
    const WavelengthGrid& grid = materialGrid();
    std::vector<double> values(grid.size(), 0.0);
    if (node.is_number()) {
      std::fill(values.begin(), values.end(), number(node, path));
    } else if (const toml::table* t = node.as_table()) {
      if (t->contains("table")) {
        checkKeys(*t, path + ".", {"table", "outside"});
        bool hold = kind.holdOutside;
        if (const toml::node* outside = t->get("outside")) {
          const std::string mode = string(*outside, path + ".outside");
          if (mode != "hold" && mode != "zero")
            fail(path + ".outside", outside, "must be \"hold\" or \"zero\"", "\"" + mode + "\"");
          hold = mode == "hold";
        }
        const toml::array* rows = t->get("table")->as_array();
        if (!rows) fail(path + ".table", t->get("table"), "must be a list of [nm, value] pairs");
        tabulated(*rows, path + ".table", kind, hold, values);
      } else {
        addShape(*t, path, values);
      }
    } else if (const toml::array* a = node.as_array()) {
      if (a->empty()) fail(path, &node, "an empty list is not a spectrum");
      if ((*a)[0].is_array()) {
        tabulated(*a, path, kind, kind.holdOutside, values);
      } else {
        for (std::size_t i = 0; i < a->size(); ++i) {
          const std::string p = path + "[" + std::to_string(i) + "]";
          const toml::table* shape = (*a)[i].as_table();
          if (!shape)
            fail(p, &(*a)[i], "a list of shapes must hold only shape tables { shape = … }");
          addShape(*shape, p, values);
        }
      }
    } else {
      fail(path, &node,
           "must be a number, a [[nm, value], …] table, a shape table { shape = … } or a list of "
           "shapes");
    }
    return SampledSpectrum::onGrid(grid, std::move(values));
  }

  void tabulated(const toml::array& rows, const std::string& path, const SpectrumKind& kind,
                 bool hold, std::vector<double>& values) {
    std::vector<double> nm;
    std::vector<double> v;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const std::string p = path + "[" + std::to_string(i) + "]";
      const toml::array* row = rows[i].as_array();
      if (!row || row->size() != 2 || !(*row)[0].is_number() || !(*row)[1].is_number())
        fail(p, &rows[i], "each row must be [wavelength in nm, value]");
      const double l = (*row)[0].value<double>().value_or(NAN);
      const double x = (*row)[1].value<double>().value_or(NAN);
      const std::string shown = "[" + formatNumber(l) + ", " + formatNumber(x) + "]";
      if (!std::isfinite(l) || !std::isfinite(x)) fail(p, &rows[i], "must be finite", shown);
      if (!nm.empty() && !(l > nm.back()))
        fail(p, &rows[i], "wavelengths must increase strictly down the table", shown);
      if (!(x >= kind.lo && x <= kind.hi))
        fail(p, &rows[i],
             std::string(kind.what) +
                 (std::isinf(kind.hi) ? " must be ≥ " + formatNumber(kind.lo)
                                      : " must lie in [" + formatNumber(kind.lo) + ", " +
                                            formatNumber(kind.hi) + "]"),
             shown);
      nm.push_back(l);
      v.push_back(x);
    }
    if (nm.size() < 2) fail(path, nullptr, "a table needs at least two rows");
    const SampledSpectrum s(nm, v);
    const WavelengthGrid& grid = materialGrid();
    for (std::size_t j = 0; j < grid.size(); ++j) {
      const double l = grid.at(j);
      if (l < nm.front()) values[j] += hold ? v.front() : 0.0;
      else if (l > nm.back()) values[j] += hold ? v.back() : 0.0;
      else values[j] += s(l);
    }
  }

  void addShape(const toml::table& t, const std::string& path, std::vector<double>& values) {
    const toml::node* shapeNode = t.get("shape");
    if (!shapeNode) fail(path + ".shape", &t, "missing: a shape table needs shape = \"gaussian\", "
                                              "\"logistic\" or \"constant\" (or use table = …)");
    const std::string shape = string(*shapeNode, path + ".shape");
    const WavelengthGrid& grid = materialGrid();
    if (shape == "gaussian") {
      checkKeys(t, path + ".", {"shape", "centreNm", "fwhmNm", "peak"});
      const double centre = requiredNumber(t, "centreNm", path + ".centreNm");
      const double fwhm = requiredNumber(t, "fwhmNm", path + ".fwhmNm");
      const double peak = requiredNumber(t, "peak", path + ".peak");
      if (!(fwhm > 0.0)) fail(path + ".fwhmNm", t.get("fwhmNm"), "must be > 0", formatNumber(fwhm));
      const double k = 4.0 * std::log(2.0) / (fwhm * fwhm);
      for (std::size_t j = 0; j < grid.size(); ++j) {
        const double d = grid.at(j) - centre;
        values[j] += peak * std::exp(-k * d * d);
      }
    } else if (shape == "logistic") {
      checkKeys(t, path + ".", {"shape", "midNm", "widthNm", "low", "high"});
      const double mid = requiredNumber(t, "midNm", path + ".midNm");
      const double width = requiredNumber(t, "widthNm", path + ".widthNm");
      const double low = requiredNumber(t, "low", path + ".low");
      const double high = requiredNumber(t, "high", path + ".high");
      if (!(width > 0.0))
        fail(path + ".widthNm", t.get("widthNm"),
             "must be > 0 (for a falling edge swap low and high)", formatNumber(width));
      for (std::size_t j = 0; j < grid.size(); ++j)
        values[j] += low + (high - low) / (1.0 + std::exp(-(grid.at(j) - mid) / width));
    } else if (shape == "constant") {
      checkKeys(t, path + ".", {"shape", "value"});
      const double value = requiredNumber(t, "value", path + ".value");
      for (double& v : values) v += value;
    } else {
      fail(path + ".shape", shapeNode, "unknown shape; use \"gaussian\", \"logistic\" or \"constant\"",
           "\"" + shape + "\"");
    }
  }

  // ---- structure -----------------------------------------------------------------------

  const toml::table& requiredTable(const toml::table& parent, std::string_view key,
                                   const std::string& path) {
    const toml::node* node = parent.get(key);
    if (!node) fail(path, &parent, "missing (required)");
    remember(path, *node);
    const toml::table* t = node->as_table();
    if (!t) fail(path, node, "must be a table");
    return *t;
  }

  /// body / fluorophores / coat of a component table (the root or an inline mix component).
  MaterialComponent component(const toml::table& t, const std::string& prefix, std::string name) {
    MaterialComponent c;
    c.name = std::move(name);
    if (const toml::node* n = t.get("name")) c.name = string(*n, prefix + "name");
    if (const toml::node* d = t.get("description")) c.description = string(*d, prefix + "description");

    const toml::table& body = requiredTable(t, "body", prefix + "body");
    checkKeys(body, prefix + "body.", {"reflectance"});
    const toml::node* reflectance = body.get("reflectance");
    if (!reflectance) fail(prefix + "body.reflectance", &body, "missing (required)");
    c.reflectance = spectrum(*reflectance, prefix + "body.reflectance", kReflectance);

    if (const toml::node* list = t.get("fluorophores")) {
      const toml::array* a = list->as_array();
      if (!a) fail(prefix + "fluorophores", list, "must be an array of tables ([[fluorophores]])");
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string p = prefix + "fluorophores[" + std::to_string(i) + "]";
        const toml::table* ft = (*a)[i].as_table();
        if (!ft) fail(p, &(*a)[i], "must be a table");
        remember(p, *ft);
        checkKeys(*ft, p + ".", {"name", "absorption", "emission", "quantumYield"});
        Fluorophore f;
        if (const toml::node* n = ft->get("name")) f.name = string(*n, p + ".name");
        const toml::node* absorption = ft->get("absorption");
        if (!absorption) fail(p + ".absorption", ft, "missing (required)");
        f.absorption = spectrum(*absorption, p + ".absorption", kAbsorption);
        const toml::node* emission = ft->get("emission");
        if (!emission) fail(p + ".emission", ft, "missing (required)");
        f.emission = spectrum(*emission, p + ".emission", kEmission);
        f.quantumYield = requiredNumber(*ft, "quantumYield", p + ".quantumYield");
        c.fluorophores.push_back(std::move(f));
      }
    }

    if (t.contains("coat")) {
      const toml::table& coat = requiredTable(t, "coat", prefix + "coat");
      checkKeys(coat, prefix + "coat.", {"roughness", "ior"});
      ClearCoat cc;
      cc.roughness = requiredNumber(coat, "roughness", prefix + "coat.roughness");
      cc.ior = requiredNumber(coat, "ior", prefix + "coat.ior");
      c.coat = cc;
    }
    validateComponent(c, source_, prefix);
    return c;
  }

  /// A mix component: a library name or an inline component table (no nested mix).
  MaterialComponent mixComponent(const toml::table& mix, std::string_view key) {
    const std::string path = "mix." + std::string(key);
    const toml::node* node = mix.get(key);
    if (!node) fail(path, &mix, "missing (required)");
    remember(path, *node);
    if (node->is_string()) {
      const std::string name = string(*node, path);
      std::filesystem::path file = libraryDir_ / (name + ".toml");
      if (!std::filesystem::exists(file)) file = defaultMaterialsDir() / (name + ".toml");
      if (!std::filesystem::exists(file))
        fail(path, node, "no material of that name next to this file or in the library",
             "\"" + name + "\"");
      Material m = loadMaterialFile(file);
      if (m.isMix()) fail(path, node, "a mix component cannot itself be a mix", "\"" + name + "\"");
      return m.component(0);
    }
    const toml::table* t = node->as_table();
    if (!t) fail(path, node, "must be a material name or an inline material table");
    checkKeys(*t, path + ".", {"name", "description", "body", "fluorophores", "coat"});
    return component(*t, path + ".", source_ + "/" + std::string(key));
  }

  Material parseRoot(const toml::table& root) {
    checkKeys(root, "", {"name", "description", "body", "fluorophores", "coat", "mix"});
    const std::string stem = std::filesystem::path(source_).stem().string();
    const toml::node* mixNode = root.get("mix");
    if (!mixNode) return build([&] { return Material(component(root, "", stem)); });

    const toml::table& mix = requiredTable(root, "mix", "mix");
    checkKeys(mix, "mix.",
              {"first", "second", "fraction", "grazingFraction", "exponent", "speckleSize"});
    MaterialComponent ground;
    if (mix.contains("first")) {
      for (const std::string_view own : {"body", "fluorophores", "coat"})
        if (root.contains(own))
          fail(std::string(own), root.get(own),
               "mix.first names the ground material; remove this key or mix.first");
      ground = mixComponent(mix, "first");
      ground.name = stem;
      ground.description.clear();
    } else {
      ground = component(root, "", stem);
    }
    if (const toml::node* n = root.get("name")) ground.name = string(*n, "name");
    if (const toml::node* d = root.get("description")) ground.description = string(*d, "description");
    MaterialComponent speckles = mixComponent(mix, "second");
    SpeckleMix m;
    m.fraction = requiredNumber(mix, "fraction", "mix.fraction");
    m.grazingFraction = requiredNumber(mix, "grazingFraction", "mix.grazingFraction");
    m.exponent = requiredNumber(mix, "exponent", "mix.exponent");
    if (const auto size = optionalNumber(mix, "speckleSize", "mix.speckleSize")) m.speckleSize = *size;
    validateMix(m, source_);
    return build([&] { return Material(std::move(ground), std::move(speckles), m); });
  }

  /// Material's own checks name the material, not the file: re-attribute them to this file.
  template <typename F>
  Material build(F&& make) {
    try {
      return make();
    } catch (const MaterialError& e) {
      if (e.source().rfind(source_, 0) == 0) throw;
      throw MaterialError(source_, e.field(), e.reason(), e.value());
    }
  }

  std::string source_;
  std::filesystem::path libraryDir_;
  std::map<std::string, std::uint32_t> lines_;
};

}  // namespace

std::filesystem::path defaultMaterialsDir() {
  if (const char* env = std::getenv("BRRDF_MATERIALS_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code error;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) {
    const std::filesystem::path installed = exe.parent_path().parent_path() / "share" / "brrdf" / "materials";
    if (std::filesystem::is_directory(installed, error)) return installed;
  }
  return BRRDF_MATERIALS_DIR;
}

Material parseMaterial(std::string_view toml, std::string_view sourceName,
                       const std::filesystem::path& libraryDir) {
  Parser parser{std::string(sourceName), libraryDir};
  return parser.parseDocument(toml);
}

Material loadMaterialFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MaterialError(path.string(), "(file)", "cannot be opened for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return parseMaterial(text.str(), path.string(), path.parent_path());
}

Material loadMaterial(std::string_view nameOrPath, const std::filesystem::path& libraryDir) {
  const std::string s(nameOrPath);
  const bool isPath = s.find('/') != std::string::npos ||
                      (s.size() > 5 && s.compare(s.size() - 5, 5, ".toml") == 0);
  if (isPath) return loadMaterialFile(s);
  const std::filesystem::path file = libraryDir / (s + ".toml");
  if (!std::filesystem::exists(file)) {
    std::string names;
    for (const std::string& n : listMaterials(libraryDir)) {
      if (!names.empty()) names.append(", ");
      names.append(n);
    }
    throw MaterialError(libraryDir.string(), "(material name)",
                        "no such material; available: " + (names.empty() ? "none" : names),
                        "\"" + s + "\"");
  }
  return loadMaterialFile(file);
}

std::vector<std::string> listMaterials(const std::filesystem::path& libraryDir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(libraryDir, ec))
    if (entry.is_regular_file() && entry.path().extension() == ".toml")
      names.push_back(entry.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace brrdf::sim
