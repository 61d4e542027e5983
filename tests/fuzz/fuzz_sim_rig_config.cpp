// fuzz_sim_rig_config.cpp — brrdf-sim's rig config reader on arbitrary text: a config or a
// RigConfigError, nothing else.
#include "brrdf/sim/rig_config.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)brrdf::sim::parseSimRigConfig(brrdf::fuzz::textOf(data, size), "fuzz-rig.toml");
  } catch (const brrdf::sim::RigConfigError& e) {
    brrdf::fuzz::require(std::string_view(e.what()).size() > 0, "a refused sim rig config says why");
  }
  return 0;
}
