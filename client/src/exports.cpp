// exports.cpp — the bispectral table export and the MERL diagonal (exports.hpp).
#include "brrdf/client/exports.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <algorithm>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "brrdf/client/output.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/colour.hpp"
#include "brrdf/core/render.hpp"

namespace brrdf::client {
namespace {

static_assert(std::endian::native == std::endian::little, "the export formats are little-endian; this writer copies memory");

constexpr const char* kMagic = "BRRDFTABLE 1";

/// The value of `"key": ` in one line of flat JSON (numbers and the pairs array only).
std::string field(const std::string& json, const std::string& key, const std::filesystem::path& file) {
  const std::string tag = "\"" + key + "\":";
  const std::size_t at = json.find(tag);
  if (at == std::string::npos) throw std::runtime_error(file.string() + ": the header has no \"" + key + "\"");
  return json.substr(at + tag.size());
}

/// The pairs as the headers list them: [[λi, λo], …].
std::string pairListJson(const PairSet& pairs) {
  std::string list = "[";
  for (std::size_t p = 0; p < pairs.size(); ++p)
    list += (p ? "," : "") + std::string("[") + jsonNumber(pairs[p].excitationNm) + "," + jsonNumber(pairs[p].emissionNm) + "]";
  return list + "]";
}

/// A header's pairs as the pair set of their grids; refused unless they are every pair of those
/// grids in the set's order (what the writers write).
PairSet pairsOfHeader(const std::string& header, const std::filesystem::path& file) {
  std::vector<double> ex, em;
  std::istringstream list(field(header, "pairs", file));
  char c = 0;
  list >> c;  // '['
  while (list >> c && c == '[') {
    double a = 0, b = 0;
    char comma = 0, close = 0;
    list >> a >> comma >> b >> close;
    ex.push_back(a), em.push_back(b);
    list >> c;  // ',' or ']'
    if (c == ']') break;
  }
  if (ex.empty()) throw std::runtime_error(file.string() + ": the header lists no pairs");
  const std::optional<WavelengthGrid> exGrid = uniformGridThrough(ex), emGrid = uniformGridThrough(em);
  if (!exGrid || !emGrid) throw std::runtime_error(file.string() + ": the pairs lie on no uniform grid");
  PairSet pairs(*exGrid, *emGrid);
  if (pairs.size() != ex.size()) throw std::runtime_error(file.string() + ": the pairs are not every pair of their grids");
  for (std::size_t p = 0; p < ex.size(); ++p) {
    const std::optional<std::size_t> at = pairs.indexOf(ex[p], em[p]);
    if (!at || *at != p) throw std::runtime_error(file.string() + ": the pairs are not in the pair set's order");
  }
  return pairs;
}

}  // namespace

void writeTableExport(const std::filesystem::path& file, const PairSet& pairs, const TableData& table, const std::string& description) {
  const std::size_t bins = AngularBinning(table.resolution).binCount();
  const std::string header =
      JsonObject()
          .integer("resolution", table.resolution)
          .raw("pairs", pairListJson(pairs))
          .text("layout", "f: float32 [pair][theta_h][theta_d][phi_d], then has_data: uint8 [theta_h][theta_d][phi_d]")
          .text("binning", "theta_h = (i+0.5)^2/N * 90 deg (square-root axis), theta_d = (j+0.5)/N * 90 deg, phi_d = (k+0.5)/N * 180 deg (folded, mirror)")
          .text("units", "diagonal sr^-1, off-diagonal sr^-1 per band (relative to an ideal white); 0 where has_data is 0")
          .text("description", description)
          .str();
  std::ofstream out(file, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + file.string());
  out << kMagic << '\n' << header << '\n';
  const std::vector<float> zeros(bins, 0.0f);
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const std::vector<float>& m = table.means[p].empty() ? zeros : table.means[p];
    out.write(reinterpret_cast<const char*>(m.data()), static_cast<std::streamsize>(bins * sizeof(float)));
  }
  out.write(reinterpret_cast<const char*>(table.hasData.data()), static_cast<std::streamsize>(bins));
  out.flush();
  if (!out) throw std::runtime_error("writing " + file.string() + " failed (disk full?)");
}

TableExport readTableExport(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  std::string magic, header;
  std::getline(in, magic);
  if (magic != kMagic) throw std::runtime_error(file.string() + " is not a bispectral table export (its first line is not '" + kMagic + "')");
  std::getline(in, header);
  TableExport e;
  e.table.resolution = std::stoi(field(header, "resolution", file));
  if (e.table.resolution < 2 || e.table.resolution > 256) throw std::runtime_error(file.string() + ": resolution out of range");
  e.pairs = pairsOfHeader(header, file);
  const std::size_t bins = AngularBinning(e.table.resolution).binCount();
  e.table.means.assign(e.pairs.size(), std::vector<float>(bins));
  for (std::vector<float>& m : e.table.means) in.read(reinterpret_cast<char*>(m.data()), static_cast<std::streamsize>(bins * sizeof(float)));
  e.table.hasData.resize(bins);
  in.read(reinterpret_cast<char*>(e.table.hasData.data()), static_cast<std::streamsize>(bins));
  if (!in) throw std::runtime_error(file.string() + " is truncated: the header promises " + std::to_string(e.pairs.size()) + " × " +
                                    std::to_string(bins) + " values");
  const std::size_t d = header.find("\"description\":\"");
  if (d != std::string::npos) e.description = header.substr(d + 15, header.find('"', d + 15) - d - 15);
  return e;
}

namespace {

const char* kindName(RepresentationKind k) {
  switch (k) {
    case RepresentationKind::kBispectral: return "bispectral";
    case RepresentationKind::kPca: return "pca";
    case RepresentationKind::kSeparable: return "separable";
    case RepresentationKind::kSpectral: return "spectral";
    case RepresentationKind::kRgbXRgb: return "rgbxrgb";
    case RepresentationKind::kRgb: return "rgb";
  }
  return "?";
}

void writeFloats(std::ofstream& out, const float* data, std::size_t n) {
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(float)));
}

}  // namespace

void writeRepresentation(const std::filesystem::path& file, const PairSet& pairs, const TableData& table,
                         const Representation& r, const std::string& description) {
  const std::size_t bins = AngularBinning(table.resolution).binCount();
  const std::string n = std::to_string(table.resolution);
  const std::string cube = n + "," + n + "," + n;
  const std::string k = std::to_string(r.channels.size()), t = std::to_string(r.terms), p = std::to_string(pairs.size());
  std::string arrays;
  switch (r.kind) {
    case RepresentationKind::kPca:
      arrays = "[{\"name\":\"mean\",\"shape\":[" + p + "]},{\"name\":\"spectral\",\"shape\":[" + p + "," + t +
               "]},{\"name\":\"angular\",\"shape\":[" + t + "," + cube + "]}]";
      break;
    case RepresentationKind::kSeparable:
      arrays = "[{\"name\":\"spectral\",\"shape\":[" + p + "," + t + "]},{\"name\":\"angular\",\"shape\":[" + t + "," + cube + "]}]";
      break;
    case RepresentationKind::kRgbXRgb:
      arrays = "[{\"name\":\"M\",\"shape\":[3,3," + cube + "]}]";
      break;
    default:
      arrays = "[{\"name\":\"f\",\"shape\":[" + k + "," + cube + "]}]";
  }
  const bool folded = r.kind == RepresentationKind::kSpectral || r.kind == RepresentationKind::kRgb || r.kind == RepresentationKind::kRgbXRgb;
  const std::string header = JsonObject()
                                 .text("representation", r.name())
                                 .text("kind", kindName(r.kind))
                                 .integer("terms", static_cast<std::int64_t>(r.terms))
                                 .integer("resolution", table.resolution)
                                 .raw("pairs", pairListJson(pairs))
                                 .text("folded_under", folded ? "D65" : "")
                                 .text("channels", "RGB: B < 490 nm <= G < 580 nm <= R (band centres); spectral: the emission bands")
                                 .raw("arrays", arrays)
                                 .text("description", description)
                                 .str();
  std::ofstream out(file, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + file.string());
  out << "BRRDFREP 1\n" << header << '\n';
  const std::vector<float> zeros(bins, 0.0f);
  if (r.kind == RepresentationKind::kPca || r.kind == RepresentationKind::kSeparable) {
    if (r.kind == RepresentationKind::kPca) writeFloats(out, r.mean.data(), static_cast<std::size_t>(r.mean.size()));
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> spectral = r.spectral;  // (pairs, n) row-major
    writeFloats(out, spectral.data(), static_cast<std::size_t>(spectral.size()));
    const Eigen::MatrixXf angular = r.angular;  // column-major (bins × n): column k is term k's bins
    writeFloats(out, angular.data(), static_cast<std::size_t>(angular.size()));
  } else {
    for (const std::vector<float>& c : r.channels) writeFloats(out, c.empty() ? zeros.data() : c.data(), bins);
  }
  out.write(reinterpret_cast<const char*>(table.hasData.data()), static_cast<std::streamsize>(bins));
  out.flush();
  if (!out) throw std::runtime_error("writing " + file.string() + " failed (disk full?)");
}

Representation readRepresentation(const std::filesystem::path& file, PairSet& pairs, TableData& shape) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  std::string magic, header;
  std::getline(in, magic);
  if (magic != "BRRDFREP 1") throw std::runtime_error(file.string() + " is not a representation file (its first line is not 'BRRDFREP 1')");
  std::getline(in, header);
  const auto textField = [&](const std::string& key) {
    const std::string v = field(header, key, file);
    return v.substr(1, v.find('"', 1) - 1);
  };
  Representation r;
  const std::string kind = textField("kind");
  const std::map<std::string, RepresentationKind> kinds{{"bispectral", RepresentationKind::kBispectral}, {"pca", RepresentationKind::kPca},
                                                       {"separable", RepresentationKind::kSeparable}, {"spectral", RepresentationKind::kSpectral},
                                                       {"rgbxrgb", RepresentationKind::kRgbXRgb}, {"rgb", RepresentationKind::kRgb}};
  if (!kinds.count(kind)) throw std::runtime_error(file.string() + ": unknown kind '" + kind + "'");
  r.kind = kinds.at(kind);
  r.terms = static_cast<std::size_t>(std::stoul(field(header, "terms", file)));
  shape.resolution = std::stoi(field(header, "resolution", file));
  if (shape.resolution < 2 || shape.resolution > 256) throw std::runtime_error(file.string() + ": resolution out of range");
  pairs = pairsOfHeader(header, file);
  const std::size_t bins = AngularBinning(shape.resolution).binCount(), p = pairs.size(), n = r.terms;
  const auto readFloats = [&](std::size_t count) {
    std::vector<float> v(count);
    in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(count * sizeof(float)));
    return v;
  };
  if (r.kind == RepresentationKind::kPca || r.kind == RepresentationKind::kSeparable) {
    if (n < 1 || n >= p) throw std::runtime_error(file.string() + ": " + std::to_string(n) + " terms");
    r.mean = r.kind == RepresentationKind::kPca ? Eigen::Map<const Eigen::VectorXf>(readFloats(p).data(), static_cast<Eigen::Index>(p)).eval()
                                                : Eigen::VectorXf();
    const std::vector<float> s = readFloats(p * n), a = readFloats(bins * n);
    r.spectral = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(s.data(), static_cast<Eigen::Index>(p),
                                                                                                         static_cast<Eigen::Index>(n));
    r.angular = Eigen::Map<const Eigen::MatrixXf>(a.data(), static_cast<Eigen::Index>(bins), static_cast<Eigen::Index>(n));
  } else {
    const std::size_t k = r.kind == RepresentationKind::kBispectral ? p
                          : r.kind == RepresentationKind::kSpectral ? pairs.emissionGrid().size()
                          : r.kind == RepresentationKind::kRgbXRgb  ? 9
                                                                    : 3;
    for (std::size_t i = 0; i < k; ++i) r.channels.push_back(readFloats(bins));
  }
  shape.hasData.resize(bins);
  in.read(reinterpret_cast<char*>(shape.hasData.data()), static_cast<std::streamsize>(bins));
  if (!in) throw std::runtime_error(file.string() + " is truncated");
  if (r.kind == RepresentationKind::kPca || r.kind == RepresentationKind::kSeparable) {
    r.channels.assign(p, std::vector<float>(bins, 0.0f));
    for (std::size_t b = 0; b < bins; ++b) {
      if (!shape.hasData[b]) continue;
      const Eigen::VectorXf v = r.spectral * r.angular.row(static_cast<Eigen::Index>(b)).transpose();
      for (std::size_t q = 0; q < p; ++q)
        r.channels[q][b] = v[static_cast<Eigen::Index>(q)] + (r.mean.size() ? r.mean[static_cast<Eigen::Index>(q)] : 0.0f);
    }
  }
  shape.means.assign(p, {});
  return r;
}

void writeMerlDiagonal(const std::filesystem::path& file, const PairSet& pairs, const TableData& table, int band) {
  const WavelengthGrid& em = pairs.emissionGrid();
  if (band >= static_cast<int>(em.size())) throw std::runtime_error("MERL export: band " + std::to_string(band) + " of " + std::to_string(em.size()));
  std::vector<std::vector<float>> channels;
  Eigen::Matrix3Xd weights;
  if (band >= 0) {
    const std::optional<std::size_t> p = pairs.indexOf(em.at(static_cast<std::size_t>(band)), em.at(static_cast<std::size_t>(band)));
    if (!p) throw std::runtime_error("MERL export: band " + std::to_string(band) + " has no diagonal pair");
    channels.push_back(table.means[*p]);
    weights = Eigen::Matrix3Xd::Ones(3, 1);
  } else {
    // Linear sRGB of the diagonal under D65, scaled so the white diffuser (1/π) stays 1/π.
    const PairWeights w = pairWeights(pairs, cieD65());
    const std::vector<std::size_t> diagonal = pairs.diagonalIndices();
    weights.resize(3, static_cast<Eigen::Index>(diagonal.size()));
    for (std::size_t k = 0; k < diagonal.size(); ++k) {
      weights.col(static_cast<Eigen::Index>(k)) = xyzToLinearSrgbMatrix() * w.xyz.col(static_cast<Eigen::Index>(diagonal[k])) / std::numbers::pi;
      channels.push_back(table.means[diagonal[k]]);
    }
  }
  const XyzTable lookup(weights, channels, table.hasData, table.resolution);
  constexpr int kThetaH = 90, kThetaD = 90, kPhiD = 180;
  constexpr std::size_t kCells = static_cast<std::size_t>(kThetaH) * kThetaD * kPhiD;
  const double scale[3] = {1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0};
  std::vector<double> out(3 * kCells);
  constexpr double kHalfPi = std::numbers::pi / 2;
  for (int i = 0; i < kThetaH; ++i)
    for (int j = 0; j < kThetaD; ++j)
      for (int k = 0; k < kPhiD; ++k) {
        const double s = (i + 0.5) / kThetaH;
        const HalfDiff hd{s * s * kHalfPi, (j + 0.5) / kThetaD * kHalfPi, (k + 0.5) / kPhiD * std::numbers::pi};
        const XyzTable::Lookup v = lookup.at(hd);
        const std::size_t cell = static_cast<std::size_t>(k + kPhiD * (j + kThetaD * i));
        for (int c = 0; c < 3; ++c)
          out[static_cast<std::size_t>(c) * kCells + cell] = v.coverage < 0.5f ? -1.0 : double{v.xyz[c]} / scale[c];
      }
  std::ofstream f(file, std::ios::binary);
  if (!f) throw std::runtime_error("cannot write " + file.string());
  const std::int32_t dims[3] = {kThetaH, kThetaD, kPhiD};
  f.write(reinterpret_cast<const char*>(dims), sizeof dims);
  f.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size() * sizeof(double)));
  f.flush();
  if (!f) throw std::runtime_error("writing " + file.string() + " failed (disk full?)");
}

}  // namespace brrdf::client
