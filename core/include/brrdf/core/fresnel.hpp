// fresnel.hpp — the reflectance of a dielectric interface: what a clear coat reflects, and what
// it lets into the body below (1 − F), which the simulator renders and the turntable check
// models near the terminator.
#pragma once

namespace brrdf {

/// Unpolarised Fresnel reflectance of a dielectric interface (relative index n ≥ 1) for light
/// arriving from the outside at cosθ (exact formula; Walter et al. 2007 eq. 22).
[[nodiscard]] double fresnelDielectric(double cosTheta, double ior);

}  // namespace brrdf
