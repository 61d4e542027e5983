// test_resume_checkpoint.cpp — the resume checkpoint (<session>.h5.resume) through brrdfd on
// brrdf-sim: a paused session resumes from it without replaying a step, and the state it gives is
// byte for byte the one a replay of the whole file builds (storage.verify_resume); an older
// checkpoint is used with the steps after it replayed; a damaged one is not used and the frames
// rebuild everything; a session that is done leaves none behind.
#include <catch2/catch.hpp>

#include <fstream>
#include <string>
#include <vector>

#include "brrdf/store/resume_checkpoint.hpp"
#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;

namespace {

/// Every notice of the file containing `text`.
std::vector<std::string> noticesWith(const std::string& file, const std::string& text) {
  std::vector<std::string> out;
  for (const std::string& n : store::SessionReader::open(file).notices())
    if (n.find(text) != std::string::npos) out.push_back(n);
  return out;
}

/// Pauses the running session once it has done `steps` steps; returns it paused.
v1::Session pauseAfter(Clients& c, const std::string& id, std::uint64_t steps) {
  c.waitFor(id, [&](const v1::Session& x) { return x.state() != v1::RUNNING || x.progress().steps_done() >= steps; }, 300);
  REQUIRE(c.call(&v1::Sessions::Stub::PauseSession, id).ok());
  const v1::Session paused = c.waitFor(id, [](const v1::Session& x) { return x.state() != v1::RUNNING; }, 300);
  INFO(paused.state_reason());
  REQUIRE(paused.state() == v1::PAUSED);
  return paused;
}

/// The daemon of `f` restarted with these [storage] keys.
void restartWithStorage(DaemonFixture& f, const std::string& storageToml) {
  f.stopDaemon();
  writeText(f.dir / "brrdfd.toml", daemonToml("", 1, storageToml));
  f.startDaemon();
}

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }

}  // namespace

TEST_CASE("OURS paused in its basis and at a steered angle resumes from its checkpoint: nothing replayed, the state a replay's",
          "[daemon][resume][gige][whole-plan]") {
  // [whole-plan]: the verification replays OURS' model building, minutes in a Debug + ASan build.
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f("checkpoint-ours", options, "fluorescent-yellow");
  restartWithStorage(f, "verify_resume = true\n");  // the default budget: a pause writes the checkpoint
  Clients& c = *f.clients;
  // 5 angles, basis 20/70/120°, 15 pairs, METERED: 46 steps of basis, the model, then the steered angles.
  v1::Plan plan = smallFullPlan({20, 45, 70, 95, 120}, {1000, 4000, 16000, 64000, 256000, 1024000});
  plan.set_strategy(v1::Plan::OURS);
  plan.add_basis_deg(20), plan.add_basis_deg(70), plan.add_basis_deg(120);
  plan.mutable_grid()->set_excitation_step_nm(80), plan.mutable_grid()->set_emission_step_nm(80);
  plan.mutable_bracket()->set_kind(v1::Bracket::METERED);
  plan.mutable_bracket()->set_snr(50), plan.mutable_bracket()->set_floor_fraction(0.05);
  grpc::Status status;
  const v1::Session s = c.create(plan, "checkpoint", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  const std::filesystem::path checkpoint = store::checkpointPathFor(s.file_path());

  // In the basis (the strategy holds the basis angles' samples), then after the model is built.
  for (const std::uint64_t at : {20u, 50u}) {
    const v1::Session paused = pauseAfter(c, s.id(), at);
    const std::uint64_t done = paused.progress().steps_done();
    CHECK(std::filesystem::exists(checkpoint));
    REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
    c.waitFor(s.id(), [&](const v1::Session& x) { return terminal(x) || x.progress().steps_done() > done; }, 300);
    INFO("paused after " << done << " steps");
    CHECK(noticesWith(s.file_path(), "resuming at step " + std::to_string(done) + " of").size() == 1);
    CHECK(noticesWith(s.file_path(), "the state from the checkpoint after step " + std::to_string(done) + ", 0 steps replayed").size() == 1);
  }
  const v1::Session finished = c.waitFor(s.id(), terminal, 600);
  INFO(finished.state_reason());
  REQUIRE(finished.state() == v1::DONE);
  CHECK(noticesWith(s.file_path(), "resume checkpoint verified").size() == 2);
  CHECK(noticesWith(s.file_path(), "differs from a replay").empty());
  CHECK_FALSE(std::filesystem::exists(checkpoint));  // done: nothing to resume
}

TEST_CASE("an older checkpoint is used with the steps after it replayed, a damaged one is not used and the frames rebuild the state",
          "[daemon][resume][gige]") {
  DaemonFixture f("checkpoint-stale", "", 200);
  restartWithStorage(f, "resume_checkpoint_s = 0\nverify_resume = true\n");
  Clients& c = *f.clients;
  const v1::Plan plan = smallFullPlan({20, 40, 60, 80, 100});
  const v1::Session s = c.create(plan);
  const std::uint64_t plannedFrames = s.estimate().frames();
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  const std::filesystem::path checkpoint = store::checkpointPathFor(s.file_path());
  const std::filesystem::path older = f.dir / "older.resume";

  const std::uint64_t first = pauseAfter(c, s.id(), 4).progress().steps_done();
  std::filesystem::copy_file(checkpoint, older);
  REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
  const std::uint64_t second = pauseAfter(c, s.id(), first + 5).progress().steps_done();
  REQUIRE(second > first);

  SECTION("older: the state after it, the steps since replayed") {
    std::filesystem::copy_file(older, checkpoint, std::filesystem::copy_options::overwrite_existing);
    REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
    const v1::Session finished = c.waitFor(s.id(), terminal, 300);
    REQUIRE(finished.state() == v1::DONE);
    const std::string replayed = std::to_string(second - first) + " steps replayed from their frames";
    CHECK(noticesWith(s.file_path(), "the state from the checkpoint after step " + std::to_string(first) + ", " + replayed).size() == 1);
    CHECK(noticesWith(s.file_path(), "resume checkpoint verified").size() == 2);
  }
  SECTION("damaged: not used, named, and the session completes from the frames") {
    {
      std::fstream damage(checkpoint, std::ios::in | std::ios::out | std::ios::binary);
      damage.seekp(static_cast<std::streamoff>(std::filesystem::file_size(checkpoint) / 2));
      damage.put('\x5a');
    }
    REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
    const v1::Session finished = c.waitFor(s.id(), terminal, 300);
    REQUIRE(finished.state() == v1::DONE);
    CHECK(noticesWith(s.file_path(), "every step replayed from its frames (checkpoint not used: ").size() == 1);
    CHECK(noticesWith(s.file_path(), "its checksum does not match (damaged)").size() == 1);
  }
  SECTION("of another session: not used") {
    std::filesystem::remove(checkpoint);
    store::CheckpointWriter::writeNow(s.file_path(), std::vector<std::uint8_t>(64, 0));  // a well-formed file, a garbage state
    REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
    const v1::Session finished = c.waitFor(s.id(), terminal, 300);
    REQUIRE(finished.state() == v1::DONE);
    CHECK(noticesWith(s.file_path(), "every step replayed from its frames (checkpoint not used: ").size() == 1);
  }
  const store::SessionSummary summary = store::SessionReader::open(s.file_path()).summary();
  CHECK(summary.frameCount == plannedFrames);
  CHECK(noticesWith(s.file_path(), "differs from a replay").empty());
}
