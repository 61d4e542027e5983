// engine.cpp — the run engine: steps on the HAL, merge, bin, journal.
#include "brrdf/acquisition/engine.hpp"
#include "brrdf/core/rig_timing.hpp"

#include <sys/statvfs.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <atomic>
#include <cmath>
#include <numbers>
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <memory>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include "brrdf/core/error.hpp"
#include "brrdf/core/geometry.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/core/state_archive.hpp"
#include "brrdf/core/turntable_check.hpp"
#include "brrdf/store/resume_checkpoint.hpp"
#include "brrdf/acquisition/calibration.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/sequencer.hpp"
#include "brrdf/acquisition/strategy.hpp"
#include "checkpoint.hpp"

namespace brrdf::acquisition {

const char* toString(SessionState state) {
  switch (state) {
    case SessionState::kCreated: return "created";
    case SessionState::kRunning: return "running";
    case SessionState::kPaused: return "paused";
    case SessionState::kDone: return "done";
    case SessionState::kFailed: return "failed";
    case SessionState::kCancelled: return "cancelled";
  }
  return "unknown";
}

const char* toString(Severity severity) {
  switch (severity) {
    case Severity::kInfo: return "info";
    case Severity::kWarning: return "warning";
    case Severity::kError: return "error";
  }
  return "unknown";
}

bool isTerminal(SessionState state) {
  return state == SessionState::kDone || state == SessionState::kFailed || state == SessionState::kCancelled;
}

RigClock::RigClock(hal::Rig& rig) : rig_(rig) {}

double RigClock::nowS() {
  double t = 0.0;
  if (hal::Turntable* turntable = rig_.turntable()) {
    hal::Result<hal::TurntableState> s = turntable->state();
    if (s.ok() && s->rigTimeMs > 0) t = s->rigTimeMs * 1e-3;
  }
  if (t <= 0.0) {
    const double host = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    if (hostOffsetS_ < 0.0) hostOffsetS_ = host - lastS_;
    t = host - hostOffsetS_;
  }
  lastS_ = std::max(lastS_, t);
  return lastS_;
}

RigLimits rigLimitsOf(hal::Rig& rig, const EngineConfig& config) {
  RigLimits limits;
  limits.minDeg = config.rig.turntable.minDeg;
  limits.maxDeg = config.rig.turntable.maxDeg;
  // Before a device has answered, the limits are the simulator's / a VariSpec's: the plan is
  // checked again when the session starts, against what the devices report.
  limits.illuminationMinNm = 400, limits.illuminationMaxNm = 720;
  limits.detectionMinNm = 400, limits.detectionMaxNm = 720;
  if (hal::TunableFilter* f = rig.illuminationFilter(); f && f->range().maxNm > 0)
    limits.illuminationMinNm = f->range().minNm, limits.illuminationMaxNm = f->range().maxNm;
  if (hal::TunableFilter* f = rig.detectionFilter(); f && f->range().maxNm > 0)
    limits.detectionMinNm = f->range().minNm, limits.detectionMaxNm = f->range().maxNm;
  limits.minExposureUs = 10, limits.maxExposureUs = 60e6;
  if (hal::Camera* camera = rig.camera()) {
    hal::Result<hal::SensorInfo> info = camera->sensorInfo();
    if (info.ok()) limits.minExposureUs = info->minExposureUs, limits.maxExposureUs = info->maxExposureUs;
  }
  limits.leds = config.rig.ledWheel.leds;
  limits.openSlot = config.rig.ledWheel.openSlot;
  limits.darkSlot = config.rig.ledWheel.darkSlot;
  if (hal::LedWheel* wheel = rig.ledWheel()) limits.slotCount = wheel->slotCount();
  limits.maxTableResolution = 128;
  return limits;
}

RunEngine::RunEngine(hal::Rig& rig, const EngineConfig& config) : rig_(rig), config_(config) {}

namespace {

/// The model's rig time of every step, walked in order from the default start, each with the
/// exposures its strategy expects it to take.
/// The strategy's predicted later steps follow the planned ones. `framesS`: of each step's time,
/// what its frames take (exposure and readout).
std::vector<double> stepTimesS(const std::vector<ExecStep>& planned, const AcquisitionStrategy& strategy, const PairSet& pairs,
                               const RigLimits& limits, const TimingModel& timing, std::vector<double>& framesS) {
  std::vector<ExecStep> steps = planned;
  for (ExecStep& e : strategy.predictedLaterSteps()) steps.push_back(std::move(e));
  std::vector<double> out;
  out.reserve(steps.size());
  framesS.clear();
  RigState state = defaultStart(limits);
  for (const ExecStep& step : steps) {
    ExecStep predicted = step;
    if (step.kind == StepKind::kMeasure) predicted.exposuresUs = strategy.predictedExposures(step);
    out.push_back(stepTimeS(predicted, state, pairs, limits, timing));
    framesS.push_back(brrdf::timing::framesS(predicted.exposuresUs, timing.readoutS));
  }
  return out;
}

}  // namespace

/// One stretch of a session on the run thread: the steps (dark series, then what the strategy
/// plans and decides), each through the sequencer and the pipeline into the file and the table.
struct RunEngine::Run {
  Run(hal::Rig& r, const EngineConfig& c, store::SessionWriter& w, const PlanSpec& p, RunControl& rc,
      const EngineListener& l)
      : rig(r), config(c), writer(w), plan(p), control(rc), listener(l) {}
  hal::Rig& rig;
  const EngineConfig& config;
  store::SessionWriter& writer;
  const PlanSpec& plan;
  RunControl& control;
  const EngineListener& listener;

  PairSet pairs = pairSetOf(plan.grid);
  std::unique_ptr<AcquisitionStrategy> strategy = makeStrategy(plan, pairs, config);
  std::vector<ExecStep> steps;
  RigClock clock{rig};
  DeviceSequencer devices{rig, config, [this](const std::string& d, const std::string& m) { notice(Severity::kWarning, d, m); },
                          [this] { checkStop(); }};
  AngularBinning binning{static_cast<int>(plan.tableResolution != 0 ? plan.tableResolution : config.tableResolution)};
  BinnedTable table{pairs.size(), binning.resolution()};
  std::unique_ptr<StepPipeline> pipeline;
  std::map<double, std::vector<std::uint16_t>> darks;  // exposure (µs) → dark frame
  int widthPx = 0, heightPx = 0;
  std::vector<std::vector<std::uint32_t>> reconstructedCount = std::vector<std::vector<std::uint32_t>>(pairs.size());
  bool replaying = false;  // rebuilding from the file: no decisions or slabs written again
  bool shadow = false;     // a replay of the whole file that only checks a checkpoint (no notices)

  // Rig time spent on done steps (from the file) and the estimate's view of them, for the ETA.
  double spentS = 0.0, estimatedDoneS = 0.0;
  std::vector<double> estimatedStepS;

  void notice(Severity severity, const std::string& device, const std::string& message) {
    if (shadow) return;  // a second replay that checks a checkpoint says nothing itself
    if (severity == Severity::kWarning) spdlog::warn("{}: {}", device.empty() ? "engine" : device, message);
    else if (severity == Severity::kError) spdlog::error("{}: {}", device.empty() ? "engine" : device, message);
    else spdlog::info("{}: {}", device.empty() ? "engine" : device, message);
    if (listener.notice) listener.notice({severity, device, message, clock.nowS()});
    try {
      writer.appendNotice(std::string(toString(severity)) + " " + (device.empty() ? "engine" : device) + ": " + message);
    } catch (const store::StoreError& e) {
      spdlog::error("store: {}", e.what());
    }
  }

  void checkStop() const {
    if (control.cancel.load() || control.pause.load()) throw Interrupted{};
  }

  void decide(const std::string& text) {
    spdlog::info("decision: {}", text);
    if (replaying) return;  // already in the file and announced before the restart
    writer.appendDecision(text);
    if (listener.decision) listener.decision(text);
  }

  // What the rig can do, read from the devices once per run (the ETA re-walks the plan with it
  // whenever the strategy changes the plan, mid-run: no device call there).
  RigLimits limits;
  void reestimate() { estimatedStepS = stepTimesS(steps, *strategy, pairs, limits, config.timing, estimatedFramesS); }
  /// The model's time of a finished step with the frames it really took: what the ETA's rate
  /// compares the clock with (devices slower than the model, faults) — a prediction of the
  /// exposures that was off is not a slow rig, and must not scale every later step.
  double modelTimeDoneS(std::size_t i) const {
    if (i >= estimatedStepS.size()) return 0.0;
    if (steps[i].kind != StepKind::kMeasure) return estimatedStepS[i];
    return estimatedStepS[i] - estimatedFramesS[i] + brrdf::timing::framesS(lastTaken, config.timing.readoutS);
  }
  std::vector<double> estimatedFramesS;
  std::vector<double> lastTaken;  // the exposures of the last measure step

  /// What the strategy said after step i: decisions, steps to measure next or later, the model,
  /// an angle's reconstruction.
  void apply(std::size_t i, FollowUp&& follow) {
    for (const std::string& d : follow.decisions) decide(d);
    if (!replaying)  // a resumed run's warnings are in the file already
      for (const std::string& w : follow.warnings) notice(Severity::kWarning, "", w);
    if (follow.pca && !replaying) writer.writePca(*follow.pca);
    bool changed = false;
    if (follow.planFromHere) {
      steps.erase(steps.begin() + static_cast<std::ptrdiff_t>(i + 1), steps.end());
      steps.insert(steps.end(), follow.planFromHere->begin(), follow.planFromHere->end());
      changed = true;
    }
    if (!follow.measureNext.empty()) {
      steps.insert(steps.begin() + static_cast<std::ptrdiff_t>(i + 1), follow.measureNext.begin(), follow.measureNext.end());
      changed = true;
    }
    if (!follow.measureLater.empty()) {
      steps.insert(steps.end(), follow.measureLater.begin(), follow.measureLater.end());
      changed = true;
    }
    if (changed) {
      for (std::size_t j = 0; j < steps.size(); ++j) steps[j].index = j;  // indices stay positions
      reestimate();
    }
    if (follow.reconstruction) {
      store(*follow.reconstruction);
      if (!replaying && listener.reconstructed) listener.reconstructed(steps[i].turntableDeg, *follow.reconstruction);
    }
  }

  /// Reconstructed pairs go into the table as samples of their bins, marked as such.
  void store(const AngleReconstruction& r) {
    std::set<std::size_t> touched;
    for (Eigen::Index row = 0; row < static_cast<Eigen::Index>(r.pixels.size()); ++row) {
      const std::int32_t bin = currentBins->bin[r.pixels[static_cast<std::size_t>(row)]];
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        if (r.measured[p]) continue;
        const float v = r.values(row, static_cast<Eigen::Index>(p));
        if (!std::isfinite(v)) continue;
        table.addSample(p, static_cast<std::size_t>(bin), v);
        if (reconstructedCount[p].empty()) reconstructedCount[p].assign(table.binCount(), 0);
        ++reconstructedCount[p][static_cast<std::size_t>(bin)];
        touched.insert(p);
      }
    }
    if (!replaying)
      for (std::size_t p : touched) writer.writeTableSlab(p, slabOf(p));
  }
  const BinIndexImage* currentBins = nullptr;

  store::TableSlab slabOf(std::size_t pair) const {
    store::TableSlab slab;
    const std::size_t n = table.binCount();
    slab.mean.resize(n), slab.variance.resize(n), slab.count.resize(n), slab.state.resize(n);
    for (std::size_t b = 0; b < n; ++b) {
      const BinStats s = table.stats(pair, b);
      slab.mean[b] = s.mean, slab.variance[b] = s.variance(), slab.count[b] = s.count;
      slab.state[b] = static_cast<std::uint8_t>(table.state(pair, b));
      // 3: every sample of the bin came from the PCA reconstruction, none was measured.
      if (!reconstructedCount[pair].empty() && s.count > 0 && reconstructedCount[pair][b] == s.count) slab.state[b] = 3;
    }
    return slab;
  }

  /// No further step is planned at this step's angle right now.
  bool lastAtAngle(std::size_t i) const {
    return i + 1 == steps.size() || steps[i + 1].turntableDeg != steps[i].turntableDeg ||
           steps[i + 1].basis != steps[i].basis;
  }

  /// A merged measure step through the pipeline into the table (the angle's bins become the
  /// current ones). Returns the image and the samples binned.
  std::pair<PairImage, std::uint64_t> binStep(std::size_t i, const HdrImage& hdr) {
    const ExecStep& step = steps[i];
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    const AngleGeometry& geometry = pipeline->at(step.turntableDeg);
    mutating = true;  // until the strategy has seen the step (consult): the state is ahead of the file
    currentBins = &geometry.bins;
    PairImage image = pipeline->image(step.turntableDeg, pair, hdr);
    // The calibration target's diagonal images are the camera's per-pixel response (core
    // FlatFieldAccumulator); replayed steps add theirs again, so a resumed session has them all.
    if (plan.strategy == Strategy::kCalibration && pairs[pair].excitationNm == pairs[pair].emissionNm) {
      if (!flatField) flatField.emplace(widthPx, heightPx);
      flatField->add(pair, image.f, image.variance);
    }
    const std::uint64_t samples = table.accumulate(pair, geometry.bins.bin, image.f, hdr.flags);
    if (!replaying) writer.writeTableSlab(pair, slabOf(pair));
    return {std::move(image), samples};
  }

  /// The strategy's turn after a step is in the file: what it learns, decides and asks for.
  /// (After the step's record: a crash in between replays the step and decides again, quietly.)
  void consult(std::size_t i, const HdrImage& hdr, const PairImage& image, const std::vector<double>& exposuresUs) {
    const ExecStep step = steps[i];
    const MeasuredStep measured{step, hdr, image, pipeline->at(step.turntableDeg), exposuresUs, lastAtAngle(i)};
    apply(i, strategy->stepDone(measured));
    mutating = false;
  }

  // --- steps -----------------------------------------------------------------------------------

  void checkDisk() {
    struct statvfs fs{};
    if (statvfs(writer.path().parent_path().c_str(), &fs) != 0) return;
    const std::uint64_t freeBytes = static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize;
    if (freeBytes < config.minFreeBytes)
      throw Fault{"store", "the disk holding " + writer.path().parent_path().string() + " has " +
                               std::to_string(freeBytes >> 20) + " MiB free, below storage.min_free_mb = " +
                               std::to_string(config.minFreeBytes >> 20)};
  }

  /// The sensor's dark current from the longest dark frame (mean above black / exposure).
  double darkRateDnPerS() const {
    if (darks.empty()) return 0.0;
    const auto& [us, frame] = *darks.rbegin();
    double sum = 0;
    for (std::uint16_t v : frame) sum += v;
    const double mean = sum / static_cast<double>(frame.size()) - config.noise.blackLevelDn;
    return std::max(0.0, mean / (us * 1e-6));
  }

  void runDarkStep(const ExecStep& step) {
    if (config.rig.ledWheel.darkSlot == 0)
      throw Fault{"led_wheel", "the rig config names no dark slot (led_wheel.dark_slot): no dark frames"};
    const double startS = clock.nowS();
    const std::uint64_t first = writer.summary().frameCount;
    devices.moveTo(step.turntableDeg);  // as the estimate has it: the series is taken at the first angle
    devices.selectSlot(config.rig.ledWheel.darkSlot);
    const DeviceSequencer::ReadBack readBack = devices.readBack();
    std::map<double, std::vector<std::uint16_t>> taken;
    for (double us : step.exposuresUs) {
      checkStop();
      hal::Frame frame = devices.snap(us, widthPx, heightPx);
      store::FrameRecord rec{.step = step.index, .pairIndex = -1, .turntableDeg = devices.atDeg(), .exposureUs = us,
                             .dark = true, .cameraFrameId = frame.frameId, .rigTimeS = clock.nowS()};
      recordReadBack(rec, frame, readBack);
      writer.appendFrame(rec, frame.pixels);
      taken[us] = std::move(frame.pixels);
    }
    mutating = true;
    writer.appendStep({.step = step.index, .pairIndex = -1, .turntableDeg = devices.atDeg(), .firstFrame = first,
                       .frameCount = static_cast<std::uint32_t>(step.exposuresUs.size()),
                       .rigTimeStartS = startS, .rigTimeEndS = clock.nowS(), .samples = 0});
    darks = std::move(taken);
    mutating = false;
    if (!replaying) checkDarkModel();
  }

  /// This session's dark frames against the calibration's dark model: a mean difference of more
  /// than kDarkDriftDn says the sensor is warmer (or colder) than when it was calibrated, light
  /// leaks in, or it is another camera — worth knowing before a night of frames.
  void checkDarkModel() {
    if (!config.radiometric || config.radiometric->darkOffsetDn.empty()) return;
    const RadiometricCalibration& cal = *config.radiometric;
    if (cal.flatWidthPx != widthPx || cal.flatHeightPx != heightPx) return;
    for (const auto& [us, frame] : darks) {
      double sum = 0.0;
      for (std::size_t i = 0; i < frame.size(); ++i)
        sum += frame[i] - (double{cal.darkOffsetDn[i]} + double{cal.darkRateDnPerS[i]} * us * 1e-6);
      const double drift = sum / static_cast<double>(frame.size());
      if (std::abs(drift) > kDarkDriftDn) {
        char text[256];
        std::snprintf(text, sizeof text,
                      "dark frames at %.0f µs average %+.1f DN from the calibration's dark model (more than %.0f DN): the sensor's "
                      "temperature, a light leak or another camera; the session subtracts its own darks",
                      us, drift, kDarkDriftDn);
        notice(Severity::kWarning, "camera", text);
      }
    }
  }
  static constexpr double kDarkDriftDn = 2.0;

  /// The per-frame attributes of the file (areaDetector's NDAttributes): what the camera says
  /// it exposed and its temperature, per frame; what the filters and the wheel said, per step.
  void recordReadBack(store::FrameRecord& rec, const hal::Frame& frame, const DeviceSequencer::ReadBack& readBack) {
    rec.exposureSetUs = frame.exposureUs > 0 ? frame.exposureUs : store::FrameRecord::kUnknown;
    rec.cameraTemperatureC = devices.cameraTemperatureC();
    rec.illuminationNm = readBack.illuminationNm;
    rec.detectionNm = readBack.detectionNm;
    rec.ledSlot = readBack.ledSlot;
  }

  /// Exposes a bracket of `exposures` into `merger`, each frame journalled as it arrives with
  /// what the devices said after the step's pair was selected (`readBack`).
  void expose(const ExecStep& step, const std::vector<double>& exposures, HdrMerger& merger,
              const DeviceSequencer::ReadBack& readBack) {
    for (double us : exposures) {
      checkStop();
      auto dark = darks.find(us);
      if (dark == darks.end()) throw Fault{"", "no dark frame of " + std::to_string(us) + " µs was taken"};
      hal::Frame frame = devices.snap(us, widthPx, heightPx);
      store::FrameRecord rec{.step = step.index, .pairIndex = step.pairIndex, .turntableDeg = step.turntableDeg,
                             .exposureUs = us, .dark = false, .cameraFrameId = frame.frameId, .rigTimeS = clock.nowS()};
      recordReadBack(rec, frame, readBack);
      writer.appendFrame(rec, frame.pixels);
      merger.add(frame.pixels, dark->second, us);
    }
  }

  // --- the turntable-angle check (rig config turntable.angle_tolerance_deg) ---------------------

  /// What the images said about the angle the table last moved to.
  struct AngleCheck {
    double deg = std::nan("");      // the angle this is about
    bool settled = false;           // verified (or the run paused): no further checks here
    bool reHomed = false;           // found off once already, re-homed and measured again
    std::size_t storedUnchecked = 0;  // steps stored here while no image could tell
    int fits = 0;                     // images fitted here (the check gives up after kMaxAngleFits)
    std::string lastReason;         // why the last image could not tell
    /// An image found the angle off where a second look is needed before pausing (steps already
    /// stored here, or re-homed once): what it said, until another pair's image confirms or refutes it.
    std::string unconfirmedOff;
  } angleCheck;

  enum class AngleVerdict { kVerified, kUnknown, kOff };
  /// What the terminator model itself may be off by on a glossy coat, beyond its fit's σ: the RMS
  /// error of fluorescent-orange's clean checks at 50–120° (docs/calibration.md, tuned on seeds
  /// 1–20 of `brrdf-study --angle-check`, evaluated on seeds 101–120).
  static constexpr double kAngleModelFloorDeg = 0.02;
  static constexpr int kMaxAngleFits = 4;

  static std::string degrees(double deg, int decimals) {
    char text[32];
    std::snprintf(text, sizeof text, "%.*f°", decimals, deg);
    return text;
  }

  /// Journals one fit of a geometric check (/checks), whatever it concluded.
  void recordCheck(store::GeometricCheck check) {
    if (replaying) return;
    check.rigTimeS = clock.nowS();
    writer.appendCheck(check);
  }

  /// Measures the table's angle from the merged image of a step at it, once per move until an
  /// image can tell; nothing of the step is stored yet.
  AngleVerdict checkAngle(const ExecStep& step, const HdrImage& hdr) {
    const double tolerance = config.rig.turntable.angleToleranceDeg;
    if (!(tolerance > 0.0)) return AngleVerdict::kVerified;
    if (angleCheck.deg != step.turntableDeg) {
      angleCheck = AngleCheck{};
      angleCheck.deg = step.turntableDeg;
    }
    if (angleCheck.settled) return AngleVerdict::kVerified;
    // Fits are not free (~0.4 s at 255×192, 1.8 s at the full sensor): an angle whose images keep
    // failing to tell gets kMaxAngleFits of them, then is reported "not verified".
    if (angleCheck.fits >= kMaxAngleFits + (angleCheck.unconfirmedOff.empty() ? 0 : 2)) return AngleVerdict::kUnknown;
    const std::optional<TurntableAngleEstimate> e =
        config.turntableAngleEstimator
            ? config.turntableAngleEstimator(pipeline->rigAt(step.turntableDeg), hdr.radianceDnPerS, hdr.varianceDn2PerS2)
            : estimateTurntableAngle(pipeline->rigAt(step.turntableDeg), hdr.radianceDnPerS, hdr.varianceDn2PerS2);
    if (e) ++angleCheck.fits;
    if (e && listener.angleMeasured) listener.angleMeasured(step.turntableDeg, *e);
    if (!e) {
      angleCheck.lastReason = "too little of the terminator in view, or too little light on it";
      return AngleVerdict::kUnknown;
    }
    using Verdict = store::GeometricCheck::Verdict;
    const auto record = [&](Verdict verdict, double sigma) {
      recordCheck({.step = step.index, .turntableDeg = step.turntableDeg, .kind = store::GeometricCheck::Kind::kTurntableAngle,
                   .verdict = verdict, .measuredDeg = e->betaDeg, .errorDeg = e->betaDeg - step.turntableDeg, .sigmaDeg = sigma,
                   .toleranceDeg = tolerance, .points = e->pixels, .fitQuality = e->reducedChi2});
    };
    if (e->reducedChi2 > 3.0) {  // the shading model does not describe this image: no evidence either way
      record(Verdict::kInconclusive, e->sigmaDeg);
      char why[96];
      std::snprintf(why, sizeof why, "the terminator model does not fit the image (χ²/dof = %.1f)", e->reducedChi2);
      angleCheck.lastReason = why;
      return AngleVerdict::kUnknown;
    }
    const double error = e->betaDeg - step.turntableDeg;
    const std::string measured = "the images put the light at " +
                                 (e->atSearchBound ? "≥ " + degrees(std::abs(error), 1) + " off"
                                                   : degrees(e->betaDeg, 3) + " ± " + degrees(e->sigmaDeg, 3)) +
                                 " (" + std::to_string(e->pixels) + " terminator pixels)";
    // Off: beyond the tolerance, and the commanded angle rejected at 5σ (a likelihood ratio, so a
    // faint image whose flat χ² drifts to the search bound is no evidence).
    const bool nominalRejected = e->chi2RiseAtNominal > 25.0 * std::max(1.0, e->reducedChi2);
    // The fit's σ with the model's own floor (kAngleModelFloorDeg) in quadrature: off only when
    // the error is beyond the tolerance by 3σ, verified only when it is within it by 3σ — the
    // zone between is inconclusive, and the next image at the angle tries again.
    const double sigma = std::hypot(e->sigmaDeg, kAngleModelFloorDeg);
    const bool beyond = e->atSearchBound ? nominalRejected : nominalRejected && std::abs(error) - 3.0 * sigma > tolerance;
    const Verdict verdict = beyond ? Verdict::kOff : std::abs(error) + 3.0 * sigma > tolerance ? Verdict::kInconclusive : Verdict::kWithin;
    record(verdict, sigma);
    if (verdict == Verdict::kOff) {
      lastAngleError = measured + ": " + degrees(std::abs(error), 3) + " off, beyond turntable.angle_tolerance_deg = " +
                       degrees(tolerance, 3);
      return AngleVerdict::kOff;
    }
    if (verdict == Verdict::kInconclusive) {
      angleCheck.lastReason = measured + ", not within " + degrees(tolerance, 3) + " by 3σ (σ with the model's " +
                              degrees(kAngleModelFloorDeg, 2) + " floor)";
      return AngleVerdict::kUnknown;
    }
    angleCheck.settled = true;
    decide("turntable at " + degrees(step.turntableDeg, 2) + ": " + measured + (angleCheck.reHomed ? " after re-homing" : "") +
           ", within " + degrees(tolerance, 3) +
           (angleCheck.unconfirmedOff.empty()
                ? std::string()
                : " (an earlier image here, " + angleCheck.unconfirmedOff +
                      ", was not confirmed: the terminator model failed on that image, not the table)"));
    angleCheck.unconfirmedOff.clear();
    return AngleVerdict::kVerified;
  }
  std::string lastAngleError;

  // --- the sphere-position check (rig config geometry.sphere_tolerance_deg) ---------------------

  /// What the images said about where the sphere stands at the angle the table last moved to.
  struct SphereCheck {
    double deg = std::nan("");
    bool settled = false;             // verified here: no further checks at this angle
    std::size_t storedUnchecked = 0;  // steps stored here while no image could tell
    int fits = 0;
    std::string lastReason;
  } sphereCheck;

  /// Measures where the sphere is from the merged image of a step, once per angle until an image
  /// can tell. Throws Fault{"sample"} when the normals the config implies are off beyond the
  /// tolerance: re-homing cannot cure a sphere off the axis or a wrong principal point.
  void checkSphere(const ExecStep& step, const HdrImage& hdr) {
    const double tolerance = config.rig.geometry.sphereToleranceDeg;
    if (!(tolerance > 0.0)) return;
    if (sphereCheck.deg != step.turntableDeg) {
      sphereCheck = SphereCheck{};
      sphereCheck.deg = step.turntableDeg;
    }
    if (sphereCheck.settled || sphereCheck.fits >= kMaxAngleFits) return;
    const RigGeometry nominal = pipeline->rigAt(step.turntableDeg);
    const std::optional<SpherePositionEstimate> e = estimateSpherePosition(nominal, hdr.radianceDnPerS, hdr.varianceDn2PerS2);
    if (!e) {
      sphereCheck.lastReason = "too little of the sphere's outline lit";
      return;
    }
    ++sphereCheck.fits;
    if (listener.sphereMeasured) listener.sphereMeasured(step.turntableDeg, *e);
    char measured[256];
    std::snprintf(measured, sizeof measured,
                  "the outline (%zu points, %.0f° of lit limb) puts the sphere %.3f mm across the line of sight "
                  "(%.2f px) and %.2f ± %.2f mm along it from where the rig config has it: normals turned by %.3f° ± %.3f°",
                  e->edgePoints, e->arcDeg, e->tiltDeg * std::numbers::pi / 180.0 * nominal.sphereRadiusMm, e->lateralOffsetPx,
                  e->depthOffsetMm, e->sigmaDepthMm, e->tiltDeg, e->sigmaTiltDeg);
    const double sigma = e->sigmaTiltDeg;  // with the pixel grid's floor (core/sphere_check.hpp)
    using Verdict = store::GeometricCheck::Verdict;
    const Verdict verdict = stored(verdictOf(e->tiltDeg, sigma, tolerance));
    recordCheck({.step = step.index, .turntableDeg = step.turntableDeg, .kind = store::GeometricCheck::Kind::kSpherePosition,
                 .verdict = verdict,
                 .measuredDeg = e->tiltDeg, .errorDeg = e->tiltDeg, .sigmaDeg = sigma, .toleranceDeg = tolerance,
                 .points = e->edgePoints, .fitQuality = e->rmsResidualPx, .lateralOffsetPx = e->lateralOffsetPx,
                 .depthOffsetMm = e->depthOffsetMm});
    if (verdict == Verdict::kOff) {
      throw Fault{"sample", "at " + degrees(step.turntableDeg, 2) + " " + measured + ", beyond geometry.sphere_tolerance_deg = " +
                                degrees(tolerance, 3) + ": centre the sphere on the turntable axis, or correct the camera's "
                                "principal_x_px / principal_y_px / focal_px, then resume (sphere_tolerance_deg = 0 measures "
                                "without the check)" +
                                (sphereCheck.storedUnchecked > 0 ? "; " + std::to_string(sphereCheck.storedUnchecked) +
                                                                       " steps stored at this angle before an image could tell are suspect"
                                                                 : "")};
    }
    if (verdict == Verdict::kInconclusive) {
      sphereCheck.lastReason = std::string(measured) + ", not within " + degrees(tolerance, 3) + " by 3σ";
      return;
    }
    sphereCheck.settled = true;
    decide("sphere at " + degrees(step.turntableDeg, 2) + ": " + measured + ", within " + degrees(tolerance, 3));
  }

  static store::GeometricCheck::Verdict stored(CheckVerdict v) {
    using Verdict = store::GeometricCheck::Verdict;
    return v == CheckVerdict::kWithin ? Verdict::kWithin : v == CheckVerdict::kOff ? Verdict::kOff : Verdict::kInconclusive;
  }

  // --- the light-position check (CALIBRATION plans; rig config geometry.light_tolerance_deg) ----

  /// Images fitted per angle: each costs ~0.2 s at 255×192, and the elevation is known to
  /// ~0.01° after a few.
  static constexpr int kMaxLightFitsPerAngle = 4;
  std::optional<LightPositionAccumulator> lightPosition;
  std::map<double, int> lightFits;

  /// Fits where the light stands to a CALIBRATION plan's diagonal image (the target's brightest,
  /// its shading the model's simplest), journals the fit, and adds it to the session's figure.
  void measureLight(const ExecStep& step, const HdrImage& hdr) {
    const hal::GeometrySection& g = config.rig.geometry;
    const WavelengthPair& pair = pairs[static_cast<std::size_t>(step.pairIndex)];
    if (plan.strategy != Strategy::kCalibration || !(g.lightToleranceDeg > 0.0) || pair.excitationNm != pair.emissionNm) return;
    int& fits = lightFits[step.turntableDeg];
    if (fits >= kMaxLightFitsPerAngle) return;
    const RigGeometry nominal = pipeline->rigAt(step.turntableDeg);
    const std::optional<LightPositionEstimate> e = estimateLightPosition(nominal, hdr.radianceDnPerS, hdr.varianceDn2PerS2);
    if (!e || e->reducedChi2 > 3.0) return;  // the shading model does not describe this image
    ++fits;
    if (!lightPosition) lightPosition.emplace(g.lightElevationDeg, g.lightDistanceMm, g.sphereRadiusMm, g.lightToleranceDeg);
    lightPosition->add(step.turntableDeg, *e);
    const double capConfigured = terminatorCapDeg(g.sphereRadiusMm, g.lightDistanceMm);
    const double sigmaE = std::hypot(e->sigmaElevationDeg, LightPositionAccumulator::kElevationFloorDeg);
    const double sigmaC = std::hypot(e->sigmaCapDeg, LightPositionAccumulator::kCapFloorDeg);
    const double errorE = e->elevationDeg - g.lightElevationDeg, errorC = e->capDeg - capConfigured;
    using Kind = store::GeometricCheck::Kind;
    recordCheck({.step = step.index, .turntableDeg = step.turntableDeg, .kind = Kind::kLightElevation,
                 .verdict = stored(verdictOf(errorE, sigmaE, g.lightToleranceDeg)), .measuredDeg = e->elevationDeg,
                 .errorDeg = errorE, .sigmaDeg = sigmaE, .toleranceDeg = g.lightToleranceDeg, .points = e->pixels,
                 .fitQuality = e->reducedChi2});
    recordCheck({.step = step.index, .turntableDeg = step.turntableDeg, .kind = Kind::kLightDistance,
                 .verdict = stored(verdictOf(errorC, sigmaC, g.lightToleranceDeg)), .measuredDeg = e->capDeg,
                 .errorDeg = errorC, .sigmaDeg = sigmaC, .toleranceDeg = g.lightToleranceDeg, .points = e->pixels,
                 .fitQuality = e->reducedChi2, .depthOffsetMm = e->distanceMm - g.lightDistanceMm});
  }

  /// The session's figure for the light: journalled (turntable_deg NaN), said, and a warning
  /// naming the config key when it is off. nullopt when no image could tell.
  std::optional<LightPositionSummary> concludeLight() {
    if (!lightPosition) {
      if (plan.strategy == Strategy::kCalibration && config.rig.geometry.lightToleranceDeg > 0.0)
        decide("light position: not measured — no diagonal image showed enough of the terminator (it is behind the rim at small angles)");
      return std::nullopt;
    }
    const std::optional<LightPositionSummary> r = lightPosition->result();
    if (!r) return r;
    using Kind = store::GeometricCheck::Kind;
    const std::uint64_t last = steps.empty() ? 0 : steps.back().index;
    const double all = std::numeric_limits<double>::quiet_NaN();
    recordCheck({.step = last, .turntableDeg = all, .kind = Kind::kLightElevation, .verdict = stored(r->elevation),
                 .measuredDeg = r->elevationDeg, .errorDeg = r->elevationDeg - r->configuredElevationDeg,
                 .sigmaDeg = r->sigmaElevationDeg, .toleranceDeg = r->toleranceDeg, .points = r->images});
    recordCheck({.step = last, .turntableDeg = all, .kind = Kind::kLightDistance, .verdict = stored(r->distance),
                 .measuredDeg = r->capDeg, .errorDeg = r->capDeg - r->configuredCapDeg, .sigmaDeg = r->sigmaCapDeg,
                 .toleranceDeg = r->toleranceDeg, .points = r->images, .depthOffsetMm = r->distanceMm - r->configuredDistanceMm});
    char text[512];
    std::snprintf(text, sizeof text,
                  "light position: %zu image%s at %zu angle%s put the light at elevation %.3f° ± %.3f° (rig config "
                  "light_elevation_deg = %.3f°: %s) and %.0f ± %.0f mm from the sphere (light_distance_mm = %.0f: its largest "
                  "effect on the incident direction %.3f° ± %.3f°, %s), tolerance %.3f°",
                  r->images, r->images == 1 ? "" : "s", r->angles, r->angles == 1 ? "" : "s", r->elevationDeg,
                  r->sigmaElevationDeg, r->configuredElevationDeg, verdictName(r->elevation),
                  r->distanceMm, r->sigmaDistanceMm, r->configuredDistanceMm, r->capDeg - r->configuredCapDeg, r->sigmaCapDeg,
                  verdictName(r->distance), r->toleranceDeg);
    decide(text);
    if (r->elevation == CheckVerdict::kOff || r->distance == CheckVerdict::kOff) {
      std::string fix;
      if (r->elevation == CheckVerdict::kOff)
        fix += "light_elevation_deg = " + degrees(r->elevationDeg, 2) + " measured, " + degrees(r->configuredElevationDeg, 2) + " configured";
      if (r->distance == CheckVerdict::kOff) {
        char d[160];
        std::snprintf(d, sizeof d, "%slight_distance_mm = %.0f ± %.0f measured, %.0f configured", fix.empty() ? "" : "; ",
                      r->distanceMm, r->sigmaDistanceMm, r->configuredDistanceMm);
        fix += d;
      }
      notice(Severity::kWarning, "light",
             "the light does not stand where the rig config has it (" + fix + ", beyond geometry.light_tolerance_deg = " +
                 degrees(r->toleranceDeg, 3) + " by 3σ): the table's directions are off by as much; measure the lamp's "
                 "position, correct [geometry] in the rig config and calibrate again");
    }
    return r;
  }

  /// A pair's step is done: its record, ending now (a step is done iff it is in /steps).
  void appendStepRecord(const ExecStep& step, std::uint64_t firstFrame, std::size_t frames, double startS, std::uint64_t samples) {
    writer.appendStep({.step = step.index, .pairIndex = step.pairIndex, .turntableDeg = step.turntableDeg,
                       .firstFrame = firstFrame, .frameCount = static_cast<std::uint32_t>(frames),
                       .rigTimeStartS = startS, .rigTimeEndS = clock.nowS(), .samples = samples});
  }

  /// A probe survey step: its one frame journalled and merged, shown to the strategy's metering;
  /// no check, no bins (a 16 ms frame averaged into the bins would only add noise).
  void runSurveyStep(std::size_t i) {
    const ExecStep& step = steps[i];
    const double startS = clock.nowS();
    const std::uint64_t first = writer.summary().frameCount;
    devices.moveTo(step.turntableDeg);
    devices.selectPair(pairs[static_cast<std::size_t>(step.pairIndex)]);
    HdrMerger merger(widthPx, heightPx, config.noise);
    expose(step, step.exposuresUs, merger, devices.readBack());
    const HdrImage hdr = merger.result();
    mutating = true;
    appendStepRecord(step, first, step.exposuresUs.size(), startS, 0);
    strategy->surveyed(step, hdr, pipeline->at(step.turntableDeg));
    mutating = false;
  }

  void runMeasureStep(std::size_t i) {
    const ExecStep step = steps[i];  // a copy: the strategy may insert steps
    const double startS = clock.nowS();
    std::uint64_t first = writer.summary().frameCount;
    std::vector<double> taken;
    HdrImage hdr;
    for (;;) {
      devices.moveTo(step.turntableDeg);
      devices.selectPair(pairs[static_cast<std::size_t>(step.pairIndex)]);
      const DeviceSequencer::ReadBack readBack = devices.readBack();  // once per step: nothing moves within it
      taken = strategy->firstExposures(step, darkRateDnPerS());
      HdrMerger merger(widthPx, heightPx, config.noise);
      expose(step, taken, merger, readBack);
      hdr = merger.result();
      // Closed loop: what the merge still misses, measured within the step.
      for (;;) {
        const std::vector<double> more = strategy->moreExposures(step, taken, hdr, pipeline->at(step.turntableDeg));
        if (more.empty()) break;
        expose(step, more, merger, readBack);
        taken.insert(taken.end(), more.begin(), more.end());
        hdr = merger.result();
      }
      // Where the sphere is first: the terminator model assumes the config's sphere.
      checkSphere(step, hdr);
      if (checkAngle(step, hdr) != AngleVerdict::kOff) break;
      const std::string at = "at " + degrees(step.turntableDeg, 2) + " " + lastAngleError;
      if (angleCheck.reHomed || angleCheck.storedUnchecked > 0) {
        // One image is a suspicion, two are evidence: the terminator model can fail on one pair's
        // shading (a material it does not describe there), and a night's run must not pause on
        // that. This step is stored like one no image could tell of; the next pair's image here
        // confirms (pause) or refutes it — a real offset is in every image at the angle.
        const WavelengthPair& wp = pairs[static_cast<std::size_t>(step.pairIndex)];
        char pair[48];
        std::snprintf(pair, sizeof pair, "%g/%g nm", wp.excitationNm, wp.emissionNm);
        if (angleCheck.unconfirmedOff.empty()) {
          angleCheck.unconfirmedOff = std::string("pair ") + pair + "'s, " + lastAngleError;
          angleCheck.lastReason = "an image put it off, not yet confirmed by another";
          break;
        }
        throw Fault{"turntable", at + (angleCheck.reHomed ? " again after re-homing" : "") +
                                     " (pair " + std::string(pair) + "; confirmed: an earlier image here, " + angleCheck.unconfirmedOff + ")" +
                                     (angleCheck.storedUnchecked > 0
                                          ? "; " + std::to_string(angleCheck.storedUnchecked) +
                                                " steps stored at this angle before an image could tell are suspect"
                                          : "") +
                                     ": the table does not stand where its encoder says — check the coupling and the "
                                     "home sensor, then resume (angle_tolerance_deg = 0 measures without the check)"};
      }
      const std::uint64_t dropped = writer.discardIncompleteStep();
      notice(Severity::kWarning, "turntable",
             at + "; the step's " + std::to_string(dropped) + " frames are dropped, the turntable re-homed and the angle measured again");
      devices.home();
      angleCheck.reHomed = true;
      first = writer.summary().frameCount;
    }
    measureLight(step, hdr);
    const auto computeStart = std::chrono::steady_clock::now();
    const auto [image, samples] = binStep(i, hdr);
    if (listener.measured) listener.measured(step, image);
    appendStepRecord(step, first, taken.size(), startS, samples);
    lastTaken = taken;
    if (!angleCheck.settled && config.rig.turntable.angleToleranceDeg > 0.0) {
      ++angleCheck.storedUnchecked;
      if (lastAtAngle(i) && !angleCheck.unconfirmedOff.empty())
        throw Fault{"turntable", "at " + degrees(step.turntableDeg, 2) + " an image put the table off (" + angleCheck.unconfirmedOff +
                                     ") and no other image here could confirm or refute it; the " +
                                     std::to_string(angleCheck.storedUnchecked) +
                                     " steps stored at this angle are suspect: check the coupling and the home sensor, "
                                     "then resume (angle_tolerance_deg = 0 measures without the check)"};
      if (lastAtAngle(i)) {
        const std::string what = "at " + degrees(step.turntableDeg, 2) + ": not verified — none of the " +
                                 std::to_string(angleCheck.storedUnchecked) + " images here could tell (" + angleCheck.lastReason + ")";
        // Found off once and re-homed, then never confirmed: the steps here may still be off.
        if (angleCheck.reHomed)
          notice(Severity::kWarning, "turntable", what + " after it was found off and re-homed: the steps at this angle may be off");
        else
          decide("turntable " + what);
      }
    }
    if (!sphereCheck.settled && config.rig.geometry.sphereToleranceDeg > 0.0) {
      ++sphereCheck.storedUnchecked;
      if (lastAtAngle(i))
        decide("sphere at " + degrees(step.turntableDeg, 2) + ": not verified — none of the " +
               std::to_string(sphereCheck.storedUnchecked) + " images here could tell (" + sphereCheck.lastReason + ")");
    }
    consult(i, hdr, image, taken);
    // What replaying this step would cost: reading and merging its frames, then the same binning
    // and decisions (their time measured here; the light fit is not replayed).
    lastStepReplayS = std::chrono::duration<double>(std::chrono::steady_clock::now() - computeStart).count() +
                      static_cast<double>(taken.size()) * static_cast<double>(widthPx) * heightPx * kReplaySPerFramePixel;
  }
  double lastStepReplayS = 0.0;

  /// Rebuilds the in-memory state (darks, table, the strategy's decisions and steps) from the
  /// steps the file says are done, from step `from` on (the state before it restored from the
  /// checkpoint), checking each against the plan as it unfolds.
  void replay(const std::vector<store::StepRecord>& done, std::size_t from) {
    replaying = true;
    for (std::size_t i = from; i < done.size(); ++i) {
      const store::StepRecord& s = done[i];
      // A dark step's angle is where the table was: NaN (after the homing) in files written before
      // the series moved to the first angle; the pair and the index identify it.
      if (i >= steps.size() || s.step != steps[i].index || s.pairIndex != steps[i].pairIndex ||
          (s.pairIndex >= 0 && s.turntableDeg != steps[i].turntableDeg))
        throw Fault{"store", "step " + std::to_string(i) + " in the file does not match the plan"};
      if (s.pairIndex < 0) {
        for (std::uint32_t j = 0; j < s.frameCount; ++j) {
          const std::uint64_t index = s.firstFrame + j;
          darks[writer.frameRecord(index).exposureUs] = writer.framePixels(index);
        }
        continue;
      }
      HdrMerger merger(widthPx, heightPx, config.noise);
      std::vector<double> exposures;
      for (std::uint32_t j = 0; j < s.frameCount; ++j) {
        const std::uint64_t index = s.firstFrame + j;
        const store::FrameRecord rec = writer.frameRecord(index);
        exposures.push_back(rec.exposureUs);
        auto dark = darks.find(rec.exposureUs);
        if (dark == darks.end())
          throw Fault{"store", "frame " + std::to_string(index) + " has no dark frame of its exposure in the file"};
        merger.add(writer.framePixels(index), dark->second, rec.exposureUs);
      }
      const HdrImage hdr = merger.result();
      if (steps[i].kind == StepKind::kSurvey) {
        strategy->surveyed(steps[i], hdr, pipeline->at(steps[i].turntableDeg));
        continue;
      }
      const auto [image, samples] = binStep(i, hdr);
      (void)samples;
      consult(i, hdr, image, exposures);
    }
    replaying = false;
  }

  // --- the resume checkpoint (store/resume_checkpoint.hpp, docs/file-format.md) ----------------------

  /// What replaying one frame costs per pixel (reading it from the file and merging it), measured
  /// by brrdf-daemon-bench --only resume on the machine of docs/performance.md: the checkpoint
  /// policy's estimate of a step's replay time adds it to the step's measured binning and decisions.
  static constexpr double kReplaySPerFramePixel = 25e-9;
  /// A checkpoint once replaying the steps since the last would take config.resumeCheckpointS,
  /// but not sooner than that after the last one, nor sooner than kCheckpointWriteFactor × the
  /// last write took (the writes stay a small share of the disk's time, whatever the state's size).
  static constexpr double kCheckpointWriteFactor = 4.0;

  std::unique_ptr<store::CheckpointWriter> checkpoints;
  std::uint64_t configDigest = 0;
  std::uint64_t stateSteps = 0;         // the file's steps the in-memory state reflects
  std::uint64_t checkpointedSteps = 0;  // the steps the last checkpoint covers
  double replaySinceCheckpointS = 0.0;  // what replaying the steps since it would cost (estimate)
  std::chrono::steady_clock::time_point lastCheckpointAt{};
  bool mutating = false;                // within a step's update of the state (not a checkpoint's moment)

  /// Everything the steps so far built that a replay of their frames builds again, apart from the
  /// strategy's (saveState / loadState).
  template <class Archive>
  void visitState(Archive& a) {
    a(steps, table, reconstructedCount, darks, flatField);
  }
  /// What only a live run learns (a replay does not fit the light again): kept by a checkpoint.
  template <class Archive>
  void visitLiveState(Archive& a) {
    a(lightPosition, lightFits);
  }

  /// The replayable state into `w` (what verifyResumeCheckpoint compares), then with `live` what
  /// only a live run learned.
  void saveState(StateWriter& w, bool live) {
    visitState(w);
    strategy->saveState(w);
    if (live) visitLiveState(w);
  }
  std::vector<std::uint8_t> stateBytes() {
    StateWriter w;
    saveState(w, false);
    return w.release();
  }

  /// Reads stateBytes() (and, `live`, what visitLiveState adds after it).
  void loadStateBytes(std::span<const std::uint8_t> bytes, bool live) {
    StateReader r(bytes);
    visitState(r);
    strategy->loadState(r);
    if (live) visitLiveState(r);
    if (!r.atEnd()) throw InvalidInput("checkpoint: " + std::to_string(bytes.size() - r.position()) + " bytes left over");
  }

  /// The checkpoint of the state as it is now (after the file's first stateSteps steps).
  std::vector<std::uint8_t> checkpointBytes() {
    const store::SessionSummary& summary = writer.summary();
    CheckpointHeader header{summary.metadata.sessionId, checkpointBuild(), configDigest, stateSteps,
                            summary.steps.at(stateSteps - 1)};
    StateWriter w;
    w(header);
    saveState(w, true);
    return w.release();
  }

  void submitCheckpoint() {
    if (!checkpoints || mutating || stateSteps == 0 || stateSteps == checkpointedSteps) return;
    if (const std::string error = checkpoints->lastError(); !error.empty())
      spdlog::warn("store: the last resume checkpoint was not written ({}); a resume replays from the one before", error);
    checkpoints->submit(checkpointBytes());
    checkpointedSteps = stateSteps;
    replaySinceCheckpointS = 0.0;
    lastCheckpointAt = std::chrono::steady_clock::now();
  }

  /// After a finished step: a checkpoint when replaying what came since the last one would cost
  /// more than the budget.
  void maybeCheckpoint(double stepReplayS) {
    replaySinceCheckpointS += stepReplayS;
    const double budgetS = config.resumeCheckpointS;
    if (budgetS > 0.0) {
      if (replaySinceCheckpointS < budgetS) return;
      const double sinceS = std::chrono::duration<double>(std::chrono::steady_clock::now() - lastCheckpointAt).count();
      if (sinceS < std::max(budgetS, kCheckpointWriteFactor * checkpoints->lastWriteS())) return;
    }
    submitCheckpoint();
  }

  /// A paused (or faulted) run leaves a checkpoint of everything it did: its resume replays nothing.
  void checkpointOnStop() {
    if (!checkpoints) return;
    try {
      submitCheckpoint();
      checkpoints->wait();
    } catch (const std::exception& e) {
      spdlog::warn("store: no resume checkpoint at the stop ({})", e.what());
    }
  }

  /// The state from the session's checkpoint when it matches the file; returns the steps it
  /// covers (0: none usable, `why` says why when there was one).
  std::uint64_t restoreCheckpoint(const std::vector<store::StepRecord>& done, std::string& why) {
    const store::CheckpointRead read = store::readCheckpoint(writer.path());
    if (!read.ok()) {
      why = read.why;
      return 0;
    }
    try {
      StateReader r(read.payload);
      CheckpointHeader h;
      r(h);
      if (h.sessionId != writer.summary().metadata.sessionId) why = "it is of session " + h.sessionId;
      else if (h.build != checkpointBuild()) why = "it was written by build " + h.build + ", this is " + checkpointBuild();
      else if (h.configDigest != configDigest) why = "it was written under another rig config, sensor model, plan or calibration";
      else if (h.steps == 0 || h.steps > done.size())
        why = "it covers " + std::to_string(h.steps) + " steps, the file has " + std::to_string(done.size());
      else if (!sameStep(h.last, done[h.steps - 1]))
        why = "step " + std::to_string(h.steps - 1) + " in the file is not the one it was written after";
      if (!why.empty()) return 0;
      const std::span<const std::uint8_t> state = read.payload.subspan(r.position());
      loadStateBytes(state, true);
      return h.steps;
    } catch (const std::exception& e) {
      why = e.what();
      resetState();
      return 0;
    }
  }

  /// The state of a run that has measured nothing (after a checkpoint that could not be read).
  void resetState() {
    strategy = makeStrategy(plan, pairs, config);
    planInitialSteps();
    table = BinnedTable{pairs.size(), binning.resolution()};
    reconstructedCount.assign(pairs.size(), {});
    darks.clear(), flatField.reset(), lightPosition.reset(), lightFits.clear(), lastTaken.clear();
  }

  /// The dark series, then what the strategy plans at the start.
  void planInitialSteps() {
    steps = expandPlan(plan, pairs);
    steps.resize(1);  // the dark series; the strategy plans the rest
    for (ExecStep& e : strategy->initialSteps()) steps.push_back(std::move(e));
    for (std::size_t j = 0; j < steps.size(); ++j) steps[j].index = j;
  }

  /// Everything a run sets up before its first step (or replay), from the sensor's size.
  void prepare(const hal::SensorInfo& info) {
    widthPx = info.widthPx, heightPx = info.heightPx;
    const store::SessionMetadata& meta = writer.summary().metadata;
    if (meta.frameWidthPx != widthPx || meta.frameHeightPx != heightPx)
      throw Fault{"camera", "is " + std::to_string(widthPx) + "×" + std::to_string(heightPx) + " but the session was created at " +
                                std::to_string(meta.frameWidthPx) + "×" + std::to_string(meta.frameHeightPx)};
    pipeline = std::make_unique<StepPipeline>(config.rig.geometry, widthPx, heightPx, binning, config.noise);
    if (config.calibration) pipeline->setCalibration(config.calibration);
    if (config.radiometric) useRadiometricCalibration(*config.radiometric);
    // A calibration that cannot be fitted must not measure for hours first.
    if (plan.strategy == Strategy::kCalibration) (void)spectralModelOf(config.rig).bandSet(pairs, calibrationGrid());
    limits = rigLimitsOf(rig, config);
    planInitialSteps();
    configDigest = checkpointConfigDigest(config, meta, binning.resolution());
  }

  /// The in-memory state after the file's `done` steps: from the checkpoint and the steps after
  /// it, else from every step's frames. Says how it was rebuilt (and how long it took).
  void rebuild(const std::vector<store::StepRecord>& done, const hal::SensorInfo& info) {
    const auto t0 = std::chrono::steady_clock::now();
    std::string why;
    const std::uint64_t restored = done.empty() ? 0 : restoreCheckpoint(done, why);
    replay(done, restored);
    if (restored > 0 && config.verifyResumeCheckpoint) verifyAgainstReplay(done, info);
    reestimate();
    stateSteps = done.size();
    checkpointedSteps = restored;
    lastCheckpointAt = std::chrono::steady_clock::now();
    if (done.empty()) return;
    submitCheckpoint();  // what was replayed need not be again (nothing when the checkpoint covered it all)
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char took[64];
    std::snprintf(took, sizeof took, "%.2f s", seconds);
    const std::size_t replayed = done.size() - restored;
    std::string how = restored > 0 ? "the state from the checkpoint after step " + std::to_string(restored) + ", " +
                                         std::to_string(replayed) + " step" + (replayed == 1 ? "" : "s") + " replayed from their frames"
                                   : "every step replayed from its frames" + (why.empty() ? std::string(" (no checkpoint)")
                                                                                          : " (checkpoint not used: " + why + ")");
    notice(Severity::kInfo, "", "resuming at step " + std::to_string(done.size()) + " of " + std::to_string(steps.size()) + ": " + how +
                                    " in " + took);
  }

  /// EngineConfig::verifyResumeCheckpoint: the whole file replayed a second time, compared byte
  /// for byte with the state the checkpoint gave; a difference is reported and the replay's state taken.
  void verifyAgainstReplay(const std::vector<store::StepRecord>& done, const hal::SensorInfo& info) {
    Run check(rig, config, writer, plan, control, EngineListener{});
    check.shadow = true;
    check.prepare(info);
    check.replay(done, 0);
    const std::vector<std::uint8_t> mine = stateBytes(), replayed = check.stateBytes();
    if (mine == replayed) {
      notice(Severity::kInfo, "store", "resume checkpoint verified: the state it gave equals a replay of all " +
                                           std::to_string(done.size()) + " steps (" + std::to_string(mine.size()) + " bytes)");
      return;
    }
    std::size_t at = 0;
    while (at < mine.size() && at < replayed.size() && mine[at] == replayed[at]) ++at;
    notice(Severity::kWarning, "store", "the resume checkpoint's state differs from a replay of the file (" + std::to_string(mine.size()) +
                                            " vs " + std::to_string(replayed.size()) + " bytes, first difference at byte " +
                                            std::to_string(at) + "): continuing from the replay");
    loadStateBytes(replayed, false);  // what only the live run learned stays as it is
  }

  /// The rig time still to go after `done` steps: the model's for the steps left (later ones
  /// the strategy expects included), corrected by the measured rate once a few steps are done
  /// (faults, slow devices).
  double etaS(std::uint64_t done) const {
    double remaining = 0.0;
    for (std::size_t i = done; i < estimatedStepS.size(); ++i) remaining += estimatedStepS[i];
    const double rate = estimatedDoneS > 0 && spentS > 0 ? spentS / estimatedDoneS : 1.0;
    return remaining * std::clamp(rate, 0.2, 5.0);
  }

  void report(std::uint64_t done) {
    if (!listener.progress) return;
    ProgressEvent p;
    p.stepsDone = done;
    p.stepsTotal = steps.size();
    p.rigTimeSpentS = spentS;
    p.etaS = etaS(done);
    listener.progress(p);
  }

  /// After a METERED plan's probe survey: the plan's first prediction (the estimate at creation
  /// is the ladder's upper bound), journalled so the file says what was expected and why.
  void decideAfterSurvey(std::size_t last) {
    std::size_t surveyed = 0;
    for (std::size_t i = 0; i <= last; ++i) surveyed += steps[i].kind == StepKind::kSurvey ? 1 : 0;
    char text[640];
    std::snprintf(text, sizeof text,
                  "probe survey of %zu pairs at %s: the plan is predicted to take %.2f h of rig time (%.2f h of it done), "
                  "each step metered on its pair's probe%s; the estimate at creation is the whole ladder's upper bound",
                  surveyed, degrees(steps[last].turntableDeg, 2).c_str(), (spentS + etaS(last + 1)) / 3600.0, spentS / 3600.0,
                  strategy->predictedLaterSteps().empty() ? "" : " and the steered angles guessed until the model is built");
    decide(text);
  }

  RunResult run() {
    try {
      const hal::SensorInfo info = devices.sensorInfo();
      prepare(info);
      if (const std::uint64_t dropped = writer.discardIncompleteStep())
        notice(Severity::kInfo, "store", "dropped " + std::to_string(dropped) + " frames of an interrupted step; it is measured again");
      const std::vector<store::StepRecord> done = writer.summary().steps;
      checkpoints = std::make_unique<store::CheckpointWriter>(writer.path());
      rebuild(done, info);
      for (const store::StepRecord& s : done) spentS += s.rigTimeEndS - s.rigTimeStartS;
      for (std::size_t i = 0; i < done.size() && i < estimatedStepS.size(); ++i) estimatedDoneS += estimatedStepS[i];

      // Re-home and push every setting: after a restart nothing about the devices is known.
      devices.home();
      report(done.size());
      for (std::size_t i = done.size(); i < steps.size(); ++i) {
        checkStop();
        checkDisk();
        const double before = clock.nowS();
        lastStepReplayS = 0.0;
        if (steps[i].kind == StepKind::kDarkSeries) runDarkStep(steps[i]);
        else if (steps[i].kind == StepKind::kSurvey) runSurveyStep(i);
        else runMeasureStep(i);
        stateSteps = i + 1;
        maybeCheckpoint(lastStepReplayS);
        spentS += clock.nowS() - before;
        estimatedDoneS += modelTimeDoneS(i);
        if (strategy->predictionsLearn()) reestimate();
        report(i + 1);
        if (steps[i].kind == StepKind::kSurvey && (i + 1 == steps.size() || steps[i + 1].kind != StepKind::kSurvey))
          decideAfterSurvey(i);
      }
      // Bins no sample reached are filled from their neighbours and stay marked as filled.
      std::vector<std::size_t> withData;
      for (std::size_t p = 0; p < pairs.size(); ++p)
        if (table.hasData(p)) withData.push_back(p);
      fillInParallel(withData);
      writeFinishedTable(withData);
      for (const std::string& d : strategy->finish()) decide(d);
      RunResult finished{RunOutcome::kDone, "all " + std::to_string(steps.size()) + " steps measured"};
      if (plan.strategy == Strategy::kCalibration) finished.calibration = fitCalibration();
      checkpoints->remove();  // done: nothing left to resume
      return finished;
    } catch (const Interrupted&) {
      if (control.cancel.load()) {
        if (checkpoints) checkpoints->remove();
        return {RunOutcome::kCancelled, ""};
      }
      checkpointOnStop();
      return {RunOutcome::kPaused, "paused on request", true};
    } catch (const Fault& f) {
      const std::string reason = (f.device.empty() ? std::string("engine") : f.device) + ": " + f.message;
      notice(Severity::kError, f.device, f.message);
      checkpointOnStop();
      return {RunOutcome::kPaused, reason};
    } catch (const store::StoreError& e) {
      notice(Severity::kError, "store", e.what());
      checkpointOnStop();
      return {RunOutcome::kPaused, std::string("store: ") + e.what()};
    } catch (const std::exception& e) {
      notice(Severity::kError, "", e.what());
      if (checkpoints) checkpoints->remove();
      return {RunOutcome::kFailed, std::string("engine: ") + e.what()};
    }
  }

  /// The calibration's scale for the plan's pairs (by wavelength), and whether its crosstalk
  /// correction applies: only when the plan measures exactly the calibration's pairs.
  void useRadiometricCalibration(const RadiometricCalibration& cal) {
    std::vector<double> scale(pairs.size());
    crosstalkApplies = cal.excitationNm.size() == pairs.size();
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const std::optional<std::size_t> c = cal.pairIndex(pairs[p].excitationNm, pairs[p].emissionNm);
      if (!c)
        throw brrdf::InvalidInput("calibration: no scale for pair (" + std::to_string(pairs[p].excitationNm) + ", " +
                           std::to_string(pairs[p].emissionNm) + ") nm — the calibration measured other pairs; calibrate with this plan's grid");
      scale[p] = cal.scale(static_cast<Eigen::Index>(*c));
      crosstalkApplies = crosstalkApplies && *c == p;  // the correction reads the calibration's rows
    }
    pipeline->setCalibration([scale = std::move(scale)](std::size_t p) { return scale[p]; });
    if (!cal.flatField.empty()) {
      if (cal.flatWidthPx == widthPx && cal.flatHeightPx == heightPx) {
        pipeline->setFlatField(cal.flatField);
      } else {
        notice(Severity::kWarning, "camera", "calibration: its flat field is " + std::to_string(cal.flatWidthPx) + "×" +
                                                 std::to_string(cal.flatHeightPx) + ", this session's frames are " +
                                                 std::to_string(widthPx) + "×" + std::to_string(heightPx) +
                                                 ": not applied (calibrate at this size for a flat-fielded table)");
      }
    }
    if (!crosstalkApplies)
      notice(Severity::kWarning, "", "calibration: the plan measures " + std::to_string(pairs.size()) + " of the calibration's " +
                                         std::to_string(cal.excitationNm.size()) +
                                         " pairs, so the table is scaled but not corrected for crosstalk (that needs every diagonal pair)");
  }
  bool crosstalkApplies = false;

  /// The finished table into the file: with a calibration, every bin's off-diagonal entries less
  /// the crosstalk of its own diagonal (core correctCrosstalk), the diagonal's noise carried into
  /// the variance. The in-memory table stays as measured (uncorrected), so a resume replays the
  /// same data.
  void writeFinishedTable(const std::vector<std::size_t>& withData) {
    std::vector<store::TableSlab> slabs(pairs.size());
    for (std::size_t p : withData) slabs[p] = slabOf(p);
    if (config.radiometric && crosstalkApplies) {
      const std::size_t n = table.binCount();
      std::vector<float> values(pairs.size()), variances(pairs.size());
      std::size_t binsCorrected = 0, binsLeft = 0;
      for (std::size_t b = 0; b < n; ++b) {
        bool anyOff = false;
        for (std::size_t p = 0; p < pairs.size(); ++p) {
          const bool known = !slabs[p].mean.empty() && slabs[p].state[b] != static_cast<std::uint8_t>(BinState::kEmpty);
          values[p] = known ? slabs[p].mean[b] : std::numeric_limits<float>::quiet_NaN();
          variances[p] = known ? slabs[p].variance[b] : std::numeric_limits<float>::quiet_NaN();
          anyOff = anyOff || (known && pairs[p].excitationNm != pairs[p].emissionNm);
        }
        if (!anyOff) continue;
        if (correctCrosstalk(*config.radiometric, values, variances) > 0) ++binsLeft;
        else ++binsCorrected;
        for (std::size_t p = 0; p < pairs.size(); ++p)
          if (!slabs[p].mean.empty() && std::isfinite(values[p])) slabs[p].mean[b] = values[p], slabs[p].variance[b] = variances[p];
      }
      std::ostringstream d;
      d << "crosstalk: the table's off-diagonal entries less the reflected light the filters leak into them (leakage "
        << config.radiometric->leakage << " fitted by the calibration), " << binsCorrected << " bins corrected";
      if (binsLeft > 0) d << ", " << binsLeft << " left as measured (a diagonal pair had no value there)";
      decide(d.str());
    }
    if (config.radiometric) addScaleUncertainty(slabs, withData);
    for (std::size_t p : withData) writer.writeTableSlab(p, slabs[p]);
  }

  /// The calibration's own uncertainty into every bin's variance: f = m / s, so f² (σ_s / s)² is
  /// added — common to every bin of the pair (it does not shrink with the bin's samples).
  void addScaleUncertainty(std::vector<store::TableSlab>& slabs, const std::vector<std::size_t>& withData) const {
    const RadiometricCalibration& cal = *config.radiometric;
    for (const std::size_t p : withData) {
      const std::optional<std::size_t> row = cal.pairIndex(pairs[p].excitationNm, pairs[p].emissionNm);
      if (!row) continue;
      const double s = cal.scale(static_cast<Eigen::Index>(*row)), varS = cal.scaleVariance(static_cast<Eigen::Index>(*row));
      if (!(s > 0.0) || !(varS > 0.0)) continue;
      const double relative = varS / (s * s);
      store::TableSlab& slab = slabs[p];
      for (std::size_t b = 0; b < slab.mean.size(); ++b)
        if (std::isfinite(slab.mean[b]) && std::isfinite(slab.variance[b]))
          slab.variance[b] = static_cast<float>(slab.variance[b] + double{slab.mean[b]} * slab.mean[b] * relative);
    }
  }

  std::optional<FlatFieldAccumulator> flatField;

  /// A CALIBRATION plan's table into the calibration, its figures as a decision.
  std::shared_ptr<const RadiometricCalibration> fitCalibration() {
    RadiometricCalibration fitted = calibrationFromTable(table, pairs, config.rig);
    if (flatField && !darks.empty()) {
      const FlatFieldAccumulator::Result flat = flatField->result();
      std::vector<double> exposures;
      std::vector<std::vector<std::uint16_t>> frames;
      for (const auto& [us, frame] : darks) exposures.push_back(us), frames.push_back(frame);
      DarkModel dark = fitDarkModel(exposures, frames);
      fitted.flatWidthPx = widthPx, fitted.flatHeightPx = heightPx;
      fitted.flatField = flat.response, fitted.flatPixels = flat.pixels, fitted.flatRms = flat.rms;
      fitted.darkOffsetDn = std::move(dark.offsetDn), fitted.darkRateDnPerS = std::move(dark.rateDnPerS);
      std::ostringstream d;
      d << "flat field: the camera's response over the " << flat.pixels << " pixels the target lit, " << flat.rms * 100.0
        << " % RMS; dark model from " << exposures.size() << " exposures";
      decide(d.str());
    }
    fitted.lightPosition = concludeLight();
    auto cal = std::make_shared<const RadiometricCalibration>(std::move(fitted));
    double lo = cal->scale.minCoeff(), hi = cal->scale.maxCoeff();
    std::ostringstream d;
    d << "calibration: " << pairs.size() << " pairs on " << config.rig.calibrationTarget.name << " (ρ "
      << config.rig.calibrationTarget.reflectance << (config.rig.calibrationTarget.reflectanceSpectrum.empty() ? "" : ", certified spectrum")
      << "); scale " << lo << "…" << hi << " DN/s per sr⁻¹; leakage " << cal->leakage << " fitted (rig config: " << cal->nominalLeakage
      << ")";
    if (cal->sideLobeLevel > 0.0 && cal->sideLobeLevel != cal->nominalSideLobeLevel)
      d << ", filter side lobes " << cal->sideLobeLevel << " of the peak at " << cal->sideLobeOffsetFwhm << " FWHM fitted (rig config: "
        << cal->nominalSideLobeLevel << ")";
    d << ", the reference's off-diagonal entries " << cal->crosstalkResidualSigma << " σ RMS from the crosstalk model over "
      << cal->crosstalkPairsUsed << " pairs";
    decide(d.str());
    if (const std::optional<std::string> w = crosstalkWarning(cal->crosstalkResidualSigma, cal->crosstalkPairsUsed, "this calibration")) notice(Severity::kWarning, "calibration", *w);
    return cal;
  }

  /// The fill of the table's empty bins, one pair per task on every core: the pairs are
  /// independent (each touches only its own slab), and their diffusion solves are the costliest
  /// thing a session does after its last frame (≈ 25 ms a pair at 32³, 170 pairs).
  void fillInParallel(const std::vector<std::size_t>& pairsToFill) {
    const std::size_t workers =
        std::min<std::size_t>(pairsToFill.size(), std::max(1u, std::min(8u, std::thread::hardware_concurrency())));
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    std::mutex failureMutex;
    const auto work = [&] {
      for (std::size_t i; (i = next.fetch_add(1)) < pairsToFill.size();) {
        try {
          table.fillEmpty(pairsToFill[i]);
        } catch (...) {
          std::lock_guard lock(failureMutex);
          if (!failure) failure = std::current_exception();
        }
      }
    };
    std::vector<std::thread> threads;
    for (std::size_t w = 1; w < workers; ++w) threads.emplace_back(work);
    work();
    for (std::thread& t : threads) t.join();
    if (failure) std::rethrow_exception(failure);
  }
};

RunResult RunEngine::run(store::SessionWriter& writer, const PlanSpec& plan, RunControl& control,
                         const EngineListener& listener) {
  try {
    Run r(rig_, config_, writer, plan, control, listener);
    return r.run();
  } catch (const std::exception& e) {
    return {RunOutcome::kFailed, std::string("engine: ") + e.what()};
  }
}

}  // namespace brrdf::acquisition
