// connection.cpp — the channel (TLS or plaintext, reconnecting within a second) and the words
// for every way a call fails.
#include "brrdf/client/connection.hpp"

#include <fstream>
#include <sstream>

namespace brrdf::client {

namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ClientError(kExitUsage, "USAGE", "cannot read the TLS root certificate " + path, "check --tls-ca / BRRDF_TLS_CA");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

int exitCodeOf(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return kExitOk;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE: return kExitUsage;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED: return kExitUnreachable;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: return kExitAuth;
    case grpc::StatusCode::NOT_FOUND: return kExitNotFound;
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
    case grpc::StatusCode::ALREADY_EXISTS: return kExitRefused;
    default: return kExitFailure;
  }
}

std::string statusCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    default: return "UNAUTHENTICATED";
  }
}

Connection::Connection(Settings settings) : settings_(std::move(settings)) {
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (settings_.tls) {
    grpc::SslCredentialsOptions options;
    if (!settings_.tlsCaFile.empty()) options.pem_root_certs = readFile(settings_.tlsCaFile);
    credentials = grpc::SslCredentials(options);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments args;
  // gRPC's default back-off hides a restarted daemon for up to two minutes: a follower wants
  // to see it within a second.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 200);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  args.SetMaxReceiveMessageSize(16 * 1024 * 1024);
  channel_ = grpc::CreateCustomChannel(settings_.server, credentials, args);
  rig = v1::Rig::NewStub(channel_);
  plans = v1::Plans::NewStub(channel_);
  sessions = v1::Sessions::NewStub(channel_);
  data = v1::Data::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> Connection::context(double deadlineS) const {
  auto c = std::make_unique<grpc::ClientContext>();
  if (deadlineS > 0)
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<long long>(deadlineS * 1000.0)));
  if (!settings_.token.empty()) c->AddMetadata("authorization", "Bearer " + settings_.token);
  return c;
}

ClientError Connection::errorOf(const grpc::Status& status, const std::string& what) const {
  const grpc::StatusCode code = status.error_code();
  const std::string name = statusCodeName(code);
  const std::string said = status.error_message();
  const std::string where = "brrdfd at " + settings_.server;
  switch (code) {
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return ClientError(exitCodeOf(code), name,
                         "cannot reach " + where + " (" + what + ": " + (said.empty() ? name : said) + ")",
                         "is brrdfd running there? the address came from " + settings_.serverFrom +
                             "; set it with --server / BRRDF_SERVER" + (settings_.tls ? "; check the TLS root (--tls-ca)" : ""));
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return ClientError(exitCodeOf(code), name, where + " refused the call " + what + ": " + said,
                         settings_.token.empty() ? "this daemon needs a token: --token / BRRDF_TOKEN / token in the config file"
                                                 : "the token sent is not accepted: check --token / BRRDF_TOKEN / the config file");
    case grpc::StatusCode::NOT_FOUND:
      return ClientError(exitCodeOf(code), name, what + ": " + said, "brrdfctl sessions lists the daemon's sessions");
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE:
      return ClientError(exitCodeOf(code), name, what + " refused: " + said, "fix the value named; brrdfctl status shows the rig's ranges");
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return ClientError(exitCodeOf(code), name, what + " refused now: " + said, "brrdfctl status shows who holds the rig; brrdfctl show ID a session's state");
    default:
      return ClientError(exitCodeOf(code), name, what + " failed (" + name + "): " + said, "the daemon's log may say more");
  }
}

void Connection::check(const grpc::Status& status, const std::string& what) const {
  if (!status.ok()) throw errorOf(status, what);
}

}  // namespace brrdf::client
