// evaluation.hpp — the study's evaluation: every strategy on a tuning set and a disjoint
// evaluation set (library materials nobody tuned on plus generated ones), over several noise
// seeds, scored against the truth and against the full plan's own measurement (docs/study.md
// "The evaluation").
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "study.hpp"

namespace brrdf::study {

struct EvaluationSettings {
  std::filesystem::path out = "out/study-evaluation";
  /// The materials the policy's constants were tuned on (reported apart, never pooled): the
  /// study's CI material and the first slice's tuning (yellow, pink, green) and the campaign's
  /// four that brrdfd's metering and targets were set on (orange, green, white-paper, speckled).
  std::vector<std::string> tuningMaterials = {"fluorescent-yellow", "pink", "green", "fluorescent-orange", "white-paper",
                                              "speckled"};
  /// Library materials in the evaluation set (must not meet the tuning set): nobody tuned on these.
  std::vector<std::string> evaluationMaterials = {"fluorescent-red", "dayglo-red", "white-cloth", "glossy-paint"};
  std::size_t generated = 20;          ///< generated materials added to the evaluation set
  std::uint64_t generatedSeed = 7001;  ///< their first generator seed (sim::generateMaterials)
  int seeds = 5;                       ///< noise seeds per material
  std::uint64_t firstSeed = 101;       ///< the first noise seed (2010, the CI run's, is not among them)
  int jobs = 1;                        ///< worker processes (each runs whole material × seed tasks)
  int widthPx = 64;
  int heightPx = 48;
  std::vector<double> evalAnglesDeg = {35, 110};
  /// The policy under evaluation, fixed on the tuning set before the run: brrdfd's own defaults
  /// for OURS (acquisition::defaultMeteredBracket's SNR 350 / floor 0.01 on the display-referred
  /// curve, the held-out targets 70 / 65 dB OURS takes when a plan names none).
  OursOptions ours = {.metering = {.snr = 350.0, .floorFraction = 0.01}, .targetRestDb = 70.0, .targetHighlightDb = 65.0};
  bool plots = true;
  bool check = false;                  ///< assert the run's structural claims (the CI run)
};

/// Runs the evaluation into settings.out: evaluation.csv (one row per material × seed ×
/// strategy), evaluation_decisions.txt, materials/ (the generated files), then the summary and
/// charts (evaluate_summary.py). Returns the process exit status.
int runEvaluation(const EvaluationSettings& settings);

}  // namespace brrdf::study
