// strict_toml.hpp — the strict TOML reader behind every configuration and material file: the rig
// config (hal), brrdfd.toml (daemon), the simulator's rig config and its material files.
// Known keys only (anything else is refused, naming its full dotted path, with a "did you mean"
// when a known key is close), typed getters (finite numbers within [min, max], integers within a
// range, booleans, non-empty strings, tables, arrays of tables, [nm, value] rows ascending), and
// every refusal names the source file and the dotted key. Problems are thrown as Problem and
// turned into each reader's own error type (hal::Error, ConfigError, RigConfigError,
// MaterialError) at its boundary, so nothing else escapes a reader.
// Header-only (brrdf::hal_interfaces): the simulator's model builds without brrdf::hal's drivers.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <toml++/toml.h>

namespace brrdf::toml_reader {

/// What is wrong, and where. `key` is the full dotted path ("camera.exposure_us",
/// "led_wheel.leds[2].slot"); for a row of a spectrum, `row` is its index in the array `key`.
struct Problem {
  enum class Kind { kSyntax, kUnknownKey, kValue };
  Kind kind = Kind::kValue;
  std::string source;               ///< the file (or the name the text was given)
  std::string key;                  ///< "" for a syntax error
  std::optional<std::size_t> row;   ///< a spectrum row of `key`
  std::string reason;               ///< "must be a number", "is not a known key (a typo?)", …
  std::string value;                ///< what was given, where it helps: "-3", "[500, -0.1]"
  std::uint32_t line = 0;           ///< 1-based; 0 when unknown
  std::uint32_t column = 0;
  std::string suggestion;           ///< kUnknownKey: the nearest known key ("" if none is close)
  std::vector<std::string> known;   ///< kUnknownKey: the keys allowed there

  /// The key with its row: "spectral.source[3]".
  [[nodiscard]] std::string path() const { return row ? key + "[" + std::to_string(*row) + "]" : key; }
  /// "key: = value reason" — the value before the reason, a row after it — or, for a syntax error,
  /// "line L, column C: description".
  [[nodiscard]] std::string text() const {
    if (kind == Kind::kSyntax)
      return "line " + std::to_string(line) + ", column " + std::to_string(column) + ": " + reason;
    if (row) return key + ": " + reason + " (row " + std::to_string(*row) + ": " + value + ")";
    return key + ": " + (value.empty() ? "" : "= " + value + " ") + reason;
  }
};

/// "%.6g": 0.5, 1e+09, nan.
inline std::string formatNumber(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

/// Case-insensitive Levenshtein distance, for "did you mean".
inline std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) == std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (same ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

/// A number node's value (an integer converts); call only when is_number().
inline double numberOf(const toml::node& n) {
  if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
  return n.as_floating_point()->get();
}

template <typename T>
constexpr long long lowestOf() {
  return static_cast<long long>(std::numeric_limits<T>::min());
}
template <typename T>
constexpr long long highestOf() {
  return static_cast<unsigned long long>(std::numeric_limits<T>::max()) > static_cast<unsigned long long>(std::numeric_limits<long long>::max())
             ? std::numeric_limits<long long>::max()
             : static_cast<long long>(std::numeric_limits<T>::max());
}

/// toml++ builds (and frees) nested tables recursively: "a.a.a…" a hundred thousand levels deep
/// overflows the stack. No configuration needs more than a few levels; deeper is refused.
constexpr std::size_t kMaxDepth = 128;

namespace detail {

inline bool bareKeyChar(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
}

/// The line where keys, tables and arrays nest deeper than kMaxDepth, if any. An over-estimate
/// (a float's '.' counts as a level): every dot of a dotted key or header, every open '[' and '{',
/// strings and comments skipped.
inline std::optional<std::uint32_t> tooDeep(std::string_view text) {
  std::vector<std::size_t> open;  // the depth inside each open bracket
  std::size_t dots = 0;
  std::uint32_t line = 1;
  const auto base = [&] { return open.empty() ? std::size_t{0} : open.back(); };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      dots = 0;
    } else if (c == '#') {
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
    } else if (c == '"' || c == '\'') {
      const bool basic = c == '"';
      const bool multi = text.substr(i, 3) == (basic ? std::string_view("\"\"\"") : std::string_view("'''"));
      i += multi ? 3 : 1;
      for (; i < text.size(); ++i) {
        if (text[i] == '\n') {
          if (!multi) break;  // unterminated: toml++ refuses it
          ++line;
        } else if (basic && text[i] == '\\') {
          if (i + 1 < text.size() && text[i + 1] == '\n') ++line;
          ++i;
        } else if (text[i] == c && (!multi || text.substr(i, 3) == std::string(3, c))) {
          if (multi) {
            i += 2;
            while (i + 1 < text.size() && text[i + 1] == c) ++i;  // up to two quotes end the content
          }
          break;
        }
      }
      if (i < text.size() && text[i] == '\n') --i;  // count it above
    } else if (c == '.') {
      if (base() + ++dots > kMaxDepth) return line;
    } else if (c == '[' || c == '{') {
      open.push_back(base() + dots + 1);
      dots = 0;
      if (open.back() > kMaxDepth) return line;
    } else if (c == ']' || c == '}') {
      if (!open.empty()) open.pop_back();
      dots = 0;
    } else if (c == ',') {
      dots = 0;
    }
  }
  return std::nullopt;
}

}  // namespace detail

/// Parses `text`; a syntax error (or nesting deeper than kMaxDepth) is a Problem of kind kSyntax.
inline toml::table parse(std::string_view text, const std::string& source) {
  if (const auto line = detail::tooDeep(text))
    throw Problem{Problem::Kind::kSyntax, source, {}, {}, "keys, tables or arrays nested more than " + std::to_string(kMaxDepth) + " levels deep",
                  {}, *line, 1, {}, {}};
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw Problem{Problem::Kind::kSyntax, source, {}, {}, std::string(e.description()), {}, e.source().begin.line,
                  e.source().begin.column, {}, {}};
  }
}

/// One [nm, value] row of a spectrum.
struct Row {
  double nm;
  double value;
};

/// What the values of a spectrum must be: within [min, max]; `what` names them in messages
/// ("a reflectance"; "" says "value V at L nm").
struct RowRule {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  std::string what;
  std::size_t minRows = 2;
};

inline constexpr double kAny = std::numeric_limits<double>::infinity();

/// One TOML table of one source, remembering which keys were read so that leftovers (typos) are
/// refused. A table that is absent reads as empty: every key is absent.
class Table {
public:
  enum class Need { kOptional, kRequired };

  Table(const toml::table* table, std::string path, std::string source)
      : table_(table), path_(std::move(path)), source_(std::move(source)) {}
  /// The document's root.
  Table(const toml::table& root, std::string source) : Table(&root, "", std::move(source)) {}

  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const toml::table* raw() const { return table_; }
  [[nodiscard]] bool has(std::string_view key) const { return table_ && table_->get(key); }
  /// The dotted path of `key` here.
  [[nodiscard]] std::string qualified(std::string_view key) const {
    return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
  }

  /// Marks `key` known and returns its node (nullptr if absent; "missing (required)" if needed).
  const toml::node* node(std::string_view key, Need need = Need::kOptional) {
    used_.insert(std::string(key));
    const toml::node* n = table_ ? table_->get(key) : nullptr;
    if (!n && need == Need::kRequired) fail(key, "missing (required)", {}, table_);
    return n;
  }

  /// A finite number (an integer is one too) within [min, max]; false if absent.
  bool number(std::string_view key, double& into, double min = -kAny, double max = kAny, Need need = Need::kOptional) {
    const toml::node* n = node(key, need);
    if (!n) return false;
    into = numberAt(*n, qualified(key), min, max);
    return true;
  }
  /// An integer within [min, max] (clamped to what T holds); false if absent.
  template <typename T>
  bool integer(std::string_view key, T& into, long long min = lowestOf<T>(), long long max = highestOf<T>()) {
    static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>);
    min = std::max(min, lowestOf<T>());
    max = std::min(max, highestOf<T>());
    const toml::node* n = node(key);
    if (!n) return false;
    if (!n->is_integer()) fail(key, "must be an integer", {}, n);
    const long long v = **n->as_integer();
    if (v < min || v > max)
      fail(key, "must lie in [" + std::to_string(min) + ", " + std::to_string(max) + "]", std::to_string(v), n);
    into = static_cast<T>(v);
    return true;
  }
  /// true or false; false if absent.
  bool boolean(std::string_view key, bool& into) {
    const toml::node* n = node(key);
    if (!n) return false;
    if (!n->is_boolean()) fail(key, "must be true or false", {}, n);
    into = **n->as_boolean();
    return true;
  }
  enum class Empty { kRefused, kAllowed };
  /// A string, not empty unless allowed; false if absent.
  bool string(std::string_view key, std::string& into, Empty empty = Empty::kRefused) {
    const toml::node* n = node(key);
    if (!n) return false;
    into = stringAt(*n, qualified(key));
    if (into.empty() && empty == Empty::kRefused) fail(key, "must not be empty", {}, n);
    return true;
  }
  /// A child table (an empty Table if absent).
  [[nodiscard]] Table child(std::string_view key, Need need = Need::kOptional) {
    const toml::node* n = node(key, need);
    if (n && !n->is_table()) fail(key, "must be a table", {}, n);
    return Table(n ? n->as_table() : nullptr, qualified(key), source_);
  }
  /// An array of tables ([[key]]), each named key[i].
  [[nodiscard]] std::vector<Table> tables(std::string_view key) {
    std::vector<Table> out;
    const toml::node* n = node(key);
    if (!n) return out;
    const toml::array* array = n->as_array();
    if (!array) fail(key, "must be an array of tables ([[" + qualified(key) + "]])", {}, n);
    for (std::size_t i = 0; i < array->size(); ++i) {
      const std::string at = qualified(key) + "[" + std::to_string(i) + "]";
      const toml::table* t = (*array)[i].as_table();
      if (!t) failAt(at, "must be a table ([[" + qualified(key) + "]])", {}, &(*array)[i]);
      out.emplace_back(t, at, source_);
    }
    return out;
  }
  /// [[nm, value], …]: finite, nm strictly ascending, values as `rule` says; nullopt if absent.
  std::optional<std::vector<Row>> rows(std::string_view key, const RowRule& rule) {
    const toml::node* n = node(key);
    if (!n) return std::nullopt;
    return rowsAt(*n, qualified(key), rule);
  }

  /// Refuses any key that no getter asked for.
  void refuseUnknownKeys() const { refuseOutside({used_.begin(), used_.end()}); }
  /// Refuses any key outside `allowed` now, before anything is read (and marks them known).
  void allowOnly(std::initializer_list<std::string_view> allowed) {
    std::vector<std::string> known;
    for (const std::string_view k : allowed) known.emplace_back(k), used_.emplace(k);
    refuseOutside(known);
  }

  [[noreturn]] void fail(std::string_view key, std::string reason, std::string value = {}, const toml::node* at = nullptr) const {
    failAt(qualified(key), std::move(reason), std::move(value), at ? at : (table_ ? table_->get(key) : nullptr));
  }
  /// A problem at a full dotted path.
  [[noreturn]] void failAt(std::string path, std::string reason, std::string value = {}, const toml::node* at = nullptr,
                           std::optional<std::size_t> row = std::nullopt) const {
    Problem p;
    p.source = source_;
    p.key = std::move(path);
    p.row = row;
    p.reason = std::move(reason);
    p.value = std::move(value);
    if (at) p.line = at->source().begin.line, p.column = at->source().begin.column;
    throw p;
  }

  // ---- values at a node (the forms a reader interprets itself, e.g. a material's spectra) ----

  [[nodiscard]] double numberAt(const toml::node& n, const std::string& path, double min = -kAny, double max = kAny) const {
    if (!n.is_number()) failAt(path, "must be a number", {}, &n);
    const double v = numberOf(n);
    if (!std::isfinite(v)) failAt(path, "must be finite", formatNumber(v), &n);
    if (v < min || v > max) failAt(path, "must lie in [" + formatNumber(min) + ", " + formatNumber(max) + "]", formatNumber(v), &n);
    return v;
  }
  [[nodiscard]] std::string stringAt(const toml::node& n, const std::string& path) const {
    if (!n.is_string()) failAt(path, "must be a string", {}, &n);
    return **n.as_string();
  }
  [[nodiscard]] std::vector<Row> rowsAt(const toml::node& n, const std::string& path, const RowRule& rule) const {
    const toml::array* array = n.as_array();
    const std::string atLeast = "must be an array of at least " + std::string(rule.minRows == 2 ? "two" : std::to_string(rule.minRows)) +
                                " [nm, value] rows";
    if (!array) failAt(path, atLeast, {}, &n);
    std::vector<Row> out;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const toml::node& r = (*array)[i];
      const toml::array* pair = r.as_array();
      if (!pair || pair->size() != 2 || !(*pair)[0].is_number() || !(*pair)[1].is_number())
        failAt(path, "each row must be [wavelength in nm, value]", {}, &r, i);
      const Row row{numberOf((*pair)[0]), numberOf((*pair)[1])};
      const std::string shown = "[" + formatNumber(row.nm) + ", " + formatNumber(row.value) + "]";
      if (!std::isfinite(row.nm) || !std::isfinite(row.value)) failAt(path, "must be finite", shown, &r, i);
      if (!out.empty() && !(row.nm > out.back().nm))
        failAt(path,
               "wavelengths must ascend (strictly increasing): " + formatNumber(row.nm) + " nm after " + formatNumber(out.back().nm) +
                   " nm does not increase",
               shown, &r, i);
      if (!(row.value >= rule.min && row.value <= rule.max)) {
        const std::string what = rule.what.empty() ? "value " + formatNumber(row.value) + " at " + formatNumber(row.nm) + " nm" : rule.what;
        failAt(path,
               what + (std::isinf(rule.max) ? " must be ≥ " + formatNumber(rule.min)
                                            : " must lie in [" + formatNumber(rule.min) + ", " + formatNumber(rule.max) + "]"),
               shown, &r, i);
      }
      out.push_back(row);
    }
    if (out.size() < rule.minRows) failAt(path, atLeast, {}, &n);
    return out;
  }

private:
  void refuseOutside(const std::vector<std::string>& known) const {
    if (!table_) return;
    for (const auto& [k, n] : *table_) {
      const std::string key(k.str());
      if (std::find(known.begin(), known.end(), key) != known.end()) continue;
      Problem p;
      p.kind = Problem::Kind::kUnknownKey;
      p.source = source_;
      p.key = qualified(key);
      std::size_t best = 3;
      p.known = known;
      for (const std::string& candidate : known) {
        if (const std::size_t d = editDistance(key, candidate); d < best) best = d, p.suggestion = candidate;
      }
      p.reason = "is not a known key" + (p.suggestion.empty() ? std::string(" (a typo?)") : " (did you mean '" + p.suggestion + "'?)");
      p.line = n.source().begin.line, p.column = n.source().begin.column;
      throw p;
    }
  }

  const toml::table* table_;
  std::string path_;
  std::string source_;
  std::set<std::string> used_;
};

}  // namespace brrdf::toml_reader
