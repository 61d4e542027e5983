// material.hpp — the simulator's fluorescent material model: body, fluorophores, clear coat, mix.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "brrdf/core/fresnel.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/sim/radiative_transfer.hpp"

namespace brrdf::sim {

/// Every material spectrum lives on this grid: 300…830 nm at 1 nm (531 samples). It covers the
/// near-UV LEDs, the brightener absorption of paper and cloth (340–400 nm), the filters'
/// 400–720 nm and the camera's red tail.
inline constexpr double kMaterialFirstNm = 300.0;
inline constexpr double kMaterialLastNm = 830.0;
inline constexpr double kMaterialStepNm = 1.0;
[[nodiscard]] const WavelengthGrid& materialGrid();

/// A material that cannot be built or fails physical validation. The message is
/// "<source>: <field>[ = <value>]: <reason>", e.g.
/// "materials/x.toml: fluorophores[0].quantumYield = 1.3: must lie in [0, 1]",
/// so a person can fix the file without reading code.
class MaterialError : public std::runtime_error {
public:
  MaterialError(std::string source, std::string field, std::string reason, std::string value = {});
  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] const std::string& field() const { return field_; }
  [[nodiscard]] const std::string& value() const { return value_; }
  [[nodiscard]] const std::string& reason() const { return reason_; }

private:
  std::string source_;
  std::string field_;
  std::string reason_;
  std::string value_;
};

/// One fluorescent dye or pigment. Photon picture: of the photons arriving at λi that enter the
/// body, a fraction absorption(λi) is absorbed; a fraction quantumYield of those is re-emitted
/// with the wavelength distribution emission(λo) (per nm, unit integral), whatever λi was
/// (Kasha's rule). Emission at λo < λi is impossible and dropped. In energy, each re-emitted
/// photon carries λi/λo of the absorbed photon's energy (the Stokes loss).
struct Fluorophore {
  std::string name;
  SampledSpectrum absorption;  ///< a(λi) ∈ [0, 1], fraction of entering photons absorbed
  SampledSpectrum emission;    ///< e(λo) ≥ 0, nm⁻¹; Material scales it to unit integral
  double quantumYield = 0.0;   ///< q ∈ [0, 1], photons emitted per photon absorbed
};

/// A dielectric clear coat over the body: GGX microfacets (roughness α, Walter et al. 2007) with
/// the exact unpolarised Fresnel reflectance for relative index `ior`.
struct ClearCoat {
  double roughness = 0.05;  ///< GGX α > 0 (0.02 mirror-like, 0.3 satin)
  double ior = 1.5;         ///< refractive index relative to air at 550 nm, ≥ 1
  /// Cauchy dispersion B, nm²: n(λ) = ior + B (1/λ² − 1/550²) (0: no dispersion; lacquers and
  /// acrylics 3000–6000). The highlight's colour follows n(λ); the body sees n(550).
  double dispersionNm2 = 0.0;

  [[nodiscard]] double iorAt(double lambdaNm) const {
    return ior + dispersionNm2 * (1.0 / (lambdaNm * lambdaNm) - 1.0 / (550.0 * 550.0));
  }
};

/// How light scatters in the body (docs/materials.md §1).
enum class BodyScattering : std::uint8_t {
  /// ρ/π (or Oren–Nayar with `roughnessDeg`): one angular shape for every wavelength, and the
  /// fluorescence shares it.
  kLambertian,
  /// A semi-infinite isotropically scattering medium (Chandrasekhar's H-function solution) whose
  /// single-scattering albedo at λ follows from ρ(λ): dark wavelengths reflect after few
  /// scatterings (Lommel–Seeliger shaped), bright ones after many. Fluorophores absorb at depth
  /// and their emission escapes through the medium's extinction at λo (inner filter), so the
  /// angular shape depends on λi and λo. `absorption` is then the dye's share of what the body
  /// absorbs at λ.
  kMedium,
};

/// A homogeneous material: body, fluorophores in the body, optional clear coat.
struct MaterialComponent {
  std::string name;
  std::string description;
  SampledSpectrum reflectance;             ///< ρ(λ) ∈ [0, 1], the body's diffuse albedo
  BodyScattering scattering = BodyScattering::kLambertian;
  /// Oren–Nayar facet slope σ in degrees (0 = Lambertian); Lambertian bodies only.
  double roughnessDeg = 0.0;
  std::vector<Fluorophore> fluorophores;
  std::optional<ClearCoat> coat;
};

/// The paper's "Speckled": component B (speckles) over component A (ground) with a visible
/// fraction of B that depends on the view: v(θo) = fraction + (grazing − fraction)(1 − cosθo)^p.
/// Rendering picks B where speckleHash(point) < v(θo); the ground truth is the expectation
/// (1 − v) f_A + v f_B.
struct SpeckleMix {
  double fraction = 0.2;         ///< v at normal viewing
  double grazingFraction = 0.6;  ///< v at grazing viewing (cosθo → 0)
  double exponent = 2.0;         ///< p > 0
  double speckleSize = 0.02;     ///< speckle cell edge as a fraction of the sphere radius

  [[nodiscard]] double visibleFraction(double cosThetaO) const;
};

/// The four cosines an isotropic BRRDF depends on. cosThetaH = n·h, cosThetaD = ωi·h with
/// h = normalize(ωi + ωo). Directions below the surface (cosThetaI or cosThetaO ≤ 0) evaluate
/// to 0 everywhere.
struct Dirs {
  double cosThetaI = 1.0;
  double cosThetaO = 1.0;
  double cosThetaH = 1.0;
  double cosThetaD = 1.0;

  /// From unit vectors in the local shading frame (z = normal); ωi points to the light, ωo to the
  /// viewer. Unchecked (per-pixel use): ωi = −ωo gives cosThetaH = cosThetaD = 0.
  [[nodiscard]] static Dirs fromLocal(const Eigen::Vector3d& wiLocal, const Eigen::Vector3d& woLocal);
  /// From Rusinkiewicz angles (φh does not matter for an isotropic material).
  [[nodiscard]] static Dirs fromHalfDiff(const HalfDiff& angles);
  /// ωi and ωo exchanged (θh and θd are symmetric in them).
  [[nodiscard]] Dirs swapped() const { return {cosThetaO, cosThetaI, cosThetaH, cosThetaD}; }
  [[nodiscard]] bool aboveSurface() const { return cosThetaI > 0.0 && cosThetaO > 0.0; }
};

/// What a lobe stands for. For a Lambertian body, body and fluorescence share their angular
/// factor (both leave the body through the coat); they are kept apart so the fluorescent signal
/// can be reported on its own. A medium body has one body lobe per albedo node and one
/// fluorescence lobe per (excitation node, emission node) pair (docs/materials.md §1).
enum class LobeKind : std::uint8_t {
  kBody,          ///< g = (1 − F(θi))(1 − F(θo))/π, K = ρ(λ) δ(λi − λo)
  kFluorescence,  ///< same g, K = Σ q a(λi) e(λo) λi/λo for λo ≥ λi, 0 below
  kSpecular,      ///< g = F(θd) D(θh) G(θi, θo) / (4 cosθi cosθo), K = δ(λi − λo)
  kInterreflection,  ///< Oren–Nayar's second-order term: g ∝ σ²/(σ² + 0.13), K = ρ(λ)² δ(λi − λo)
};

/// The kernel of a compressed medium fluorescence lobe in closed form, for point evaluation:
/// Σ_j q_j a_j(λi) e_j(λo) Σ_{m,n} C_j(m, n) L_m(γ(λi)) L_n(γ(λo)) — at any (λi, λo) only two
/// nodes of each hat basis are non-zero, so four terms per dye instead of one per node pair.
struct NodeKernel {
  std::vector<Fluorophore> dyes;            ///< the component's fluorophores (emission at unit integral)
  std::vector<double> gamma;                ///< γ = √(1 − w) at every knot of materialGrid()
  std::vector<std::vector<double>> weights;  ///< C_j, row-major over (m, n) of MediumNodes
};

/// One separable term g_k(ωi, ωo) · K_k(λi, λo) of the BRRDF. K_k = diagonal(λ) δ(λi − λo) +
/// kernel(λi, λo); each lobe has one of the two parts.
struct Lobe {
  LobeKind kind = LobeKind::kBody;
  int component = 0;                       ///< 0 = the ground (A), 1 = the mix's speckles (B)
  SampledSpectrum diagonal;                ///< wavelength-preserving part (empty: none)
  std::vector<Fluorophore> fluorophores;   ///< off-diagonal part, emission unit-normalised
  /// Medium bodies: the MediumNodes node of the albedo the light meets on the way in (λi) and
  /// out (λo); −1 for every other lobe.
  int nodeIn = -1;
  int nodeOut = -1;
  /// Specular lobes of a dispersive coat: the index this lobe's Fresnel term uses (the lobe's
  /// diagonal is the hat weight of n(λ) on it); 0 for the coat's own index.
  double specularIor = 0.0;
  /// Medium fluorescence lobes before compression: the node pair's angular factor.
  std::shared_ptr<const FluorescenceKernel> medium;
  /// Compressed medium lobes: the angular factor tabulated over (√cosθi, √cosθo), 65 × 65.
  std::shared_ptr<const std::vector<double>> table;
  /// Compressed medium fluorescence lobes: kernel() from these instead of the node-pair parts
  /// in `fluorophores` (which lobeResponses integrates).
  std::shared_ptr<const NodeKernel> nodeKernel;

  [[nodiscard]] bool hasDiagonal() const { return !diagonal.empty(); }
  [[nodiscard]] bool hasOffDiagonal() const { return !fluorophores.empty(); }
  /// The diagonal spectrum at λ (0 when the lobe has none), dimensionless.
  [[nodiscard]] double diagonalAt(double lambdaNm) const;
  /// The off-diagonal kernel Σ q a(λi) e(λo) λi/λo, nm⁻¹, exactly 0 for λo < λi.
  [[nodiscard]] double kernel(double lambdaINm, double lambdaONm) const;
  /// ∫ kernel(λi, λo) dλo over λo ≥ λi: the reradiated energy per absorbed-band energy at λi.
  [[nodiscard]] double reradiatedEnergy(double lambdaINm) const;
};

/// A validated, immutable material: one component, or a speckle mix of two. Evaluation is
/// continuous in angle and wavelength; values in sr⁻¹ (reflection) and sr⁻¹ nm⁻¹ (reradiation).
/// f(ωi, ωo, λi, λo) = reflectionDensity(λi) δ(λi − λo) + reradiationDensity(λi, λo)
///                   = Σ_k angularFactor(k) · K_k(λi, λo).
class Material {
public:
  /// Validates (throws MaterialError naming `component.name` and the field) and resamples every
  /// spectrum to materialGrid(); emission spectra are scaled to unit integral.
  explicit Material(MaterialComponent component);
  /// A speckle mix of a ground and speckles; both are validated as above.
  Material(MaterialComponent ground, MaterialComponent speckles, SpeckleMix mix);

  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] const std::string& description() const { return description_; }
  /// Component 0 (the ground) or 1 (the speckles, only when isMix()).
  [[nodiscard]] const MaterialComponent& component(int index) const;
  [[nodiscard]] bool isMix() const { return mix_.has_value(); }
  [[nodiscard]] const std::optional<SpeckleMix>& mix() const { return mix_; }
  [[nodiscard]] bool isFluorescent() const;

  // ---- continuous evaluation -------------------------------------------------------------
  /// The wavelength-preserving part at λ, sr⁻¹ (coefficient of δ(λi − λo)).
  [[nodiscard]] double reflectionDensity(const Dirs& dirs, double lambdaNm) const;
  /// The reradiated part, sr⁻¹ nm⁻¹: light absorbed at λi and emitted per nm at λo; 0 for λo < λi.
  [[nodiscard]] double reradiationDensity(const Dirs& dirs, double lambdaINm, double lambdaONm) const;

  // ---- separable decomposition for the renderer -------------------------------------------
  [[nodiscard]] const std::vector<Lobe>& lobes() const { return lobes_; }
  /// g_k(ωi, ωo), sr⁻¹, including the mix's expected visible fraction (1 − v or v).
  [[nodiscard]] double angularFactor(std::size_t lobe, const Dirs& dirs) const;
  /// g_k without the mix weight: what a surface point showing only that lobe's component sees.
  [[nodiscard]] double unmixedAngularFactor(std::size_t lobe, const Dirs& dirs) const;
  /// c_k = ∫∫ I(λi) K_k(λi, λo) D(λo) dλi dλo for every lobe, with I = source × illumination
  /// band and D = detection band × QE (any units; c_k carries their product and nm). Integrated
  /// on materialGrid() by the trapezoid rule; I and D are read at its knots.
  [[nodiscard]] std::vector<double> lobeResponses(const SampledSpectrum& illumination,
                                                  const SampledSpectrum& detection) const;

  // ---- the speckle texture ---------------------------------------------------------------
  /// Whether the surface point (on the unit sphere, object frame, so fixed to the sphere) shows
  /// the speckles when viewed at cosθo. Always false for a non-mix.
  [[nodiscard]] bool showsSpeckles(const Eigen::Vector3d& pointOnUnitSphere, double cosThetaO) const;

  // ---- energy ----------------------------------------------------------------------------
  /// ∫ g_k cosθo dωo over the hemisphere for incidence cosθi (numerical quadrature).
  [[nodiscard]] std::vector<double> lobeAlbedos(double cosThetaI) const;
  /// Directional-hemispherical albedo at λi, in energy: reflected plus reradiated (all λo)
  /// energy per incident energy. ≤ 1 for every valid material.
  [[nodiscard]] double directionalAlbedo(double cosThetaI, double lambdaINm) const;
  /// The same at every knot of materialGrid() at once (one angular quadrature, not 531).
  [[nodiscard]] SampledSpectrum directionalAlbedoSpectrum(double cosThetaI) const;

private:
  void build(std::vector<MaterialComponent> components);
  [[nodiscard]] double mixWeight(int component, double cosThetaO) const;

  std::string name_;
  std::string description_;
  std::vector<MaterialComponent> components_;
  std::optional<SpeckleMix> mix_;
  std::vector<Lobe> lobes_;
};

/// The physical checks every material passes, with field paths as in the file format
/// (docs/materials.md) prefixed by `fieldPrefix` ("" or "mix.second."). Throws MaterialError
/// naming `source`. Checks: ρ ∈ [0, 1]; a ∈ [0, 1]; e ≥ 0 with a positive integral; q ∈ [0, 1];
/// emission peak above the absorption peak (Stokes); coat α > 0, n ≥ 1; photon budget
/// ρ(λ) + Σ a(λ) ≤ 1; directional albedo ≤ 1 at θi ∈ {0°, 30°, 60°, 75°, 85°} and every λ.
void validateComponent(const MaterialComponent& component, const std::string& source,
                       const std::string& fieldPrefix = {});
/// The mix's own parameters: fraction and grazingFraction ∈ [0, 1], exponent > 0, speckleSize > 0.
void validateMix(const SpeckleMix& mix, const std::string& source, const std::string& fieldPrefix = "mix.");

// ---- the optics, exposed for tests and for the renderer's own checks ----------------------
/// (The Fresnel reflectance is core's, brrdf/core/fresnel.hpp: the turntable check models it too.)
using brrdf::fresnelDielectric;
/// GGX normal distribution D(θh), sr⁻¹ (∫ D cosθh dωh = 1).
[[nodiscard]] double ggxDistribution(double cosThetaH, double alpha);
/// Height-correlated Smith masking-shadowing G(θi, θo) for GGX.
[[nodiscard]] double smithG(double cosThetaI, double cosThetaO, double alpha);
/// Deterministic value in [0, 1) for a point on the sphere, constant over cubic cells of edge
/// `cellSize` (in sphere radii): the speckle pattern, fixed to the object.
[[nodiscard]] double speckleHash(const Eigen::Vector3d& pointOnUnitSphere, double cellSize);

}  // namespace brrdf::sim
