// exports.cpp — the bispectral table export and the MERL diagonal (exports.hpp).
#include "brrdf/client/exports.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "brrdf/client/output.hpp"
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

}  // namespace

void writeTableExport(const std::filesystem::path& file, const PairSet& pairs, const TableData& table, const std::string& description) {
  const std::size_t bins = AngularBinning(table.resolution).binCount();
  std::string pairList = "[";
  for (std::size_t p = 0; p < pairs.size(); ++p)
    pairList += (p ? "," : "") + std::string("[") + jsonNumber(pairs[p].excitationNm) + "," + jsonNumber(pairs[p].emissionNm) + "]";
  pairList += "]";
  const std::string header =
      JsonObject()
          .integer("resolution", table.resolution)
          .raw("pairs", pairList)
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
  // pairs: [[λi,λo],…]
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
  const auto grid = [&](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
    return v.size() == 1 ? WavelengthGrid(v[0], v[0], 20.0) : WavelengthGrid(v.front(), v.back(), v[1] - v[0]);
  };
  e.pairs = PairSet(grid(ex), grid(em));
  if (e.pairs.size() != ex.size()) throw std::runtime_error(file.string() + ": the pairs are not every pair of their grids");
  const std::size_t bins = AngularBinning(e.table.resolution).binCount();
  e.table.means.assign(e.pairs.size(), std::vector<float>(bins));
  for (std::size_t p = 0; p < ex.size(); ++p) {
    const std::optional<std::size_t> at = e.pairs.indexOf(ex[p], em[p]);
    if (!at || *at != p) throw std::runtime_error(file.string() + ": the pairs are not in the pair set's order");
    in.read(reinterpret_cast<char*>(e.table.means[p].data()), static_cast<std::streamsize>(bins * sizeof(float)));
  }
  e.table.hasData.resize(bins);
  in.read(reinterpret_cast<char*>(e.table.hasData.data()), static_cast<std::streamsize>(bins));
  if (!in) throw std::runtime_error(file.string() + " is truncated: the header promises " + std::to_string(ex.size()) + " × " +
                                    std::to_string(bins) + " values");
  const std::size_t d = header.find("\"description\":\"");
  if (d != std::string::npos) e.description = header.substr(d + 15, header.find('"', d + 15) - d - 15);
  return e;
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
