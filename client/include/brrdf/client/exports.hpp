// exports.hpp — a table in files other tools read: the bispectral table export (a text header
// and float32 arrays, docs/render.md "Exports", with a numpy loader) and the diagonal in MERL's
// binary BRDF format.
#pragma once

#include <filesystem>

#include "brrdf/core/representation.hpp"
#include "brrdf/core/spectral.hpp"

namespace brrdf::client {

/// The bispectral table export: the line "BRRDFTABLE 1", one line of JSON (resolution, pairs
/// [[λi, λo], …], layout, binning, units), then f as little-endian float32 of shape
/// (pairs, N, N, N) in the binning's (θh, θd, φd) order, then has_data as uint8 of shape (N, N, N).
/// Throws std::runtime_error naming the file when it cannot be written.
void writeTableExport(const std::filesystem::path& file, const PairSet& pairs, const TableData& table,
                      const std::string& description);

struct TableExport {
  PairSet pairs;
  TableData table;
  std::string description;
};
/// Reads a table export. Throws std::runtime_error naming the file and what is wrong.
[[nodiscard]] TableExport readTableExport(const std::filesystem::path& file);

/// A representation in its compact form (docs/render.md "Exports"): the line "BRRDFREP 1", one
/// line of JSON (representation, kind, terms, resolution, pairs, folded_under, arrays: each
/// array's name and shape in file order), then those little-endian float32 arrays and has_data as
/// uint8 (N, N, N). Per kind: bispectral f (pairs, N, N, N); pca mean (pairs), spectral (pairs, n),
/// angular (n, N, N, N); separable spectral, angular; spectral f (emission bands, N, N, N);
/// rgbxrgb M (3 out, 3 in, N, N, N); rgb f (3, N, N, N).
void writeRepresentation(const std::filesystem::path& file, const PairSet& pairs, const TableData& table,
                         const Representation& representation, const std::string& description);

/// Reads one back: the representation with its channels (PCA and separable expanded to the
/// pairs, as the renderer takes them). Throws std::runtime_error naming the file.
[[nodiscard]] Representation readRepresentation(const std::filesystem::path& file, PairSet& pairs, TableData& tableShape);

/// MERL's binary BRDF format (Matusik et al. 2003): three int32 (90, 90, 180), then three
/// channels of 90·90·180 float64 (red, green, blue), each stored divided by MERL's channel scale
/// (1/1500, 1.15/1500, 1.66/1500); index φd + 180 (θd + 90 θh) with θh on MERL's square-root
/// axis, φd folded to [0, π). Written from the table's diagonal (reflection only), evaluated at
/// each cell's centre with the table's multilinear lookup: `band` < 0 gives linear sRGB under
/// D65 (a white diffuser is 1/π in every channel); `band` ≥ 0 the emission band of that index in
/// all three channels. Cells the table holds nothing near are −1 (MERL's "no data").
/// Throws std::runtime_error naming the file, or an out-of-range band.
void writeMerlDiagonal(const std::filesystem::path& file, const PairSet& pairs, const TableData& table, int band = -1);

}  // namespace brrdf::client
