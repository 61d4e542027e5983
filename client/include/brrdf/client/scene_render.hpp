// scene_render.hpp — renderings of a table under scenes, the representation each scene needs,
// and the comparison sheets (core render.hpp / representation.hpp on top of files).
#pragma once

#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "brrdf/core/representation.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::client {

/// A RowRunner (core/render.hpp) that splits the rows over `threads` threads (0: the hardware's).
[[nodiscard]] RowRunner threadedRows(unsigned threads = 0);

/// An illuminant by name: d65, a, f11, e (equal energy), white-led, uva (365 nm black light),
/// planck:KELVIN, led:PEAK_NM:FWHM_NM, or a spectral file (any other value, or file:PATH):
/// CSV lines "wavelength_nm,value" (ascending), '#' comments and a header line allowed
/// (docs/render.md). Throws std::runtime_error naming the value and what is wrong.
[[nodiscard]] SampledSpectrum illuminantByName(const std::string& spec);

/// A spectral file (the format above). Throws std::runtime_error naming the file and line.
[[nodiscard]] SampledSpectrum readSpectrumFile(const std::filesystem::path& file);

/// The built-in scenes: "daylight" (a D65 sky environment of 400 directions with a D65 sun at 40°), "incandescent"
/// (illuminant A at 30°), "uva" (a 365 nm black light at 30°), "fluorescent" (F11 at 30°),
/// "white-led" (at 30°). Throws std::runtime_error for another name, listing these.
[[nodiscard]] RenderScene builtinScene(const std::string& name, int sizePx);

/// A scene file (TOML, docs/render.md): name, size_px, [[illuminant]] (name, spectrum),
/// [[light]] (illuminant, beta_deg or direction, scale), [environment] (sky, ground, samples,
/// sky_scale, ground_albedo). Throws std::runtime_error naming the file and the key.
[[nodiscard]] RenderScene readSceneFile(const std::filesystem::path& file);

/// A scene by file path (if it exists) or built-in name.
[[nodiscard]] RenderScene sceneByName(const std::string& nameOrFile, int sizePx);

/// A shipped material's (or a material file's) ground truth on the paper's pair set, in the
/// table's units (box bands of the grid step, crosstalk-free: what a calibrated capture holds),
/// at every bin centre of an N³ table. Throws std::runtime_error naming the material.
[[nodiscard]] TableData materialTruthTable(const std::string& nameOrFile, int resolution);

/// The uniform grid through `wavelengthsNm` (distinct within 10⁻⁶ nm; one wavelength: a grid of
/// one), or nullopt when there are none or their steps differ.
[[nodiscard]] std::optional<WavelengthGrid> uniformGridThrough(std::vector<double> wavelengthsNm);

/// A session file's table (/table, as the capture left it: measured, filled and reconstructed
/// bins hold data) on the pair set of its grids — the uniform excitation and emission grids its
/// pairs lie on (pairs the session did not measure hold nothing) — and its turntable angles.
struct SessionTable {
  PairSet pairs;
  TableData table;
  std::vector<double> anglesDeg;
};
/// With `includeFilled` false, bins the diffusion fill made (state 2) hold no data either: the
/// renderings then mark the angles no measurement or reconstruction reached.
/// Throws std::runtime_error naming the file when it is not a session file, has no data yet, or
/// its wavelengths lie on no uniform grid.
[[nodiscard]] SessionTable sessionTable(const std::filesystem::path& file, bool includeFilled = true);
/// The same from a session's metadata and /table slabs already read (one per row of /pairs, in its
/// order): what brrdfctl report builds from the slabs it scores, rather than reading them twice.
/// Throws std::runtime_error saying what is wrong (no file name: the caller knows it).
[[nodiscard]] SessionTable sessionTable(const store::SessionMetadata& metadata, std::span<const store::TableSlab> slabs,
                                        bool includeFilled = true);

/// The session's middle turntable angle (40° when it records none): where a one-light rendering
/// puts its light unless told otherwise.
[[nodiscard]] double middleAngleDeg(const SessionTable& session);
/// The session's table on a sphere under `illuminant` from the rig's light at turntable angle β
/// (rigLight): `render FILE -o` and the report's renderings.
[[nodiscard]] SphereImage rigSphere(const SessionTable& session, const SampledSpectrum& illuminant, double betaDeg, int sizePx);

/// A rendered sphere as an 8-bit sRGB PNG: linear sRGB × `exposure`, clipped; pixels whose
/// lookups found no data near (coverage < ½) drawn as a magenta checker; off the sphere black.
void writeSpherePng(const SphereImage& image, double exposure, const std::filesystem::path& file);

/// The sphere's spectral radiance per emission band: what leaves it at λo, re-emitted and reflected,
/// Σ_λi π f(λi, λo) E(λi) / Ē · cosθi per light (Ē: the illuminant's mean over the excitation
/// bands), so a white diffuser facing the light reads E(λo) / Ē — the light's own shape — and a
/// fluorescent paint under UV-A its emission spectrum. One plane per emission band, the sphere's
/// pixel order; rendered in triples of bands through the same renderer (XyzTable's channel form).
struct SpectralPlanes {
  std::vector<double> wavelengthsNm;
  std::vector<std::vector<float>> planes;
};
[[nodiscard]] SpectralPlanes renderSpectralPlanes(const PairSet& pairs, const TableData& table, const SampledSpectrum& illuminant,
                                                  std::span<const DirectionalLight> lights, int sizePx);

/// A rendered sphere as OpenEXR, linear and unexposed (XYZ referred to the light's white): float
/// channels X, Y, Z, R, G, B (linear sRGB) and coverage (0 off the sphere), and with `spectral` one
/// channel per emission band named as Fichet et al.'s spectral OpenEXR layout (JCGT 2021) names
/// emissive channels, "S0.550nm" (a fractional wavelength "S0.552,5nm"), with the header attribute
/// spectralLayoutVersion = "1.0". Throws std::runtime_error naming the file.
void writeSphereExr(const SphereImage& image, const std::filesystem::path& file, const SpectralPlanes* spectral = nullptr);

/// The candidate representations a choice considers: RGB, RGB×RGB and spectral (folded under
/// `assumed`), PCA and separable with 1…maxTerms terms (at most pairs − 1), and the bispectral table itself.
[[nodiscard]] std::vector<Representation> candidateRepresentations(const PairSet& pairs, const TableData& table,
                                                                   const SampledSpectrum& assumed, std::size_t maxTerms = 6);

/// Among the paper's comparison only (RGB, RGB×RGB, spectral, bispectral; Fig. 14): the smallest
/// within tolerance in `choice`'s scores ("bispectral" when none of the three reductions is).
[[nodiscard]] std::string papersChoice(const RepresentationChoice& choice);

/// The paper's teaser as a still life: one sphere per representation named in `shown` (names as
/// Representation::name(); "bispectral" is the table itself), in a row on a grey ground under the
/// scene's lights and area lights, shadows included (the rig-plane lights, level with the spheres,
/// raised 35° so they light the ground), all exposed alike (stillLifeExposure), 8-bit
/// sRGB PNG. Pixels whose lookups found no data near are a magenta checker. Throws
/// std::runtime_error naming a representation that is not among `candidates`.
struct StillLifeResult {
  std::filesystem::path png;
  std::vector<std::string> shown;
  int widthPx = 0, heightPx = 0;
  std::size_t uncoveredPixels = 0;  ///< sphere pixels drawn as "no data near"
  std::vector<double> meanY;        ///< per sphere (the order of `shown`): mean Y over its pixels, unexposed
};
StillLifeResult writeStillLife(const PairSet& pairs, const TableData& table, const std::vector<Representation>& candidates,
                               const std::vector<std::string>& shown, const RenderScene& scene, int widthPx,
                               const std::filesystem::path& png);

struct SheetResult {
  std::filesystem::path png;
  std::filesystem::path markdown;
  std::filesystem::path chart;  ///< <prefix>-chart.png (and .pdf, .svg): size against mean ΔE00 per scene
  std::vector<std::string> sceneNames;
  std::vector<RepresentationChoice> choices;  ///< per scene
};

/// The comparison sheet of one table under `scenes`, choosing among `candidates`
/// (candidateRepresentations; it must hold the paper's four): per scene a row of spheres (bispectral,
/// RGB×RGB, spectral, RGB, and the representation the scene chose), exposed alike, and under it
/// the ΔE00 map of each against the bispectral one (0…10, clipped; a colour bar at the bottom);
/// `<prefix>.png`, `<prefix>.md` with the scores of every candidate and the choice, and the chart of
/// size against mean ΔE00 per representation and scene, `<prefix>-chart.png/.pdf/.svg` (drawn by the
/// report's figure script: docs/report.md; its data `<prefix>-chart.json`).
/// Pixels whose lookups found no data nearby (coverage < ½) are drawn as a magenta checker.
SheetResult writeComparisonSheet(const PairSet& pairs, const TableData& table, const std::vector<Representation>& candidates,
                                 const std::string& title, const std::vector<RenderScene>& scenes,
                                 const std::filesystem::path& prefix, const DeltaETolerance& tolerance = {});

}  // namespace brrdf::client
