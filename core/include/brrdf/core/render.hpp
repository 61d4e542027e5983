// render.hpp — rendering maths for a bispectral table (no I/O): illuminant spectra, the
// bispectral rendering equation on a table's wavelength pairs, multilinear lookup in the
// (θh, θd, φd) table, and a sphere image under directional lights or an environment.
//
// The rendering equation (Hullin et al. 2010, Eq. 1) on the table's box bands of width Δ:
//     L(λo band) = cosθi · Σ_λi f(λi, λo; ωi, ωo) · E(λi band)
// with E(band) = ∫ over the band of the illuminant's spectral irradiance, and f in the table's
// units (docs/calibration.md "Units": diagonal sr⁻¹, fluorescent entries sr⁻¹ per band, both
// relative to an ideal white) — so one sum serves reflection and reradiation alike. The
// radiance of each emission band is turned into XYZ by the band's mean colour-matching
// functions. Every step is linear in f, so a table is first projected onto XYZ under each
// illuminant (3 numbers per bin, PairWeights and XyzTable) and only those are interpolated:
// exact, and 57× fewer lookups than interpolating 170 pairs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"

namespace brrdf {

// ---------------------------------------------------------------------------------------------
// Illuminants: relative spectral power (any scale: renderings are referred to the white
// diffuser under the same light, or exposed by the caller). 1 nm samples over 300–830 nm unless
// a table says otherwise.

/// CIE standard illuminant A (incandescent, 2856 K): Planck's law at 2856 K, 100 at 560 nm. The CIE
/// defines A with c₂ = 1.435·10⁻² m·K, today's c₂ is 1.438777·10⁻²: the shapes differ by < 0.5 %
/// over 380–780 nm.
[[nodiscard]] SampledSpectrum cieIlluminantA();
/// CIE illuminant F11 (narrow-band three-phosphor fluorescent lamp, 4000 K), 380–780 nm at 5 nm as
/// tabulated in CIE 15:2004 Table T.6.
[[nodiscard]] SampledSpectrum cieIlluminantF11();
/// A black body at `kelvin`, 100 at 560 nm. Throws InvalidInput unless 100 K ≤ kelvin ≤ 10⁶ K.
[[nodiscard]] SampledSpectrum blackbodyIlluminant(double kelvin);
/// A narrow-band LED: a Gaussian of peak `peakNm` and full width at half maximum `fwhmNm`, 1 at
/// the peak. Throws InvalidInput unless 250 ≤ peak ≤ 1000 nm and 1 ≤ FWHM ≤ 200 nm.
[[nodiscard]] SampledSpectrum ledIlluminant(double peakNm, double fwhmNm);
/// A phosphor-converted white LED (neutral white, ≈ 4500 K): a blue InGaN pump at 450 nm (FWHM
/// 20 nm) and a broad YAG:Ce phosphor band at 560 nm (FWHM 120 nm) of 3.2× the pump's peak.
[[nodiscard]] SampledSpectrum whiteLedIlluminant();
/// A UV-A "black light" (365 nm LED behind a visible-blocking filter): a Gaussian at 365 nm with
/// FWHM 12 nm. Only its tail above 370 nm falls into the table's first excitation band (380 nm):
/// PairWeights::capturedFraction says how much of it a table can render.
[[nodiscard]] SampledSpectrum uvaBlackLight();
/// Σ wₖ sₖ at 1 nm over the union of the parts' ranges. Throws InvalidInput for no part, a
/// negative or non-finite weight.
[[nodiscard]] SampledSpectrum mixIlluminants(std::span<const std::pair<double, SampledSpectrum>> parts);

// ---------------------------------------------------------------------------------------------
// The rendering equation on a pair set

/// How a table's pairs turn into XYZ under one illuminant, at cosθi = 1:
/// XYZ = Σ_p xyz.col(p) · f_p, xyz.col(p) = E(band of λi(p)) · mean cmf over the band of λo(p) · balance.
struct PairWeights {
  Eigen::Matrix3Xd xyz;
  /// The parts xyz is made of, for representations that combine bands otherwise (representation.hpp):
  /// E per excitation-grid band, and per emission-grid band its mean colour-matching functions
  /// with the balance and whiteScale applied — xyz.col(p) = excitation[i(p)] · emission.col(o(p)).
  Eigen::VectorXd excitation;
  Eigen::Matrix3Xd emission;
  /// The perfect white diffuser (f = 1/π on the diagonal, 0 off it) at normal incidence, as these
  /// weights render it: with a defined balance, the illuminant's exact white point over the
  /// observer's range, Y = ∫ E ȳ / ∫ E ȳ = 1 scaled by `whiteScale`.
  Eigen::Vector3d whiteXyz = Eigen::Vector3d::Zero();
  /// Per channel, the exact white (∫ E x̄ dλ over 360–830 nm) over the bands' sum: the bands
  /// sample the observer coarsely, and this keeps a grey material grey on any grid. 1 where
  /// either is 0 (a light the bands hardly see: UV-A) or the two differ by more than 2×.
  Eigen::Vector3d balance = Eigen::Vector3d::Ones();
  /// 1 / (the white diffuser's exact Y under this light): XYZ are referred to it, Y = 1 for the white.
  /// 1 / ∫ E ȳ dλ when that is defined, else 1 / ∫ E dλ (an invisible light).
  double whiteScale = 1.0;
  /// The part of the illuminant's power over 300–830 nm inside the excitation bands.
  double capturedFraction = 0.0;
};

/// The weights of `pairs` (box bands of each grid's step around its samples) under `illuminant`.
/// Throws InvalidInput for an empty illuminant or one without power inside 300–830 nm.
[[nodiscard]] PairWeights pairWeights(const PairSet& pairs, const SampledSpectrum& illuminant);

// ---------------------------------------------------------------------------------------------
// A table in XYZ, interpolated multilinearly

/// A table projected onto XYZ under one illuminant: 3 floats per bin and whether the bin holds
/// data. Lookups interpolate multilinearly between bin centres in the binning's own coordinates
/// (√θh, θd, folded φd: MERL's mapping, as the paper interpolates), clamped at the edges; corners
/// without data are left out and the rest renormalised, and `coverage` says how much weight was
/// left.
class XyzTable {
public:
  /// `means[p]`: pair p's mean per bin in AngularBinning(resolution)'s order (empty: the pair has
  /// no data, it contributes 0); `hasData[b]`: whether bin b holds data. A non-finite mean counts
  /// as 0. Throws InvalidInput on mismatched sizes.
  XyzTable(const PairWeights& weights, std::span<const std::vector<float>> means,
           std::span<const std::uint8_t> hasData, int resolution);
  /// The same for any linear representation: `channels[k]` per bin, XYZ = Σ_k weights.col(k) · channel k.
  XyzTable(const Eigen::Matrix3Xd& weights, std::span<const std::vector<float>> channels,
           std::span<const std::uint8_t> hasData, int resolution);

  struct Lookup {
    Eigen::Vector3f xyz = Eigen::Vector3f::Zero();
    float coverage = 0.0f;  ///< weight of the corners with data, 0…1 (0: nothing measured near)
  };
  [[nodiscard]] Lookup at(const HalfDiff& angles) const;
  /// The bin's own value (no interpolation): for tests and for the report's slices.
  [[nodiscard]] Eigen::Vector3f binValue(std::size_t bin) const;
  [[nodiscard]] const AngularBinning& binning() const { return binning_; }

private:
  AngularBinning binning_;
  std::vector<float> xyz_;              // 3 per bin
  std::vector<std::uint8_t> hasData_;
};

// ---------------------------------------------------------------------------------------------
// Scenes

/// A directional light: `towardsLight` (unit, world frame), which illuminant (an index into the
/// tables given to the renderer), and its irradiance relative to that illuminant's white
/// (1: the white diffuser facing it has Y = 1). An environment is many of them.
struct DirectionalLight {
  Eigen::Vector3d towardsLight;
  std::size_t illuminant = 0;
  double scale = 1.0;
};

/// A disc light of radius `radius` at `centre` facing the world origin, sampled at `samples`
/// points (a Fibonacci spiral). `scale` is the irradiance the whole disc gives a surface at the
/// origin facing it, relative to the illuminant's white (as DirectionalLight's). The still life
/// (still_life.hpp) shades with its samples as points (soft shadows, 1/d² falloff); a lone sphere
/// at the origin sees it as distantLights() gives.
struct AreaLight {
  Eigen::Vector3d centre{3.0, 5.0, -2.0};
  double radius = 0.75;
  std::size_t illuminant = 0;
  double scale = 1.0;
  int samples = 24;
};

/// The sample points of an area light, on its disc. Throws InvalidInput for a radius < 0, no
/// samples, or a centre at the origin.
[[nodiscard]] std::vector<Eigen::Vector3d> areaLightSamples(const AreaLight& light);
/// The area light as distant lights seen from the origin: one per sample, towards it, each with
/// scale · cos(at the disc) / samples.
[[nodiscard]] std::vector<DirectionalLight> distantLights(const AreaLight& light);

/// The rig's light at turntable angle β: ωi = (sin β, 0, −cos β), the camera on −z (as in
/// core/geometry.hpp; β = 0 lights the sphere from the camera).
[[nodiscard]] DirectionalLight rigLight(double betaDeg, std::size_t illuminant = 0, double scale = 1.0);

/// A sky-and-ground environment as `samples` directional lights spread evenly over the sphere of
/// directions (a Fibonacci lattice): above the horizon (world +y up) illuminant `sky` with
/// radiance so that a horizontal white diffuser facing up has Y = skyScale; below it `ground`,
/// the sky reflected by a grey ground of albedo `groundAlbedo`. Throws InvalidInput for samples < 8.
[[nodiscard]] std::vector<DirectionalLight> skyEnvironment(std::size_t samples, std::size_t sky, std::size_t ground,
                                                           double skyScale = 1.0, double groundAlbedo = 0.2);

/// A sphere filling `sizePx` × `sizePx` (radius 0.96 of the half image), seen by an orthographic
/// camera on −z looking along +z (ωo = (0, 0, −1) for every pixel), row-major, y down.
struct SphereImage {
  int sizePx = 0;
  std::vector<Eigen::Vector3f> xyz;   ///< referred to each light's white (Y = 1: the white diffuser facing it)
  std::vector<float> coverage;        ///< light-weighted coverage of the lookups, 0…1; 0 off the sphere
  std::vector<std::uint8_t> onSphere;
  /// Pixels on the sphere lit by some light with coverage below `minCoverage`: drawn from data
  /// the table does not hold (say so).
  [[nodiscard]] std::size_t uncovered(float minCoverage) const;
};

/// How renderSphere runs its rows: called once with the row count and a function that renders
/// rows [y0, y1) (safe to call from several threads on disjoint ranges). Empty: all rows in the
/// calling thread. core starts no threads; the client brings a runner that does
/// (client/scene_render.hpp threadedRows).
using RowRunner = std::function<void(int rows, const std::function<void(int y0, int y1)>& render)>;

/// 1 / the 99th percentile of `brightest` (each pixel's brightest linear-sRGB channel, positive
/// ones only), 1 when there are none: the one exposure rule of the sphere, the still life and ΔE.
[[nodiscard]] double exposureOf99thPercentile(std::vector<float> brightest);

/// Renders the sphere: per pixel, per light with cosθi > 0, XYZ += tables[light.illuminant]
/// looked up at the pixel's (θh, θd, φd) × cosθi × scale. Throws InvalidInput for sizePx outside
/// 8…8192 or a light naming a missing table.
[[nodiscard]] SphereImage renderSphere(std::span<const XyzTable> tables, std::span<const DirectionalLight> lights,
                                       int sizePx, const RowRunner& runRows = {});

}  // namespace brrdf
