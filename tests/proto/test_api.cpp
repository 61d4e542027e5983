// test_api.cpp — the generated brrdf.v1 API: every service and method the daemon issue needs is
// declared, with the streaming shape it needs, and messages survive the wire.
#include <catch2/catch.hpp>

#include <google/protobuf/descriptor.h>

#include "brrdf/v1/data.grpc.pb.h"
#include "brrdf/v1/plan.grpc.pb.h"
#include "brrdf/v1/rig.grpc.pb.h"
#include "brrdf/v1/session.grpc.pb.h"

namespace {

// The generated pool holds a file's descriptors once its object is linked: name one message of
// each file (a daemon does so anyway), since a static library drops unreferenced objects.
[[maybe_unused]] const bool kLinked = brrdf::v1::RigStatus::descriptor() && brrdf::v1::Plan::descriptor() &&
                                      brrdf::v1::Session::descriptor() && brrdf::v1::TableSlice::descriptor() &&
                                      brrdf::v1::Progress::descriptor();

const google::protobuf::MethodDescriptor* method(const std::string& service, const std::string& name) {
  const auto* pool = google::protobuf::DescriptorPool::generated_pool();
  const auto* s = pool->FindServiceByName("brrdf.v1." + service);
  REQUIRE(s != nullptr);
  return s->FindMethodByName(name);
}

}  // namespace

TEST_CASE("brrdf.v1 declares every call of the daemon's API with its streaming shape", "[proto]") {
  // (service, method, server streaming)
  const std::vector<std::tuple<std::string, std::string, bool>> calls = {
      {"Rig", "GetStatus", false},          {"Rig", "WatchStatus", true},
      {"Rig", "AcquireLock", false},        {"Rig", "RenewLock", false},
      {"Rig", "ReleaseLock", false},        {"Rig", "Home", false},
      {"Rig", "Move", false},               {"Rig", "TuneFilters", false},
      {"Rig", "SelectLed", false},          {"Rig", "SnapFrame", true},
      {"Plans", "BuildPlan", false},        {"Plans", "ValidatePlan", false},
      {"Plans", "EstimatePlan", false},     {"Sessions", "CreateSession", false},
      {"Sessions", "StartSession", false},  {"Sessions", "PauseSession", false},
      {"Sessions", "ResumeSession", false}, {"Sessions", "CancelSession", false},
      {"Sessions", "GetSession", false},    {"Sessions", "ListSessions", false},
      {"Sessions", "WatchSession", true},   {"Data", "GetTableSlice", false},
      {"Data", "GetFrame", true},           {"Data", "DownloadSessionFile", true},
  };
  for (const auto& [service, name, streaming] : calls) {
    INFO(service << "." << name);
    const auto* m = method(service, name);
    REQUIRE(m != nullptr);
    CHECK(m->server_streaming() == streaming);
    CHECK_FALSE(m->client_streaming());
  }
}

TEST_CASE("Units are in the field names of every numeric field that has a unit", "[proto]") {
  const auto* pool = google::protobuf::DescriptorPool::generated_pool();
  // Spot checks of the convention on the messages a client fills in most.
  for (const auto& [message, field] : std::vector<std::pair<std::string, std::string>>{
           {"MoveRequest", "turntable_deg"}, {"TuneFiltersRequest", "illumination_nm"},
           {"SnapFrameRequest", "exposure_us"}, {"AcquireLockRequest", "lease_s"},
           {"WavelengthPair", "excitation_nm"}, {"PlanEstimate", "rig_time_s"},
           {"Progress", "eta_s"}, {"FileChunk", "offset_bytes"}}) {
    const auto* d = pool->FindMessageTypeByName("brrdf.v1." + message);
    REQUIRE(d != nullptr);
    INFO(message << "." << field);
    CHECK(d->FindFieldByName(field) != nullptr);
  }
}

TEST_CASE("A plan and a session event survive the wire unchanged", "[proto]") {
  brrdf::v1::Plan plan;
  plan.set_strategy(brrdf::v1::Plan::PCA_STEERED);
  for (double b = 5; b <= 150; b += 5) plan.add_turntable_deg(b);
  for (double b : {5.0, 70.0, 150.0}) plan.add_basis_deg(b);
  plan.set_pairs_per_angle(5);
  auto* bracket = plan.mutable_bracket();
  bracket->set_kind(brrdf::v1::Bracket::FIXED);
  for (double t = 1000; t <= 16384000; t *= 2) bracket->add_exposures_us(t);
  const std::string wire = plan.SerializeAsString();
  brrdf::v1::Plan back;
  REQUIRE(back.ParseFromString(wire));
  CHECK(back.turntable_deg_size() == 30);
  CHECK(back.basis_deg(1) == 70.0);
  CHECK(back.bracket().exposures_us_size() == 15);
  CHECK(back.bracket().exposures_us(14) == 16384000.0);
  CHECK(back.SerializeAsString() == wire);

  brrdf::v1::SessionEvent event;
  event.mutable_notice()->set_severity(brrdf::v1::Notice::WARNING);
  event.mutable_notice()->set_device("camera");
  brrdf::v1::SessionEvent parsed;
  REQUIRE(parsed.ParseFromString(event.SerializeAsString()));
  CHECK(parsed.event_case() == brrdf::v1::SessionEvent::kNotice);
  CHECK(parsed.notice().device() == "camera");
  // Garbage is refused, not half-parsed into a plan.
  brrdf::v1::Plan garbage;
  CHECK_FALSE(garbage.ParseFromString(std::string("\xff\xff\xff\xff\x0f", 5)));
}
