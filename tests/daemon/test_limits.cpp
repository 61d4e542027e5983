// test_limits.cpp — [limits]: what one client may take of brrdfd. A huge message is refused from
// its length, watchers that never read hold only their own slots, 200 idle connections cost no
// threads, plan calls are rate-limited per client; and the status call still answers meanwhile.
#include <catch2/catch.hpp>

#include <dirent.h>

#include <thread>

#include "brrdf/daemon/client_limits.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

int threadsOfThisProcess() {
  int n = 0;
  if (DIR* d = ::opendir("/proc/self/task")) {
    while (const dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') ++n;
    ::closedir(d);
  }
  return n;
}

/// A brrdf-sim without its camera (no [gige] lock) and a brrdfd with `limits` as [limits].
struct LimitedDaemon {
  explicit LimitedDaemon(const std::string& limits) : sim(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), options()), dir(freshDir("limits")) {
    std::string rig = rigTomlFor(sim.endpointInfo());
    const std::string camera = "uri = \"gige://127.0.0.1\"";
    rig.replace(rig.find(camera), camera.size(), "uri = \"tcp://127.0.0.1:9\"");
    writeText(dir / "rig.toml", rig);
    writeText(dir / "brrdfd.toml", daemonToml("[limits]\n" + limits));
    config = daemon::loadDaemonConfig(dir / "brrdfd.toml");
    daemon = std::make_unique<daemon::Daemon>(config);
  }
  ~LimitedDaemon() {
    daemon.reset();
    std::filesystem::remove_all(dir);
  }
  static sim::SimRigOptions options() {
    sim::SimRigOptions o = smallSimOptions();
    o.serveCamera = false;
    return o;
  }
  [[nodiscard]] std::shared_ptr<grpc::Channel> channel(int distinct = 0) const {
    grpc::ChannelArguments args;
    args.SetInt("brrdf.test.connection", distinct);  // a distinct argument: a connection of its own
    args.SetMaxSendMessageSize(-1);
    return grpc::CreateCustomChannel(daemon->addresses().front(), grpc::InsecureChannelCredentials(), args);
  }
  sim::SimRig sim;
  std::filesystem::path dir;
  daemon::DaemonConfig config;
  std::unique_ptr<daemon::Daemon> daemon;
};

grpc::Status getStatus(const std::shared_ptr<grpc::Channel>& channel, double deadlineS = 5) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int>(deadlineS * 1000)));
  v1::RigStatus out;
  return v1::Rig::NewStub(channel)->GetStatus(&context, v1::GetStatusRequest(), &out);
}

}  // namespace

TEST_CASE("limits: a client is its address without the port, every unix-socket client one", "[daemon][limits]") {
  CHECK(daemon::clientOf("ipv4:192.0.2.7:41234") == "ipv4:192.0.2.7");
  CHECK(daemon::clientOf("ipv6:[::1]:5000") == "ipv6:[::1]");
  CHECK(daemon::clientOf("unix:/var/lib/brrdf/sessions/brrdfd.sock") == "unix");
  CHECK(daemon::clientOf("unix:") == "unix");
}

TEST_CASE("limits: watch slots and the plan-call bucket, per client", "[daemon][limits]") {
  daemon::ServerLimits l;
  l.watchersPerClient = 2;
  l.plansPerSecond = 1;  // burst 2
  daemon::ClientLimits limits(l);
  {
    auto a = limits.watch("ipv4:10.0.0.1:1");
    auto b = limits.watch("ipv4:10.0.0.1:2");
    REQUIRE(std::holds_alternative<daemon::ClientLimits::WatchSlot>(a));
    REQUIRE(std::holds_alternative<daemon::ClientLimits::WatchSlot>(b));
    const auto c = limits.watch("ipv4:10.0.0.1:3");
    REQUIRE(std::holds_alternative<daemon::ApiError>(c));
    CHECK(std::get<daemon::ApiError>(c).code == daemon::ApiCode::kResourceExhausted);
    CHECK_THAT(std::get<daemon::ApiError>(c).message, Contains("this client (ipv4:10.0.0.1) has 2 watch streams open"));
    CHECK(std::holds_alternative<daemon::ClientLimits::WatchSlot>(limits.watch("ipv4:10.0.0.2:1")));  // another client
    CHECK(limits.openWatches("ipv4:10.0.0.1:9") == 2);
  }
  CHECK(limits.openWatches("ipv4:10.0.0.1:9") == 0);  // the slots went with their streams
  CHECK_FALSE(limits.planCall("ipv4:10.0.0.1:1").has_value());
  CHECK_FALSE(limits.planCall("ipv4:10.0.0.1:2").has_value());
  const std::optional<daemon::ApiError> third = limits.planCall("ipv4:10.0.0.1:3");
  REQUIRE(third.has_value());
  CHECK_THAT(third->message, Contains("plans_per_second"));
  CHECK_FALSE(limits.planCall("ipv4:10.0.0.3:1").has_value());  // another client has its own
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  CHECK_FALSE(limits.planCall("ipv4:10.0.0.1:4").has_value());  // refilled
}

TEST_CASE("limits: a 64 MiB request is refused from its length, and brrdfd serves on", "[daemon][limits]") {
  LimitedDaemon d("max_message_mb = 16\n");
  const auto channel = d.channel();
  v1::CreateSessionRequest r;
  r.set_name(std::string(64u << 20, 'x'));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::Session out;
  const grpc::Status s = v1::Sessions::NewStub(channel)->CreateSession(&context, r, &out);
  CHECK(s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED);
  CHECK(getStatus(d.channel(1)).ok());
}

TEST_CASE("limits: watchers that never read hold only their slots, the next is refused, status still answers",
          "[daemon][limits]") {
  LimitedDaemon d("watchers_per_client = 3\n");
  const auto channel = d.channel();
  auto rig = v1::Rig::NewStub(channel);
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::unique_ptr<grpc::ClientReader<v1::RigStatus>>> readers;
  v1::WatchStatusRequest r;
  r.set_heartbeat_s(0.1);  // they would be sent a status 10× a second: nobody reads them
  for (int i = 0; i < 3; ++i) {
    contexts.push_back(std::make_unique<grpc::ClientContext>());
    readers.push_back(rig->WatchStatus(contexts.back().get(), r));
    v1::RigStatus first;
    REQUIRE(readers.back()->Read(&first));  // open (then never read again)
  }
  {
    grpc::ClientContext context;
    auto fourth = rig->WatchStatus(&context, r);
    v1::RigStatus none;
    CHECK_FALSE(fourth->Read(&none));
    const grpc::Status s = fourth->Finish();
    CHECK(s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED);
    CHECK_THAT(s.error_message(), Contains("watchers_per_client"));
  }
  // Meanwhile (3 s of statuses unread) the daemon answers at once.
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const auto before = std::chrono::steady_clock::now();
  CHECK(getStatus(d.channel(1), 2).ok());
  CHECK(std::chrono::steady_clock::now() - before < std::chrono::seconds(2));
  for (auto& c : contexts) c->TryCancel();
  for (auto& reader : readers) (void)reader->Finish();
  // Their slots are free again (a cancelled stream's handler notices within 0.25 s).
  bool opened = false;
  for (int i = 0; i < 20 && !opened; ++i) {
    grpc::ClientContext context;
    auto next = rig->WatchStatus(&context, r);
    v1::RigStatus first;
    opened = next->Read(&first);
    context.TryCancel();
    (void)next->Finish();
    if (!opened) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  CHECK(opened);
}

TEST_CASE("limits: 200 idle connections cost brrdfd no threads, and it serves on", "[daemon][limits]") {
  LimitedDaemon d("");
  REQUIRE(getStatus(d.channel(0)).ok());
  const int threadsBefore = threadsOfThisProcess();
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int i = 1; i <= 200; ++i) {
    channels.push_back(d.channel(i));
    REQUIRE(getStatus(channels.back()).ok());  // connected, one call, then idle
  }
  const int threadsAfter = threadsOfThisProcess();
  INFO("threads " << threadsBefore << " → " << threadsAfter << " with 200 idle connections");
  CHECK(threadsAfter - threadsBefore < 40);  // the clients' and the server's pools, not a thread a connection
  CHECK(getStatus(d.channel(1000)).ok());
}

TEST_CASE("limits: plan calls beyond plans_per_second are refused per client, and the next second's go on", "[daemon][limits]") {
  LimitedDaemon d("plans_per_second = 2\n");
  const auto channel = d.channel();
  auto plans = v1::Plans::NewStub(channel);
  int refused = 0;
  for (int i = 0; i < 10; ++i) {
    grpc::ClientContext context;
    v1::PlanEstimate out;
    const grpc::Status s = plans->EstimatePlan(&context, v1::Plan(), &out);
    if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++refused;
      CHECK_THAT(s.error_message(), Contains("plans_per_second"));
    }
  }
  CHECK(refused >= 5);  // a burst of 4, then 2 a second
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  grpc::ClientContext context;
  v1::PlanEstimate out;
  CHECK(plans->EstimatePlan(&context, v1::Plan(), &out).error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED);
}

TEST_CASE("limits: the validator's largest CUSTOM plan (100 000 steps) can be sent, a larger one is refused by validation",
          "[daemon][limits]") {
  LimitedDaemon d("");
  auto plans = v1::Plans::NewStub(d.channel());
  auto customPlan = [](std::size_t steps) {
    v1::Plan plan = smallFullPlan();
    plan.set_strategy(v1::Plan::CUSTOM);
    plan.clear_turntable_deg();
    for (std::size_t i = 0; i < steps; ++i) {
      v1::PlanStep* s = plan.add_steps();
      s->set_turntable_deg(30 + static_cast<double>(i % 4) * 10);
      s->mutable_pair()->set_excitation_nm(400 + 160 * static_cast<double>(i % 3));
      s->mutable_pair()->set_emission_nm(720);
      s->mutable_bracket()->set_kind(v1::Bracket::FIXED);
      s->mutable_bracket()->add_exposures_us(1000);
    }
    return plan;
  };
  const v1::Plan largest = customPlan(100000);
  INFO("a 100 000-step plan is " << largest.ByteSizeLong() << " bytes");
  CHECK(largest.ByteSizeLong() > (4u << 20));  // beyond gRPC's default 4 MiB
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  v1::PlanEstimate estimate;
  const grpc::Status sent = plans->EstimatePlan(&context, largest, &estimate);
  CHECK(sent.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED);
  CHECK_THAT(sent.error_message(), !Contains("steps; at most"));

  grpc::ClientContext again;
  again.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  const grpc::Status larger = plans->EstimatePlan(&again, customPlan(100001), &estimate);
  CHECK(larger.error_code() == grpc::StatusCode::INVALID_ARGUMENT);
  CHECK_THAT(larger.error_message(), Contains("the plan has 100001 steps; at most 100000 are allowed"));
}
