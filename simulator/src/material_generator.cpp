// material_generator.cpp — seeded random materials (material_generator.hpp).
#include "brrdf/sim/material_generator.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include "brrdf/sim/material.hpp"
#include "brrdf/sim/material_file.hpp"

namespace brrdf::sim {
namespace {

constexpr double kFirstNm = 300.0, kLastNm = 830.0, kStepNm = 5.0;
constexpr int kMaxAttempts = 32;

/// Uniform draws from a 64-bit engine, the same on every standard library (std::uniform_real_distribution
/// is not specified bit for bit; the files must be).
class Draw {
public:
  explicit Draw(std::uint64_t seed) : engine_(seed) {}
  double uniform(double lo, double hi) {
    const double u = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    return lo + (hi - lo) * u;
  }
  double logUniform(double lo, double hi) { return std::exp(uniform(std::log(lo), std::log(hi))); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }

private:
  std::mt19937_64 engine_;
};

struct Gaussian {
  double centreNm, fwhmNm, peak;
  [[nodiscard]] double at(double nm) const {
    const double d = (nm - centreNm) / fwhmNm;
    return peak * std::exp(-4.0 * std::log(2.0) * d * d);
  }
};

struct Fluorophore {
  std::string name;
  Gaussian absorption, emission;
  double quantumYield;
};

struct Coat {
  double roughness, ior;
  double cauchyB = 0.0;  ///< nm²: n(λ) = ior + B (1/λ² − 1/550²), written as Cauchy A and B
};

/// A material as drawn, before it is text: the body's reflectance as a function, clipped when written.
struct Draft {
  std::string description;
  std::vector<std::pair<double, double>> reflectance;  // (nm, ρ) on the 5 nm grid
  std::vector<Fluorophore> fluorophores;
  std::optional<Coat> coat;
  bool medium = false;        ///< a scattering-medium body (docs/materials.md §1)
  double roughnessDeg = 0.0;  ///< Oren–Nayar σ of a Lambertian body
};

std::string number(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

/// The body's reflectance on the grid, kept below the photon budget left by the dyes' absorption.
template <class Reflectance>
std::vector<std::pair<double, double>> budgeted(Reflectance rho, const std::vector<Fluorophore>& dyes) {
  std::vector<std::pair<double, double>> rows;
  for (double nm = kFirstNm; nm <= kLastNm + 1e-9; nm += kStepNm) {
    double absorbed = 0;
    for (const Fluorophore& f : dyes) absorbed += f.absorption.at(nm);
    rows.emplace_back(nm, std::clamp(std::min(rho(nm), 1.0 - absorbed - 0.02), 0.0, 0.98));
  }
  return rows;
}

double logistic(double nm, double midNm, double widthNm, double low, double high) {
  return low + (high - low) / (1.0 + std::exp(-(nm - midNm) / widthNm));
}

Fluorophore dye(Draw& d, const std::string& name, double absorbLoNm, double absorbHiNm, double peakLo, double peakHi) {
  Fluorophore f;
  f.name = name;
  f.absorption = {d.uniform(absorbLoNm, absorbHiNm), d.uniform(50, 120), d.uniform(peakLo, peakHi)};
  // A positive Stokes shift of 40–110 nm, an emission band narrower than the absorption.
  f.emission = {f.absorption.centreNm + d.uniform(40, 110), d.uniform(30, 60), 1.0};
  f.quantumYield = d.uniform(0.4, 0.9);
  return f;
}

std::optional<Coat> maybeCoat(Draw& d, double probability) {
  if (!d.chance(probability)) return std::nullopt;
  return Coat{d.logUniform(0.02, 0.2), d.uniform(1.45, 1.6), d.uniform(3000, 6000)};
}

Draft paint(Draw& d, bool secondDye, double coatProbability) {
  Draft m;
  const double mid = d.uniform(480, 620), width = d.uniform(8, 20), low = d.uniform(0.03, 0.08), high = d.uniform(0.75, 0.9);
  m.fluorophores.push_back(dye(d, "dye", mid - 110, mid - 20, 0.5, 0.85));
  if (secondDye) {
    // A second dye absorbing further into the blue, emitting where the first absorbs: a cascade.
    Fluorophore second = dye(d, "second dye", 380, m.fluorophores[0].absorption.centreNm - 40, 0.2, 0.45);
    second.emission.centreNm = std::max(second.emission.centreNm, m.fluorophores[0].absorption.centreNm);
    m.fluorophores.push_back(second);
  }
  m.reflectance = budgeted([&](double nm) { return logistic(nm, mid, width, low, high); }, m.fluorophores);
  m.coat = maybeCoat(d, coatProbability);
  m.medium = d.chance(0.8);  // most paints: pigment in a binder; some as the first slice's Lambertian
  m.description = "generated: a fluorescent paint, edge at " + number(std::round(mid)) + " nm, " +
                  std::to_string(m.fluorophores.size()) + (m.fluorophores.size() == 1 ? " dye" : " dyes") +
                  (m.coat ? ", coated" : ", matte");
  return m;
}

/// An optical brightener: near-UV in (absorption centre in [absorbLoNm, absorbHiNm]), blue out.
Fluorophore brightener(Draw& d, double absorbLoNm, double absorbHiNm, double peakLo, double peakHi, double emitHiNm) {
  Fluorophore b;
  b.name = "optical brightener";
  b.absorption = {d.uniform(absorbLoNm, absorbHiNm), d.uniform(40, 60), d.uniform(peakLo, peakHi)};
  b.emission = {d.uniform(425, emitHiNm), d.uniform(40, 60), 1.0};
  b.quantumYield = d.uniform(0.5, 0.8);
  return b;
}

Draft paper(Draw& d) {
  Draft m;
  const double mid = d.uniform(380, 400), low = d.uniform(0.15, 0.3), high = d.uniform(0.75, 0.9);
  m.fluorophores.push_back(brightener(d, 345, 375, 0.4, 0.65, 450));
  m.reflectance = budgeted([&](double nm) { return logistic(nm, mid, 12, low, high); }, m.fluorophores);
  if (d.chance(0.3)) m.coat = Coat{d.uniform(0.12, 0.2), 1.5};  // a satin photo paper
  m.roughnessDeg = d.uniform(5, 15);
  m.description = std::string("generated: a paper with an optical brightener") + (m.coat ? ", satin coated" : ", matte");
  return m;
}

Draft cloth(Draw& d) {
  Draft m;
  const Gaussian colour{d.uniform(450, 650), d.uniform(60, 160), d.uniform(0.3, 0.6)};
  const double base = d.uniform(0.08, 0.25);
  m.fluorophores.push_back(brightener(d, 340, 370, 0.35, 0.6, 445));
  m.reflectance = budgeted([&](double nm) { return base + colour.at(nm); }, m.fluorophores);
  m.roughnessDeg = d.uniform(20, 35);
  m.description = "generated: a dyed cloth (band at " + number(std::round(colour.centreNm)) + " nm) with a brightener, matte";
  return m;
}

Draft plain(Draw& d) {
  Draft m;
  const double mid = d.uniform(450, 650), width = d.uniform(8, 25), low = d.uniform(0.03, 0.1), high = d.uniform(0.6, 0.9);
  const bool falling = d.chance(0.3);
  m.reflectance = budgeted(
      [&](double nm) { return falling ? logistic(nm, mid, width, high, low) : logistic(nm, mid, width, low, high); }, {});
  m.coat = Coat{d.logUniform(0.02, 0.15), d.uniform(1.45, 1.6), d.uniform(3000, 6000)};
  m.medium = true;
  m.description = "generated: a coated paint without fluorescence (a control)";
  return m;
}

std::string spectrumTable(const std::vector<std::pair<double, double>>& rows) {
  std::string s = "[";
  for (std::size_t i = 0; i < rows.size(); ++i)
    s += (i ? ", " : "") + std::string("[") + number(rows[i].first) + ", " + number(rows[i].second) + "]";
  return s + "]";
}

std::string gaussian(const Gaussian& g) {
  return "{ shape = \"gaussian\", centreNm = " + number(g.centreNm) + ", fwhmNm = " + number(g.fwhmNm) + ", peak = " + number(g.peak) + " }";
}

std::string fluorophoreInline(const Fluorophore& f) {
  return "{ name = \"" + f.name + "\", absorption = " + gaussian(f.absorption) + ", emission = " + gaussian(f.emission) +
         ", quantumYield = " + number(f.quantumYield) + " }";
}

/// The body's model fields, as `key = value` items ("" for a smooth Lambertian body).
std::vector<std::string> bodyModel(const Draft& m) {
  if (m.medium) return {"scattering = \"medium\""};
  if (m.roughnessDeg > 0.0) return {"roughness = " + number(m.roughnessDeg)};
  return {};
}

/// The coat's index: a number, or Cauchy's A and B for a dispersive coat.
std::string coatIor(const Coat& c) {
  if (c.cauchyB == 0.0) return number(c.ior);
  return "{ cauchyA = " + number(c.ior - c.cauchyB / (550.0 * 550.0)) + ", cauchyB = " + number(c.cauchyB) + " }";
}

/// A draft as the inline table a mix component is: { body = …, fluorophores = […], coat = … }.
std::string inlineMaterial(const Draft& m) {
  std::string s = "{ body = { ";
  for (const std::string& item : bodyModel(m)) s += item + ", ";
  s += "reflectance = " + spectrumTable(m.reflectance) + " }";
  if (!m.fluorophores.empty()) {
    s += ", fluorophores = [";
    for (std::size_t i = 0; i < m.fluorophores.size(); ++i) s += (i ? ", " : "") + fluorophoreInline(m.fluorophores[i]);
    s += "]";
  }
  if (m.coat) s += ", coat = { roughness = " + number(m.coat->roughness) + ", ior = " + coatIor(*m.coat) + " }";
  return s + " }";
}

/// The comment line every generated file opens with: what wrote it, from which kind and seed.
std::string fileHeader(const std::string& name, GeneratedKind kind, std::uint64_t seed) {
  return "# " + name + " — written by brrdf-sim --generate-materials (kind " + kindName(kind) + ", seed " + std::to_string(seed) +
         "): a random, validated material for scoring on materials nobody tuned on (docs/materials.md).\n";
}

std::string fileText(const std::string& name, GeneratedKind kind, std::uint64_t seed, const Draft& m) {
  std::ostringstream t;
  t << fileHeader(name, kind, seed) << "name = \"" << name << "\"\ndescription = \"" << m.description << "\"\n\n[body]\n";
  for (const std::string& item : bodyModel(m)) t << item << "\n";
  t << "reflectance = " << spectrumTable(m.reflectance) << "\n";
  for (const Fluorophore& f : m.fluorophores)
    t << "\n[[fluorophores]]\nname = \"" << f.name << "\"\nabsorption = " << gaussian(f.absorption) << "\nemission = "
      << gaussian(f.emission) << "\nquantumYield = " << number(f.quantumYield) << "\n";
  if (m.coat) t << "\n[coat]\nroughness = " << number(m.coat->roughness) << "\nior = " << coatIor(*m.coat) << "\n";
  return t.str();
}

std::string mixText(const std::string& name, std::uint64_t seed, Draw& d) {
  const Draft ground = paint(d, false, 1.0), speckles = paint(d, d.chance(0.5), 1.0);
  const double fraction = d.uniform(0.05, 0.3), grazing = std::min(0.9, fraction + d.uniform(0.2, 0.5));
  std::ostringstream t;
  t << fileHeader(name, GeneratedKind::kMix, seed) << "name = \"" << name << "\"\ndescription = \"generated: a speckle mix of two fluorescent paints, v = " << number(fraction)
    << " → " << number(grazing) << "\"\n\n[mix]\nfirst = " << inlineMaterial(ground) << "\nsecond = " << inlineMaterial(speckles)
    << "\nfraction = " << number(fraction) << "\ngrazingFraction = " << number(grazing) << "\nexponent = " << number(d.uniform(1.0, 3.0))
    << "\nspeckleSize = " << number(d.uniform(0.015, 0.04)) << "\n";
  return t.str();
}

}  // namespace

std::string kindName(GeneratedKind kind) {
  switch (kind) {
    case GeneratedKind::kPaint: return "paint";
    case GeneratedKind::kPaint2: return "paint2";
    case GeneratedKind::kPaper: return "paper";
    case GeneratedKind::kCloth: return "cloth";
    case GeneratedKind::kPlain: return "plain";
    case GeneratedKind::kMix: return "mix";
  }
  return "paint";
}

GeneratedKind kindByName(const std::string& name) {
  for (GeneratedKind k : {GeneratedKind::kPaint, GeneratedKind::kPaint2, GeneratedKind::kPaper, GeneratedKind::kCloth,
                          GeneratedKind::kPlain, GeneratedKind::kMix})
    if (kindName(k) == name) return k;
  throw std::invalid_argument("material kind '" + name + "': one of paint, paint2, paper, cloth, plain, mix");
}

GeneratedMaterial generateMaterial(GeneratedKind kind, std::uint64_t seed) {
  const std::string name = "gen-" + kindName(kind) + "-" + std::to_string(seed);
  std::string lastError;
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    // One engine per (kind, seed, attempt): a kind's draws never shift another's.
    Draw d(seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(kind) * 0xBF58476D1CE4E5B9ULL +
           static_cast<std::uint64_t>(attempt));
    std::string text;
    switch (kind) {
      case GeneratedKind::kPaint: text = fileText(name, kind, seed, paint(d, false, 0.7)); break;
      case GeneratedKind::kPaint2: text = fileText(name, kind, seed, paint(d, true, 0.7)); break;
      case GeneratedKind::kPaper: text = fileText(name, kind, seed, paper(d)); break;
      case GeneratedKind::kCloth: text = fileText(name, kind, seed, cloth(d)); break;
      case GeneratedKind::kPlain: text = fileText(name, kind, seed, plain(d)); break;
      case GeneratedKind::kMix: text = mixText(name, seed, d); break;
    }
    try {
      (void)parseMaterial(text, name + ".toml", defaultMaterialsDir());
      return GeneratedMaterial{name, kind, seed, text, attempt + 1};
    } catch (const MaterialError& e) {
      lastError = e.what();  // unphysical (the coat's albedo, say): draw again
    }
  }
  throw std::runtime_error("material generator: no valid " + kindName(kind) + " from seed " + std::to_string(seed) + " in " +
                           std::to_string(kMaxAttempts) + " draws; the last was refused: " + lastError);
}

std::vector<GeneratedMaterial> generateMaterials(std::size_t count, std::uint64_t seed, const std::vector<GeneratedKind>& kinds,
                                                 const std::filesystem::path& folder) {
  const std::vector<GeneratedKind> cycle = kinds.empty() ? std::vector<GeneratedKind>{GeneratedKind::kPaint, GeneratedKind::kPaint2,
                                                                                        GeneratedKind::kPaper, GeneratedKind::kCloth,
                                                                                        GeneratedKind::kPlain, GeneratedKind::kMix}
                                                         : kinds;
  std::vector<GeneratedMaterial> out;
  if (!folder.empty()) std::filesystem::create_directories(folder);
  for (std::size_t i = 0; i < count; ++i) {
    out.push_back(generateMaterial(cycle[i % cycle.size()], seed + i));
    if (!folder.empty()) {
      const std::filesystem::path file = folder / (out.back().name + ".toml");
      std::ofstream f(file, std::ios::binary | std::ios::trunc);
      f << out.back().toml;
      if (!f) throw std::runtime_error("cannot write " + file.string());
    }
  }
  return out;
}

}  // namespace brrdf::sim
