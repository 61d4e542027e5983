// config.hpp — brrdfd.toml: where the rig config is, where sessions are stored, where to listen,
// the camera's noise model and the rig-time model the estimates use.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "brrdf/core/hdr.hpp"
#include "brrdf/daemon/plan.hpp"
#include "brrdf/hal/rig_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::daemon {

/// One line of [auth] token_file: `name token` or `token` (then the name is "line N").
struct AuthToken {
  std::string name;   ///< for the log; never the token
  std::string token;  ///< ≥ 16 printable ASCII characters, no spaces
};

struct DaemonConfig {
  std::filesystem::path rigConfigPath;   ///< [rig] config, relative to brrdfd.toml's folder
  std::string rigConfigToml;             ///< its text, recorded in every session file
  hal::RigConfig rig;
  std::filesystem::path storageDir = "/var/lib/brrdf/sessions";  ///< [storage] dir
  store::FrameCompression frameCompression = store::FrameCompression::kNone;  ///< [storage] frame_compression
  std::uint64_t minFreeBytes = 1ull << 30;  ///< [storage] min_free_mb: pause below this
  std::string listenTcp = "127.0.0.1:50151";  ///< [listen] tcp ("" = none)
  std::string listenUnix;                ///< [listen] unix socket path ("" = <storage>/brrdfd.sock)
  std::filesystem::path tlsCertPath;     ///< [listen] tls_cert: PEM certificate (chain) of the TCP port ("" = plaintext)
  std::filesystem::path tlsKeyPath;      ///< [listen] tls_key: its PEM private key
  std::string tlsCertPem, tlsKeyPem;     ///< their text, read and checked when the config is loaded
  std::filesystem::path authTokenFile;   ///< [auth] token_file ("" = no [auth]: no token needed)
  std::vector<AuthToken> authTokens;     ///< its tokens (none iff authTokenFile is "")
  unsigned tableResolution = 32;         ///< [capture] table_resolution default
  int retries = 2;                       ///< [capture] retries of a failed device call per step
  bool autoResume = true;                ///< [capture] resume sessions that were running at a crash
  SensorNoiseModel noise;                ///< [sensor]: the camera's photon-transfer values
  TimingModel timing;                    ///< [timing]: the rig-time model of estimates
  std::string logLevel = "info";         ///< [log] level

  [[nodiscard]] bool tls() const { return !tlsCertPem.empty(); }
  [[nodiscard]] bool auth() const { return !authTokens.empty(); }
};

/// A timeout of the config (seconds) as the HAL takes it.
[[nodiscard]] inline std::chrono::milliseconds millisecondsOf(double seconds) {
  return std::chrono::milliseconds(static_cast<long>(seconds * 1000));
}
/// How long one frame of `exposureUs` may take to arrive: the exposure plus camera.frame_timeout_s.
[[nodiscard]] inline std::chrono::milliseconds frameTimeout(const hal::RigConfig& rig, double exposureUs) {
  return std::chrono::milliseconds(static_cast<long>(exposureUs / 1000.0 + rig.camera.frameTimeoutS * 1000));
}

/// Thrown for a config that cannot be used; the message names the file, the key and why.
class ConfigError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Parses brrdfd.toml (and the rig config, the token file and the TLS files it names). Unknown
/// keys are refused.
[[nodiscard]] DaemonConfig parseDaemonConfig(std::string_view toml, const std::filesystem::path& file);
[[nodiscard]] DaemonConfig loadDaemonConfig(const std::filesystem::path& file);
/// The tokens of an [auth] token_file's text: one a line, `name token` or `token`; blank lines
/// and `#` comments skipped. Throws ConfigError naming `file` and the line (never the token).
[[nodiscard]] std::vector<AuthToken> parseTokenFile(std::string_view text, const std::filesystem::path& file);

}  // namespace brrdf::daemon
