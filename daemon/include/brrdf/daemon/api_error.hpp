// api_error.hpp — the daemon's one error model for requests; services.cpp turns it into a
// grpc::Status in exactly one place.
#pragma once

#include <string>

namespace brrdf::daemon {

enum class ApiCode { kInvalidArgument, kNotFound, kFailedPrecondition, kAlreadyExists, kUnavailable, kResourceExhausted, kUnauthenticated,
                     kPermissionDenied,
                     kInternal };

struct ApiError {
  ApiCode code = ApiCode::kInternal;
  std::string message;  ///< names the field, the session or the holder
};

}  // namespace brrdf::daemon
