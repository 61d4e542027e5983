// main.cpp — brrdf-sim: the virtual rig process, serving all four devices on 127.0.0.1 and ptys.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/material_generator.hpp"
#include "brrdf/sim/rig.hpp"
#include "brrdf/sim/rig_config.hpp"
#include "brrdf_build_info.hpp"

namespace {
volatile std::sig_atomic_t stopRequested = 0;
void onSignal(int) { stopRequested = 1; }
}  // namespace

int main(int argc, char** argv) try {
  CLI::App app{"brrdf-sim — a virtual bispectral BRRDF rig speaking the real device protocols:\n"
               "Modbus TCP/RTU turntable, two VariSpec-style filters and an FW102C-style LED wheel\n"
               "(TCP and ptys), a GigE Vision camera on 127.0.0.1, and a control socket for status\n"
               "and faults."};
  app.set_version_flag("--version", "brrdf-sim " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  std::string materialName = "spectralon";
  std::string rigFile;
  std::filesystem::path materialsDir = brrdf::sim::defaultMaterialsDir();
  double timeScale = 1.0;
  std::string clockMode = "scaled";
  std::uint64_t seed = 1;
  std::string faults;
  bool noCamera = false, noPty = false, listMaterials = false, anyPorts = false;
  int controlPort = 7199;
  std::string logLevel = "info";
  app.add_option("--material", materialName, "material name from the library, or a .toml file")
      ->capture_default_str();
  app.add_option("--materials-dir", materialsDir, "the material library")->capture_default_str();
  app.add_option("--rig", rigFile, "rig config (TOML; see docs/simulator.md)")->check(CLI::ExistingFile);
  app.add_option("--time-scale", timeScale, "run device actions this many times faster than real time (≥ 1)")
      ->check(CLI::Range(1.0, 1e9))->capture_default_str();
  app.add_option("--clock", clockMode,
                 "rig clock: 'scaled' (off the wall, busy time at --time-scale×, idle time at 1×) or "
                 "'stepped' (only declared device activity counts, each finished when a client looks: "
                 "no wall time, the same rig time every run)")
      ->check(CLI::IsMember({"scaled", "stepped"}))->capture_default_str();
  app.add_option("--seed", seed, "noise seed: the same seed gives the same frames (with --generate-materials: the first material's seed)")->capture_default_str();
  app.add_option("--faults", faults, "control commands to apply at start, ';'-separated, e.g. "
                                     "'fault camera drop 2; fault wheel stall on'");
  app.add_option("--control-port", controlPort, "control socket port on 127.0.0.1")->capture_default_str();
  app.add_flag("--any-ports", anyPorts, "take free ports instead of the rig config's (printed at start)");
  app.add_flag("--no-camera", noCamera, "do not serve the GigE camera");
  app.add_flag("--no-pty", noPty, "serve on TCP only, no ptys");
  app.add_flag("--list-materials", listMaterials, "print the material library and exit");
  std::filesystem::path generateDir;
  std::size_t generateCount = 20;
  std::vector<std::string> generateKinds;
  app.add_option("--generate-materials", generateDir,
                 "write --count random, validated materials (seeds --seed, --seed + 1, …) into this folder and exit "
                 "(docs/materials.md: generated materials)");
  app.add_option("--count", generateCount, "how many materials --generate-materials writes")->capture_default_str();
  app.add_option("--kinds", generateKinds, "the kinds to cycle through: paint, paint2, paper, cloth, plain, mix (default: all)")
      ->delimiter(',');
  app.add_option("--log-level", logLevel, "trace, debug, info, warn, error")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(logLevel));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %^%l%$ %v", spdlog::pattern_time_type::utc);  // UTC, with its zone

  if (!generateDir.empty()) {
    std::vector<brrdf::sim::GeneratedKind> kinds;
    for (const std::string& k : generateKinds) kinds.push_back(brrdf::sim::kindByName(k));
    for (const brrdf::sim::GeneratedMaterial& g : brrdf::sim::generateMaterials(generateCount, seed, kinds, generateDir))
      std::cout << (generateDir / (g.name + ".toml")).string() << "\n";
    return 0;
  }
  if (listMaterials) {
    for (const std::string& name : brrdf::sim::listMaterials(materialsDir)) std::cout << name << "\n";
    return 0;
  }

  const bool stepped = clockMode == "stepped";
  if (stepped && app.count("--time-scale") > 0) {
    std::cerr << "brrdf-sim: --time-scale has no meaning with --clock stepped (no wall time passes on it)\n";
    return 2;
  }
  brrdf::sim::SimRigOptions options;
  if (!rigFile.empty()) options.config = brrdf::sim::loadSimRigConfig(rigFile);
  options.clockMode = stepped ? brrdf::sim::ClockMode::kStepped : brrdf::sim::ClockMode::kScaled;
  options.timeScale = timeScale;
  options.seed = seed;
  options.serveCamera = !noCamera;
  options.servePtys = !noPty;
  options.controlPort = static_cast<std::uint16_t>(controlPort);
  options.anyPorts = anyPorts;
  brrdf::sim::Material material = brrdf::sim::loadMaterial(materialName, materialsDir);
  const std::string name = material.name();
  brrdf::sim::SimRig rig(std::move(material), options);

  std::stringstream commands(faults);
  for (std::string command; std::getline(commands, command, ';');) {
    if (command.find_first_not_of(" \t") == std::string::npos) continue;
    const std::string reply = rig.control(command);
    if (reply.rfind("ok", 0) != 0) {
      std::cerr << "brrdf-sim: --faults '" << command << "': " << reply << "\n";
      return 2;
    }
  }

  std::cout << "brrdf-sim: material " << name << ", ";
  if (stepped)
    std::cout << "stepped clock";
  else
    std::cout << "time scale " << timeScale;
  std::cout << ", seed " << seed << "\n" << rig.endpoints() << std::flush;
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  while (!stopRequested) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::cout << "brrdf-sim: stopping (" << rig.statusLine() << ")\n";
  return 0;
} catch (const std::exception& e) {
  std::cerr << "brrdf-sim: " << e.what() << "\n";
  return 1;
}
