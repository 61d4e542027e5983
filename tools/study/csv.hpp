// csv.hpp — the study's CSV writer: one header, unquoted fields, flushed row by row (a long run
// that is stopped keeps every row it wrote).
#pragma once

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <stdexcept>
#include <string>

namespace brrdf::study {

struct Csv {
  std::ofstream out;
  Csv(const std::filesystem::path& path, const std::string& header) : out(path) {
    if (!out) throw std::runtime_error("cannot write " + path.string());
    if (!header.empty()) out << header << "\n";  // a part file of a split run has none
    out << std::setprecision(6);
  }
  // Fields are unquoted: a comma inside a string field becomes ';' so the columns stay put.
  static std::string field(std::string s) {
    std::replace(s.begin(), s.end(), ',', ';');
    return s;
  }
  template <typename T>
  static const T& field(const T& v) { return v; }
  template <typename... T>
  void row(const T&... fields) {
    std::size_t i = 0;
    ((out << (i++ ? "," : "") << field(fields)), ...);
    out << "\n";
    out.flush();
  }
};

}  // namespace brrdf::study
