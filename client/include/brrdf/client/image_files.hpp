// image_files.hpp — the one PNG writer (libpng's simplified API) of the report, the renderings,
// brrdfctl's frame downloads and the demo.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

namespace brrdf::client {

/// 8-bit sRGB, row-major, 3 bytes a pixel. Throws std::runtime_error naming the file (and why:
/// an inconsistent size, or libpng's message) on failure.
void writePngRgb8(const std::filesystem::path& file, int width, int height, const std::vector<std::uint8_t>& rgb);
/// 16-bit grey (linear), row-major: the camera's Mono16 frames.
void writePngGray16(const std::filesystem::path& file, int width, int height, const std::vector<std::uint16_t>& grey);

}  // namespace brrdf::client
