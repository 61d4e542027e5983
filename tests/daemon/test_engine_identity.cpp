// test_engine_identity.cpp — one engine: the same plan, material and seed run once through
// brrdfd against the simulator over the real protocols (Modbus TCP, ASCII over TCP, GigE Vision)
// and once in-process on the simulator's model behind the HAL's interfaces, both on a stepped
// rig clock, take the same decisions, the same steps with the same brackets, the same pixels and
// the same rig time.
#include <catch2/catch.hpp>

#include <cmath>

#include "brrdf/acquisition/plan.hpp"
#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"
#include "inprocess_capture.hpp"

using namespace brrdf;
using namespace brrdf::test;

namespace {

v1::Plan oursPlan() {
  v1::Plan plan = smallFullPlan({20, 45, 70, 95, 120}, {1000, 4000, 16000, 64000, 256000, 1024000});
  plan.set_strategy(v1::Plan::OURS);
  plan.add_basis_deg(20), plan.add_basis_deg(70), plan.add_basis_deg(120);
  plan.mutable_grid()->set_excitation_step_nm(80);
  plan.mutable_grid()->set_emission_step_nm(80);  // 5 wavelengths: 15 pairs
  plan.mutable_bracket()->set_kind(v1::Bracket::METERED);
  plan.mutable_bracket()->set_snr(50);
  plan.mutable_bracket()->set_floor_fraction(0.05);
  return plan;
}

/// The same plan as the acquisition library takes it.
acquisition::PlanSpec specOf(const v1::Plan& p) {
  acquisition::PlanSpec s;
  s.strategy = static_cast<acquisition::Strategy>(p.strategy());
  s.turntableDeg.assign(p.turntable_deg().begin(), p.turntable_deg().end());
  s.basisDeg.assign(p.basis_deg().begin(), p.basis_deg().end());
  s.pairsPerAngle = p.pairs_per_angle();
  s.bracket.kind = static_cast<acquisition::BracketKind>(p.bracket().kind());
  s.bracket.exposuresUs.assign(p.bracket().exposures_us().begin(), p.bracket().exposures_us().end());
  s.bracket.snr = p.bracket().snr();
  s.bracket.floorFraction = p.bracket().floor_fraction();
  const v1::PairGrid& g = p.grid();
  s.grid = {g.excitation_first_nm(), g.excitation_last_nm(), g.excitation_step_nm(),
            g.emission_first_nm(),   g.emission_last_nm(),   g.emission_step_nm()};
  return s;
}

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }

}  // namespace

TEST_CASE("one engine: OURS in-process and through brrdfd over the protocols decide, measure and charge the same",
          "[daemon][identity][gige][whole-plan]") {
  const std::string material = "fluorescent-yellow";
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f("identity", options, material);
  Clients& c = *f.clients;
  const v1::Plan plan = oursPlan();
  grpc::Status status;
  const v1::Session created = c.create(plan, "identity", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, created.id()).ok());
  const v1::Session viaDaemon = c.waitFor(created.id(), terminal, 600);
  INFO(viaDaemon.state_reason());
  REQUIRE(viaDaemon.state() == v1::DONE);

  // In-process: the daemon's own engine config (the same file), its rig config, no servers.
  const acquisition::EngineConfig engine = f.config;
  const study::InProcessCapture local =
      study::captureInProcess(sim::loadMaterial(material, BRRDF_MATERIALS_DIR), options.config, options.seed, engine,
                              specOf(plan), f.dir / "in-process.h5");
  INFO(local.result.reason);
  REQUIRE(local.result.outcome == acquisition::RunOutcome::kDone);

  store::SessionReader daemonFile = store::SessionReader::open(viaDaemon.file_path());
  const std::vector<std::string> daemonDecisions = daemonFile.decisions();
  REQUIRE(daemonDecisions.size() == local.decisions.size());
  for (std::size_t i = 0; i < daemonDecisions.size(); ++i) {
    INFO("decision " << i);
    CHECK(daemonDecisions[i] == local.decisions[i]);
  }
  const store::SessionSummary summary = daemonFile.summary();
  REQUIRE(summary.steps.size() == local.steps.size());
  double daemonRigS = 0.0;
  for (std::size_t i = 0; i < summary.steps.size(); ++i) {
    const store::StepRecord& a = summary.steps[i];
    const store::StepRecord& b = local.steps[i];
    INFO("step " << i);
    CHECK(a.pairIndex == b.pairIndex);
    CHECK(a.turntableDeg == b.turntableDeg);
    CHECK(a.frameCount == b.frameCount);  // the same brackets, closed loop included
    daemonRigS += a.rigTimeEndS - a.rigTimeStartS;
  }
  INFO("rig time: brrdfd " << daemonRigS << " s, in-process " << local.rigTimeS << " s");
  CHECK(std::abs(daemonRigS - local.rigTimeS) <= 1e-6 * daemonRigS);
  CHECK(summary.frameCount == local.frames);
  // The pixels themselves: the last frame of each file.
  store::SessionReader localFile = store::SessionReader::open(local.file);
  CHECK(daemonFile.framePixels(summary.frameCount - 1) == localFile.framePixels(local.frames - 1));
}
