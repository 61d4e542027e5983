// parse_errors.hpp — requests whose bytes are not their message.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <grpcpp/support/server_interceptor.h>

namespace brrdf::daemon {

/// A server interceptor factory: a request that does not parse as its method's message (gRPC
/// answers it INTERNAL with no detail, before any handler runs) is answered INVALID_ARGUMENT
/// naming the message type, e.g. "request: the bytes sent to /brrdf.v1.Sessions/CreateSession
/// are not a brrdf.v1.CreateSessionRequest (protobuf wire format)".
[[nodiscard]] std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> makeParseErrorInterceptorFactory();

/// The message type `method` ("/brrdf.v1.Sessions/CreateSession") takes, from the generated
/// descriptors ("brrdf.v1.CreateSessionRequest"); "" for a method not in them.
[[nodiscard]] std::string requestTypeOf(std::string_view method);

}  // namespace brrdf::daemon
