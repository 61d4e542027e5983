// render.cpp — `brrdfctl render`: a sphere rendered from a session file's measured table.
//
// The camera looks along its optical axis (+z, orthographic: every ωo = −z) at a unit sphere
// that fills the image; the light sits at the turntable angle β from the camera in the
// turntable plane, ωi = (sin β, 0, −cos β) — the rig's frame (core/geometry.hpp, docs/architecture.md).
// Each pixel: normal → (ωi, ωo) → Rusinkiewicz bin → for every pair the table mean →
//     L(λo) = Σ_λi f(λi, λo) · E(λi) · Δλi · cosθi
// → XYZ = Σ_λo L(λo) · cmf(λo) · Δλo → linear sRGB → one global exposure (the 99th percentile
// of the lit pixels' luminance maps to 1) → sRGB 8-bit. Background and unlit pixels are black.
//
// The table is uncalibrated (docs/file-format.md /table/mean: f up to a per-pair scale that a
// Spectralon calibration fixes). It is used as is: that is the data the session holds, so
// colours of an uncalibrated capture are those of the raw per-pair signal.
//
// Coarse pair grids sample the colour-matching functions sparsely; a per-channel factor maps the
// perfect white diffuser, evaluated the same discrete way, onto the illuminant's exact white
// point, so a grey material renders grey under D65 on any grid (no chromatic adaptation: under
// A a white sphere is as yellowish as A itself).
#include <algorithm>
#include <array>
#include <optional>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/client/report.hpp"
#include "brrdf/core/colour.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/store/session_file.hpp"
#include "png_image.hpp"

namespace brrdf::client {
namespace {

constexpr double kPi = 3.14159265358979323846;

SampledSpectrum illuminantSpectrum(Illuminant illuminant) {
  switch (illuminant) {
    case Illuminant::kD65:
      return cieD65();
    case Illuminant::kA:
      return planckSpectrum(2856.0, WavelengthGrid(300.0, 830.0, 1.0));
    case Illuminant::kE:
      break;
  }
  return SampledSpectrum({300.0, 830.0}, {1.0, 1.0});
}


/// The width each sample of a sorted wavelength list stands for (half the distance to each
/// neighbour, the full distance at the ends; 20 nm for a single sample).
std::vector<double> sampleWidths(const std::vector<double>& nm) {
  std::vector<double> w(nm.size(), 20.0);
  if (nm.size() < 2) return w;
  for (std::size_t i = 0; i < nm.size(); ++i) {
    const double lo = i > 0 ? nm[i] - nm[i - 1] : nm[1] - nm[0];
    const double hi = i + 1 < nm.size() ? nm[i + 1] - nm[i] : nm[i] - nm[i - 1];
    w[i] = 0.5 * (lo + hi);
  }
  return w;
}

std::size_t indexIn(const std::vector<double>& sorted, double x) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), x - 1e-6);
  return static_cast<std::size_t>(it - sorted.begin());
}

}  // namespace

RenderResult renderSphere(const std::filesystem::path& sessionFile, const std::filesystem::path& png,
                          const RenderOptions& options) {
  if (options.sizePx < 8 || options.sizePx > 8192)
    throw std::runtime_error("render size " + std::to_string(options.sizePx) +
                             " px: must lie in 8…8192");
  if (!std::isfinite(options.betaDeg) || std::abs(options.betaDeg) >= 180.0)
    throw std::runtime_error("render angle β = " + std::to_string(options.betaDeg) +
                             "°: must lie strictly between −180° and 180°");

  std::optional<store::SessionReader> readerStorage;
  store::SessionSummary summary;
  try {
    readerStorage.emplace(store::SessionReader::open(sessionFile));
    summary = readerStorage->summary();
  } catch (const std::exception& e) {
    throw std::runtime_error(sessionFile.string() + " is not a readable brrdf session file: " + e.what());
  }
  store::SessionReader& reader = *readerStorage;
  const store::SessionMetadata& m = summary.metadata;
  const std::size_t pairCount = m.excitationNm.size();
  if (pairCount == 0 || m.emissionNm.size() != pairCount)
    throw std::runtime_error(sessionFile.string() + " has no wavelength pairs (/pairs is empty)");
  const AngularBinning binning(m.tableResolution);
  const std::size_t bins = binning.binCount();

  std::vector<std::vector<float>> mean(pairCount);
  std::vector<std::vector<std::uint8_t>> state(pairCount);
  std::vector<std::uint8_t> binHasData(bins, 0);
  std::size_t dataEntries = 0;
  try {
    for (std::size_t p = 0; p < pairCount; ++p) {
      store::TableSlab slab = reader.tableSlab(p);
      if (slab.mean.size() != bins || slab.state.size() != bins)
        throw std::runtime_error("/table slab of pair " + std::to_string(p) + " has " +
                                 std::to_string(slab.mean.size()) + " bins, expected " + std::to_string(bins));
      for (std::size_t b = 0; b < bins; ++b)
        if (slab.state[b] != 0 && std::isfinite(slab.mean[b])) {
          binHasData[b] = 1;
          ++dataEntries;
        }
      mean[p] = std::move(slab.mean);
      state[p] = std::move(slab.state);
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(sessionFile.string() + ": cannot read /table: " + e.what());
  }
  if (dataEntries == 0)
    throw std::runtime_error(sessionFile.string() +
                             " has no measured bins yet: is the capture still at its first step?");

  double betaDeg = options.betaDeg;
  if (betaDeg == 0.0) {
    const std::vector<double> angles = detail::distinct(m.anglesDeg);
    betaDeg = angles.empty() ? 40.0 : angles[angles.size() / 2];
  }
  const double beta = betaDeg * kPi / 180.0;

  // Spectral bookkeeping: per pair its excitation width and emission sample.
  const std::vector<double> exNm = detail::distinct(m.excitationNm), emNm = detail::distinct(m.emissionNm);
  const std::vector<double> exWidth = sampleWidths(exNm), emWidth = sampleWidths(emNm);
  const SampledSpectrum illuminant = illuminantSpectrum(options.illuminant);
  const CieObserver& cmf = cie1931Observer();
  std::vector<double> pairWeight(pairCount);   // E(λi) · Δλi
  std::vector<std::size_t> pairEmission(pairCount);
  for (std::size_t p = 0; p < pairCount; ++p) {
    const std::size_t i = indexIn(exNm, m.excitationNm[p]);
    pairWeight[p] = illuminant(m.excitationNm[p]) * exWidth[i];
    pairEmission[p] = indexIn(emNm, m.emissionNm[p]);
  }
  std::vector<Eigen::Vector3d> emissionCmf(emNm.size());  // cmf(λo) · Δλo
  Eigen::Vector3d whiteGrid = Eigen::Vector3d::Zero();
  for (std::size_t o = 0; o < emNm.size(); ++o) {
    const double l = emNm[o];
    emissionCmf[o] = Eigen::Vector3d(cmf.x(l), cmf.y(l), cmf.z(l)) * emWidth[o];
    // The perfect white diffuser (f = 1/π on the diagonal) at normal incidence.
    whiteGrid += emissionCmf[o] * (illuminant(l) * emWidth[o] / kPi);
  }
  const Eigen::Vector3d whiteTrue =
      reflectanceToXyz(SampledSpectrum({300.0, 830.0}, {1.0, 1.0}), illuminant);
  Eigen::Vector3d balance = Eigen::Vector3d::Ones();
  for (int c = 0; c < 3; ++c)
    if (whiteGrid[c] > 0.0) balance[c] = whiteTrue[c] / whiteGrid[c];

  // Bins without any data take the nearest bin (index distance ≤ 2) that has some.
  const int n = binning.resolution();
  std::vector<std::int64_t> substitute(bins, -2);
  auto resolveBin = [&](std::size_t bin) -> std::int64_t {
    std::int64_t& s = substitute[bin];
    if (s != -2) return s;
    if (binHasData[bin]) return s = static_cast<std::int64_t>(bin);
    const std::array<int, 3> c = binning.binCoords(bin);
    int best = 1 << 30;
    s = -1;
    for (int dh = -2; dh <= 2; ++dh)
      for (int dd = -2; dd <= 2; ++dd)
        for (int dp = -2; dp <= 2; ++dp) {
          const int h = c[0] + dh, d = c[1] + dd, f = c[2] + dp;
          if (h < 0 || d < 0 || f < 0 || h >= n || d >= n || f >= n) continue;
          const int dist = dh * dh + dd * dd + dp * dp;
          const std::size_t other = binning.indexOf(h, d, f);
          if (dist < best && binHasData[other]) {
            best = dist;
            s = static_cast<std::int64_t>(other);
          }
        }
    return s;
  };

  const int size = options.sizePx;
  const auto pixelCount = static_cast<std::size_t>(size) * static_cast<std::size_t>(size);
  std::vector<Eigen::Vector3d> rgb(pixelCount, Eigen::Vector3d::Zero());
  std::vector<double> luminance;
  luminance.reserve(pixelCount);
  const Eigen::Vector3d wi(std::sin(beta), 0.0, -std::cos(beta));
  const Eigen::Vector3d wo(0.0, 0.0, -1.0);
  const double radius = 0.96;  // of the half image: a thin black margin
  std::vector<Eigen::Vector3d> spectrum(emNm.size());
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double u = ((x + 0.5) / size * 2.0 - 1.0) / radius;
      const double v = ((y + 0.5) / size * 2.0 - 1.0) / radius;
      const double r2 = u * u + v * v;
      if (r2 >= 1.0) continue;
      const Eigen::Vector3d normal(u, v, -std::sqrt(1.0 - r2));
      const double cosI = normal.dot(wi), cosO = normal.dot(wo);
      if (cosI <= 1e-6 || cosO <= 1e-6) continue;
      const HalfDiff hd = toHalfDiffWorldUnchecked(normal, wi, wo);
      const std::int64_t bin = resolveBin(binning.binIndex(hd));
      if (bin < 0) continue;
      const auto b = static_cast<std::size_t>(bin);
      Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
      for (std::size_t p = 0; p < pairCount; ++p) {
        if (state[p][b] == 0) continue;
        const double f = mean[p][b];
        if (!std::isfinite(f)) continue;
        xyz += emissionCmf[pairEmission[p]] * (f * pairWeight[p] * cosI);
      }
      xyz = xyz.cwiseProduct(balance);
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(size) + static_cast<std::size_t>(x);
      rgb[i] = xyzToLinearSrgb(xyz);
      if (xyz.y() > 0.0 && std::isfinite(xyz.y())) luminance.push_back(xyz.y());
    }

  double exposure = 1.0;
  if (!luminance.empty()) {
    const std::size_t k = std::min(luminance.size() - 1,
                                   static_cast<std::size_t>(0.99 * static_cast<double>(luminance.size())));
    std::nth_element(luminance.begin(), luminance.begin() + static_cast<std::ptrdiff_t>(k), luminance.end());
    if (luminance[k] > 0.0) exposure = 1.0 / luminance[k];
  }
  detail::RgbImage image(size, size);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const Eigen::Vector3d c =
          rgb[static_cast<std::size_t>(y) * static_cast<std::size_t>(size) + static_cast<std::size_t>(x)] * exposure;
      detail::Rgb out{};
      for (int k = 0; k < 3; ++k)
        out[static_cast<std::size_t>(k)] = encodeSrgb8(std::isfinite(c[k]) ? c[k] : 0.0);
      image.set(x, y, out);
    }
  detail::writePng(png, image);
  return RenderResult{png, size, size};
}

}  // namespace brrdf::client
