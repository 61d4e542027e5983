// render.cpp — `brrdfctl render FILE -o PNG`: a sphere rendered from a session file's table
// under one light, on core's renderer (core/render.hpp, docs/render.md): the bispectral rendering
// equation on the session's pairs, multilinear lookup in the table, bins without data left out
// and the pixels that found none near marked (a magenta checker), one exposure (the 99th
// percentile of the brightest linear-sRGB channel to 1), 8-bit sRGB.
//
// The light sits at the turntable angle β from the camera (the rig's frame). A table that is not
// calibrated is used as it stands (docs/file-format.md /table/mean: f up to a per-pair scale): its
// colours are those of the raw per-pair signal.
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "brrdf/client/report.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/colour.hpp"
#include "brrdf/core/render.hpp"
#include "png_image.hpp"

namespace brrdf::client {
namespace {

const char* illuminantName(Illuminant illuminant) {
  switch (illuminant) {
    case Illuminant::kD65:
      return "d65";
    case Illuminant::kA:
      return "a";
    case Illuminant::kE:
      break;
  }
  return "e";
}

}  // namespace

RenderResult renderSphere(const std::filesystem::path& sessionFile, const std::filesystem::path& png,
                          const RenderOptions& options) {
  if (options.sizePx < 8 || options.sizePx > 8192)
    throw std::runtime_error("render size " + std::to_string(options.sizePx) +
                             " px: must lie in 8…8192");
  if (!std::isfinite(options.betaDeg) || std::abs(options.betaDeg) >= 180.0)
    throw std::runtime_error("render angle β = " + std::to_string(options.betaDeg) +
                             "°: must lie strictly between −180° and 180°");
  const SessionTable st = sessionTable(sessionFile, options.includeFilled);
  const double betaDeg = options.betaDeg == 0.0 ? middleAngleDeg(st) : options.betaDeg;
  const SampledSpectrum illuminant = illuminantByName(illuminantName(options.illuminant));
  const SphereImage image = rigSphere(st, illuminant, betaDeg, options.sizePx);
  writeSpherePng(image, displayExposure(image), png);
  if (!options.exr.empty()) {
    if (options.exrSpectral) {
      const std::vector<DirectionalLight> light{rigLight(betaDeg)};
      const SpectralPlanes planes = renderSpectralPlanes(st.pairs, st.table, illuminant, light, options.sizePx);
      writeSphereExr(image, options.exr, &planes);
    } else {
      writeSphereExr(image, options.exr);
    }
  }
  return RenderResult{png, options.sizePx, options.sizePx};
}

}  // namespace brrdf::client
