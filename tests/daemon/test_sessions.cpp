// test_sessions.cpp — brrdfd against brrdf-sim: plans end to end, the state machine, the lock,
// validation, watchers and the data service.
#include <catch2/catch.hpp>

#include <openssl/evp.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <set>

#include <grpcpp/generic/generic_stub.h>

#include "brrdf/store/session_file.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

bool terminal(const v1::Session& s) { return s.state() == v1::DONE || s.state() == v1::FAILED || s.state() == v1::CANCELLED; }

std::vector<std::int32_t> statesInFile(const std::filesystem::path& file) {
  std::vector<std::int32_t> out;
  for (const store::StateRecord& r : store::SessionReader::open(file).summary().states) out.push_back(r.state);
  return out;
}

/// sd / mean of a pair's table over its measured bins with ≥ 4 samples, and how many there were.
struct Spread {
  double mean = 0, relativeSd = 0;
  int bins = 0;
};
Spread spreadOf(const store::TableSlab& slab) {
  double sum = 0, sum2 = 0;
  Spread s;
  for (std::size_t b = 0; b < slab.mean.size(); ++b)
    if (slab.state[b] == 1 && slab.count[b] >= 4) sum += slab.mean[b], sum2 += double(slab.mean[b]) * slab.mean[b], ++s.bins;
  if (s.bins == 0) return s;
  s.mean = sum / s.bins;
  s.relativeSd = std::sqrt(std::max(0.0, sum2 / s.bins - s.mean * s.mean)) / s.mean;
  return s;
}

}  // namespace

TEST_CASE("a FULL plan runs end to end: every frame, step and bin in the file, Lambertian flat", "[daemon][gige]") {
  // A stepped rig clock: the measured rig time is the devices' alone, as on hardware, however
  // long the engine's image checks take (a Debug + ASan build adds seconds of think time a step,
  // which a scaled clock would book as idle rig time).
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;
  DaemonFixture f("full", options, "spectralon");
  Clients& c = *f.clients;
  grpc::Status status;
  v1::Session created = c.create(smallFullPlan(), "full", &status);
  REQUIRE(status.ok());
  INFO(status.error_message());
  CHECK(created.state() == v1::CREATED);
  CHECK(created.progress().steps_total() == 13);  // darks + 2 angles × 6 pairs
  CHECK(created.estimate().frames() == 39);
  CHECK(created.estimate().rig_time_s() > 0);
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, created.id()).ok());
  const v1::Session done = c.waitFor(created.id(), terminal);
  INFO(done.state_reason());
  REQUIRE(done.state() == v1::DONE);
  CHECK(done.progress().steps_done() == 13);
  CHECK(done.progress().eta_s() == Approx(0).margin(1e-9));
  // The estimate is the rig's own clock model: the measured rig time agrees with it.
  CHECK(done.progress().rig_time_spent_s() == Approx(created.estimate().rig_time_s()).epsilon(0.05));

  store::SessionReader reader = store::SessionReader::open(done.file_path());
  const store::SessionSummary summary = reader.summary();
  CHECK(summary.frameCount == 39);
  CHECK(summary.steps.size() == 13);
  CHECK(statesInFile(done.file_path()) == std::vector<std::int32_t>{1, 2, 4});
  const std::vector<store::FrameRecord> frames = reader.frameRecords();
  std::set<std::pair<std::uint64_t, double>> seen;
  for (const store::FrameRecord& r : frames) CHECK(seen.insert({r.step, r.exposureUs}).second);
  CHECK(std::count_if(frames.begin(), frames.end(), [](const store::FrameRecord& r) { return r.dark; }) == 3);
  // The per-frame attributes are what the devices answered over their protocols: the camera's
  // ExposureTime and DeviceTemperature registers, the filters' and the wheel's queries.
  for (const store::FrameRecord& r : frames) {
    INFO("frame of step " << r.step << ", pair " << r.pairIndex);
    CHECK(r.exposureSetUs == r.exposureUs);  // whole µs: the simulated camera's grid
    CHECK(r.cameraTemperatureC == Approx(-10.0));  // brrdf-sim's cooled sensor (DeviceTemperature)
    CHECK(r.ledSlot == (r.dark ? 6 : 1));
    if (r.dark) continue;
    const auto p = static_cast<std::size_t>(r.pairIndex);
    CHECK(r.illuminationNm == Approx(summary.metadata.excitationNm[p]).margin(0.5));
    CHECK(r.detectionNm == Approx(summary.metadata.emissionNm[p]).margin(0.5));
  }
  CHECK(summary.formatVersion == 2);
  CHECK(summary.metadata.softwareCommit.size() >= 40);  // a git commit, or "unknown" outside a checkout
  CHECK_FALSE(summary.metadata.host.empty());

  // Spectralon is Lambertian: f = ρ/π in every bin, so the uncalibrated table of a diagonal pair is
  // one constant across the directions the sphere showed (the geometry divides out cosθi and 1/d²).
  const Spread flat = spreadOf(reader.tableSlab(3));  // (560, 560)
  REQUIRE(flat.bins >= 20);
  CHECK(flat.mean > 0);
  CHECK(flat.relativeSd < 0.1);

  // Data service: a table slice, a frame (chunked, byte-exact) and the file with its digest.
  {
    grpc::ClientContext context;
    v1::TableSliceRequest r;
    r.set_session_id(done.id());
    r.mutable_pair()->set_excitation_nm(560);
    r.mutable_pair()->set_emission_nm(560);
    r.set_fixed_axis(2);
    r.set_fixed_index(0);
    v1::TableSlice slice;
    REQUIRE(c.data->GetTableSlice(&context, r, &slice).ok());
    CHECK(slice.rows() == 16);
    CHECK(slice.mean_sr_inv_size() == 256);
  }
  {
    grpc::ClientContext context;
    v1::FrameRequest r;
    r.set_session_id(done.id());
    r.set_frame_index(10);
    auto stream = c.data->GetFrame(&context, r);
    v1::FrameChunk chunk;
    std::string bytes;
    while (stream->Read(&chunk)) bytes += chunk.data();
    REQUIRE(stream->Finish().ok());
    const std::vector<std::uint16_t> pixels = reader.framePixels(10);
    REQUIRE(bytes.size() == pixels.size() * 2);
    std::vector<std::uint16_t> got(pixels.size());
    std::memcpy(got.data(), bytes.data(), bytes.size());
    std::size_t mismatches = 0, first = 0;
    for (std::size_t i = 0; i < got.size(); ++i)
      if (got[i] != pixels[i] && mismatches++ == 0) first = i;
    INFO("first mismatch at " << first << ": " << got[first] << " vs " << pixels[first]);
    CHECK(mismatches == 0);
  }
  {
    grpc::ClientContext context;
    v1::DownloadRequest r;
    r.set_session_id(done.id());
    auto stream = c.data->DownloadSessionFile(&context, r);
    v1::FileChunk chunk;
    std::string bytes, digest;
    while (stream->Read(&chunk)) {
      CHECK(chunk.data().size() <= (1u << 20));
      CHECK(chunk.offset_bytes() == bytes.size());
      bytes += chunk.data();
      if (!chunk.sha256().empty()) digest = chunk.sha256();
    }
    REQUIRE(stream->Finish().ok());
    CHECK(bytes.size() == std::filesystem::file_size(done.file_path()));
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned length = 0;
    EVP_Digest(bytes.data(), bytes.size(), md, &length, EVP_sha256(), nullptr);
    CHECK(digest == std::string(reinterpret_cast<char*>(md), length));
  }
}

TEST_CASE("pause, resume and cancel move the state machine and are journalled", "[daemon][gige]") {
  DaemonFixture f("pause", "", 20);
  Clients& c = *f.clients;
  const v1::Session s = c.create(smallFullPlan({20, 40, 60, 80}));
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  c.waitFor(s.id(), [](const v1::Session& x) { return x.progress().steps_done() >= 3; });
  v1::Session paused;
  REQUIRE(c.call(&v1::Sessions::Stub::PauseSession, s.id(), &paused).ok());
  paused = c.waitFor(s.id(), [](const v1::Session& x) { return x.state() != v1::RUNNING; });
  REQUIRE(paused.state() == v1::PAUSED);
  const auto stepsAtPause = paused.progress().steps_done();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  v1::Session still;
  REQUIRE(c.getSession(s.id(), still).ok());
  CHECK(still.progress().steps_done() == stepsAtPause);  // paused means nothing moves
  CHECK(c.call(&v1::Sessions::Stub::PauseSession, s.id()).error_code() == grpc::StatusCode::FAILED_PRECONDITION);
  CHECK(c.call(&v1::Sessions::Stub::StartSession, s.id()).error_code() == grpc::StatusCode::FAILED_PRECONDITION);
  REQUIRE(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).ok());
  c.waitFor(s.id(), [&](const v1::Session& x) { return x.progress().steps_done() >= stepsAtPause + 2; });
  grpc::ClientContext context;
  v1::CancelSessionRequest cancel;
  cancel.set_id(s.id());
  cancel.set_reason("sample moved on its mount");
  v1::Session cancelled;
  REQUIRE(c.sessions->CancelSession(&context, cancel, &cancelled).ok());
  cancelled = c.waitFor(s.id(), terminal);
  CHECK(cancelled.state() == v1::CANCELLED);
  CHECK(cancelled.state_reason() == "sample moved on its mount");
  CHECK(statesInFile(s.file_path()) == std::vector<std::int32_t>{1, 2, 3, 2, 6});
  const store::SessionSummary summary = store::SessionReader::open(s.file_path()).summary();
  CHECK(summary.states.back().reason == "sample moved on its mount");
  // No step is recorded twice and the recorded ones are a prefix of the plan.
  for (std::size_t i = 0; i < summary.steps.size(); ++i) CHECK(summary.steps[i].step == i);
  CHECK(c.call(&v1::Sessions::Stub::ResumeSession, s.id()).error_code() == grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_CASE("the rig lock: one holder, FAILED_PRECONDITION naming it, expiry, and manual control", "[daemon][gige]") {
  DaemonFixture f("lock");
  Clients& c = *f.clients;
  std::string leaseA;
  {
    grpc::ClientContext context;
    v1::AcquireLockRequest r;
    r.set_client_name("alice@desk");
    r.set_lease_s(1.0);
    v1::AcquireLockResponse out;
    REQUIRE(c.rig->AcquireLock(&context, r, &out).ok());
    leaseA = out.lease_id();
  }
  {
    grpc::ClientContext context;
    v1::AcquireLockRequest r;
    r.set_client_name("bob");
    r.set_lease_s(10);
    v1::AcquireLockResponse out;
    const grpc::Status st = c.rig->AcquireLock(&context, r, &out);
    CHECK(st.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
    CHECK_THAT(st.error_message(), Contains("alice@desk"));
  }
  {
    grpc::ClientContext context;
    v1::MoveRequest r;
    r.set_turntable_deg(45);
    v1::RigStatus out;
    const grpc::Status st = c.rig->Move(&context, r, &out);  // no lease
    CHECK(st.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
    CHECK_THAT(st.error_message(), Contains("alice@desk"));
  }
  {
    grpc::ClientContext context;
    v1::MoveRequest r;
    r.set_lease_id(leaseA);
    r.set_turntable_deg(45);
    v1::RigStatus out;
    REQUIRE(c.rig->Move(&context, r, &out).ok());
    CHECK(out.turntable_deg() == Approx(45).margin(0.01));
    CHECK(out.lock().client_name() == "alice@desk");
    CHECK(out.lock().lease_id().empty());  // the lease id is the holder's, never shown
  }
  {
    // A session cannot take the rig from the lock holder.
    const v1::Session s = c.create(smallFullPlan());
    const grpc::Status st = c.call(&v1::Sessions::Stub::StartSession, s.id());
    CHECK(st.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
    CHECK_THAT(st.error_message(), Contains("alice@desk"));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));  // the 1 s lease runs out
  {
    grpc::ClientContext context;
    v1::RenewLockRequest r;
    r.set_lease_id(leaseA);
    r.set_lease_s(10);
    v1::RenewLockResponse out;
    CHECK(c.rig->RenewLock(&context, r, &out).error_code() == grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    grpc::ClientContext context;
    v1::AcquireLockRequest r;
    r.set_client_name("bob");
    r.set_lease_s(10);
    v1::AcquireLockResponse out;
    REQUIRE(c.rig->AcquireLock(&context, r, &out).ok());
    grpc::ClientContext snapContext;
    v1::SnapFrameRequest snap;
    snap.set_lease_id(out.lease_id());
    snap.set_exposure_us(5000);
    auto stream = c.rig->SnapFrame(&snapContext, snap);
    v1::FrameChunk chunk;
    std::size_t bytes = 0;
    std::uint32_t width = 0;
    while (stream->Read(&chunk)) {
      bytes += chunk.data().size();
      if (chunk.offset_bytes() == 0) width = chunk.width_px();
    }
    REQUIRE(stream->Finish().ok());
    CHECK(width == kWidthPx);
    CHECK(bytes == std::size_t{kWidthPx} * kHeightPx * 2);
  }
}

TEST_CASE("malformed requests are refused with INVALID_ARGUMENT naming the field", "[daemon][gige]") {
  DaemonFixture f("invalid");
  Clients& c = *f.clients;
  const auto expectInvalid = [](const grpc::Status& st, const std::string& field) {
    INFO(st.error_message());
    CHECK(st.error_code() == grpc::StatusCode::INVALID_ARGUMENT);
    CHECK_THAT(st.error_message(), Contains(field));
  };
  grpc::Status st;
  c.create(smallFullPlan(), "", &st);
  expectInvalid(st, "name");
  c.create(smallFullPlan({30, 500}), "x", &st);
  expectInvalid(st, "plan.turntable_deg[1]");
  c.create(smallFullPlan({30}, {1000, -5}), "x", &st);
  expectInvalid(st, "plan.bracket.exposures_us[1]");
  {
    v1::Plan plan = smallFullPlan();
    plan.mutable_grid()->set_emission_last_nm(900);  // beyond the detection filter
    c.create(plan, "x", &st);
    expectInvalid(st, "plan.grid.emission_last_nm");
  }
  {
    grpc::ClientContext context;
    v1::AcquireLockRequest r;
    r.set_client_name("x");
    r.set_lease_s(0);
    v1::AcquireLockResponse out;
    expectInvalid(c.rig->AcquireLock(&context, r, &out), "lease_s");
  }
  {
    grpc::ClientContext context;
    v1::WatchStatusRequest r;
    r.set_heartbeat_s(0.01);
    auto stream = c.rig->WatchStatus(&context, r);
    v1::RigStatus out;
    while (stream->Read(&out)) {}
    expectInvalid(stream->Finish(), "heartbeat_s");
  }
  CHECK(c.call(&v1::Sessions::Stub::GetSession, "no-such-session").error_code() == grpc::StatusCode::NOT_FOUND);
  expectInvalid(c.call(&v1::Sessions::Stub::GetSession, ""), "id");
  {
    grpc::ClientContext context;
    v1::CancelSessionRequest r;
    r.set_id("whatever");
    v1::Session out;
    expectInvalid(c.sessions->CancelSession(&context, r, &out), "reason");
  }
  {
    const v1::Session s = c.create(smallFullPlan());
    grpc::ClientContext context;
    v1::FrameRequest r;
    r.set_session_id(s.id());
    r.set_frame_index(0);  // nothing measured yet
    auto stream = c.data->GetFrame(&context, r);
    v1::FrameChunk chunk;
    while (stream->Read(&chunk)) {}
    expectInvalid(stream->Finish(), "frame_index");
    grpc::ClientContext sliceContext;
    v1::TableSliceRequest slice;
    slice.set_session_id(s.id());
    slice.mutable_pair()->set_excitation_nm(560);
    slice.mutable_pair()->set_emission_nm(400);  // λo < λi does not exist
    v1::TableSlice out;
    expectInvalid(c.data->GetTableSlice(&sliceContext, slice, &out), "pair");
    grpc::ClientContext nanContext;
    slice.mutable_pair()->set_excitation_nm(std::nan(""));
    slice.mutable_pair()->set_emission_nm(std::nan(""));
    const grpc::Status nan = c.data->GetTableSlice(&nanContext, slice, &out);
    expectInvalid(nan, "pair");
    CHECK_THAT(nan.error_message(), Catch::Contains("finite"));
  }
  {
    grpc::ClientContext context;
    v1::BuildPlanRequest r;
    r.set_strategy(v1::Plan::FULL);
    r.set_first_deg(10), r.set_last_deg(20), r.set_step_deg(0);
    v1::Plan out;
    expectInvalid(c.plans->BuildPlan(&context, r, &out), "step_deg");
  }
}

TEST_CASE("two clients watch one session: both see every progress step and the end", "[daemon][gige]") {
  DaemonFixture f("watch");
  Clients& c = *f.clients;
  const v1::Session s = c.create(smallFullPlan());
  struct Seen {
    std::vector<std::uint64_t> progress;
    std::vector<int> states;
    bool finished = false;
  };
  Seen seen[2];
  std::atomic<int> ready{0};
  std::vector<std::thread> watchers;
  for (int i = 0; i < 2; ++i)
    watchers.emplace_back([&, i] {
      Clients own(f.daemon->addresses().front());
      grpc::ClientContext context;
      v1::SessionRequest r;
      r.set_id(s.id());
      auto stream = own.sessions->WatchSession(&context, r);
      v1::SessionEvent ev;
      bool first = true;
      while (stream->Read(&ev)) {
        if (first) ++ready, first = false;
        if (ev.has_progress()) seen[i].progress.push_back(ev.progress().steps_done());
        if (ev.has_snapshot()) seen[i].states.push_back(ev.snapshot().state());
      }
      seen[i].finished = stream->Finish().ok();
    });
  while (ready < 2) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, s.id()).ok());
  for (auto& t : watchers) t.join();
  for (const Seen& w : seen) {
    CHECK(w.finished);
    REQUIRE(!w.progress.empty());
    CHECK(std::is_sorted(w.progress.begin(), w.progress.end()));
    CHECK(w.progress.back() == 13);
    REQUIRE(w.states.size() >= 3);
    CHECK(w.states.front() == v1::CREATED);
    CHECK(w.states.back() == v1::DONE);
  }
  CHECK(seen[0].progress == seen[1].progress);
}

/// A unary call with hand-rolled request bytes (GenericStub): the status and the response bytes.
std::pair<grpc::Status, std::string> rawUnaryCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                                                  const std::string& requestBytes) {
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  grpc::Slice slice(requestBytes.data(), requestBytes.size());
  grpc::ByteBuffer request(&slice, 1), response;
  std::mutex m;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  generic.UnaryCall(&context, method, grpc::StubOptions(), &request, &response, [&](grpc::Status s) {
    std::lock_guard lock(m);
    status = s;
    done = true;
    cv.notify_all();
  });
  std::unique_lock lock(m);
  cv.wait_for(lock, std::chrono::seconds(5), [&] { return done; });
  REQUIRE(done);
  std::string bytes;
  std::vector<grpc::Slice> slices;
  if (status.ok() && response.Dump(&slices).ok())
    for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  return {status, bytes};
}

TEST_CASE("health and reflection are served beside brrdf.v1", "[daemon][gige]") {
  DaemonFixture f("health");
  // grpc.health.v1.Health/Check with an empty service name, by hand-rolled bytes: the request
  // message is empty, the response is field 1 (status) = 1 (SERVING): bytes 08 01.
  const auto [status, bytes] = rawUnaryCall(f.clients->channel, "/grpc.health.v1.Health/Check", "");
  REQUIRE(status.ok());
  CHECK(bytes == std::string("\x08\x01", 2));
}

TEST_CASE("a request that is not its message gets INVALID_ARGUMENT naming the message type", "[daemon][gige]") {
  DaemonFixture f("unparsable");
  // 0xff… is no protobuf field key; a field 3 (plan) whose length runs past the end is cut short.
  const std::string garbage("\xff\xff\xff\xff", 4);
  const std::string truncated("\x1a\x40\x08\x01", 4);
  for (const auto& [method, type] : std::vector<std::pair<std::string, std::string>>{
           {"/brrdf.v1.Sessions/CreateSession", "brrdf.v1.CreateSessionRequest"},
           {"/brrdf.v1.Plans/EstimatePlan", "brrdf.v1.Plan"},
           {"/brrdf.v1.Plans/BuildPlan", "brrdf.v1.BuildPlanRequest"}}) {
    for (const std::string& bytes : {garbage, truncated}) {
      const auto [status, answer] = rawUnaryCall(f.clients->channel, method, bytes);
      INFO(method << ": " << status.error_message());
      CHECK(status.error_code() == grpc::StatusCode::INVALID_ARGUMENT);
      CHECK_THAT(status.error_message(), Contains(type) && Contains("protobuf wire format"));
    }
  }
  // A message that parses is still the handler's to judge (here: no name).
  const auto [status, answer] = rawUnaryCall(f.clients->channel, "/brrdf.v1.Sessions/CreateSession", "");
  CHECK(status.error_code() == grpc::StatusCode::INVALID_ARGUMENT);
  CHECK_THAT(status.error_message(), Contains("name") && !Contains("wire format"));
}

TEST_CASE("a METERED plan takes only the exposures each step needs, metered on the previous angle", "[daemon][metered][gige]") {
  sim::SimRigOptions options = smallSimOptions();
  options.clockMode = sim::ClockMode::kStepped;  // rig time compared with the estimate: the devices' alone
  DaemonFixture f("metered", options, "spectralon");
  Clients& c = *f.clients;
  const std::vector<double> ladder{1000, 4000, 16000, 64000, 256000, 1024000};
  v1::Plan plan = smallFullPlan({30, 50, 70}, ladder);
  plan.mutable_bracket()->set_kind(v1::Bracket::METERED);
  plan.mutable_bracket()->set_snr(20);
  plan.mutable_bracket()->set_floor_fraction(0.05);
  grpc::Status status;
  const v1::Session created = c.create(plan, "metered", &status);
  INFO(status.error_message());
  REQUIRE(status.ok());
  REQUIRE(c.call(&v1::Sessions::Stub::StartSession, created.id()).ok());
  const v1::Session done = c.waitFor(created.id(), terminal);
  INFO(done.state_reason());
  REQUIRE(done.state() == v1::DONE);
  store::SessionReader reader = store::SessionReader::open(done.file_path());
  const store::SessionSummary summary = reader.summary();
  REQUIRE(summary.steps.size() == 25);  // darks + the probe survey of 6 pairs + 3 angles × 6 pairs
  // The survey: one 16 ms frame per pair at the first angle, stored, nothing binned. Each pair's
  // first step is then metered on its probe and closes the loop from its own merge; the later
  // angles are metered on the previous one. Either way, fewer frames than the ladder.
  std::size_t first = 0, later = 0;
  std::set<std::int32_t> surveyed;
  const std::vector<store::FrameRecord> frames = reader.frameRecords();
  for (std::size_t i = 1; i < summary.steps.size(); ++i) {
    const store::StepRecord& s = summary.steps[i];
    if (i <= 6) {
      CHECK(s.turntableDeg == 30);
      CHECK(s.frameCount == 1);
      CHECK(frames.at(s.firstFrame).exposureUs == 16000);
      CHECK(s.samples == 0);
      surveyed.insert(s.pairIndex);
      continue;
    }
    CHECK(s.samples > 0);
    (s.turntableDeg == 30 ? first : later) += s.frameCount;
  }
  CHECK(surveyed.size() == 6);
  CHECK(first < 6 * ladder.size());
  CHECK(first >= 6);
  CHECK(later < 12 * ladder.size());
  CHECK(later >= 12);
  bool summarised = false;
  for (const std::string& d : done.decisions())
    summarised = summarised || (d.find("metered brackets: 18 steps") != std::string::npos &&
                                d.find("after a probe survey of 6 pairs") != std::string::npos);
  CHECK(summarised);
  bool predicted = false;  // the plan's first prediction, once the survey has shown every pair
  for (const std::string& d : done.decisions())
    predicted = predicted || d.find("probe survey of 6 pairs at 30.00°: the plan is predicted to take") != std::string::npos;
  CHECK(predicted);
  CHECK(done.progress().rig_time_spent_s() < created.estimate().rig_time_s());  // the estimate is the full ladder
  // Still Lambertian-flat: the metered merge keeps its noise target.
  const Spread flat = spreadOf(reader.tableSlab(3));
  REQUIRE(flat.bins >= 20);
  CHECK(flat.relativeSd < 0.1);
}
