// commands.hpp — brrdfctl's commands, one function each: they take the parsed options, talk
// to brrdfd through a Connection, print through Output, and return the exit code (or throw a
// ClientError, which main() prints). docs/brrdfctl.md is their manual.
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "brrdf/client/connection.hpp"
#include "brrdf/client/report.hpp"

namespace brrdf::client {

/// Where results and progress go. Progress bars only on a terminal, never with --json.
struct Output {
  bool json = false;
  bool bar = false;          ///< draw progress bars on stderr (a terminal, not --json, not --no-progress)
  std::FILE* out = stdout;
  std::FILE* err = stderr;

  void print(const std::string& text) const;  ///< stdout, with a newline
  void note(const std::string& text) const;   ///< stderr, with a newline (clears a bar first)
  void drawBar(const std::string& line) const;
  void endBar() const;
  mutable bool barShown = false;
};

/// The plan flags of `plan` and `capture --plan full|pca|ours`.
struct PlanFlags {
  std::string strategy;  ///< "full", "pca", "pca-metered", "ours"
  double firstDeg = 20, lastDeg = 100, stepDeg = 40;
  std::vector<double> basisDeg;
  unsigned pairsPerAngle = 0;
  std::vector<double> exposuresUs;
  std::string grid;  ///< "A:B:S" or "A:B:S/C:D:T"; empty: the paper's
  unsigned tableResolution = 0;
  bool uncalibrated = false;  ///< Plan.uncalibrated (also applied to a plan file given to capture)
};

/// The BuildPlanRequest for `flags`; throws ClientError(kExitUsage) naming a bad flag.
[[nodiscard]] v1::BuildPlanRequest buildPlanRequest(const PlanFlags& flags);

int statusCommand(Connection& c, const Output& o, bool watch, double heartbeatS, double reconnectS);
/// `breakLock`: take the lock from its holder (a token of role admin; brrdfd names the holder in its log).
int lockCommand(Connection& c, const Output& o, double leaseS, bool breakLock = false);
int unlockCommand(Connection& c, const Output& o);
int homeCommand(Connection& c, const Output& o);
int moveCommand(Connection& c, const Output& o, double deg);
int tuneCommand(Connection& c, const Output& o, std::optional<double> illuminationNm, std::optional<double> detectionNm);
int ledCommand(Connection& c, const Output& o, int slot);
int snapCommand(Connection& c, const Output& o, double exposureUs, bool dark, const std::string& file);
int planCommand(Connection& c, const Output& o, const PlanFlags& flags, const std::string& outFile, bool estimate);

struct CaptureFlags {
  std::string sample;
  std::string plan;  ///< a plan JSON file, or full|pca|ours
  PlanFlags planFlags;
  std::string name;
  bool follow = false;
  double reconnectS = 120;
};
int captureCommand(Connection& c, const Output& o, const CaptureFlags& flags);
int sessionsCommand(Connection& c, const Output& o, const std::vector<std::string>& states);
int showCommand(Connection& c, const Output& o, const std::string& id, bool follow, double reconnectS);
int pauseCommand(Connection& c, const Output& o, const std::string& id, const std::string& reason);
int resumeCommand(Connection& c, const Output& o, const std::string& id);
int cancelCommand(Connection& c, const Output& o, const std::string& id, const std::string& reason);
int fetchCommand(Connection& c, const Output& o, const std::string& id, const std::string& file, double reconnectS);
int renderCommand(const Output& o, const std::string& sessionFile, const std::string& png, const RenderOptions& options);

/// `brrdfctl render --scene …`: the table (a session file, or `material`'s ground truth at
/// `resolution`³) under each scene: with `sheetPrefix`, the comparison sheet (PNG + Markdown);
/// always the representation each scene chose and every candidate's score.
struct SceneRenderOptions {
  std::string material;
  std::vector<std::string> scenes;
  std::string sheetPrefix;
  int sizePx = 160;
  int resolution = 32;
  double meanDeltaE = 1.0, p99DeltaE = 3.0;
  bool choose = true;          ///< render the scenes and choose (false: only the exports below)
  std::string exportTable;     ///< the bispectral table export (exports.hpp)
  std::string exportMerl;      ///< the diagonal as a MERL binary BRDF
  int merlBand = -1;           ///< its emission band (index), −1: linear sRGB under D65
  std::string writeChosen;     ///< the smallest representation every scene accepts, as a representation file
  bool includeFilled = true;   ///< a session's diffusion-filled bins count as data
  std::string stillLifePrefix; ///< <prefix>-<scene>.png: bispectral | RGB×RGB | spectral | RGB spheres on a ground
  int stillLifeWidthPx = 960;
};
int renderScenesCommand(const Output& o, const std::string& sessionFile, const SceneRenderOptions& options);
int reportCommand(const Output& o, const std::string& sessionFile, const std::string& folder, const ReportOptions& options);

/// Follows a session until it leaves RUNNING (reconnecting across a lost connection for up to
/// reconnectS); returns 0 for DONE, kExitSessionPaused, kExitSessionFailed.
int followSession(Connection& c, const Output& o, const std::string& id, double reconnectS);

}  // namespace brrdf::client
