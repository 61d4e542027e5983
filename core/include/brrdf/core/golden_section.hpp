// golden_section.hpp — the minimum of a unimodal function on an interval by golden section: the
// one search the turntable-angle fit and the calibration's band-shape fit share.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace brrdf {

struct GoldenMinimum {
  double x = 0.0;      ///< the bracket's midpoint when the search stops
  double value = 0.0;  ///< the least value f took at the bracket's two interior points
};

/// Shrinks [lo, hi] by the golden ratio per step until it is no wider than `tolerance` or
/// `maxSteps` steps were taken, whichever comes first.
template <typename F>
GoldenMinimum goldenSectionMinimum(F&& f, double lo, double hi, double tolerance,
                                   int maxSteps = std::numeric_limits<int>::max()) {
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
  double fa = f(a), fb = f(b);
  for (int step = 0; hi - lo > tolerance && step < maxSteps; ++step) {
    if (fa < fb) {
      hi = b, b = a, fb = fa;
      a = hi - g * (hi - lo), fa = f(a);
    } else {
      lo = a, a = b, fa = fb;
      b = lo + g * (hi - lo), fb = f(b);
    }
  }
  return {0.5 * (lo + hi), std::min(fa, fb)};
}

}  // namespace brrdf
