// services.hpp — the brrdf.v1 gRPC services on top of RigHost and SessionManager.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <grpcpp/server.h>

#include "brrdf/daemon/config.hpp"
#include "brrdf/daemon/rig_host.hpp"
#include "brrdf/daemon/session_manager.hpp"

namespace brrdf::daemon {

/// Everything brrdfd serves: the four brrdf.v1 services, grpc.health.v1 and server reflection.
class Daemon {
public:
  /// Opens the rig, loads the storage folder (resuming an interrupted session), and listens on
  /// the configured addresses. Throws std::runtime_error naming an address that cannot be bound.
  explicit Daemon(const DaemonConfig& config);
  ~Daemon();

  /// The addresses actually listened on (a tcp port 0 is resolved).
  [[nodiscard]] const std::vector<std::string>& addresses() const { return addresses_; }
  void wait();
  /// Stops serving; a running session is left "running" in its file and resumes at the next start.
  void shutdown();
  /// Replaces the [auth] tokens for every later call (SIGHUP: the token file re-read); sessions,
  /// watchers and calls under way go on. Throws ConfigError when it would turn auth on or off
  /// (a restart does that) — the old tokens then stay.
  void reloadTokens(const std::vector<AuthToken>& tokens, const std::filesystem::path& tokenFile);

  RigHost& rig() { return *rig_; }
  SessionManager& sessions() { return *sessions_; }

private:
  struct Services;
  DaemonConfig config_;
  std::unique_ptr<RigHost> rig_;
  std::unique_ptr<SessionManager> sessions_;
  std::unique_ptr<Services> services_;
  std::unique_ptr<grpc::Server> server_;
  std::vector<std::string> addresses_;
};

}  // namespace brrdf::daemon
