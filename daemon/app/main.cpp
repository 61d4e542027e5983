// brrdfd — the capture daemon: owns the rig, serves brrdf.v1 over gRPC, journals sessions.
#include <csignal>
#include <fstream>
#include <optional>
#include <sstream>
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
volatile std::sig_atomic_t reloadSignal = 0;
void onSignal(int signal) { stopSignal = signal; }
void onReload(int) { reloadSignal = 1; }

/// `brrdfd token create|list|revoke`: the token file on the rig PC (brrdfd re-reads it on SIGHUP).
int tokenCommand(const std::string& action, const std::string& file, const std::string& name, const std::string& role) {
  namespace d = brrdf::daemon;
  try {
    if (action == "create") {
      const std::optional<d::Role> r = d::roleFromName(role);
      if (!r) throw d::ConfigError("--role \"" + role + "\" is not observer, operator or admin");
      const std::string token = d::createToken(file, name, *r);
      std::printf("%s\n", token.c_str());
      std::fprintf(stderr, "brrdfd: token \"%s\" (%s) added to %s as its SHA-256; the token above is shown only now. "
                           "A running brrdfd takes it on SIGHUP (systemctl reload brrdfd).\n",
                   name.c_str(), role.c_str(), file.c_str());
      return 0;
    }
    std::ifstream in(file);
    std::stringstream text;
    text << in.rdbuf();
    if (action == "list") {
      for (const d::AuthToken& t : d::parseTokenFile(text.str(), file))
        std::printf("%-24s %-9s%s\n", t.name.c_str(), std::string(d::roleName(t.role)).c_str(),
                    t.roleGiven ? "" : "  (no role on its line: admin)");
      return 0;
    }
    const std::size_t removed = d::revokeToken(file, name);
    if (removed == 0) {
      std::fprintf(stderr, "brrdfd: %s has no token named \"%s\"\n", file.c_str(), name.c_str());
      return 1;
    }
    std::fprintf(stderr, "brrdfd: token \"%s\" removed from %s; a running brrdfd drops it on SIGHUP\n", name.c_str(), file.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "brrdfd: %s\n", e.what());
    return 2;
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"brrdfd — the brrdf capture daemon: serves brrdf.v1 (gRPC) for the rig in --config"};
  app.set_version_flag("--version", "brrdfd " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  std::string configPath;
  std::string listenTcp;
  bool printConfig = false;
  app.add_option("--config", configPath, "brrdfd.toml (see deploy/brrdfd-sim.toml)")->check(CLI::ExistingFile);
  app.add_option("--listen", listenTcp, "override [listen] tcp, e.g. 127.0.0.1:0 for any free port");
  app.add_flag("--check-config", printConfig, "parse the config and the rig config, print a summary and exit");
  auto* token = app.add_subcommand("token", "manage the [auth] token file (stored as SHA-256 digests; SIGHUP reloads it)");
  std::string tokenFile, tokenName, tokenRole = "operator";
  token->add_option("--file", tokenFile, "the token file ([auth] token_file)")->required();
  auto* create = token->add_subcommand("create", "a new random token for NAME: printed once, its digest stored");
  create->add_option("name", tokenName, "who the token is for (1…64 printable characters, no spaces)")->required();
  create->add_option("--role", tokenRole, "observer | operator | admin")->capture_default_str();
  auto* list = token->add_subcommand("list", "the tokens' names and roles (never a token)");
  auto* revoke = token->add_subcommand("revoke", "remove NAME's token");
  revoke->add_option("name", tokenName, "the token's name")->required();
  token->require_subcommand(1);
  CLI11_PARSE(app, argc, argv);
  if (token->parsed())
    return tokenCommand(create->parsed() ? "create" : list->parsed() ? "list" : "revoke", tokenFile, tokenName, tokenRole);
  (void)revoke;
  if (configPath.empty()) {
    std::fprintf(stderr, "brrdfd: --config is required (brrdfd --help)\n");
    return 2;
  }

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
  std::signal(SIGHUP, onReload);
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
      if (reloadSignal != 0) {
        reloadSignal = 0;
        serviceManager.reloading();
        try {
          std::filesystem::path file;
          const std::vector<brrdf::daemon::AuthToken> tokens = brrdf::daemon::loadTokens(configPath, file);
          daemon.reloadTokens(tokens, file);
        } catch (const std::exception& e) {
          spdlog::error("SIGHUP: the tokens stay as they were: {}", e.what());
        }
        serviceManager.ready(listening);
      }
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
