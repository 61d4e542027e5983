// fuzz_material.cpp — material files (docs/materials.md) on arbitrary text: a material or a
// MaterialError, nothing else. A named mix component resolves in a folder that does not exist,
// then in the installed library (trusted files), so no input reads a file of its choosing.
#include "brrdf/sim/material_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const brrdf::sim::Material material =
        brrdf::sim::parseMaterial(brrdf::fuzz::textOf(data, size), "fuzz.toml", "/nonexistent-brrdf-fuzz");
    (void)material;
  } catch (const brrdf::sim::MaterialError& e) {
    brrdf::fuzz::require(std::string_view(e.what()).size() > 0, "a refused material says why");
  }
  return 0;
}
