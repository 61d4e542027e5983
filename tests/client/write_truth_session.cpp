// write_truth_session — a session file whose table is a simulator material's exact truth at every
// bin centre, and a JSON file of that truth at a few direction pairs: what
// check_numpy_recipe.py scores docs/file-format.md's numpy recipe against.
// Usage: brrdf_write_truth_session MATERIAL SESSION.h5 TRUTH.json [--calibrated]
// --calibrated: the file says so (a calibration path), as the truth is in sr⁻¹ and free of the
// filters' crosstalk, what a calibrated capture holds — brrdfctl report then scores it as it stands.
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/sim/ground_truth.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/render.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace {

constexpr int kResolution = 16;
constexpr double kPi = 3.14159265358979323846;

/// (θi, θo, φd) in degrees with φd = φo − φi: off the highlight, near it, grazing, retro.
struct Case {
  double thetaI, thetaO, phiD;
};
constexpr Case kCases[] = {{30, 40, 120}, {45, 40, 175}, {20, 60, 60}, {70, 65, 150}, {35, 35, 5}};

Eigen::Vector3d direction(double thetaDeg, double phiDeg) {
  const double t = thetaDeg * kPi / 180, p = phiDeg * kPi / 180;
  return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

void writeVector(std::ofstream& out, const Eigen::VectorXd& v) {
  out << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v[i];
  out << "]";
}

}  // namespace

int main(int argc, char** argv) {
  const bool calibrated = argc == 5 && std::string(argv[4]) == "--calibrated";
  if (argc != 4 && !calibrated) {
    std::fprintf(stderr, "usage: %s MATERIAL SESSION.h5 TRUTH.json [--calibrated]\n", argv[0]);
    return 2;
  }
  try {
    namespace sim = brrdf::sim;
    const sim::Material material = sim::loadMaterial(argv[1], BRRDF_MATERIALS_DIR);
    const brrdf::PairSet pairs;
    const sim::SimRigConfig rig = sim::SimRigConfig::defaults();
    const brrdf::BandSet bands = sim::Renderer(rig, material, 1).bandSet(pairs);
    const sim::GroundTruth truth(material, pairs, bands, sim::TruthCrosstalk::kCrosstalkRemoved);
    const brrdf::AngularBinning binning(kResolution);
    const brrdf::BinnedTable table = truth.table(binning);

    brrdf::store::SessionMetadata m;
    m.sessionId = "truth";
    m.name = std::string("truth of ") + argv[1];
    m.material = argv[1];
    m.softwareVersion = "test";
    m.createdUtc = "2026-12-18T00:00:00Z";
    m.planJson = "{}";
    m.rigConfigToml = "";
    m.tableResolution = kResolution;
    m.frameWidthPx = m.frameHeightPx = 1;
    if (calibrated) {
      m.calibrationPath = "ground truth (sr^-1, crosstalk-free)";
      m.calibrationSha256 = std::string(64, '0');
    }
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      m.excitationNm.push_back(pairs[p].excitationNm);
      m.emissionNm.push_back(pairs[p].emissionNm);
    }
    std::filesystem::remove(argv[2]);
    {
      auto w = brrdf::store::SessionWriter::create(argv[2], m);
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        brrdf::store::TableSlab slab;
        for (std::size_t b = 0; b < table.binCount(); ++b) {
          const brrdf::BinStats s = table.stats(p, b);
          slab.mean.push_back(s.mean), slab.variance.push_back(0.0F), slab.count.push_back(s.count);
          slab.state.push_back(static_cast<std::uint8_t>(table.state(p, b)));
        }
        w.writeTableSlab(p, slab);
      }
    }
    std::ofstream out(argv[3]);
    out.precision(9);
    out << "{\"pairs\": " << pairs.size() << ", \"cases\": [\n";
    bool first = true;
    for (const Case& c : kCases) {
      const Eigen::Vector3d wi = direction(c.thetaI, 0), wo = direction(c.thetaO, c.phiD);
      const std::size_t bin = binning.binIndex(brrdf::toHalfDiff(wi, wo));
      out << (first ? "" : ",\n") << "  {\"theta_i\": " << c.thetaI << ", \"theta_o\": " << c.thetaO
          << ", \"phi_d\": " << c.phiD << ", \"bin\": " << bin << ", \"exact\": ";
      writeVector(out, truth.sample(sim::Dirs::fromLocal(wi, wo)));
      out << ", \"bin_centre\": ";
      writeVector(out, truth.sample(sim::Dirs::fromHalfDiff(binning.binCentre(bin))));
      out << "}";
      first = false;
    }
    out << "\n]}\n";
    std::printf("wrote %s and %s\n", argv[2], argv[3]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
