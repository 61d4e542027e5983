// resume_checkpoint.cpp — the checkpoint file: a 32-byte header (magic, format, byte order,
// payload size, CRC-32 of the payload), then the payload; written to a temporary name, synced and
// renamed over the last one.
#include "brrdf/store/resume_checkpoint.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <chrono>
#include <cstring>

namespace brrdf::store {
namespace {

constexpr char kMagic[8] = {'B', 'R', 'R', 'D', 'F', 'C', 'K', 'P'};
constexpr std::uint32_t kFormat = 1;
constexpr std::uint32_t kByteOrderMark = 0x01020304;  // reads 0x04030201 on a host of the other order

struct Header {
  char magic[8];
  std::uint32_t format;
  std::uint32_t byteOrder;
  std::uint64_t payloadBytes;
  std::uint32_t crc;
  std::uint32_t reserved;
};
static_assert(sizeof(Header) == 32);

std::uint32_t crcOf(const std::uint8_t* data, std::size_t size) {
  uLong crc = crc32_z(0L, Z_NULL, 0);
  return static_cast<std::uint32_t>(crc32_z(crc, data, size));
}

std::string errnoText(const std::string& what, const std::filesystem::path& path) {
  return what + " " + path.string() + ": " + std::strerror(errno);
}

bool writeAll(int fd, const void* data, std::size_t size) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n, size -= static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

std::filesystem::path checkpointPathFor(const std::filesystem::path& sessionFile) {
  std::filesystem::path p = sessionFile;
  p += ".resume";
  return p;
}

CheckpointRead readCheckpoint(const std::filesystem::path& sessionFile) {
  const std::filesystem::path path = checkpointPathFor(sessionFile);
  CheckpointRead out;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno != ENOENT) out.why = errnoText("cannot open", path);
    return out;
  }
  struct stat st {};
  const bool statted = ::fstat(fd, &st) == 0;
  const auto size = statted ? static_cast<std::size_t>(st.st_size) : 0;
  void* map = size >= sizeof(Header) ? ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0) : MAP_FAILED;
  ::close(fd);
  if (map == MAP_FAILED) {
    out.why = size < sizeof(Header) ? path.string() + " is shorter than its header" : errnoText("cannot map", path);
    return out;
  }
  std::shared_ptr<const void> mapping(map, [size](const void* p) { ::munmap(const_cast<void*>(p), size); });
  Header h{};
  std::memcpy(&h, map, sizeof h);
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0) out.why = path.string() + " is not a brrdf checkpoint";
  else if (h.byteOrder != kByteOrderMark) out.why = path.string() + " was written on a machine of the other byte order";
  else if (h.format != kFormat)
    out.why = path.string() + " is of checkpoint format " + std::to_string(h.format) + ", this build reads " + std::to_string(kFormat);
  else if (size - sizeof h != h.payloadBytes)
    out.why = path.string() + " is " + std::to_string(size) + " bytes, its header says " + std::to_string(sizeof h + h.payloadBytes) +
              " (torn)";
  if (!out.why.empty()) return out;
  const std::span<const std::uint8_t> payload(static_cast<const std::uint8_t*>(map) + sizeof h, h.payloadBytes);
  if (crcOf(payload.data(), payload.size()) != h.crc) {
    out.why = path.string() + ": its checksum does not match (damaged)";
    return out;
  }
  out.mapping = std::move(mapping);
  out.payload = payload;
  return out;
}

std::string CheckpointWriter::writeNow(const std::filesystem::path& sessionFile, const std::vector<std::uint8_t>& payload) {
  const std::filesystem::path path = checkpointPathFor(sessionFile);
  std::filesystem::path temporary = path;
  temporary += ".tmp";
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.format = kFormat, h.byteOrder = kByteOrderMark, h.payloadBytes = payload.size();
  h.crc = crcOf(payload.data(), payload.size());
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return errnoText("cannot create", temporary);
  const bool ok = writeAll(fd, &h, sizeof h) && writeAll(fd, payload.data(), payload.size());
  std::string error = ok ? "" : errnoText("cannot write", temporary);
  if (ok && ::fsync(fd) != 0) error = errnoText("cannot sync", temporary);
  ::close(fd);
  if (error.empty() && std::rename(temporary.c_str(), path.c_str()) != 0) error = errnoText("cannot rename onto", path);
  if (!error.empty()) {
    ::unlink(temporary.c_str());
    return error;
  }
  // The rename itself is durable only once the directory is.
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  if (const int d = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); d >= 0) {
    (void)::fsync(d);
    ::close(d);
  }
  return "";
}

CheckpointWriter::CheckpointWriter(std::filesystem::path sessionFile) : sessionFile_(std::move(sessionFile)) {}

CheckpointWriter::~CheckpointWriter() {
  {
    std::unique_lock lock(mutex_);
    idle_.wait(lock, [this] { return !busy_ && !waiting_; });
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void CheckpointWriter::submit(std::vector<std::uint8_t> payload) {
  {
    std::lock_guard lock(mutex_);
    waiting_ = std::move(payload);
    if (!thread_.joinable()) thread_ = std::thread([this] { work(); });
  }
  wake_.notify_all();
}

void CheckpointWriter::wait() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [this] { return !busy_ && !waiting_; });
}

void CheckpointWriter::remove() {
  wait();
  std::error_code ec;
  std::filesystem::remove(checkpointPathFor(sessionFile_), ec);
}

std::string CheckpointWriter::lastError() const {
  std::lock_guard lock(mutex_);
  return lastError_;
}

double CheckpointWriter::lastWriteS() const {
  std::lock_guard lock(mutex_);
  return lastWriteS_;
}

std::uint64_t CheckpointWriter::written() const {
  std::lock_guard lock(mutex_);
  return written_;
}

void CheckpointWriter::work() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || waiting_; });
    if (!waiting_) return;  // stopping, nothing left
    std::vector<std::uint8_t> payload = std::move(*waiting_);
    waiting_.reset();
    busy_ = true;
    lock.unlock();
    const auto t0 = std::chrono::steady_clock::now();
    std::string error = writeNow(sessionFile_, payload);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    lock.lock();
    busy_ = false;
    lastError_ = std::move(error);
    lastWriteS_ = seconds;
    if (lastError_.empty()) ++written_;
    idle_.notify_all();
  }
}

}  // namespace brrdf::store
