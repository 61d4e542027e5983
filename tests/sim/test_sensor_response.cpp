// The simulated sensor's response non-uniformity: a fixed PRNU pattern of the stated RMS and the
// lens' vignetting, both in the frames it exposes.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "brrdf/sim/sensor.hpp"

using namespace brrdf::sim;

TEST_CASE("the sensor's response: PRNU of the stated RMS, fixed per pixel, vignetting down to 1 − v at the corners", "[sensor]") {
  SensorConfig s;
  s.widthPx = 200, s.heightPx = 150;
  CHECK(s.responseAt(17, 33) == 1.0);  // off by default
  s.prnuRms = 0.02;
  double sum = 0, sum2 = 0;
  for (int y = 0; y < s.heightPx; ++y)
    for (int x = 0; x < s.widthPx; ++x) {
      const double r = s.responseAt(x, y);
      sum += r, sum2 += r * r;
    }
  const double n = s.widthPx * s.heightPx, mean = sum / n;
  CHECK(mean == Approx(1.0).margin(0.001));
  CHECK(std::sqrt(sum2 / n - mean * mean) == Approx(0.02).epsilon(0.03));
  CHECK(s.responseAt(5, 7) == s.responseAt(5, 7));  // a fixed pattern
  CHECK(s.responseAt(5, 7) != s.responseAt(6, 7));
  s.prnuRms = 0.0;
  s.vignettingAtCorner = 0.1;
  CHECK(s.responseAt(0, 0) == Approx(0.9));
  CHECK(s.responseAt(199, 149) == Approx(0.9));
  CHECK(s.responseAt(100, 75) == Approx(1.0).margin(1e-4));
  s.vignettingAtCorner = 1.0;
  CHECK_THROWS_WITH(s.validate(), Catch::Matchers::Contains("vignettingAtCorner"));
}

TEST_CASE("an exposed frame carries the response: a uniform scene shows the vignetting", "[sensor]") {
  SensorConfig s;
  s.widthPx = 64, s.heightPx = 48;
  s.vignettingAtCorner = 0.2;
  s.readNoiseDn = 0.5;
  const std::vector<float> signal(64 * 48, 2.0e5f);  // e⁻/s: 20 000 e⁻ in 0.1 s, shot noise 0.7 %
  std::vector<std::uint16_t> frame(signal.size());
  exposeFrame(signal, 0.1, s, 7, 0, frame);
  const double centre = frame[24 * 64 + 32] - s.blackLevelDn, corner = frame[0] - s.blackLevelDn;
  CHECK(corner / centre == Approx(0.8).margin(0.03));
}
