// device_uri.hpp — the device URIs of docs/architecture.md §4, parsed in one place with errors that name the
// URI and the part that is wrong (ErrorCode::kConfig). Everything a driver or transport needs
// is validated here, so the typed accessors below cannot fail.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "brrdf/hal/result.hpp"

namespace brrdf::hal {

enum class UriScheme {
  kModbusTcp,  ///< modbus-tcp://HOST[:PORT]?unit=N            (port default 502)
  kModbusRtu,  ///< modbus-rtu:///dev/ttyX?baud=&parity=&data=&stop=&unit=
  kUsb,        ///< usb://VID:PID?serial=&baud=                 (hex VID/PID, e.g. 0403:6001)
  kTty,        ///< tty:///dev/ttyX?baud=
  kTcp,        ///< tcp://HOST:PORT                             (serial-device server, brrdf-sim)
  kGige,       ///< gige://HOST                                 (a GigE Vision camera by address)
  kAravis,     ///< aravis://DEVICE-ID                          (as arv-tool lists it; %XX allowed)
};

[[nodiscard]] const char* toString(UriScheme scheme);

struct DeviceUri {
  std::string text;       ///< the URI as written (for messages and DeviceIdentity::uri)
  UriScheme scheme = UriScheme::kTcp;
  std::string host;       ///< tcp, modbus-tcp, gige (IPv6 without the brackets)
  std::uint16_t port = 0; ///< tcp, modbus-tcp
  std::string path;       ///< tty, modbus-rtu: the device node, e.g. /dev/ttyUSB0
  std::string deviceId;   ///< aravis: the Aravis device id, percent-decoded
  std::uint16_t vendorId = 0;   ///< usb
  std::uint16_t productId = 0;  ///< usb
  std::map<std::string, std::string> params;  ///< the query, every key known to the scheme

  [[nodiscard]] std::string schemeName() const { return toString(scheme); }
  [[nodiscard]] bool has(const std::string& key) const { return params.count(key) != 0; }
  [[nodiscard]] std::optional<std::string> param(const std::string& key) const;

  // Typed accessors; the values were checked by parseDeviceUri.
  /// baud= (tty, modbus-rtu, usb), else `fallback`.
  [[nodiscard]] int baud(int fallback = 115200) const;
  /// unit= (modbus-*), 1 if absent.
  [[nodiscard]] int unit() const;
  /// parity= (modbus-rtu): 'N', 'E' or 'O'; 'N' if absent.
  [[nodiscard]] char parity() const;
  /// data= (modbus-rtu): 7 or 8; 8 if absent.
  [[nodiscard]] int dataBits() const;
  /// stop= (modbus-rtu): 1 or 2; 1 if absent.
  [[nodiscard]] int stopBits() const;
  /// serial= (usb): the FTDI/USB serial number, empty if absent (then the first match is used).
  [[nodiscard]] std::string serial() const;
};

/// Parses and validates. Errors: kConfig, device = the URI, message naming the part, e.g.
/// "bad port '99999' (expected 1…65535)" or "unknown parameter 'bad' for tty:// (known: baud)".
Result<DeviceUri> parseDeviceUri(std::string_view text);

/// The termios-representable rates a tty:// or modbus-rtu:// URI may ask for.
[[nodiscard]] bool isStandardBaud(int baud);

}  // namespace brrdf::hal
