// config.cpp — the strict reader of brrdfd.toml.
#include "brrdf/daemon/config.hpp"

#include "brrdf/daemon/digest.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <fstream>
#include <set>
#include <sstream>

#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include "brrdf/hal/strict_toml.hpp"

namespace brrdf::daemon {
namespace {

using toml_reader::Table;
using Empty = Table::Empty;

/// brrdfd.toml's wording: "<file>: key = value reason", "<file>: unknown key a.b".
ConfigError configError(const toml_reader::Problem& p) {
  using Kind = toml_reader::Problem::Kind;
  if (p.kind == Kind::kSyntax)
    return ConfigError(p.source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column) + ": " + p.reason);
  if (p.kind == Kind::kUnknownKey)
    return ConfigError(p.source + ": unknown key " + p.key + (p.suggestion.empty() ? "" : " (did you mean '" + p.suggestion + "'?)"));
  return ConfigError(p.source + ": " + p.path() + " " + (p.value.empty() ? "" : "= " + p.value + " ") + p.reason);
}

std::string readFile(const std::filesystem::path& file, const std::string& what) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ConfigError(file.string() + ": cannot read the " + what);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool printableAscii(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char ch) { return ch > 0x20 && ch < 0x7f; });
}

/// The TLS certificate and key must be PEM, the key unencrypted (gRPC cannot ask for a
/// passphrase) and the certificate's: checked here, or gRPC would only fail to listen.
void checkTlsPair(const DaemonConfig& c) {
  const auto bioOf = [](const std::string& pem) {
    return std::unique_ptr<BIO, decltype(&BIO_free)>(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())), BIO_free);
  };
  const auto noPassphrase = [](char*, int, int, void*) { return 0; };
  auto certBio = bioOf(c.tlsCertPem);
  std::unique_ptr<X509, decltype(&X509_free)> cert(PEM_read_bio_X509(certBio.get(), nullptr, noPassphrase, nullptr), X509_free);
  auto keyBio = bioOf(c.tlsKeyPem);
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(PEM_read_bio_PrivateKey(keyBio.get(), nullptr, noPassphrase, nullptr),
                                                          EVP_PKEY_free);
  const bool matches = cert && key && X509_check_private_key(cert.get(), key.get()) == 1;
  ERR_clear_error();
  if (!cert) throw ConfigError(c.tlsCertPath.string() + ": listen.tls_cert names no PEM certificate (-----BEGIN CERTIFICATE-----)");
  if (!key) throw ConfigError(c.tlsKeyPath.string() + ": listen.tls_key names no unencrypted PEM private key");
  if (!matches)
    throw ConfigError(c.tlsKeyPath.string() + ": listen.tls_key is not the private key of listen.tls_cert (" +
                      c.tlsCertPath.string() + ")");
}

}  // namespace

namespace {

/// "sha256:" + 64 hex digits → the digest; nullopt for anything else.
std::optional<std::array<unsigned char, 32>> digestWord(std::string_view word) {
  constexpr std::string_view kPrefix = "sha256:";
  if (!word.starts_with(kPrefix) || word.size() != kPrefix.size() + 64) return std::nullopt;
  std::array<unsigned char, 32> out{};
  auto nibble = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (std::size_t i = 0; i < 32; ++i) {
    const int hi = nibble(word[kPrefix.size() + 2 * i]), lo = nibble(word[kPrefix.size() + 2 * i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out[i] = static_cast<unsigned char>(hi * 16 + lo);
  }
  return out;
}

}  // namespace

std::vector<AuthToken> parseTokenFile(std::string_view text, const std::filesystem::path& file) {
  const std::string name = file.string();
  std::vector<AuthToken> tokens;
  std::vector<std::size_t> lines;  // where each token is, for "the same token as line N"
  std::istringstream in{std::string(text)};
  std::string line;
  for (std::size_t number = 1; std::getline(in, line); ++number) {
    std::istringstream split(line);
    std::vector<std::string> words;
    for (std::string w; split >> w;) words.push_back(w);
    if (words.empty() || words.front().front() == '#') continue;
    const std::string at = name + ":" + std::to_string(number) + ": ";
    if (words.size() > 3)
      throw ConfigError(at + std::to_string(words.size()) +
                        " words: a token line is \"name role token\", \"name token\" or \"token\"");
    AuthToken t;
    t.name = words.size() >= 2 ? words.front() : "line " + std::to_string(number);
    if (words.size() == 3) {
      const std::optional<Role> role = roleFromName(words[1]);
      if (!role) throw ConfigError(at + "the role \"" + words[1] + "\" is not observer, operator or admin");
      t.role = *role;
      t.roleGiven = true;
    }
    const std::string& token = words.back();
    if (const auto digest = digestWord(token)) {
      t.sha256 = *digest;
    } else {
      if (token.starts_with("sha256:"))
        throw ConfigError(at + "a stored digest is sha256: and 64 hex digits (as brrdfd token create writes it)");
      if (!printableAscii(token))
        throw ConfigError(at + "the token has a character that is not printable ASCII (metadata cannot carry it)");
      if (token.size() < 16)
        throw ConfigError(at + "the token has " + std::to_string(token.size()) +
                          " characters; at least 16 are needed (e.g. brrdfd token create, or openssl rand -hex 32)");
      t.sha256 = sha256(token);
    }
    if (!std::all_of(t.name.begin(), t.name.end(), [](char ch) { return static_cast<unsigned char>(ch) >= 0x20 && ch != 0x7f; }))
      throw ConfigError(at + "the name has a control character");
    for (std::size_t i = 0; i < tokens.size(); ++i)
      if (tokens[i].sha256 == t.sha256) throw ConfigError(at + "the same token as line " + std::to_string(lines[i]));
    tokens.push_back(std::move(t));
    lines.push_back(number);
  }
  if (tokens.empty())
    throw ConfigError(name + ": no tokens in the file named by auth.token_file (one a line: \"name role token\", "
                             "\"name token\" or \"token\"; # comments)");
  return tokens;
}

/// The sections of brrdfd.toml into `c` (the files they name are read by parseDaemonConfig).
static void readSections(std::string_view text, const std::filesystem::path& file, DaemonConfig& c) {
  const std::string name = file.string();
  const toml::table root = toml_reader::parse(text, name);
  Table top(root, name);
  const std::filesystem::path base = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  // "~/…" is the user's home (a desk or lab-PC config keeps its sessions outside any build tree);
  // any other relative path is relative to this file.
  const auto relative = [&](const std::string& p) {
    if (p == "~" || p.starts_with("~/")) {
      const char* home = std::getenv("HOME");
      if (home == nullptr || *home == '\0')
        throw ConfigError(file.string() + ": \"" + p + "\" starts with ~ but HOME is not set (give an absolute path)");
      return std::filesystem::path(home) / p.substr(std::min<std::size_t>(2, p.size()));
    }
    const std::filesystem::path given(p);
    return given.is_absolute() ? given : base / given;
  };

  Table rig = top.child("rig");
  std::string rigPath;
  rig.string("config", rigPath);
  rig.refuseUnknownKeys();
  if (rigPath.empty()) top.fail("rig.config", "is required: the rig config (TOML) naming the devices");
  c.rigConfigPath = relative(rigPath);

  Table storage = top.child("storage");
  std::string dir;
  storage.string("dir", dir);
  if (!dir.empty()) c.storageDir = relative(dir);
  if (storage.has("compress_frames"))  // the boolean frame_compression replaced: say so, not "unknown key"
    storage.fail("compress_frames", "was replaced by frame_compression = \"none\" | \"gzip\" | \"blosc\" (true was \"gzip\")");
  std::string compression(store::frameCompressionName(c.frameCompression));
  storage.string("frame_compression", compression);
  if (compression == "none") c.frameCompression = store::FrameCompression::kNone;
  else if (compression == "gzip") c.frameCompression = store::FrameCompression::kGzip;
  else if (compression == "blosc") c.frameCompression = store::FrameCompression::kBlosc;
  else storage.fail("frame_compression", "= \"" + compression + "\" must be one of \"none\", \"gzip\", \"blosc\"");
  long long minFreeMb = static_cast<long long>(c.minFreeBytes >> 20);
  storage.integer("min_free_mb", minFreeMb, 0, 1ll << 30);
  c.minFreeBytes = static_cast<std::uint64_t>(minFreeMb) << 20;
  storage.boolean("verify_resume", c.verifyResumeCheckpoint);
  storage.number("resume_checkpoint_s", c.resumeCheckpointS, 0.0, 3600.0);
  storage.refuseUnknownKeys();

  Table listen = top.child("listen");
  listen.string("tcp", c.listenTcp, Empty::kAllowed);
  listen.string("unix", c.listenUnix, Empty::kAllowed);
  std::string tlsCert, tlsKey;
  listen.string("tls_cert", tlsCert);
  listen.string("tls_key", tlsKey);
  listen.refuseUnknownKeys();
  if (c.listenUnix.empty()) c.listenUnix = (c.storageDir / "brrdfd.sock").string();
  if (c.listenTcp.empty() && c.listenUnix == "none") top.fail("listen", "needs at least one address");
  if (!tlsCert.empty() && tlsKey.empty())
    listen.fail("tls_cert", "= \"" + tlsCert + "\" needs listen.tls_key as well (the certificate's PEM private key)");
  if (tlsCert.empty() && !tlsKey.empty())
    listen.fail("tls_key", "= \"" + tlsKey + "\" needs listen.tls_cert as well (the PEM certificate it is the key of)");
  if (!tlsCert.empty()) c.tlsCertPath = relative(tlsCert), c.tlsKeyPath = relative(tlsKey);

  Table auth = top.child("auth");
  std::string tokenFile;
  auth.string("token_file", tokenFile);
  auth.refuseUnknownKeys();
  if (top.has("auth") && tokenFile.empty())
    top.fail("auth.token_file", "is required in [auth]: the file of tokens, one a line (no [auth]: no token needed)");
  if (!tokenFile.empty()) c.authTokenFile = relative(tokenFile);

  Table capture = top.child("capture");
  long long resolution = c.tableResolution, retries = c.retries;
  capture.integer("table_resolution", resolution, 2, 128);
  capture.integer("retries", retries, 0, 10);
  capture.boolean("auto_resume", c.autoResume);
  capture.number("calibration_max_age_days", c.calibrationMaxAgeDays, 0.01, 3650);
  capture.refuseUnknownKeys();
  c.tableResolution = static_cast<unsigned>(resolution);
  c.retries = static_cast<int>(retries);

  Table sensor = top.child("sensor");
  sensor.number("conversion_gain_dn_per_electron", c.noise.conversionGainDnPerElectron, 1e-6, 1e6);
  sensor.number("read_noise_dn", c.noise.readNoiseDn, 1e-6, 1e4);
  sensor.number("black_level_dn", c.noise.blackLevelDn, 0, 65535);
  double saturation = c.noise.saturationDn;
  sensor.number("saturation_dn", saturation, 1, 65535);
  c.noise.saturationDn = static_cast<std::uint16_t>(saturation);
  sensor.number("min_snr", c.noise.minSnr, 0, 1e6);
  sensor.refuseUnknownKeys();

  Table timing = top.child("timing");
  timing.number("filter_settle_min_s", c.timing.filterSettleMinS, 0, 60);
  timing.number("filter_settle_max_s", c.timing.filterSettleMaxS, 0, 60);
  timing.number("filter_span_nm", c.timing.filterSpanNm, 1, 2000);
  timing.number("wheel_slot_s", c.timing.wheelSlotS, 0, 60);
  timing.number("readout_s", c.timing.readoutS, 0, 60);
  timing.refuseUnknownKeys();
  if (c.timing.filterSettleMaxS < c.timing.filterSettleMinS)
    top.fail("timing.filter_settle_max_s", "must be ≥ filter_settle_min_s");

  Table limits = top.child("limits");
  ServerLimits& l = c.limits;
  limits.number("max_message_mb", l.maxMessageMb, 1, 1024);
  limits.integer("streams_per_connection", l.streamsPerConnection, 1, 10000);
  limits.integer("watchers_per_client", l.watchersPerClient, 1, 10000);
  limits.integer("max_threads", l.maxThreads, 8, 10000);
  limits.number("plans_per_second", l.plansPerSecond, 0.01, 1e6);
  limits.number("keepalive_s", l.keepaliveS, 1, 86400);
  limits.number("keepalive_timeout_s", l.keepaliveTimeoutS, 1, 3600);
  limits.number("idle_timeout_s", l.idleTimeoutS, 1, 7 * 86400);
  limits.refuseUnknownKeys();

  Table log = top.child("log");
  log.string("level", c.logLevel);
  log.refuseUnknownKeys();
  static const std::set<std::string> levels{"trace", "debug", "info", "warn", "error"};
  if (!levels.count(c.logLevel)) top.fail("log.level", "= \"" + c.logLevel + "\" must be trace, debug, info, warn or error");
  top.refuseUnknownKeys();
}

DaemonConfig parseDaemonConfig(std::string_view text, const std::filesystem::path& file) {
  DaemonConfig c;
  try {
    readSections(text, file, c);
  } catch (const toml_reader::Problem& p) {
    throw configError(p);
  }

  if (!c.tlsCertPath.empty()) {
    c.tlsCertPem = readFile(c.tlsCertPath, "TLS certificate named by listen.tls_cert in " + file.string());
    c.tlsKeyPem = readFile(c.tlsKeyPath, "TLS private key named by listen.tls_key in " + file.string());
    checkTlsPair(c);
  }
  if (!c.authTokenFile.empty())
    c.authTokens = parseTokenFile(readFile(c.authTokenFile, "token file named by auth.token_file in " + file.string()), c.authTokenFile);

  c.daemonConfigToml = std::string(text);
  // A file the config names is named with the key and the config it is in: "rig.config in
  // /etc/brrdf/brrdfd.toml", so a wrong path is found where it was written.
  c.rigConfigToml = readFile(c.rigConfigPath, "rig config named by rig.config in " + file.string());
  hal::Result<hal::RigConfig> rigConfig = hal::parseRigConfig(c.rigConfigToml, c.rigConfigPath.string());
  if (!rigConfig.ok()) throw ConfigError(rigConfig.error().what());
  c.rig = rigConfig.value();
  c.timing.speedDegPerS = c.rig.turntable.speedDegPerS;
  c.timing.accelDegPerS2 = c.rig.turntable.accelDegPerS2;
  return c;
}

DaemonConfig loadDaemonConfig(const std::filesystem::path& file) {
  return parseDaemonConfig(readFile(file, "daemon config"), file);
}

}  // namespace brrdf::daemon
