// output.cpp — JSON, tables, durations and the progress line.
#include "brrdf/client/output.hpp"

#include <algorithm>
#include <cmath>
#include <charconv>
#include <cstdio>

#include <google/protobuf/util/json_util.h>

namespace brrdf::client {

std::string toJson(const google::protobuf::Message& m) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  options.add_whitespace = false;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(m, &out, options);
  if (!status.ok()) return "{\"error\":" + jsonString(std::string(status.message())) + "}";
  return out;
}

std::string jsonString(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // the shortest text that reads back exactly
  return std::string(buf, r.ptr);
}

JsonObject& JsonObject::raw(const std::string& key, const std::string& json) {
  fields_.emplace_back(key, json);
  return *this;
}
JsonObject& JsonObject::text(const std::string& key, const std::string& value) { return raw(key, jsonString(value)); }
JsonObject& JsonObject::number(const std::string& key, double value) { return raw(key, jsonNumber(value)); }
JsonObject& JsonObject::integer(const std::string& key, std::int64_t value) { return raw(key, std::to_string(value)); }
JsonObject& JsonObject::boolean(const std::string& key, bool value) { return raw(key, value ? "true" : "false"); }

std::string JsonObject::str() const {
  std::string out = "{";
  for (std::size_t i = 0; i < fields_.size(); ++i) {
    if (i > 0) out += ",";
    out += jsonString(fields_[i].first) + ":" + fields_[i].second;
  }
  return out + "}";
}

std::string formatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  char buf[32];
  if (seconds < 1.0) std::snprintf(buf, sizeof buf, "%.0fms", seconds * 1000.0);
  else if (seconds < 60.0) std::snprintf(buf, sizeof buf, "%.1fs", seconds);
  else if (seconds < 3600.0) {
    const long s = std::lround(seconds);
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  } else {
    const long m = std::lround(seconds / 60.0);
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", m / 60, m % 60);
  }
  return buf;
}

std::string formatFixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string formatBytes(std::uint64_t bytes) {
  const double b = static_cast<double>(bytes);
  char buf[32];
  if (b < 1e3) std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
  else if (b < 1e6) std::snprintf(buf, sizeof buf, "%.0f kB", b / 1e3);
  else if (b < 1e9) std::snprintf(buf, sizeof buf, "%.0f MB", b / 1e6);
  else if (b < 1e12) std::snprintf(buf, sizeof buf, "%.1f GB", b / 1e9);
  else std::snprintf(buf, sizeof buf, "%.2f TB", b / 1e12);
  return buf;
}

namespace {
/// Terminal columns a UTF-8 string takes (one per code point: the table has no wide glyphs).
std::size_t columns(const std::string& s) {
  return static_cast<std::size_t>(std::count_if(s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}
}  // namespace

std::string formatTable(const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> widths;
  for (const auto& row : rows)
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (widths.size() <= c) widths.push_back(0);
      widths[c] = std::max(widths[c], columns(row[c]));
    }
  std::string out;
  for (const auto& row : rows) {
    std::string line;
    for (std::size_t c = 0; c < row.size(); ++c) {
      line += row[c];
      if (c + 1 < row.size()) line += std::string(widths[c] - columns(row[c]) + 2, ' ');
    }
    out += line + "\n";
  }
  return out;
}

std::string progressBar(double fraction, int width) {
  const int filled = static_cast<int>(std::lround(std::clamp(fraction, 0.0, 1.0) * width));
  return "[" + std::string(static_cast<std::size_t>(filled), '#') + std::string(static_cast<std::size_t>(width - filled), '.') + "]";
}

std::string progressLine(const ProgressView& v) {
  const double total = v.rigSpentS + v.rigLeftS;
  double fraction = total > 0 ? v.rigSpentS / total : 0.0;
  if (v.stepsTotal > 0 && v.stepsDone >= v.stepsTotal) fraction = 1.0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  const std::string bar = progressBar(fraction, v.width);
  char pct[16];
  std::snprintf(pct, sizeof pct, "%4.0f%%", fraction * 100.0);
  std::string line = bar + " " + pct + "  " + std::to_string(v.stepsDone) + "/" + std::to_string(v.stepsTotal) +
                     " steps  rig " + formatDuration(v.rigSpentS) + " of " + formatDuration(total) + ", " +
                     formatDuration(v.rigLeftS) + " left  wall " + formatDuration(v.wallSpentS) + ", ETA " +
                     (v.wallLeftS < 0 ? std::string("?") : formatDuration(v.wallLeftS));
  return line;
}

}  // namespace brrdf::client
