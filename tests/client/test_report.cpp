// test_report.cpp — brrdfctl report / render (client/report.hpp): session files built from the
// simulator's ground truth with known per-pair scales and perturbed "reconstructed" bins.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "brrdf/client/report.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace fs = std::filesystem;
namespace st = brrdf::store;
using brrdf::client::ReportOptions;
using brrdf::client::ReportResult;
using brrdf::client::RenderOptions;

namespace {

const fs::path kMaterials = BRRDF_MATERIALS_DIR;

fs::path freshDir(const std::string& name) {
  // Under the system temp dir, so running the binary from a source checkout leaves nothing there.
  const fs::path dir = fs::temp_directory_path() / "brrdf-report-test" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

struct SampleSpec {
  std::string material = "fluorescent-yellow";
  int n = 8;
  bool scaled = true;             // per-pair scales s_p = 50 · (1 + 0.25 p)
  int reconstructedEvery = 5;     // every k-th truth bin becomes state 3 (0: none)
  double perturbation = 0.1;      // reconstructed bins: truth · s · (1 + δ)
  int filledEvery = 0;            // every k-th other truth bin becomes state 2 (0: none)
  double fillError = 0.2;         // filled bins: truth · s · (1 − ε)
  bool simulatorDevices = true;
  double fullPlanRigTimeS = 0;
  bool pca = true;
  /// A calibrated session: the file names a calibration, the table is the truth freed of the
  /// crosstalk (in sr⁻¹) times calibrationError.
  bool calibrated = false;
  double calibrationError = 1.0;
  /// An emission band (720 nm) beyond the excitation grid: no diagonal pair to fold it into.
  bool emissionBeyond = false;
};

struct Sample {
  fs::path file;
  brrdf::PairSet pairs;
  brrdf::BinnedTable truth;
  std::vector<std::vector<std::uint8_t>> state;
};

brrdf::PairSet smallPairs(bool emissionBeyond = false) {
  return brrdf::PairSet(brrdf::WavelengthGrid(400, 680, 40), brrdf::WavelengthGrid(400, emissionBeyond ? 720 : 680, 40));
}

double scaleOf(const SampleSpec& spec, std::size_t p) { return spec.scaled ? 50.0 * (1.0 + 0.25 * static_cast<double>(p)) : 1.0; }

Sample writeSample(const fs::path& file, const SampleSpec& spec) {
  fs::remove(file);
  const brrdf::PairSet pairs = smallPairs(spec.emissionBeyond);
  const brrdf::AngularBinning binning(spec.n);
  const brrdf::sim::Material material = brrdf::sim::loadMaterial(spec.material, kMaterials);
  // The bands brrdf-sim's built-in rig measures through: what the report integrates its truth over.
  const brrdf::BandSet bands = brrdf::sim::Renderer(brrdf::sim::SimRigConfig::defaults(), material, 1).bandSet(pairs);
  brrdf::BinnedTable truth =
      brrdf::sim::GroundTruth(material, pairs, bands,
                              spec.calibrated ? brrdf::sim::TruthCrosstalk::kCrosstalkRemoved : brrdf::sim::TruthCrosstalk::kAsMeasured)
          .table(binning);

  st::SessionMetadata m;
  m.sessionId = "report-test-" + spec.material;
  m.name = "report test <" + spec.material + ">";
  m.material = spec.material;
  m.softwareVersion = "0.1.0";
  m.createdUtc = "2026-01-01T00:00:00Z";
  m.planJson = R"({"strategy":"PCA_STEERED","turntableDeg":[20,60],"basisDeg":[20],"pairsPerAngle":2})";
  m.rigConfigToml = "[rig]\n";
  if (spec.simulatorDevices)
    m.devices = {{"camera", "brrdf SimCam", "BRRDF-SIM-0001", "1.0", "gige://127.0.0.1"},
                 {"turntable", "Modbus turntable unit 1 at 127.0.0.1:1502", "", "", "tcp://127.0.0.1:1502"}};
  else
    m.devices = {{"camera", "Allied Vision Prosilica GT1380", "02-2142A", "1.2", "gige://10.0.0.7"}};
  for (const brrdf::WavelengthPair& p : pairs.pairs()) {
    m.excitationNm.push_back(p.excitationNm);
    m.emissionNm.push_back(p.emissionNm);
  }
  m.anglesDeg = {20.0, 60.0};
  m.tableResolution = spec.n;
  m.frameWidthPx = 4;
  m.frameHeightPx = 4;
  m.fullPlanRigTimeS = spec.fullPlanRigTimeS;
  if (spec.calibrated) {
    m.calibrationPath = "/var/lib/brrdf/calibrations/cal-1.h5";
    m.calibrationSha256 = std::string(64, 'a');
  }
  auto w = st::SessionWriter::create(file, m);

  Sample sample{file, pairs, std::move(truth), {}};
  // Steps: one dark series of 10 s, then every pair at the first angle, 2 s each.
  w.appendStep({.step = 0, .pairIndex = -1, .turntableDeg = 20, .rigTimeStartS = 0, .rigTimeEndS = 10});
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const double t0 = 10.0 + 2.0 * static_cast<double>(p);
    w.appendStep({.step = p + 1, .pairIndex = static_cast<std::int32_t>(p), .turntableDeg = 20,
                  .rigTimeStartS = t0, .rigTimeEndS = t0 + 2.0, .samples = 10});
  }
  const std::size_t bins = binning.binCount();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    st::TableSlab slab;
    slab.mean.assign(bins, 0.0f);
    slab.variance.assign(bins, 0.0f);
    slab.count.assign(bins, 0);
    slab.state.assign(bins, 0);
    std::size_t k = 0;
    for (std::size_t b = 0; b < bins; ++b) {
      if (sample.truth.state(p, b) != brrdf::BinState::kMeasured) continue;
      const double t = double{sample.truth.stats(p, b).mean} * scaleOf(spec, p) * spec.calibrationError;
      const std::size_t index = k++;
      const bool reconstructed = spec.reconstructedEvery > 0 && (index % static_cast<std::size_t>(spec.reconstructedEvery)) == 1;
      const bool filled = !reconstructed && spec.filledEvery > 0 && (index % static_cast<std::size_t>(spec.filledEvery)) == 3;
      slab.mean[b] = static_cast<float>(reconstructed ? t * (1.0 + spec.perturbation) : filled ? t * (1.0 - spec.fillError) : t);
      slab.state[b] = reconstructed ? 3 : filled ? 2 : 1;
      slab.count[b] = 1;
    }
    sample.state.push_back(slab.state);
    w.writeTableSlab(p, slab);
  }
  if (spec.pca) {
    const std::size_t P = pairs.size();
    st::PcaRecord pca;
    pca.mean.assign(P, 0.1);
    pca.basis.resize(2 * P);
    for (std::size_t p = 0; p < P; ++p) {
      pca.basis[p] = 1.0 / std::sqrt(static_cast<double>(P));
      pca.basis[P + p] = (p % 2 ? 1.0 : -1.0) / std::sqrt(static_cast<double>(P));
    }
    pca.eigenvalues = {3.0, 1.0};
    pca.selectedPairs = {0, 5};
    w.writePca(pca);
  }
  w.appendState({.state = 4, .rigTimeS = 100, .unixTimeS = 1.7e9, .reason = "done"});
  w.appendDecision("basis angle 20°: rank 2 explains 99 % \"quoted\" & <escaped>");
  return sample;
}

struct PngInfo {
  bool ok = false;
  std::uint32_t width = 0, height = 0;
};

PngInfo readPngHeader(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::array<unsigned char, 24> h{};
  in.read(reinterpret_cast<char*>(h.data()), static_cast<std::streamsize>(h.size()));
  PngInfo info;
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!in || !std::equal(std::begin(sig), std::end(sig), h.begin())) return info;
  if (std::string(reinterpret_cast<const char*>(&h[12]), 4) != "IHDR") return info;
  auto be = [&](std::size_t i) {
    return (std::uint32_t{h[i]} << 24) | (std::uint32_t{h[i + 1]} << 16) | (std::uint32_t{h[i + 2]} << 8) | h[i + 3];
  };
  info.ok = true;
  info.width = be(16);
  info.height = be(20);
  return info;
}

std::string readText(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

bool pythonJsonParses(const fs::path& file) {
  if (!fs::exists("/usr/bin/python3")) return true;  // no checker: the structural test below stands
  const std::string cmd = "/usr/bin/python3 -c 'import json,sys; json.load(open(sys.argv[1]))' '" + file.string() + "'";
  return std::system(cmd.c_str()) == 0;
}

/// Decoded RGB of a PNG via python (no decoder in the test): mean R, G, B over non-black pixels.
/// Reads the raw pixels through zlib, which the PNG writer's filter choice makes necessary.
std::array<double, 3> meanLitColour(const fs::path& png) {
  const fs::path out = png.string() + ".mean.txt";
  const std::string script =
      "import zlib,struct,sys\n"
      "d=open(sys.argv[1],'rb').read();p=8;w=h=0;idat=b''\n"
      "while p<len(d):\n"
      " n,=struct.unpack('>I',d[p:p+4]);t=d[p+4:p+8];c=d[p+8:p+8+n];p+=12+n\n"
      " if t==b'IHDR': w,h=struct.unpack('>II',c[:8])\n"
      " if t==b'IDAT': idat+=c\n"
      "r=zlib.decompress(idat);bpp=3;stride=w*bpp;prev=bytearray(stride);rows=[];i=0\n"
      "for y in range(h):\n"
      " f=r[i];i+=1;cur=bytearray(r[i:i+stride]);i+=stride\n"
      " for x in range(stride):\n"
      "  a=cur[x-bpp] if x>=bpp else 0;b=prev[x];c=prev[x-bpp] if x>=bpp else 0\n"
      "  if f==1: cur[x]=(cur[x]+a)&255\n"
      "  elif f==2: cur[x]=(cur[x]+b)&255\n"
      "  elif f==3: cur[x]=(cur[x]+(a+b)//2)&255\n"
      "  elif f==4:\n"
      "   pa=abs(b-c);pb=abs(a-c);pc=abs(a+b-2*c)\n"
      "   pr=a if pa<=pb and pa<=pc else (b if pb<=pc else c)\n"
      "   cur[x]=(cur[x]+pr)&255\n"
      " rows.append(cur);prev=cur\n"
      "s=[0,0,0];k=0\n"
      "for row in rows:\n"
      " for x in range(w):\n"
      "  px=row[3*x:3*x+3]\n"
      "  if max(px)>40: s[0]+=px[0];s[1]+=px[1];s[2]+=px[2];k+=1\n"
      "open(sys.argv[2],'w').write('%f %f %f %d'%(s[0]/max(k,1),s[1]/max(k,1),s[2]/max(k,1),k))\n";
  const fs::path py = png.string() + ".py";
  std::ofstream(py) << script;
  const std::string cmd = "/usr/bin/python3 '" + py.string() + "' '" + png.string() + "' '" + out.string() + "'";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::array<double, 3> rgb{};
  int count = 0;
  std::ifstream in(out);
  in >> rgb[0] >> rgb[1] >> rgb[2] >> count;
  REQUIRE(count > 100);
  return rgb;
}

}  // namespace

TEST_CASE("report: exact truth × per-pair scale is recovered, perturbed reconstructed bins give their error",
          "[report]") {
  const fs::path dir = freshDir("accuracy");
  SampleSpec spec;
  spec.filledEvery = 7;
  const Sample sample = writeSample(dir / "session.h5", spec);
  ReportOptions numbersOnly;
  numbersOnly.drawFigures = false;  // the numbers: the figures and the choice are the folder test's
  numbersOnly.chooseRepresentation = false;
  const ReportResult r = brrdf::client::writeReport(sample.file, dir / "out", numbersOnly);

  // The expected figures for the reconstructed bins: f/s = t (1 + δ) exactly (the scale is fitted
  // on the exact measured bins), so ‖f − t‖/‖t‖ = δ and PSNR = 10 log10(peak² / mean((δ t)²)).
  double peak = 0, sumSq = 0;
  std::size_t count = 0, measured = 0;
  for (std::size_t p = 0; p < sample.pairs.size(); ++p)
    for (std::size_t b = 0; b < sample.truth.binCount(); ++b) {
      if (sample.state[p][b] == 1) ++measured;
      if (sample.state[p][b] != 3) continue;
      const double t = sample.truth.stats(p, b).mean;
      peak = std::max(peak, t);
      sumSq += (spec.perturbation * t) * (spec.perturbation * t);
      ++count;
    }
  const double expectedPsnr = 10.0 * std::log10(peak * peak / (sumSq / static_cast<double>(count)));

  REQUIRE(r.accuracy.has_value());
  const auto& a = *r.accuracy;
  CHECK(a.material == "fluorescent-yellow");
  CHECK(a.measuredBins == measured);
  CHECK(a.reconstructedBins == count);
  CHECK(a.psnrMeasuredDb > 100.0);
  CHECK(a.relativeRmseMeasured < 1e-5);
  CHECK(a.relativeRmseReconstructed == Approx(spec.perturbation).epsilon(1e-4));
  CHECK(a.psnrReconstructedDb == Approx(expectedPsnr).margin(0.01));
  REQUIRE(a.perPair.size() == sample.pairs.size());
  for (std::size_t p = 0; p < sample.pairs.size(); ++p) {
    CHECK(a.perPair[p].scale == Approx(scaleOf(spec, p)).epsilon(1e-5));
    CHECK(a.perPair[p].excitationNm == sample.pairs[p].excitationNm);
    CHECK(a.perPair[p].relativeRmseReconstructed == Approx(spec.perturbation).epsilon(1e-3));
  }
  // The classes: diagonal and fluorescent pairs apart, measured / filled / reconstructed apart; the
  // fill's error (ε) and the reconstruction's (δ) each in their own class, none in the measured.
  REQUIRE(a.classes.size() == 6);
  std::array<std::array<std::size_t, 4>, 2> expected{};
  for (std::size_t p = 0; p < sample.pairs.size(); ++p) {
    const bool diagonal = sample.pairs[p].excitationNm == sample.pairs[p].emissionNm;
    for (std::size_t b = 0; b < sample.truth.binCount(); ++b)
      if (sample.state[p][b] != 0) ++expected[diagonal ? 0 : 1][sample.state[p][b]];
  }
  for (std::size_t d = 0; d < 2; ++d)
    for (std::size_t k = 0; k < 3; ++k) {
      const brrdf::client::AccuracyClass& c = a.classes[d * 3 + k];
      INFO(c.pairs << " " << c.state);
      CHECK(c.pairs == (d == 0 ? "diagonal" : "fluorescent"));
      CHECK(c.state == std::array<const char*, 3>{"measured", "filled", "reconstructed"}[k]);
      CHECK(c.entries == expected[d][k + 1]);
      REQUIRE(c.entries > 0);
      const double error = k == 0 ? 0.0 : k == 1 ? spec.fillError : spec.perturbation;
      CHECK(c.relativeRmse == Approx(error).margin(1e-4));
    }
  CHECK(a.classes[0].entries + a.classes[3].entries == a.measuredBins);
  CHECK(a.classes[2].entries + a.classes[5].entries == a.reconstructedBins);
  CHECK_THAT(r.json, Catch::Contains("\"classes\": [") && Catch::Contains("\"state\": \"filled\""));
  std::printf("[report] fluorescent-yellow N=8: measured PSNR %.2f dB (rel. RMSE %.3g, %zu entries); "
              "reconstructed PSNR %.2f dB (expected %.2f), rel. RMSE %.4f (%zu entries)\n",
              a.psnrMeasuredDb, a.relativeRmseMeasured, a.measuredBins, a.psnrReconstructedDb, expectedPsnr,
              a.relativeRmseReconstructed, a.reconstructedBins);

  // Rig time: 10 s dark + 2 s per pair spent; full plan extrapolated: 2 s × pairs × 2 angles + 10 s.
  const double pairs = static_cast<double>(sample.pairs.size());
  CHECK(r.rigTimeS == Approx(10.0 + 2.0 * pairs));
  CHECK(r.fullPlanExtrapolated);
  CHECK(r.fullPlanRigTimeS == Approx(2.0 * pairs * 2.0 + 10.0));
}

TEST_CASE("report: a calibrated table is scored as it stands, the fitted scale beside it", "[report]") {
  const fs::path dir = freshDir("calibrated");
  SampleSpec spec;
  spec.scaled = false;
  spec.calibrated = true;
  spec.reconstructedEvery = 0;
  spec.calibrationError = 1.02;  // the calibration's scale 2 % off
  const Sample sample = writeSample(dir / "session.h5", spec);
  ReportOptions numbersOnly;
  numbersOnly.drawFigures = false;
  numbersOnly.chooseRepresentation = false;
  const ReportResult r = brrdf::client::writeReport(sample.file, dir / "out", numbersOnly);
  REQUIRE(r.accuracy.has_value());
  REQUIRE(r.accuracyFittedScale.has_value());
  // No scale: the 2 % shows, every pair's s is 1.
  CHECK_FALSE(r.accuracy->scaleFitted);
  CHECK(r.accuracy->relativeRmseMeasured == Approx(0.02).epsilon(1e-3));
  for (const auto& pa : r.accuracy->perPair) CHECK(pa.scale == 1.0);
  // The fitted scale hides it: what a per-pair scale fit would have reported.
  CHECK(r.accuracyFittedScale->scaleFitted);
  CHECK(r.accuracyFittedScale->relativeRmseMeasured < 1e-5);
  CHECK(r.accuracyFittedScale->perPair[0].scale == Approx(1.02).epsilon(1e-5));
  CHECK(r.calibration.rfind("calibrated with /var/lib/brrdf/calibrations/cal-1.h5", 0) == 0);
  CHECK_THAT(r.json, Catch::Contains("\"scale\": \"none\"") && Catch::Contains("\"accuracy_fitted_scale\": {") &&
                         Catch::Contains("\"scale\": \"fitted_per_pair\""));
  std::ifstream in(r.index);
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(html, Catch::Contains("no scale (sr⁻¹)") && Catch::Contains("fitted per-pair scale"));

  // The same table scored as uncalibrated would fit the 2 % away: the truth as measured then.
  SampleSpec plain = spec;
  plain.calibrated = false;
  const Sample uncal = writeSample(dir / "uncalibrated.h5", plain);
  const ReportResult u = brrdf::client::writeReport(uncal.file, dir / "out-uncal", numbersOnly);
  REQUIRE(u.accuracy.has_value());
  CHECK(u.accuracy->scaleFitted);
  CHECK_FALSE(u.accuracyFittedScale.has_value());
  CHECK_THAT(u.json, Catch::Contains("\"accuracy_fitted_scale\": null"));

  // A brrdf-sim rig config that is not there is named.
  ReportOptions badRig = numbersOnly;
  badRig.simRigConfig = dir / "no-such-rig.toml";
  CHECK_THROWS_WITH(brrdf::client::writeReport(sample.file, dir / "out-bad", badRig), Catch::Contains("--sim-rig") && Catch::Contains("no-such-rig.toml"));
}

TEST_CASE("report: the folder holds index.html, report.json and every PNG, with sane sizes", "[report]") {
  const fs::path dir = freshDir("folder");
  SampleSpec spec;
  spec.material = "spectralon";
  spec.n = 16;
  spec.fullPlanRigTimeS = 12345.0;
  const Sample sample = writeSample(dir / "session.h5", spec);
  const fs::path out = dir / "nested" / "out";
  const ReportResult r = brrdf::client::writeReport(sample.file, out, ReportOptions{});

  CHECK(r.folder == out);
  CHECK(r.index == out / "index.html");
  CHECK(fs::exists(r.index));
  CHECK(fs::exists(out / "report.json"));
  CHECK_FALSE(r.fullPlanExtrapolated);
  CHECK(r.fullPlanRigTimeS == 12345.0);
  REQUIRE(r.accuracy.has_value());
  CHECK(r.accuracy->material == "spectralon");
  CHECK(r.accuracy->psnrMeasuredDb > 100.0);
  // The sample has no /calibration: every output says so first.
  CHECK(r.calibration.rfind("uncalibrated:", 0) == 0);
  CHECK(r.json.rfind("{\n  \"calibration\": \"uncalibrated\"", 0) == 0);
  {
    std::ifstream html(r.index);
    const std::string page{std::istreambuf_iterator<char>(html), std::istreambuf_iterator<char>()};
    const std::size_t h1 = page.find("</h1>");
    REQUIRE(h1 != std::string::npos);
    CHECK(page.substr(h1 + 6, 22) == "<p><b>UNCALIBRATED</b>");  // right after "</h1>\n"
  }

  // The figures, each as PNG (in the page), PDF and SVG (vector: text as text), and the renderings.
  const auto has = [&](const std::string& name) {
    return std::find(r.images.begin(), r.images.end(), out / name) != r.images.end();
  };
  const std::vector<std::string> figureNames{"accuracy", "accuracy-per-pair", "matrix-1", "matrix-2", "spectra", "slice-1",
                                             "renderings", "representations", "pca-eigenvalues", "pca-components", "rig-time"};
  for (const std::string& name : figureNames) {
    INFO(name);
    CHECK(has(name + ".png"));
    CHECK(std::find(r.vectorFigures.begin(), r.vectorFigures.end(), out / (name + ".pdf")) != r.vectorFigures.end());
    CHECK(readText(out / (name + ".pdf")).rfind("%PDF-", 0) == 0);
    const std::string svg = readText(out / (name + ".svg"));
    CHECK(svg.find("<svg") != std::string::npos);
    CHECK(svg.find("</svg>") != std::string::npos);
  }
  // Axis labels are text in the SVG: a reader can see what the axes are.
  CHECK(readText(out / "matrix-1.svg").find("emission λo (nm)") != std::string::npos);
  CHECK(readText(out / "slice-1.svg").find("θd (°)") != std::string::npos);
  for (const char* light : {"d65", "a", "f11", "white-led", "uva"}) CHECK(has(std::string("sphere-") + light + ".png"));
  for (const fs::path& img : r.images) {
    INFO(img);
    REQUIRE(fs::exists(img));
    const PngInfo info = readPngHeader(img);
    CHECK(info.ok);
    if (img.filename().string().rfind("sphere-", 0) == 0) {
      CHECK(info.width == 256);
      CHECK(info.height == 256);
    } else {
      CHECK(info.width >= 400);  // 150 dpi figures with axes and colour bars
      CHECK(info.height >= 200);
    }
  }
  // The representation choice under three scenes: a grey Lambertian-like table needs no bispectral matrix.
  REQUIRE(r.representations.size() == 3);
  for (const auto& sc : r.representations) {
    INFO(sc.scene << " chose " << sc.chosen);
    CHECK_FALSE(sc.scores.empty());
    CHECK(sc.chosen != "bispectral");
  }

  // The HTML is self-contained and names what it shows.
  const std::string html = readText(r.index);
  CHECK(html.find("<!DOCTYPE html>") == 0);
  CHECK(html.find("http://") == std::string::npos);
  CHECK(html.find("https://") == std::string::npos);
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("report-test-spectralon") != std::string::npos);
  CHECK(html.find("report test &lt;spectralon&gt;") != std::string::npos);
  CHECK(html.find("PCA_STEERED") != std::string::npos);
  CHECK(html.find("θh = ") != std::string::npos);
  CHECK(html.find("θi = ") != std::string::npos);
  CHECK(html.find("&quot;quoted&quot; &amp; &lt;escaped&gt;") != std::string::npos);
  for (const std::string& name : figureNames) {
    CHECK(html.find("src=\"" + name + ".png\"") != std::string::npos);
    CHECK(html.find("href=\"" + name + ".pdf\"") != std::string::npos);
  }

  // report.json: what ReportResult.json holds, valid JSON, snake_case keys.
  const std::string json = readText(out / "report.json");
  CHECK(json == r.json);
  CHECK(pythonJsonParses(out / "report.json"));
  for (const char* key : {"\"folder\"", "\"index\"", "\"images\"", "\"rig_time_s\"", "\"full_plan_rig_time_s\"",
                          "\"full_plan_extrapolated\": false", "\"accuracy\": {", "\"psnr_measured_db\"",
                          "\"psnr_reconstructed_db\"", "\"relative_rmse_measured\"", "\"relative_rmse_reconstructed\"",
                          "\"measured_bins\"", "\"reconstructed_bins\"", "\"per_pair\"", "\"session\": {",
                          "\"plan_strategy\": \"PCA_STEERED\""})
    CHECK(json.find(key) != std::string::npos);
  CHECK(json.find("nan") == std::string::npos);
  CHECK(json.find("inf") == std::string::npos);
}

TEST_CASE("report: no reconstructed bins give null, not NaN, a non-simulator session has no accuracy",
          "[report]") {
  const fs::path dir = freshDir("nulls");
  SampleSpec spec;
  spec.reconstructedEvery = 0;
  spec.simulatorDevices = false;
  spec.pca = false;
  spec.emissionBeyond = true;
  const Sample sample = writeSample(dir / "session.h5", spec);

  const ReportResult plain = brrdf::client::writeReport(sample.file, dir / "plain", ReportOptions{});
  // A 720 nm emission band without a diagonal pair: no reduction can fold it — said, not a crash.
  CHECK(plain.representations.empty());
  CHECK_THAT(plain.representationNote, Catch::Contains("no representation choice") && Catch::Contains("720"));
  CHECK_THAT(plain.json, Catch::Contains("\"representation_note\": \"no representation choice"));
  CHECK_FALSE(plain.accuracy.has_value());
  CHECK(plain.json.find("\"accuracy\": null") != std::string::npos);
  CHECK(pythonJsonParses(dir / "plain" / "report.json"));
  CHECK(readText(plain.index).find("Not a simulator session") != std::string::npos);
  CHECK(std::none_of(plain.images.begin(), plain.images.end(),
                     [](const fs::path& p) { return p.filename().string().rfind("pca-", 0) == 0; }));

  ReportOptions withTruth;
  withTruth.drawFigures = false;
  withTruth.chooseRepresentation = false;
  withTruth.truthMaterial = "fluorescent-yellow";
  withTruth.materialsDir = kMaterials;
  const ReportResult r = brrdf::client::writeReport(sample.file, dir / "truth", withTruth);
  REQUIRE(r.accuracy.has_value());
  CHECK(r.accuracy->reconstructedBins == 0);
  CHECK(std::isnan(r.accuracy->psnrReconstructedDb));
  CHECK(r.json.find("\"psnr_reconstructed_db\": null") != std::string::npos);
  CHECK(pythonJsonParses(dir / "truth" / "report.json"));

  // The wrong material gives a visibly poor fit.
  withTruth.truthMaterial = "spectralon";
  const ReportResult wrong = brrdf::client::writeReport(sample.file, dir / "wrong", withTruth);
  REQUIRE(wrong.accuracy.has_value());
  CHECK(wrong.accuracy->relativeRmseMeasured > 0.01);
  CHECK(wrong.accuracy->psnrMeasuredDb < r.accuracy->psnrMeasuredDb - 20);
  std::printf("[report] fluorescent-yellow session compared with spectralon: PSNR %.2f dB, rel. RMSE %.3f\n",
              wrong.accuracy->psnrMeasuredDb, wrong.accuracy->relativeRmseMeasured);

  withTruth.truthMaterial = "no-such-material";
  CHECK_THROWS_WITH(brrdf::client::writeReport(sample.file, dir / "none", withTruth),
                    Catch::Contains("no-such-material"));
}

TEST_CASE("render: Spectralon renders grey, fluorescent yellow renders yellow", "[report]") {
  const fs::path dir = freshDir("render");
  SampleSpec spec;
  spec.scaled = false;  // a calibrated table: colours are the material's
  spec.reconstructedEvery = 0;
  spec.n = 16;
  spec.material = "spectralon";
  const Sample white = writeSample(dir / "spectralon.h5", spec);
  spec.material = "fluorescent-yellow";
  const Sample yellow = writeSample(dir / "yellow.h5", spec);

  RenderOptions o;
  o.sizePx = 96;
  o.betaDeg = 30;
  const auto rw = brrdf::client::renderSphere(white.file, dir / "white.png", o);
  CHECK(rw.widthPx == 96);
  CHECK(rw.heightPx == 96);
  const PngInfo info = readPngHeader(dir / "white.png");
  CHECK(info.ok);
  CHECK(info.width == 96);
  CHECK(info.height == 96);
  const std::array<double, 3> w = meanLitColour(dir / "white.png");
  std::printf("[report] spectralon under D65: mean sRGB %.1f %.1f %.1f\n", w[0], w[1], w[2]);
  CHECK(std::abs(w[0] - w[1]) < 0.06 * w[1]);
  CHECK(std::abs(w[2] - w[1]) < 0.06 * w[1]);

  brrdf::client::renderSphere(yellow.file, dir / "yellow.png", o);
  const std::array<double, 3> y = meanLitColour(dir / "yellow.png");
  std::printf("[report] fluorescent-yellow under D65: mean sRGB %.1f %.1f %.1f\n", y[0], y[1], y[2]);
  CHECK(y[0] > 1.3 * y[2]);
  CHECK(y[1] > 1.3 * y[2]);

  // Under illuminant A the white sphere turns warm (no chromatic adaptation).
  o.illuminant = brrdf::client::Illuminant::kA;
  brrdf::client::renderSphere(white.file, dir / "white-a.png", o);
  const std::array<double, 3> wa = meanLitColour(dir / "white-a.png");
  CHECK(wa[0] > wa[2]);

  o.sizePx = 2;
  CHECK_THROWS_WITH(brrdf::client::renderSphere(white.file, dir / "tiny.png", o), Catch::Contains("size"));
}

TEST_CASE("report and render: files that are not sessions, and empty tables, are named in the error",
          "[report]") {
  const fs::path dir = freshDir("errors");
  const fs::path junk = dir / "not-a-session.h5";
  std::ofstream(junk) << "hello, I am not HDF5\n";
  CHECK_THROWS_WITH(brrdf::client::writeReport(junk, dir / "out", ReportOptions{}),
                    Catch::Contains("not-a-session.h5"));
  CHECK_THROWS_WITH(brrdf::client::renderSphere(junk, dir / "x.png", RenderOptions{}),
                    Catch::Contains("not-a-session.h5"));
  CHECK_THROWS_WITH(brrdf::client::writeReport(dir / "missing.h5", dir / "out", ReportOptions{}),
                    Catch::Contains("missing.h5"));

  // A session at its first step: metadata, no table data.
  const fs::path empty = dir / "empty.h5";
  {
    st::SessionMetadata m;
    m.sessionId = "empty";
    m.excitationNm = {500, 500};
    m.emissionNm = {500, 540};
    m.anglesDeg = {30};
    m.tableResolution = 4;
    m.frameWidthPx = 4;
    m.frameHeightPx = 4;
    auto w = st::SessionWriter::create(empty, m);
  }
  CHECK_THROWS_WITH(brrdf::client::writeReport(empty, dir / "out", ReportOptions{}),
                    Catch::Contains("empty.h5") && Catch::Contains("no measured bins yet"));
  CHECK_THROWS_WITH(brrdf::client::renderSphere(empty, dir / "x.png", RenderOptions{}),
                    Catch::Contains("empty.h5") && Catch::Contains("no measured bins yet"));

  // An output folder that cannot be created (a file is in the way).
  SampleSpec spec;
  spec.n = 4;
  const Sample s = writeSample(dir / "ok.h5", spec);
  const fs::path blocker = dir / "blocker";
  std::ofstream(blocker) << "x";
  CHECK_THROWS_WITH(brrdf::client::writeReport(s.file, blocker / "out", ReportOptions{}),
                    Catch::Contains("blocker"));

  // No interpreter for the figures: the error names it and the package to install; the numbers
  // (report.json) and the page are written all the same, the page saying why figures are missing.
  ReportOptions noChoice;  // the figure script's failures: the choice is the folder test's
  noChoice.chooseRepresentation = false;
  ::setenv("BRRDF_PYTHON", "/nonexistent/python3", 1);
  CHECK_THROWS_WITH(brrdf::client::writeReport(s.file, dir / "no-python", noChoice),
                    Catch::Contains("/nonexistent/python3") && Catch::Contains("python3-matplotlib"));
  ::unsetenv("BRRDF_PYTHON");
  CHECK(fs::exists(dir / "no-python" / "report.json"));
  CHECK(fs::exists(dir / "no-python" / "figures.json"));
  CHECK(readText(dir / "no-python" / "index.html").find("The figures could not be drawn") != std::string::npos);
  // A figure script that fails: its complaint is in the error.
  const fs::path failing = dir / "failing_figures.py";
  std::ofstream(failing) << "import sys\nsys.stderr.write('report_figures: figure matrix-1: ValueError: boom\\n')\nsys.exit(1)\n";
  ::setenv("BRRDF_REPORT_FIGURES", failing.c_str(), 1);
  CHECK_THROWS_WITH(brrdf::client::writeReport(s.file, dir / "failing", noChoice),
                    Catch::Contains("matrix-1: ValueError: boom") && Catch::Contains("figures.log"));
  ::unsetenv("BRRDF_REPORT_FIGURES");
}
