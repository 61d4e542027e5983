// test_scene_render.cpp — scenes, illuminant files, ground-truth tables, the representation
// choice on shipped materials, comparison sheets.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <catch2/catch.hpp>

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
  const ImageDifference again = deltaE00(renderSphere(full, day.lights, 48, 1), renderSphere(mine, day.lights, 48, 1));
  INFO("daylight pick " << d.chosenName << ": reported " << d.scores[d.chosen].meanDeltaE << ", recomputed " << again.mean);
  CHECK(again.mean == Approx(d.scores[d.chosen].meanDeltaE).epsilon(1e-6));
  CHECK(again.p99 == Approx(d.scores[d.chosen].p99DeltaE).epsilon(1e-6));
  CHECK(again.mean <= 1.0);
  // The same for a candidate that misses: RGB×RGB's error under daylight, recomputed.
  const std::vector<XyzTable> rgb9{XyzTable(candidates[1].xyzWeights(pairs, w), candidates[1].channels, t.hasData, t.resolution)};
  const ImageDifference miss = deltaE00(renderSphere(full, day.lights, 48, 1), renderSphere(rgb9, day.lights, 48, 1));
  CHECK(miss.mean > 1.0);
  CHECK(miss.mean == Approx(d.scores[1].meanDeltaE).epsilon(1e-6));
  // The smallest within tolerance: everything smaller misses it.
  for (std::size_t k = 0; k < d.scores.size(); ++k)
    if (d.scores[k].bytes < d.scores[d.chosen].bytes) CHECK_FALSE(d.scores[k].withinTolerance);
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
  const SphereImage img = renderSphere(d65, light, 41, 1);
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
  const SheetResult r = writeComparisonSheet(pairs, t, "orange", {builtinScene("incandescent", 32), builtinScene("uva", 32)}, dir / "orange");
  CHECK(fs::file_size(r.png) > 1000);
  std::ifstream md(r.markdown);
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  CHECK(text.find("## incandescent") != std::string::npos);
  CHECK(text.find("## uva") != std::string::npos);
  CHECK(text.find("| RGB×RGB |") != std::string::npos);
  REQUIRE(r.choices.size() == 2);
  CHECK(r.choices[1].scores.size() == 16);
  fs::remove_all(dir);
}
