// test_spectral.cpp — wavelength grids, the pair set, sampled spectra and their integrals.
#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "brrdf/core/error.hpp"
#include "brrdf/core/spectral.hpp"

using namespace brrdf;
using Catch::Matchers::Contains;

TEST_CASE("default pair set is the paper's 170 pairs, 17 diagonal", "[spectral]") {
  const PairSet pairs;
  REQUIRE(pairs.size() == 170);
  REQUIRE(pairs.diagonalIndices().size() == 17);
  REQUIRE(pairs.offDiagonalIndices().size() == 153);
  CHECK(pairs[0] == WavelengthPair{380, 400});
  CHECK(pairs[16] == WavelengthPair{380, 720});
  CHECK(pairs[17] == WavelengthPair{400, 400});
  CHECK(pairs[169] == WavelengthPair{720, 720});
  for (const WavelengthPair& p : pairs.pairs()) CHECK(p.emissionNm >= p.excitationNm);
}

TEST_CASE("pair index and pair round-trip, impossible pairs have no index", "[spectral]") {
  const PairSet pairs;
  std::set<std::pair<double, double>> seen;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const WavelengthPair p = pairs.at(k);
    REQUIRE(pairs.indexOf(p.excitationNm, p.emissionNm) == k);
    seen.insert({p.excitationNm, p.emissionNm});
  }
  CHECK(seen.size() == 170);
  CHECK_FALSE(pairs.indexOf(500, 480).has_value());  // would gain energy
  CHECK_FALSE(pairs.indexOf(390, 400).has_value());  // off the excitation grid
  CHECK_FALSE(pairs.indexOf(380, 380).has_value());  // 380 nm is not a detection band
  CHECK_FALSE(pairs.indexOf(std::nan(""), std::nan("")).has_value());  // not a wavelength at all
  CHECK_FALSE(pairs.indexOf(400, INFINITY).has_value());
  CHECK_FALSE(pairs.indexOf(-INFINITY, 400).has_value());
  CHECK_THROWS_AS(pairs.at(170), InvalidInput);
}

TEST_CASE("pair count follows configurable steps", "[spectral]") {
  // 10 nm steps: λi 380…720 (35), λo 400…720 (33): Σ over λi of #λo ≥ λi.
  const PairSet fine(WavelengthGrid(380, 720, 10), WavelengthGrid(400, 720, 10));
  std::size_t expected = 0;
  for (int li = 380; li <= 720; li += 10)
    for (int lo = 400; lo <= 720; lo += 10) expected += lo >= li ? 1 : 0;
  CHECK(fine.size() == expected);
  CHECK(fine.diagonalIndices().size() == 33);
}

TEST_CASE("bad grids are refused with a reason", "[spectral][bad-input]") {
  CHECK_THROWS_WITH(WavelengthGrid(720, 380, 20), Contains("below first"));
  CHECK_THROWS_WITH(WavelengthGrid(380, 720, 0), Contains("step must be > 0"));
  CHECK_THROWS_WITH(WavelengthGrid(380, 725, 20), Contains("whole number"));
  CHECK_THROWS_WITH(PairSet(WavelengthGrid(600, 700, 20), WavelengthGrid(400, 500, 20)),
                    Contains("no pair"));
}

TEST_CASE("unsorted or malformed spectra are refused", "[spectral][bad-input]") {
  CHECK_THROWS_WITH(SampledSpectrum({400, 390, 410}, {1, 2, 3}), Contains("strictly increasing"));
  CHECK_THROWS_WITH(SampledSpectrum({400, 410}, {1}), Contains("2 wavelengths but 1 values"));
  CHECK_THROWS_WITH(SampledSpectrum({400}, {1}), Contains("at least 2"));
  CHECK_THROWS_WITH(SampledSpectrum({400, 410}, {1, NAN}), Contains("not finite"));
}

TEST_CASE("interpolation is linear and zero outside the samples", "[spectral]") {
  const SampledSpectrum s({400, 500, 600}, {1.0, 3.0, 2.0});
  CHECK(s(400) == Approx(1.0));
  CHECK(s(450) == Approx(2.0));
  CHECK(s(575) == Approx(2.25));
  CHECK(s(600) == Approx(2.0));
  CHECK(s(399.9) == 0.0);
  CHECK(s(600.1) == 0.0);
}

TEST_CASE("band integrals are exact for the piecewise-linear interpolant", "[spectral]") {
  const SampledSpectrum s({400, 500, 600}, {1.0, 3.0, 2.0});
  CHECK(s.integral() == Approx(0.5 * (1 + 3) * 100 + 0.5 * (3 + 2) * 100));
  // A clipped band: ∫_{450}^{550} = ½(2+3)·50 + ½(3+2.5)·50.
  CHECK(s.integral(450, 550) == Approx(125.0 + 137.5));
  CHECK(s.integral(100, 200) == 0.0);
  CHECK(s.integral(550, 450) == 0.0);

  // ∫ x·x over [0, 1] for the identity ramp is 1/3, exactly (Simpson on a quadratic).
  const SampledSpectrum ramp({0.0, 1.0}, {0.0, 1.0});
  CHECK(integrateProduct(ramp, ramp, 0.0, 1.0) == Approx(1.0 / 3.0).epsilon(1e-12));
  // Generic Simpson on a smooth function: ∫ sin over [0, π] = 2.
  CHECK(integrate([](double x) { return std::sin(x); }, 0.0, M_PI, 0.01) ==
        Approx(2.0).epsilon(1e-9));
}
