// engine.cpp — the run engine: steps on the HAL, merge, bin, journal.
#include "brrdf/daemon/engine.hpp"

#include <sys/statvfs.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>

#include <spdlog/spdlog.h>

#include "brrdf/core/geometry.hpp"
#include "brrdf/core/hdr.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/rusinkiewicz.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/daemon/adaptive.hpp"

namespace brrdf::daemon {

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

RigLimits rigLimitsOf(hal::Rig& rig, const DaemonConfig& config) {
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

RunEngine::RunEngine(hal::Rig& rig, const DaemonConfig& config) : rig_(rig), config_(config) {}

namespace {

/// A device fault the engine could not recover from: the session pauses with this reason.
struct Fault {
  std::string device;
  std::string message;
};

/// The run was asked to stop (pause or cancel) in the middle of a step.
struct Interrupted {};

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

/// The model's rig time of every step, walked in order from the default start.
std::vector<double> stepTimesS(const std::vector<ExecStep>& steps, const PairSet& pairs, const RigLimits& limits,
                               const TimingModel& timing) {
  std::vector<double> out;
  RigState state = defaultStart(limits);
  for (const ExecStep& step : steps) out.push_back(stepTimeS(step, state, pairs, limits, timing));
  return out;
}

}  // namespace

struct RunEngine::Run {
  Run(hal::Rig& r, const DaemonConfig& c, store::SessionWriter& w, const PlanSpec& p, RunControl& rc, const EngineListener& l)
      : rig(r), config(c), writer(w), plan(p), control(rc), listener(l) {}
  hal::Rig& rig;
  const DaemonConfig& config;
  store::SessionWriter& writer;
  const PlanSpec& plan;
  RunControl& control;
  const EngineListener& listener;

  PairSet pairs = pairSetOf(plan.grid);
  std::vector<ExecStep> steps = expandPlan(plan, pairs);
  RigClock clock{rig};
  AngularBinning binning{static_cast<int>(plan.tableResolution != 0 ? plan.tableResolution : config.tableResolution)};
  BinnedTable table{pairs.size(), binning.resolution()};
  std::map<double, std::vector<std::uint16_t>> darks;  // exposure (µs) → dark frame
  int widthPx = 0, heightPx = 0;

  // The adaptive strategies: the model, and the current non-basis angle's measured images.
  AdaptivePlanner planner{plan, pairs};
  std::map<std::size_t, PairImage> angleImages;
  std::set<double> fullyMeasuredAngles;
  std::vector<std::vector<std::uint32_t>> reconstructedCount = std::vector<std::vector<std::uint32_t>>(pairs.size());
  bool replaying = false;  // rebuilding from the file: no decisions or slabs written again

  // What the devices are known to be at; NaN / −1 = unknown, so the next use pushes it.
  double atDeg = kNan, illuminationNm = kNan, detectionNm = kNan;
  int wheelSlot = -1;
  double exposureUs = kNan;

  // Geometry of the angle the cache holds.
  double viewDeg = kNan;
  BinIndexImage bins;
  std::vector<float> geometric;  // cosθi·(d₀/d)² per pixel; 0 = not a sample

  // Rig time spent on done steps (from the file) and the estimate's view of them, for the ETA.
  double spentS = 0.0, estimatedDoneS = 0.0;

  void notice(Severity severity, const std::string& device, const std::string& message) {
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

  /// Runs a device call, retrying recoverable failures (config.retries times) with a warning
  /// each; an alarm is reset before the retry. Throws Fault when it still fails.
  template <typename Call>
  auto device(const std::string& name, const std::string& what, Call&& call) {
    for (int attempt = 0;; ++attempt) {
      auto result = call();
      if (result.ok()) return result;
      const hal::Error& e = result.error();
      const bool last = attempt >= config.retries || e.code == hal::ErrorCode::kOutOfRange ||
                        e.code == hal::ErrorCode::kConfig || e.code == hal::ErrorCode::kNotInitialised;
      if (last) throw Fault{name, what + ": " + e.what()};
      notice(Severity::kWarning, name, what + " failed (" + e.what() + "); retry " + std::to_string(attempt + 1) +
                                           " of " + std::to_string(config.retries));
      if (e.code == hal::ErrorCode::kAlarm && rig.turntable()) (void)rig.turntable()->resetAlarm();
      checkStop();
    }
  }

  hal::Turntable& turntable() {
    if (!rig.turntable()) throw Fault{"turntable", "not connected: " + reportOf("turntable")};
    return *rig.turntable();
  }
  hal::TunableFilter& filter(bool illumination) {
    hal::TunableFilter* f = illumination ? rig.illuminationFilter() : rig.detectionFilter();
    const char* role = illumination ? "illumination filter" : "detection filter";
    if (!f) throw Fault{illumination ? "illumination_filter" : "detection_filter", std::string("not connected: ") + reportOf(role)};
    return *f;
  }
  hal::LedWheel& wheel() {
    if (!rig.ledWheel()) throw Fault{"led_wheel", "not connected: " + reportOf("LED wheel")};
    return *rig.ledWheel();
  }
  hal::Camera& camera() {
    if (!rig.camera()) throw Fault{"camera", "not connected: " + reportOf("camera")};
    return *rig.camera();
  }
  std::string reportOf(const std::string& role) const {
    for (const hal::DeviceReport& r : rig.reports())
      if (r.role == role) return r.detail;
    return "not in the rig";
  }

  // --- devices ---------------------------------------------------------------------------------

  void home() {
    const auto timeout = millisecondsOf(config.rig.turntable.moveTimeoutS);
    (void)device("turntable", "homing", [&] { return turntable().home(); });
    (void)device("turntable", "waiting for the homing to finish", [&] { return turntable().waitUntilInPosition(timeout); });
    atDeg = kNan;
  }

  void moveTo(double deg) {
    if (atDeg == deg) return;
    atDeg = kNan;
    const auto timeout = millisecondsOf(config.rig.turntable.moveTimeoutS);
    (void)device("turntable", "moving to " + std::to_string(deg) + "°", [&] {
      hal::Status s = turntable().moveTo(deg);
      return s.ok() ? turntable().waitUntilInPosition(timeout) : s;
    });
    atDeg = deg;
  }

  void selectSlot(int slot) {
    if (wheelSlot == slot) return;
    wheelSlot = -1;
    const auto timeout = millisecondsOf(config.rig.ledWheel.moveTimeoutS);
    (void)device("led_wheel", "selecting slot " + std::to_string(slot), [&] { return wheel().select(slot, timeout); });
    wheelSlot = slot;
  }

  void tune(bool illumination, double nm) {
    double& known = illumination ? illuminationNm : detectionNm;
    if (known == nm) return;  // a re-tune to the same band still costs a settle on a VariSpec
    known = kNan;
    const double timeoutS = illumination ? config.rig.illuminationFilter.settleTimeoutS : config.rig.detectionFilter.settleTimeoutS;
    const auto timeout = millisecondsOf(timeoutS);
    (void)device(illumination ? "illumination_filter" : "detection_filter", "tuning to " + std::to_string(nm) + " nm",
           [&] { return filter(illumination).tune(nm, timeout); });
    known = nm;
  }

  void selectPair(const WavelengthPair& pair) {
    const double filterMinNm = filter(true).range().minNm;
    hal::Result<int> slot = config.rig.slotForExcitation(pair.excitationNm, filterMinNm);
    if (!slot.ok()) throw Fault{"led_wheel", slot.error().what()};
    selectSlot(slot.value());
    if (slot.value() == config.rig.ledWheel.openSlot) tune(true, pair.excitationNm);
    tune(false, pair.emissionNm);
  }

  hal::Frame snap(double us) {
    if (exposureUs != us) {
      exposureUs = kNan;
      (void)device("camera", "setting the exposure to " + std::to_string(us) + " µs", [&] { return camera().setExposureUs(us); });
      exposureUs = us;
    }
    const auto timeout = frameTimeout(config.rig, us);
    hal::Result<hal::Frame> frame = device("camera", "a frame at " + std::to_string(us) + " µs", [&] { return camera().snap(timeout); });
    if (frame->widthPx != widthPx || frame->heightPx != heightPx)
      throw Fault{"camera", "delivered a " + std::to_string(frame->widthPx) + "×" + std::to_string(frame->heightPx) +
                                " frame; the session is " + std::to_string(widthPx) + "×" + std::to_string(heightPx)};
    return std::move(frame).value();
  }

  // --- geometry --------------------------------------------------------------------------------

  RigGeometry geometryAt(double deg) const {
    const hal::GeometrySection& g = config.rig.geometry;
    RigGeometry r{.sphereRadiusMm = g.sphereRadiusMm,
                  .sphereCentreMm = Eigen::Vector3d(0, 0, g.cameraDistanceMm),
                  .camera = {.focalPx = g.focalPx, .principalXPx = widthPx / 2.0, .principalYPx = heightPx / 2.0,
                             .widthPx = widthPx, .heightPx = heightPx},
                  .lightDistanceMm = g.lightDistanceMm,
                  .lightElevationDeg = g.lightElevationDeg,
                  .betaDeg = deg};
    return r;
  }

  void ensureView(double deg) {
    if (viewDeg == deg) return;
    const RigGeometry geometry = geometryAt(deg);
    bins = computeBinIndexImage(geometry, binning);
    const SphereView view = computeSphereView(geometry);
    const Eigen::Vector3d centre = geometry.sphereCentreMm, light = geometry.lightPositionMm();
    const double d0 = (light - centre).squaredNorm();
    geometric.assign(bins.bin.size(), 0.0f);
    for (std::size_t i = 0; i < bins.bin.size(); ++i) {
      if (!view.mask[i] || bins.bin[i] < 0) continue;
      const Eigen::Vector3d n = view.normal[i].cast<double>();
      const double cosI = n.dot(view.wi[i].cast<double>()), cosO = n.dot(view.wo[i].cast<double>());
      // Grazing pixels carry almost no light and divide by ~0: the outermost rim is left out.
      if (cosI < 0.05 || cosO < 0.05) {
        bins.bin[i] = -1;
        continue;
      }
      const Eigen::Vector3d point = centre + geometry.sphereRadiusMm * n;
      geometric[i] = static_cast<float>(cosI * d0 / (light - point).squaredNorm());
    }
    viewDeg = deg;
  }

  /// Merged radiance → the table (uncalibrated: DN/s per unit of cosθi·(d₀/d)²), and to the
  /// adaptive planner (basis images; the selected pairs' images of a non-basis angle).
  std::uint64_t binStep(const ExecStep& step, const HdrImage& hdr) {
    ensureView(step.turntableDeg);
    PairImage image;
    image.f.assign(hdr.radianceDnPerS.size(), 0.0f);
    image.variance.assign(hdr.radianceDnPerS.size(), std::numeric_limits<float>::infinity());
    for (std::size_t i = 0; i < image.f.size(); ++i) {
      if (!(geometric[i] > 0)) continue;
      image.f[i] = hdr.radianceDnPerS[i] / geometric[i];
      if (hdr.flags[i] == kHdrValid) image.variance[i] = hdr.varianceDn2PerS2[i] / (geometric[i] * geometric[i]);
    }
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    const std::uint64_t samples = table.accumulate(pair, bins.bin, image.f, hdr.flags);
    if (planner.adaptive()) {
      if (step.basis) planner.addBasisImage(step.turntableDeg, pair, image, bins.bin);
      else if (planner.built()) angleImages[pair] = std::move(image);
    }
    return samples;
  }

  void decide(const std::string& text) {
    spdlog::info("decision: {}", text);
    if (replaying) return;  // already in the file and announced before the restart
    writer.appendDecision(text);
    if (listener.decision) listener.decision(text);
  }

  /// What an adaptive plan decides after step i: the model after the last basis step; a
  /// non-basis angle's reconstruction (or its full measurement) after its last step.
  void afterStep(std::size_t i) {
    if (!planner.adaptive() || steps[i].kind != StepKind::kMeasure) return;
    const ExecStep& s = steps[i];
    const bool lastOfGroup = i + 1 == steps.size() || steps[i + 1].turntableDeg != s.turntableDeg || steps[i + 1].basis != s.basis;
    if (!lastOfGroup) return;
    if (s.basis) {
      if (i + 1 < steps.size() && steps[i + 1].basis) return;  // more basis angles to come
      for (const std::string& d : planner.buildModel()) decide(d);
      if (!replaying) {
        store::PcaRecord pca;
        const std::size_t P = pairs.size();
        pca.mean.assign(planner.model().mean.data(), planner.model().mean.data() + P);
        const Eigen::MatrixXd b = planner.model().basis(planner.rank());
        for (Eigen::Index c = 0; c < b.cols(); ++c)
          for (Eigen::Index r = 0; r < b.rows(); ++r) pca.basis.push_back(b(r, c));
        for (std::size_t c = 0; c < planner.rank(); ++c) pca.eigenvalues.push_back(planner.model().eigenvalues[static_cast<Eigen::Index>(c)]);
        for (std::size_t p : planner.selectedPairs()) pca.selectedPairs.push_back(static_cast<std::int32_t>(p));
        writer.writePca(pca);
      }
      std::vector<std::int32_t> chosen;
      for (std::size_t p : planner.selectedPairs()) chosen.push_back(static_cast<std::int32_t>(p));
      std::sort(chosen.begin(), chosen.end());  // excitation-major: the illumination filter moves least
      for (double deg : plan.turntableDeg) {
        if (std::find(plan.basisDeg.begin(), plan.basisDeg.end(), deg) != plan.basisDeg.end()) continue;
        for (ExecStep& e : stepsForAngle(deg, chosen, plan.bracket, steps.size())) steps.push_back(std::move(e));
      }
      estimatedStepS = stepTimesS(steps, pairs, rigLimitsOf(rig, config), config.timing);
      return;
    }
    if (!planner.built() || fullyMeasuredAngles.count(s.turntableDeg)) return;
    ensureView(s.turntableDeg);
    AdaptivePlanner::AngleResult r = planner.reconstructAngle(s.turntableDeg, angleImages, bins.bin);
    for (const std::string& d : r.decisions) decide(d);
    if (r.measureFully) {
      // Measure the angle's other pairs right after this step (indices stay positions).
      fullyMeasuredAngles.insert(s.turntableDeg);
      std::vector<std::int32_t> rest;
      for (std::size_t p = 0; p < pairs.size(); ++p)
        if (!angleImages.count(p)) rest.push_back(static_cast<std::int32_t>(p));
      std::vector<ExecStep> extra = stepsForAngle(s.turntableDeg, rest, plan.bracket, i + 1);
      steps.insert(steps.begin() + static_cast<std::ptrdiff_t>(i + 1), extra.begin(), extra.end());
      for (std::size_t j = i + 1; j < steps.size(); ++j) steps[j].index = j;
      estimatedStepS = stepTimesS(steps, pairs, rigLimitsOf(rig, config), config.timing);
      angleImages.clear();
      return;
    }
    // The reconstructed pairs go into the table as samples of their bins, marked as such.
    std::set<std::size_t> touched;
    for (Eigen::Index row = 0; row < static_cast<Eigen::Index>(r.pixels.size()); ++row) {
      const std::int32_t bin = bins.bin[r.pixels[static_cast<std::size_t>(row)]];
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        if (angleImages.count(p)) continue;  // measured here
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
    angleImages.clear();
  }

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

  // --- metered brackets -------------------------------------------------------------------------

  /// Per pair, the merged rates (DN/s) of the sphere's pixels the last time it was measured
  /// (≤ 20 000 of them): what the next angle's bracket is metered on.
  std::map<std::size_t, std::vector<float>> lastRates;
  double diffuseLevelDnPerS = 0.0;  // the brightest diagonal pair's median rate so far
  std::uint64_t meteredSteps = 0, meteredFrames = 0;

  void remember(const ExecStep& step, const HdrImage& hdr) {
    if (plan.bracket.kind != BracketKind::kMetered) return;
    ensureView(step.turntableDeg);
    std::vector<float> rates;
    std::size_t valid = 0;
    for (std::int32_t b : bins.bin) valid += b >= 0 ? 1 : 0;
    const std::size_t stride = std::max<std::size_t>(1, valid / 20000);
    std::size_t seen = 0;
    for (std::size_t i = 0; i < bins.bin.size(); ++i)
      if (bins.bin[i] >= 0 && seen++ % stride == 0)
        // A clipped pixel's rate is a lower bound; it still tells the meter "bright".
        rates.push_back(std::isfinite(hdr.radianceDnPerS[i]) ? hdr.radianceDnPerS[i] : 0.0f);
    const auto pair = static_cast<std::size_t>(step.pairIndex);
    if (pairs[pair].isDiagonal() && !rates.empty()) {
      std::vector<float> sorted = rates;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      diffuseLevelDnPerS = std::max(diffuseLevelDnPerS, double{sorted[sorted.size() / 2]});
    }
    lastRates[pair] = std::move(rates);
  }

  /// The exposures of a step: the plan's fixed bracket, or for METERED the cheapest subset of
  /// the ladder that meets snr / floor on the rates this pair had at its previous angle
  /// (core/metering.hpp); a pair's first measurement probes with the whole ladder.
  std::vector<double> exposuresFor(const ExecStep& step) {
    if (plan.bracket.kind != BracketKind::kMetered) return step.exposuresUs;
    auto known = lastRates.find(static_cast<std::size_t>(step.pairIndex));
    if (known == lastRates.end() || known->second.empty()) return step.exposuresUs;
    MeteringTarget target;
    target.snr = plan.bracket.snr;
    target.floorRateDnPerS = plan.bracket.floorFraction * diffuseLevelDnPerS;
    target.maxExposureUs = step.exposuresUs.back();
    target.readoutS = config.timing.readoutS;
    target.darkRateDnPerS = darkRateDnPerS();
    const Bracket b = meterBracket(known->second, ExposureLadder{step.exposuresUs}, config.noise, target);
    ++meteredSteps;
    meteredFrames += b.exposuresUs.size();
    return b.exposuresUs;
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
    moveTo(step.turntableDeg);  // as the estimate has it: the series is taken at the first angle
    selectSlot(config.rig.ledWheel.darkSlot);
    std::map<double, std::vector<std::uint16_t>> taken;
    for (double us : step.exposuresUs) {
      checkStop();
      hal::Frame frame = snap(us);
      store::FrameRecord rec{.step = step.index, .pairIndex = -1, .turntableDeg = atDeg, .exposureUs = us,
                             .dark = true, .cameraFrameId = frame.frameId, .rigTimeS = clock.nowS()};
      writer.appendFrame(rec, frame.pixels);
      taken[us] = std::move(frame.pixels);
    }
    writer.appendStep({.step = step.index, .pairIndex = -1, .turntableDeg = atDeg, .firstFrame = first,
                       .frameCount = static_cast<std::uint32_t>(step.exposuresUs.size()),
                       .rigTimeStartS = startS, .rigTimeEndS = clock.nowS(), .samples = 0});
    darks = std::move(taken);
  }

  void runMeasureStep(const ExecStep& step) {
    const double startS = clock.nowS();
    const std::uint64_t first = writer.summary().frameCount;
    const WavelengthPair& pair = pairs[static_cast<std::size_t>(step.pairIndex)];
    moveTo(step.turntableDeg);
    selectPair(pair);
    const std::vector<double> exposures = exposuresFor(step);
    HdrMerger merger(widthPx, heightPx, config.noise);
    for (double us : exposures) {
      checkStop();
      auto dark = darks.find(us);
      if (dark == darks.end()) throw Fault{"", "no dark frame of " + std::to_string(us) + " µs was taken"};
      hal::Frame frame = snap(us);
      store::FrameRecord rec{.step = step.index, .pairIndex = step.pairIndex, .turntableDeg = step.turntableDeg,
                             .exposureUs = us, .dark = false, .cameraFrameId = frame.frameId, .rigTimeS = clock.nowS()};
      writer.appendFrame(rec, frame.pixels);
      merger.add(frame.pixels, dark->second, us);
    }
    const HdrImage hdr = merger.result();
    remember(step, hdr);
    const std::uint64_t samples = binStep(step, hdr);
    writer.writeTableSlab(static_cast<std::size_t>(step.pairIndex), slabOf(static_cast<std::size_t>(step.pairIndex)));
    writer.appendStep({.step = step.index, .pairIndex = step.pairIndex, .turntableDeg = step.turntableDeg,
                       .firstFrame = first, .frameCount = static_cast<std::uint32_t>(exposures.size()),
                       .rigTimeStartS = startS, .rigTimeEndS = clock.nowS(), .samples = samples});
  }

  /// Rebuilds the in-memory state (darks, table, the adaptive plan's decisions and steps) from
  /// the steps the file says are done, checking each against the plan as it unfolds.
  void replay(const std::vector<store::StepRecord>& done) {
    replaying = true;
    for (std::size_t i = 0; i < done.size(); ++i) {
      const store::StepRecord& s = done[i];
      // A dark step's angle is where the table was: NaN (after the homing) in files written before
      // the series moved to the first angle; the pair and the index identify it.
      if (i >= steps.size() || s.step != steps[i].index || s.pairIndex != steps[i].pairIndex ||
          (s.pairIndex >= 0 && s.turntableDeg != steps[i].turntableDeg))
        throw Fault{"store", "step " + std::to_string(i) + " in the file does not match the plan"};
      spentS += s.rigTimeEndS - s.rigTimeStartS;
      if (s.pairIndex < 0) {
        for (std::uint32_t j = 0; j < s.frameCount; ++j) {
          const std::uint64_t index = s.firstFrame + j;
          darks[writer.frameRecord(index).exposureUs] = writer.framePixels(index);
        }
        continue;
      }
      HdrMerger merger(widthPx, heightPx, config.noise);
      for (std::uint32_t j = 0; j < s.frameCount; ++j) {
        const std::uint64_t index = s.firstFrame + j;
        const store::FrameRecord rec = writer.frameRecord(index);
        auto dark = darks.find(rec.exposureUs);
        if (dark == darks.end()) throw Fault{"store", "frame " + std::to_string(index) + " has no dark frame of its exposure in the file"};
        merger.add(writer.framePixels(index), dark->second, rec.exposureUs);
      }
      const HdrImage hdr = merger.result();
      remember(steps[i], hdr);
      binStep(steps[i], hdr);
      afterStep(i);
    }
    replaying = false;
  }

  void report(std::uint64_t done) {
    if (!listener.progress) return;
    ProgressEvent p;
    p.stepsDone = done;
    p.stepsTotal = steps.size();
    p.rigTimeSpentS = spentS;
    double remaining = 0.0;
    for (std::size_t i = done; i < steps.size(); ++i) remaining += estimatedStepS[i];
    // The measured rate corrects the model once a few steps are done (faults, slow devices).
    const double rate = estimatedDoneS > 0 && spentS > 0 ? spentS / estimatedDoneS : 1.0;
    p.etaS = remaining * std::clamp(rate, 0.2, 5.0);
    listener.progress(p);
  }

  std::vector<double> estimatedStepS;

  RunResult run() {
    try {
      hal::Result<hal::SensorInfo> info = device("camera", "reading the sensor size", [&] { return camera().sensorInfo(); });
      widthPx = info->widthPx, heightPx = info->heightPx;
      const store::SessionMetadata& meta = writer.summary().metadata;
      if (meta.frameWidthPx != widthPx || meta.frameHeightPx != heightPx)
        throw Fault{"camera", "is " + std::to_string(widthPx) + "×" + std::to_string(heightPx) + " but the session was created at " +
                                  std::to_string(meta.frameWidthPx) + "×" + std::to_string(meta.frameHeightPx)};
      estimatedStepS = stepTimesS(steps, pairs, rigLimitsOf(rig, config), config.timing);

      if (const std::uint64_t dropped = writer.discardIncompleteStep())
        notice(Severity::kInfo, "store", "dropped " + std::to_string(dropped) + " frames of an interrupted step; it is measured again");
      const std::vector<store::StepRecord> done = writer.summary().steps;
      replay(done);
      for (std::size_t i = 0; i < done.size() && i < estimatedStepS.size(); ++i) estimatedDoneS += estimatedStepS[i];
      if (!done.empty()) notice(Severity::kInfo, "", "resuming at step " + std::to_string(done.size()) + " of " + std::to_string(steps.size()));

      // Re-home and push every setting: after a restart nothing about the devices is known.
      home();
      report(done.size());
      for (std::size_t i = done.size(); i < steps.size(); ++i) {
        checkStop();
        checkDisk();
        const double before = clock.nowS();
        if (steps[i].kind == StepKind::kDarkSeries) runDarkStep(steps[i]);
        else runMeasureStep(steps[i]);
        spentS += clock.nowS() - before;
        estimatedDoneS += estimatedStepS[i];
        afterStep(i);
        report(i + 1);
      }
      // Bins no sample reached are filled from their neighbours and stay marked as filled.
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        if (!table.hasData(p)) continue;
        table.fillEmpty(p);
        writer.writeTableSlab(p, slabOf(p));
      }
      if (meteredSteps > 0)
        decide("metered brackets: " + std::to_string(meteredSteps) + " steps metered on their pair's previous angle, " +
               std::to_string(meteredFrames) + " frames where the full ladder takes " +
               std::to_string(meteredSteps * plan.bracket.exposuresUs.size()));
      return {RunOutcome::kDone, "all " + std::to_string(steps.size()) + " steps measured"};
    } catch (const Interrupted&) {
      if (control.cancel.load()) return {RunOutcome::kCancelled, ""};
      return {RunOutcome::kPaused, "paused on request", true};
    } catch (const Fault& f) {
      const std::string reason = (f.device.empty() ? std::string("engine") : f.device) + ": " + f.message;
      notice(Severity::kError, f.device, f.message);
      return {RunOutcome::kPaused, reason};
    } catch (const store::StoreError& e) {
      notice(Severity::kError, "store", e.what());
      return {RunOutcome::kPaused, std::string("store: ") + e.what()};
    } catch (const std::exception& e) {
      notice(Severity::kError, "", e.what());
      return {RunOutcome::kFailed, std::string("engine: ") + e.what()};
    }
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

}  // namespace brrdf::daemon
