// config.hpp — brrdfd.toml: where the rig config is, where sessions are stored, where to listen,
// the camera's noise model and the rig-time model the estimates use.
#pragma once

#include <array>
#include <chrono>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "brrdf/core/hdr.hpp"
#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/acquisition/plan.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf/daemon/roles.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::daemon {

// The daemon drives the acquisition library; its names are the daemon's vocabulary too.
using namespace brrdf::acquisition;  // NOLINT(google-build-using-namespace)

/// One line of [auth] token_file: `name role token`, `name token` or `token` (then the name is
/// "line N"; without a role the token is an admin, as every token was before roles). The token
/// is either the secret itself (≥ 16 printable ASCII characters, no spaces) or `sha256:<hex>`,
/// its digest, which is what `brrdfd token create` writes: the file then holds no secret.
struct AuthToken {
  std::string name;  ///< for the log and the audit; never the token
  Role role = Role::kAdmin;
  std::array<unsigned char, 32> sha256{};  ///< of the token: all that is kept, compared in constant time
  bool roleGiven = false;                  ///< the line named its role
};

/// [limits]: what one client may take of brrdfd, so that no client (a script gone wrong, a
/// watcher that never reads, a flood of connections) slows a capture or grows the daemon
/// without bound (docs/api.md "Limits").
struct ServerLimits {
  double maxMessageMb = 16;          ///< largest request (a 100 000-step CUSTOM plan is ≈ 4.5 MB)
  long long streamsPerConnection = 32;  ///< concurrent calls on one HTTP/2 connection
  long long watchersPerClient = 8;   ///< open WatchStatus + WatchSession streams per client address
  long long maxThreads = 64;         ///< the server's threads: calls beyond wait or get RESOURCE_EXHAUSTED
  double plansPerSecond = 20;        ///< BuildPlan / ValidatePlan / EstimatePlan / CreateSession per client (burst 2×)
  double keepaliveS = 60;            ///< ping an idle connection this often; gone after keepalive_timeout_s
  double keepaliveTimeoutS = 20;
  double idleTimeoutS = 1800;        ///< a connection with no call for this long is closed (clients reconnect)
};

/// brrdfd.toml: the engine's part (rig, sensor, timing, retries, table resolution, free-disk
/// floor) and what only a daemon has.
struct DaemonConfig : EngineConfig {
  std::filesystem::path rigConfigPath;   ///< [rig] config, relative to brrdfd.toml's folder
  std::string rigConfigToml;             ///< its text, recorded in every session file
  /// brrdfd.toml's own text, recorded in every session file: its [sensor] values are the noise
  /// model the HDR merge used. Paths only (TLS key, token file), never their contents.
  std::string daemonConfigToml;
  std::filesystem::path storageDir = "/var/lib/brrdf/sessions";  ///< [storage] dir
  store::FrameCompression frameCompression = store::FrameCompression::kNone;  ///< [storage] frame_compression
  std::string listenTcp = "127.0.0.1:50151";  ///< [listen] tcp ("" = none)
  std::string listenUnix;                ///< [listen] unix socket path ("" = <storage>/brrdfd.sock)
  std::filesystem::path tlsCertPath;     ///< [listen] tls_cert: PEM certificate (chain) of the TCP port ("" = plaintext)
  std::filesystem::path tlsKeyPath;      ///< [listen] tls_key: its PEM private key
  std::string tlsCertPem, tlsKeyPem;     ///< their text, read and checked when the config is loaded
  std::filesystem::path authTokenFile;   ///< [auth] token_file ("" = no [auth]: no token needed)
  std::vector<AuthToken> authTokens;     ///< its tokens (none iff authTokenFile is "")
  bool autoResume = true;                ///< [capture] resume sessions that were running at a crash
  /// [capture] a calibration older than this is a warning on every session that uses it
  double calibrationMaxAgeDays = 30.0;
  std::string logLevel = "info";         ///< [log] level
  ServerLimits limits;                   ///< [limits]

  [[nodiscard]] bool tls() const { return !tlsCertPem.empty(); }
  [[nodiscard]] bool auth() const { return !authTokens.empty(); }
};

/// Thrown for a config that cannot be used; the message names the file, the key and why.
class ConfigError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Parses brrdfd.toml (and the rig config, the token file and the TLS files it names). Unknown
/// keys are refused.
[[nodiscard]] DaemonConfig parseDaemonConfig(std::string_view toml, const std::filesystem::path& file);
[[nodiscard]] DaemonConfig loadDaemonConfig(const std::filesystem::path& file);
/// The tokens of an [auth] token_file's text: one a line, `name role token`, `name token` or
/// `token`; blank lines and `#` comments skipped. Throws ConfigError naming `file` and the line
/// (never the token).
[[nodiscard]] std::vector<AuthToken> parseTokenFile(std::string_view text, const std::filesystem::path& file);
/// Only the token file of brrdfd.toml's [auth] (what SIGHUP reloads); empty when it has no [auth].
[[nodiscard]] std::vector<AuthToken> loadTokens(const std::filesystem::path& daemonConfigFile, std::filesystem::path& tokenFile);

/// `brrdfd token …` on the rig PC: a new random token for `name` with `role`, appended to `file`
/// (created 0600 if absent) as `name role sha256:<digest>`; returns the token, which is shown
/// once and stored nowhere. Throws ConfigError for a bad or taken name.
[[nodiscard]] std::string createToken(const std::filesystem::path& file, const std::string& name, Role role);
/// Removes every line of `name` from `file` (comments and the others kept; replaced atomically).
/// Returns how many lines were removed.
std::size_t revokeToken(const std::filesystem::path& file, const std::string& name);

}  // namespace brrdf::daemon
