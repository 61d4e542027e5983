// usb_link.cpp — FTDI (libftdi1) and CDC-ACM (libusb) byte links. No exception leaves here:
// every libusb/libftdi failure becomes a named Error.
#include "brrdf/hal/usb_link.hpp"

#include <libftdi1/ftdi.h>
#include <libusb-1.0/libusb.h>

#include <array>
#include <cstdio>
#include <thread>
#include <vector>

namespace brrdf::hal {
namespace {

using Clock = std::chrono::steady_clock;

std::string hex4(std::uint16_t v) {
  std::array<char, 8> buf{};
  std::snprintf(buf.data(), buf.size(), "%04x", static_cast<unsigned>(v));
  return buf.data();
}

std::string describeOf(const UsbLinkOptions& o) {
  if (!o.describe.empty()) return o.describe;
  std::string d = "usb://" + hex4(o.vendorId) + ":" + hex4(o.productId);
  if (!o.serial.empty()) d += "?serial=" + o.serial;
  return d;
}

std::string deviceWords(const UsbLinkOptions& o) {
  return hex4(o.vendorId) + ":" + hex4(o.productId) + (o.serial.empty() ? "" : " serial " + o.serial);
}

int clampTimeout(std::chrono::milliseconds t) {
  if (t.count() < 1) return 1;
  if (t.count() > 600000) return 600000;
  return static_cast<int>(t.count());
}

// ---------------------------------------------------------------------------------------------
// FTDI through libftdi1

class FtdiLink final : public ByteLink {
public:
  FtdiLink(ftdi_context* ctx, std::string describe) : ctx_(ctx), describe_(std::move(describe)) {}
  ~FtdiLink() override {
    ftdi_usb_close(ctx_);
    ftdi_free(ctx_);
  }
  FtdiLink(const FtdiLink&) = delete;
  FtdiLink& operator=(const FtdiLink&) = delete;

  Status write(std::string_view bytes) override {
    if (gone_) return goneError();
    std::size_t done = 0;
    while (done < bytes.size()) {
      const std::size_t chunk = std::min<std::size_t>(bytes.size() - done, 4096);
      // libftdi's buffer parameter is not const, though it only reads from it.
      std::vector<unsigned char> buf(bytes.begin() + static_cast<std::ptrdiff_t>(done),
                                     bytes.begin() + static_cast<std::ptrdiff_t>(done + chunk));
      const int n = ftdi_write_data(ctx_, buf.data(), static_cast<int>(buf.size()));
      if (n < 0) return failure("write", n);
      if (n == 0) return Error{ErrorCode::kIo, describe_, "the FTDI adapter accepted no bytes of a write"};
      done += static_cast<std::size_t>(n);
    }
    return ok();
  }

  Result<std::string> readSome(std::chrono::milliseconds timeout) override {
    if (gone_) return goneError();
    const auto deadline = Clock::now() + timeout;
    std::array<unsigned char, 4096> buf{};
    for (;;) {
      const int n = ftdi_read_data(ctx_, buf.data(), static_cast<int>(buf.size()));
      if (n < 0) return failure("read", n);
      if (n > 0) return std::string(reinterpret_cast<const char*>(buf.data()), static_cast<std::size_t>(n));
      if (Clock::now() >= deadline) return std::string{};
      // Each empty read already waited for a status-only packet (the latency timer); a short
      // pause keeps an emulated or very fast chip from turning this into a busy loop.
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  void drain() override {
    if (gone_) return;
    (void)ftdi_tcioflush(ctx_);
    std::array<unsigned char, 4096> buf{};
    for (int i = 0; i < 16; ++i) {
      if (ftdi_read_data(ctx_, buf.data(), static_cast<int>(buf.size())) <= 0) break;
    }
  }

  [[nodiscard]] std::string describe() const override { return describe_; }

private:
  Error goneError() const {
    return Error{ErrorCode::kDisconnected, describe_, "the FTDI adapter was unplugged (reopen the link)"};
  }
  /// libftdi returns libusb's code for bulk reads, but only -1 for a failed bulk write; a modem
  /// status poll (a control transfer) tells an unplugged adapter from a transient failure.
  Error failure(const char* what, int code) {
    std::string msg = std::string(what) + " failed: " + ftdi_get_error_string(ctx_) + " (" +
                      std::to_string(code) + ")";
    unsigned short status = 0;
    if (code == LIBUSB_ERROR_NO_DEVICE || ftdi_poll_modem_status(ctx_, &status) < 0) {
      gone_ = true;
      return Error{ErrorCode::kDisconnected, describe_, msg + "; the adapter no longer answers (unplugged?)"};
    }
    return Error{ErrorCode::kIo, describe_, msg};
  }

  ftdi_context* ctx_;
  std::string describe_;
  bool gone_ = false;
};

// ---------------------------------------------------------------------------------------------
// CDC-ACM through raw libusb

class CdcAcmLink final : public ByteLink {
public:
  CdcAcmLink(libusb_context* ctx, libusb_device_handle* h, int commIf, int dataIf, unsigned char epIn,
             unsigned char epOut, std::string describe)
      : ctx_(ctx), h_(h), commIf_(commIf), dataIf_(dataIf), epIn_(epIn), epOut_(epOut),
        describe_(std::move(describe)) {}
  ~CdcAcmLink() override {
    libusb_release_interface(h_, dataIf_);
    if (commIf_ >= 0) libusb_release_interface(h_, commIf_);
    libusb_close(h_);
    libusb_exit(ctx_);
  }
  CdcAcmLink(const CdcAcmLink&) = delete;
  CdcAcmLink& operator=(const CdcAcmLink&) = delete;

  Status write(std::string_view bytes) override {
    std::vector<unsigned char> buf(bytes.begin(), bytes.end());
    std::size_t done = 0;
    while (done < buf.size()) {
      int sent = 0;
      const int r = libusb_bulk_transfer(h_, epOut_, buf.data() + done, static_cast<int>(buf.size() - done), &sent,
                                         writeTimeoutMs_);
      if (sent > 0) done += static_cast<std::size_t>(sent);
      if (r == LIBUSB_ERROR_TIMEOUT && sent > 0) continue;
      if (r != 0) return failure("write", r);
    }
    return ok();
  }

  Result<std::string> readSome(std::chrono::milliseconds timeout) override {
    std::array<unsigned char, 4096> buf{};  // a multiple of every bulk packet size: no overflow
    int got = 0;
    const int r = libusb_bulk_transfer(h_, epIn_, buf.data(), static_cast<int>(buf.size()), &got, clampTimeout(timeout));
    if (r != 0 && r != LIBUSB_ERROR_TIMEOUT) return failure("read", r);
    return std::string(reinterpret_cast<const char*>(buf.data()), static_cast<std::size_t>(got));
  }

  void drain() override {
    std::array<unsigned char, 4096> buf{};
    for (int i = 0; i < 16; ++i) {
      int got = 0;
      if (libusb_bulk_transfer(h_, epIn_, buf.data(), static_cast<int>(buf.size()), &got, 5) != 0 || got == 0) break;
    }
  }

  [[nodiscard]] std::string describe() const override { return describe_; }
  void setWriteTimeout(int ms) { writeTimeoutMs_ = ms; }

private:
  Error failure(const char* what, int r) const {
    const std::string msg = std::string("bulk ") + what + " failed: " + libusb_strerror(r);
    if (r == LIBUSB_ERROR_NO_DEVICE || r == LIBUSB_ERROR_PIPE)
      return Error{ErrorCode::kDisconnected, describe_, msg + " (unplugged?)"};
    return Error{ErrorCode::kIo, describe_, msg};
  }

  libusb_context* ctx_;
  libusb_device_handle* h_;
  int commIf_;
  int dataIf_;
  unsigned char epIn_;
  unsigned char epOut_;
  std::string describe_;
  int writeTimeoutMs_ = 500;
};

}  // namespace

Result<std::unique_ptr<ByteLink>> openFtdiLink(const UsbLinkOptions& o) {
  const std::string d = describeOf(o);
  ftdi_context* ctx = ftdi_new();
  if (ctx == nullptr) return Error{ErrorCode::kIo, d, "ftdi_new failed (libusb could not be initialised)"};
  auto fail = [&](ErrorCode code, const std::string& what) -> Error {
    Error e{code, d, what + ": " + ftdi_get_error_string(ctx)};
    ftdi_usb_close(ctx);  // harmless if not open
    ftdi_free(ctx);
    return e;
  };
  if (ftdi_set_interface(ctx, INTERFACE_A) < 0) return fail(ErrorCode::kIo, "selecting interface A failed");
  const int r = ftdi_usb_open_desc_index(ctx, o.vendorId, o.productId, nullptr,
                                         o.serial.empty() ? nullptr : o.serial.c_str(), 0);
  if (r == -3)
    return fail(ErrorCode::kDisconnected, "no FTDI device " + deviceWords(o) + " on the USB bus (plugged in? lsusb)");
  if (r == -8)
    return fail(ErrorCode::kIo, "cannot open " + deviceWords(o) +
                                    " (permissions: the udev rule deploy/udev/60-brrdf.rules gives FTDI adapters to group plugdev; is the user in it?)");
  if (r == -5)
    return fail(ErrorCode::kIo, "cannot claim " + deviceWords(o) + " (another program holds it?)");
  if (r < 0) return fail(ErrorCode::kIo, "opening " + deviceWords(o) + " failed (" + std::to_string(r) + ")");

  if (ftdi_set_baudrate(ctx, o.baud) < 0)
    return fail(ErrorCode::kIo, "setting " + std::to_string(o.baud) + " baud failed");
  if (ftdi_set_line_property(ctx, BITS_8, STOP_BIT_1, NONE) < 0) return fail(ErrorCode::kIo, "setting 8N1 failed");
  if (ftdi_setflowctrl(ctx, SIO_DISABLE_FLOW_CTRL) < 0) return fail(ErrorCode::kIo, "disabling flow control failed");
  const int latency = o.latencyMs < 1 ? 1 : (o.latencyMs > 255 ? 255 : o.latencyMs);
  if (ftdi_set_latency_timer(ctx, static_cast<unsigned char>(latency)) < 0)
    return fail(ErrorCode::kIo, "setting the latency timer failed");
  if (ftdi_tcioflush(ctx) < 0) return fail(ErrorCode::kIo, "flushing the adapter's buffers failed");
  ctx->usb_read_timeout = clampTimeout(o.usbTimeout);
  ctx->usb_write_timeout = clampTimeout(o.usbTimeout);
  return std::unique_ptr<ByteLink>(std::make_unique<FtdiLink>(ctx, d));
}

Result<std::unique_ptr<ByteLink>> openCdcAcmLink(const UsbLinkOptions& o) {
  const std::string d = describeOf(o);
  libusb_context* ctx = nullptr;
  if (const int r = libusb_init(&ctx); r != 0)
    return Error{ErrorCode::kIo, d, std::string("libusb_init failed: ") + libusb_strerror(r)};
  libusb_device_handle* h = nullptr;
  auto fail = [&](ErrorCode code, const std::string& what) -> Error {
    if (h != nullptr) libusb_close(h);
    libusb_exit(ctx);
    return Error{code, d, what};
  };

  // Find the device: VID/PID, then the serial string if one was asked for.
  libusb_device** list = nullptr;
  const ssize_t count = libusb_get_device_list(ctx, &list);
  if (count < 0) return fail(ErrorCode::kIo, std::string("listing USB devices failed: ") + libusb_strerror(static_cast<int>(count)));
  bool sawPermission = false;
  for (ssize_t i = 0; i < count && h == nullptr; ++i) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(list[i], &desc) != 0) continue;
    if (desc.idVendor != o.vendorId || desc.idProduct != o.productId) continue;
    libusb_device_handle* cand = nullptr;
    const int r = libusb_open(list[i], &cand);
    if (r == LIBUSB_ERROR_ACCESS) sawPermission = true;
    if (r != 0) continue;
    if (!o.serial.empty()) {
      std::array<unsigned char, 256> s{};
      const int n = desc.iSerialNumber == 0 ? -1
                    : libusb_get_string_descriptor_ascii(cand, desc.iSerialNumber, s.data(), static_cast<int>(s.size()));
      if (n < 0 || o.serial != std::string(reinterpret_cast<const char*>(s.data()), static_cast<std::size_t>(n))) {
        libusb_close(cand);
        continue;
      }
    }
    h = cand;
  }
  libusb_free_device_list(list, 1);
  if (h == nullptr) {
    if (sawPermission)
      return fail(ErrorCode::kIo, "cannot open " + deviceWords(o) + " (permissions: a udev rule giving the device to group plugdev, deploy/udev/60-brrdf.rules)");
    return fail(ErrorCode::kDisconnected, "no USB device " + deviceWords(o) + " on the bus (plugged in? lsusb)");
  }

  // The CDC data interface (class 0x0A, two bulk endpoints) and the communications interface
  // (class 0x02) that takes the class requests.
  libusb_config_descriptor* cfg = nullptr;
  if (const int r = libusb_get_active_config_descriptor(libusb_get_device(h), &cfg); r != 0)
    return fail(ErrorCode::kIo, std::string("reading the configuration descriptor failed: ") + libusb_strerror(r));
  int commIf = -1;
  int dataIf = -1;
  unsigned char epIn = 0;
  unsigned char epOut = 0;
  for (int i = 0; i < cfg->bNumInterfaces; ++i) {
    if (cfg->interface[i].num_altsetting < 1) continue;
    const libusb_interface_descriptor& alt = cfg->interface[i].altsetting[0];
    if (alt.bInterfaceClass == LIBUSB_CLASS_COMM && commIf < 0) commIf = alt.bInterfaceNumber;
    if (alt.bInterfaceClass == LIBUSB_CLASS_DATA && dataIf < 0) {
      unsigned char in = 0;
      unsigned char out = 0;
      for (int e = 0; e < alt.bNumEndpoints; ++e) {
        const libusb_endpoint_descriptor& ep = alt.endpoint[e];
        if ((ep.bmAttributes & LIBUSB_TRANSFER_TYPE_MASK) != LIBUSB_TRANSFER_TYPE_BULK) continue;
        if ((ep.bEndpointAddress & LIBUSB_ENDPOINT_IN) != 0) in = ep.bEndpointAddress;
        else out = ep.bEndpointAddress;
      }
      if (in != 0 && out != 0) {
        dataIf = alt.bInterfaceNumber;
        epIn = in;
        epOut = out;
      }
    }
  }
  libusb_free_config_descriptor(cfg);
  if (dataIf < 0)
    return fail(ErrorCode::kConfig, deviceWords(o) + " has no CDC data interface with bulk in/out endpoints "
                                                     "(not a CDC-ACM device; FTDI adapters are VID 0403)");

  libusb_set_auto_detach_kernel_driver(h, 1);  // cdc_acm may hold it; ignored where unsupported
  if (commIf >= 0) {
    if (const int r = libusb_claim_interface(h, commIf); r != 0)
      return fail(ErrorCode::kIo, "claiming the CDC communications interface failed: " + std::string(libusb_strerror(r)));
  }
  if (const int r = libusb_claim_interface(h, dataIf); r != 0) {
    if (commIf >= 0) libusb_release_interface(h, commIf);
    return fail(ErrorCode::kIo, "claiming the CDC data interface failed: " + std::string(libusb_strerror(r)) +
                                    " (another program holds it?)");
  }
  auto releaseAndFail = [&](const std::string& what) {
    libusb_release_interface(h, dataIf);
    if (commIf >= 0) libusb_release_interface(h, commIf);
    return fail(ErrorCode::kIo, what);
  };

  const int ifForRequests = commIf >= 0 ? commIf : dataIf;
  const auto baud = static_cast<std::uint32_t>(o.baud);
  std::array<unsigned char, 7> lineCoding{static_cast<unsigned char>(baud & 0xffU),
                                          static_cast<unsigned char>((baud >> 8U) & 0xffU),
                                          static_cast<unsigned char>((baud >> 16U) & 0xffU),
                                          static_cast<unsigned char>((baud >> 24U) & 0xffU),
                                          0 /* 1 stop bit */, 0 /* no parity */, 8 /* data bits */};
  // host→device, class request, to an interface
  constexpr std::uint8_t reqType = 0x21;
  const int tmo = clampTimeout(o.usbTimeout);
  if (const int r = libusb_control_transfer(h, reqType, 0x20 /* SET_LINE_CODING */, 0,
                                            static_cast<std::uint16_t>(ifForRequests), lineCoding.data(),
                                            static_cast<std::uint16_t>(lineCoding.size()), static_cast<unsigned>(tmo));
      r < 0)
    return releaseAndFail("SET_LINE_CODING (" + std::to_string(o.baud) + " 8N1) failed: " + libusb_strerror(r));
  if (const int r = libusb_control_transfer(h, reqType, 0x22 /* SET_CONTROL_LINE_STATE */, 0x0003 /* DTR|RTS */,
                                            static_cast<std::uint16_t>(ifForRequests), nullptr, 0,
                                            static_cast<unsigned>(tmo));
      r < 0)
    return releaseAndFail(std::string("SET_CONTROL_LINE_STATE failed: ") + libusb_strerror(r));

  auto link = std::make_unique<CdcAcmLink>(ctx, h, commIf, dataIf, epIn, epOut, d);
  link->setWriteTimeout(tmo);
  return std::unique_ptr<ByteLink>(std::move(link));
}

Result<std::unique_ptr<ByteLink>> openUsbLink(const DeviceUri& uri) {
  UsbLinkOptions o;
  o.vendorId = uri.vendorId;
  o.productId = uri.productId;
  o.serial = uri.serial();
  o.baud = uri.baud(9600);
  o.describe = uri.text;
  if (o.vendorId == 0x0403) return openFtdiLink(o);
  return openCdcAcmLink(o);
}

}  // namespace brrdf::hal
