// settings.cpp — flag > environment > config file > default, for every setting.
#include "brrdf/client/settings.hpp"

#include <unistd.h>

#include <cstdlib>
#include <stdexcept>

#include <toml++/toml.h>

namespace brrdf::client {

Environment processEnvironment() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (v == nullptr || *v == '\0') return std::nullopt;
    return std::string(v);
  };
}

namespace {

std::filesystem::path homeDir(const Environment& env) {
  if (auto h = env("HOME")) return *h;
  return "/tmp";
}

std::filesystem::path defaultConfigFile(const Environment& env) {
  if (auto x = env("XDG_CONFIG_HOME")) return std::filesystem::path(*x) / "brrdf" / "brrdfctl.toml";
  return homeDir(env) / ".config" / "brrdf" / "brrdfctl.toml";
}

std::string defaultClientName(const Environment& env) {
  std::string user = env("USER").value_or(env("LOGNAME").value_or("someone"));
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  return host[0] != '\0' ? user + "@" + host : user;
}

struct FileValues {
  std::optional<std::string> server, token, tlsCa, clientName;
  std::optional<bool> tls;
};

FileValues readConfigFile(const std::filesystem::path& file) {
  FileValues v;
  toml::table t;
  try {
    t = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    throw std::runtime_error(file.string() + ":" + std::to_string(e.source().begin.line) + ": not valid TOML: " +
                             std::string(e.description()));
  }
  for (const auto& [key, node] : t) {
    const std::string k(key.str());
    auto text = [&]() -> std::string {
      if (!node.is_string()) throw std::runtime_error(file.string() + ": " + k + " must be a string");
      return std::string(*node.value<std::string>());
    };
    if (k == "server") v.server = text();
    else if (k == "token") v.token = text();
    else if (k == "tls_ca") {
      std::filesystem::path p = text();
      v.tlsCa = (p.is_relative() ? file.parent_path() / p : p).string();
    } else if (k == "client_name") v.clientName = text();
    else if (k == "tls") {
      if (!node.is_boolean()) throw std::runtime_error(file.string() + ": tls must be true or false");
      v.tls = *node.value<bool>();
    } else {
      throw std::runtime_error(file.string() + ": unknown key \"" + k + "\" (known: server, token, tls, tls_ca, client_name)");
    }
  }
  return v;
}

}  // namespace

Settings resolveSettings(const SettingFlags& flags, const Environment& env) {
  Settings s;
  // The config file: named by the flag or the environment (then it must exist), else the
  // default place (read when present).
  std::optional<std::string> named = flags.configFile ? flags.configFile : env("BRRDF_CONFIG");
  FileValues file;
  if (named) {
    if (!std::filesystem::exists(*named)) throw std::runtime_error("config file " + *named + " does not exist");
    s.configFile = *named;
  } else if (std::filesystem::exists(defaultConfigFile(env))) {
    s.configFile = defaultConfigFile(env);
  }
  if (!s.configFile.empty()) file = readConfigFile(s.configFile);

  if (flags.server) s.server = *flags.server, s.serverFrom = "flag";
  else if (auto e = env("BRRDF_SERVER")) s.server = *e, s.serverFrom = "environment (BRRDF_SERVER)";
  else if (file.server) s.server = *file.server, s.serverFrom = "config file " + s.configFile.string();
  if (s.server.empty()) throw std::runtime_error("the server address is empty (--server host:port or unix:/path)");

  s.token = flags.token.value_or(env("BRRDF_TOKEN").value_or(file.token.value_or("")));
  s.tlsCaFile = flags.tlsCa.value_or(env("BRRDF_TLS_CA").value_or(file.tlsCa.value_or("")));
  const std::optional<std::string> tlsEnv = env("BRRDF_TLS");
  s.tls = flags.tls || (tlsEnv && *tlsEnv != "0" && *tlsEnv != "false") || file.tls.value_or(false) || !s.tlsCaFile.empty();
  if (!s.tlsCaFile.empty() && !std::filesystem::exists(s.tlsCaFile))
    throw std::runtime_error("the TLS root certificate " + s.tlsCaFile + " does not exist (--tls-ca / BRRDF_TLS_CA / tls_ca)");
  s.clientName = flags.clientName.value_or(env("BRRDF_CLIENT_NAME").value_or(file.clientName.value_or(defaultClientName(env))));
  s.lease = flags.lease.value_or(env("BRRDF_LEASE").value_or(""));
  return s;
}

std::filesystem::path leaseFile(const std::string& server, const Environment& env) {
  std::string name;
  for (char c : server) name += (std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '.' || c == '-') ? c : '_';
  const std::filesystem::path state =
      env("XDG_STATE_HOME") ? std::filesystem::path(*env("XDG_STATE_HOME")) : homeDir(env) / ".local" / "state";
  return state / "brrdf" / ("lease-" + name);
}

}  // namespace brrdf::client
