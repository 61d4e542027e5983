// parse_errors.cpp — INVALID_ARGUMENT, not INTERNAL, for a request that is not its message.
//
// gRPC's synchronous server parses the request before the handler and, when protobuf refuses
// the bytes, answers the call itself with INTERNAL and an empty message: the client cannot tell
// its own mistake from a daemon fault. The interceptor sees both ends of that path: at
// POST_RECV_MESSAGE the parsed request is absent, and at PRE_SEND_STATUS it rewrites gRPC's
// status. A handler's own INTERNAL (a message that parsed) is never touched.
#include "brrdf/daemon/parse_errors.hpp"

#include <google/protobuf/descriptor.h>

namespace brrdf::daemon {
namespace {

using grpc::experimental::InterceptionHookPoints;

class ParseErrorInterceptor final : public grpc::experimental::Interceptor {
public:
  explicit ParseErrorInterceptor(std::string method) : method_(std::move(method)) {}

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::POST_RECV_MESSAGE) &&
        methods->GetRecvMessage() == nullptr)
      unparsable_ = true;
    if (unparsable_ && methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_STATUS) &&
        methods->GetSendStatus().error_code() == grpc::StatusCode::INTERNAL) {
      const std::string type = requestTypeOf(method_);
      methods->ModifySendStatus(grpc::Status(
          grpc::StatusCode::INVALID_ARGUMENT,
          "request: the bytes sent to " + method_ + " are not a " + (type.empty() ? std::string("request message") : type) +
              " (protobuf wire format); a client built from another brrdf.v1 version, or a corrupted stream?"));
    }
    methods->Proceed();
  }

private:
  std::string method_;
  bool unparsable_ = false;
};

class ParseErrorInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
public:
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    return new ParseErrorInterceptor(info->method() ? info->method() : "");
  }
};

}  // namespace

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> makeParseErrorInterceptorFactory() {
  return std::make_unique<ParseErrorInterceptorFactory>();
}

std::string requestTypeOf(std::string_view method) {
  // "/package.Service/Method"
  if (method.empty() || method.front() != '/') return "";
  const std::size_t slash = method.find('/', 1);
  if (slash == std::string_view::npos) return "";
  const google::protobuf::ServiceDescriptor* service =
      google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(std::string(method.substr(1, slash - 1)));
  if (!service) return "";
  const google::protobuf::MethodDescriptor* m = service->FindMethodByName(std::string(method.substr(slash + 1)));
  return m ? m->input_type()->full_name() : "";
}

}  // namespace brrdf::daemon
