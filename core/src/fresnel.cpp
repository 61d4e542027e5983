// fresnel.cpp — the dielectric interface's reflectance.
#include "brrdf/core/fresnel.hpp"

#include <algorithm>
#include <cmath>

namespace brrdf {

double fresnelDielectric(double cosTheta, double ior) {
  const double c = std::clamp(std::abs(cosTheta), 0.0, 1.0);
  const double g2 = ior * ior - 1.0 + c * c;
  if (g2 <= 0.0) return 1.0;  // cannot happen for n ≥ 1 from outside; total reflection otherwise
  const double g = std::sqrt(g2);
  if (g + c <= 0.0) return 1.0;
  const double a = (g - c) / (g + c);
  const double b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0);
  return 0.5 * a * a * (1.0 + b * b);
}

}  // namespace brrdf
