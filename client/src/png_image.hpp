// png_image.hpp — private to brrdf_client: an 8-bit RGB raster, a PNG writer (libpng's simplified
// API) and the colour maps the report's false-colour images use. No text is drawn into images:
// captions, axes and legends live in the HTML next to them.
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
/// Diverging map (blue → white → red) for t ∈ [−1, 1].
[[nodiscard]] Rgb divergingColour(double t);
/// Sorted distinct values (closer than 1e-6 count as one): the wavelength and angle axes of a
/// session's pairs and angles.
[[nodiscard]] std::vector<double> distinct(std::vector<double> v);
/// "#rrggbb".
[[nodiscard]] std::string cssColour(Rgb c);
/// A CSS linear-gradient (left → right) sampling a map at `stops` points over its domain.
[[nodiscard]] std::string cssGradient(bool diverging, int stops = 11);

}  // namespace brrdf::client::detail
