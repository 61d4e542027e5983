// material_generator.hpp — seeded random materials, physically valid, written as material files
// (docs/materials.md): so a study can be scored on materials nobody tuned its policy on.
//
// Kinds, each drawn from ranges typical of its class (docs/materials.md "Generated materials"):
//   paint        a coloured body (a logistic edge) with one fluorophore, coated or not
//   paint2       the same with a second fluorophore absorbing further into the blue (a cascade,
//                as day-glo reds are made)
//   paper        a white body with a UV edge and an optical brightener (UV → blue), matte or a
//                satin-coated photo paper
//   cloth        a dyed textile (a Gaussian reflectance band) with a brightener, matte
//   plain        a coated paint without fluorescence (a control: it needs no bispectral table)
//   mix          a speckle mix of two generated paints with a view-dependent visibility
//
// The body's reflectance is written as a table, clipped below 1 − Σ absorption − 0.02 on a 5 nm
// grid, so the photon budget holds by construction; every file is then parsed and validated by
// the material loader (energy, Stokes shift, hemispherical albedo) and, if refused, drawn again
// from the next sub-seed (at most 32 times; then an error naming the seed).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace brrdf::sim {

enum class GeneratedKind { kPaint, kPaint2, kPaper, kCloth, kPlain, kMix };

/// "paint", "paint2", "paper", "cloth", "plain", "mix".
[[nodiscard]] std::string kindName(GeneratedKind kind);
/// The kind by name; throws std::invalid_argument listing the names.
[[nodiscard]] GeneratedKind kindByName(const std::string& name);

struct GeneratedMaterial {
  std::string name;   ///< "gen-<kind>-<seed>"
  GeneratedKind kind;
  std::uint64_t seed;
  std::string toml;   ///< the material file, validated
  int attempts = 1;   ///< draws until the loader accepted one
};

/// One material of `kind` from `seed`: the same (kind, seed) always gives the same file.
/// Throws std::runtime_error when no draw passes validation.
[[nodiscard]] GeneratedMaterial generateMaterial(GeneratedKind kind, std::uint64_t seed);

/// `count` materials cycling through `kinds` (default: every kind), seeds seed, seed + 1, …;
/// with `folder` set, each written as folder/<name>.toml (the folder created).
[[nodiscard]] std::vector<GeneratedMaterial> generateMaterials(std::size_t count, std::uint64_t seed,
                                                               const std::vector<GeneratedKind>& kinds = {},
                                                               const std::filesystem::path& folder = {});

}  // namespace brrdf::sim
