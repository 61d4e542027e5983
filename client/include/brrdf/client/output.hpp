// output.hpp — what brrdfctl prints: protobuf messages as JSON (proto field names, every
// field), small JSON objects, aligned tables, durations and byte counts for people, and the
// progress line of long work (pure functions: the tests check their text).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <google/protobuf/message.h>

namespace brrdf::client {

/// One line of JSON (no newline): proto field names, every field, enums by name.
[[nodiscard]] std::string toJson(const google::protobuf::Message& m);
/// A JSON string literal of `s` (quotes included).
[[nodiscard]] std::string jsonString(std::string_view s);
/// A JSON number; NaN and ±inf become null.
[[nodiscard]] std::string jsonNumber(double v);

/// Builds one JSON object, fields in the order added: {"a": 1, "b": "x"}.
class JsonObject {
public:
  JsonObject& raw(const std::string& key, const std::string& json);  ///< a value already JSON
  JsonObject& text(const std::string& key, const std::string& value);
  JsonObject& number(const std::string& key, double value);
  JsonObject& integer(const std::string& key, std::int64_t value);
  JsonObject& boolean(const std::string& key, bool value);
  [[nodiscard]] std::string str() const;

private:
  std::vector<std::pair<std::string, std::string>> fields_;
};

/// "2h03m", "4m41s", "12.3s", "350ms".
[[nodiscard]] std::string formatDuration(double seconds);
/// "519 MB", "1.2 GB", "850 kB" (SI, as disks are sold).
[[nodiscard]] std::string formatBytes(std::uint64_t bytes);
/// `v` with `digits` decimals ("%.*f").
[[nodiscard]] std::string formatFixed(double v, int digits);

/// Columns padded to their widest cell; the first row is the header.
[[nodiscard]] std::string formatTable(const std::vector<std::vector<std::string>>& rows);

/// "[#####.....]": `fraction` (clamped to [0, 1]) of `width` cells filled.
[[nodiscard]] std::string progressBar(double fraction, int width);

/// What one progress line shows.
struct ProgressView {
  std::uint64_t stepsDone = 0, stepsTotal = 0;
  double rigSpentS = 0;      ///< rig time spent so far
  double rigLeftS = 0;       ///< rig time still needed (the daemon's ETA)
  double wallSpentS = 0;     ///< this client's clock since it started following
  double wallLeftS = -1;     ///< extrapolated; < 0: not known yet
  int width = 24;            ///< the bar's cells
};
/// "[##########..............]  42%  21/46 steps  rig 2m10s of 4m41s, 2m31s left  wall 15.0s, ETA 18.0s"
[[nodiscard]] std::string progressLine(const ProgressView& v);

}  // namespace brrdf::client
