// A calibration as the file holds it and as the engine corrects with it: format 2's joint matrix
// over every pair round trips; a format 1 record (no inputs) reads its columns as the diagonal
// pairs.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "brrdf/acquisition/calibration.hpp"
#include "brrdf/core/calibration.hpp"

using namespace brrdf;

namespace {

store::CalibrationRecord threePairs() {
  store::CalibrationRecord r;
  r.excitationNm = {400, 400, 560};
  r.emissionNm = {400, 560, 560};
  r.scale = {1.0, 1.0, 1.0};
  r.scaleVariance = {0.0, 0.0, 0.0};
  r.diagonalNm = {400, 560};
  return r;
}

}  // namespace

TEST_CASE("a format 1 calibration record corrects from the diagonal pairs, a format 2 one from its named inputs",
          "[calibration]") {
  store::CalibrationRecord v1 = threePairs();
  v1.crosstalk = {0, 0, 0.1, 0.2, 0, 0};  // (P, J): pair (400, 560) leaks 0.1 of 400 and 0.2 of 560
  const RadiometricCalibration old = acquisition::calibrationOf(v1);
  CHECK(old.crosstalkInputs == std::vector<std::size_t>{0, 2});
  std::vector<float> values{1.0f, 0.5f, 2.0f}, variances{0.01f, 0.0f, 0.04f};
  CHECK(correctCrosstalk(old, values, variances) == 0);
  CHECK(values[1] == Approx(0.5 - 0.1 * 1.0 - 0.2 * 2.0).margin(1e-7));
  CHECK(variances[1] == Approx(0.1 * 0.1 * 0.01 + 0.2 * 0.2 * 0.04));
  CHECK(values[0] == 1.0f);

  store::CalibrationRecord v2 = threePairs();
  v2.crosstalkInputs = {0, 1, 2};
  v2.crosstalk = {0, 0, 0, 0.1, 0.05, 0.2, 0, 0, 0};  // the pair's own (fluorescent) value enters too
  const RadiometricCalibration joint = acquisition::calibrationOf(v2);
  CHECK(joint.crosstalkInputs == std::vector<std::size_t>{0, 1, 2});
  values = {1.0f, 0.5f, 2.0f};
  variances = {0.0f, 0.0f, 0.0f};
  CHECK(correctCrosstalk(joint, values, variances) == 0);
  CHECK(values[1] == Approx(0.5 - 0.1 * 1.0 - 0.05 * 0.5 - 0.2 * 2.0).margin(1e-7));
  // And back into a record unchanged.
  const store::CalibrationRecord back = acquisition::recordOf(joint, {});
  CHECK(back.crosstalkInputs == v2.crosstalkInputs);
  CHECK(back.crosstalk == v2.crosstalk);
}
