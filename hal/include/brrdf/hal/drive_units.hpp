// drive_units.hpp — degrees as the Modbus turntable drive takes them (0.01° units, 32-bit
// registers). Header-only: the Modbus driver and the simulator's in-process turntable (which
// must convert exactly as the driver does) share it.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

namespace brrdf::hal {

/// Degrees (or °/s, °/s²) → the drive's 0.01° units; nullopt when not finite or beyond 32 bits.
[[nodiscard]] inline std::optional<std::int32_t> toCenti(double deg) {
  if (!std::isfinite(deg)) return std::nullopt;
  const double c = std::round(deg * 100.0);
  if (c < static_cast<double>(std::numeric_limits<std::int32_t>::min()) ||
      c > static_cast<double>(std::numeric_limits<std::int32_t>::max()))
    return std::nullopt;
  return static_cast<std::int32_t>(c);
}

}  // namespace brrdf::hal
