// brrdfd — the capture daemon: owns the rig, serves brrdf.v1 over gRPC, journals sessions.
#include <csignal>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "brrdf/daemon/config.hpp"
#include "brrdf/daemon/service_manager.hpp"
#include "brrdf/daemon/services.hpp"
#include "brrdf_build_info.hpp"

namespace {
volatile std::sig_atomic_t stopSignal = 0;
void onSignal(int signal) { stopSignal = signal; }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"brrdfd — the brrdf capture daemon: serves brrdf.v1 (gRPC) for the rig in --config"};
  app.set_version_flag("--version", "brrdfd " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  std::string configPath;
  std::string listenTcp;
  bool printConfig = false;
  app.add_option("--config", configPath, "brrdfd.toml (see deploy/brrdfd-sim.toml)")->required()->check(CLI::ExistingFile);
  app.add_option("--listen", listenTcp, "override [listen] tcp, e.g. 127.0.0.1:0 for any free port");
  app.add_flag("--check-config", printConfig, "parse the config and the rig config, print a summary and exit");
  CLI11_PARSE(app, argc, argv);

  brrdf::daemon::DaemonConfig config;
  try {
    config = brrdf::daemon::loadDaemonConfig(configPath);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "brrdfd: %s\n", e.what());
    return 2;
  }
  if (!listenTcp.empty()) config.listenTcp = listenTcp;
  if (brrdf::daemon::stderrIsJournal())  // under systemd: entries with fields, stamped by the journal
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("brrdfd", brrdf::daemon::makeJournalSink("brrdfd")));
  else  // UTC with its zone: a log read beside a session file (UTC) or from another site lines up
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %^%l%$ %v", spdlog::pattern_time_type::utc);
  spdlog::set_level(spdlog::level::from_str(config.logLevel));
  if (printConfig) {
    std::printf("rig config %s, storage %s, listen %s and unix:%s, table %u³\n", config.rigConfigPath.c_str(),
                config.storageDir.c_str(), config.listenTcp.c_str(), config.listenUnix.c_str(), config.tableResolution);
    if (config.auth())
      std::printf("auth: on, %zu token(s) from %s\n", config.authTokens.size(), config.authTokenFile.c_str());
    else
      std::printf("auth: off (no [auth] token_file: any client that reaches a listen address may call)\n");
    if (config.tls())
      std::printf("TLS: on for tcp %s (certificate %s, key %s); unix socket plaintext\n", config.listenTcp.c_str(),
                  config.tlsCertPath.c_str(), config.tlsKeyPath.c_str());
    else
      std::printf("TLS: off (no [listen] tls_cert / tls_key)\n");
    return 0;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  brrdf::daemon::ServiceManager serviceManager;
  try {
    serviceManager.status("opening the rig and the storage folder " + config.storageDir.string());
    brrdf::daemon::Daemon daemon(config);
    for (const std::string& a : daemon.addresses()) spdlog::info("listening on {}", a);
    std::printf("brrdfd: listening on");
    for (const std::string& a : daemon.addresses()) std::printf(" %s", a.c_str());
    std::printf("\n");
    std::fflush(stdout);
    std::string listening = "listening on";
    for (const std::string& a : daemon.addresses()) listening += " " + a;
    serviceManager.ready(listening);
    while (stopSignal == 0) {
      serviceManager.keepAlive();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    spdlog::info("signal {}: stopping (a running session resumes at the next start)", static_cast<int>(stopSignal));
    serviceManager.stopping("stopping: a running session resumes at the next start");
    daemon.shutdown();
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return 0;
}
