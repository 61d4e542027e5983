// result.hpp — the HAL's one error model: a value or a named error, never an exception.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace brrdf::hal {

/// What went wrong, in the categories a caller can act on.
enum class ErrorCode {
  kTimeout,         ///< the device did not answer (or finish) in time
  kProtocol,        ///< it answered something the protocol does not allow (garbage, truncated)
  kDeviceError,     ///< it answered with its own error (a VariSpec error bit, a Modbus exception)
  kAlarm,           ///< a motion device is in alarm
  kOutOfRange,      ///< the request is outside what the device can do (refused before the wire)
  kNotInitialised,  ///< used before open()/initialise() succeeded
  kDisconnected,    ///< the transport is gone (closed socket, unplugged USB, lost camera)
  kIo,              ///< an operating-system call failed
  kConfig,          ///< a device URI or rig config that cannot be used
};

/// Inline, so the interfaces are usable without linking brrdf::hal (brrdf::hal_interfaces).
[[nodiscard]] inline const char* toString(ErrorCode code) {
  switch (code) {
    case ErrorCode::kTimeout: return "timeout";
    case ErrorCode::kProtocol: return "protocol error";
    case ErrorCode::kDeviceError: return "device error";
    case ErrorCode::kAlarm: return "alarm";
    case ErrorCode::kOutOfRange: return "out of range";
    case ErrorCode::kNotInitialised: return "not initialised";
    case ErrorCode::kDisconnected: return "disconnected";
    case ErrorCode::kIo: return "I/O error";
    case ErrorCode::kConfig: return "configuration error";
  }
  return "error";
}

/// A named error: which device, what category, and a sentence a lab engineer can act on.
struct Error {
  ErrorCode code = ErrorCode::kIo;
  std::string device;   ///< e.g. "detection filter (tcp://127.0.0.1:7102)"
  std::string message;  ///< e.g. "no reply to 'W 550.000' within 500 ms"
  [[nodiscard]] std::string what() const { return device + ": " + toString(code) + ": " + message; }
};

/// A value or an Error. Drivers return these; no exception crosses a HAL boundary.
template <typename T>
class [[nodiscard]] Result {
public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design, like std::expected
  Result(Error error) : v_(std::move(error)) {}  // NOLINT
  [[nodiscard]] bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  [[nodiscard]] const T& value() const& { assert(ok()); return std::get<0>(v_); }
  [[nodiscard]] T& value() & { assert(ok()); return std::get<0>(v_); }
  [[nodiscard]] T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  [[nodiscard]] const Error& error() const { assert(!ok()); return std::get<1>(v_); }
  const T& operator*() const& { return value(); }
  const T* operator->() const { return &value(); }

private:
  std::variant<T, Error> v_;
};

/// Success without a value.
struct Ok {};
using Status = Result<Ok>;
inline Status ok() { return Ok{}; }

}  // namespace brrdf::hal
