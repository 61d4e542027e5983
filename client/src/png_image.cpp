// png_image.cpp — the report's raster helpers: RGB image, PNG writer, colour maps.
#include "png_image.hpp"

#include "brrdf/client/image_files.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <png.h>

namespace brrdf::client::detail {

RgbImage::RgbImage(int w, int h, Rgb fill) : width(w), height(h) {
  if (w <= 0 || h <= 0) throw std::runtime_error("image size must be positive");
  pixels.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  for (std::size_t i = 0; i < pixels.size(); i += 3) {
    pixels[i] = fill[0];
    pixels[i + 1] = fill[1];
    pixels[i + 2] = fill[2];
  }
}

void RgbImage::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 3;
  pixels[i] = c[0];
  pixels[i + 1] = c[1];
  pixels[i + 2] = c[2];
}

Rgb RgbImage::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 3;
  return {pixels[i], pixels[i + 1], pixels[i + 2]};
}

void RgbImage::fillRect(int x, int y, int w, int h, Rgb c) {
  const int x0 = std::max(x, 0), y0 = std::max(y, 0);
  const int x1 = std::min(x + w, width), y1 = std::min(y + h, height);
  for (int yy = y0; yy < y1; ++yy)
    for (int xx = x0; xx < x1; ++xx) set(xx, yy, c);
}

void RgbImage::strokeRect(int x, int y, int w, int h, Rgb c) {
  fillRect(x, y, w, 1, c);
  fillRect(x, y + h - 1, w, 1, c);
  fillRect(x, y, 1, h, c);
  fillRect(x + w - 1, y, 1, h, c);
}

void writePng(const std::filesystem::path& file, const RgbImage& image) {
  writePngRgb8(file, image.width, image.height, image.pixels);
}

namespace {

std::uint8_t toByte(double v) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

Rgb interpolate(const double (*table)[3], int n, double t) {
  t = std::clamp(t, 0.0, 1.0) * (n - 1);
  const int i = std::min(static_cast<int>(t), n - 2);
  const double f = t - i;
  Rgb out{};
  for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(c)] = toByte(table[i][c] + f * (table[i + 1][c] - table[i][c]));
  return out;
}

// viridis at t = 0, 0.125, …, 1
constexpr double kViridis[9][3] = {
    {0.267, 0.005, 0.329}, {0.283, 0.141, 0.458}, {0.254, 0.265, 0.530},
    {0.207, 0.372, 0.553}, {0.164, 0.471, 0.558}, {0.128, 0.567, 0.551},
    {0.135, 0.659, 0.518}, {0.478, 0.821, 0.318}, {0.993, 0.906, 0.144}};

}  // namespace

Rgb sequentialColour(double t) {
  if (!std::isfinite(t)) t = 0.0;
  return interpolate(kViridis, 9, t);
}

std::vector<double> distinct(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  std::vector<double> out;
  for (double x : v)
    if (out.empty() || x - out.back() > 1e-6) out.push_back(x);
  return out;
}

}  // namespace brrdf::client::detail

namespace brrdf::client {
namespace {

template <class Pixel>
void writeWith(const std::filesystem::path& file, int width, int height, const std::vector<Pixel>& pixels, int channels,
               png_uint_32 format) {
  if (width <= 0 || height <= 0 ||
      pixels.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * static_cast<std::size_t>(channels))
    throw std::runtime_error("cannot write " + file.string() + ": the image is empty or inconsistent");
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(width);
  png.height = static_cast<png_uint_32>(height);
  png.format = format;
  if (!png_image_write_to_file(&png, file.c_str(), 0, pixels.data(), 0, nullptr)) {
    const std::string message = png.message;
    png_image_free(&png);
    throw std::runtime_error("cannot write " + file.string() + ": " + message);
  }
}

}  // namespace

void writePngRgb8(const std::filesystem::path& file, int width, int height, const std::vector<std::uint8_t>& rgb) {
  writeWith(file, width, height, rgb, 3, PNG_FORMAT_RGB);
}

void writePngGray16(const std::filesystem::path& file, int width, int height, const std::vector<std::uint16_t>& grey) {
  writeWith(file, width, height, grey, 1, PNG_FORMAT_LINEAR_Y);
}

}  // namespace brrdf::client
