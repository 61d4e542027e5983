// daemon_fixture.hpp — brrdf-sim and brrdfd in one test process, talking over the real
// protocols (Modbus TCP, ASCII over TCP, GigE Vision on 127.0.0.1, gRPC on loopback).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "brrdf/daemon/config.hpp"
#include "brrdf/daemon/services.hpp"
#include "brrdf/sim/material_file.hpp"
#include "brrdf/sim/rig.hpp"
#include "brrdf/v1/data.grpc.pb.h"
#include "brrdf/v1/plan.grpc.pb.h"
#include "brrdf/v1/rig.grpc.pb.h"
#include "brrdf/v1/session.grpc.pb.h"

namespace brrdf::test {

namespace v1 = brrdf::v1;

inline constexpr int kWidthPx = 136, kHeightPx = 102;

inline sim::SimRigOptions smallSimOptions(double timeScale = 200) {
  sim::SimRigOptions o;
  o.config = sim::SimRigConfig::defaults().withResolution(kWidthPx, kHeightPx);
  o.timeScale = timeScale;
  o.anyPorts = true;
  o.servePtys = false;
  o.controlPort = 0;
  return o;
}

/// The hal rig config of a simulator at `at`: the intrinsics at brrdf-sim's 1360×1024 sensor,
/// which the daemon scales to the camera's delivered size (as brrdf-sim's reduced sizes do).
inline std::string rigTomlFor(const sim::SimRigEndpoints& at) {
  return "[geometry]\nfocal_px = 10000\nsensor_width_px = 1360\nsensor_height_px = 1024\n"
         "[turntable]\nuri = \"modbus-tcp://127.0.0.1:" + std::to_string(at.modbusTcp) + "?unit=1\"\nmove_timeout_s = 20\n"
         "[illumination_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.illuminationFilterTcp) + "\"\n"
         "[detection_filter]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.detectionFilterTcp) + "\"\n"
         "[led_wheel]\nuri = \"tcp://127.0.0.1:" + std::to_string(at.wheelTcp) + "\"\nopen_slot = 1\ndark_slot = 6\nmove_timeout_s = 3\n"
         "[[led_wheel.leds]]\nslot = 2\nnominal_nm = 380\n"
         "[camera]\nuri = \"gige://127.0.0.1\"\nframe_timeout_s = 3\n";
}

/// The rig config's [spectral] section for a simulator config: its transmission curves, as a
/// lab's datasheets would state them (what a CALIBRATION plan needs).
inline std::string spectralTomlFor(const sim::SimRigConfig& c) {
  auto table = [](const SampledSpectrum& s) {
    std::string out = "[";
    for (std::size_t i = 0; i < s.wavelengthsNm().size(); ++i)
      out += (i ? ", [" : "[") + std::to_string(s.wavelengthsNm()[i]) + ", " + std::to_string(s.values()[i]) + "]";
    return out + "]";
  };
  auto filter = [](const char* name, const sim::TunableFilterConfig& f) {
    return std::string("[spectral.") + name + "]\nmin_nm = " + std::to_string(f.minNm) + "\nmax_nm = " + std::to_string(f.maxNm) +
           "\nfwhm_at_min_nm = " + std::to_string(f.fwhmAtMinNm) + "\nfwhm_at_max_nm = " + std::to_string(f.fwhmAtMaxNm) +
           "\npeak_transmission = " + std::to_string(f.peakTransmission) + "\nleakage = " + std::to_string(f.leakage) + "\n";
  };
  return "[spectral]\nsource = " + table(c.xenonSpectrum) + "\ncamera_qe = " + table(c.sensor.quantumEfficiency) + "\n" +
         filter("illumination_filter", c.illuminationFilter) + filter("detection_filter", c.detectionFilter);
}

inline std::filesystem::path freshDir(const std::string& name) {
  static std::mt19937 random{std::random_device{}()};
  const auto dir = std::filesystem::temp_directory_path() / ("brrdfd-test-" + name + "-" + std::to_string(random()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline void writeText(const std::filesystem::path& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
}

/// brrdfd.toml for a test: storage and socket in `dir`, any free TCP port; `minFreeMb` is
/// [storage] min_free_mb, `storageExtra` more lines of [storage] (e.g. the resume checkpoint's).
inline std::string daemonToml(const std::string& extra = "", std::uint64_t minFreeMb = 1, const std::string& storageExtra = "") {
  return "[rig]\nconfig = \"rig.toml\"\n[storage]\ndir = \"sessions\"\nmin_free_mb = " + std::to_string(minFreeMb) + "\n" +
         storageExtra +
         "[listen]\ntcp = \"127.0.0.1:0\"\n[capture]\ntable_resolution = 16\nretries = 2\n"
         "[sensor]\nread_noise_dn = 2.42\nblack_level_dn = 100\nsaturation_dn = 57100\n" + extra;
}

/// The small FULL plan: 2 angles × 6 pairs (λ 400/560/720 nm) × 3 exposures.
inline v1::Plan smallFullPlan(std::vector<double> anglesDeg = {30, 60}, std::vector<double> exposuresUs = {1000, 20000, 400000}) {
  v1::Plan plan;
  plan.set_strategy(v1::Plan::FULL);
  for (double a : anglesDeg) plan.add_turntable_deg(a);
  plan.mutable_bracket()->set_kind(v1::Bracket::FIXED);
  for (double t : exposuresUs) plan.mutable_bracket()->add_exposures_us(t);
  v1::PairGrid* g = plan.mutable_grid();
  g->set_excitation_first_nm(400), g->set_excitation_last_nm(720), g->set_excitation_step_nm(160);
  g->set_emission_first_nm(400), g->set_emission_last_nm(720), g->set_emission_step_nm(160);
  // The fixtures' daemons have no calibration: the plans say they measure uncalibrated (a
  // session is refused otherwise; test_calibration.cpp checks the refusal and the calibrated path).
  plan.set_uncalibrated(true);
  return plan;
}

/// A channel that retries connecting every 50–100 ms (gRPC's default backoff grows to minutes:
/// a client waiting for a restarting daemon would see it long after it is up).
inline std::shared_ptr<grpc::Channel> fastReconnectChannel(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 50);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 50);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 100);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

struct Clients {
  explicit Clients(const std::string& address) : Clients(grpc::CreateChannel(address, grpc::InsecureChannelCredentials())) {}
  explicit Clients(std::shared_ptr<grpc::Channel> c)
      : channel(std::move(c)),
        rig(v1::Rig::NewStub(channel)),
        plans(v1::Plans::NewStub(channel)),
        sessions(v1::Sessions::NewStub(channel)),
        data(v1::Data::NewStub(channel)) {}
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Rig::Stub> rig;
  std::unique_ptr<v1::Plans::Stub> plans;
  std::unique_ptr<v1::Sessions::Stub> sessions;
  std::unique_ptr<v1::Data::Stub> data;

  grpc::Status getSession(const std::string& id, v1::Session& out) {
    grpc::ClientContext context;
    v1::SessionRequest r;
    r.set_id(id);
    return sessions->GetSession(&context, r, &out);
  }
  /// Polls GetSession until `done(session)` or the timeout; returns the last answer.
  v1::Session waitFor(const std::string& id, const std::function<bool(const v1::Session&)>& done, double timeoutS = 120) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeoutS);
    v1::Session s;
    while (std::chrono::steady_clock::now() < until) {
      if (getSession(id, s).ok() && done(s)) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return s;
  }
  v1::Session create(const v1::Plan& plan, const std::string& name = "test", grpc::Status* status = nullptr) {
    grpc::ClientContext context;
    v1::CreateSessionRequest r;
    r.set_name(name);
    r.set_material("spectralon");
    *r.mutable_plan() = plan;
    v1::Session s;
    const grpc::Status st = sessions->CreateSession(&context, r, &s);
    if (status) *status = st;
    return s;
  }
  grpc::Status call(grpc::Status (v1::Sessions::Stub::*method)(grpc::ClientContext*, const v1::SessionRequest&, v1::Session*),
                    const std::string& id, v1::Session* out = nullptr) {
    grpc::ClientContext context;
    v1::SessionRequest r;
    r.set_id(id);
    v1::Session ignored;
    return ((*sessions).*method)(&context, r, out ? out : &ignored);
  }
};

/// A simulator and a daemon on it, both in this process.
struct DaemonFixture {
  explicit DaemonFixture(const std::string& name, const std::string& extraToml = "", double timeScale = 200,
                         const std::string& material = "spectralon")
      : DaemonFixture(name, smallSimOptions(timeScale), material, extraToml) {}
  /// A simulator with these options (e.g. a stepped clock) and a daemon on it.
  DaemonFixture(const std::string& name, const sim::SimRigOptions& options, const std::string& material,
                const std::string& extraToml = "")
      : sim(sim::loadMaterial(material, BRRDF_MATERIALS_DIR), options), dir(freshDir(name)) {
    writeText(dir / "rig.toml", rigTomlFor(sim.endpointInfo()) + spectralTomlFor(options.config));
    writeText(dir / "brrdfd.toml", daemonToml(extraToml));
    startDaemon();
  }
  void startDaemon() {
    config = daemon::loadDaemonConfig(dir / "brrdfd.toml");
    daemon = std::make_unique<daemon::Daemon>(config);
    clients = std::make_unique<Clients>(daemon->addresses().front());
  }
  /// Rewrites brrdfd.toml (takes effect at the next startDaemon()).
  void writeDaemonConfig(const std::string& extraToml, std::uint64_t minFreeMb) {
    writeText(dir / "brrdfd.toml", daemonToml(extraToml, minFreeMb));
  }
  void stopDaemon() {
    clients.reset();
    daemon.reset();
  }
  ~DaemonFixture() {
    stopDaemon();
    std::filesystem::remove_all(dir);
  }
  sim::SimRig sim;
  std::filesystem::path dir;
  daemon::DaemonConfig config;
  std::unique_ptr<daemon::Daemon> daemon;
  std::unique_ptr<Clients> clients;
};

}  // namespace brrdf::test
