// test_render.cpp — the rendering maths: illuminants, pair weights, the XYZ table's
// interpolation and coverage, the sphere renderer.
#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>

#include <catch2/catch.hpp>

#include "brrdf/core/colour.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/render.hpp"

using namespace brrdf;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kResolution = 16;

std::size_t binCount() { return AngularBinning(kResolution).binCount(); }

/// A Lambertian table: every diagonal pair `reflectance(λ)` / π in every bin, off-diagonal pairs
/// `fluorescence(λi, λo)` (sr⁻¹ per band), everything measured.
template <class R, class F>
std::vector<std::vector<float>> lambertianMeans(const PairSet& pairs, R&& reflectance, F&& fluorescence) {
  std::vector<std::vector<float>> means(pairs.size());
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const double v = pairs[p].isDiagonal() ? reflectance(pairs[p].emissionNm) / kPi
                                           : fluorescence(pairs[p].excitationNm, pairs[p].emissionNm);
    means[p].assign(binCount(), static_cast<float>(v));
  }
  return means;
}

std::vector<std::uint8_t> allData() { return std::vector<std::uint8_t>(binCount(), 1); }

Eigen::Vector3f centre(const SphereImage& img) {
  const std::size_t c = static_cast<std::size_t>(img.sizePx / 2) * static_cast<std::size_t>(img.sizePx) +
                        static_cast<std::size_t>(img.sizePx / 2);
  return img.xyz[c];
}

}  // namespace

TEST_CASE("render: a white Lambertian table under D65 renders to sRGB white, darkening as cosθi", "[render]") {
  const PairSet pairs;
  const PairWeights w = pairWeights(pairs, cieD65());
  CHECK(w.whiteXyz.y() == Approx(1.0).epsilon(1e-9));
  const auto means = lambertianMeans(pairs, [](double) { return 1.0; }, [](double, double) { return 0.0; });
  const std::vector<XyzTable> tables{XyzTable(w, means, allData(), kResolution)};
  const std::vector<DirectionalLight> light{rigLight(0.0)};
  const SphereImage img = renderSphere(tables, light, 65);
  const Eigen::Vector3d rgb = xyzToLinearSrgb(centre(img).cast<double>());
  INFO("centre linear sRGB " << rgb.transpose());
  CHECK(rgb.x() == Approx(1.0).margin(2e-3));
  CHECK(rgb.y() == Approx(1.0).margin(2e-3));
  CHECK(rgb.z() == Approx(1.0).margin(2e-3));
  // Lambert: Y = cosθi = the normal's −z component (light and camera on −z).
  std::size_t checked = 0;
  for (int y = 0; y < img.sizePx; ++y)
    for (int x = 0; x < img.sizePx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * img.sizePx + x);
      if (!img.onSphere[i]) continue;
      const double u = ((x + 0.5) / img.sizePx * 2.0 - 1.0) / 0.96, v = ((y + 0.5) / img.sizePx * 2.0 - 1.0) / 0.96;
      const double cosI = std::sqrt(1.0 - u * u - v * v);
      if (cosI < 1e-3) continue;
      REQUIRE(img.xyz[i].y() == Approx(cosI).epsilon(1e-5));
      ++checked;
    }
  CHECK(checked > 2000);
  CHECK(img.uncovered(0.5f) == 0);
}

TEST_CASE("render: the white diffuser is Y = 1 and grey stays at the white point under every visible light", "[render]") {
  const PairSet pairs;
  struct Case {
    const char* name;
    SampledSpectrum s;
    double x, y;  // the CIE 1931 white point (CIE 15:2004 Table T.3 / T.8), 0 = not checked
  };
  const std::vector<Case> cases = {{"D65", cieD65(), 0.31272, 0.32903},   {"A", cieIlluminantA(), 0.44757, 0.40745},
                                   {"F11", cieIlluminantF11(), 0.38052, 0.37713}, {"5600 K", blackbodyIlluminant(5600), 0, 0},
                                   {"white LED", whiteLedIlluminant(), 0, 0}};
  for (const Case& c : cases) {
    INFO(c.name);
    const PairWeights w = pairWeights(pairs, c.s);
    CHECK(w.whiteXyz.y() == Approx(1.0).epsilon(1e-9));
    CHECK(w.capturedFraction > 0.3);
    const Eigen::Vector3d exact = reflectanceToXyz(SampledSpectrum({300.0, 830.0}, {1.0, 1.0}), c.s);
    const Eigen::Vector2d white = *xyChromaticity(exact);
    // A 50 % grey: the same chromaticity as the white, half its Y.
    Eigen::Vector3d grey = Eigen::Vector3d::Zero();
    for (std::size_t p : pairs.diagonalIndices()) grey += w.xyz.col(static_cast<Eigen::Index>(p)) * (0.5 / kPi);
    CHECK(grey.y() == Approx(0.5).epsilon(1e-9));
    const Eigen::Vector2d g = *xyChromaticity(grey);
    CHECK(g.x() == Approx(white.x()).margin(1e-9));
    CHECK(g.y() == Approx(white.y()).margin(1e-9));
    if (c.x > 0) {  // the spectra themselves: their white points as the CIE publishes them
      CHECK(white.x() == Approx(c.x).margin(3e-4));
      CHECK(white.y() == Approx(c.y).margin(3e-4));
    }
  }
}

TEST_CASE("render: under UV-A only fluorescence is seen, and a non-fluorescent material stays black", "[render]") {
  const PairSet pairs;
  const PairWeights uv = pairWeights(pairs, uvaBlackLight());
  // 365 nm, FWHM 12 nm: the part above 370 nm (the first excitation band's lower edge).
  CHECK(uv.capturedFraction == Approx(0.5 * std::erfc(5.0 / (12.0 / (2 * std::sqrt(2 * std::log(2.0)))) / std::sqrt(2.0))).epsilon(0.02));
  const auto fluorescence = [](double exNm, double emNm) {
    // A yellow-green dye: absorbs below 480 nm, emits around 540 nm.
    return exNm < 480 ? 0.02 * std::exp(-0.5 * std::pow((emNm - 540.0) / 25.0, 2)) : 0.0;
  };
  const auto reflectance = [](double nm) { return nm > 500 ? 0.8 : 0.1; };
  const auto plain = lambertianMeans(pairs, reflectance, [](double, double) { return 0.0; });
  const auto glowing = lambertianMeans(pairs, reflectance, fluorescence);
  const std::vector<DirectionalLight> light{rigLight(0.0)};
  const Eigen::Vector3f dark = centre(renderSphere(std::vector<XyzTable>{XyzTable(uv, plain, allData(), kResolution)}, light, 33));
  const Eigen::Vector3f glow = centre(renderSphere(std::vector<XyzTable>{XyzTable(uv, glowing, allData(), kResolution)}, light, 33));
  INFO("UV-A: plain " << dark.transpose() << ", fluorescent " << glow.transpose());
  CHECK(glow.y() > 0);
  // The 380 nm band has no diagonal pair (the emission grid starts at 400 nm): plain reflects only
  // the LED's far tail in the 400 nm band — black beside the glow. (Both are referred to the white
  // diffuser under UV-A, itself nearly invisible: the glow is thousands of times its Y.)
  CHECK(dark.y() < 1e-6f * glow.y());
  // The glow is green-yellow: its chromaticity is that of the emission, not of the (invisible) light.
  const Eigen::Vector2d xy = *xyChromaticity(glow.cast<double>());
  CHECK(xy.y() > 0.5);
  // Under D65 the fluorescent one exceeds the plain one only by the reradiated part: never less.
  const PairWeights d65 = pairWeights(pairs, cieD65());
  const Eigen::Vector3f a = centre(renderSphere(std::vector<XyzTable>{XyzTable(d65, plain, allData(), kResolution)}, light, 33));
  const Eigen::Vector3f b = centre(renderSphere(std::vector<XyzTable>{XyzTable(d65, glowing, allData(), kResolution)}, light, 33));
  CHECK((b - a).minCoeff() >= 0.0f);
  CHECK(b.y() > a.y());
  // A non-fluorescent material below the white everywhere renders below the white diffuser.
  CHECK(a.y() < 1.0f);
}

TEST_CASE("render: the table's lookup interpolates a linear function of the bin coordinates exactly", "[render]") {
  const PairSet pairs;
  const PairWeights w = pairWeights(pairs, cieD65());
  const AngularBinning binning(kResolution);
  // Only pair 17 (400/400) carries the function; its XYZ weight scales it.
  std::vector<std::vector<float>> means(pairs.size());
  means[17].resize(binning.binCount());
  const auto linear = [](double h, double d, double p) { return 1.0 + 0.3 * h + 0.2 * d + 0.1 * p; };
  for (std::size_t b = 0; b < binning.binCount(); ++b) {
    const std::array<int, 3> c = binning.binCoords(b);
    means[17][b] = static_cast<float>(linear(c[0], c[1], c[2]));
  }
  const XyzTable table(w, means, allData(), kResolution);
  const double wy = w.xyz(1, 17);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    // Interior points in bin units (centres at 0…N−1), mapped back to angles.
    const double h = 0.01 + unit(rng) * (kResolution - 1.02), d = 0.01 + unit(rng) * (kResolution - 1.02),
                 p = 0.01 + unit(rng) * (kResolution - 1.02);
    const double thetaH = std::pow((h + 0.5) / kResolution, 2) * kPi / 2, thetaD = (d + 0.5) / kResolution * kPi / 2,
                 phiD = (p + 0.5) / kResolution * kPi;
    const XyzTable::Lookup hit = table.at(HalfDiff{thetaH, thetaD, phiD});
    REQUIRE(hit.coverage == Approx(1.0f));
    REQUIRE(hit.xyz.y() / wy == Approx(linear(h, d, p)).epsilon(1e-5));
  }
  // At a bin centre the lookup is the bin.
  const std::size_t bin = binning.indexOf(3, 5, 7);
  const HalfDiff c = binning.binCentre(bin);
  CHECK(table.at(c).xyz.y() == Approx(table.binValue(bin).y()).epsilon(1e-6));
}

TEST_CASE("render: bins without data are left out of the lookup, and the sphere says where nothing was measured", "[render]") {
  const PairSet pairs;
  const PairWeights w = pairWeights(pairs, cieD65());
  const AngularBinning binning(kResolution);
  const auto means = lambertianMeans(pairs, [](double) { return 0.5; }, [](double, double) { return 0.0; });
  std::vector<std::uint8_t> has(binning.binCount(), 0);
  for (std::size_t b = 0; b < binning.binCount(); ++b) has[b] = binning.binCoords(b)[1] < kResolution / 2;  // θd < 45°
  const XyzTable table(w, means, has, kResolution);
  const XyzTable::Lookup small = table.at(HalfDiff{0.3, 0.2, 1.0});
  CHECK(small.coverage == Approx(1.0f));
  CHECK(small.xyz.y() == Approx(0.5f).epsilon(1e-5));  // renormalised: still the table's value
  const XyzTable::Lookup large = table.at(HalfDiff{0.3, 1.3, 1.0});
  CHECK(large.coverage == 0.0f);
  CHECK(large.xyz.y() == 0.0f);
  // Light at 120° from the camera: θd = 60° everywhere — nothing of the sphere is covered.
  const std::vector<XyzTable> tables{table};
  const std::vector<DirectionalLight> grazing{rigLight(120.0)};
  const SphereImage img = renderSphere(tables, grazing, 48);
  CHECK(img.uncovered(0.5f) > 100);
  const std::vector<DirectionalLight> frontal{rigLight(20.0)};
  CHECK(renderSphere(tables, frontal, 48).uncovered(0.5f) == 0);
}

TEST_CASE("render: a sky environment lights a white sphere's top with the sky's irradiance", "[render]") {
  const PairSet pairs;
  const std::vector<XyzTable> tables{
      XyzTable(pairWeights(pairs, cieD65()), lambertianMeans(pairs, [](double) { return 1.0; }, [](double, double) { return 0.0; }),
               allData(), kResolution)};
  const std::vector<DirectionalLight> sky = skyEnvironment(4096, 0, 0, 1.0, 0.0);
  const SphereImage img = renderSphere(tables, sky, 101);
  // The pixel whose normal points up (world +y) sees the whole upper hemisphere: E = skyScale.
  // Its normal is (0, 0.96·…): take the top row of the sphere at the middle column.
  std::size_t top = 0;
  for (int y = 0; y < img.sizePx; ++y)
    if (img.onSphere[static_cast<std::size_t>(y * img.sizePx + img.sizePx / 2)]) {
      top = static_cast<std::size_t>(y * img.sizePx + img.sizePx / 2);
      break;
    }
  // Near the limb the normal is almost +y; the camera side of the hemisphere is all sky.
  CHECK(img.xyz[top].y() == Approx(1.0).margin(0.08));
  // The bottom half faces the black ground and half the sky: darker than the top.
  const std::size_t bottom = static_cast<std::size_t>((img.sizePx - 1 - (top / img.sizePx)) * img.sizePx + img.sizePx / 2);
  CHECK(img.xyz[bottom].y() < 0.2f * img.xyz[top].y());
}

TEST_CASE("render: a row runner that splits and reorders the rows gives the same image", "[render]") {
  const PairSet pairs;
  const auto means = lambertianMeans(pairs, [](double nm) { return nm > 550 ? 0.7 : 0.2; }, [](double, double) { return 0.001; });
  const std::vector<XyzTable> tables{XyzTable(pairWeights(pairs, cieIlluminantA()), means, allData(), kResolution)};
  const std::vector<DirectionalLight> lights = skyEnvironment(32, 0, 0);
  const SphereImage serial = renderSphere(tables, lights, 37);
  std::size_t calls = 0;
  const RowRunner backwards = [&](int rows, const std::function<void(int, int)>& render) {
    for (int y1 = rows; y1 > 0; y1 -= 5, ++calls) render(std::max(0, y1 - 5), y1);
  };
  const SphereImage split = renderSphere(tables, lights, 37, backwards);
  CHECK(calls == 8);
  CHECK(split.xyz == serial.xyz);
  CHECK(split.coverage == serial.coverage);
  CHECK(split.onSphere == serial.onSphere);
}

TEST_CASE("render: bad input is refused naming what is wrong", "[render]") {
  CHECK_THROWS_WITH(ledIlluminant(1200, 10), Catch::Contains("peak"));
  CHECK_THROWS_WITH(blackbodyIlluminant(-5), Catch::Contains("temperature"));
  CHECK_THROWS_AS(mixIlluminants({}), InvalidInput);
  const PairSet pairs;
  CHECK_THROWS_WITH(pairWeights(pairs, ledIlluminant(900, 10)).capturedFraction, Catch::Contains("no power"));
  const std::vector<XyzTable> none;
  const std::vector<DirectionalLight> light{rigLight(0.0)};
  CHECK_THROWS_WITH(renderSphere(none, light, 64), Catch::Contains("illuminant 0"));
  const std::vector<XyzTable> one{XyzTable(pairWeights(pairs, cieD65()), std::vector<std::vector<float>>(pairs.size()), allData(), kResolution)};
  CHECK_THROWS_WITH(renderSphere(one, light, 4), Catch::Contains("8…8192"));
  const std::vector<std::pair<double, SampledSpectrum>> parts{{1.0, cieD65()}, {0.5, uvaBlackLight()}};
  const SampledSpectrum mix = mixIlluminants(parts);
  CHECK(mix.integral(300, 830) == Approx(cieD65().integral(300, 830) + 0.5 * uvaBlackLight().integral(300, 830)).epsilon(1e-3));
}
