// brrdfctl — brrdfd's command line: rig status, manual control, plans, captures, sessions,
// downloads, renderings and reports (docs/brrdfctl.md).
#include <unistd.h>

#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "brrdf/client/commands.hpp"
#include "brrdf/client/output.hpp"
#include "brrdf/client/settings.hpp"
#include "brrdf_build_info.hpp"

using namespace brrdf::client;

namespace {

void addPlanFlags(CLI::App* cmd, PlanFlags& f) {
  cmd->add_option("--first", f.firstDeg, "first turntable angle β (deg)")->capture_default_str();
  cmd->add_option("--last", f.lastDeg, "last turntable angle (deg)")->capture_default_str();
  cmd->add_option("--step", f.stepDeg, "angle step (deg)")->capture_default_str();
  cmd->add_option("--basis", f.basisDeg, "pca, pca-metered, ours: the fully measured angles (deg)")->delimiter(',');
  cmd->add_option("--pairs-per-angle", f.pairsPerAngle, "pca, pca-metered: k pairs at the other angles; ours: 0 = from the data");
  cmd->add_option("--exposures-us", f.exposuresUs, "a FIXED exposure bracket (µs); default: the paper's")->delimiter(',');
  cmd->add_option("--grid", f.grid, "wavelength pairs: excitation first:last:step[/emission first:last:step] (nm)");
  cmd->add_option("--table-resolution", f.tableResolution, "N of the N³ table (0: the daemon's default)");
  cmd->add_flag("--uncalibrated", f.uncalibrated,
                "measure without a calibration (the table stays in DN/s per geometric unit and the file says so); "
                "without it brrdfd refuses a session while it has no calibration");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"brrdfctl — talk to brrdfd: rig status, manual control, plans, captures, sessions, files, reports.\n"
               "Server, token and TLS come from flags, then the environment (BRRDF_SERVER, BRRDF_TOKEN, BRRDF_TLS_CA),\n"
               "then ~/.config/brrdf/brrdfctl.toml. Exit codes: docs/brrdfctl.md."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "brrdfctl " BRRDF_VERSION " (commit " BRRDF_COMMIT ")");
  app.fallthrough();  // global options may follow the command
  SettingFlags sf;
  bool json = false, noProgress = false;
  double timeoutS = 10.0;
  app.add_option("--server", sf.server, "brrdfd address: host:port or unix:/path (default 127.0.0.1:50151)");
  app.add_option("--token", sf.token, "the token brrdfd asks for");
  app.add_option("--tls-ca", sf.tlsCa, "PEM root certificate to check the daemon's TLS certificate (turns TLS on)");
  app.add_flag("--tls", sf.tls, "connect with TLS (the system's roots unless --tls-ca)");
  app.add_option("--name-as", sf.clientName, "the name others see as the lock holder (default $USER@host)");
  app.add_option("--config", sf.configFile, "brrdfctl config file (TOML)");
  app.add_option("--lease", sf.lease, "the rig lock's lease id (default: the one brrdfctl lock saved)");
  app.add_flag("--json", json, "machine output: JSON on stdout (one object, or one a line for --watch/--follow)");
  app.add_flag("--no-progress", noProgress, "never draw progress bars");
  app.add_option("--timeout", timeoutS, "deadline of each call (s)")->capture_default_str()->check(CLI::PositiveNumber);

  // status
  auto* status = app.add_subcommand("status", "the rig: devices, turntable, filters, wheel, lock, running session");
  bool watch = false;
  double heartbeatS = 5.0, reconnectS = 120.0;
  status->add_flag("--watch", watch, "again at every change, until interrupted");
  status->add_option("--heartbeat", heartbeatS, "--watch: at least every S seconds")->capture_default_str();
  status->add_option("--reconnect-s", reconnectS, "keep trying this long after a lost connection")->capture_default_str();
  // lock / unlock / manual control
  auto* lock = app.add_subcommand("lock", "take the rig lock for manual control");
  double leaseS = 300;
  lock->add_option("--lease-s", leaseS, "lease (1…600 s); each manual command renews it")->capture_default_str();
  bool breakLock = false;
  lock->add_flag("--break", breakLock, "take the lock from whoever holds it (a token of role admin; audited)");
  auto* unlock = app.add_subcommand("unlock", "release the rig lock");
  auto* home = app.add_subcommand("home", "home the turntable (needs the lock)");
  auto* move = app.add_subcommand("move", "turn to β (needs the lock)");
  double moveDeg = 0;
  move->add_option("DEG", moveDeg, "light–sphere–camera angle β (deg)")->required();
  auto* tune = app.add_subcommand("tune", "set the LCTF centres (needs the lock)");
  std::optional<double> illuminationNm, detectionNm;
  tune->add_option("--illumination", illuminationNm, "illumination filter centre (nm)");
  tune->add_option("--detection", detectionNm, "detection filter centre (nm)");
  auto* led = app.add_subcommand("led", "select an LED wheel slot (needs the lock)");
  int slot = 0;
  led->add_option("SLOT", slot, "1-based slot; the open slot is the xenon path")->required();
  auto* snap = app.add_subcommand("snap", "take one frame (needs the lock)");
  double exposureUs = 0;
  bool dark = false;
  std::string snapFile;
  snap->add_option("--exposure-us", exposureUs, "exposure (µs)")->required();
  snap->add_flag("--dark", dark, "a dark frame (illumination path closed)");
  snap->add_option("-o,--output", snapFile, "save as 16-bit .png or .pgm");
  // plan
  auto* plan = app.add_subcommand("plan", "build a plan on the daemon and estimate it");
  PlanFlags planFlags;
  std::string planOut;
  bool estimate = false;
  plan->add_option("STRATEGY", planFlags.strategy, "full, pca (the paper), pca-metered (the paper's model, metered brackets), ours, or calibration "
                                                  "(every pair on the rig's Spectralon: the calibration later sessions use)")
      ->required()
      ->check(CLI::IsMember({"full", "pca", "pca-metered", "ours", "calibration"}));
  addPlanFlags(plan, planFlags);
  plan->add_option("-o,--output", planOut, "write the plan JSON here");
  plan->add_flag("--estimate", estimate, "print rig time, frames, bytes and steps");
  // capture
  auto* capture = app.add_subcommand("capture", "create and start a session");
  CaptureFlags cf;
  capture->add_option("--sample", cf.sample, "what is on the turntable (the session's material)")->required();
  capture->add_option("--plan", cf.plan, "a plan JSON file, or full / pca / pca-metered / ours / calibration with the plan flags")->required();
  capture->add_option("--name", cf.name, "the session's name (default: sample and time)");
  capture->add_flag("--follow", cf.follow, "show progress until the session leaves RUNNING");
  capture->add_option("--reconnect-s", cf.reconnectS, "--follow: keep trying this long after a lost connection")->capture_default_str();
  addPlanFlags(capture, cf.planFlags);
  // sessions / show / pause / resume / cancel
  auto* sessions = app.add_subcommand("sessions", "the daemon's sessions, newest first");
  std::vector<std::string> states;
  sessions->add_option("--state", states, "only these states (created, running, paused, done, failed, cancelled)")->delimiter(',');
  std::string id, reason, outFile;
  bool follow = false;
  auto* show = app.add_subcommand("show", "one session: state, progress, notices, decisions");
  show->add_option("ID", id, "session id")->required();
  show->add_flag("--follow", follow, "show progress until it leaves RUNNING");
  show->add_option("--reconnect-s", reconnectS, "--follow: keep trying this long after a lost connection")->capture_default_str();
  auto* pause = app.add_subcommand("pause", "pause a running session (it resumes where it stopped)");
  pause->add_option("ID", id, "session id")->required();
  pause->add_option("--reason", reason, "recorded in the session file");
  auto* resume = app.add_subcommand("resume", "resume a paused session");
  resume->add_option("ID", id, "session id")->required();
  auto* cancel = app.add_subcommand("cancel", "end a session for good (its file keeps what was measured)");
  cancel->add_option("ID", id, "session id")->required();
  cancel->add_option("--reason", reason, "recorded in the session file");
  auto* fetch = app.add_subcommand("fetch", "download a session file (resumable, SHA-256 checked)");
  fetch->add_option("ID", id, "session id")->required();
  fetch->add_option("-o,--output", outFile, "where to write it (FILE.h5)")->required();
  fetch->add_option("--reconnect-s", reconnectS, "keep trying this long after a lost connection")->capture_default_str();
  // render / report: local files, no daemon
  auto* render = app.add_subcommand("render", "render a sphere from a session file's table (no daemon needed)");
  std::string sessionFile;
  RenderOptions ro;
  std::string illuminant = "d65";
  render->add_option("FILE", sessionFile, "session file (.h5)")->check(CLI::ExistingFile);
  render->add_option("-o,--output", outFile, "PNG to write (the single-light rendering)");
  SceneRenderOptions so;
  render->add_option("--material", so.material, "render this simulator material's ground truth (a name or a .toml) instead of a FILE");
  render->add_option("--scene", so.scenes,
                     "a scene file (TOML) or daylight, incandescent, uva, fluorescent, white-led (repeatable; default: "
                     "daylight, incandescent, uva): choose the smallest representation each needs (docs/render.md)");
  bool choose = false;
  render->add_flag("--choose", choose, "print the representation each scene chose, with every candidate's ΔE00 (default scenes if no --scene)");
  render->add_option("--sheet", so.sheetPrefix, "write the comparison sheet PREFIX.png and its scores PREFIX.md");
  render->add_option("--tile", so.sizePx, "sphere size in the sheet and the choice (px)")->capture_default_str();
  render->add_option("--resolution", so.resolution, "the ground truth's table resolution N (N³ bins)")->capture_default_str();
  render->add_option("--max-mean-de", so.meanDeltaE, "tolerance: mean ΔE00")->capture_default_str();
  render->add_option("--max-p99-de", so.p99DeltaE, "tolerance: 99th-percentile ΔE00")->capture_default_str();
  render->add_option("--write-chosen", so.writeChosen,
                     "write the smallest representation every scene accepts as a representation file (docs/render.md)");
  render->add_option("--export-table", so.exportTable, "write the table as a bispectral table export (header + float32; docs/render.md)");
  render->add_option("--export-merl", so.exportMerl, "write the table's diagonal as a MERL binary BRDF (linear sRGB under D65)");
  render->add_option("--merl-band", so.merlBand, "with --export-merl: this emission band (index) in all three channels instead");
  render->add_option("--size", ro.sizePx, "image size (px)")->capture_default_str();
  bool measuredOnly = false;
  render->add_flag("--measured-only", measuredOnly,
                   "a session's bins the diffusion fill made hold no data: the angles only the fill reached are marked");
  render->add_option("--exr", ro.exr, "also write the linear rendering as OpenEXR (X, Y, Z, R, G, B, coverage)");
  render->add_flag("--exr-spectral", ro.exrSpectral,
                   "and in the OpenEXR one channel per emission band (S0.<nm>nm: the light leaving per band, docs/render.md)");
  render->add_option("--beta", ro.betaDeg, "light–sphere–camera angle (deg; 0: the session's middle angle)");
  render->add_option("--illuminant", illuminant, "d65, a or e")->check(CLI::IsMember({"d65", "a", "e"}))->capture_default_str();
  render->add_option("--still-life", so.stillLifePrefix,
                     "also write PREFIX-SCENE.png: the table as bispectral, RGB×RGB, spectral and RGB spheres on a ground "
                     "plane under each scene's lights, with shadows");
  render->add_option("--still-life-width", so.stillLifeWidthPx, "the still life's width (px)")->capture_default_str();
  auto* report = app.add_subcommand("report", "write a report folder for a session file (no daemon needed)");
  ReportOptions rep;
  std::string truth;
  report->add_option("FILE", sessionFile, "session file (.h5)")->required()->check(CLI::ExistingFile);
  report->add_option("-o,--output", outFile, "the folder to write (index.html, figures as PNG/PDF/SVG, report.json)")->required();
  bool noFigures = false;
  report->add_flag("--no-figures", noFigures,
                   "write figures.json but do not draw it (the figures need /usr/bin/python3 with matplotlib)");
  report->add_option("--truth", truth, "compare with this simulator material (default: automatic for simulator sessions)");
  std::string simRig;
  report->add_option("--sim-rig", simRig,
                     "the brrdf-sim rig config the session was captured on (its --rig file; default: brrdf-sim's "
                     "built-in rig): the bands the truth is integrated over");

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // The documented error shape (docs/brrdfctl.md, Output): "brrdfctl: …" and "  try: …".
    const auto parsed = app.get_subcommands();
    const std::string hint = parsed.empty() ? "brrdfctl --help" : "brrdfctl " + parsed.back()->get_name() + " --help";
    // No command recognised but a word left over: name it (CLI11 only says one is required).
    std::string message = e.what();
    if (const std::vector<std::string> left = app.remaining(); parsed.empty() && !left.empty() && left.front().rfind('-', 0) != 0)
      message = "unknown command '" + left.front() + "' (the commands: brrdfctl --help)";
    std::fprintf(stderr, "brrdfctl: %s\n  try: %s\n", message.c_str(), hint.c_str());
    if (json)
      std::printf("%s\n", JsonObject().raw("error", JsonObject().text("code", "USAGE").integer("exit_code", kExitUsage)
                                                        .text("message", message).text("hint", hint).str()).str().c_str());
    return kExitUsage;
  }

  Output o;
  o.json = json;
  o.bar = !json && !noProgress && isatty(STDERR_FILENO) == 1;
  try {
    if (render->parsed()) {
      ro.includeFilled = so.includeFilled = !measuredOnly;
      so.choose = choose || !so.scenes.empty() || !so.sheetPrefix.empty() || !so.writeChosen.empty() || !so.stillLifePrefix.empty() ||
                  (so.exportTable.empty() && so.exportMerl.empty());
      if (choose || !so.scenes.empty() || !so.sheetPrefix.empty() || !so.material.empty() || !so.exportTable.empty() || !so.exportMerl.empty() ||
          !so.writeChosen.empty() || !so.stillLifePrefix.empty())
        return renderScenesCommand(o, sessionFile, so);
      ro.illuminant = illuminant == "a" ? Illuminant::kA : illuminant == "e" ? Illuminant::kE : Illuminant::kD65;
      if (sessionFile.empty()) throw ClientError(kExitUsage, "USAGE", "render needs a session FILE (or --material with --scene/--choose/--sheet)", "");
      return renderCommand(o, sessionFile, outFile, ro);
    }
    if (report->parsed()) {
      if (!truth.empty()) rep.truthMaterial = truth;
      rep.simRigConfig = simRig;
      rep.drawFigures = !noFigures;
      return reportCommand(o, sessionFile, outFile, rep);
    }
    Settings settings;
    try {
      settings = resolveSettings(sf, processEnvironment());
    } catch (const std::runtime_error& e) {
      throw ClientError(kExitUsage, "USAGE", e.what(), "docs/brrdfctl.md lists the settings and their sources");
    }
    Connection c(settings);
    c.timeoutS = timeoutS;
    if (status->parsed()) return statusCommand(c, o, watch, heartbeatS, reconnectS);
    if (lock->parsed()) return lockCommand(c, o, leaseS, breakLock);
    if (unlock->parsed()) return unlockCommand(c, o);
    if (home->parsed()) return homeCommand(c, o);
    if (move->parsed()) return moveCommand(c, o, moveDeg);
    if (tune->parsed()) return tuneCommand(c, o, illuminationNm, detectionNm);
    if (led->parsed()) return ledCommand(c, o, slot);
    if (snap->parsed()) return snapCommand(c, o, exposureUs, dark, snapFile);
    if (plan->parsed()) return planCommand(c, o, planFlags, planOut, estimate);
    if (capture->parsed()) return captureCommand(c, o, cf);
    if (sessions->parsed()) return sessionsCommand(c, o, states);
    if (show->parsed()) return showCommand(c, o, id, follow, reconnectS);
    if (pause->parsed()) return pauseCommand(c, o, id, reason);
    if (resume->parsed()) return resumeCommand(c, o, id);
    if (cancel->parsed()) return cancelCommand(c, o, id, reason);
    if (fetch->parsed()) return fetchCommand(c, o, id, outFile, reconnectS);
  } catch (const ClientError& e) {
    o.endBar();
    std::fprintf(stderr, "brrdfctl: %s\n", e.what());
    if (!e.hint().empty()) std::fprintf(stderr, "  try: %s\n", e.hint().c_str());
    if (json)
      std::printf("%s\n", JsonObject().raw("error", JsonObject().text("code", e.code()).integer("exit_code", e.exitCode())
                                                        .text("message", e.what()).text("hint", e.hint()).str()).str().c_str());
    return e.exitCode();
  } catch (const std::exception& e) {
    o.endBar();
    std::fprintf(stderr, "brrdfctl: %s\n", e.what());
    if (json)
      std::printf("%s\n", JsonObject().raw("error", JsonObject().text("code", "INTERNAL").integer("exit_code", kExitFailure)
                                                        .text("message", e.what()).text("hint", "").str()).str().c_str());
    return kExitFailure;
  }
  return kExitUsage;
}
