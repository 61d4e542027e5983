// plan.cpp — plan building, validation, expansion into executable steps and the rig-time
// estimate (the same charges as brrdf-sim's rig-time ledger, without linking the simulator).
#include "brrdf/acquisition/plan.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <utility>

#include "brrdf/core/error.hpp"
#include "brrdf/core/metering.hpp"
#include "brrdf/core/rig_timing.hpp"

namespace brrdf::acquisition {
namespace {

constexpr double kAngleTolDeg = 1e-6;
constexpr double kLedTolNm = 0.5;
constexpr std::size_t kMaxGridSize = 1024;
constexpr unsigned kOursEstimatedPairs = 10;

std::string num(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

std::string at(const std::string& base, std::size_t i) { return base + "[" + std::to_string(i) + "]"; }

FieldError fieldError(std::string field, std::string message) {
  return FieldError{std::move(field), std::move(message)};
}

const char* strategyName(Strategy s) {
  switch (s) {
    case Strategy::kFull: return "FULL";
    case Strategy::kPcaSteered: return "PCA_STEERED";
    case Strategy::kPcaSteeredMetered: return "PCA_STEERED_METERED";
    case Strategy::kOurs: return "OURS";
    case Strategy::kCustom: return "CUSTOM";
    case Strategy::kCalibration: return "CALIBRATION";
    case Strategy::kUnspecified: break;
  }
  return "STRATEGY_UNSPECIFIED";
}

bool knownStrategy(Strategy s) {
  return s == Strategy::kFull || s == Strategy::kPcaSteered || s == Strategy::kPcaSteeredMetered ||
         s == Strategy::kOurs || s == Strategy::kCustom || s == Strategy::kCalibration;
}

bool paperStrategy(Strategy s) { return s == Strategy::kPcaSteered || s == Strategy::kPcaSteeredMetered; }

}  // namespace

bool everyPairEveryAngle(Strategy s) { return s == Strategy::kFull || s == Strategy::kCalibration; }

bool adaptiveStrategy(Strategy s) {
  return s == Strategy::kPcaSteered || s == Strategy::kPcaSteeredMetered || s == Strategy::kOurs;
}

namespace {

bool bracketSet(const BracketSpec& b) {
  return b.kind != BracketKind::kUnspecified || !b.exposuresUs.empty();
}

std::string rangeDeg(const RigLimits& rig) {
  return "[" + num(rig.minDeg) + ", " + num(rig.maxDeg) + "]°";
}

std::optional<FieldError> checkAngle(double deg, const std::string& field, const RigLimits& rig,
                                     const char* what) {
  if (!std::isfinite(deg) || deg < rig.minDeg || deg > rig.maxDeg)
    return fieldError(field, std::string(what) + " " + num(deg) + "° is outside the turntable's limits " +
                                 rangeDeg(rig));
  return std::nullopt;
}

std::optional<FieldError> checkBracket(const BracketSpec& b, const std::string& prefix,
                                       const RigLimits& rig) {
  if (b.kind != BracketKind::kFixed && b.kind != BracketKind::kMetered)
    return fieldError(prefix + ".kind", "the bracket kind must be FIXED or METERED, got " +
                                            std::to_string(static_cast<int>(b.kind)) +
                                            " (KIND_UNSPECIFIED is 0)");
  const std::string ex = prefix + ".exposures_us";
  if (b.exposuresUs.empty()) return fieldError(ex, "the bracket needs at least one exposure, got 0");
  if (b.exposuresUs.size() > kMaxExposuresPerBracket)
    return fieldError(ex, "the bracket has " + std::to_string(b.exposuresUs.size()) +
                              " exposures; at most " + std::to_string(kMaxExposuresPerBracket) +
                              " are allowed");
  for (std::size_t i = 0; i < b.exposuresUs.size(); ++i) {
    const double t = b.exposuresUs[i];
    if (!std::isfinite(t) || !(t > 0.0))
      return fieldError(at(ex, i), "exposure " + num(t) + " µs must be finite and > 0");
    if (t < rig.minExposureUs || t > rig.maxExposureUs)
      return fieldError(at(ex, i), "exposure " + num(t) + " µs is outside the camera's range [" +
                                       num(rig.minExposureUs) + ", " + num(rig.maxExposureUs) + "] µs");
    if (i > 0 && !(t > b.exposuresUs[i - 1]))
      return fieldError(at(ex, i), "exposure " + num(t) + " µs is not greater than the previous one, " +
                                       num(b.exposuresUs[i - 1]) + " µs (exposures must be strictly ascending)");
  }
  if (b.kind == BracketKind::kMetered) {
    if (!std::isfinite(b.snr) || !(b.snr > 0.0))
      return fieldError(prefix + ".snr", "a METERED bracket needs snr > 0, got " + num(b.snr));
    if (!std::isfinite(b.floorFraction) || !(b.floorFraction > 0.0) || b.floorFraction > 1.0)
      return fieldError(prefix + ".floor_fraction",
                        "a METERED bracket needs floor_fraction in (0, 1], got " + num(b.floorFraction));
  }
  return std::nullopt;
}

std::string offeredExcitation(const RigLimits& rig) {
  std::string s = "the illumination filter covers " + num(rig.illuminationMinNm) + "–" +
                  num(rig.illuminationMaxNm) + " nm (open slot " + std::to_string(rig.openSlot) + ")";
  if (rig.leds.empty()) return s + " and the wheel has no LEDs";
  s += " and the LEDs offer";
  for (std::size_t i = 0; i < rig.leds.size(); ++i)
    s += std::string(i == 0 ? " " : ", ") + num(rig.leds[i].nominalNm) + " nm (slot " +
         std::to_string(rig.leds[i].slot) + ")";
  return s;
}

/// One axis of the grid: the structural checks core makes, with the API's field names.
std::optional<FieldError> checkAxis(double first, double last, double step, const std::string& prefix,
                                    std::optional<WavelengthGrid>& out) {
  if (!std::isfinite(first) || !(first > 0.0))
    return fieldError(prefix + "_first_nm", "the first wavelength must be finite and > 0 nm, got " + num(first));
  if (!std::isfinite(last) || last < first)
    return fieldError(prefix + "_last_nm", "the last wavelength " + num(last) +
                                               " nm must be finite and ≥ the first, " + num(first) + " nm");
  if (!std::isfinite(step) || !(step > 0.0))
    return fieldError(prefix + "_step_nm", "the step must be finite and > 0 nm, got " + num(step));
  if ((last - first) / step + 1.0 > static_cast<double>(kMaxGridSize))
    return fieldError(prefix + "_step_nm", "a step of " + num(step) + " nm over " + num(first) + "–" +
                                               num(last) + " nm gives more than " +
                                               std::to_string(kMaxGridSize) + " wavelengths");
  try {
    out.emplace(first, last, step);
  } catch (const InvalidInput& e) {
    return fieldError(prefix + "_last_nm", "the last wavelength " + num(last) + " nm: (last − first) = " +
                                               num(last - first) + " nm is not a whole number of " + num(step) +
                                               " nm steps (" + e.what() + ")");
  }
  return std::nullopt;
}

/// The grid: structure, the pair set, and reachability on this rig. `pairs` is set whenever the
/// grid is structurally valid (even if the rig cannot reach it).
std::optional<FieldError> checkGrid(const GridSpec& g, const RigLimits& rig, std::optional<PairSet>& pairs) {
  std::optional<WavelengthGrid> exc, emi;
  if (auto e = checkAxis(g.excitationFirstNm, g.excitationLastNm, g.excitationStepNm, "plan.grid.excitation", exc))
    return e;
  if (auto e = checkAxis(g.emissionFirstNm, g.emissionLastNm, g.emissionStepNm, "plan.grid.emission", emi))
    return e;
  try {
    pairs.emplace(*exc, *emi);
  } catch (const InvalidInput& e) {
    return fieldError("plan.grid", "no pair has λo ≥ λi: excitation " + num(g.excitationFirstNm) + "–" +
                                       num(g.excitationLastNm) + " nm, emission " + num(g.emissionFirstNm) +
                                       "–" + num(g.emissionLastNm) + " nm (" + e.what() + ")");
  }
  for (double l : exc->wavelengthsNm())
    if (!slotForExcitation(l, rig))
      return fieldError(l < rig.illuminationMinNm ? "plan.grid.excitation_first_nm" : "plan.grid.excitation_last_nm",
                        "excitation " + num(l) + " nm (of the grid " + num(exc->firstNm()) + "…" +
                            num(exc->lastNm()) + " nm) is not reachable: " + offeredExcitation(rig));
  for (double l : emi->wavelengthsNm())
    if (l < rig.detectionMinNm || l > rig.detectionMaxNm)
      return fieldError(l < rig.detectionMinNm ? "plan.grid.emission_first_nm" : "plan.grid.emission_last_nm",
                        "emission " + num(l) + " nm (of the grid " + num(emi->firstNm()) + "…" +
                            num(emi->lastNm()) + " nm) is outside the detection filter's range " +
                            num(rig.detectionMinNm) + "–" + num(rig.detectionMaxNm) + " nm");
  return std::nullopt;
}

/// k used for the non-basis angles of an adaptive plan (the estimate's, and the frame bound's).
std::size_t adaptivePairs(const PlanSpec& plan, std::size_t pairCount) {
  if (paperStrategy(plan.strategy)) return std::min<std::size_t>(plan.pairsPerAngle, pairCount);
  if (plan.pairsPerAngle > 0) return std::min<std::size_t>(plan.pairsPerAngle, pairCount);
  return std::min<std::size_t>(kOursEstimatedPairs, pairCount);
}

bool isBasis(double deg, const std::vector<double>& basis) {
  return std::any_of(basis.begin(), basis.end(), [&](double b) { return std::abs(b - deg) <= kAngleTolDeg; });
}

double centi(double v) { return std::round(v * 100.0) / 100.0; }

}  // namespace

PairSet pairSetOf(const GridSpec& g) {
  return PairSet(WavelengthGrid(g.excitationFirstNm, g.excitationLastNm, g.excitationStepNm),
                 WavelengthGrid(g.emissionFirstNm, g.emissionLastNm, g.emissionStepNm));
}

BracketSpec paperFixedBracket() {
  return BracketSpec{BracketKind::kFixed, ExposureLadder::paper().exposuresUs, 0.0, 0.0};
}

BracketSpec defaultMeteredBracket() {
  return BracketSpec{BracketKind::kMetered, ExposureLadder::paper().exposuresUs, 350.0, 0.01};
}

std::optional<int> slotForExcitation(double excitationNm, const RigLimits& rig) {
  if (excitationNm >= rig.illuminationMinNm - 1e-9 && excitationNm <= rig.illuminationMaxNm + 1e-9)
    return rig.openSlot;
  for (const hal::LedSlot& led : rig.leds)
    if (std::abs(led.nominalNm - excitationNm) <= kLedTolNm) return led.slot;
  return std::nullopt;
}

std::optional<FieldError> validatePlan(const PlanSpec& plan, const RigLimits& rig) {
  // strategy
  if (!knownStrategy(plan.strategy))
    return fieldError("plan.strategy", "the strategy must be FULL (1), PCA_STEERED (2), PCA_STEERED_METERED (5), OURS (3) or CUSTOM (4), got " +
                                           std::to_string(static_cast<int>(plan.strategy)) +
                                           " (STRATEGY_UNSPECIFIED is 0)");
  const bool custom = plan.strategy == Strategy::kCustom;
  const bool adaptive = adaptiveStrategy(plan.strategy);
  const std::string sname = strategyName(plan.strategy);

  // The grid first, silently: pairs_per_angle and steps need the pair set. Its error is
  // reported at its own turn.
  std::optional<PairSet> pairs;
  const std::optional<FieldError> gridError = checkGrid(plan.grid, rig, pairs);

  // turntable_deg
  const auto& angles = plan.turntableDeg;
  if (angles.empty() && !custom)
    return fieldError("plan.turntable_deg", "a " + sname + " plan needs at least one turntable angle, got 0");
  if (angles.size() > kMaxAngles)
    return fieldError("plan.turntable_deg", "the plan has " + std::to_string(angles.size()) +
                                                " angles; at most " + std::to_string(kMaxAngles) + " are allowed");
  for (std::size_t i = 0; i < angles.size(); ++i) {
    if (auto e = checkAngle(angles[i], at("plan.turntable_deg", i), rig, "angle")) return e;
    if (i > 0 && !(angles[i] > angles[i - 1]))
      return fieldError(at("plan.turntable_deg", i), "angle " + num(angles[i]) + "° is not greater than the previous one, " +
                                                         num(angles[i - 1]) + "° (angles must be strictly ascending)");
  }

  // basis_deg
  const auto& basis = plan.basisDeg;
  if (adaptive && basis.empty())
    return fieldError("plan.basis_deg", "a " + sname + " plan needs at least one basis angle, got 0");
  if (!adaptive && !basis.empty())
    return fieldError("plan.basis_deg", "a " + sname + " plan takes no basis angles, got " +
                                            std::to_string(basis.size()) + " (the first " + num(basis[0]) + "°)");
  for (std::size_t i = 0; i < basis.size(); ++i) {
    if (!isBasis(basis[i], angles))
      return fieldError(at("plan.basis_deg", i), "basis angle " + num(basis[i]) +
                                                     "° is not one of the plan's turntable angles");
    for (std::size_t j = 0; j < i; ++j)
      if (std::abs(basis[j] - basis[i]) <= kAngleTolDeg)
        return fieldError(at("plan.basis_deg", i), "basis angle " + num(basis[i]) + "° repeats basis_deg[" +
                                                       std::to_string(j) + "]");
  }

  // pairs_per_angle
  const unsigned k = plan.pairsPerAngle;
  if ((everyPairEveryAngle(plan.strategy) || custom) && k != 0)
    return fieldError("plan.pairs_per_angle", "a " + sname + " plan takes no pairs_per_angle (must be 0), got " +
                                                  std::to_string(k));
  if (pairs) {
    const std::size_t n = pairs->size();
    if (paperStrategy(plan.strategy) && (k < 1 || k > n))
      return fieldError("plan.pairs_per_angle", sname + " needs 1 ≤ pairs_per_angle ≤ " + std::to_string(n) +
                                                    " (the grid's pair count), got " + std::to_string(k));
    if (plan.strategy == Strategy::kOurs && k > n)
      return fieldError("plan.pairs_per_angle", "OURS needs pairs_per_angle 0 (from the data) or ≤ " +
                                                    std::to_string(n) + " (the grid's pair count), got " +
                                                    std::to_string(k));
  }

  // bracket (CUSTOM: each step has its own; the plan's is checked only if set)
  if (!custom || bracketSet(plan.bracket))
    if (auto e = checkBracket(plan.bracket, "plan.bracket", rig)) return e;
  // The metered variant of the paper's plan is defined by its brackets (a FIXED one would make
  // it PCA_STEERED under another name).
  if (plan.strategy == Strategy::kPcaSteeredMetered && plan.bracket.kind != BracketKind::kMetered)
    return fieldError("plan.bracket.kind", "PCA_STEERED_METERED needs a METERED bracket, got " +
                                               std::string(plan.bracket.kind == BracketKind::kFixed ? "FIXED" : "none") +
                                               " (PCA_STEERED is the paper's plan with a fixed bracket)");

  // steps
  if (custom) {
    if (plan.steps.empty()) return fieldError("plan.steps", "a CUSTOM plan needs at least one step, got 0");
    if (plan.steps.size() > rig.maxSteps)
      return fieldError("plan.steps", "the plan has " + std::to_string(plan.steps.size()) + " steps; at most " +
                                          std::to_string(rig.maxSteps) + " are allowed");
    for (std::size_t i = 0; i < plan.steps.size(); ++i) {
      const StepSpec& s = plan.steps[i];
      const std::string p = at("plan.steps", i);
      if (auto e = checkAngle(s.turntableDeg, p + ".turntable_deg", rig, "angle")) return e;
      if (pairs) {
        const WavelengthGrid& eg = pairs->excitationGrid();
        const WavelengthGrid& og = pairs->emissionGrid();
        if (!std::isfinite(s.pair.excitationNm) || !eg.indexOf(s.pair.excitationNm))
          return fieldError(p + ".pair.excitation_nm", "λi " + num(s.pair.excitationNm) +
                                                           " nm is not on the excitation grid " + num(eg.firstNm()) +
                                                           "…" + num(eg.lastNm()) + " nm step " + num(eg.stepNm()));
        if (!std::isfinite(s.pair.emissionNm) || !og.indexOf(s.pair.emissionNm))
          return fieldError(p + ".pair.emission_nm", "λo " + num(s.pair.emissionNm) +
                                                         " nm is not on the emission grid " + num(og.firstNm()) +
                                                         "…" + num(og.lastNm()) + " nm step " + num(og.stepNm()));
        if (!pairs->indexOf(s.pair.excitationNm, s.pair.emissionNm))
          return fieldError(p + ".pair.emission_nm", "λo " + num(s.pair.emissionNm) + " nm is below λi " +
                                                         num(s.pair.excitationNm) + " nm (pairs need λo ≥ λi)");
      }
      if (auto e = checkBracket(s.bracket, p + ".bracket", rig)) return e;
    }
  } else if (!plan.steps.empty()) {
    return fieldError("plan.steps", "only CUSTOM plans take steps; this " + sname + " plan has " +
                                        std::to_string(plan.steps.size()));
  }

  // targets
  if (!std::isfinite(plan.targetRestDb) || plan.targetRestDb < 0.0)
    return fieldError("plan.target_rest_db", "the target must be finite and ≥ 0 dB, got " + num(plan.targetRestDb));
  if (!std::isfinite(plan.targetHighlightDb) || plan.targetHighlightDb < 0.0)
    return fieldError("plan.target_highlight_db",
                      "the target must be finite and ≥ 0 dB, got " + num(plan.targetHighlightDb));

  // grid
  if (gridError) return gridError;

  // table_resolution
  if (plan.tableResolution == 1 || plan.tableResolution > rig.maxTableResolution)
    return fieldError("plan.table_resolution", "the table resolution must be 0 (default) or 2…" +
                                                   std::to_string(rig.maxTableResolution) + ", got " +
                                                   std::to_string(plan.tableResolution));

  // the whole plan's steps and frames. Steps bound the expansion (and the rig-time walk) as
  // frames bound the data: a FULL plan of 10 000 angles × 640 pairs at one exposure is 6.4 M
  // steps, refused here before anything is allocated for it.
  const double maxFrames = static_cast<double>(rig.maxSteps) * static_cast<double>(kMaxExposuresPerBracket);
  double frames = static_cast<double>(darkExposuresUs(plan).size());
  if (custom) {
    for (const StepSpec& s : plan.steps) frames += static_cast<double>(s.bracket.exposuresUs.size());
  } else {
    const double p = static_cast<double>(pairs->size());
    const double nb = static_cast<double>(basis.size());
    const double na = static_cast<double>(angles.size());
    const double steps = everyPairEveryAngle(plan.strategy)
                             ? na * p
                             : nb * p + (na - nb) * static_cast<double>(adaptivePairs(plan, pairs->size()));
    if (steps > static_cast<double>(rig.maxSteps))
      return fieldError("plan.turntable_deg", "the plan takes " + num(steps) + " steps (angles × pairs); at most " +
                                                  std::to_string(rig.maxSteps) + " are allowed");
    frames += steps * static_cast<double>(plan.bracket.exposuresUs.size());
  }
  if (frames > maxFrames)
    return fieldError(custom ? "plan.steps" : "plan.turntable_deg",
                      "the plan takes " + num(frames) + " frames; at most " + num(maxFrames) +
                          " (max steps × " + std::to_string(kMaxExposuresPerBracket) + ") are allowed");

  // the rig: darks need an opaque slot
  if (rig.darkSlot == 0)
    return fieldError("rig.led_wheel.dark_slot", "the rig config names no dark slot, so no dark frames can be taken");
  if (rig.darkSlot < 1 || rig.darkSlot > rig.slotCount)
    return fieldError("rig.led_wheel.dark_slot", "dark slot " + std::to_string(rig.darkSlot) + " is not on a " +
                                                     std::to_string(rig.slotCount) + "-slot wheel");
  return std::nullopt;
}

PlanResult buildPlan(const BuildRequest& r, const RigLimits& rig) {
  if (!knownStrategy(r.strategy))
    return fieldError("request.strategy", "the strategy must be FULL, PCA_STEERED or OURS, got " +
                                              std::to_string(static_cast<int>(r.strategy)) +
                                              " (STRATEGY_UNSPECIFIED is 0)");
  if (r.strategy == Strategy::kCustom)
    return fieldError("request.strategy", "BuildPlan does not build CUSTOM plans (4): send the steps in a Plan");
  if (!std::isfinite(r.firstDeg) || r.firstDeg < rig.minDeg || r.firstDeg > rig.maxDeg)
    return fieldError("request.first_deg", "first_deg " + num(r.firstDeg) + "° is outside the turntable's limits " +
                                               rangeDeg(rig));
  if (!std::isfinite(r.lastDeg) || r.lastDeg < r.firstDeg || r.lastDeg > rig.maxDeg)
    return fieldError("request.last_deg", "last_deg " + num(r.lastDeg) + "° must lie in [first_deg " +
                                              num(r.firstDeg) + "°, " + num(rig.maxDeg) + "°]");
  if (!std::isfinite(r.stepDeg) || !(r.stepDeg > 0.0))
    return fieldError("request.step_deg", "step_deg must be finite and > 0°, got " + num(r.stepDeg));
  const double count = std::floor((r.lastDeg - r.firstDeg) / r.stepDeg + 1e-9) + 1.0;
  if (count > static_cast<double>(kMaxAngles))
    return fieldError("request.step_deg", "step_deg " + num(r.stepDeg) + "° gives " + num(count) +
                                              " angles; at most " + std::to_string(kMaxAngles) + " are allowed");

  PlanSpec plan;
  plan.strategy = r.strategy;
  const auto n = static_cast<std::size_t>(count);
  for (std::size_t i = 0; i < n; ++i) {
    const double a = r.firstDeg + static_cast<double>(i) * r.stepDeg;
    if (a > r.lastDeg + 1e-9) break;
    plan.turntableDeg.push_back(std::min(a, rig.maxDeg));
  }
  plan.grid = r.grid.value_or(GridSpec{});
  plan.tableResolution = r.tableResolution;
  plan.uncalibrated = r.uncalibrated;
  plan.pairsPerAngle = r.pairsPerAngle;
  plan.bracket = r.bracket ? *r.bracket
                           : (r.strategy == Strategy::kOurs || r.strategy == Strategy::kPcaSteeredMetered
                                  ? defaultMeteredBracket()
                                  : paperFixedBracket());
  plan.basisDeg = r.basisDeg;
  if (adaptiveStrategy(r.strategy) && plan.basisDeg.empty()) {
    const double lo = plan.turntableDeg.front(), hi = plan.turntableDeg.back();
    for (double target : {0.0, 70.0, 150.0}) {
      const double t = std::clamp(target, lo, hi);
      const auto best = std::min_element(plan.turntableDeg.begin(), plan.turntableDeg.end(),
                                         [&](double a, double b) { return std::abs(a - t) < std::abs(b - t); });
      if (!isBasis(*best, plan.basisDeg)) plan.basisDeg.push_back(*best);
    }
  }
  if (paperStrategy(r.strategy) && plan.pairsPerAngle == 0) {
    plan.pairsPerAngle = 5;
    try {
      plan.pairsPerAngle = static_cast<unsigned>(std::min<std::size_t>(5, pairSetOf(plan.grid).size()));
    } catch (const InvalidInput&) {
      // the grid's own error comes from validation
    }
  }

  if (std::optional<FieldError> e = validatePlan(plan, rig)) {
    // Fields the request carries under the same names are reported as the request's when the
    // caller set them; a default that does not fit the rig says so.
    const std::array<std::pair<const char*, bool>, 5> own{{{"plan.basis_deg", !r.basisDeg.empty()},
                                                          {"plan.pairs_per_angle", r.pairsPerAngle != 0},
                                                          {"plan.bracket", r.bracket.has_value()},
                                                          {"plan.grid", r.grid.has_value()},
                                                          {"plan.table_resolution", true}}};
    for (const auto& [prefix, set] : own) {
      const std::string p = prefix;
      if (e->field.compare(0, p.size(), p) != 0) continue;
      if (set)
        e->field = "request." + e->field.substr(5);
      else
        e->message += " (the default)";
      break;
    }
    return *e;
  }
  return plan;
}

// ---- expansion ----------------------------------------------------------------------------

std::vector<double> darkExposuresUs(const PlanSpec& plan) {
  std::vector<double> all;
  if (plan.strategy == Strategy::kCustom) {
    for (const StepSpec& s : plan.steps) all.insert(all.end(), s.bracket.exposuresUs.begin(), s.bracket.exposuresUs.end());
  } else {
    all = plan.bracket.exposuresUs;
  }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  return all;
}

double probeExposureUs(std::span<const double> ladderUs) {
  if (ladderUs.empty()) throw InvalidInput("probeExposureUs: the ladder is empty");
  return *std::min_element(ladderUs.begin(), ladderUs.end(), [](double a, double b) {
    return std::abs(std::log(a / kProbeUs)) < std::abs(std::log(b / kProbeUs));
  });
}

std::vector<ExecStep> stepsForAngle(double deg, std::span<const std::int32_t> pairs, const BracketSpec& bracket,
                                    std::uint64_t firstIndex) {
  std::vector<ExecStep> out;
  out.reserve(pairs.size());
  for (std::int32_t p : pairs)
    out.push_back(ExecStep{firstIndex++, StepKind::kMeasure, deg, p, bracket.exposuresUs, false});
  return out;
}

std::vector<ExecStep> expandPlan(const PlanSpec& plan, const PairSet& pairs) {
  std::vector<ExecStep> out;
  const bool custom = plan.strategy == Strategy::kCustom;
  const double firstDeg = custom ? (plan.steps.empty() ? 0.0 : plan.steps.front().turntableDeg)
                                 : (plan.turntableDeg.empty() ? 0.0 : plan.turntableDeg.front());
  out.push_back(ExecStep{0, StepKind::kDarkSeries, firstDeg, -1, darkExposuresUs(plan), false});
  if (custom) {
    out.reserve(plan.steps.size() + 1);
    for (const StepSpec& s : plan.steps) {
      const auto idx = pairs.indexOf(s.pair.excitationNm, s.pair.emissionNm);
      if (!idx)
        throw InvalidInput("expandPlan: step " + std::to_string(out.size() - 1) + " pair (" +
                           num(s.pair.excitationNm) + ", " + num(s.pair.emissionNm) + ") nm is not on the grid");
      out.push_back(ExecStep{out.size(), StepKind::kMeasure, s.turntableDeg, static_cast<std::int32_t>(*idx),
                             s.bracket.exposuresUs, false});
    }
    return out;
  }
  std::vector<std::int32_t> all(pairs.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::int32_t>(i);
  const bool adaptive = adaptiveStrategy(plan.strategy);
  // A metered plan measures the diagonal pairs first at its first angle: the brightest of them
  // sets the material's diffuse level, and with it the noise floor of every later bracket.
  std::vector<std::int32_t> diagonalFirst;
  for (std::size_t d : pairs.diagonalIndices()) diagonalFirst.push_back(static_cast<std::int32_t>(d));
  for (std::size_t d : pairs.offDiagonalIndices()) diagonalFirst.push_back(static_cast<std::int32_t>(d));
  const bool metered = plan.bracket.kind == BracketKind::kMetered;
  bool first = true;
  for (double deg : plan.turntableDeg) {
    if (adaptive && !isBasis(deg, plan.basisDeg)) continue;
    const bool reorder = first && metered;
    if (reorder) {
      const double probe = probeExposureUs(plan.bracket.exposuresUs);
      for (std::int32_t p : diagonalFirst) out.push_back(ExecStep{out.size(), StepKind::kSurvey, deg, p, {probe}, false});
    }
    first = false;
    std::vector<ExecStep> s = stepsForAngle(deg, reorder ? diagonalFirst : all, plan.bracket, out.size());
    for (ExecStep& e : s) {
      e.basis = adaptive;
      out.push_back(std::move(e));
    }
  }
  return out;
}

// ---- estimate -----------------------------------------------------------------------------

RigState defaultStart(const RigLimits& rig) {
  return RigState{0.0, rig.illuminationMinNm, rig.detectionMinNm, rig.openSlot};
}

double moveTimeS(double distanceDeg, const TimingModel& t) {
  return timing::trapezoidMoveS(distanceDeg, t.speedDegPerS, t.accelDegPerS2, t.accelDegPerS2);
}

double filterSettleS(double deltaNm, const TimingModel& t) {
  // A driver sends no W for the wavelength already tuned: an unchanged filter costs nothing.
  if (deltaNm == 0.0) return 0.0;
  return timing::filterSettleS(deltaNm, t.filterSettleMinS, t.filterSettleMaxS, t.filterSpanNm);
}

double wheelMoveS(int fromSlot, int toSlot, int slotCount, const TimingModel& t) {
  return timing::wheelMoveS(fromSlot, toSlot, slotCount, t.wheelSlotS);
}

double stepTimeS(const ExecStep& step, RigState& state, const PairSet& pairs, const RigLimits& rig,
                 const TimingModel& timing) {
  // As the drive receives them: 0.01° units for angles, speed and acceleration.
  TimingModel drive = timing;
  drive.speedDegPerS = centi(timing.speedDegPerS);
  drive.accelDegPerS2 = centi(timing.accelDegPerS2);
  double s = 0.0;
  const double target = centi(step.turntableDeg);
  if (target != state.turntableDeg) {
    s += moveTimeS(target - state.turntableDeg, drive);
    state.turntableDeg = target;
  }
  const auto wheelTo = [&](int slot) {
    s += wheelMoveS(state.wheelSlot, slot, rig.slotCount, timing);
    state.wheelSlot = slot;
  };
  if (step.kind == StepKind::kDarkSeries) {
    wheelTo(rig.darkSlot);
    for (double t : step.exposuresUs) s += brrdf::timing::frameS(t, timing.readoutS);
    wheelTo(rig.openSlot);
    return s;
  }
  if (step.pairIndex < 0 || static_cast<std::size_t>(step.pairIndex) >= pairs.size())
    throw InvalidInput("stepTimeS: pair index " + std::to_string(step.pairIndex) + " is not in a set of " +
                       std::to_string(pairs.size()) + " pairs");
  const WavelengthPair& pair = pairs[static_cast<std::size_t>(step.pairIndex)];
  const std::optional<int> slot = slotForExcitation(pair.excitationNm, rig);
  if (!slot)
    throw InvalidInput("stepTimeS: excitation " + num(pair.excitationNm) + " nm is not reachable: " +
                       offeredExcitation(rig));
  wheelTo(*slot);
  if (*slot == rig.openSlot && pair.excitationNm != state.illuminationNm) {
    s += filterSettleS(pair.excitationNm - state.illuminationNm, timing);
    state.illuminationNm = pair.excitationNm;
  }
  if (pair.emissionNm != state.detectionNm) {
    s += filterSettleS(pair.emissionNm - state.detectionNm, timing);
    state.detectionNm = pair.emissionNm;
  }
  for (double t : step.exposuresUs) s += brrdf::timing::frameS(t, timing.readoutS);
  return s;
}

PlanEstimate estimatePlan(const PlanSpec& plan, const RigLimits& rig, const TimingModel& timing, int frameWidthPx,
                          int frameHeightPx) {
  return estimatePlan(plan, rig, timing, frameWidthPx, frameHeightPx, defaultStart(rig));
}

PlanEstimate estimatePlan(const PlanSpec& plan, const RigLimits& rig, const TimingModel& timing, int frameWidthPx,
                          int frameHeightPx, const RigState& start) {
  if (auto e = validatePlan(plan, rig)) throw InvalidInput("estimatePlan: " + e->field + ": " + e->message);
  if (frameWidthPx <= 0 || frameHeightPx <= 0)
    throw InvalidInput("estimatePlan: the frame size must be > 0, got " + std::to_string(frameWidthPx) + " × " +
                       std::to_string(frameHeightPx) + " px");
  const PairSet pairs = pairSetOf(plan.grid);
  std::vector<ExecStep> steps = expandPlan(plan, pairs);

  PlanEstimate est;
  est.adaptive = adaptiveStrategy(plan.strategy);
  if (est.adaptive) {
    const std::size_t k = adaptivePairs(plan, pairs.size());
    std::vector<std::int32_t> firstK(k);
    for (std::size_t i = 0; i < k; ++i) firstK[i] = static_cast<std::int32_t>(i);
    for (double deg : plan.turntableDeg) {
      if (isBasis(deg, plan.basisDeg)) continue;
      std::vector<ExecStep> more = stepsForAngle(deg, firstK, plan.bracket, steps.size());
      steps.insert(steps.end(), std::make_move_iterator(more.begin()), std::make_move_iterator(more.end()));
    }
    if (paperStrategy(plan.strategy))
      est.warnings.push_back(std::string(strategyName(plan.strategy)) + ": the " + std::to_string(k) +
                             " pairs per non-basis angle are chosen at run time; estimated with the first " +
                             std::to_string(k) + " pairs of the set");
    else if (plan.pairsPerAngle == 0)
      est.warnings.push_back("OURS: the pairs per non-basis angle are data-driven; estimated with " +
                             std::to_string(k) + " (the first " + std::to_string(k) + " pairs of the set)");
    else
      est.warnings.push_back("OURS: the " + std::to_string(k) +
                             " pairs per non-basis angle are chosen at run time; estimated with the first " +
                             std::to_string(k) + " pairs of the set");
    // Basis angles that bracket no other angle: nothing is interpolated between them.
    std::vector<double> basis = plan.basisDeg;
    std::sort(basis.begin(), basis.end());
    const bool interior = std::any_of(plan.turntableDeg.begin(), plan.turntableDeg.end(), [&](double a) {
      return a > basis.front() + kAngleTolDeg && a < basis.back() - kAngleTolDeg && !isBasis(a, basis);
    });
    if (!interior) {
      std::string list;
      for (std::size_t i = 0; i < basis.size(); ++i) list += (i ? "/" : "") + num(basis[i]);
      est.warnings.push_back("basis angles " + list + ": no interior angle (every other angle lies outside them)");
    }
  }
  const bool metered = plan.strategy == Strategy::kCustom
                           ? std::any_of(plan.steps.begin(), plan.steps.end(),
                                         [](const StepSpec& s) { return s.bracket.kind == BracketKind::kMetered; })
                           : plan.bracket.kind == BracketKind::kMetered;
  if (metered)
    est.warnings.push_back("METERED brackets: estimated with every exposure of the ladder (an upper bound)");

  RigState state = start;
  state.turntableDeg = centi(state.turntableDeg);
  for (const ExecStep& s : steps) {
    est.rigTimeS += stepTimeS(s, state, pairs, rig, timing);
    est.frames += s.exposuresUs.size();
    for (double t : s.exposuresUs) est.exposureS += t * 1e-6;
  }
  est.steps = steps.size();
  const std::uint64_t n = plan.tableResolution == 0 ? kDefaultTableResolution : plan.tableResolution;
  est.bytes = est.frames * static_cast<std::uint64_t>(frameWidthPx) * static_cast<std::uint64_t>(frameHeightPx) * 2U +
              static_cast<std::uint64_t>(pairs.size()) * n * n * n * (4U + 4U + 4U + 1U) + 64U * 1024U;
  if (est.rigTimeS > 48.0 * 3600.0)
    est.warnings.push_back("the plan takes " + num(est.rigTimeS / 3600.0) + " h of rig time (more than 48 h)");
  return est;
}

}  // namespace brrdf::acquisition
