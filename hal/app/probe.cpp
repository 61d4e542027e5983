// probe.cpp — brrdf-hal-probe: open a rig config's devices and report identity, range, state.
#include <cstdio>
#include <iostream>

#include "brrdf/hal/rig.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf_build_info.hpp"

int main(int argc, char** argv) {
  if (argc == 2 && std::string(argv[1]) == "--version") {
    std::cout << "brrdf-hal-probe " BRRDF_VERSION " (commit " BRRDF_COMMIT ")\n";
    return 0;
  }
  if (argc != 2 || std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help") {
    std::cerr << "usage: brrdf-hal-probe RIG.toml | --version\n"
                 "Opens every device of the rig config and prints its identity, range and state.\n"
                 "Exit status: 0 all devices answered, 1 some did not, 2 the config is unusable.\n";
    return argc == 2 ? 0 : 2;
  }
  const brrdf::hal::Result<brrdf::hal::RigConfig> config = brrdf::hal::loadRigConfig(argv[1]);
  if (!config) {
    std::cerr << "brrdf-hal-probe: " << config.error().what() << "\n";
    return 2;
  }
  brrdf::hal::Rig rig = brrdf::hal::Rig::open(config.value());
  bool allOk = true;
  for (const brrdf::hal::DeviceReport& r : rig.probe()) {
    std::cout << (r.ok ? "ok    " : "FAIL  ") << r.role << " — " << r.uri << "\n      " << r.detail << "\n";
    allOk = allOk && r.ok;
  }
  return allOk ? 0 : 1;
}
