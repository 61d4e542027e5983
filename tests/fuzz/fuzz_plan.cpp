// fuzz_plan.cpp — plan and request validation from protobuf bytes, as brrdfd receives them.
// The first byte picks the message (a Plan as CreateSession / EstimatePlan take it, a
// BuildPlanRequest, a CreateSessionRequest); the rest is its wire encoding. Properties: what
// validation accepts expands to at most the rig's step limit (plus the dark series), its
// estimate is finite and counts the same steps, and the plan stored in the session file (as
// protobuf JSON) reads back as the same plan; what it refuses names a field.
#include <cmath>

#include <google/protobuf/stubs/logging.h>

#include "brrdf/acquisition/plan.hpp"
#include "brrdf/daemon/convert.hpp"
#include "fuzz_support.hpp"

namespace {
using namespace brrdf::acquisition;
using brrdf::fuzz::require;

/// brrdf-sim's rig (deploy/rig/sim.toml): an LED below the filters and a dark slot.
RigLimits simRig() {
  RigLimits rig;
  rig.leds = {{2, 365.0}, {3, 385.0}};
  rig.darkSlot = 6;
  return rig;
}

void checkAccepted(const PlanSpec& plan, const RigLimits& rig) {
  const brrdf::PairSet pairs = pairSetOf(plan.grid);
  const std::vector<ExecStep> steps = expandPlan(plan, pairs);
  require(!steps.empty() && steps.size() <= rig.maxSteps + 1, "a valid plan expands to 1 … max steps + 1 steps");
  const PlanEstimate estimate = estimatePlan(plan, rig, TimingModel{}, 64, 48);
  require(std::isfinite(estimate.rigTimeS) && estimate.rigTimeS >= 0.0, "a valid plan's rig time is finite");
  require(estimate.steps >= steps.size(), "the estimate walks every expanded step");
  brrdf::v1::Plan stored;
  brrdf::daemon::toProto(plan, stored);
  std::string error;
  const std::optional<PlanSpec> back = brrdf::daemon::planFromJson(brrdf::daemon::planToJson(stored), error);
  require(back.has_value(), "the stored plan's JSON reads back");
  require(*back == plan, "the stored plan reads back as the same plan");
}

void check(const PlanSpec& plan, const RigLimits& rig) {
  if (const std::optional<FieldError> error = validatePlan(plan, rig)) {
    require(!error->field.empty() && !error->message.empty(), "a refused plan names its field and why");
    return;
  }
  checkAccepted(plan, rig);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Invalid UTF-8 in a string field is a parse failure, which protobuf also logs: thousands of
  // lines a second would drown the fuzzer's own output.
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const RigLimits rig = simRig();
  const auto* wire = data + 1;
  const int length = static_cast<int>(size - 1);
  switch (data[0] % 3) {
    case 0: {
      brrdf::v1::Plan message;
      if (message.ParseFromArray(wire, length)) check(brrdf::daemon::fromProto(message), rig);
      break;
    }
    case 1: {
      brrdf::v1::BuildPlanRequest message;
      if (!message.ParseFromArray(wire, length)) break;
      const PlanResult built = buildPlan(brrdf::daemon::fromProto(message), rig);
      if (const auto* error = std::get_if<FieldError>(&built)) {
        require(!error->field.empty() && !error->message.empty(), "a refused request names its field and why");
        break;
      }
      const PlanSpec& plan = std::get<PlanSpec>(built);
      require(!validatePlan(plan, rig).has_value(), "a built plan validates");
      checkAccepted(plan, rig);
      break;
    }
    default: {
      brrdf::v1::CreateSessionRequest message;
      if (message.ParseFromArray(wire, length) && message.has_plan()) check(brrdf::daemon::fromProto(message.plan()), rig);
      break;
    }
  }
  return 0;
}
