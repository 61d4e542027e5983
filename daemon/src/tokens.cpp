// tokens.cpp — the token file on the rig PC: reloading it, and `brrdfd token create|revoke`.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openssl/rand.h>

#include <fstream>
#include <sstream>

#include "brrdf/daemon/config.hpp"
#include "brrdf/daemon/digest.hpp"

namespace brrdf::daemon {
namespace {

std::string readAll(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return {};
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The name a token line gives (2 or 3 words), or "" for a comment, a blank or a bare token.
std::string nameOfLine(const std::string& line) {
  std::istringstream split(line);
  std::vector<std::string> words;
  for (std::string w; split >> w;) words.push_back(w);
  if (words.size() < 2 || words.front().front() == '#') return {};
  return words.front();
}

/// Writes `text` to `file` through a temporary beside it (mode 0600) and a rename: a reader
/// (brrdfd on SIGHUP) sees the old file or the new one, never half of one.
void replaceFile(const std::filesystem::path& file, const std::string& text) {
  const std::filesystem::path temporary = file.string() + ".new";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) throw ConfigError(temporary.string() + ": cannot be written (" + std::strerror(errno) + ")");
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n <= 0) {
      ::close(fd);
      throw ConfigError(temporary.string() + ": write failed (" + std::strerror(errno) + ")");
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) throw ConfigError(temporary.string() + ": cannot be flushed to disk");
  std::error_code error;
  std::filesystem::rename(temporary, file, error);
  if (error) throw ConfigError(file.string() + ": cannot be replaced (" + error.message() + ")");
}

}  // namespace

std::vector<AuthToken> loadTokens(const std::filesystem::path& daemonConfigFile, std::filesystem::path& tokenFile) {
  const DaemonConfig c = loadDaemonConfig(daemonConfigFile);
  tokenFile = c.authTokenFile;
  return c.authTokens;
}

std::string createToken(const std::filesystem::path& file, const std::string& name, Role role) {
  if (name.empty() || name.size() > 64 || name.front() == '#' ||
      !std::all_of(name.begin(), name.end(), [](char ch) { return ch > 0x20 && ch < 0x7f; }))
    throw ConfigError("token name \"" + name + "\": 1…64 printable characters, no spaces, not starting with #");
  const std::string text = readAll(file);
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);)
    if (nameOfLine(line) == name) throw ConfigError(file.string() + ": already has a token named \"" + name + "\" (revoke it first)");
  unsigned char secret[32];
  if (RAND_bytes(secret, sizeof secret) != 1) throw ConfigError("no random bytes from OpenSSL for a token");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string token;
  for (unsigned char b : secret) token += kHex[b >> 4], token += kHex[b & 15];
  std::string next = text;
  if (!next.empty() && next.back() != '\n') next += '\n';
  next += name + " " + std::string(roleName(role)) + " sha256:" + sha256Hex(token) + "\n";
  (void)parseTokenFile(next, file);  // the file stays one brrdfd reads
  replaceFile(file, next);
  return token;
}

std::size_t revokeToken(const std::filesystem::path& file, const std::string& name) {
  const std::string text = readAll(file);
  std::istringstream lines(text);
  std::string kept;
  std::size_t removed = 0;
  for (std::string line; std::getline(lines, line);) {
    if (nameOfLine(line) == name) {
      ++removed;
      continue;
    }
    kept += line + "\n";
  }
  if (removed > 0) replaceFile(file, kept);
  return removed;
}

}  // namespace brrdf::daemon
