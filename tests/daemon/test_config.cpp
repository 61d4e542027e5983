// test_config.cpp — brrdfd.toml's sections through the strict TOML reader: unknown keys with the
// nearest known one, NaN and infinity, integers out of range, booleans, syntax and deep nesting
// are ConfigErrors naming the file and the dotted key.
#include <catch2/catch.hpp>

#include <string>

#include "brrdf/daemon/config.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

namespace {

/// The ConfigError of `toml` as /etc/brrdf/brrdfd.toml ("" if it parses, which these never do:
/// the rig config it names does not exist).
std::string refusal(const std::string& toml) {
  try {
    (void)daemon::parseDaemonConfig(toml, "/nonexistent-brrdf-test/brrdfd.toml");
  } catch (const daemon::ConfigError& e) {
    return e.what();
  }
  return "";
}

const std::string kRig = "[rig]\nconfig = \"rig.toml\"\n";

}  // namespace

TEST_CASE("brrdfd.toml: the strict reader's refusals name the file and the dotted key", "[daemon][config]") {
  const std::string file = "/nonexistent-brrdf-test/brrdfd.toml";
  CHECK(refusal("[rig]\nconfg = \"rig.toml\"\n") == file + ": unknown key rig.confg (did you mean 'config'?)");
  CHECK(refusal(kRig + "[capture]\ncalibration_max_age_days = nan\n") == file + ": capture.calibration_max_age_days = nan must be finite");
  CHECK(refusal(kRig + "[limits]\nkeepalive_s = -inf\n") == file + ": limits.keepalive_s = -inf must be finite");
  CHECK(refusal(kRig + "[capture]\nretries = 9223372036854775807\n") ==
        file + ": capture.retries = 9223372036854775807 must lie in [0, 10]");
  CHECK(refusal(kRig + "[capture]\nauto_resume = 1\n") == file + ": capture.auto_resume must be true or false");
  CHECK(refusal(kRig + "[log]\nlevel = 3\n") == file + ": log.level must be a string");
  CHECK(refusal("storage = 1\n" + kRig) == file + ": storage must be a table");
  CHECK_THAT(refusal(kRig + "[rig.config]\n"), Contains(file + ":3:"));
  std::string deep;
  for (int i = 0; i < 200000; ++i) deep += "a.";
  CHECK(refusal(deep + "a = 1\n") == file + ":1:1: keys, tables or arrays nested more than 128 levels deep");
  // What the sections accept reaches the files they name.
  CHECK_THAT(refusal(kRig), Contains("cannot read the rig config named by rig.config in " + file));
}
