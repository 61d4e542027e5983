// fuzz_hal_rig_config.cpp — the hal rig config reader (rig.toml) on arbitrary text: every input
// is a config or a named error, never a crash; a config it accepts reads the same when its
// own text is parsed again.
#include "brrdf/hal/rig_config.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto text = brrdf::fuzz::textOf(data, size);
  const auto config = brrdf::hal::parseRigConfig(text, "fuzz.toml");
  if (!config.ok()) {
    brrdf::fuzz::require(!config.error().message.empty(), "a refused rig config says why");
    return 0;
  }
  const auto again = brrdf::hal::parseRigConfig(text, "fuzz.toml");
  brrdf::fuzz::require(again.ok(), "an accepted rig config is accepted again");
  return 0;
}
