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

#include "brrdf/core/error.hpp"
#include "brrdf/hal/strict_toml.hpp"

#ifndef BRRDF_MATERIALS_DIR
#define BRRDF_MATERIALS_DIR "simulator/materials"
#endif

namespace brrdf::sim {

namespace {

using toml_reader::formatNumber;
using Need = toml_reader::Table::Need;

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

/// A named mix component's file is itself a mix (refused where it is named, before anything it
/// names is loaded: a file naming itself must not recurse).
struct NestedMix {};

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MaterialError(path.string(), "(file)", "cannot be opened for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// A problem of the strict reader in a material file's words: "file:line: key = value: reason",
/// an unknown key with its nearest known key and all the keys allowed there.
MaterialError materialError(const toml_reader::Problem& p) {
  using Kind = toml_reader::Problem::Kind;
  if (p.kind == Kind::kSyntax)
    return MaterialError(p.source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column), "TOML syntax", p.reason);
  const std::string where = p.line > 0 ? p.source + ":" + std::to_string(p.line) : p.source;
  if (p.kind != Kind::kUnknownKey) return MaterialError(where, p.path(), p.reason, p.value);
  std::string reason = "unknown key";
  if (!p.suggestion.empty()) reason.append(" (did you mean '").append(p.suggestion).append("'?)");
  reason.append("; allowed here: ");
  for (std::size_t i = 0; i < p.known.size(); ++i) reason.append(i ? ", " : "").append(p.known[i]);
  return MaterialError(where, p.key, reason);
}

/// One parse: the source name for messages, the line of every field path, the search path for
/// named components.
class Parser {
public:
  Parser(std::string source, std::filesystem::path libraryDir, bool componentOnly = false)
      : source_(std::move(source)), libraryDir_(std::move(libraryDir)), componentOnly_(componentOnly) {}

  Material parseDocument(std::string_view text) {
    try {
      const toml::table root = toml_reader::parse(text, source_);
      return parseRoot(root);
    } catch (const toml_reader::Problem& p) {
      throw materialError(p);
    } catch (const MaterialError& e) {
      // Physical checks know the field but not the line: add it from what the parse recorded.
      if (e.source() != source_) throw;
      throw MaterialError(located(e.field()), e.field(), e.reason(), e.value());
    } catch (const InvalidInput& e) {
      // The model's own checks (spectra, geometry) speak for the whole material.
      throw MaterialError(source_, "(material)", e.what());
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

  /// `key` of `t`, a finite number, remembered for the physical checks' messages.
  double number(toml_reader::Table& t, std::string_view key) {
    const toml::node* node = t.node(key, Need::kRequired);
    remember(t.qualified(key), *node);
    return t.numberAt(*node, t.qualified(key));
  }

  /// `key` of `t` into `into` if given.
  void optionalString(toml_reader::Table& t, std::string_view key, std::string& into) {
    if (const toml::node* node = t.node(key)) {
      remember(t.qualified(key), *node);
      into = t.stringAt(*node, t.qualified(key));
    }
  }

  // ---- spectra -------------------------------------------------------------------------

  /// Any spectrum form, evaluated on materialGrid().
  SampledSpectrum spectrum(const toml::node& node, const std::string& path, const SpectrumKind& kind) {
    remember(path, node);
    const toml_reader::Table at(nullptr, path, source_);
    const toml_reader::RowRule rule{kind.lo, kind.hi, kind.what, 2};
    const WavelengthGrid& grid = materialGrid();
    std::vector<double> values(grid.size(), 0.0);
    if (node.is_number()) {
      std::fill(values.begin(), values.end(), at.numberAt(node, path));
    } else if (const toml::table* t = node.as_table()) {
      toml_reader::Table table(t, path, source_);
      if (table.has("table")) {
        table.allowOnly({"table", "outside"});
        bool hold = kind.holdOutside;
        if (const toml::node* outside = table.node("outside")) {
          const std::string mode = table.stringAt(*outside, path + ".outside");
          if (mode != "hold" && mode != "zero")
            fail(path + ".outside", outside, "must be \"hold\" or \"zero\"", "\"" + mode + "\"");
          hold = mode == "hold";
        }
        tabulated(table.rowsAt(*table.node("table"), path + ".table", rule), hold, values);
      } else {
        addShape(table, values);
      }
    } else if (const toml::array* a = node.as_array()) {
      if (a->empty()) fail(path, &node, "an empty list is not a spectrum");
      if ((*a)[0].is_array()) {
        tabulated(at.rowsAt(node, path, rule), kind.holdOutside, values);
      } else {
        for (std::size_t i = 0; i < a->size(); ++i) {
          const std::string p = path + "[" + std::to_string(i) + "]";
          const toml::table* shape = (*a)[i].as_table();
          if (!shape)
            fail(p, &(*a)[i], "a list of shapes must hold only shape tables { shape = … }");
          toml_reader::Table table(shape, p, source_);
          addShape(table, values);
        }
      }
    } else {
      fail(path, &node,
           "must be a number, a [[nm, value], …] table, a shape table { shape = … } or a list of "
           "shapes");
    }
    // Shapes with extreme numbers overflow (a peak of 1e308 twice, a zero width).
    if (!std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); }))
      fail(path, &node, "evaluates to values that are not finite (the numbers are too large or too small)");
    return SampledSpectrum::onGrid(grid, std::move(values));
  }

  void tabulated(const std::vector<toml_reader::Row>& rows, bool hold, std::vector<double>& values) {
    std::vector<double> nm;
    std::vector<double> v;
    for (const toml_reader::Row& r : rows) nm.push_back(r.nm), v.push_back(r.value);
    const SampledSpectrum s(nm, v);
    const WavelengthGrid& grid = materialGrid();
    for (std::size_t j = 0; j < grid.size(); ++j) {
      const double l = grid.at(j);
      if (l < nm.front()) values[j] += hold ? v.front() : 0.0;
      else if (l > nm.back()) values[j] += hold ? v.back() : 0.0;
      else values[j] += s(l);
    }
  }

  void addShape(toml_reader::Table& t, std::vector<double>& values) {
    const std::string& path = t.path();
    const toml::node* shapeNode = t.node("shape");
    if (!shapeNode) fail(path + ".shape", t.raw(), "missing: a shape table needs shape = \"gaussian\", "
                                                   "\"logistic\" or \"constant\" (or use table = …)");
    const std::string shape = t.stringAt(*shapeNode, path + ".shape");
    remember(path + ".shape", *shapeNode);
    const WavelengthGrid& grid = materialGrid();
    if (shape == "gaussian") {
      t.allowOnly({"shape", "centreNm", "fwhmNm", "peak"});
      const double centre = number(t, "centreNm");
      const double fwhm = number(t, "fwhmNm");
      const double peak = number(t, "peak");
      if (!(fwhm > 0.0)) fail(path + ".fwhmNm", t.raw()->get("fwhmNm"), "must be > 0", formatNumber(fwhm));
      const double k = 4.0 * std::log(2.0) / (fwhm * fwhm);
      for (std::size_t j = 0; j < grid.size(); ++j) {
        const double d = grid.at(j) - centre;
        values[j] += peak * std::exp(-k * d * d);
      }
    } else if (shape == "logistic") {
      t.allowOnly({"shape", "midNm", "widthNm", "low", "high"});
      const double mid = number(t, "midNm");
      const double width = number(t, "widthNm");
      const double low = number(t, "low");
      const double high = number(t, "high");
      if (!(width > 0.0))
        fail(path + ".widthNm", t.raw()->get("widthNm"),
             "must be > 0 (for a falling edge swap low and high)", formatNumber(width));
      for (std::size_t j = 0; j < grid.size(); ++j)
        values[j] += low + (high - low) / (1.0 + std::exp(-(grid.at(j) - mid) / width));
    } else if (shape == "constant") {
      t.allowOnly({"shape", "value"});
      const double value = number(t, "value");
      for (double& v : values) v += value;
    } else {
      fail(path + ".shape", shapeNode, "unknown shape; use \"gaussian\", \"logistic\" or \"constant\"",
           "\"" + shape + "\"");
    }
  }

  // ---- structure -----------------------------------------------------------------------

  /// A required child table, remembered.
  toml_reader::Table requiredTable(toml_reader::Table& parent, std::string_view key) {
    toml_reader::Table t = parent.child(key, Need::kRequired);
    remember(t.path(), *t.raw());
    return t;
  }

  /// body / fluorophores / coat of a component table (the root or an inline mix component).
  MaterialComponent component(toml_reader::Table& t, std::string name) {
    MaterialComponent c;
    c.name = std::move(name);
    optionalString(t, "name", c.name);
    optionalString(t, "description", c.description);

    toml_reader::Table body = requiredTable(t, "body");
    body.allowOnly({"reflectance", "scattering", "roughness"});
    const toml::node* reflectance = body.node("reflectance", Need::kRequired);
    c.reflectance = spectrum(*reflectance, body.qualified("reflectance"), kReflectance);
    if (const toml::node* scattering = body.node("scattering")) {
      remember(body.qualified("scattering"), *scattering);
      const std::string model = body.stringAt(*scattering, body.qualified("scattering"));
      if (model == "medium") c.scattering = BodyScattering::kMedium;
      else if (model != "lambertian")
        fail(body.qualified("scattering"), scattering, "unknown body model; use \"lambertian\" or \"medium\"",
             "\"" + model + "\"");
    }
    if (body.has("roughness")) c.roughnessDeg = number(body, "roughness");

    for (toml_reader::Table& ft : t.tables("fluorophores")) {
      const std::string& p = ft.path();
      remember(p, *ft.raw());
      ft.allowOnly({"name", "absorption", "emission", "quantumYield"});
      Fluorophore f;
      optionalString(ft, "name", f.name);
      f.absorption = spectrum(*ft.node("absorption", Need::kRequired), p + ".absorption", kAbsorption);
      f.emission = spectrum(*ft.node("emission", Need::kRequired), p + ".emission", kEmission);
      f.quantumYield = number(ft, "quantumYield");
      c.fluorophores.push_back(std::move(f));
    }

    if (t.has("coat")) {
      toml_reader::Table coat = requiredTable(t, "coat");
      coat.allowOnly({"roughness", "ior"});
      ClearCoat cc;
      cc.roughness = number(coat, "roughness");
      if (const toml::node* ior = coat.node("ior"); ior && ior->is_table()) {
        // { cauchyA = …, cauchyB = … }: n(λ) = A + B/λ² (λ in nm), stored as n(550) and B.
        toml_reader::Table cauchy = requiredTable(coat, "ior");
        cauchy.allowOnly({"cauchyA", "cauchyB"});
        const double a = number(cauchy, "cauchyA");
        cc.dispersionNm2 = number(cauchy, "cauchyB");
        cc.ior = a + cc.dispersionNm2 / (550.0 * 550.0);
      } else {
        cc.ior = number(coat, "ior");
      }
      c.coat = cc;
    }
    // validateComponent wants the prefix of the component's keys: "" or "mix.first.".
    validateComponent(c, source_, t.path().empty() ? std::string() : t.path() + ".");
    return c;
  }

  /// A mix component: a library name or an inline component table (no nested mix).
  MaterialComponent mixComponent(toml_reader::Table& mix, std::string_view key) {
    const std::string path = mix.qualified(key);
    const toml::node* node = mix.node(key, Need::kRequired);
    remember(path, *node);
    if (node->is_string()) {
      const std::string name = mix.stringAt(*node, path);
      // A name is a file stem next to this file or in the library, never a path elsewhere.
      if (name.empty() || name.front() == '.' || name.find_first_of(std::string_view("/\\\0", 3)) != std::string::npos)
        fail(path, node, "a material name is a file stem: not empty, no '/', no leading '.'", "\"" + name + "\"");
      // exists() without an error_code throws on a name the file system refuses (too long).
      const auto present = [](const std::filesystem::path& f) {
        std::error_code error;
        return std::filesystem::is_regular_file(f, error);
      };
      std::filesystem::path file = libraryDir_ / (name + ".toml");
      if (!present(file)) file = defaultMaterialsDir() / (name + ".toml");
      if (!present(file))
        fail(path, node, "no material of that name next to this file or in the library",
             "\"" + name + "\"");
      try {
        Parser component(file.string(), file.parent_path(), true);
        return component.parseDocument(readText(file)).component(0);
      } catch (const NestedMix&) {
        fail(path, node, "a mix component cannot itself be a mix", "\"" + name + "\"");
      }
    }
    const toml::table* t = node->as_table();
    if (!t) fail(path, node, "must be a material name or an inline material table");
    toml_reader::Table inline_(t, path, source_);
    inline_.allowOnly({"name", "description", "body", "fluorophores", "coat"});
    return component(inline_, source_ + "/" + std::string(key));
  }

  Material parseRoot(const toml::table& root) {
    toml_reader::Table top(root, source_);
    top.allowOnly({"name", "description", "body", "fluorophores", "coat", "mix"});
    const std::string stem = std::filesystem::path(source_).stem().string();
    if (!top.has("mix")) return build([&] { return Material(component(top, stem)); });
    if (componentOnly_) throw NestedMix{};

    toml_reader::Table mix = requiredTable(top, "mix");
    mix.allowOnly({"first", "second", "fraction", "grazingFraction", "exponent", "speckleSize"});
    MaterialComponent ground;
    if (mix.has("first")) {
      for (const std::string_view own : {"body", "fluorophores", "coat"})
        if (top.has(own)) top.fail(own, "mix.first names the ground material; remove this key or mix.first");
      ground = mixComponent(mix, "first");
      ground.name = stem;
      ground.description.clear();
    } else {
      ground = component(top, stem);
    }
    optionalString(top, "name", ground.name);
    optionalString(top, "description", ground.description);
    MaterialComponent speckles = mixComponent(mix, "second");
    SpeckleMix m;
    m.fraction = number(mix, "fraction");
    m.grazingFraction = number(mix, "grazingFraction");
    m.exponent = number(mix, "exponent");
    if (mix.has("speckleSize")) m.speckleSize = number(mix, "speckleSize");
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
  bool componentOnly_;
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
  return parseMaterial(readText(path), path.string(), path.parent_path());
}

Material loadMaterial(std::string_view nameOrPath, const std::filesystem::path& libraryDir) {
  const std::string s(nameOrPath);
  const bool isPath = s.find('/') != std::string::npos ||
                      (s.size() > 5 && s.compare(s.size() - 5, 5, ".toml") == 0);
  if (isPath) return loadMaterialFile(s);
  const std::filesystem::path file = libraryDir / (s + ".toml");
  std::error_code error;  // a name the file system refuses (too long) is a name not found
  if (!std::filesystem::exists(file, error)) {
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
