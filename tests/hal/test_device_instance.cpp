// test_device_instance.cpp — the framework wrappers against scripted fake drivers: state checks,
// retries exactly where the policy allows them, re-open after a disconnect, serialization, stats.
//
// The fakes fail the next N calls of a method with given ErrorCodes, count every call and flag
// any two calls that overlap in time. No wall-clock assertion; every wait is a bounded join.
#include <catch2/catch.hpp>

#include <atomic>
#include <deque>
#include <initializer_list>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "brrdf/hal/device_instance.hpp"

using namespace brrdf::hal;
using namespace std::chrono_literals;

namespace {

/// Shared between the test and every fake a factory opens (the instance owns the fakes).
struct Script {
  std::mutex mutex;
  std::map<std::string, std::deque<ErrorCode>> failures;
  std::map<std::string, int> counts;
  std::vector<double> exposuresSet;  ///< every setExposureUs() that reached a fake
  int opens = 0;
  int alive = 0;                     ///< fakes not yet destroyed
  std::deque<ErrorCode> openFailures;
  bool moving = false;
  bool throwOnIdentity = false;
  std::atomic<int> inFlight{0};
  std::atomic<bool> overlap{false};

  void failNext(const std::string& method, std::initializer_list<ErrorCode> codes) {
    std::lock_guard<std::mutex> lock(mutex);
    for (ErrorCode c : codes) failures[method].push_back(c);
  }
  int count(const std::string& method) {
    std::lock_guard<std::mutex> lock(mutex);
    return counts[method];
  }
  /// Counts the call and pops its scripted failure, if any.
  std::optional<Error> next(const std::string& method) {
    std::lock_guard<std::mutex> lock(mutex);
    ++counts[method];
    auto& q = failures[method];
    if (q.empty()) return std::nullopt;
    ErrorCode code = q.front();
    q.pop_front();
    return Error{code, "fake", "scripted " + std::string(toString(code)) + " in " + method};
  }
};

/// Marks a call in progress; a second one entering meanwhile means the wrapper did not serialize.
class InFlight {
public:
  explicit InFlight(Script& s) : s_(s) {
    if (s_.inFlight.fetch_add(1) != 0) s_.overlap = true;
    std::this_thread::yield();  // widen the window a concurrent caller would have to hit
  }
  ~InFlight() { s_.inFlight.fetch_sub(1); }
  InFlight(const InFlight&) = delete;
  InFlight& operator=(const InFlight&) = delete;

private:
  Script& s_;
};

DeviceIdentity fakeIdentity() { return DeviceIdentity{"fake", "0001", "1.0", "fake://"}; }

template <typename T>
Result<T> answer(Script& s, const std::string& method, T value) {
  InFlight f(s);
  if (auto e = s.next(method)) return *e;
  return value;
}

class FakeDevice {
public:
  explicit FakeDevice(std::shared_ptr<Script> s) : s_(std::move(s)) {
    std::lock_guard<std::mutex> lock(s_->mutex);
    ++s_->alive;
  }
  ~FakeDevice() {
    std::lock_guard<std::mutex> lock(s_->mutex);
    --s_->alive;
  }
  FakeDevice(const FakeDevice&) = delete;
  FakeDevice& operator=(const FakeDevice&) = delete;

protected:
  std::shared_ptr<Script> s_;
};

class FakeTurntable final : public Turntable, FakeDevice {
public:
  using FakeDevice::FakeDevice;
  Result<DeviceIdentity> identity() override {
    if (s_->throwOnIdentity) throw std::runtime_error("driver bug");
    return answer(*s_, "identity", fakeIdentity());
  }
  Status home() override { return answer(*s_, "home", Ok{}); }
  Status moveTo(double /*angleDeg*/) override { return answer(*s_, "moveTo", Ok{}); }
  Status stop() override { return answer(*s_, "stop", Ok{}); }
  Status waitUntilInPosition(Milliseconds /*timeout*/) override { return answer(*s_, "wait", Ok{}); }
  Result<TurntableState> state() override {
    TurntableState st;
    st.moving = s_->moving;
    return answer(*s_, "state", st);
  }
  Status resetAlarm() override { return answer(*s_, "resetAlarm", Ok{}); }
};

class FakeFilter final : public TunableFilter, FakeDevice {
public:
  using FakeDevice::FakeDevice;
  Result<DeviceIdentity> identity() override { return answer(*s_, "identity", fakeIdentity()); }
  [[nodiscard]] WavelengthRange range() const override { return WavelengthRange{400.0, 720.0}; }
  Status tune(double /*wavelengthNm*/, Milliseconds /*timeout*/) override { return answer(*s_, "tune", Ok{}); }
  Result<double> wavelengthNm() override { return answer(*s_, "wavelengthNm", 550.0); }
};

class FakeWheel final : public LedWheel, FakeDevice {
public:
  using FakeDevice::FakeDevice;
  Result<DeviceIdentity> identity() override { return answer(*s_, "identity", fakeIdentity()); }
  [[nodiscard]] int slotCount() const override { return 6; }
  Status select(int /*slot*/, Milliseconds /*timeout*/) override { return answer(*s_, "select", Ok{}); }
  Result<int> position() override { return answer(*s_, "position", 3); }
};

class FakeCamera final : public Camera, FakeDevice {
public:
  using FakeDevice::FakeDevice;
  Result<DeviceIdentity> identity() override { return answer(*s_, "identity", fakeIdentity()); }
  Result<SensorInfo> sensorInfo() override { return answer(*s_, "sensorInfo", SensorInfo{64, 48, "Mono16", 10, 1e6}); }
  Status setExposureUs(double exposureUs) override {
    Status st = answer(*s_, "setExposureUs", Ok{});
    if (st.ok()) {
      std::lock_guard<std::mutex> lock(s_->mutex);
      s_->exposuresSet.push_back(exposureUs);
    }
    return st;
  }
  Result<Frame> snap(Milliseconds /*timeout*/) override { return answer(*s_, "snap", Frame{}); }
  Result<std::optional<double>> temperatureC() override {
    return answer(*s_, "temperatureC", std::optional<double>(31.5));
  }
};

/// A factory that opens a new Fake sharing `s`, or fails with the next scripted open failure.
template <typename Fake, typename Interface>
std::function<Result<std::unique_ptr<Interface>>()> factoryFor(std::shared_ptr<Script> s) {
  return [s]() -> Result<std::unique_ptr<Interface>> {
    {
      std::lock_guard<std::mutex> lock(s->mutex);
      ++s->opens;
      if (!s->openFailures.empty()) {
        ErrorCode code = s->openFailures.front();
        s->openFailures.pop_front();
        return Error{code, "fake", "scripted open failure"};
      }
    }
    return std::unique_ptr<Interface>(std::make_unique<Fake>(s));
  };
}

}  // namespace

TEST_CASE("calls before initialise() are refused, naming the role", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  TunableFilterInstance filter("detection filter", factoryFor<FakeFilter, TunableFilter>(s));
  LedWheelInstance wheel("LED wheel", factoryFor<FakeWheel, LedWheel>(s));
  CameraInstance camera("camera", factoryFor<FakeCamera, Camera>(s));

  CHECK(turntable.instanceState() == InstanceState::kClosed);
  Status moved = turntable.moveTo(10.0);
  REQUIRE_FALSE(moved.ok());
  CHECK(moved.error().code == ErrorCode::kNotInitialised);
  CHECK(moved.error().device == "turntable");
  CHECK_THAT(moved.error().message, Catch::Contains("moveTo"));

  Status tuned = filter.tune(550.0, 1s);
  REQUIRE_FALSE(tuned.ok());
  CHECK(tuned.error().code == ErrorCode::kNotInitialised);
  CHECK(tuned.error().device == "detection filter");
  CHECK(filter.range().maxNm == 0.0);

  Status selected = wheel.select(2, 1s);
  REQUIRE_FALSE(selected.ok());
  CHECK(selected.error().code == ErrorCode::kNotInitialised);
  CHECK(wheel.slotCount() == 0);

  Result<Frame> frame = camera.snap(1s);
  REQUIRE_FALSE(frame.ok());
  CHECK(frame.error().code == ErrorCode::kNotInitialised);
  CHECK(frame.error().device == "camera");

  CHECK(s->opens == 0);  // nothing was opened behind the caller's back
  CHECK(turntable.stats().calls == 1);
  CHECK(turntable.stats().errors == 1);
  CHECK(turntable.stats().retries == 0);
}

TEST_CASE("initialise() opens once, caches range and slots, shutdown() closes", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TunableFilterInstance filter("detection filter", factoryFor<FakeFilter, TunableFilter>(s));
  REQUIRE(filter.initialise().ok());
  REQUIRE(filter.initialise().ok());  // idempotent
  CHECK(s->opens == 1);
  CHECK(filter.instanceState() == InstanceState::kReady);
  CHECK(filter.range().minNm == 400.0);
  CHECK(filter.range().maxNm == 720.0);
  CHECK(filter.wavelengthNm().ok());

  filter.shutdown();
  CHECK(filter.instanceState() == InstanceState::kClosed);
  CHECK(s->alive == 0);  // the driver is gone, not just flagged
  Result<double> after = filter.wavelengthNm();
  REQUIRE_FALSE(after.ok());
  CHECK(after.error().code == ErrorCode::kNotInitialised);

  REQUIRE(filter.initialise().ok());
  CHECK(s->opens == 2);
  CHECK(filter.stats().reopens == 0);  // an explicit initialise() is not a re-open

  LedWheelInstance wheel("LED wheel", factoryFor<FakeWheel, LedWheel>(s));
  REQUIRE(wheel.initialise().ok());
  CHECK(wheel.slotCount() == 6);
}

TEST_CASE("a failed initialise() stays closed and reports the factory's error", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  s->openFailures = {ErrorCode::kTimeout};
  CameraInstance camera("camera", factoryFor<FakeCamera, Camera>(s));
  Status first = camera.initialise();
  REQUIRE_FALSE(first.ok());
  CHECK(first.error().code == ErrorCode::kTimeout);
  CHECK(camera.instanceState() == InstanceState::kClosed);
  REQUIRE(camera.initialise().ok());
  CHECK(camera.instanceState() == InstanceState::kReady);

  CameraInstance empty("camera", nullptr);
  Status none = empty.initialise();
  REQUIRE_FALSE(none.ok());
  CHECK(none.error().code == ErrorCode::kConfig);
}

TEST_CASE("read-only queries are retried once after kTimeout or kProtocol", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  TunableFilterInstance filter("filter", factoryFor<FakeFilter, TunableFilter>(s));
  LedWheelInstance wheel("wheel", factoryFor<FakeWheel, LedWheel>(s));
  CameraInstance camera("camera", factoryFor<FakeCamera, Camera>(s));
  REQUIRE(turntable.initialise().ok());
  REQUIRE(filter.initialise().ok());
  REQUIRE(wheel.initialise().ok());
  REQUIRE(camera.initialise().ok());

  SECTION("one transient failure is absorbed") {
    for (ErrorCode code : {ErrorCode::kTimeout, ErrorCode::kProtocol}) {
      INFO(toString(code));
      for (const char* m : {"state", "wavelengthNm", "position", "identity", "sensorInfo", "temperatureC"}) {
        s->failNext(m, {code});
      }
      CHECK(turntable.state().ok());
      CHECK(filter.wavelengthNm().ok());
      CHECK(wheel.position().ok());
      CHECK(camera.identity().ok());
      CHECK(camera.sensorInfo().ok());
      CHECK(camera.temperatureC().ok());
    }
    for (const char* m : {"state", "wavelengthNm", "position", "identity", "sensorInfo", "temperatureC"}) {
      INFO(m);
      CHECK(s->count(m) == 4);  // 2 codes × (failure + retry)
    }
    CHECK(turntable.stats().retries == 2);
    CHECK(camera.stats().retries == 6);
    CHECK(camera.stats().errors == 0);
  }

  SECTION("only once: two failures in a row reach the caller") {
    s->failNext("position", {ErrorCode::kTimeout, ErrorCode::kTimeout, ErrorCode::kTimeout});
    Result<int> p = wheel.position();
    REQUIRE_FALSE(p.ok());
    CHECK(p.error().code == ErrorCode::kTimeout);
    CHECK(s->count("position") == 2);
    CHECK(wheel.stats().retries == 1);
    CHECK(wheel.stats().errors == 1);
  }

  SECTION("a device's own error is not retried") {
    s->failNext("wavelengthNm", {ErrorCode::kDeviceError});
    Result<double> w = filter.wavelengthNm();
    REQUIRE_FALSE(w.ok());
    CHECK(w.error().code == ErrorCode::kDeviceError);
    CHECK(s->count("wavelengthNm") == 1);
    CHECK(filter.stats().retries == 0);
  }
}

TEST_CASE("commands with effects: tune/select re-issued once after kTimeout, others never",
          "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  TunableFilterInstance filter("filter", factoryFor<FakeFilter, TunableFilter>(s));
  LedWheelInstance wheel("wheel", factoryFor<FakeWheel, LedWheel>(s));
  CameraInstance camera("camera", factoryFor<FakeCamera, Camera>(s));
  REQUIRE(turntable.initialise().ok());
  REQUIRE(filter.initialise().ok());
  REQUIRE(wheel.initialise().ok());
  REQUIRE(camera.initialise().ok());

  SECTION("idempotent absolute targets after kTimeout") {
    s->failNext("tune", {ErrorCode::kTimeout});
    s->failNext("select", {ErrorCode::kTimeout});
    CHECK(filter.tune(550.0, 1s).ok());
    CHECK(wheel.select(3, 1s).ok());
    CHECK(s->count("tune") == 2);
    CHECK(s->count("select") == 2);
    CHECK(filter.stats().retries == 1);
    CHECK(wheel.stats().retries == 1);
  }

  SECTION("tune/select after kProtocol are not re-issued (the device heard us)") {
    s->failNext("tune", {ErrorCode::kProtocol});
    s->failNext("select", {ErrorCode::kDeviceError});
    CHECK_FALSE(filter.tune(550.0, 1s).ok());
    CHECK_FALSE(wheel.select(3, 1s).ok());
    CHECK(s->count("tune") == 1);
    CHECK(s->count("select") == 1);
  }

  SECTION("home, stop, resetAlarm, wait, setExposureUs and snap are never re-issued") {
    for (const char* m : {"home", "stop", "resetAlarm", "wait", "setExposureUs", "snap"}) s->failNext(m, {ErrorCode::kTimeout});
    CHECK_FALSE(turntable.home().ok());
    CHECK_FALSE(turntable.stop().ok());
    CHECK_FALSE(turntable.resetAlarm().ok());
    CHECK_FALSE(turntable.waitUntilInPosition(1s).ok());
    CHECK_FALSE(camera.setExposureUs(1000.0).ok());
    CHECK_FALSE(camera.snap(1s).ok());
    for (const char* m : {"home", "stop", "resetAlarm", "wait", "setExposureUs", "snap"}) {
      INFO(m);
      CHECK(s->count(m) == 1);
    }
    CHECK(turntable.stats().retries == 0);
    CHECK(camera.stats().retries == 0);
  }
}

TEST_CASE("moveTo is re-issued after kTimeout only when state() says the stage is idle", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  REQUIRE(turntable.initialise().ok());

  SECTION("idle: re-issued once") {
    s->moving = false;
    s->failNext("moveTo", {ErrorCode::kTimeout});
    CHECK(turntable.moveTo(30.0).ok());
    CHECK(s->count("moveTo") == 2);
    CHECK(s->count("state") == 1);
    CHECK(turntable.stats().retries == 1);
  }

  SECTION("moving: never re-issued") {
    s->moving = true;
    s->failNext("moveTo", {ErrorCode::kTimeout});
    Status st = turntable.moveTo(30.0);
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().code == ErrorCode::kTimeout);
    CHECK(s->count("moveTo") == 1);
    CHECK(s->count("state") == 1);
    CHECK(turntable.stats().retries == 0);
  }

  SECTION("state() unreadable: not re-issued") {
    s->failNext("moveTo", {ErrorCode::kTimeout});
    s->failNext("state", {ErrorCode::kTimeout});
    CHECK_FALSE(turntable.moveTo(30.0).ok());
    CHECK(s->count("moveTo") == 1);
  }

  SECTION("other errors: not re-issued, state() not even read") {
    s->failNext("moveTo", {ErrorCode::kAlarm});
    CHECK_FALSE(turntable.moveTo(30.0).ok());
    CHECK(s->count("moveTo") == 1);
    CHECK(s->count("state") == 0);
  }
}

TEST_CASE("kDisconnected re-opens once on the next call and re-applies the camera exposure", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  CameraInstance camera("camera", factoryFor<FakeCamera, Camera>(s));
  REQUIRE(camera.initialise().ok());
  REQUIRE(camera.setExposureUs(1234.0).ok());

  s->failNext("snap", {ErrorCode::kDisconnected});
  Result<Frame> lost = camera.snap(1s);
  REQUIRE_FALSE(lost.ok());
  CHECK(lost.error().code == ErrorCode::kDisconnected);  // the caller learns the step failed
  CHECK(s->count("snap") == 1);                          // and it was not retried
  CHECK(camera.instanceState() == InstanceState::kFailed);
  CHECK(s->alive == 0);
  CHECK(s->opens == 1);

  REQUIRE(camera.snap(1s).ok());
  CHECK(s->opens == 2);
  CHECK(camera.instanceState() == InstanceState::kReady);
  REQUIRE(s->exposuresSet.size() == 2);
  CHECK(s->exposuresSet[1] == 1234.0);  // pushed to the new driver before the snap

  InstanceStats st = camera.stats();
  CHECK(st.calls == 3);
  CHECK(st.errors == 1);
  CHECK(st.retries == 0);
  CHECK(st.reopens == 1);

  SECTION("a failed re-open is reported, stays kFailed, and is tried again once per call") {
    s->failNext("identity", {ErrorCode::kDisconnected});
    CHECK_FALSE(camera.identity().ok());
    s->openFailures = {ErrorCode::kIo};
    Result<SensorInfo> info = camera.sensorInfo();
    REQUIRE_FALSE(info.ok());
    CHECK(info.error().code == ErrorCode::kIo);
    CHECK(camera.instanceState() == InstanceState::kFailed);
    CHECK(s->count("sensorInfo") == 0);
    CHECK(s->opens == 3);  // once for this call, not in a loop
    REQUIRE(camera.sensorInfo().ok());
    CHECK(s->opens == 4);
    CHECK(camera.stats().reopens == 3);
  }

  SECTION("a re-open whose exposure cannot be re-applied fails and closes that driver") {
    s->failNext("snap", {ErrorCode::kDisconnected});
    CHECK_FALSE(camera.snap(1s).ok());
    s->failNext("setExposureUs", {ErrorCode::kDeviceError});
    Result<Frame> f = camera.snap(1s);
    REQUIRE_FALSE(f.ok());
    CHECK(f.error().code == ErrorCode::kDeviceError);
    CHECK(camera.instanceState() == InstanceState::kFailed);
    CHECK(s->alive == 0);
    CHECK(camera.snap(1s).ok());
  }
}

TEST_CASE("after a filter re-open the wavelength is not re-tuned silently", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TunableFilterInstance filter("detection filter", factoryFor<FakeFilter, TunableFilter>(s));
  REQUIRE(filter.initialise().ok());
  REQUIRE(filter.tune(550.0, 1s).ok());
  s->failNext("wavelengthNm", {ErrorCode::kDisconnected});
  Result<double> lost = filter.wavelengthNm();
  REQUIRE_FALSE(lost.ok());
  CHECK(lost.error().code == ErrorCode::kDisconnected);
  CHECK(s->count("wavelengthNm") == 1);  // kDisconnected is not a transient to retry on a dead driver

  REQUIRE(filter.wavelengthNm().ok());
  CHECK(s->opens == 2);
  CHECK(s->count("tune") == 1);
  CHECK(filter.stats().reopens == 1);
}

TEST_CASE("an exception from a driver becomes a named kIo error", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  s->throwOnIdentity = true;
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  REQUIRE(turntable.initialise().ok());
  Result<DeviceIdentity> id = turntable.identity();
  REQUIRE_FALSE(id.ok());
  CHECK(id.error().code == ErrorCode::kIo);
  CHECK(id.error().device == "turntable");
  CHECK_THAT(id.error().message, Catch::Contains("driver bug"));
  CHECK(turntable.instanceState() == InstanceState::kReady);
}

TEST_CASE("calls from two threads are serialized", "[hal][instance]") {
  auto s = std::make_shared<Script>();
  TurntableInstance turntable("turntable", factoryFor<FakeTurntable, Turntable>(s));
  REQUIRE(turntable.initialise().ok());
  constexpr int kPerThread = 300;
  std::atomic<int> failures{0};
  auto worker = [&] {
    for (int i = 0; i < kPerThread; ++i) {
      if (!turntable.state().ok()) ++failures;
      if (!turntable.moveTo(static_cast<double>(i)).ok()) ++failures;
    }
  };
  std::thread a(worker);  // the "RPC thread"
  std::thread b(worker);  // the "run engine"
  a.join();
  b.join();
  CHECK_FALSE(s->overlap.load());
  CHECK(failures.load() == 0);
  CHECK(s->count("state") == 2 * kPerThread);
  CHECK(s->count("moveTo") == 2 * kPerThread);
  CHECK(turntable.stats().calls == 4 * kPerThread);
  CHECK(turntable.stats().errors == 0);
  CHECK(turntable.instanceState() == InstanceState::kReady);
}
