// demo.cpp — brrdf-demo: a synthetic fluorescent sphere measured through the whole core pipeline.
//
// Until brrdf-sim and brrdfd exist this is the README's first command. It stands in for the rig
// with an analytic material (a fluorescent yellow paint under clear coat: diffuse reflectance,
// one fluorophore absorbing blue and emitting green-yellow, a GGX highlight) and a Poisson +
// read-noise camera, then runs what the daemon will run: sphere geometry per β, HDR exposure
// series per wavelength pair, merge, binning into a 32³ table, diffusion fill, and rendering.
// It writes pictures a person can look at and a summary with the accuracy against the truth.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "brrdf/client/image_files.hpp"

#include "brrdf/core/colour.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/metrics.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"

namespace fs = std::filesystem;
using namespace brrdf;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDarkCurrentEPerS = 3.0;  // a cooled CCD

// ---------------------------------------------------------------------------------------------
// The stand-in material: band-integrated bispectral BRRDF entries in sr⁻¹.
struct DemoMaterial {
  double reflectance(double nm) const { return 0.04 + 0.78 / (1.0 + std::exp(-(nm - 515.0) / 14.0)); }
  double absorption(double nm) const { return std::exp(-0.5 * std::pow((nm - 450.0) / 32.0, 2)); }
  double emission(double nm) const {  // per nm, integrates to 1
    return std::exp(-0.5 * std::pow((nm - 545.0) / 22.0, 2)) / (22.0 * std::sqrt(2 * kPi));
  }
  double quantumYield = 0.55;
  double coatF0 = 0.04;      // Schlick Fresnel of a clear coat, n ≈ 1.5
  double coatAlpha = 0.12;   // GGX roughness

  /// f(λo, λi; ωi, ωo) for the 20 nm bands of the pair set.
  double evaluate(const WavelengthPair& p, double cosI, double cosO, double cosH, double cosD) const {
    const double fresnelIn = coatF0 + (1 - coatF0) * std::pow(1 - cosI, 5);
    const double fresnelOut = coatF0 + (1 - coatF0) * std::pow(1 - cosO, 5);
    const double body = (1 - fresnelIn) * (1 - fresnelOut) / kPi;  // light through the coat twice
    double f;
    if (p.isDiagonal()) {
      const double a2 = coatAlpha * coatAlpha;
      const double d = cosH * cosH * (a2 - 1) + 1;
      const double ggx = a2 / (kPi * d * d);
      const double fresnelD = coatF0 + (1 - coatF0) * std::pow(1 - cosD, 5);
      f = body * reflectance(p.emissionNm) + fresnelD * ggx / (4 * cosI * cosO);
    } else {
      // Photons absorbed at λi re-emitted at λo with the emission shape (20 nm band), energy
      // scaled by λi/λo (Stokes loss).
      f = body * quantumYield * absorption(p.excitationNm) * emission(p.emissionNm) * 20.0 *
          p.excitationNm / p.emissionNm;
    }
    return f;
  }
};

// A camera with Poisson shot noise (Gaussian above 50 e-), read noise, full well and 16 bits.
struct DemoCamera {
  SensorNoiseModel model;
  double fullWellE = 240000;
  std::mt19937_64 rng{2010};
  DemoCamera() {
    model.conversionGainDnPerElectron = 0.25;
    model.readNoiseDn = std::sqrt(2.4 * 2.4 + 1.0 / 12);
    model.blackLevelDn = 100;
    model.saturationDn = static_cast<std::uint16_t>(100 + 0.95 * 0.25 * fullWellE);
  }
  std::uint16_t expose(double electrons) {
    double e;
    if (electrons < 50) {
      e = static_cast<double>(std::poisson_distribution<long long>(electrons)(rng));
    } else {
      e = std::max(0.0, electrons + std::sqrt(electrons) * std::normal_distribution<double>()(rng));
    }
    e = std::min(e, fullWellE);
    const double dn = std::round(100 + 0.25 * e + 2.4 * std::normal_distribution<double>()(rng));
    return static_cast<std::uint16_t>(std::clamp(dn, 0.0, 65535.0));
  }
};

void writePng(const fs::path& path, int width, int height, const std::vector<std::uint8_t>& rgb) {
  brrdf::client::writePngRgb8(path, width, height, rgb);
}

// A perceptual false-colour map (dark blue → yellow) for one scalar in [0, 1].
void falseColour(double t, std::uint8_t* rgb) {
  t = std::clamp(t, 0.0, 1.0);
  const double r = std::clamp(1.6 * t - 0.3, 0.0, 1.0), g = std::pow(t, 0.8),
               b = std::clamp(0.5 + 1.2 * t - 2.2 * t * t, 0.0, 1.0);
  rgb[0] = static_cast<std::uint8_t>(255 * r);
  rgb[1] = static_cast<std::uint8_t>(255 * g);
  rgb[2] = static_cast<std::uint8_t>(255 * b);
}

struct Options {
  fs::path out = "out/demo";
  int downscale = 4;  // 1360×1024 / 4
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) o.out = argv[++i];
    else if (a == "--downscale" && i + 1 < argc) o.downscale = std::stoi(argv[++i]);
    else if (a == "-h" || a == "--help") {
      std::puts("usage: brrdf-demo [--out DIR] [--downscale N]\n"
                "Measures a synthetic fluorescent sphere through the core pipeline and writes\n"
                "bispectral-spheres.png, render-d65.png, table-slice.png and summary.txt to DIR.");
      std::exit(0);
    } else {
      throw std::invalid_argument("unknown argument '" + a + "' (try --help)");
    }
  }
  if (o.downscale < 1 || o.downscale > 16) throw std::invalid_argument("--downscale must be 1…16");
  return o;
}

}  // namespace

int main(int argc, char** argv) try {
  const Options opt = parse(argc, argv);
  fs::create_directories(opt.out);
  const auto started = std::chrono::steady_clock::now();

  const PairSet pairs;
  const DemoMaterial material;
  DemoCamera camera;
  const AngularBinning binning(32);
  BinnedTable table(pairs.size(), binning.resolution());
  const std::vector<double> betasDeg{10, 40, 70, 100, 130, 160};
  // Exposure bracket: the paper's 1 ms … 16 s, in steps of 4× to keep the demo quick.
  std::vector<double> bracketUs;
  for (double t = 1000; t <= 16.4e6; t *= 4) bracketUs.push_back(t);
  // Photo-electrons per second per unit of f·cosθi: the source × filters × QE, brighter for
  // diagonal pairs whose filters overlap (here: one constant, calibrated away exactly below).
  const double electronsPerSPerUnit = 4.0e5;

  RigGeometry rig = RigGeometry::defaultRig(0);
  rig.camera = rig.camera.resizedTo(rig.camera.widthPx / opt.downscale, rig.camera.heightPx / opt.downscale);
  const int w = rig.camera.widthPx, h = rig.camera.heightPx;
  const auto npx = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);

  // Dark frames once per exposure time (docs/architecture.md §6), shared by every pair.
  std::vector<std::vector<std::uint16_t>> darks;
  for (double tUs : bracketUs) {
    std::vector<std::uint16_t> d(npx);
    for (auto& v : d) v = camera.expose(kDarkCurrentEPerS * tUs * 1e-6);
    darks.push_back(std::move(d));
  }

  double zSum = 0, zSum2 = 0;
  std::size_t zCount = 0;
  std::vector<std::vector<float>> tiles(pairs.size());  // radiance at β = 70°, for the picture
  std::vector<std::uint8_t> tileMask;
  for (const double beta : betasDeg) {
    rig.betaDeg = beta;
    const SphereView view = computeSphereView(rig);
    const BinIndexImage bins = computeBinIndexImage(rig, binning);
    std::vector<double> cosI(npx, 0), cosO(npx, 0), cosH(npx, 0), cosD(npx, 0);
    for (std::size_t i = 0; i < npx; ++i) {
      if (!view.mask[i]) continue;
      const Eigen::Vector3d n = view.normal[i].cast<double>(), wi = view.wi[i].cast<double>(),
                            wo = view.wo[i].cast<double>();
      const Eigen::Vector3d half = (wi + wo).normalized();
      cosI[i] = std::max(n.dot(wi), 1e-4);
      cosO[i] = std::max(n.dot(wo), 1e-4);
      cosH[i] = n.dot(half);
      cosD[i] = wi.dot(half);
    }
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      std::vector<double> truthDnPerS(npx, 0.0);
      for (std::size_t i = 0; i < npx; ++i)
        if (view.mask[i])
          truthDnPerS[i] = 0.25 * electronsPerSPerUnit * cosI[i] *
                           material.evaluate(pairs[p], cosI[i], cosO[i], cosH[i], cosD[i]);
      HdrMerger merger(w, h, camera.model);
      std::vector<std::uint16_t> frame(npx);
      for (std::size_t k = 0; k < bracketUs.size(); ++k) {
        const double tS = bracketUs[k] * 1e-6;
        for (std::size_t i = 0; i < npx; ++i)
          frame[i] = view.mask[i] ? camera.expose((truthDnPerS[i] / 0.25 + kDarkCurrentEPerS) * tS)
                                 : darks[k][i];
        merger.add(frame, darks[k], bracketUs[k]);
      }
      const HdrImage hdr = merger.result();
      // Calibration: radiance → f by the known per-pair scale and cosθi (the Spectralon step).
      std::vector<float> f(npx, 0.0f);
      for (std::size_t i = 0; i < npx; ++i) {
        if (!view.mask[i] || hdr.flags[i] != kHdrValid) continue;
        f[i] = static_cast<float>(hdr.radianceDnPerS[i] / (0.25 * electronsPerSPerUnit * cosI[i]));
        const double z = (double{hdr.radianceDnPerS[i]} - truthDnPerS[i]) /
                         std::sqrt(double{hdr.varianceDn2PerS2[i]});
        zSum += z;
        zSum2 += z * z;
        ++zCount;
      }
      table.accumulate(p, bins.bin, f, hdr.flags);
      if (beta == 70.0) {
        tiles[p] = hdr.radianceDnPerS;
        tileMask = view.mask;
      }
    }
    std::printf("β = %5.1f°: 170 pairs × %zu exposures merged and binned\n", beta, bracketUs.size());
  }

  // Score the binned table against the material evaluated at the bin centres.
  std::size_t measuredBins = 0, filledBins = 0;
  double residualNum = 0, residualDen = 0;
  const std::size_t refPair = *pairs.indexOf(560, 560);
  for (std::size_t b = 0; b < binning.binCount(); ++b) {
    if (table.state(refPair, b) != BinState::kMeasured) continue;
    ++measuredBins;
    const HalfDiff c = binning.binCentre(b);
    const auto [wi, wo] = fromHalfDiff(c, 0.0);
    if (wi.z() <= 0.05 || wo.z() <= 0.05) continue;
    const Eigen::Vector3d half = (wi + wo).normalized();
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const double truth = material.evaluate(pairs[p], wi.z(), wo.z(), half.z(), wi.dot(half));
      const double e = double{table.stats(p, b).mean} - truth;
      residualNum += e * e;
      residualDen += truth * truth;
    }
  }
  for (std::size_t p = 0; p < pairs.size(); ++p) filledBins += table.fillEmpty(p).filledBins;

  // --- picture 1: the bispectral matrix as spheres (paper Fig. 1, bottom) at β = 70° ---------
  // Each tile: the sphere's bounding box, every second pixel, with a 4 px gap between tiles.
  const Eigen::Vector2d centrePx = rig.camera.project(rig.sphereCentreMm);
  const int radiusPx = static_cast<int>(std::ceil(rig.camera.focalPx * rig.sphereRadiusMm /
                                                  rig.sphereCentreMm.norm())) + 2;
  const int stride = 2, gap = 4, cols = 18, rows = 17;
  const int tileSize = 2 * radiusPx / stride, pitch = tileSize + gap;
  const int cx = static_cast<int>(centrePx.x()) - radiusPx, cy = static_cast<int>(centrePx.y()) - radiusPx;
  double peak = 0;
  for (const auto& t : tiles)
    for (float v : t) peak = std::max(peak, double{v});
  const int gridW = cols * pitch, gridH = rows * pitch;
  std::vector<std::uint8_t> grid(static_cast<std::size_t>(gridW * gridH) * 3, 20);
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const int col = static_cast<int>(*pairs.excitationGrid().indexOf(pairs[p].excitationNm));
    const int row = static_cast<int>(*pairs.emissionGrid().indexOf(pairs[p].emissionNm));
    for (int y = 0; y < tileSize; ++y)
      for (int x = 0; x < tileSize; ++x) {
        const int sx = cx + x * stride, sy = cy + y * stride;
        if (sx < 0 || sy < 0 || sx >= w || sy >= h) continue;
        const auto src = static_cast<std::size_t>(sy * w + sx);
        if (!tileMask[src]) continue;
        // Log scale over 5 decades so weak fluorescence and the highlight both show.
        const double v = std::log10(std::max(double{tiles[p][src]}, peak * 1e-5) / peak) / 5.0 + 1.0;
        const auto dst = static_cast<std::size_t>((row * pitch + y) * gridW + col * pitch + x) * 3;
        falseColour(v, &grid[dst]);
      }
  }
  writePng(opt.out / "bispectral-spheres.png", gridW, gridH, grid);

  // --- picture 2: renderings from the table under D65, full bispectral vs reflection only ---
  rig.betaDeg = 40;
  const SphereView view = computeSphereView(rig);
  const BinIndexImage bins = computeBinIndexImage(rig, binning);
  const CieObserver& cmf = cie1931Observer();
  const SampledSpectrum& d65 = cieD65();
  double whiteY = 0;
  for (double lo = 400; lo <= 720; lo += 20) whiteY += d65(lo) * cmf.y(lo) * 20.0;
  std::vector<std::uint8_t> render(static_cast<std::size_t>(2 * w * h) * 3, 255);
  std::vector<Eigen::Vector3d> labFull(npx), labDiag(npx);
  for (std::size_t i = 0; i < npx; ++i) {
    if (!view.mask[i] || bins.bin[i] < 0) continue;
    const Eigen::VectorXf sample = table.sample(static_cast<std::size_t>(bins.bin[i]));
    Eigen::Vector3d full = Eigen::Vector3d::Zero(), diag = Eigen::Vector3d::Zero();
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const double lo = pairs[p].emissionNm;
      // L(λo) = Σ f(λo, λi) E(λi) cosθi; XYZ = Σ L(λo) cmf(λo) Δλ, relative to a white diffuser.
      const double radiance = double{sample[static_cast<Eigen::Index>(p)]} * d65(pairs[p].excitationNm) *
                              double{view.cosThetaI[i]} * kPi * 20.0 / whiteY;
      const Eigen::Vector3d xyz{radiance * cmf.x(lo), radiance * cmf.y(lo), radiance * cmf.z(lo)};
      full += xyz;
      if (pairs[p].isDiagonal()) diag += xyz;
    }
    labFull[i] = xyzToLab(full, srgbWhiteXyz());
    labDiag[i] = xyzToLab(diag, srgbWhiteXyz());
    const Eigen::Vector3d rgbFull = xyzToLinearSrgb(full), rgbDiag = xyzToLinearSrgb(diag);
    const std::size_t y = i / static_cast<std::size_t>(w), x = i % static_cast<std::size_t>(w);
    for (int c = 0; c < 3; ++c) {
      render[(y * 2 * static_cast<std::size_t>(w) + x) * 3 + static_cast<std::size_t>(c)] = encodeSrgb8(rgbFull[c]);
      render[(y * 2 * static_cast<std::size_t>(w) + x + static_cast<std::size_t>(w)) * 3 + static_cast<std::size_t>(c)] = encodeSrgb8(rgbDiag[c]);
    }
  }
  writePng(opt.out / "render-d65.png", 2 * w, h, render);
  double deltaE = 0;
  std::size_t deltaECount = 0;
  for (std::size_t i = 0; i < npx; ++i)
    if (view.mask[i] && bins.bin[i] >= 0) { deltaE += ciede2000(labFull[i], labDiag[i]); ++deltaECount; }

  // --- picture 3: a θh × θd slice of the 560/560 pair, measured vs filled ---------------------
  const int n = binning.resolution(), scale = 12;
  const Eigen::MatrixXf slice = table.slice(refPair, 2, n / 2);
  const float slicePeak = slice.maxCoeff();
  std::vector<std::uint8_t> sliceImg(static_cast<std::size_t>(2 * n * scale * n * scale) * 3, 0);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const std::size_t bin = binning.indexOf(r, c, n / 2);
      const bool measured = table.state(refPair, bin) == BinState::kMeasured;
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) {
          const auto row = static_cast<std::size_t>(r * scale + dy);
          std::uint8_t* left = &sliceImg[(row * static_cast<std::size_t>(2 * n * scale) + static_cast<std::size_t>(c * scale + dx)) * 3];
          falseColour(std::log10(std::max(double{slice(r, c)}, 1e-4) / double{slicePeak}) / 4.0 + 1.0, left);
          std::uint8_t* right = left + static_cast<std::size_t>(n * scale) * 3;
          right[0] = measured ? 240 : 60;
          right[1] = measured ? 200 : 90;
          right[2] = measured ? 60 : 160;
        }
    }
  writePng(opt.out / "table-slice.png", 2 * n * scale, n * scale, sliceImg);

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const double meanZ = zSum / static_cast<double>(zCount);
  const double sdZ = std::sqrt(zSum2 / static_cast<double>(zCount) - meanZ * meanZ);
  std::ostringstream summary;
  summary << "brrdf-demo: synthetic fluorescent yellow paint under clear coat, core pipeline only\n"
          << "  turntable angles β: 10 40 70 100 130 160°, 170 wavelength pairs each, "
          << bracketUs.size() << "-exposure HDR series (1 ms … 16 s, ×4 steps)\n"
          << "  camera " << w << "×" << h << " px, table 32³ bins\n\n"
          << "HDR merge vs truth over " << zCount << " sphere pixels: z-score mean " << meanZ
          << ", sd " << sdZ << " (a calibrated variance gives 0 and 1)\n"
          << "table: " << measuredBins << " of " << binning.binCount()
          << " bins measured for 560/560 nm; " << filledBins << " bins filled by diffusion over all pairs\n"
          << "residual energy of measured bins vs the material at bin centres: "
          << residualNum / residualDen << " (binning a sloped BRDF into finite bins accounts for most)\n"
          << "mean CIEDE2000 between the bispectral and the reflection-only D65 rendering: "
          << deltaE / static_cast<double>(deltaECount) << " (what ignoring fluorescence costs)\n"
          << "run time " << seconds << " s\n\n"
          << "bispectral-spheres.png  the sphere at β = 70° for every (λo row, λi column) pair, log scale\n"
          << "render-d65.png          left: full bispectral table under D65; right: diagonal only\n"
          << "table-slice.png         560/560 nm, θh rows × θd columns at φd = π/2; right: measured (yellow) vs filled (blue)\n";
  std::ofstream(opt.out / "summary.txt") << summary.str();
  std::printf("\n%s", summary.str().c_str());
  std::printf("\nwrote %s\n", fs::absolute(opt.out).c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "brrdf-demo: %s\n", e.what());
  return 1;
}
