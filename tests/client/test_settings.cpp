// brrdfctl's pure parts: where settings come from (flag > environment > config file > default),
// the lease file's place, gRPC codes → exit codes, JSON text, durations, tables, the progress line.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>

#include "brrdf/client/connection.hpp"
#include "brrdf/client/output.hpp"
#include "brrdf/client/settings.hpp"
#include "brrdf/v1/rig.pb.h"

using namespace brrdf::client;
namespace fs = std::filesystem;

namespace {

Environment fakeEnv(std::map<std::string, std::string> vars) {
  return [vars = std::move(vars)](const std::string& name) -> std::optional<std::string> {
    auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("brrdfctl-test-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

}  // namespace

TEST_CASE("settings: a flag beats the environment, which beats the config file, which beats the default", "[client][settings]") {
  const fs::path home = tempDir("order");
  write(home / ".config" / "brrdf" / "brrdfctl.toml", "server = \"file:1\"\ntoken = \"from-file\"\nclient_name = \"filer\"\n");
  const Environment none = fakeEnv({{"HOME", home.string()}, {"USER", "anna"}});

  Settings s = resolveSettings({}, none);
  CHECK(s.server == "file:1");
  CHECK(s.token == "from-file");
  CHECK(s.clientName == "filer");
  CHECK(s.serverFrom.find("config file") == 0);
  CHECK(s.configFile == home / ".config" / "brrdf" / "brrdfctl.toml");

  s = resolveSettings({}, fakeEnv({{"HOME", home.string()}, {"BRRDF_SERVER", "env:2"}, {"BRRDF_TOKEN", "from-env"}}));
  CHECK(s.server == "env:2");
  CHECK(s.token == "from-env");
  CHECK(s.serverFrom == "environment (BRRDF_SERVER)");

  SettingFlags flags;
  flags.server = "flag:3";
  flags.token = "from-flag";
  s = resolveSettings(flags, fakeEnv({{"HOME", home.string()}, {"BRRDF_SERVER", "env:2"}, {"BRRDF_TOKEN", "from-env"}}));
  CHECK(s.server == "flag:3");
  CHECK(s.token == "from-flag");
  CHECK(s.serverFrom == "flag");

  const fs::path empty = tempDir("defaults");
  s = resolveSettings({}, fakeEnv({{"HOME", empty.string()}, {"USER", "anna"}}));
  CHECK(s.server == "127.0.0.1:50151");
  CHECK(s.serverFrom == "default");
  CHECK(s.token.empty());
  CHECK_FALSE(s.tls);
  CHECK(s.clientName.rfind("anna", 0) == 0);
  CHECK(s.configFile.empty());
  fs::remove_all(home);
  fs::remove_all(empty);
}

TEST_CASE("settings: TLS is on with a CA (relative to the config file) or when asked, and XDG_CONFIG_HOME is honoured", "[client][settings]") {
  const fs::path dir = tempDir("tls");
  write(dir / "xdg" / "brrdf" / "brrdfctl.toml", "tls_ca = \"ca.pem\"\n");
  write(dir / "xdg" / "brrdf" / "ca.pem", "-----BEGIN CERTIFICATE-----\n");
  Settings s = resolveSettings({}, fakeEnv({{"HOME", dir.string()}, {"XDG_CONFIG_HOME", (dir / "xdg").string()}}));
  CHECK(s.tls);
  CHECK(s.tlsCaFile == (dir / "xdg" / "brrdf" / "ca.pem").string());
  SettingFlags tls;
  tls.tls = true;
  CHECK(resolveSettings(tls, fakeEnv({{"HOME", (dir / "nowhere").string()}})).tls);
  CHECK(resolveSettings({}, fakeEnv({{"HOME", (dir / "nowhere").string()}, {"BRRDF_TLS", "1"}})).tls);
  CHECK_FALSE(resolveSettings({}, fakeEnv({{"HOME", (dir / "nowhere").string()}, {"BRRDF_TLS", "0"}})).tls);
  fs::remove_all(dir);
}

TEST_CASE("settings: a bad config file is refused naming the file and the key", "[client][settings]") {
  const fs::path dir = tempDir("bad");
  auto refusal = [&](const std::string& text) {
    write(dir / "c.toml", text);
    SettingFlags f;
    f.configFile = (dir / "c.toml").string();
    try {
      (void)resolveSettings(f, fakeEnv({{"HOME", dir.string()}}));
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CHECK(refusal("servr = \"x\"\n").find("unknown key \"servr\"") != std::string::npos);
  CHECK(refusal("server = 5\n").find("server must be a string") != std::string::npos);
  CHECK(refusal("server = \n").find("not valid TOML") != std::string::npos);
  CHECK(refusal("tls = \"yes\"\n").find("tls must be true or false") != std::string::npos);
  CHECK(refusal("tls_ca = \"missing.pem\"\n").find("missing.pem does not exist") != std::string::npos);
  CHECK(refusal("server = \"x\"\n") == "accepted");
  SettingFlags missing;
  missing.configFile = (dir / "absent.toml").string();
  CHECK_THROWS_WITH(resolveSettings(missing, fakeEnv({{"HOME", dir.string()}})), Catch::Contains("absent.toml does not exist"));
  fs::remove_all(dir);
}

TEST_CASE("settings: the lease file lives in XDG_STATE_HOME, one per server, with a safe name", "[client][settings]") {
  CHECK(leaseFile("127.0.0.1:50151", fakeEnv({{"HOME", "/h"}})) == fs::path("/h/.local/state/brrdf/lease-127.0.0.1_50151"));
  CHECK(leaseFile("unix:/run/brrdfd.sock", fakeEnv({{"XDG_STATE_HOME", "/s"}})) == fs::path("/s/brrdf/lease-unix__run_brrdfd.sock"));
}

TEST_CASE("exit codes: each gRPC status maps to the documented code", "[client][exit]") {
  CHECK(exitCodeOf(grpc::StatusCode::OK) == 0);
  CHECK(exitCodeOf(grpc::StatusCode::INVALID_ARGUMENT) == 2);
  CHECK(exitCodeOf(grpc::StatusCode::UNAVAILABLE) == 3);
  CHECK(exitCodeOf(grpc::StatusCode::DEADLINE_EXCEEDED) == 3);
  CHECK(exitCodeOf(grpc::StatusCode::UNAUTHENTICATED) == 4);
  CHECK(exitCodeOf(grpc::StatusCode::PERMISSION_DENIED) == 4);
  CHECK(exitCodeOf(grpc::StatusCode::NOT_FOUND) == 5);
  CHECK(exitCodeOf(grpc::StatusCode::FAILED_PRECONDITION) == 6);
  CHECK(exitCodeOf(grpc::StatusCode::INTERNAL) == 1);
  Settings s;
  s.server = "rig:1";
  s.serverFrom = "flag";
  const Connection c(s);
  const ClientError down = c.errorOf(grpc::Status(grpc::StatusCode::UNAVAILABLE, "connection refused"), "GetStatus");
  CHECK(down.exitCode() == 3);
  CHECK(std::string(down.what()) == "cannot reach brrdfd at rig:1 (GetStatus: connection refused)");
  CHECK(down.hint().find("--server") != std::string::npos);
  const ClientError auth = c.errorOf(grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "needs a token"), "GetStatus");
  CHECK(auth.exitCode() == 4);
  CHECK(auth.hint().find("--token") != std::string::npos);
}

TEST_CASE("output: JSON uses proto field names and prints every field, strings and numbers escaped", "[client][output]") {
  brrdf::v1::RigStatus s;
  s.set_turntable_deg(42.5);
  s.mutable_lock()->set_client_name("a\"b");
  const std::string j = toJson(s);
  CHECK(j.find("\"turntable_deg\":42.5") != std::string::npos);
  CHECK(j.find("\"led_wheel_slot\":0") != std::string::npos);  // a default value, printed anyway
  CHECK(j.find("\"client_name\":\"a\\\"b\"") != std::string::npos);
  CHECK(jsonString("tab\there\n\x01") == "\"tab\\there\\n\\u0001\"");
  CHECK(jsonNumber(std::nan("")) == "null");
  CHECK(jsonNumber(1.0 / 0.0) == "null");
  CHECK(jsonNumber(0.25) == "0.25");
  CHECK(JsonObject().text("a", "x").integer("b", -3).boolean("c", true).raw("d", "[1]").str() == "{\"a\":\"x\",\"b\":-3,\"c\":true,\"d\":[1]}");
}

TEST_CASE("output: durations, bytes, tables and the progress line read as documented", "[client][output]") {
  CHECK(formatDuration(0.35) == "350ms");
  CHECK(formatDuration(12.34) == "12.3s");
  CHECK(formatDuration(281) == "4m41s");
  CHECK(formatDuration(45 * 3600.0) == "45h00m");
  CHECK(formatDuration(-1) == "?");
  CHECK(formatBytes(999) == "999 B");
  CHECK(formatBytes(519'000'000) == "519 MB");
  CHECK(formatBytes(1'200'000'000) == "1.2 GB");
  CHECK(formatTable({{"id", "state"}, {"β-1", "DONE"}}) == "id   state\nβ-1  DONE\n");  // β counts as one column

  ProgressView v;
  v.stepsDone = 23;
  v.stepsTotal = 46;
  v.rigSpentS = 140.25;
  v.rigLeftS = 140.25;
  v.wallSpentS = 19;
  v.wallLeftS = 17;
  v.width = 10;
  CHECK(progressLine(v) == "[#####.....]   50%  23/46 steps  rig 2m20s of 4m41s, 2m20s left  wall 19.0s, ETA 17.0s");
  v.wallLeftS = -1;
  CHECK(progressLine(v).ends_with("ETA ?"));
  v.stepsDone = 46;
  v.rigLeftS = 5;  // the daemon's ETA lags: all steps done is 100 %
  CHECK(progressLine(v).rfind("[##########]  100%", 0) == 0);
}
