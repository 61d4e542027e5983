// fuzz_daemon_config.cpp — brrdfd.toml and the [auth] token file on arbitrary text: a config,
// or a ConfigError naming the file; nothing else escapes (brrdfd turns ConfigError into its
// exit message, anything else would be a crash at start or at SIGHUP).
#include <filesystem>

#include "brrdf/daemon/config.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto text = brrdf::fuzz::textOf(data, size);
  // Relative paths in the config resolve against a directory that holds nothing: a config
  // naming a TLS certificate or a token file gets "cannot read" (a ConfigError), never a read
  // of this machine's files.
  const std::filesystem::path file = "/nonexistent-brrdf-fuzz/brrdfd.toml";
  try {
    (void)brrdf::daemon::parseDaemonConfig(text, file);
  } catch (const brrdf::daemon::ConfigError& e) {
    brrdf::fuzz::require(std::string_view(e.what()).find("brrdfd.toml") != std::string_view::npos ||
                             std::string_view(e.what()).find("nonexistent-brrdf-fuzz") != std::string_view::npos,
                         "a config error names the file");
  }
  try {
    const auto tokens = brrdf::daemon::parseTokenFile(text, "/nonexistent-brrdf-fuzz/tokens");
    for (const auto& token : tokens) brrdf::fuzz::require(!token.name.empty(), "every token has a name");
  } catch (const brrdf::daemon::ConfigError&) {
  }
  return 0;
}
