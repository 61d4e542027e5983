// connection.hpp — one gRPC channel to brrdfd with brrdfctl's settings (TLS, token metadata,
// fast reconnects), and the mapping of every failure to a documented exit code with words on
// what was wrong and what to try (docs/brrdfctl.md "Exit codes").
#pragma once

#include <chrono>
#include <memory>
#include <stdexcept>
#include <string>

#include <grpcpp/grpcpp.h>

#include "brrdf/client/settings.hpp"
#include "brrdf/v1/data.grpc.pb.h"
#include "brrdf/v1/plan.grpc.pb.h"
#include "brrdf/v1/rig.grpc.pb.h"
#include "brrdf/v1/session.grpc.pb.h"

namespace brrdf::client {

/// docs/brrdfctl.md's exit codes.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,
  kExitUsage = 2,
  kExitUnreachable = 3,
  kExitAuth = 4,
  kExitNotFound = 5,
  kExitRefused = 6,
  kExitSessionFailed = 7,
  kExitSessionPaused = 8,
  kExitChecksum = 9,
};

/// A failure with its exit code: `message` says what was wrong, `hint` what to try.
class ClientError : public std::runtime_error {
public:
  ClientError(int exitCode, std::string code, const std::string& message, std::string hint = "")
      : std::runtime_error(message), exitCode_(exitCode), code_(std::move(code)), hint_(std::move(hint)) {}
  [[nodiscard]] int exitCode() const { return exitCode_; }
  [[nodiscard]] const std::string& code() const { return code_; }  ///< e.g. "UNAVAILABLE", "USAGE"
  [[nodiscard]] const std::string& hint() const { return hint_; }

private:
  int exitCode_;
  std::string code_;
  std::string hint_;
};

/// The exit code of a gRPC status (docs/brrdfctl.md).
[[nodiscard]] int exitCodeOf(grpc::StatusCode code);
/// "UNAVAILABLE", "NOT_FOUND", …
[[nodiscard]] std::string statusCodeName(grpc::StatusCode code);

class Connection {
public:
  explicit Connection(Settings settings);

  /// A context with the call deadline (0: none, for streams) and the token.
  [[nodiscard]] std::unique_ptr<grpc::ClientContext> context(double deadlineS) const;
  [[nodiscard]] std::unique_ptr<grpc::ClientContext> call() const { return context(timeoutS); }

  /// Throws the ClientError for a failed status of `what` (e.g. "GetStatus").
  void check(const grpc::Status& status, const std::string& what) const;
  [[nodiscard]] ClientError errorOf(const grpc::Status& status, const std::string& what) const;

  [[nodiscard]] const Settings& settings() const { return settings_; }

  double timeoutS = 10.0;
  std::unique_ptr<v1::Rig::Stub> rig;
  std::unique_ptr<v1::Plans::Stub> plans;
  std::unique_ptr<v1::Sessions::Stub> sessions;
  std::unique_ptr<v1::Data::Stub> data;

private:
  Settings settings_;
  std::shared_ptr<grpc::Channel> channel_;
};

}  // namespace brrdf::client
