// commands.cpp — every brrdfctl command: one call (or stream) to brrdfd, printed for people or
// as JSON. Long work (follow, fetch) survives a lost connection by reconnecting.
#include "brrdf/client/commands.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <sstream>
#include <thread>

#include <google/protobuf/util/json_util.h>
#include <openssl/evp.h>

#include "brrdf/client/output.hpp"
#include "brrdf/client/exports.hpp"
#include "brrdf/client/image_files.hpp"
#include "brrdf/client/scene_render.hpp"
#include "brrdf/core/colour.hpp"

namespace brrdf::client {

// ---- Output -------------------------------------------------------------------------------------

void Output::print(const std::string& text) const {
  endBar();
  std::fprintf(out, "%s\n", text.c_str());
  std::fflush(out);
}

void Output::note(const std::string& text) const {
  endBar();
  std::fprintf(err, "%s\n", text.c_str());
  std::fflush(err);
}

void Output::drawBar(const std::string& line) const {
  if (!bar) return;
  std::fprintf(err, "\r\x1b[K%s", line.c_str());
  std::fflush(err);
  barShown = true;
}

void Output::endBar() const {
  if (!barShown) return;
  std::fprintf(err, "\n");
  std::fflush(err);
  barShown = false;
}

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string stateName(v1::SessionState s) {
  const std::string& n = v1::SessionState_Name(s);
  return n.empty() ? std::to_string(static_cast<int>(s)) : n;
}

std::string degList(const google::protobuf::RepeatedField<double>& v) {
  std::string out;
  for (int i = 0; i < v.size(); ++i) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%s%g", i > 0 ? "," : "", v.Get(i));
    out += buf;
  }
  return out;
}


// ---- the lease ----------------------------------------------------------------------------------

std::string savedLease(const Connection& c) {
  if (!c.settings().lease.empty()) return c.settings().lease;
  std::ifstream in(leaseFile(c.settings().server, processEnvironment()));
  std::string lease;
  std::getline(in, lease);
  return lease;
}

/// The lease for a manual command, renewed (a person at work keeps the rig).
std::string leaseForControl(Connection& c, const std::string& what) {
  const std::string lease = savedLease(c);
  if (lease.empty())
    throw ClientError(kExitRefused, "NO_LEASE", what + " needs the rig lock, and this client holds none",
                      "brrdfctl lock (then " + what + "; brrdfctl unlock when done)");
  v1::RenewLockRequest r;
  r.set_lease_id(lease);
  r.set_lease_s(300);
  v1::RenewLockResponse answer;
  const grpc::Status s = c.rig->RenewLock(c.call().get(), r, &answer);
  if (s.error_code() == grpc::StatusCode::FAILED_PRECONDITION)
    throw ClientError(kExitRefused, "FAILED_PRECONDITION", what + ": the saved lease is no longer the rig lock (" + s.error_message() + ")",
                      "brrdfctl lock again");
  c.check(s, "RenewLock");
  return lease;
}

// ---- status -------------------------------------------------------------------------------------

std::string describeStatus(const v1::RigStatus& s, const std::string& server) {
  std::vector<std::vector<std::string>> rows{{"device", "connected", "identity", "error"}};
  for (const v1::DeviceStatus& d : s.devices())
    rows.push_back({d.name(), d.connected() ? "yes" : "NO", d.identity(), d.error()});
  std::string out = "brrdfd at " + server + ", rig time " + formatDuration(s.now().seconds()) + "\n" + formatTable(rows);
  out += "turntable  β = " + formatFixed(s.turntable_deg(), 2) + "°" + (s.turntable_homed() ? ", homed" : ", NOT homed") +
         (s.turntable_moving() ? ", moving" : "") + "\n";
  out += "filters    illumination " + formatFixed(s.illumination_nm(), 1) + " nm, detection " + formatFixed(s.detection_nm(), 1) + " nm\n";
  out += "LED wheel  slot " + std::to_string(s.led_wheel_slot()) + "\n";
  out += "lock       " + (s.lock().client_name().empty() ? std::string("free")
                                                         : "held by \"" + s.lock().client_name() + "\", " +
                                                               formatDuration(s.lock().expires_in_s()) + " left") + "\n";
  out += "session    " + (s.running_session_id().empty() ? std::string("none running") : s.running_session_id() + " running");
  return out;
}

std::string statusOneLine(const v1::RigStatus& s) {
  int connected = 0;
  for (const v1::DeviceStatus& d : s.devices()) connected += d.connected() ? 1 : 0;
  return "rig " + formatDuration(s.now().seconds()) + "  β " + formatFixed(s.turntable_deg(), 2) + "°" +
         (s.turntable_moving() ? " (moving)" : "") + "  λi " + formatFixed(s.illumination_nm(), 1) + "  λo " +
         formatFixed(s.detection_nm(), 1) + "  slot " + std::to_string(s.led_wheel_slot()) + "  devices " +
         std::to_string(connected) + "/" + std::to_string(s.devices_size()) + "  lock " +
         (s.lock().client_name().empty() ? std::string("free") : s.lock().client_name()) + "  session " +
         (s.running_session_id().empty() ? std::string("-") : s.running_session_id());
}

bool isConnectionLoss(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::CANCELLED ||
         code == grpc::StatusCode::UNKNOWN || code == grpc::StatusCode::DEADLINE_EXCEEDED ||
         code == grpc::StatusCode::INTERNAL;
}

/// Waits until the daemon answers again (after a lost connection), up to reconnectS.
void reconnect(Connection& c, const Output& o, const grpc::Status& lost, double reconnectS) {
  o.note("connection to brrdfd at " + c.settings().server + " lost (" + statusCodeName(lost.error_code()) +
         (lost.error_message().empty() ? "" : ": " + lost.error_message()) + "); reconnecting for up to " +
         formatDuration(reconnectS));
  const auto start = Clock::now();
  grpc::Status last = lost;
  while (secondsSince(start) < reconnectS) {
    v1::GetStatusRequest r;
    v1::RigStatus s;
    last = c.rig->GetStatus(c.context(1.0).get(), r, &s);
    if (last.ok()) {
      o.note("reconnected after " + formatDuration(secondsSince(start)));
      return;
    }
    if (!isConnectionLoss(last.error_code())) c.check(last, "GetStatus");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  throw ClientError(kExitUnreachable, statusCodeName(last.error_code()),
                    "brrdfd at " + c.settings().server + " did not come back within " + formatDuration(reconnectS),
                    "check the daemon (its log, systemctl status brrdfd); the session carries on there without this client");
}

// ---- plans --------------------------------------------------------------------------------------

v1::Plan::Strategy strategyOf(const std::string& name) {
  if (name == "full") return v1::Plan::FULL;
  if (name == "pca") return v1::Plan::PCA_STEERED;
  if (name == "pca-metered") return v1::Plan::PCA_STEERED_METERED;
  if (name == "ours") return v1::Plan::OURS;
  if (name == "calibration") return v1::Plan::CALIBRATION;
  throw ClientError(kExitUsage, "USAGE", "unknown plan strategy \"" + name + "\"",
                    "use full, pca, pca-metered, ours or calibration (or a plan JSON file)");
}

void parseRange(const std::string& text, double& first, double& last, double& step, const std::string& what) {
  double a = 0, b = 0, s = 0;
  char c1 = 0, c2 = 0;
  std::istringstream in(text);
  if (!(in >> a >> c1 >> b >> c2 >> s) || c1 != ':' || c2 != ':' || !in.eof())
    throw ClientError(kExitUsage, "USAGE", "--grid " + what + " \"" + text + "\" is not first:last:step in nm", "e.g. --grid 400:720:80");
  first = a, last = b, step = s;
}

v1::Plan readPlanFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ClientError(kExitUsage, "USAGE", "cannot read the plan file " + file, "brrdfctl plan … -o plan.json writes one");
  std::stringstream text;
  text << in.rdbuf();
  v1::Plan plan;
  const auto status = google::protobuf::util::JsonStringToMessage(text.str(), &plan);
  if (!status.ok())
    throw ClientError(kExitUsage, "USAGE", file + " is not a brrdf.v1.Plan in JSON: " + std::string(status.message()),
                      "brrdfctl plan … -o plan.json writes one");
  return plan;
}

std::string describeEstimate(const v1::PlanEstimate& e) {
  std::string out = std::to_string(e.steps()) + " steps, " + std::to_string(e.frames()) + " frames, " + formatBytes(e.bytes()) +
                    "; rig time " + formatDuration(e.rig_time_s()) + " (exposure " + formatDuration(e.exposure_s()) + ")" +
                    (e.adaptive() ? ", adaptive: the later steps are an estimate" : "");
  for (const std::string& w : e.warnings()) out += "\n  warning: " + w;
  return out;
}

std::string describeSession(const v1::Session& s) {
  std::string out = "session  " + s.id() + "  \"" + s.name() + "\"" + (s.material().empty() ? "" : "  sample " + s.material()) + "\n";
  out += "state    " + stateName(s.state()) + (s.state_reason().empty() ? "" : " (" + s.state_reason() + ")") + "\n";
  const v1::Progress& p = s.progress();
  out += "progress " + std::to_string(p.steps_done()) + "/" + std::to_string(p.steps_total()) + " steps, rig " +
         formatDuration(p.rig_time_spent_s()) + " spent, " + formatDuration(p.eta_s()) + " left (estimated " +
         formatDuration(s.estimate().rig_time_s()) + " at creation)\n";
  out += "plan     " + v1::Plan::Strategy_Name(s.plan().strategy()) + ", angles " + degList(s.plan().turntable_deg()) + "°" +
         (s.plan().basis_deg_size() > 0 ? ", basis " + degList(s.plan().basis_deg()) + "°" : "") +
         (s.plan().pairs_per_angle() > 0 ? ", k = " + std::to_string(s.plan().pairs_per_angle()) : "") + "; " +
         std::to_string(s.estimate().frames()) + " frames, " + formatBytes(s.estimate().bytes()) + "\n";
  out += "file     " + s.file_path();
  if (s.notices_size() > 0) {
    out += "\nnotices (" + std::to_string(s.notices_size()) + ", the last 10):";
    for (int i = std::max(0, s.notices_size() - 10); i < s.notices_size(); ++i) {
      const v1::Notice& n = s.notices(i);
      out += "\n  " + v1::Notice::Severity_Name(n.severity()) + " " + (n.device().empty() ? "engine" : n.device()) + ": " + n.message();
    }
  }
  if (s.decisions_size() > 0) {
    out += "\ndecisions:";
    for (const std::string& d : s.decisions()) out += "\n  " + d;
  }
  return out;
}

int endOf(const Output& o, const v1::Session& s) {
  switch (s.state()) {
    case v1::DONE:
      if (!o.json) o.print("session " + s.id() + " DONE: " + std::to_string(s.progress().steps_done()) + " steps, rig " +
                           formatDuration(s.progress().rig_time_spent_s()) + "; file " + s.file_path());
      return kExitOk;
    case v1::PAUSED:
      if (!o.json) o.note("session " + s.id() + " PAUSED: " + s.state_reason() + "\n  try: fix the cause, then brrdfctl resume " + s.id());
      return kExitSessionPaused;
    default:
      if (!o.json) o.note("session " + s.id() + " " + stateName(s.state()) + ": " + s.state_reason());
      return kExitSessionFailed;
  }
}

void writeGray16Png(const std::string& file, int width, int height, const std::vector<std::uint16_t>& pixels) {
  try {
    writePngGray16(file, width, height, pixels);  // 16-bit grey, as the camera's Mono16
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "IO", e.what(), "check the folder exists and is writable");
  }
}

void writePgm(const std::string& file, int width, int height, const std::vector<std::uint16_t>& pixels) {
  std::ofstream out(file, std::ios::binary);
  if (!out) throw ClientError(kExitFailure, "IO", "cannot write " + file, "check the folder exists and is writable");
  out << "P5\n" << width << " " << height << "\n65535\n";
  for (std::uint16_t v : pixels) {
    const char be[2] = {static_cast<char>(v >> 8), static_cast<char>(v & 0xFF)};  // PGM is big-endian
    out.write(be, 2);
  }
  if (!out) throw ClientError(kExitFailure, "IO", "cannot write " + file + " (disk full?)", "");
}

std::string hex(const unsigned char* data, std::size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < n; ++i) out += digits[data[i] >> 4], out += digits[data[i] & 15];
  return out;
}

std::string sha256File(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (in.gcount() > 0) EVP_DigestUpdate(ctx, buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  EVP_DigestFinal_ex(ctx, digest, &n);
  EVP_MD_CTX_free(ctx);
  return hex(digest, n);
}

}  // namespace

// ---- commands -----------------------------------------------------------------------------------

v1::BuildPlanRequest buildPlanRequest(const PlanFlags& f) {
  v1::BuildPlanRequest r;
  r.set_strategy(strategyOf(f.strategy));
  r.set_first_deg(f.firstDeg);
  r.set_last_deg(f.lastDeg);
  r.set_step_deg(f.stepDeg);
  for (double b : f.basisDeg) r.add_basis_deg(b);
  r.set_pairs_per_angle(f.pairsPerAngle);
  if (!f.exposuresUs.empty()) {
    // pca-metered is defined by its metered brackets: the exposures are the ladder it meters
    // from (at the daemon's default targets, SNR 350 at the diffuse level and a floor of 1 % of it,
    // acquisition defaultMeteredBracket).
    const bool metered = r.strategy() == v1::Plan::PCA_STEERED_METERED;
    r.mutable_bracket()->set_kind(metered ? v1::Bracket::METERED : v1::Bracket::FIXED);
    if (metered) r.mutable_bracket()->set_snr(350), r.mutable_bracket()->set_floor_fraction(0.01);
    for (double e : f.exposuresUs) r.mutable_bracket()->add_exposures_us(e);
  }
  if (!f.grid.empty()) {
    const std::size_t slash = f.grid.find('/');
    double a = 0, b = 0, s = 0;
    parseRange(f.grid.substr(0, slash), a, b, s, "excitation");
    v1::PairGrid* g = r.mutable_grid();
    g->set_excitation_first_nm(a), g->set_excitation_last_nm(b), g->set_excitation_step_nm(s);
    if (slash != std::string::npos) parseRange(f.grid.substr(slash + 1), a, b, s, "emission");
    g->set_emission_first_nm(a), g->set_emission_last_nm(b), g->set_emission_step_nm(s);
  }
  r.set_table_resolution(f.tableResolution);
  r.set_uncalibrated(f.uncalibrated);
  return r;
}

int statusCommand(Connection& c, const Output& o, bool watch, double heartbeatS, double reconnectS) {
  if (!watch) {
    v1::GetStatusRequest r;
    v1::RigStatus s;
    c.check(c.rig->GetStatus(c.call().get(), r, &s), "GetStatus");
    o.print(o.json ? toJson(s) : describeStatus(s, c.settings().server));
    return kExitOk;
  }
  for (;;) {
    auto context = c.context(0);
    v1::WatchStatusRequest r;
    r.set_heartbeat_s(heartbeatS);
    auto stream = c.rig->WatchStatus(context.get(), r);
    v1::RigStatus s;
    while (stream->Read(&s)) o.print(o.json ? toJson(s) : statusOneLine(s));
    const grpc::Status end = stream->Finish();
    if (end.ok()) return kExitOk;
    if (!isConnectionLoss(end.error_code())) c.check(end, "WatchStatus");
    reconnect(c, o, end, reconnectS);
  }
}

int lockCommand(Connection& c, const Output& o, double leaseS, bool breakLock) {
  v1::AcquireLockRequest r;
  r.set_client_name(c.settings().clientName);
  r.set_lease_s(leaseS);
  r.set_break_lock(breakLock);
  v1::AcquireLockResponse a;
  c.check(c.rig->AcquireLock(c.call().get(), r, &a), "AcquireLock");
  const std::filesystem::path file = leaseFile(c.settings().server, processEnvironment());
  std::error_code ec;
  std::filesystem::create_directories(file.parent_path(), ec);
  {
    std::ofstream out(file, std::ios::trunc);
    out << a.lease_id() << "\n";
    if (!out) throw ClientError(kExitFailure, "IO", "the lock is held but its lease cannot be saved in " + file.string(),
                                "pass it on with --lease " + a.lease_id() + " or BRRDF_LEASE");
  }
  ::chmod(file.c_str(), 0600);  // the lease is the rig: only its owner reads it
  if (o.json) o.print(JsonObject().text("lease_id", a.lease_id()).number("lease_s", a.lease_s()).text("client_name", c.settings().clientName).str());
  else o.print("rig lock held by \"" + c.settings().clientName + "\" for " + formatDuration(a.lease_s()) +
               " (each manual command renews it); lease saved in " + file.string());
  return kExitOk;
}

int unlockCommand(Connection& c, const Output& o) {
  const std::string lease = savedLease(c);
  if (lease.empty()) throw ClientError(kExitRefused, "NO_LEASE", "this client holds no rig lock to release", "brrdfctl status shows who holds it");
  v1::ReleaseLockRequest r;
  r.set_lease_id(lease);
  v1::ReleaseLockResponse a;
  c.check(c.rig->ReleaseLock(c.call().get(), r, &a), "ReleaseLock");
  std::filesystem::remove(leaseFile(c.settings().server, processEnvironment()));
  o.print(o.json ? JsonObject().boolean("released", true).str() : "rig lock released");
  return kExitOk;
}

namespace {

/// One manual control call: the renewed lease into the request, the call, the rig after it.
template <class Request>
int control(Connection& c, const Output& o, const std::string& what, Request request, double deadlineS,
            grpc::Status (v1::Rig::Stub::*rpc)(grpc::ClientContext*, const Request&, v1::RigStatus*), const char* rpcName) {
  request.set_lease_id(leaseForControl(c, what));
  v1::RigStatus s;
  c.check(((*c.rig).*rpc)(c.context(deadlineS).get(), request, &s), rpcName);
  o.print(o.json ? toJson(s) : describeStatus(s, c.settings().server));
  return kExitOk;
}

}  // namespace

int homeCommand(Connection& c, const Output& o) { return control(c, o, "home", v1::HomeRequest{}, 120, &v1::Rig::Stub::Home, "Home"); }

int moveCommand(Connection& c, const Output& o, double deg) {
  v1::MoveRequest r;
  r.set_turntable_deg(deg);
  return control(c, o, "move", r, 120, &v1::Rig::Stub::Move, "Move");
}

int tuneCommand(Connection& c, const Output& o, std::optional<double> illuminationNm, std::optional<double> detectionNm) {
  if (!illuminationNm && !detectionNm)
    throw ClientError(kExitUsage, "USAGE", "tune needs --illumination NM, --detection NM or both", "e.g. brrdfctl tune --illumination 480 --detection 560");
  v1::TuneFiltersRequest r;
  r.set_illumination_nm(illuminationNm.value_or(0.0));
  r.set_detection_nm(detectionNm.value_or(0.0));
  return control(c, o, "tune", r, 60, &v1::Rig::Stub::TuneFilters, "TuneFilters");
}

int ledCommand(Connection& c, const Output& o, int slot) {
  v1::SelectLedRequest r;
  r.set_slot(slot);
  return control(c, o, "led", r, 60, &v1::Rig::Stub::SelectLed, "SelectLed");
}

int snapCommand(Connection& c, const Output& o, double exposureUs, bool dark, const std::string& file) {
  if (!file.empty() && !(file.ends_with(".png") || file.ends_with(".pgm")))
    throw ClientError(kExitUsage, "USAGE", "-o " + file + ": the frame is saved as .png or .pgm (16-bit)", "e.g. -o frame.png");
  v1::SnapFrameRequest r;
  r.set_lease_id(leaseForControl(c, "snap"));
  r.set_exposure_us(exposureUs);
  r.set_dark(dark);
  auto context = c.context(std::max(60.0, exposureUs * 1e-6 * 2 + 30));
  auto stream = c.rig->SnapFrame(context.get(), r);
  v1::FrameChunk chunk;
  std::string bytes;
  int width = 0, height = 0;
  double exposure = exposureUs;
  while (stream->Read(&chunk)) {
    if (chunk.width_px() != 0) width = static_cast<int>(chunk.width_px()), height = static_cast<int>(chunk.height_px()), exposure = chunk.exposure_us();
    if (bytes.size() < chunk.total_bytes()) bytes.resize(chunk.total_bytes());
    if (chunk.offset_bytes() + chunk.data().size() > bytes.size())
      throw ClientError(kExitFailure, "DATA", "SnapFrame sent a chunk beyond the frame's " + std::to_string(bytes.size()) + " bytes", "");
    std::copy(chunk.data().begin(), chunk.data().end(), bytes.begin() + static_cast<std::ptrdiff_t>(chunk.offset_bytes()));
  }
  c.check(stream->Finish(), "SnapFrame");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (n == 0 || bytes.size() != n * 2)
    throw ClientError(kExitFailure, "DATA", "SnapFrame sent " + std::to_string(bytes.size()) + " bytes for a " + std::to_string(width) + "×" +
                                                std::to_string(height) + " frame", "");
  std::vector<std::uint16_t> pixels(n);
  double sum = 0;
  std::uint16_t lo = 0xFFFF, hi = 0;
  for (std::size_t i = 0; i < n; ++i) {
    pixels[i] = static_cast<std::uint16_t>(static_cast<unsigned char>(bytes[2 * i]) | (static_cast<unsigned char>(bytes[2 * i + 1]) << 8));
    sum += pixels[i];
    lo = std::min(lo, pixels[i]), hi = std::max(hi, pixels[i]);
  }
  if (file.ends_with(".png")) writeGray16Png(file, width, height, pixels);
  else if (!file.empty()) writePgm(file, width, height, pixels);
  const double mean = sum / static_cast<double>(n);
  if (o.json)
    o.print(JsonObject().integer("width_px", width).integer("height_px", height).number("exposure_us", exposure).boolean("dark", dark)
                .number("mean_dn", mean).integer("min_dn", lo).integer("max_dn", hi).text("file", file).str());
  else
    o.print(std::to_string(width) + "×" + std::to_string(height) + " frame, " + formatDuration(exposure * 1e-6) + (dark ? " dark" : "") +
            ": mean " + formatFixed(mean, 1) + " DN, min " + std::to_string(lo) + ", max " + std::to_string(hi) +
            (file.empty() ? "" : "; saved as " + file));
  return kExitOk;
}

int planCommand(Connection& c, const Output& o, const PlanFlags& flags, const std::string& outFile, bool estimate) {
  const v1::BuildPlanRequest request = buildPlanRequest(flags);
  v1::Plan plan;
  c.check(c.plans->BuildPlan(c.call().get(), request, &plan), "BuildPlan");
  v1::PlanEstimate e;
  c.check(c.plans->EstimatePlan(c.call().get(), plan, &e), "EstimatePlan");
  if (!outFile.empty()) {
    google::protobuf::util::JsonPrintOptions pretty;
    pretty.preserve_proto_field_names = true;
    pretty.add_whitespace = true;
    std::string text;
    (void)google::protobuf::util::MessageToJsonString(plan, &text, pretty);
    std::ofstream out(outFile, std::ios::trunc);
    out << text;
    if (!out) throw ClientError(kExitFailure, "IO", "cannot write the plan to " + outFile, "check the folder exists and is writable");
  }
  if (o.json) {
    o.print(JsonObject().raw("plan", toJson(plan)).raw("estimate", toJson(e)).str());
  } else if (estimate || !outFile.empty()) {
    o.print(v1::Plan::Strategy_Name(plan.strategy()) + " plan, angles " + degList(plan.turntable_deg()) + "°: " + describeEstimate(e) +
            (outFile.empty() ? "" : "\nplan written to " + outFile));
  } else {
    o.print(toJson(plan));
  }
  return kExitOk;
}

int captureCommand(Connection& c, const Output& o, const CaptureFlags& f) {
  if (f.sample.empty()) throw ClientError(kExitUsage, "USAGE", "capture needs --sample NAME (what is on the turntable)", "e.g. --sample fluorescent-yellow");
  v1::Plan plan;
  if (f.plan == "full" || f.plan == "pca" || f.plan == "pca-metered" || f.plan == "ours" || f.plan == "calibration") {
    PlanFlags pf = f.planFlags;
    pf.strategy = f.plan;
    c.check(c.plans->BuildPlan(c.call().get(), buildPlanRequest(pf), &plan), "BuildPlan");
  } else {
    plan = readPlanFile(f.plan);
    if (f.planFlags.uncalibrated) plan.set_uncalibrated(true);
  }
  v1::PlanEstimate e;
  c.check(c.plans->ValidatePlan(c.call().get(), plan, &e), "ValidatePlan");
  v1::CreateSessionRequest create;
  std::string name = f.name;
  if (name.empty()) {
    char when[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M", std::localtime(&now));
    name = f.sample + " " + when;
  }
  create.set_name(name);
  create.set_material(f.sample);
  *create.mutable_plan() = plan;
  v1::Session session;
  c.check(c.sessions->CreateSession(c.call().get(), create, &session), "CreateSession");
  v1::SessionRequest start;
  start.set_id(session.id());
  c.check(c.sessions->StartSession(c.call().get(), start, &session), "StartSession");
  if (o.json && !f.follow) {
    o.print(toJson(session));
    return kExitOk;
  }
  if (!o.json)
    o.print("session " + session.id() + " started: " + v1::Plan::Strategy_Name(plan.strategy()) + " plan, " + describeEstimate(e) +
            "\nfile on the daemon: " + session.file_path());
  if (!f.follow) {
    if (!o.json) o.print("follow it with: brrdfctl show " + session.id() + " --follow");
    return kExitOk;
  }
  return followSession(c, o, session.id(), f.reconnectS);
}

int followSession(Connection& c, const Output& o, const std::string& id, double reconnectS) {
  const auto wallStart = Clock::now();
  double rigAtStart = -1;
  v1::Session last;
  bool haveSession = false;
  int lastDecile = -1;
  auto show = [&](const v1::Progress& p) {
    if (rigAtStart < 0) rigAtStart = p.rig_time_spent_s();
    ProgressView v;
    v.stepsDone = p.steps_done();
    v.stepsTotal = p.steps_total();
    v.rigSpentS = p.rig_time_spent_s();
    v.rigLeftS = p.eta_s();
    v.wallSpentS = secondsSince(wallStart);
    const double rigRate = (p.rig_time_spent_s() - rigAtStart) / std::max(1e-3, v.wallSpentS);  // rig s per wall s
    v.wallLeftS = rigRate > 0 ? p.eta_s() / rigRate : -1;
    if (o.bar) {
      o.drawBar(progressLine(v));
    } else if (!o.json) {
      const double total = v.rigSpentS + v.rigLeftS;
      const int decile = total > 0 ? static_cast<int>(std::floor(10.0 * v.rigSpentS / total)) : 0;
      if (decile > lastDecile) {  // never backwards (an adaptive plan may grow its total)
        lastDecile = decile;
        o.print("progress " + std::to_string(decile * 10) + "%: " + std::to_string(v.stepsDone) + "/" + std::to_string(v.stepsTotal) +
                " steps, rig " + formatDuration(v.rigSpentS) + " of " + formatDuration(total));
      }
    }
  };
  for (;;) {
    auto context = c.context(0);
    v1::SessionRequest r;
    r.set_id(id);
    auto stream = c.sessions->WatchSession(context.get(), r);
    v1::SessionEvent ev;
    while (stream->Read(&ev)) {
      switch (ev.event_case()) {
        case v1::SessionEvent::kSnapshot: {
          const bool changed = !haveSession || last.state() != ev.snapshot().state();
          last = ev.snapshot();
          haveSession = true;
          if (o.json) {
            v1::Session brief = last;
            brief.clear_notices();
            brief.clear_decisions();
            o.print(JsonObject().raw("session", toJson(brief)).str());
          } else if (changed && (last.state() == v1::RUNNING || last.state() == v1::CREATED)) {  // an end prints itself
            o.print("session " + id + " " + stateName(last.state()) + (last.state_reason().empty() ? "" : ": " + last.state_reason()));
          }
          if (last.state() != v1::RUNNING && last.state() != v1::CREATED) {
            context->TryCancel();
            o.endBar();
            return endOf(o, last);
          }
          show(last.progress());
          break;
        }
        case v1::SessionEvent::kProgress:
          *last.mutable_progress() = ev.progress();
          if (o.json) o.print(JsonObject().raw("progress", toJson(ev.progress())).str());
          else show(ev.progress());
          break;
        case v1::SessionEvent::kNotice:
          if (o.json) o.print(JsonObject().raw("notice", toJson(ev.notice())).str());
          else o.note(v1::Notice::Severity_Name(ev.notice().severity()) + " " + (ev.notice().device().empty() ? "engine" : ev.notice().device()) +
                      ": " + ev.notice().message());
          break;
        case v1::SessionEvent::kDecision:
          if (o.json) o.print(JsonObject().text("decision", ev.decision()).str());
          else o.note("decision: " + ev.decision());
          break;
        default: break;
      }
    }
    const grpc::Status end = stream->Finish();
    o.endBar();
    if (end.ok()) {
      // The daemon closed the stream (the session ended, or it is shutting down): ask once.
      v1::Session now;
      const grpc::Status got = c.sessions->GetSession(c.call().get(), r, &now);
      if (got.ok() && now.state() != v1::RUNNING && now.state() != v1::CREATED) {
        if (o.json) o.print(JsonObject().raw("session", toJson(now)).str());
        return endOf(o, now);
      }
      if (got.ok()) continue;
      if (!isConnectionLoss(got.error_code())) c.check(got, "GetSession");
      reconnect(c, o, got, reconnectS);
      continue;
    }
    if (!isConnectionLoss(end.error_code())) c.check(end, "WatchSession");
    reconnect(c, o, end, reconnectS);
  }
}

int sessionsCommand(Connection& c, const Output& o, const std::vector<std::string>& states) {
  v1::ListSessionsRequest r;
  for (const std::string& s : states) {
    v1::SessionState state{};
    std::string upper = s;
    std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char ch) { return static_cast<char>(std::toupper(ch)); });
    if (!v1::SessionState_Parse(upper, &state) || state == v1::SESSION_STATE_UNSPECIFIED)
      throw ClientError(kExitUsage, "USAGE", "--state " + s + " is not a session state", "created, running, paused, done, failed or cancelled");
    r.add_states(state);
  }
  v1::ListSessionsResponse a;
  c.check(c.sessions->ListSessions(c.call().get(), r, &a), "ListSessions");
  if (o.json) {
    o.print(toJson(a));
    return kExitOk;
  }
  if (a.sessions_size() == 0) {
    o.print("no sessions");
    return kExitOk;
  }
  std::vector<std::vector<std::string>> rows{{"id", "state", "steps", "rig time", "left", "strategy", "sample", "name"}};
  for (const v1::Session& s : a.sessions())
    rows.push_back({s.id(), stateName(s.state()), std::to_string(s.progress().steps_done()) + "/" + std::to_string(s.progress().steps_total()),
                    formatDuration(s.progress().rig_time_spent_s()),
                    s.state() == v1::DONE ? "-" : formatDuration(s.progress().eta_s()), v1::Plan::Strategy_Name(s.plan().strategy()),
                    s.material(), s.name()});
  std::string table = formatTable(rows);
  table.pop_back();
  o.print(table);
  return kExitOk;
}

int showCommand(Connection& c, const Output& o, const std::string& id, bool follow, double reconnectS) {
  v1::SessionRequest r;
  r.set_id(id);
  v1::Session s;
  c.check(c.sessions->GetSession(c.call().get(), r, &s), "GetSession");
  if (!follow || (s.state() != v1::RUNNING && s.state() != v1::CREATED)) {
    o.print(o.json ? toJson(s) : describeSession(s));
    return follow ? endOf(o, s) : kExitOk;
  }
  if (!o.json) o.print(describeSession(s));
  return followSession(c, o, id, reconnectS);
}

int pauseCommand(Connection& c, const Output& o, const std::string& id, const std::string& reason) {
  v1::SessionRequest r;
  r.set_id(id);
  r.set_reason(reason);
  v1::Session s;
  c.check(c.sessions->PauseSession(c.context(30).get(), r, &s), "PauseSession");
  o.print(o.json ? toJson(s) : "session " + id + " " + stateName(s.state()) + (s.state_reason().empty() ? "" : ": " + s.state_reason()));
  return kExitOk;
}

int resumeCommand(Connection& c, const Output& o, const std::string& id) {
  v1::SessionRequest r;
  r.set_id(id);
  v1::Session s;
  c.check(c.sessions->ResumeSession(c.context(60).get(), r, &s), "ResumeSession");
  o.print(o.json ? toJson(s) : "session " + id + " " + stateName(s.state()) + (s.state_reason().empty() ? "" : ": " + s.state_reason()));
  return kExitOk;
}

int cancelCommand(Connection& c, const Output& o, const std::string& id, const std::string& reason) {
  v1::CancelSessionRequest r;
  r.set_id(id);
  r.set_reason(reason.empty() ? "cancelled by " + c.settings().clientName + " (brrdfctl)" : reason);
  v1::Session s;
  c.check(c.sessions->CancelSession(c.context(30).get(), r, &s), "CancelSession");
  o.print(o.json ? toJson(s) : "session " + id + " " + stateName(s.state()) + (s.state_reason().empty() ? "" : ": " + s.state_reason()));
  return kExitOk;
}

int fetchCommand(Connection& c, const Output& o, const std::string& id, const std::string& file, double reconnectS) {
  if (file.empty()) throw ClientError(kExitUsage, "USAGE", "fetch needs -o FILE.h5", "e.g. brrdfctl fetch " + id + " -o session.h5");
  const std::string part = file + ".part";
  std::uintmax_t have = std::filesystem::exists(part) ? std::filesystem::file_size(part) : 0;
  const std::uintmax_t resumedFrom = have;
  if (resumedFrom > 0 && !o.json) o.note("continuing the download in " + part + " at " + formatBytes(resumedFrom));
  const auto wallStart = Clock::now();
  std::string expected;
  std::uint64_t total = 0;
  for (;;) {
    std::ofstream out(part, std::ios::binary | std::ios::app);
    if (!out) throw ClientError(kExitFailure, "IO", "cannot write " + part, "check the folder exists and is writable");
    v1::DownloadRequest r;
    r.set_session_id(id);
    r.set_offset_bytes(have);
    auto context = c.context(0);
    auto stream = c.data->DownloadSessionFile(context.get(), r);
    v1::FileChunk chunk;
    while (stream->Read(&chunk)) {
      if (chunk.offset_bytes() != have)
        throw ClientError(kExitFailure, "DATA", "the daemon sent bytes at " + std::to_string(chunk.offset_bytes()) + ", expected " + std::to_string(have), "");
      out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
      if (!out) throw ClientError(kExitFailure, "IO", "cannot write " + part + " (disk full?); the download continues from there when run again", "");
      have += chunk.data().size();
      total = chunk.total_bytes();
      if (!chunk.sha256().empty()) expected = hex(reinterpret_cast<const unsigned char*>(chunk.sha256().data()), chunk.sha256().size());
      if (o.bar && total > 0) {
        const double t = secondsSince(wallStart);
        const double rate = static_cast<double>(have - resumedFrom) / std::max(1e-3, t);
        o.drawBar(progressBar(static_cast<double>(have) / static_cast<double>(total), 24) + " " + formatBytes(have) + " of " + formatBytes(total) + "  " + formatBytes(static_cast<std::uint64_t>(rate)) + "/s  ETA " +
                  formatDuration(rate > 0 ? static_cast<double>(total - have) / rate : -1));
      }
    }
    out.close();
    const grpc::Status end = stream->Finish();
    o.endBar();
    if (end.ok()) break;
    // brrdfd refuses an offset beyond the file as INVALID_ARGUMENT ("offset_bytes … is beyond the file's …").
    if ((end.error_code() == grpc::StatusCode::OUT_OF_RANGE || end.error_code() == grpc::StatusCode::INVALID_ARGUMENT) && have > 0) {
      // The .part is longer than the file (another session's, or the file shrank): start over.
      std::filesystem::remove(part);
      throw ClientError(kExitFailure, "OUT_OF_RANGE", part + " does not fit this session's file (" + end.error_message() + "); removed it",
                        "run the same fetch again: it starts over");
    }
    if (!isConnectionLoss(end.error_code())) c.check(end, "DownloadSessionFile");
    reconnect(c, o, end, reconnectS);
  }
  const std::string got = sha256File(part);
  if (expected.empty() || got != expected) {
    std::filesystem::remove(part);
    throw ClientError(kExitChecksum, "CHECKSUM",
                      "the download of " + id + " does not match the daemon's SHA-256 (" + (expected.empty() ? "none sent" : expected) +
                          ", received " + got + "); removed " + part,
                      "run the same fetch again; a session still running changes its file as it is read — fetch it when DONE or PAUSED");
  }
  std::filesystem::rename(part, file);
  if (o.json)
    o.print(JsonObject().text("file", file).integer("bytes", static_cast<std::int64_t>(have)).text("sha256", got)
                .integer("resumed_from", static_cast<std::int64_t>(resumedFrom)).str());
  else
    o.print(file + ": " + formatBytes(have) + ", SHA-256 " + got + " verified" +
            (resumedFrom > 0 ? " (continued from " + formatBytes(resumedFrom) + ")" : ""));
  return kExitOk;
}

int renderCommand(const Output& o, const std::string& sessionFile, const std::string& png, const RenderOptions& options) {
  if (png.empty()) throw ClientError(kExitUsage, "USAGE", "render needs -o FILE.png", "");
  RenderResult r;
  try {
    r = renderSphere(sessionFile, png, options);
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "RENDER", e.what(), "is it a session file (brrdfctl fetch ID -o FILE.h5)?");
  }
  if (o.json) o.print(JsonObject().text("file", r.file.string()).integer("width_px", r.widthPx).integer("height_px", r.heightPx).str());
  else o.print(r.file.string() + ": " + std::to_string(r.widthPx) + "×" + std::to_string(r.heightPx) + " sphere rendering");
  return kExitOk;
}

int renderScenesCommand(const Output& o, const std::string& sessionFile, const SceneRenderOptions& options) {
  if (options.material.empty() == sessionFile.empty())
    throw ClientError(kExitUsage, "USAGE", "render --scene needs a session FILE or --material NAME (one of them)", "");
  PairSet pairs;
  TableData table;
  std::vector<RenderScene> scenes;
  std::string title;
  try {
    if (options.material.empty()) {
      SessionTable st = sessionTable(sessionFile, options.includeFilled);
      pairs = std::move(st.pairs);
      table = std::move(st.table);
    } else {
      table = materialTruthTable(options.material, options.resolution);
    }
    title = options.material.empty() ? sessionFile : options.material + " (ground truth, " + std::to_string(options.resolution) + "³ table)";
    for (const std::string& s : options.scenes.empty() ? std::vector<std::string>{"daylight", "incandescent", "uva"} : options.scenes)
      scenes.push_back(sceneByName(s, options.sizePx));
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "RENDER", e.what(), "brrdfctl render --help; scenes: docs/render.md");
  }
  std::vector<std::string> exported;
  try {
    if (!options.exportTable.empty()) writeTableExport(options.exportTable, pairs, table, title), exported.push_back(options.exportTable);
    if (!options.exportMerl.empty()) writeMerlDiagonal(options.exportMerl, pairs, table, options.merlBand), exported.push_back(options.exportMerl);
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "RENDER", e.what(), "");
  }
  if (!options.choose) {
    std::string list = "[";
    for (const std::string& f : exported) list += (list.size() > 1 ? "," : "") + std::string("\"") + f + "\"";
    if (o.json) o.print(JsonObject().text("table", title).raw("exported", list + "]").str());
    else for (const std::string& f : exported) o.print(f + ": exported (docs/render.md \"Exports\")");
    return kExitOk;
  }
  for (RenderScene& s : scenes) s.sizePx = options.sizePx;  // one sheet, one tile size
  const DeltaETolerance tolerance{options.meanDeltaE, options.p99DeltaE};
  std::vector<RepresentationChoice> choices;
  std::vector<Representation> candidates;
  SheetResult sheet;
  try {
    candidates = candidateRepresentations(pairs, table, cieD65());
    if (!options.sheetPrefix.empty()) {
      sheet = writeComparisonSheet(pairs, table, candidates, title, scenes, options.sheetPrefix, tolerance);
      choices = sheet.choices;
    } else {
      for (const RenderScene& s : scenes) choices.push_back(chooseRepresentation(pairs, table, candidates, s, tolerance, nullptr, threadedRows()));
    }
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "RENDER", e.what(), "");
  }
  std::vector<StillLifeResult> stillLifes;
  if (!options.stillLifePrefix.empty()) {
    try {
      for (const RenderScene& s : scenes)
        stillLifes.push_back(writeStillLife(pairs, table, candidates, {"bispectral", "RGB×RGB", "spectral", "RGB"}, s,
                                            options.stillLifeWidthPx, options.stillLifePrefix + "-" + s.name + ".png"));
    } catch (const std::exception& e) {
      throw ClientError(kExitFailure, "RENDER", e.what(), "");
    }
  }
  // The file of the smallest representation every scene accepts (the bispectral table when none).
  std::string chosenFile;
  if (!options.writeChosen.empty()) {
    try {
      std::size_t best = candidates.size() - 1;  // the bispectral table
      for (std::size_t k = 0; k < candidates.size(); ++k) {
        const bool everywhere = std::all_of(choices.begin(), choices.end(), [&](const RepresentationChoice& c) { return c.scores[k].withinTolerance; });
        if (everywhere && candidates[k].bytes < candidates[best].bytes) best = k;
      }
      writeRepresentation(options.writeChosen, pairs, table, candidates[best], title);
      chosenFile = candidates[best].name();
    } catch (const std::exception& e) {
      throw ClientError(kExitFailure, "RENDER", e.what(), "");
    }
  }
  std::string json = "[", text;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const RepresentationChoice& c = choices[i];
    std::string scores = "[";
    for (const RepresentationScore& s : c.scores)
      scores += (scores.size() > 1 ? "," : "") + JsonObject().text("name", s.name).integer("bytes", static_cast<std::int64_t>(s.bytes))
                                                  .number("mean_delta_e00", s.meanDeltaE).number("p99_delta_e00", s.p99DeltaE)
                                                  .number("max_delta_e00", s.maxDeltaE).boolean("within_tolerance", s.withinTolerance).str();
    scores += "]";
    json += (i ? "," : "") + JsonObject().text("scene", scenes[i].name).text("chosen", c.chosenName).text("papers_choice", papersChoice(c))
                                 .raw("scores", scores).str();
    const RepresentationScore* chosen = c.chosen < c.scores.size() ? &c.scores[c.chosen] : nullptr;
    text += scenes[i].name + ": " + c.chosenName +
            (chosen ? " (" + std::to_string(chosen->bytes) + " bytes, mean ΔE00 " + formatFixed(chosen->meanDeltaE, 3) + ", 99th percentile " +
                          formatFixed(chosen->p99DeltaE, 3) + ")"
                    : std::string()) +
            "; among RGB, RGB×RGB, spectral, bispectral: " + papersChoice(c) + "\n";
  }
  json += "]";
  JsonObject out;
  out.text("table", title).raw("scenes", json);
  if (!sheet.png.empty())
    out.text("sheet_png", sheet.png.string()).text("sheet_markdown", sheet.markdown.string()).text("sheet_chart", sheet.chart.string());
  if (!chosenFile.empty()) out.raw("chosen_file", JsonObject().text("file", options.writeChosen).text("representation", chosenFile).str());
  std::string stillJson = "[", stillText;
  for (const StillLifeResult& r : stillLifes) {
    stillJson += (stillJson.size() > 1 ? "," : "") + JsonObject().text("file", r.png.string()).integer("width_px", r.widthPx)
                                                         .integer("height_px", r.heightPx)
                                                         .integer("uncovered_pixels", static_cast<std::int64_t>(r.uncoveredPixels)).str();
    stillText += "still life: " + r.png.string() + " (bispectral | RGB×RGB | spectral | RGB)\n";
  }
  if (!stillLifes.empty()) out.raw("still_lifes", stillJson + "]");
  if (o.json) o.print(out.str());
  else
    o.print(text + (sheet.png.empty() ? std::string() : "sheet: " + sheet.png.string() + ", scores: " + sheet.markdown.string() + ", chart: " + sheet.chart.string()) +
            (chosenFile.empty() ? std::string() : (sheet.png.empty() ? "" : "\n") + options.writeChosen + ": " + chosenFile + ", accepted by every scene") +
            (stillText.empty() ? std::string() : (sheet.png.empty() && chosenFile.empty() ? "" : "\n") + stillText.substr(0, stillText.size() - 1)));
  return kExitOk;
}

namespace {

/// "; diagonal measured 61.2 dB, fluorescent measured 31.0 dB, …": the classes with entries.
std::string classesLine(const AccuracyFigures& a) {
  std::string line;
  for (const AccuracyClass& k : a.classes) {
    if (k.entries == 0) continue;
    line += (line.empty() ? "\n  by class: " : ", ") + k.pairs + " " + k.state + " " +
            (std::isinf(k.psnrDb) ? std::string("exact") : std::isfinite(k.psnrDb) ? formatFixed(k.psnrDb, 1) + " dB" : std::string("-"));
  }
  return line;
}

}  // namespace

int reportCommand(const Output& o, const std::string& sessionFile, const std::string& folder, const ReportOptions& options) {
  if (folder.empty()) throw ClientError(kExitUsage, "USAGE", "report needs -o DIR", "");
  ReportResult r;
  try {
    r = writeReport(sessionFile, folder, options);
  } catch (const std::exception& e) {
    throw ClientError(kExitFailure, "REPORT", e.what(), "is it a session file (brrdfctl fetch ID -o FILE.h5)?");
  }
  if (o.json) {
    o.print(r.json);
    return kExitOk;
  }
  std::string text = (r.calibration.rfind("uncalibrated", 0) == 0 ? "UNCALIBRATED — " : "") + r.calibration + "\nreport: " + r.index.string() + " (" + std::to_string(r.images.size()) + " images)\nrig time " +
                     formatDuration(r.rigTimeS) + " vs " + formatDuration(r.fullPlanRigTimeS) + " for the FULL plan" +
                     (r.fullPlanExtrapolated ? " (extrapolated)" : "") +
                     (r.fullPlanRigTimeS > 0 ? " = " + formatFixed(r.rigTimeS / r.fullPlanRigTimeS, 2) + "×" : "");
  const auto accuracyLine = [](const AccuracyFigures& a) {
    return "\naccuracy vs " + a.material + (a.scaleFitted ? " (fitted per-pair scale)" : " (no scale, sr^-1)") +
           ": PSNR measured " + formatFixed(a.psnrMeasuredDb, 1) + " dB, reconstructed " +
           (std::isfinite(a.psnrReconstructedDb) ? formatFixed(a.psnrReconstructedDb, 1) + " dB" : std::string("-")) +
           "; relative RMSE " + formatFixed(a.relativeRmseMeasured, 4) + " / " +
           (std::isfinite(a.relativeRmseReconstructed) ? formatFixed(a.relativeRmseReconstructed, 4) : std::string("-")) +
           classesLine(a);
  };
  if (r.accuracy) text += accuracyLine(*r.accuracy);
  if (r.accuracyFittedScale) text += accuracyLine(*r.accuracyFittedScale);
  o.print(text);
  return kExitOk;
}

}  // namespace brrdf::client
