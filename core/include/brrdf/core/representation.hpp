// representation.hpp — smaller models of a bispectral table, each rendered through the same
// equation (render.hpp), and the choice of the smallest one a scene can use.
//
// Every representation is linear in the table: K numbers per bin and, under an illuminant, a
// 3 × K matrix that turns them into XYZ. So each is rendered exactly as the full table is —
// the error a comparison shows is the model's, not a different renderer's.
//
//   bispectral   the 170 pairs per bin                                 K = 170
//   PCA n        a mean and n components over the pairs; n per bin     stored P(n+1) + nB
//   separable n  Σₖ sₖ(λi, λo) gₖ(ω), the table's rank-n SVD           stored n(P + B)
//   spectral     the diagonal, fluorescence folded in under an assumed illuminant S:
//                f'(λ, λ) = f(λ, λ) + Σ_{λi<λ} f(λi, λ) S(λi) / S(λ) — exact under S   K = 17
//   RGB×RGB      a 3 × 3 reradiation matrix per bin over the channels B (< 490 nm), G (< 580 nm),
//                R: M(co, ci) = Σ_{λo∈co, λi∈ci} f(λi, λo) S(λi) / Σ_{λi∈ci} S(λi); the light
//                leaving channel co keeps the illuminant's own shape within it (uniform where
//                the illuminant has none there)                         K = 9
//   RGB          the spectral one averaged per channel (weighted by S)  K = 3
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/render.hpp"
#include "brrdf/core/spectral.hpp"

namespace brrdf {

/// A table as the renderer takes it: each pair's mean per bin (AngularBinning(resolution)'s
/// order; empty: the pair holds nothing) and whether each bin holds data.
struct TableData {
  int resolution = 0;
  std::vector<std::vector<float>> means;
  std::vector<std::uint8_t> hasData;
};

enum class RepresentationKind : std::uint8_t { kBispectral, kPca, kSeparable, kSpectral, kRgbXRgb, kRgb };

/// One representation of a table: its channels per bin and what it costs to store.
struct Representation {
  RepresentationKind kind = RepresentationKind::kBispectral;
  std::size_t terms = 0;                      ///< n of PCA / separable, else 0
  std::vector<std::vector<float>> channels;   ///< K × bins (PCA and separable: expanded to the pairs)
  std::size_t bytes = 0;                      ///< its own storage as float32 (what a file of it holds)
  /// The residual energy of a PCA / separable model over the bins with data, Σ(f − f̃)² / Σ f².
  double residualEnergy = 0.0;
  /// PCA / separable, their compact form: f̃(pair, bin) = mean[pair] + Σₖ spectral(pair, k) ·
  /// angular(bin, k) (mean empty for separable); 0 at bins without data.
  Eigen::VectorXf mean;
  Eigen::MatrixXf spectral;  ///< pairs × n
  Eigen::MatrixXf angular;   ///< bins × n

  [[nodiscard]] std::string name() const;
  /// The 3 × K matrix that renders the channels under the illuminant `weights` was made for.
  [[nodiscard]] Eigen::Matrix3Xd xyzWeights(const PairSet& pairs, const PairWeights& weights) const;
};

/// What the renderer looks up for `representation` under `weights`' illuminant (nullptr: the
/// table itself): its channels with its 3 × K matrix, the table's bins with data.
[[nodiscard]] XyzTable xyzTableOf(const PairSet& pairs, const TableData& table, const Representation* representation,
                                  const PairWeights& weights);

[[nodiscard]] Representation bispectralRepresentation(const PairSet& pairs, const TableData& table);
/// Throws InvalidInput unless 1 ≤ n < pairs.
[[nodiscard]] Representation pcaRepresentation(const PairSet& pairs, const TableData& table, std::size_t n);
[[nodiscard]] Representation separableRepresentation(const PairSet& pairs, const TableData& table, std::size_t n);
/// `assumed`: the illuminant the fluorescence is folded in under (a spectral or RGB BRDF is
/// measured under some light; D65 is the usual). Throws InvalidInput when it has no power in
/// one of the pair set's bands the folding divides by.
[[nodiscard]] Representation spectralRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed);
[[nodiscard]] Representation rgbXrgbRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed);
[[nodiscard]] Representation rgbRepresentation(const PairSet& pairs, const TableData& table, const SampledSpectrum& assumed);

/// The channel (0 = B, 1 = G, 2 = R) of a band centre.
[[nodiscard]] int rgbChannelOf(double wavelengthNm);

// ---------------------------------------------------------------------------------------------
// The scene-driven choice

/// A scene: illuminant spectra, the lights (each names one of them), the image size. Area lights
/// light a sphere as distantLights() gives, and a still life (still_life.hpp) as points.
struct RenderScene {
  std::string name;
  std::vector<SampledSpectrum> illuminants;
  std::vector<DirectionalLight> lights;
  std::vector<AreaLight> areaLights;
  int sizePx = 128;
  /// `lights` and every area light's distantLights(): what a lone sphere at the origin sees.
  [[nodiscard]] std::vector<DirectionalLight> sphereLights() const;
};

/// The tolerance a representation must stay within against the full bispectral rendering.
struct DeltaETolerance {
  double mean = 1.0;
  double p99 = 3.0;
};

struct RepresentationScore {
  std::string name;
  std::size_t bytes = 0;
  double meanDeltaE = 0.0;   ///< CIEDE2000 over the lit sphere pixels
  double p99DeltaE = 0.0;
  double maxDeltaE = 0.0;
  bool withinTolerance = false;
};

/// Both renderings display-referred the same way: the full one's 99th percentile over the lit
/// pixels of the brightest linear-sRGB channel maps to 1 (displayExposure), and L*a*b* is taken
/// against the display's D65 white (what a viewer compares on an sRGB screen). ΔE00 per pixel,
/// lit sphere pixels only.
struct ImageDifference {
  double mean = 0.0, p99 = 0.0, max = 0.0;
  std::vector<float> perPixel;  ///< NaN off the sphere or unlit
};
[[nodiscard]] ImageDifference deltaE00(const SphereImage& reference, const SphereImage& test);
/// The exposure deltaE00 applies: 1 / the 99th percentile of the lit sphere pixels' brightest
/// linear-sRGB channel (1 when dark).
[[nodiscard]] double displayExposure(const SphereImage& image);

/// Renders `scene` with each candidate and with `full`, scores each against the full one, and
/// names the smallest within `tolerance` (the full one itself when none is). `renderings`, when
/// given, receives the images (full first, then the candidates in order).
struct RepresentationChoice {
  std::vector<RepresentationScore> scores;  ///< in the candidates' order
  std::size_t chosen = 0;                   ///< index into scores, or scores.size() for the full table
  std::string chosenName;
};
[[nodiscard]] RepresentationChoice chooseRepresentation(const PairSet& pairs, const TableData& table,
                                                        std::span<const Representation> candidates, const RenderScene& scene,
                                                        const DeltaETolerance& tolerance = {},
                                                        std::vector<SphereImage>* renderings = nullptr, const RowRunner& runRows = {});

}  // namespace brrdf
