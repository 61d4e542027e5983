// error.hpp — the one error type of brrdf::core: bad input named in the message.
#pragma once

#include <stdexcept>
#include <string>

namespace brrdf {

/// Thrown by core when a caller hands it input that violates a documented precondition
/// (mismatched frame sizes, a zero exposure, an unsorted grid …). The message names the
/// argument, the offending value and what was expected. Core never throws for numerical
/// outcomes: a singular fit or an empty bin is a result (std::optional, a status), not an error.
class InvalidInput : public std::invalid_argument {
public:
  using std::invalid_argument::invalid_argument;
};

/// A value as an InvalidInput message names it: std::to_string without its trailing zeros
/// ("0.25", "100", "-5").
[[nodiscard]] inline std::string formatNumber(double v) {
  std::string s = std::to_string(v);
  if (s.find('.') != std::string::npos) {
    s.erase(s.find_last_not_of('0') + 1);
    if (!s.empty() && s.back() == '.') s.pop_back();
  }
  return s;
}

}  // namespace brrdf
