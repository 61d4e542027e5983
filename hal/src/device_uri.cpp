// device_uri.cpp — one parser for every device URI in a rig config (docs/architecture.md §4).
#include "brrdf/hal/device_uri.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <set>
#include <vector>

namespace brrdf::hal {
namespace {

struct SchemeInfo {
  std::string_view name;
  UriScheme scheme;
  std::vector<std::string_view> params;
};

const std::array<SchemeInfo, 7>& schemes() {
  static const std::array<SchemeInfo, 7> kSchemes{{
      {"modbus-tcp", UriScheme::kModbusTcp, {"unit"}},
      {"modbus-rtu", UriScheme::kModbusRtu, {"baud", "parity", "data", "stop", "unit"}},
      {"usb", UriScheme::kUsb, {"serial", "baud"}},
      {"tty", UriScheme::kTty, {"baud"}},
      {"tcp", UriScheme::kTcp, {}},
      {"gige", UriScheme::kGige, {}},
      {"aravis", UriScheme::kAravis, {}},
  }};
  return kSchemes;
}

constexpr std::array<int, 12> kStandardBauds{1200, 2400, 4800, 9600, 19200, 38400, 57600,
                                             115200, 230400, 460800, 500000, 921600};

Error configError(std::string_view uri, std::string message) {
  return Error{ErrorCode::kConfig, "device URI '" + std::string(uri) + "'", std::move(message)};
}

std::optional<long> parseInt(std::string_view s, int base = 10) {
  if (s.empty()) return std::nullopt;
  long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

int hexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

/// %XX decoding; nullopt on a malformed escape.
std::optional<std::string> percentDecode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out += s[i];
      continue;
    }
    if (i + 2 >= s.size()) return std::nullopt;
    const int hi = hexDigit(s[i + 1]);
    const int lo = hexDigit(s[i + 2]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out += static_cast<char>(hi * 16 + lo);
    i += 2;
  }
  return out;
}

bool validHostName(std::string_view h) {
  if (h.empty() || h.size() > 253) return false;
  return std::all_of(h.begin(), h.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '.' || c == '-' || c == '_';
  });
}

std::string joinNames(const std::vector<std::string_view>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

/// "HOST[:PORT]" or "[V6]:PORT" → host and optional port.
Result<std::pair<std::string, std::optional<std::uint16_t>>> parseAuthority(std::string_view uri,
                                                                            std::string_view auth) {
  std::string host;
  std::string_view portText;
  bool hasPort = false;
  if (!auth.empty() && auth.front() == '[') {
    const auto close = auth.find(']');
    if (close == std::string_view::npos) return configError(uri, "unterminated '[' in host '" + std::string(auth) + "'");
    host = std::string(auth.substr(1, close - 1));
    const auto rest = auth.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':') return configError(uri, "unexpected '" + std::string(rest) + "' after host");
      portText = rest.substr(1);
      hasPort = true;
    }
    if (host.empty() || host.find_first_not_of("0123456789abcdefABCDEF:.") != std::string::npos)
      return configError(uri, "bad IPv6 host '" + host + "'");
  } else {
    const auto colon = auth.find(':');
    host = std::string(auth.substr(0, colon));
    if (colon != std::string_view::npos) {
      portText = auth.substr(colon + 1);
      hasPort = true;
    }
    if (host.empty()) return configError(uri, "missing host");
    if (!validHostName(host)) return configError(uri, "bad host '" + host + "'");
  }
  std::optional<std::uint16_t> port;
  if (hasPort) {
    const auto p = parseInt(portText);
    if (!p || *p < 1 || *p > 65535)
      return configError(uri, "bad port '" + std::string(portText) + "' (expected 1…65535)");
    port = static_cast<std::uint16_t>(*p);
  }
  return std::pair{host, port};
}

Status checkParams(std::string_view uri, const SchemeInfo& info, DeviceUri& out) {
  const auto need = [&](const std::string& key, auto check, const char* expected) -> Status {
    const auto it = out.params.find(key);
    if (it == out.params.end() || check(it->second)) return ok();
    return configError(uri, "bad " + key + " '" + it->second + "' (expected " + expected + ")");
  };
  for (const auto& [key, value] : out.params) {
    if (std::find(info.params.begin(), info.params.end(), key) == info.params.end())
      return configError(uri, "unknown parameter '" + key + "' for " + std::string(info.name) +
                                  ":// (known: " + joinNames(info.params) + ")");
    if (value.empty()) return configError(uri, "parameter '" + key + "' has no value");
  }
  const bool usb = info.scheme == UriScheme::kUsb;
  Status s = need(
      "baud",
      [usb](const std::string& v) {
        const auto b = parseInt(v);
        // FTDI chips divide a 3 MHz clock, so any rate in range works; termios needs a Bxxx constant.
        return b && (usb ? (*b >= 300 && *b <= 3000000) : isStandardBaud(static_cast<int>(*b)));
      },
      usb ? "300…3000000" : "a standard rate: 1200 … 921600");
  if (!s) return s;
  s = need("unit", [](const std::string& v) { const auto u = parseInt(v); return u && *u >= 0 && *u <= 247; },
           "0…247");
  if (!s) return s;
  s = need("parity", [](const std::string& v) { return v == "N" || v == "E" || v == "O"; }, "N, E or O");
  if (!s) return s;
  s = need("data", [](const std::string& v) { return v == "7" || v == "8"; }, "7 or 8");
  if (!s) return s;
  s = need("stop", [](const std::string& v) { return v == "1" || v == "2"; }, "1 or 2");
  if (!s) return s;
  return need("serial", [](const std::string& v) {
    return std::all_of(v.begin(), v.end(), [](char c) { return std::isgraph(static_cast<unsigned char>(c)) != 0; });
  }, "printable characters");
}

}  // namespace

const char* toString(UriScheme scheme) {
  for (const auto& s : schemes())
    if (s.scheme == scheme) return s.name.data();
  return "?";
}

bool isStandardBaud(int baud) {
  return std::find(kStandardBauds.begin(), kStandardBauds.end(), baud) != kStandardBauds.end();
}

std::optional<std::string> DeviceUri::param(const std::string& key) const {
  const auto it = params.find(key);
  if (it == params.end()) return std::nullopt;
  return it->second;
}

int DeviceUri::baud(int fallback) const {
  const auto v = param("baud");
  return v ? static_cast<int>(parseInt(*v).value_or(fallback)) : fallback;
}
int DeviceUri::unit() const {
  const auto v = param("unit");
  return v ? static_cast<int>(parseInt(*v).value_or(1)) : 1;
}
char DeviceUri::parity() const {
  const auto v = param("parity");
  return v ? v->front() : 'N';
}
int DeviceUri::dataBits() const { return param("data").value_or("8") == "7" ? 7 : 8; }
int DeviceUri::stopBits() const { return param("stop").value_or("1") == "2" ? 2 : 1; }
std::string DeviceUri::serial() const { return param("serial").value_or(""); }

Result<DeviceUri> parseDeviceUri(std::string_view text) {
  if (text.empty()) return configError(text, "empty URI");
  if (std::any_of(text.begin(), text.end(),
                  [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0 || std::iscntrl(static_cast<unsigned char>(c)) != 0; }))
    return configError(text, "contains whitespace or control characters");
  const auto sep = text.find("://");
  if (sep == std::string_view::npos)
    return configError(text, "missing '://' (expected e.g. tcp://127.0.0.1:7101)");
  const std::string_view schemeText = text.substr(0, sep);
  const auto info = std::find_if(schemes().begin(), schemes().end(),
                                 [&](const SchemeInfo& s) { return s.name == schemeText; });
  if (info == schemes().end()) {
    std::vector<std::string_view> names;
    for (const auto& s : schemes()) names.push_back(s.name);
    return configError(text, "unknown scheme '" + std::string(schemeText) + "' (known: " + joinNames(names) + ")");
  }

  DeviceUri out;
  out.text = std::string(text);
  out.scheme = info->scheme;
  std::string_view rest = text.substr(sep + 3);

  // Query.
  if (const auto q = rest.find('?'); q != std::string_view::npos) {
    std::string_view query = rest.substr(q + 1);
    rest = rest.substr(0, q);
    if (query.empty()) return configError(text, "empty query after '?'");
    while (!query.empty()) {
      const auto amp = query.find('&');
      const std::string_view item = query.substr(0, amp);
      query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
      if (amp != std::string_view::npos && query.empty()) return configError(text, "trailing '&' in query");
      const auto eq = item.find('=');
      if (item.empty()) return configError(text, "empty parameter in query");
      if (eq == std::string_view::npos || eq == 0)
        return configError(text, "parameter '" + std::string(item) + "' is not key=value");
      const std::string key(item.substr(0, eq));
      const auto value = percentDecode(item.substr(eq + 1));
      if (!value) return configError(text, "bad %-escape in parameter '" + key + "'");
      if (!out.params.emplace(key, *value).second)
        return configError(text, "parameter '" + key + "' given twice");
    }
  }
  if (const Status s = checkParams(text, *info, out); !s) return s.error();

  switch (out.scheme) {
    case UriScheme::kTcp:
    case UriScheme::kModbusTcp:
    case UriScheme::kGige: {
      if (rest.find('/') != std::string_view::npos)
        return configError(text, "unexpected path in '" + std::string(rest) + "' (" + out.schemeName() + ":// takes HOST" +
                                     (out.scheme == UriScheme::kGige ? "" : ":PORT") + ")");
      auto auth = parseAuthority(text, rest);
      if (!auth) return auth.error();
      out.host = auth.value().first;
      if (out.scheme == UriScheme::kGige) {
        if (auth.value().second) return configError(text, "gige:// takes no port (GVCP is always UDP 3956)");
      } else if (auth.value().second) {
        out.port = *auth.value().second;
      } else if (out.scheme == UriScheme::kModbusTcp) {
        out.port = 502;  // the Modbus/TCP registered port
      } else {
        return configError(text, "missing port (tcp:// needs HOST:PORT)");
      }
      break;
    }
    case UriScheme::kTty:
    case UriScheme::kModbusRtu: {
      if (rest.empty() || rest.front() != '/')
        return configError(text, "missing device path (expected " + out.schemeName() + ":///dev/ttyUSB0, three slashes)");
      const auto path = percentDecode(rest);
      if (!path || path->size() < 2 || path->back() == '/') return configError(text, "bad device path '" + std::string(rest) + "'");
      out.path = *path;
      break;
    }
    case UriScheme::kUsb: {
      const auto colon = rest.find(':');
      if (colon == std::string_view::npos)
        return configError(text, "bad VID:PID '" + std::string(rest) + "' (expected four hex digits each, e.g. 0403:6001)");
      const std::string_view vid = rest.substr(0, colon);
      const std::string_view pid = rest.substr(colon + 1);
      const auto v = vid.size() == 4 ? parseInt(vid, 16) : std::nullopt;
      const auto p = pid.size() == 4 ? parseInt(pid, 16) : std::nullopt;
      if (!v) return configError(text, "bad vendor id '" + std::string(vid) + "' (expected four hex digits, e.g. 0403)");
      if (!p) return configError(text, "bad product id '" + std::string(pid) + "' (expected four hex digits, e.g. 6001)");
      out.vendorId = static_cast<std::uint16_t>(*v);
      out.productId = static_cast<std::uint16_t>(*p);
      break;
    }
    case UriScheme::kAravis: {
      const auto id = percentDecode(rest);
      if (!id || id->empty()) return configError(text, "missing or bad device id (expected aravis://<id as arv-tool-0.8 lists it>)");
      out.deviceId = *id;
      break;
    }
  }
  return out;
}

}  // namespace brrdf::hal
