// test_scene_render.cpp — scenes, illuminant files, ground-truth tables, the representation
// choice on shipped materials, comparison sheets.
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfStringAttribute.h>
#include <catch2/catch.hpp>

#include "brrdf/client/exports.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/colour.hpp"

using namespace brrdf;
using namespace brrdf::client;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("brrdf-scene-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void writeText(const fs::path& file, const std::string& text) { std::ofstream(file) << text; }

/// The paper's comparison (Fig. 14): RGB, RGB×RGB, spectral and the bispectral table.
std::vector<Representation> papersComparison(const PairSet& pairs, const TableData& t) {
  return {rgbRepresentation(pairs, t, cieD65()), rgbXrgbRepresentation(pairs, t, cieD65()), spectralRepresentation(pairs, t, cieD65()),
          bispectralRepresentation(pairs, t)};
}

}  // namespace

TEST_CASE("scene render: fluorescent-yellow under UV-A needs the bispectral table, and under daylight the pick is recomputed", "[render]") {
  const PairSet pairs;
  const TableData t = materialTruthTable("fluorescent-yellow", 16);
  const std::vector<Representation> candidates = papersComparison(pairs, t);
  const RepresentationChoice uv = chooseRepresentation(pairs, t, candidates, builtinScene("uva", 48));
  for (const RepresentationScore& s : uv.scores) INFO(s.name << " mean ΔE00 " << s.meanDeltaE);
  CHECK(uv.scores[1].meanDeltaE > 10.0);  // RGB×RGB
  CHECK(uv.scores[2].meanDeltaE > 10.0);  // spectral: the glow is gone
  CHECK(uv.chosen == 3);
  CHECK(uv.chosenName == "bispectral");

  // Under daylight: the choice and its score against an independent rendering of the pick.
  const RenderScene day = builtinScene("daylight", 48);
  const RepresentationChoice d = chooseRepresentation(pairs, t, candidates, day);
  REQUIRE(d.chosen < candidates.size());
  const Representation& pick = candidates[d.chosen];
  const PairWeights w = pairWeights(pairs, day.illuminants.front());
  const std::vector<XyzTable> full{XyzTable(w, t.means, t.hasData, t.resolution)};
  const std::vector<XyzTable> mine{XyzTable(pick.xyzWeights(pairs, w), pick.channels, t.hasData, t.resolution)};
  const ImageDifference again = deltaE00(renderSphere(full, day.lights, 48), renderSphere(mine, day.lights, 48));
  INFO("daylight pick " << d.chosenName << ": reported " << d.scores[d.chosen].meanDeltaE << ", recomputed " << again.mean);
  CHECK(again.mean == Approx(d.scores[d.chosen].meanDeltaE).epsilon(1e-6));
  CHECK(again.p99 == Approx(d.scores[d.chosen].p99DeltaE).epsilon(1e-6));
  CHECK(again.mean <= 1.0);
  // The same for a candidate that misses: RGB×RGB's error under daylight, recomputed.
  const std::vector<XyzTable> rgb9{XyzTable(candidates[1].xyzWeights(pairs, w), candidates[1].channels, t.hasData, t.resolution)};
  const ImageDifference miss = deltaE00(renderSphere(full, day.lights, 48), renderSphere(rgb9, day.lights, 48));
  CHECK(miss.mean > 1.0);
  CHECK(miss.mean == Approx(d.scores[1].meanDeltaE).epsilon(1e-6));
  // The smallest within tolerance: everything smaller misses it.
  for (std::size_t k = 0; k < d.scores.size(); ++k)
    if (d.scores[k].bytes < d.scores[d.chosen].bytes) CHECK_FALSE(d.scores[k].withinTolerance);
}

TEST_CASE("scene render: the threaded row runner renders what one thread does", "[render]") {
  const PairSet pairs;
  const TableData t = materialTruthTable("speckled", 8);
  const std::vector<XyzTable> tables{XyzTable(pairWeights(pairs, cieD65()), t.means, t.hasData, t.resolution)};
  const RenderScene day = builtinScene("daylight", 45);
  const SphereImage one = renderSphere(tables, day.lights, 45);
  for (unsigned threads : {2u, 3u, 0u}) CHECK(renderSphere(tables, day.lights, 45, threadedRows(threads)).xyz == one.xyz);
}

TEST_CASE("scene render: a non-fluorescent shipped material renders the same spectrally as bispectrally", "[render]") {
  const PairSet pairs;
  const TableData t = materialTruthTable("glossy-paint", 16);
  const std::vector<Representation> spectral{spectralRepresentation(pairs, t, cieD65())};
  for (const char* name : {"daylight", "incandescent", "fluorescent", "white-led"}) {
    INFO(name);
    CHECK(chooseRepresentation(pairs, t, spectral, builtinScene(name, 40)).scores[0].maxDeltaE < 1e-3);
  }
  // And the white diffuser, rendered bispectrally under D65, is the display's white.
  const TableData white = materialTruthTable("spectralon", 16);
  const std::vector<XyzTable> d65{XyzTable(pairWeights(pairs, cieD65()), white.means, white.hasData, white.resolution)};
  const std::vector<DirectionalLight> light{rigLight(0.0)};
  const SphereImage img = renderSphere(d65, light, 41);
  const Eigen::Vector2d xy = *xyChromaticity(img.xyz[20 * 41 + 20].cast<double>());
  CHECK(xy.x() == Approx(0.3127).margin(2e-3));
  CHECK(xy.y() == Approx(0.3290).margin(2e-3));
}

TEST_CASE("scene render: scene files and spectral files, and their errors named", "[render]") {
  const fs::path dir = freshDir("files");
  writeText(dir / "lamp.csv", "# a lamp\nwavelength_nm,value\n380,0.5\n500,1.0\n780,2.0\n");
  writeText(dir / "scene.toml",
            "name = \"desk\"\nsize_px = 40\n[[illuminant]]\nname = \"lamp\"\nspectrum = \"lamp.csv\"\n"
            "[[illuminant]]\nname = \"uv\"\nspectrum = \"led:385:12\"\n"
            "[[light]]\nilluminant = \"lamp\"\nbeta_deg = 30\n[[light]]\nilluminant = \"uv\"\ndirection = [0, 1, -1]\nscale = 0.5\n"
            "[environment]\nsky = \"lamp\"\nsamples = 64\n");
  const RenderScene s = readSceneFile(dir / "scene.toml");
  CHECK(s.name == "desk");
  CHECK(s.sizePx == 40);
  REQUIRE(s.illuminants.size() == 2);
  CHECK(s.illuminants[0](500.0) == Approx(1.0));
  CHECK(s.illuminants[0](640.0) == Approx(1.5));
  CHECK(s.lights.size() == 2 + 64);
  CHECK(s.lights[1].illuminant == 1);
  CHECK(s.lights[1].towardsLight.norm() == Approx(1.0));

  writeText(dir / "typo.toml", "[[illuminant]]\nname = \"a\"\nspectrum = \"d65\"\n[[light]]\nilluminant = \"a\"\nbeta = 30\n");
  CHECK_THROWS_WITH(readSceneFile(dir / "typo.toml"), Catch::Contains("unknown key 'light[0].beta'"));
  writeText(dir / "undefined.toml", "[[illuminant]]\nname = \"a\"\nspectrum = \"d65\"\n[[light]]\nilluminant = \"b\"\nbeta_deg = 30\n");
  CHECK_THROWS_WITH(readSceneFile(dir / "undefined.toml"), Catch::Contains("'b', which is not defined"));
  writeText(dir / "nolight.toml", "[[illuminant]]\nname = \"a\"\nspectrum = \"planck:3000\"\n");
  CHECK_THROWS_WITH(readSceneFile(dir / "nolight.toml"), Catch::Contains("no [[light]]"));
  // An area light alone is a light: kept as a disc for the still life, seen by a sphere as its samples.
  writeText(dir / "area.toml", "[[illuminant]]\nname = \"lamp\"\nspectrum = \"a\"\n"
                               "[[area_light]]\nilluminant = \"lamp\"\nposition = [2, 6, -3]\nradius = 1.5\nscale = 2\nsamples = 12\n");
  const RenderScene area = readSceneFile(dir / "area.toml");
  REQUIRE(area.areaLights.size() == 1);
  CHECK(area.lights.empty());
  CHECK(area.areaLights[0].centre.isApprox(Eigen::Vector3d(2, 6, -3)));
  CHECK(area.areaLights[0].radius == 1.5);
  CHECK(area.sphereLights().size() == 12);
  writeText(dir / "area-bad.toml", "[[illuminant]]\nname = \"lamp\"\nspectrum = \"a\"\n[[area_light]]\nradius = 1\n");
  CHECK_THROWS_WITH(readSceneFile(dir / "area-bad.toml"), Catch::Contains("area_light[0] needs position"));
  writeText(dir / "area-typo.toml", "[[illuminant]]\nname = \"lamp\"\nspectrum = \"a\"\n[[area_light]]\nposition = [0, 5, 0]\nradus = 1\n");
  CHECK_THROWS_WITH(readSceneFile(dir / "area-typo.toml"), Catch::Contains("unknown key 'area_light[0].radus'"));
  writeText(dir / "bad.csv", "400,1\n390,2\n");
  CHECK_THROWS_WITH(readSpectrumFile(dir / "bad.csv"), Catch::Contains("line 2") && Catch::Contains("increase"));
  CHECK_THROWS_WITH(illuminantByName("led:9000:10"), Catch::Contains("peak"));
  CHECK_THROWS_WITH(illuminantByName("candle"), Catch::Contains("'candle'"));
  CHECK_THROWS_WITH(builtinScene("moonlight", 32), Catch::Contains("daylight"));
  CHECK_THROWS_WITH(materialTruthTable("no-such-material", 8), Catch::Contains("no-such-material"));
  fs::remove_all(dir);
}

TEST_CASE("scene render: a comparison sheet is written with every scene's scores", "[render]") {
  const fs::path dir = freshDir("sheet");
  const PairSet pairs;
  const TableData t = materialTruthTable("fluorescent-orange", 12);
  const SheetResult r = writeComparisonSheet(pairs, t, candidateRepresentations(pairs, t, cieD65()), "orange",
                                             {builtinScene("incandescent", 32), builtinScene("uva", 32)}, dir / "orange");
  CHECK(fs::file_size(r.png) > 1000);
  std::ifstream md(r.markdown);
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  CHECK(text.find("## incandescent") != std::string::npos);
  CHECK(text.find("## uva") != std::string::npos);
  CHECK(text.find("| RGB×RGB |") != std::string::npos);
  // The chart of size against error, drawn as the report's figures are (PNG, PDF, SVG).
  CHECK(r.chart.filename().string().find("-chart.png") != std::string::npos);
  CHECK(fs::file_size(r.chart) > 1000);
  for (const char* ext : {".pdf", ".svg"}) CHECK(fs::exists(fs::path(r.chart).replace_extension(ext)));
  CHECK(text.find("-chart.png)") != std::string::npos);
  REQUIRE(r.choices.size() == 2);
  CHECK(r.choices[1].scores.size() == 16);
  fs::remove_all(dir);
}

TEST_CASE("exports: the bispectral table export round-trips, and refuses what it is not", "[render][export]") {
  const fs::path dir = freshDir("export");
  const PairSet pairs;
  const TableData t = materialTruthTable("fluorescent-yellow", 8);
  writeTableExport(dir / "y.brrdf", pairs, t, "fluorescent-yellow \"truth\"");
  const TableExport back = readTableExport(dir / "y.brrdf");
  CHECK(back.pairs.size() == pairs.size());
  CHECK(back.table.resolution == 8);
  CHECK(back.table.hasData == t.hasData);
  for (std::size_t p = 0; p < pairs.size(); ++p) REQUIRE(back.table.means[p] == t.means[p]);  // bit for bit
  CHECK(back.description.find("fluorescent-yellow") == 0);
  // Truncated, and not an export at all.
  fs::resize_file(dir / "y.brrdf", fs::file_size(dir / "y.brrdf") - 100);
  CHECK_THROWS_WITH(readTableExport(dir / "y.brrdf"), Catch::Contains("truncated"));
  writeText(dir / "junk.brrdf", "hello\n");
  CHECK_THROWS_WITH(readTableExport(dir / "junk.brrdf"), Catch::Contains("not a bispectral table export"));
  fs::remove_all(dir);
}

namespace {

/// A MERL BRDF file read as the format is published (Matusik et al. 2003, "A Data-Driven
/// Reflectance Model", and MERL's BRDFRead.cpp): int32 dims (90, 90, 180), then red, green, blue
/// planes of float64, each multiplied by its scale on reading.
struct MerlFile {
  int dims[3] = {0, 0, 0};
  std::vector<double> values;
  double at(int channel, double thetaH, double thetaD, double phiD) const {
    const double halfPi = std::acos(-1.0) / 2;
    int ih = thetaH <= 0 ? 0 : static_cast<int>(std::sqrt(thetaH / halfPi * 90.0 * 90.0));
    ih = std::clamp(ih, 0, 89);
    const int id = std::clamp(static_cast<int>(thetaD / halfPi * 90.0), 0, 89);
    if (phiD < 0) phiD += std::acos(-1.0);
    const int ip = std::clamp(static_cast<int>(phiD / std::acos(-1.0) * 180.0), 0, 179);
    const std::size_t n = 90 * 90 * 180, cell = static_cast<std::size_t>(ip + 180 * (id + 90 * ih));
    const double scale[3] = {1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0};
    return values[static_cast<std::size_t>(channel) * n + cell] * scale[channel];
  }
};

MerlFile readMerl(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  MerlFile m;
  in.read(reinterpret_cast<char*>(m.dims), sizeof m.dims);
  const std::size_t n = static_cast<std::size_t>(m.dims[0]) * m.dims[1] * m.dims[2];
  m.values.resize(3 * n);
  in.read(reinterpret_cast<char*>(m.values.data()), static_cast<std::streamsize>(m.values.size() * sizeof(double)));
  REQUIRE(in);
  return m;
}

}  // namespace

TEST_CASE("exports: the diagonal as a MERL binary BRDF loads with a reader written from the format's description", "[render][export]") {
  const fs::path dir = freshDir("merl");
  const PairSet pairs;
  // The white diffuser: 1/π·ρ in every channel, wherever the table has data.
  const TableData white = materialTruthTable("spectralon", 8);
  writeMerlDiagonal(dir / "white.binary", pairs, white);
  CHECK(fs::file_size(dir / "white.binary") == 12 + 3 * 90 * 90 * 180 * 8);
  const MerlFile m = readMerl(dir / "white.binary");
  CHECK(m.dims[0] == 90);
  CHECK(m.dims[1] == 90);
  CHECK(m.dims[2] == 180);
  const double r = m.at(0, 0.3, 0.2, 1.0), g = m.at(1, 0.3, 0.2, 1.0), b = m.at(2, 0.3, 0.2, 1.0);
  INFO("spectralon at (0.3, 0.2, 1.0): " << r << " " << g << " " << b);
  CHECK(r == Approx(g).epsilon(0.01));
  CHECK(b == Approx(g).epsilon(0.01));
  CHECK(g * std::acos(-1.0) > 0.95);  // Spectralon: ρ ≈ 0.99
  CHECK(g * std::acos(-1.0) < 1.0);
  // A coloured, glossy one: a cell equals linear sRGB of the table's diagonal under D65 / π,
  // computed here from the pair weights and the lookup at the cell's centre.
  const TableData orange = materialTruthTable("fluorescent-orange", 8);
  writeMerlDiagonal(dir / "orange.binary", pairs, orange);
  const MerlFile o = readMerl(dir / "orange.binary");
  const PairWeights w = pairWeights(pairs, cieD65());
  std::vector<std::vector<float>> diag;
  Eigen::Matrix3Xd wd(3, 17);
  int k = 0;
  for (std::size_t p : pairs.diagonalIndices()) diag.push_back(orange.means[p]), wd.col(k++) = w.xyz.col(static_cast<Eigen::Index>(p));
  const XyzTable xyz(wd, diag, orange.hasData, orange.resolution);
  for (const auto& [ih, id, ip] : {std::array<int, 3>{10, 20, 30}, std::array<int, 3>{40, 50, 170}, std::array<int, 3>{2, 5, 90}}) {
    const double th = std::pow((ih + 0.5) / 90.0, 2) * std::acos(-1.0) / 2, td = (id + 0.5) / 90.0 * std::acos(-1.0) / 2,
                 pd = (ip + 0.5) / 180.0 * std::acos(-1.0);
    const Eigen::Vector3d rgb = xyzToLinearSrgb(xyz.at(HalfDiff{th, td, pd}).xyz.cast<double>()) / std::acos(-1.0);
    for (int c = 0; c < 3; ++c) CHECK(o.at(c, th, td, pd) == Approx(rgb[c]).epsilon(1e-5));
  }
  // The orange is red: its red channel above its blue off the highlight.
  CHECK(o.at(0, 0.6, 0.3, 1.0) > 3 * o.at(2, 0.6, 0.3, 1.0));
  // One band in all three channels.
  writeMerlDiagonal(dir / "band.binary", pairs, orange, 10);
  const MerlFile band = readMerl(dir / "band.binary");
  CHECK(band.at(0, 0.6, 0.3, 1.0) == Approx(band.at(2, 0.6, 0.3, 1.0)).epsilon(1e-9));
  CHECK_THROWS_WITH(writeMerlDiagonal(dir / "x.binary", pairs, orange, 40), Catch::Contains("band 40"));
  fs::remove_all(dir);
}

TEST_CASE("exports: a rendering as OpenEXR reads back channel for channel", "[render][export]") {
  const fs::path dir = freshDir("exr");
  const PairSet pairs;
  const TableData t = materialTruthTable("fluorescent-orange", 8);
  const std::vector<XyzTable> tables{XyzTable(pairWeights(pairs, cieD65()), t.means, t.hasData, t.resolution)};
  const std::vector<DirectionalLight> light{rigLight(30.0)};
  const SphereImage img = renderSphere(tables, light, 40);
  writeSphereExr(img, dir / "o.exr");
  Imf::InputFile in((dir / "o.exr").string().c_str());
  const Imath::Box2i window = in.header().dataWindow();
  REQUIRE(window.max.x - window.min.x + 1 == 40);
  std::vector<float> y(40 * 40), r(40 * 40), coverage(40 * 40);
  Imf::FrameBuffer frame;
  frame.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(y.data()), sizeof(float), 40 * sizeof(float)));
  frame.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(r.data()), sizeof(float), 40 * sizeof(float)));
  frame.insert("coverage", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(coverage.data()), sizeof(float), 40 * sizeof(float)));
  in.setFrameBuffer(frame);
  in.readPixels(window.min.y, window.max.y);
  for (std::size_t i = 0; i < y.size(); ++i) {
    REQUIRE(y[i] == img.xyz[i].y());
    REQUIRE(r[i] == Approx(xyzToLinearSrgb(img.xyz[i].cast<double>()).x()).margin(1e-6));
    REQUIRE(coverage[i] == (img.onSphere[i] ? img.coverage[i] : 0.0f));
  }
  fs::remove_all(dir);
}

TEST_CASE("exports: every representation's file reads back to the channels it was made of", "[render][export]") {
  const fs::path dir = freshDir("rep");
  const PairSet pairs;
  const TableData t = materialTruthTable("speckled", 8);
  for (const Representation& r : candidateRepresentations(pairs, t, cieD65(), 2)) {
    INFO(r.name());
    writeRepresentation(dir / "r.brrdfrep", pairs, t, r, "speckled");
    PairSet readPairs;
    TableData shape;
    const Representation back = readRepresentation(dir / "r.brrdfrep", readPairs, shape);
    CHECK(back.kind == r.kind);
    CHECK(back.terms == r.terms);
    CHECK(shape.hasData == t.hasData);
    CHECK(readPairs.size() == pairs.size());
    // The file holds the compact form: its size is the representation's (+ header and flags).
    CHECK(fs::file_size(dir / "r.brrdfrep") < r.bytes + t.hasData.size() + 8192);
    REQUIRE(back.channels.size() == r.channels.size());
    for (std::size_t k = 0; k < r.channels.size(); ++k)
      for (std::size_t b = 0; b < t.hasData.size(); ++b) {
        const float want = r.channels[k].empty() ? 0.0f : r.channels[k][b];
        REQUIRE(back.channels[k][b] == Approx(want).margin(1e-5 * (1.0 + std::abs(want))));
      }
  }
  writeText(dir / "junk.brrdfrep", "BRRDFTABLE 1\n");
  PairSet p2;
  TableData s2;
  CHECK_THROWS_WITH(readRepresentation(dir / "junk.brrdfrep", p2, s2), Catch::Contains("not a representation file"));
  fs::remove_all(dir);
}

TEST_CASE("scene render: the still life shows the glow under UV-A only where the representation keeps it", "[render]") {
  const fs::path dir = freshDir("still-life");
  const PairSet pairs;
  const TableData t = materialTruthTable("fluorescent-yellow", 16);
  const std::vector<Representation> candidates = candidateRepresentations(pairs, t, cieD65(), 2);
  const std::vector<std::string> shown{"bispectral", "RGB×RGB", "spectral", "RGB"};
  const StillLifeResult uv = writeStillLife(pairs, t, candidates, shown, builtinScene("uva", 32), 200, dir / "uva.png");
  CHECK(fs::file_size(dir / "uva.png") > 1000);
  CHECK(uv.widthPx == 200);
  REQUIRE(uv.meanY.size() == 4);
  INFO("mean Y under UV-A: bispectral " << uv.meanY[0] << ", RGB×RGB " << uv.meanY[1] << ", spectral " << uv.meanY[2] << ", RGB " << uv.meanY[3]);
  // The glow: the bispectral sphere re-emits visible light; the diagonal-only models see the UV as nothing.
  CHECK(uv.meanY[0] > 0);
  CHECK(uv.meanY[2] < 0.01 * uv.meanY[0]);
  CHECK(uv.meanY[3] < 0.01 * uv.meanY[0]);
  CHECK(std::abs(uv.meanY[1] - uv.meanY[0]) > 0.2 * uv.meanY[0]);  // RGB×RGB gets the amount wrong
  // Under D65, which it was folded for, the spectral model renders as the bispectral table: the
  // same place in the row (each place sees the light and the camera at its own angles).
  RenderScene d65;
  d65.name = "d65";
  d65.illuminants = {cieD65()};
  d65.lights = {DirectionalLight{Eigen::Vector3d(0.3, 0.8, -0.5).normalized(), 0, 1.0}};
  const StillLifeResult day = writeStillLife(pairs, t, candidates, {"bispectral", "spectral"}, d65, 160, dir / "day.png");
  const StillLifeResult swapped = writeStillLife(pairs, t, candidates, {"spectral", "bispectral"}, d65, 160, dir / "day2.png");
  INFO("mean Y under D65, left: bispectral " << day.meanY[0] << ", spectral " << swapped.meanY[0]);
  CHECK(swapped.meanY[0] == Approx(day.meanY[0]).epsilon(1e-4));
  CHECK(swapped.meanY[1] == Approx(day.meanY[1]).epsilon(1e-4));
  CHECK_THROWS_WITH(writeStillLife(pairs, t, candidates, {"PCA n=9"}, builtinScene("uva", 32), 100, dir / "x.png"),
                    Catch::Contains("'PCA n=9'"));
  fs::remove_all(dir);
}

TEST_CASE("scene render: spectral OpenEXR channels hold the light leaving per emission band", "[render]") {
  const fs::path dir = freshDir("spectral-exr");
  const PairSet pairs;
  const std::vector<DirectionalLight> light{rigLight(0.0)};  // light and camera on the axis: the centre pixel faces both
  const std::size_t centre = 20 * 41 + 20;
  // A white diffuser reads the light's own shape, E(λo) / Ē, at normal incidence.
  const TableData white = materialTruthTable("spectralon", 16);
  const SpectralPlanes w = renderSpectralPlanes(pairs, white, cieIlluminantA(), light, 41);
  REQUIRE(w.wavelengthsNm.size() == pairs.emissionGrid().size());
  const PairWeights a = pairWeights(pairs, cieIlluminantA());
  const double meanE = a.excitation.mean();
  for (std::size_t o = 0; o < w.planes.size(); ++o) {
    const std::size_t i = *pairs.excitationGrid().indexOf(w.wavelengthsNm[o]);
    INFO(w.wavelengthsNm[o] << " nm");
    // Spectralon's reflectance is 0.95…0.99: within 6 % of the light's shape.
    CHECK(w.planes[o][centre] == Approx(a.excitation[static_cast<Eigen::Index>(i)] / meanE).epsilon(0.06));
  }
  // Under UV-A a non-fluorescent white is dark in the visible; fluorescent-yellow glows at its emission.
  const SpectralPlanes dark = renderSpectralPlanes(pairs, white, uvaBlackLight(), light, 41);
  const TableData yellow = materialTruthTable("fluorescent-yellow", 16);
  const SpectralPlanes glow = renderSpectralPlanes(pairs, yellow, uvaBlackLight(), light, 41);
  double darkVisible = 0, glowVisible = 0;
  for (std::size_t o = 0; o < glow.planes.size(); ++o)
    if (glow.wavelengthsNm[o] >= 480) darkVisible += dark.planes[o][centre], glowVisible += glow.planes[o][centre];
  INFO("visible (≥ 480 nm) sum under UV-A: spectralon " << darkVisible << ", fluorescent-yellow " << glowVisible);
  CHECK(glowVisible > 20 * darkVisible);
  CHECK(glowVisible > 0.01);

  // Written beside X Y Z R G B coverage with Fichet et al.'s names, read back exactly.
  const std::vector<XyzTable> tables{XyzTable(pairWeights(pairs, uvaBlackLight()), yellow.means, yellow.hasData, yellow.resolution)};
  const SphereImage img = renderSphere(tables, light, 41);
  writeSphereExr(img, dir / "s.exr", &glow);
  Imf::InputFile in((dir / "s.exr").string().c_str());
  CHECK(in.header().findTypedAttribute<Imf::StringAttribute>("spectralLayoutVersion") != nullptr);
  CHECK(in.header().channels().findChannel("S0.400nm") != nullptr);
  CHECK(in.header().channels().findChannel("S0.720nm") != nullptr);
  CHECK(in.header().channels().findChannel("X") != nullptr);
  std::vector<float> s560(41 * 41);
  Imf::FrameBuffer frame;
  frame.insert("S0.560nm", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(s560.data()), sizeof(float), 41 * sizeof(float)));
  in.setFrameBuffer(frame);
  in.readPixels(0, 40);
  const std::size_t k560 = *pairs.emissionGrid().indexOf(560.0);
  for (std::size_t i = 0; i < s560.size(); ++i) REQUIRE(s560[i] == glow.planes[k560][i]);
  fs::remove_all(dir);
}

TEST_CASE("scene render: no band leaves more than a perfect diffuser's, except where fluorescence adds at longer wavelengths", "[render]") {
  const PairSet pairs;
  const std::vector<DirectionalLight> light{rigLight(30.0)};
  TableData diffuser = materialTruthTable("spectralon", 16);
  for (std::size_t p = 0; p < pairs.size(); ++p)  // the perfect diffuser: 1/π on the diagonal, nothing off it
    for (float& v : diffuser.means[p]) v = pairs[p].isDiagonal() && v > 0 ? static_cast<float>(1.0 / std::numbers::pi) : 0.0f;
  // Matte, no coat: a day-glo dye absorbing ~540, emitting ~615 nm — as a Lambertian body. (The
  // shipped day-glo red is a scattering medium, whose radiance may exceed a perfect diffuser's
  // at some geometries by a few per cent — a conservative medium's face-on peak is H(1)²/8 =
  // 1.057 of it — while its albedo stays ≤ 1: tests/sim/test_medium.cpp.)
  const fs::path dir = fs::temp_directory_path() / ("brrdf-diffuser-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    std::ifstream shipped(std::string(BRRDF_MATERIALS_DIR) + "/dayglo-red.toml");
    std::ofstream lambertian(dir / "dayglo-lambertian.toml");
    for (std::string line; std::getline(shipped, line);)
      if (line.rfind("scattering", 0) != 0) lambertian << line << "\n";
  }
  const TableData paper = materialTruthTable((dir / "dayglo-lambertian.toml").string(), 16);
  fs::remove_all(dir);
  TableData reflectionOnly = paper;
  for (std::size_t p = 0; p < pairs.size(); ++p)
    if (!pairs[p].isDiagonal()) std::fill(reflectionOnly.means[p].begin(), reflectionOnly.means[p].end(), 0.0f);
  const SpectralPlanes white = renderSpectralPlanes(pairs, diffuser, cieD65(), light, 41);
  const SpectralPlanes full = renderSpectralPlanes(pairs, paper, cieD65(), light, 41);
  const SpectralPlanes reflected = renderSpectralPlanes(pairs, reflectionOnly, cieD65(), light, 41);
  double firstExcess = 0;  // the shortest band where the paper outshines the diffuser
  std::size_t pixels = 0;
  for (std::size_t o = 0; o < full.planes.size(); ++o)
    for (std::size_t i = 0; i < full.planes[o].size(); ++i) {
      const double w = white.planes[o][i];
      if (!(w > 1e-3)) continue;  // off the sphere or unlit
      ++pixels;
      REQUIRE(reflected.planes[o][i] <= w * (1 + 1e-4));  // reflection alone: never above the diffuser
      if (full.planes[o][i] > w * 1.001 && firstExcess == 0) firstExcess = full.wavelengthsNm[o];
    }
  INFO("the day-glo paint first outshines the perfect diffuser at " << firstExcess << " nm");
  CHECK(pixels > 1000);
  // Brighter than white — day-glo's point — and only where the dye emits, longer than it absorbs.
  CHECK(firstExcess >= 580);
  CHECK(firstExcess <= 660);
}
