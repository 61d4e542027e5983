// settings.hpp — where brrdfctl finds the daemon: server, token, TLS and the client's name,
// each from the first of flag, environment, config file, default (docs/brrdfctl.md).
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

namespace brrdf::client {

/// What the command line gave (unset: not given).
struct SettingFlags {
  std::optional<std::string> server, token, tlsCa, clientName, configFile, lease;
  bool tls = false;
};

struct Settings {
  std::string server = "127.0.0.1:50151";
  std::string token;         ///< empty: none sent
  std::string tlsCaFile;     ///< PEM roots; empty with tls: the system's roots
  bool tls = false;
  std::string clientName;    ///< shown to others as the lock's holder
  std::string lease;         ///< an explicit lease id (--lease / BRRDF_LEASE); empty: the saved one
  std::filesystem::path configFile;  ///< the config file read (empty: none)
  std::string serverFrom = "default";  ///< "flag", "environment", "config file" or "default"
};

/// Looks names up in the environment (tests pass their own).
using Environment = std::function<std::optional<std::string>(const std::string& name)>;
[[nodiscard]] Environment processEnvironment();

/// Resolves every setting. Throws std::runtime_error naming the config file and key when the
/// file is not valid TOML, has an unknown key or a value of the wrong type, or when a file it
/// was explicitly told to read (flag or BRRDF_CONFIG) does not exist.
[[nodiscard]] Settings resolveSettings(const SettingFlags& flags, const Environment& env);

/// Where `brrdfctl lock` keeps the lease of `server`: $XDG_STATE_HOME/brrdf/lease-<server>
/// (~/.local/state/…), the server's characters other than [A-Za-z0-9.-] replaced by '_'.
[[nodiscard]] std::filesystem::path leaseFile(const std::string& server, const Environment& env);

}  // namespace brrdf::client
