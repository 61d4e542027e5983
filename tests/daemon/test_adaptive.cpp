// test_adaptive.cpp — the PCA-steered plan end to end on brrdf-sim: basis angles measured fully,
// the model built and the pairs chosen from them (every decision recorded), k pairs elsewhere,
// the rest reconstructed — checked against a FULL capture of the same angles.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

v1::Plan adaptivePlan(v1::Plan::Strategy strategy, unsigned k) {
  v1::Plan plan = smallFullPlan({20, 45, 70, 95, 120}, {2000, 40000, 800000});
  plan.set_strategy(strategy);
  plan.add_basis_deg(20), plan.add_basis_deg(70), plan.add_basis_deg(120);
  plan.set_pairs_per_angle(k);
  plan.mutable_grid()->set_excitation_step_nm(80);
  plan.mutable_grid()->set_emission_step_nm(80);  // 5 wavelengths: 15 pairs
  return plan;
}

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }

v1::Session runToEnd(Clients& c, const v1::Plan& plan) {
  grpc::Status status;
  const v1::Session s = c.create(plan, "adaptive", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  return c.waitFor(s.id(), terminal, 300);
}

/// Per pair, the count-weighted mean of the table over bins both tables measured (state 1 in
/// `full`, any sample in `other`).
std::vector<std::pair<double, double>> pairMeans(store::SessionReader& full, store::SessionReader& other, std::size_t pairs) {
  std::vector<std::pair<double, double>> out;
  for (std::size_t p = 0; p < pairs; ++p) {
    const store::TableSlab a = full.tableSlab(p), b = other.tableSlab(p);
    double sa = 0, sb = 0, w = 0;
    for (std::size_t i = 0; i < a.mean.size(); ++i)
      if (a.state[i] == 1 && b.count[i] > 0 && a.count[i] >= 3) {
        const double n = a.count[i];
        sa += a.mean[i] * n, sb += b.mean[i] * n, w += n;
      }
    out.emplace_back(w > 0 ? sa / w : 0, w > 0 ? sb / w : 0);
  }
  return out;
}

}  // namespace

TEST_CASE("a PCA-steered plan: basis, decisions, k pairs elsewhere, reconstruction close to FULL", "[daemon][adaptive][gige]") {
  // A stepped rig clock: the two plans' rig times are the devices' alone, however long the
  // engine thinks (a scaled clock books think time as idle rig time, and a Debug + ASan build's
  // image checks and PCA think for seconds a step).
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f("adaptive", options, "fluorescent-yellow");
  Clients& c = *f.clients;
  const v1::Session steered = runToEnd(c, adaptivePlan(v1::Plan::PCA_STEERED, 4));
  INFO(steered.state_reason());
  REQUIRE(steered.state() == v1::DONE);
  for (const std::string& d : steered.decisions()) {
    UNSCOPED_INFO("decision: " << d);
    if (std::getenv("BRRDF_TEST_VERBOSE")) std::printf("decision: %s\n", d.c_str());
  }
  // The strategy's decisions, in order (the engine's turntable-angle and sphere verdicts
  // interleave with them).
  std::vector<std::string> strategyDecisions;
  for (const std::string& d : steered.decisions())
    if (d.rfind("turntable at ", 0) != 0 && d.rfind("sphere at ", 0) != 0) strategyDecisions.push_back(d);
  REQUIRE(strategyDecisions.size() >= 3);
  CHECK_THAT(strategyDecisions[0], Contains("basis:"));
  CHECK_THAT(strategyDecisions[1], Contains("paper: rank 4"));

  store::SessionReader reader = store::SessionReader::open(steered.file_path());
  const store::PcaRecord pca = reader.pca();
  const std::size_t k = pca.selectedPairs.size();
  CHECK(k >= 4);
  CHECK(pca.eigenvalues.size() == 4);
  CHECK(pca.basis.size() == 4 * 15);
  // Steps: darks, 3 basis angles × 15 pairs, 2 other angles × k pairs (unless an angle was measured fully).
  const store::SessionSummary summary = reader.summary();
  CHECK(summary.steps.size() == 1 + 3 * 15 + 2 * k);
  CHECK(steered.progress().steps_total() == summary.steps.size());
  CHECK(reader.decisions().size() == static_cast<std::size_t>(steered.decisions_size()));
  // Some bins hold reconstructed values only (state 3), never for a measured pair at that angle.
  std::size_t reconstructedBins = 0;
  for (std::size_t p = 0; p < 15; ++p) {
    const store::TableSlab slab = reader.tableSlab(p);
    for (std::uint8_t st : slab.state) reconstructedBins += st == 3 ? 1 : 0;
  }
  CHECK(reconstructedBins > 0);

  // Against a FULL capture of the same angles: the pair means over shared bins agree — the
  // reconstruction carries the steered plan's table where it did not measure.
  const v1::Session full = runToEnd(c, [] {
    v1::Plan p = adaptivePlan(v1::Plan::FULL, 0);
    p.clear_basis_deg();
    return p;
  }());
  REQUIRE(full.state() == v1::DONE);
  // 54 of FULL's 76 steps (3 of 5 angles are basis angles here): the rig time drops with them.
  CHECK(steered.progress().rig_time_spent_s() < 0.85 * full.progress().rig_time_spent_s());
  store::SessionReader fullReader = store::SessionReader::open(full.file_path());
  const auto means = pairMeans(fullReader, reader, 15);
  double peak = 0;
  for (const auto& [a, b] : means) peak = std::max(peak, a);
  for (std::size_t p = 0; p < means.size(); ++p) {
    INFO("pair " << p << ": full " << means[p].first << ", steered " << means[p].second);
    // Within 10 % of the pair's value, or 1 % of the strongest pair for the dim ones.
    CHECK(std::abs(means[p].second - means[p].first) <= std::max(0.10 * std::abs(means[p].first), 0.01 * peak));
    if (std::getenv("BRRDF_TEST_VERBOSE")) std::printf("pair %zu: full %.4g steered %.4g\n", p, means[p].first, means[p].second);
  }
}

TEST_CASE("OURS: metered basis, model order from the held-out angle, every steered angle reconstructed or measured fully, close to FULL",
          "[daemon][adaptive][ours][gige][whole-plan]") {
  // A stepped rig clock: rig time is the devices' alone, as on hardware, however long the
  // engine thinks (a Debug + ASan build thinks for minutes).
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f("ours", options, "fluorescent-yellow");
  Clients& c = *f.clients;
  auto metered = [](v1::Plan p) {
    p.mutable_bracket()->clear_exposures_us();
    for (double us : {1000.0, 4000.0, 16000.0, 64000.0, 256000.0, 1024000.0}) p.mutable_bracket()->add_exposures_us(us);
    p.mutable_bracket()->set_kind(v1::Bracket::METERED);
    p.mutable_bracket()->set_snr(50);
    p.mutable_bracket()->set_floor_fraction(0.05);
    return p;
  };
  const v1::Session ours = runToEnd(c, metered(adaptivePlan(v1::Plan::OURS, 0)));
  INFO(ours.state_reason());
  REQUIRE(ours.state() == v1::DONE);
  bool modelOrder = false;
  std::map<double, std::string> outcome;  // per steered angle: how it ended
  for (const std::string& d : ours.decisions()) {
    UNSCOPED_INFO("decision: " << d);
    if (std::getenv("BRRDF_TEST_VERBOSE")) std::printf("decision: %s\n", d.c_str());
    modelOrder = modelOrder || d.find("model order from held-out basis angle(s) 70°") != std::string::npos;
    for (double deg : {45.0, 95.0})
      if (d.rfind("β " + std::to_string(static_cast<int>(deg)) + "°:", 0) == 0) outcome[deg] = d;
    CHECK(d.find(" 0 pixels reconstructed") == std::string::npos);  // never "stable" with nothing
  }
  CHECK(modelOrder);
  for (double deg : {45.0, 95.0}) {
    INFO("β " << deg << "°: " << outcome[deg]);
    const bool reconstructed = outcome[deg].find("pixels reconstructed") != std::string::npos;
    const bool joined = outcome[deg].find("added to the basis") != std::string::npos;
    CHECK((reconstructed || joined));
  }

  // FULL with the same ladder as a fixed bracket (the paper's way of taking it).
  const v1::Session full = runToEnd(c, [&] {
    v1::Plan p = metered(adaptivePlan(v1::Plan::FULL, 0));
    p.clear_basis_deg();
    p.mutable_bracket()->set_kind(v1::Bracket::FIXED);
    p.mutable_bracket()->clear_snr();
    p.mutable_bracket()->clear_floor_fraction();
    return p;
  }());
  REQUIRE(full.state() == v1::DONE);
  CHECK(ours.progress().rig_time_spent_s() < full.progress().rig_time_spent_s());
  store::SessionReader reader = store::SessionReader::open(ours.file_path());
  store::SessionReader fullReader = store::SessionReader::open(full.file_path());
  // Fewer (angle, pair) steps than FULL: the model's saving. Not fewer frames: a metered step
  // repeats short frames where one frame's well cannot reach its SNR (here 446 frames for 55
  // steps, where the ladder takes 330), for less rig time than the ladder's long frames.
  CHECK(reader.summary().steps.size() < fullReader.summary().steps.size());
  const auto means = pairMeans(fullReader, reader, 15);
  double peak = 0;
  for (const auto& [a, b] : means) peak = std::max(peak, a);
  for (std::size_t p = 0; p < means.size(); ++p) {
    INFO("pair " << p << ": full " << means[p].first << ", ours " << means[p].second);
    CHECK(std::abs(means[p].second - means[p].first) <= std::max(0.10 * std::abs(means[p].first), 0.01 * peak));
  }
}
