// test_auth.cpp — brrdfd's bearer tokens ([auth] token_file) and TLS ([listen] tls_cert /
// tls_key): what is refused and how, what stays open (health), and the config errors. The
// daemon runs on a brrdf-sim without its GigE camera (no [gige] lock needed).
#include <catch2/catch.hpp>

#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <set>

#include <google/protobuf/descriptor.h>
#include <grpcpp/generic/generic_stub.h>

#include "brrdf/daemon/digest.hpp"
#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

namespace {

const std::string kToken = "c0ffee-0123456789abcdef-anna";  // 28 characters
const std::string kOtherToken = "deadbeef-fedcba9876543210-rig";
const std::string kMissing = "this brrdfd needs a token: send `authorization: Bearer <token>` (brrdfctl --token / BRRDF_TOKEN)";

/// A temporary folder, removed at the end of the test.
struct TempDir {
  explicit TempDir(const std::string& name) : path(freshDir(name)) {}
  ~TempDir() { std::filesystem::remove_all(path); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::filesystem::path path;
};

/// brrdfd.toml with `listenExtra` added to [listen] and `extra` at the end.
std::string authDaemonToml(const std::string& extra, const std::string& listenExtra = "") {
  std::string toml = daemonToml(extra);
  const std::string listen = "[listen]\ntcp = \"127.0.0.1:0\"\n";
  const std::size_t at = toml.find(listen);
  REQUIRE(at != std::string::npos);
  toml.insert(at + listen.size(), listenExtra);
  return toml;
}

/// The rig config of `at` with a camera that fails at once (the simulator serves none here).
std::string rigTomlWithoutCamera(const sim::SimRigEndpoints& at) {
  std::string toml = rigTomlFor(at);
  const std::string camera = "uri = \"gige://127.0.0.1\"";
  const std::size_t pos = toml.find(camera);
  REQUIRE(pos != std::string::npos);
  toml.replace(pos, camera.size(), "uri = \"tcp://127.0.0.1:9\"");
  return toml;
}

/// A brrdf-sim without its camera and a brrdfd on it whose folder holds whatever a test writes
/// before start().
struct AuthDaemon {
  explicit AuthDaemon(const std::string& name)
      : sim(sim::loadMaterial("spectralon", BRRDF_MATERIALS_DIR), options()), dir(name) {
    writeText(dir.path / "rig.toml", rigTomlWithoutCamera(sim.endpointInfo()));
  }
  void start(const std::string& extra, const std::string& listenExtra = "") {
    writeText(dir.path / "brrdfd.toml", authDaemonToml(extra, listenExtra));
    config = daemon::loadDaemonConfig(dir.path / "brrdfd.toml");
    daemon = std::make_unique<daemon::Daemon>(config);
  }
  ~AuthDaemon() { daemon.reset(); }
  [[nodiscard]] std::string tcp() const { return daemon->addresses().front(); }
  [[nodiscard]] std::string unixSocket() const { return daemon->addresses().back(); }

  static sim::SimRigOptions options() {
    sim::SimRigOptions o = smallSimOptions();
    o.serveCamera = false;
    return o;
  }
  sim::SimRig sim;
  TempDir dir;
  daemon::DaemonConfig config;
  std::unique_ptr<daemon::Daemon> daemon;
};

void withDeadline(grpc::ClientContext& context, double seconds = 5) {
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<long>(seconds * 1000)));
}

/// Rig.GetStatus with `authorization: <authorization>` (none if empty).
grpc::Status getStatus(const std::shared_ptr<grpc::Channel>& channel, const std::string& authorization = "", double deadlineS = 5) {
  grpc::ClientContext context;
  withDeadline(context, deadlineS);
  if (!authorization.empty()) context.AddMetadata("authorization", authorization);
  v1::RigStatus out;
  return v1::Rig::NewStub(channel)->GetStatus(&context, v1::GetStatusRequest(), &out);
}

/// Any method ("/package.Service/Method") with an empty request, by hand-rolled bytes; `response`
/// gets the bytes of the answer.
grpc::Status genericCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method, const std::string& authorization,
                         std::string* response = nullptr, double deadlineS = 5) {
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  withDeadline(context, deadlineS);
  if (!authorization.empty()) context.AddMetadata("authorization", authorization);
  grpc::Slice empty("", 0);
  grpc::ByteBuffer request(&empty, 1), answer;
  std::mutex m;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  generic.UnaryCall(&context, method, grpc::StubOptions(), &request, &answer, [&](grpc::Status s) {
    std::lock_guard lock(m);
    status = s;
    done = true;
    cv.notify_all();
  });
  std::unique_lock lock(m);
  cv.wait_for(lock, std::chrono::seconds(10), [&] { return done; });
  REQUIRE(done);
  if (response && status.ok()) {
    std::vector<grpc::Slice> slices;
    REQUIRE(answer.Dump(&slices).ok());
    for (const auto& sl : slices) response->append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  }
  return status;
}

/// Every method of the four brrdf.v1 services, as "/brrdf.v1.Rig/GetStatus".
std::vector<std::string> everyBrrdfMethod() {
  std::vector<std::string> methods;
  for (const char* name : {"brrdf.v1.Rig", "brrdf.v1.Plans", "brrdf.v1.Sessions", "brrdf.v1.Data"}) {
    const google::protobuf::ServiceDescriptor* service = google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(name);
    REQUIRE(service != nullptr);
    for (int i = 0; i < service->method_count(); ++i) methods.push_back("/" + service->full_name() + "/" + service->method(i)->name());
  }
  return methods;
}

std::string tokenFileText() {
  return "# brrdfd tokens: name token\n"
         "\n"
         "anna " + kToken + "\n"
         "   # the rig PC's scripts\n"
         "\t" + kOtherToken + "  \r\n";
}

/// Ports nobody serves: enough for a config that is only parsed.
sim::SimRigEndpoints fakeEndpoints() {
  sim::SimRigEndpoints at;
  at.modbusTcp = 1, at.illuminationFilterTcp = 2, at.detectionFilterTcp = 3, at.wheelTcp = 4;
  return at;
}

/// A config error of `toml` (with `files` written beside it first); "" if it loads.
std::string configError(const std::string& toml, const std::vector<std::pair<std::string, std::string>>& files = {}) {
  TempDir dir("auth-config");
  writeText(dir.path / "rig.toml", rigTomlFor(fakeEndpoints()));
  for (const auto& [name, text] : files) writeText(dir.path / name, text);
  writeText(dir.path / "brrdfd.toml", toml);
  try {
    (void)daemon::loadDaemonConfig(dir.path / "brrdfd.toml");
  } catch (const daemon::ConfigError& e) {
    std::string message = e.what();
    // The folder is random: say <dir>.
    const std::string folder = dir.path.string();
    for (std::size_t at; (at = message.find(folder)) != std::string::npos;) message.replace(at, folder.size(), "<dir>");
    return message;
  }
  return "";
}

/// Runs `command` (sh), true if it exits 0.
bool run(const std::string& command) { return std::system((command + " >/dev/null 2>&1").c_str()) == 0; }

/// A self-signed certificate for IP 127.0.0.1 and its key in `dir` (`stem`.cert.pem, `stem`.key.pem).
void makeCertificate(const std::filesystem::path& dir, const std::string& stem) {
  const std::string key = (dir / (stem + ".key.pem")).string(), cert = (dir / (stem + ".cert.pem")).string();
  REQUIRE(run("openssl req -x509 -newkey rsa:2048 -nodes -keyout '" + key + "' -out '" + cert +
              "' -days 1 -subj /CN=127.0.0.1 -addext subjectAltName=IP:127.0.0.1"));
}

std::string readText(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("auth: without [auth] every call works without a token", "[daemon][auth]") {
  AuthDaemon d("auth-off");
  d.start("");
  CHECK_FALSE(d.config.auth());
  CHECK_FALSE(d.config.tls());
  const auto channel = grpc::CreateChannel(d.tcp(), grpc::InsecureChannelCredentials());
  const grpc::Status status = getStatus(channel);
  CHECK(status.ok());
  CHECK(status.error_message().empty());
  // A token sent to a daemon that needs none is ignored.
  CHECK(getStatus(channel, "Bearer " + kToken).ok());
  Clients c(channel);
  grpc::ClientContext context;
  v1::ListSessionsResponse sessions;
  CHECK(c.sessions->ListSessions(&context, v1::ListSessionsRequest(), &sessions).ok());
}

TEST_CASE("auth: with [auth] token_file a call needs one of its tokens", "[daemon][auth]") {
  AuthDaemon d("auth-on");
  writeText(d.dir.path / "tokens.txt", tokenFileText());
  d.start("[auth]\ntoken_file = \"tokens.txt\"\n");
  REQUIRE(d.config.auth());
  REQUIRE(d.config.authTokens.size() == 2);
  const std::string wrongMessage = "the token sent is not one of brrdfd's tokens (" + (d.dir.path / "tokens.txt").string() + ")";
  const auto channel = grpc::CreateChannel(d.tcp(), grpc::InsecureChannelCredentials());

  SECTION("no token") {
    const grpc::Status s = getStatus(channel);
    CHECK(s.error_code() == grpc::StatusCode::UNAUTHENTICATED);
    CHECK(s.error_message() == kMissing);
  }
  SECTION("a wrong token: refused, and the message does not repeat it") {
    const std::string wrong = "not-the-token-" + kToken.substr(0, 20);
    const grpc::Status s = getStatus(channel, "Bearer " + wrong);
    CHECK(s.error_code() == grpc::StatusCode::UNAUTHENTICATED);
    CHECK(s.error_message() == wrongMessage);
    CHECK_THAT(s.error_message(), !Contains(wrong));
    // A prefix, a longer token and a token with one character changed are wrong too.
    std::string changed = kToken;
    changed.back() = 'b';
    for (const std::string& t : {kToken.substr(0, 16), kToken + "x", changed}) {
      const grpc::Status r = getStatus(channel, "Bearer " + t);
      CHECK(r.error_code() == grpc::StatusCode::UNAUTHENTICATED);
      CHECK(r.error_message() == wrongMessage);
      CHECK_THAT(r.error_message(), !Contains(t));
    }
  }
  SECTION("the right token without \"Bearer \" is not a bearer credential") {
    for (const std::string& value : {kToken, "Basic " + kToken, std::string("Bearer"), std::string("Bearer    ")}) {
      const grpc::Status s = getStatus(channel, value);
      CHECK(s.error_code() == grpc::StatusCode::UNAUTHENTICATED);
      CHECK(s.error_message() == kMissing);
      CHECK_THAT(s.error_message(), !Contains(kToken));
    }
  }
  SECTION("either token of the file works; the scheme is case-insensitive") {
    CHECK(getStatus(channel, "Bearer " + kToken).ok());
    CHECK(getStatus(channel, "Bearer " + kOtherToken).ok());
    CHECK(getStatus(channel, "bearer " + kToken).ok());
    CHECK(getStatus(channel, "Bearer  " + kToken + " ").ok());
    // The unix socket needs the token as well.
    const auto local = grpc::CreateChannel(d.unixSocket(), grpc::InsecureChannelCredentials());
    CHECK(getStatus(local).error_code() == grpc::StatusCode::UNAUTHENTICATED);
    CHECK(getStatus(local, "Bearer " + kToken).ok());
  }
  SECTION("every method of Rig, Plans, Sessions and Data is refused without a token") {
    const std::vector<std::string> methods = everyBrrdfMethod();
    CHECK(methods.size() >= 24);
    for (const std::string& method : methods) {
      INFO(method);
      const grpc::Status none = genericCall(channel, method, "");
      CHECK(none.error_code() == grpc::StatusCode::UNAUTHENTICATED);
      CHECK(none.error_message() == kMissing);
      const grpc::Status wrong = genericCall(channel, method, "Bearer " + kOtherToken + "-no");
      CHECK(wrong.error_code() == grpc::StatusCode::UNAUTHENTICATED);
      CHECK(wrong.error_message() == wrongMessage);
      // With the token the call gets past the check (answered, refused for its empty request,
      // or - a stream that goes on - cut by the deadline).
      CHECK(genericCall(channel, method, "Bearer " + kToken, nullptr, 1).error_code() != grpc::StatusCode::UNAUTHENTICATED);
    }
  }
  SECTION("health stays open") {
    std::string bytes;
    REQUIRE(genericCall(channel, "/grpc.health.v1.Health/Check", "", &bytes).ok());
    CHECK(bytes == std::string("\x08\x01", 2));  // SERVING
    CHECK(genericCall(channel, "/grpc.health.v1.Health/Check", "Bearer wrong-token-but-health-is-open").ok());
  }
}

TEST_CASE("auth: the token file's lines", "[daemon][auth]") {
  const std::vector<daemon::AuthToken> tokens = daemon::parseTokenFile(tokenFileText(), "tokens.txt");
  REQUIRE(tokens.size() == 2);
  CHECK(tokens[0].name == "anna");
  CHECK(tokens[0].sha256 == daemon::sha256(kToken));
  CHECK(tokens[0].role == daemon::Role::kAdmin);  // no role on its line: admin, as before roles
  CHECK_FALSE(tokens[0].roleGiven);
  CHECK(tokens[1].name == "line 5");
  CHECK(tokens[1].sha256 == daemon::sha256(kOtherToken));

  const auto error = [](const std::string& text) {
    try {
      (void)daemon::parseTokenFile(text, "/etc/brrdf/tokens.txt");
    } catch (const daemon::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK(error("# only a comment\n\n") ==
        "/etc/brrdf/tokens.txt: no tokens in the file named by auth.token_file (one a line: \"name role token\", "
        "\"name token\" or \"token\"; # comments)");
  CHECK(error("") == error("\n"));
  CHECK(error("anna " + kToken + "\nbob short-secret\n") ==
        "/etc/brrdf/tokens.txt:2: the token has 12 characters; at least 16 are needed (e.g. brrdfd token create, or openssl rand -hex 32)");
  CHECK_THAT(error("\nbob short-secret\n"), !Contains("short-secret"));
  CHECK(error("anna operator " + kToken + " laptop\n") ==
        "/etc/brrdf/tokens.txt:1: 4 words: a token line is \"name role token\", \"name token\" or \"token\"");
  CHECK(error("anna root " + kToken + "\n") == "/etc/brrdf/tokens.txt:1: the role \"root\" is not observer, operator or admin");
  CHECK(error("anna operator sha256:00ff\n") ==
        "/etc/brrdf/tokens.txt:1: a stored digest is sha256: and 64 hex digits (as brrdfd token create writes it)");
  // A digest line is the same token as the secret it is the digest of.
  CHECK(error("a " + kToken + "\nb observer sha256:" + daemon::sha256Hex(kToken) + "\n") == "/etc/brrdf/tokens.txt:2: the same token as line 1");
  const std::vector<daemon::AuthToken> roles = daemon::parseTokenFile(
      "olga observer " + kToken + "\nrig operator sha256:" + daemon::sha256Hex(kOtherToken) + "\n", "t");
  REQUIRE(roles.size() == 2);
  CHECK(roles[0].role == daemon::Role::kObserver);
  CHECK(roles[1].role == daemon::Role::kOperator);
  CHECK(roles[1].sha256 == daemon::sha256(kOtherToken));
  CHECK(error("a " + kToken + "\nb " + kToken + "\n") == "/etc/brrdf/tokens.txt:2: the same token as line 1");
  CHECK(error("anna " + kToken + "\x01\n") ==
        "/etc/brrdf/tokens.txt:1: the token has a character that is not printable ASCII (metadata cannot carry it)");
}

TEST_CASE("auth: config errors name the key and the file", "[daemon][auth]") {
  const std::string tokens = tokenFileText();
  CHECK(configError(authDaemonToml("[auth]\ntoken_file = \"tokens.txt\"\n"), {{"tokens.txt", tokens}}).empty());
  CHECK(configError(authDaemonToml("[auth]\ntoken_file = \"missing.txt\"\n")) ==
        "<dir>/missing.txt: cannot read the token file named by auth.token_file in <dir>/brrdfd.toml");
  CHECK(configError(authDaemonToml("[auth]\ntoken_file = \"tokens.txt\"\n"), {{"tokens.txt", "\n# none\n"}}) ==
        "<dir>/tokens.txt: no tokens in the file named by auth.token_file (one a line: \"name role token\", \"name token\" or "
        "\"token\"; # comments)");
  CHECK(configError(authDaemonToml("[auth]\ntoken_file = \"tokens.txt\"\n"), {{"tokens.txt", "# ok\nanna 0123456789abcde\n"}}) ==
        "<dir>/tokens.txt:2: the token has 15 characters; at least 16 are needed (e.g. brrdfd token create, or openssl rand -hex 32)");
  CHECK(configError(authDaemonToml("[auth]\n")) ==
        "<dir>/brrdfd.toml: auth.token_file is required in [auth]: the file of tokens, one a line (no [auth]: no token needed)");
  CHECK(configError(authDaemonToml("[auth]\ntoken_file = \"tokens.txt\"\ntokens = [\"x\"]\n"), {{"tokens.txt", tokens}}) ==
        "<dir>/brrdfd.toml: unknown key auth.tokens");
  CHECK(configError(authDaemonToml("", "tls_cert = \"cert.pem\"\n")) ==
        "<dir>/brrdfd.toml: listen.tls_cert = \"cert.pem\" needs listen.tls_key as well (the certificate's PEM private key)");
  CHECK(configError(authDaemonToml("", "tls_key = \"key.pem\"\n")) ==
        "<dir>/brrdfd.toml: listen.tls_key = \"key.pem\" needs listen.tls_cert as well (the PEM certificate it is the key of)");
  CHECK(configError(authDaemonToml("", "tls_cert = \"cert.pem\"\ntls_key = \"key.pem\"\n"), {{"key.pem", "x"}}) ==
        "<dir>/cert.pem: cannot read the TLS certificate named by listen.tls_cert in <dir>/brrdfd.toml");
  CHECK(configError(authDaemonToml("", "tls_cert = \"cert.pem\"\ntls_key = \"key.pem\"\n"), {{"cert.pem", "x"}}) ==
        "<dir>/key.pem: cannot read the TLS private key named by listen.tls_key in <dir>/brrdfd.toml");
  CHECK(configError(authDaemonToml("", "tls_cert = \"cert.pem\"\ntls_key = \"key.pem\"\n"), {{"cert.pem", "x"}, {"key.pem", "y"}}) ==
        "<dir>/cert.pem: listen.tls_cert names no PEM certificate (-----BEGIN CERTIFICATE-----)");
}

TEST_CASE("auth: TLS on the TCP port with a self-signed certificate, the unix socket stays plaintext", "[daemon][auth][tls]") {
  AuthDaemon d("auth-tls");
  makeCertificate(d.dir.path, "a");
  makeCertificate(d.dir.path, "b");
  writeText(d.dir.path / "tokens.txt", tokenFileText());

  SECTION("the key must be the certificate's") {
    writeText(d.dir.path / "brrdfd.toml", authDaemonToml("", "tls_cert = \"a.cert.pem\"\ntls_key = \"b.key.pem\"\n"));
    CHECK_THROWS_WITH(daemon::loadDaemonConfig(d.dir.path / "brrdfd.toml"),
                      (d.dir.path / "b.key.pem").string() + ": listen.tls_key is not the private key of listen.tls_cert (" +
                          (d.dir.path / "a.cert.pem").string() + ")");
  }
  SECTION("TLS and a token") {
    d.start("[auth]\ntoken_file = \"tokens.txt\"\n", "tls_cert = \"a.cert.pem\"\ntls_key = \"a.key.pem\"\n");
    REQUIRE(d.config.tls());
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = readText(d.dir.path / "a.cert.pem");
    const auto secure = grpc::CreateChannel(d.tcp(), grpc::SslCredentials(tls));
    const grpc::Status ok = getStatus(secure, "Bearer " + kToken);
    CHECK(ok.ok());
    CHECK(ok.error_message().empty());
    CHECK(getStatus(secure).error_code() == grpc::StatusCode::UNAUTHENTICATED);
    std::string bytes;
    CHECK(genericCall(secure, "/grpc.health.v1.Health/Check", "", &bytes).ok());

    // Plaintext to the TLS port: no answer.
    const grpc::Status plain = getStatus(grpc::CreateChannel(d.tcp(), grpc::InsecureChannelCredentials()), "Bearer " + kToken, 2);
    CHECK_FALSE(plain.ok());
    CHECK(plain.error_code() != grpc::StatusCode::UNAUTHENTICATED);
    // A client that trusts another certificate does not connect either.
    grpc::SslCredentialsOptions other;
    other.pem_root_certs = readText(d.dir.path / "b.cert.pem");
    CHECK_FALSE(getStatus(grpc::CreateChannel(d.tcp(), grpc::SslCredentials(other)), "Bearer " + kToken, 2).ok());
    // The unix socket is plaintext (and still needs the token).
    const auto local = grpc::CreateChannel(d.unixSocket(), grpc::InsecureChannelCredentials());
    CHECK(getStatus(local, "Bearer " + kToken).ok());
  }
}

TEST_CASE("auth: brrdfd --check-config says whether auth and TLS are on", "[daemon][auth][tls]") {
  TempDir dir("auth-check");
  writeText(dir.path / "rig.toml", rigTomlFor(fakeEndpoints()));
  writeText(dir.path / "tokens.txt", tokenFileText());
  makeCertificate(dir.path, "a");
  const auto checkConfig = [&](const std::string& toml) {
    writeText(dir.path / "brrdfd.toml", toml);
    const std::string command = std::string(BRRDF_BRRDFD) + " --check-config --config '" + (dir.path / "brrdfd.toml").string() + "' 2>&1";
    std::string out;
    if (FILE* pipe = popen(command.c_str(), "r")) {
      char buffer[512];
      while (std::fgets(buffer, sizeof buffer, pipe)) out += buffer;
      pclose(pipe);
    }
    return out;
  };
  const std::string off = checkConfig(authDaemonToml(""));
  CHECK_THAT(off, Contains("auth: off"));
  CHECK_THAT(off, Contains("TLS: off"));
  const std::string on =
      checkConfig(authDaemonToml("[auth]\ntoken_file = \"tokens.txt\"\n", "tls_cert = \"a.cert.pem\"\ntls_key = \"a.key.pem\"\n"));
  CHECK_THAT(on, Contains("auth: on, 2 token(s) from " + (dir.path / "tokens.txt").string()));
  CHECK_THAT(on, Contains("TLS: on for tcp 127.0.0.1:0"));
  CHECK_THAT(on, !Contains(kToken));
  CHECK_THAT(on, !Contains(kOtherToken));
}

// ---- roles -------------------------------------------------------------------------------------

namespace {

const std::string kObserverToken = "0b5e7e70-0123456789abcdef-olga";
const std::string kOperatorToken = "09e7a70e-0123456789abcdef-otto";
const std::string kAdminToken = "ad417000-0123456789abcdef-ada";

std::string roleTokenFile() {
  return "olga observer " + kObserverToken + "\notto operator sha256:" + daemon::sha256Hex(kOperatorToken) + "\nada admin " +
         kAdminToken + "\n";
}

grpc::Status acquireLock(const std::shared_ptr<grpc::Channel>& channel, const std::string& token, const std::string& name,
                         bool breakLock, std::string* lease = nullptr) {
  grpc::ClientContext context;
  withDeadline(context, 5);
  context.AddMetadata("authorization", "Bearer " + token);
  v1::AcquireLockRequest r;
  r.set_client_name(name);
  r.set_lease_s(60);
  r.set_break_lock(breakLock);
  v1::AcquireLockResponse out;
  const grpc::Status s = v1::Rig::NewStub(channel)->AcquireLock(&context, r, &out);
  if (lease) *lease = out.lease_id();
  return s;
}

}  // namespace

TEST_CASE("roles: every brrdf.v1 RPC has a role, and the table names only RPCs that exist", "[daemon][auth][roles]") {
  const google::protobuf::DescriptorPool* pool = google::protobuf::DescriptorPool::generated_pool();
  std::set<std::string> methods;
  for (const char* service : {"brrdf.v1.Rig", "brrdf.v1.Plans", "brrdf.v1.Sessions", "brrdf.v1.Data"}) {
    const google::protobuf::ServiceDescriptor* d = pool->FindServiceByName(service);
    REQUIRE(d != nullptr);
    for (int i = 0; i < d->method_count(); ++i) methods.insert(d->full_name() + "/" + d->method(i)->name());
  }
  std::set<std::string> table;
  for (const auto& [method, role] : daemon::roleTable()) table.insert(std::string(method));
  CHECK(methods == table);
  CHECK(daemon::requiredRole("brrdf.v1.Rig/GetStatus") == daemon::Role::kObserver);
  CHECK(daemon::requiredRole("brrdf.v1.Rig/Move") == daemon::Role::kOperator);
  CHECK_FALSE(daemon::requiredRole("brrdf.v1.Rig/Teleport").has_value());
}

TEST_CASE("roles: each token may make exactly the calls of its role, a refusal names the role needed", "[daemon][auth][roles]") {
  AuthDaemon d("roles");
  writeText(d.dir.path / "tokens.txt", roleTokenFile());
  d.start("[auth]\ntoken_file = \"tokens.txt\"\n");
  const auto channel = grpc::CreateChannel(d.tcp(), grpc::InsecureChannelCredentials());

  for (const auto& [method, needed] : daemon::roleTable()) {
    for (const auto& [token, role] : {std::pair{kObserverToken, daemon::Role::kObserver}, std::pair{kOperatorToken, daemon::Role::kOperator},
                                      std::pair{kAdminToken, daemon::Role::kAdmin}}) {
      INFO(method << " with the " << daemon::roleName(role) << " token");
      const grpc::Status s = genericCall(channel, "/" + std::string(method), "Bearer " + token, nullptr, 2);
      CHECK(s.error_code() != grpc::StatusCode::UNAUTHENTICATED);
      if (role < needed) {
        CHECK(s.error_code() == grpc::StatusCode::PERMISSION_DENIED);
        CHECK(s.error_message() == std::string(method) + " needs the role " + std::string(daemon::roleName(needed)) +
                                       "; the token \"olga\" has the role observer");
      } else {
        CHECK(s.error_code() != grpc::StatusCode::PERMISSION_DENIED);  // it got to the handler (empty request: its own answer)
      }
    }
  }

  SECTION("breaking another client's lock is the admin's") {
    std::string lease;
    REQUIRE(acquireLock(channel, kOperatorToken, "otto's script", false, &lease).ok());
    const grpc::Status taken = acquireLock(channel, kOperatorToken, "another script", false);
    CHECK(taken.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
    const grpc::Status refused = acquireLock(channel, kOperatorToken, "otto again", true);
    CHECK(refused.error_code() == grpc::StatusCode::PERMISSION_DENIED);
    CHECK(refused.error_message() == "brrdf.v1.Rig/AcquireLock with break_lock needs the role admin; the token \"otto\" has the role operator");
    std::string adminLease;
    REQUIRE(acquireLock(channel, kAdminToken, "ada at the rig", true, &adminLease).ok());
    CHECK(adminLease != lease);
    CHECK(d.daemon->rig().lock().holder().clientName == "ada at the rig");
  }
}

TEST_CASE("roles: SIGHUP's reload takes new tokens for later calls, a bad file keeps the old ones", "[daemon][auth][roles]") {
  AuthDaemon d("reload");
  writeText(d.dir.path / "tokens.txt", roleTokenFile());
  d.start("[auth]\ntoken_file = \"tokens.txt\"\n");
  const auto channel = grpc::CreateChannel(d.tcp(), grpc::InsecureChannelCredentials());
  CHECK(getStatus(channel, "Bearer " + kObserverToken).ok());

  // brrdfd token revoke / create, as on the rig PC, then the reload SIGHUP does.
  CHECK(daemon::revokeToken(d.dir.path / "tokens.txt", "olga") == 1);
  const std::string fresh = daemon::createToken(d.dir.path / "tokens.txt", "nina", daemon::Role::kObserver);
  CHECK(fresh.size() == 64);
  CHECK(readText(d.dir.path / "tokens.txt").find(fresh) == std::string::npos);  // only its digest is stored
  CHECK_THROWS_WITH(daemon::createToken(d.dir.path / "tokens.txt", "nina", daemon::Role::kAdmin),
                    Contains("already has a token named \"nina\""));
  std::filesystem::path file;
  d.daemon->reloadTokens(daemon::loadTokens(d.dir.path / "brrdfd.toml", file), file);
  CHECK(getStatus(channel, "Bearer " + kObserverToken).error_code() == grpc::StatusCode::UNAUTHENTICATED);
  CHECK(getStatus(channel, "Bearer " + fresh).ok());
  CHECK(getStatus(channel, "Bearer " + kOperatorToken).ok());  // the others unchanged

  // Revoking every token would turn auth off: refused, the tokens stay.
  for (const char* name : {"otto", "ada", "nina"}) CHECK(daemon::revokeToken(d.dir.path / "tokens.txt", name) == 1);
  CHECK_THROWS(daemon::loadTokens(d.dir.path / "brrdfd.toml", file));  // "no tokens in the file"
  CHECK_THROWS_WITH(d.daemon->reloadTokens({}, file), Contains("turning auth on or off needs a restart"));
  CHECK(getStatus(channel, "Bearer " + fresh).ok());
}

TEST_CASE("audit: who created, started, paused, resumed and cancelled a session is in its file", "[daemon][auth][gige]") {
  TempDir tokens("audit-tokens");
  writeText(tokens.path / "tokens.txt", roleTokenFile());
  sim::SimRigOptions options = smallSimOptions(50);
  DaemonFixture f("audit", options, "spectralon",
                  "[auth]\ntoken_file = \"" + (tokens.path / "tokens.txt").string() + "\"\n");
  const auto channel = grpc::CreateChannel(f.daemon->addresses().front(), grpc::InsecureChannelCredentials());
  auto sessions = v1::Sessions::NewStub(channel);
  auto as = [](grpc::ClientContext& context, const std::string& token) { context.AddMetadata("authorization", "Bearer " + token); };

  v1::Plan plan = smallFullPlan({30, 60, 90});
  plan.set_uncalibrated(true);
  grpc::ClientContext createContext;
  as(createContext, kOperatorToken);
  v1::CreateSessionRequest create;
  create.set_name("audited night");
  create.set_material("spectralon");
  *create.mutable_plan() = plan;
  v1::Session session;
  REQUIRE(sessions->CreateSession(&createContext, create, &session).ok());
  const std::string id = session.id();
  // An observer may not start it, and that leaves no row.
  {
    grpc::ClientContext context;
    as(context, kObserverToken);
    v1::SessionRequest r;
    r.set_id(id);
    CHECK(sessions->StartSession(&context, r, &session).error_code() == grpc::StatusCode::PERMISSION_DENIED);
  }
  auto call = [&](auto method, const std::string& token, const std::string& reason = "") {
    grpc::ClientContext context;
    as(context, token);
    v1::SessionRequest r;
    r.set_id(id);
    r.set_reason(reason);
    return ((*sessions).*method)(&context, r, &session);
  };
  auto waitFor = [&](v1::SessionState state) {  // as the observer: GetSession is an observer's call
    v1::Session s;
    for (int i = 0; i < 1000 && s.state() != state; ++i) {
      grpc::ClientContext context;
      as(context, kObserverToken);
      v1::SessionRequest r;
      r.set_id(id);
      (void)sessions->GetSession(&context, r, &s);
      if (s.state() != state) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return s;
  };
  REQUIRE(call(&v1::Sessions::Stub::StartSession, kOperatorToken).ok());
  REQUIRE(call(&v1::Sessions::Stub::PauseSession, kOperatorToken, "lamp check").ok());
  REQUIRE(waitFor(v1::PAUSED).state() == v1::PAUSED);
  REQUIRE(call(&v1::Sessions::Stub::ResumeSession, kAdminToken).ok());
  {
    grpc::ClientContext context;
    as(context, kAdminToken);
    v1::CancelSessionRequest r;
    r.set_id(id);
    r.set_reason("wrong sample on the turntable");
    REQUIRE(sessions->CancelSession(&context, r, &session).ok());
  }
  const v1::Session ended = waitFor(v1::CANCELLED);
  REQUIRE(ended.state() == v1::CANCELLED);

  auto reader = store::SessionReader::open(ended.file_path());
  const std::vector<store::AuditRecord> audit = reader.audit();
  REQUIRE(audit.size() == 5);
  const std::vector<std::tuple<std::string, std::string, std::string>> expected{
      {"CreateSession", "otto", "operator"}, {"StartSession", "otto", "operator"}, {"PauseSession", "otto", "operator"},
      {"ResumeSession", "ada", "admin"},     {"CancelSession", "ada", "admin"}};
  for (std::size_t i = 0; i < audit.size(); ++i) {
    INFO("row " << i);
    CHECK(audit[i].action == std::get<0>(expected[i]));
    CHECK(audit[i].tokenName == std::get<1>(expected[i]));
    CHECK(audit[i].role == std::get<2>(expected[i]));
    CHECK_THAT(audit[i].peer, Catch::Matchers::StartsWith("ipv4:127.0.0.1:"));
    CHECK(audit[i].unixTimeS > 1.7e9);
    if (i > 0) CHECK(audit[i].unixTimeS >= audit[i - 1].unixTimeS);
  }
  CHECK_THAT(audit[0].detail, Contains("\"audited night\""));
  CHECK(audit[2].detail == "lamp check");
  CHECK(audit[4].detail == "wrong sample on the turntable");
}
