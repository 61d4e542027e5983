// material_file.hpp — material files (TOML, docs/materials.md): load, validate, list the library.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "brrdf/sim/material.hpp"

namespace brrdf::sim {

/// The shipped material library: $BRRDF_MATERIALS_DIR if set; else <the binary's folder>/
/// ../share/brrdf/materials when that exists (an installed brrdf: /usr/share/brrdf/materials);
/// else simulator/materials of the source tree the binary was built from (a build tree).
[[nodiscard]] std::filesystem::path defaultMaterialsDir();

/// Parses and validates a material from TOML text. `sourceName` is the name errors carry (a
/// path, usually). A mix component given by name (`mix.second = "fluorescent-red"`) resolves to
/// libraryDir/<name>.toml, then to defaultMaterialsDir(). Throws MaterialError: syntax errors
/// name the line and column; every other error names the field path and, where it has one, the
/// line ("x.toml:14: fluorophores[0].quantumYield = 1.3: must lie in [0, 1] …").
[[nodiscard]] Material parseMaterial(std::string_view toml, std::string_view sourceName,
                                     const std::filesystem::path& libraryDir = defaultMaterialsDir());

/// Reads a file and parses it; named mix components resolve next to the file first.
/// Throws MaterialError (also when the file cannot be read).
[[nodiscard]] Material loadMaterialFile(const std::filesystem::path& path);

/// `nameOrPath` is a file when it contains a '/' or ends in ".toml"; otherwise a library name
/// resolving to libraryDir/<name>.toml. An unknown name's error lists the available ones.
[[nodiscard]] Material loadMaterial(std::string_view nameOrPath,
                                    const std::filesystem::path& libraryDir = defaultMaterialsDir());

/// Names (file stems) of the *.toml files in a library directory, sorted. Empty if none.
[[nodiscard]] std::vector<std::string> listMaterials(
    const std::filesystem::path& libraryDir = defaultMaterialsDir());

}  // namespace brrdf::sim
