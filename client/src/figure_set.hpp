// figure_set.hpp — private to brrdf_client: the report's figures as data. Each section adds a
// figure (its numbers as JSON, the kinds report_figures.py draws: docs/report.md); the set is
// written to FOLDER/figures.json and drawn by client/python/report_figures.py with matplotlib
// into NAME.png, NAME.pdf and NAME.svg — axes, ticks, units and colour bars in every format, so a
// figure can go into a paper. The C++ side computes every number; the script only draws.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "brrdf/core/representation.hpp"

namespace brrdf::client::report_detail {

/// JSON text for numbers: NaN and ±inf become null (a bin without data).
[[nodiscard]] std::string jsonList(const std::vector<double>& v);
[[nodiscard]] std::string jsonMatrix(const std::vector<std::vector<double>>& rows);
[[nodiscard]] std::string jsonStrings(const std::vector<std::string>& v);

/// The "scatter" figure's fields for representation choices: per scene, every candidate's size
/// against its mean ΔE00 (log–log, values below 0.001 at 0.001), the mean tolerance as a line, the
/// choice circled.
[[nodiscard]] std::string choiceScatterFields(const std::vector<std::string>& sceneNames,
                                              const std::vector<RepresentationChoice>& choices, double meanTolerance);

/// HTML text with & < > " ' escaped.
[[nodiscard]] std::string html(std::string_view s);

class FigureSet {
public:
  /// Figures drawn into `folder`, their data in folder / `dataFile`.
  explicit FigureSet(std::filesystem::path folder, std::string dataFile = "figures.json")
      : folder_(std::move(folder)), dataFile_(std::move(dataFile)) {}

  /// Adds figure `name` of `kind` ("matrix", "slice", "lines", "bars", "images", "scatter");
  /// `fields` is the rest of its JSON object ("\"panels\": [...], ..."). Returns the HTML
  /// <figure> for the page: the PNG, links to the PDF and SVG, `captionHtml` under it.
  std::string add(const std::string& name, const std::string& kind, const std::string& title,
                  const std::string& fields, const std::string& captionHtml);

  /// Writes the data file. Throws std::runtime_error naming the file.
  void write() const;

  /// Runs report_figures.py on the folder and returns the files it wrote (PNG, PDF, SVG of every
  /// figure; a figure it did not write is an error). Throws std::runtime_error naming the
  /// interpreter, the script and the first line of its complaint (figures.log in the folder).
  struct Drawn {
    std::vector<std::filesystem::path> png, vector;
  };
  [[nodiscard]] Drawn draw() const;

  [[nodiscard]] std::size_t size() const { return names_.size(); }

  /// The interpreter ($BRRDF_PYTHON, else /usr/bin/python3: Debian's, where python3-matplotlib
  /// installs) and the script ($BRRDF_REPORT_FIGURES, else share/brrdf/report_figures.py beside
  /// the installed binary, else the source tree's client/python/report_figures.py).
  [[nodiscard]] static std::filesystem::path python();
  [[nodiscard]] static std::filesystem::path script();

private:
  std::filesystem::path folder_;
  std::string dataFile_;
  std::vector<std::string> names_;
  std::vector<std::string> objects_;
};

}  // namespace brrdf::client::report_detail
