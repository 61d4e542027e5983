// test_device_uri.cpp — every URI form of docs/architecture.md §4, and errors that name the URI and the part.
#include <catch2/catch.hpp>

#include "brrdf/hal/device_uri.hpp"
#include "brrdf/hal/transports.hpp"

using namespace brrdf::hal;

namespace {
Error parseError(const char* text) {
  Result<DeviceUri> r = parseDeviceUri(text);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::kConfig);
  CHECK(r.error().device == std::string("device URI '") + text + "'");
  return r.error();
}
}  // namespace

TEST_CASE("the URI forms of docs/architecture.md §4 parse into typed fields", "[hal][uri]") {
  {
    const DeviceUri u = parseDeviceUri("modbus-tcp://127.0.0.1:1502?unit=1").value();
    CHECK(u.scheme == UriScheme::kModbusTcp);
    CHECK(u.host == "127.0.0.1");
    CHECK(u.port == 1502);
    CHECK(u.unit() == 1);
    CHECK(parseDeviceUri("modbus-tcp://plc.lab").value().port == 502);
  }
  {
    const DeviceUri u = parseDeviceUri("modbus-rtu:///dev/ttyUSB0?baud=115200&parity=N&unit=1").value();
    CHECK(u.scheme == UriScheme::kModbusRtu);
    CHECK(u.path == "/dev/ttyUSB0");
    CHECK(u.baud() == 115200);
    CHECK(u.parity() == 'N');
    CHECK(u.dataBits() == 8);
    CHECK(u.stopBits() == 1);
    CHECK(u.unit() == 1);
    const DeviceUri e = parseDeviceUri("modbus-rtu:///dev/ttyUSB0?baud=9600&parity=E&stop=2&data=7&unit=7").value();
    CHECK(e.parity() == 'E');
    CHECK(e.stopBits() == 2);
    CHECK(e.dataBits() == 7);
    CHECK(e.unit() == 7);
  }
  {
    const DeviceUri u = parseDeviceUri("usb://0403:6001?serial=A1B2&baud=115200").value();
    CHECK(u.scheme == UriScheme::kUsb);
    CHECK(u.vendorId == 0x0403);
    CHECK(u.productId == 0x6001);
    CHECK(u.serial() == "A1B2");
    CHECK(u.baud() == 115200);
    CHECK(parseDeviceUri("usb://0403:6001").value().serial().empty());
  }
  {
    const DeviceUri u = parseDeviceUri("tty:///dev/ttyUSB1?baud=115200").value();
    CHECK(u.scheme == UriScheme::kTty);
    CHECK(u.path == "/dev/ttyUSB1");
    CHECK(u.baud() == 115200);
    CHECK(parseDeviceUri("tty:///dev/serial/by-id/usb-FTDI_FT232R_A1B2-if00-port0").value().baud(9600) == 9600);
  }
  {
    const DeviceUri u = parseDeviceUri("tcp://127.0.0.1:7101").value();
    CHECK(u.scheme == UriScheme::kTcp);
    CHECK(u.host == "127.0.0.1");
    CHECK(u.port == 7101);
    CHECK(u.text == "tcp://127.0.0.1:7101");
    CHECK(parseDeviceUri("tcp://[::1]:7101").value().host == "::1");
  }
  CHECK(parseDeviceUri("gige://127.0.0.1").value().host == "127.0.0.1");
  CHECK(parseDeviceUri("aravis://Aravis-Fake-GV01").value().deviceId == "Aravis-Fake-GV01");
  CHECK(parseDeviceUri("aravis://The%20Imaging%20Source-123").value().deviceId == "The Imaging Source-123");
}

TEST_CASE("bad URIs are kConfig errors naming the URI and the part", "[hal][uri]") {
  CHECK(parseError("serial:///dev/ttyS0").message == "unknown scheme 'serial' (known: modbus-tcp, modbus-rtu, usb, tty, tcp, gige, aravis)");
  CHECK(parseError("127.0.0.1:7101").message.find("missing '://'") != std::string::npos);
  CHECK(parseError("tty:///dev/ttyUSB0?bad=1").message == "unknown parameter 'bad' for tty:// (known: baud)");
  CHECK(parseError("tcp://127.0.0.1:7101?unit=1").message == "unknown parameter 'unit' for tcp:// (known: none)");
  CHECK(parseError("tcp://127.0.0.1:99999").message == "bad port '99999' (expected 1…65535)");
  CHECK(parseError("tcp://127.0.0.1:0").message == "bad port '0' (expected 1…65535)");
  CHECK(parseError("tcp://127.0.0.1:7x").message == "bad port '7x' (expected 1…65535)");
  CHECK(parseError("tcp://127.0.0.1").message == "missing port (tcp:// needs HOST:PORT)");
  CHECK(parseError("tcp://:7101").message == "missing host");
  CHECK(parseError("tty:///dev/ttyUSB0?baud=12345").message == "bad baud '12345' (expected a standard rate: 1200 … 921600)");
  CHECK(parseError("tty:///dev/ttyUSB0?baud=fast").message.find("bad baud 'fast'") == 0);
  CHECK(parseError("tty://dev/ttyUSB0").message.find("missing device path") == 0);
  CHECK(parseError("usb://0403:60x1").message == "bad product id '60x1' (expected four hex digits, e.g. 6001)");
  CHECK(parseError("usb://403:6001").message == "bad vendor id '403' (expected four hex digits, e.g. 0403)");
  CHECK(parseError("usb://04036001").message.find("bad VID:PID '04036001'") == 0);
  CHECK(parseError("usb://0403:6001?baud=10").message == "bad baud '10' (expected 300…3000000)");
  CHECK(parseError("modbus-rtu:///dev/ttyUSB0?parity=X").message == "bad parity 'X' (expected N, E or O)");
  CHECK(parseError("modbus-tcp://127.0.0.1:1502?unit=300").message == "bad unit '300' (expected 0…247)");
  CHECK(parseError("tty:///dev/ttyUSB0?baud=9600&baud=9600").message == "parameter 'baud' given twice");
  CHECK(parseError("tty:///dev/ttyUSB0?baud").message == "parameter 'baud' is not key=value");
  CHECK(parseError("gige://127.0.0.1:3956").message.find("takes no port") != std::string::npos);
  CHECK(parseError("aravis://").message.find("missing or bad device id") == 0);
  CHECK(parseError("tcp://127.0.0.1:7101 ").message.find("whitespace") != std::string::npos);
  CHECK(parseError("").message == "empty URI");
}

TEST_CASE("openByteLink: an absent USB adapter is named, non-stream schemes are refused", "[hal][uri]") {
  // No FT232R with this serial on the bus (the umockdev test covers one that is there).
  Result<std::unique_ptr<ByteLink>> usb = openByteLink(parseDeviceUri("usb://0403:6001?serial=A1B2").value());
  REQUIRE_FALSE(usb.ok());
  CHECK(usb.error().code == ErrorCode::kDisconnected);
  CHECK(usb.error().message.find("0403:6001") != std::string::npos);
  Result<std::unique_ptr<ByteLink>> modbus = openByteLink(parseDeviceUri("modbus-tcp://127.0.0.1:1502").value());
  REQUIRE_FALSE(modbus.ok());
  CHECK(modbus.error().code == ErrorCode::kConfig);
  Result<std::unique_ptr<ByteLink>> missing = openByteLink(parseDeviceUri("tty:///dev/brrdf-no-such-tty").value());
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().message.find("/dev/brrdf-no-such-tty") != std::string::npos);
  CHECK(printableBytes("W 5\r\x01") == "W 5\\r\\x01");
}
