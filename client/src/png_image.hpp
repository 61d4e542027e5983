// png_image.hpp — private to brrdf_client: an 8-bit RGB raster, a PNG writer (libpng's simplified
// API) and the sequential colour map of the comparison sheets' ΔE maps. The report's figures,
// with their axes and colour bars, are drawn by matplotlib instead (figure_set.hpp).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace brrdf::client::detail {

using Rgb = std::array<std::uint8_t, 3>;

/// Row-major 8-bit RGB, width × height.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< 3 bytes a pixel

  RgbImage() = default;
  RgbImage(int w, int h, Rgb fill = {0, 0, 0});
  void set(int x, int y, Rgb c);
  [[nodiscard]] Rgb at(int x, int y) const;
  /// Fills [x, x + w) × [y, y + h), clipped to the image.
  void fillRect(int x, int y, int w, int h, Rgb c);
  /// A 1-px outline of [x, x + w) × [y, y + h), clipped.
  void strokeRect(int x, int y, int w, int h, Rgb c);
};

/// Writes an 8-bit sRGB PNG; throws std::runtime_error naming the file on failure.
void writePng(const std::filesystem::path& file, const RgbImage& image);

/// Sequential map (an approximation of viridis: dark blue → green → yellow) for t ∈ [0, 1].
[[nodiscard]] Rgb sequentialColour(double t);
/// Sorted distinct values (closer than 1e-6 count as one): the wavelength and angle axes of a
/// session's pairs and angles.
[[nodiscard]] std::vector<double> distinct(std::vector<double> v);

}  // namespace brrdf::client::detail
