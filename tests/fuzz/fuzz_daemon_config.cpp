// fuzz_daemon_config.cpp — brrdfd.toml and the [auth] token file on arbitrary text: a config,
// or a ConfigError saying what is wrong; nothing else escapes (brrdfd turns ConfigError into its
// exit message, anything else would be a crash at start or at SIGHUP).
#include <filesystem>

#include "brrdf/daemon/config.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto text = brrdf::fuzz::textOf(data, size);
  // Relative paths in the config resolve against a directory that does not exist, so most
  // named files (TLS, token file, rig config) are "cannot read" errors; a config may still name
  // an absolute or "~/" path, which is read as brrdfd would read it — with the fuzzer's rights.
  const std::filesystem::path file = "/nonexistent-brrdf-fuzz/brrdfd.toml";
  try {
    (void)brrdf::daemon::parseDaemonConfig(text, file);
  } catch (const brrdf::daemon::ConfigError& e) {
    const std::string_view message = e.what();
    brrdf::fuzz::require(!message.empty(), "a config error says what is wrong");
    // A file the config names and that cannot be read is named with its key and this config.
    if (message.find("named by") != std::string_view::npos)
      brrdf::fuzz::require(message.find(file.string()) != std::string_view::npos, "a named file's error names the config naming it");
  }
  try {
    const auto tokens = brrdf::daemon::parseTokenFile(text, "/nonexistent-brrdf-fuzz/tokens");
    for (const auto& token : tokens) brrdf::fuzz::require(!token.name.empty(), "every token has a name");
  } catch (const brrdf::daemon::ConfigError&) {
  }
  return 0;
}
