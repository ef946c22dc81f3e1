// Dipole fits against planted fall-offs: from a table, from an image of a point of light, and
// with a known albedo (Weyrich et al.'s translucency).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_util.h"
#include "aptk/algorithms/dipole_fit.h"
#include "aptk/core/dipole.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::Index;

// Marble, ketchup and skin-like materials (1/mm; Jensen et al. 2001's table, rounded).
const DipoleMaterial kMaterials[] = {{0.0021, 2.19, 1.3}, {0.061, 0.18, 1.3}, {0.032, 0.74, 1.3}};

RadialProfile planted_profile(double scale, double noise, unsigned seed) {
  RadialProfile p;
  const Index K = 60;
  p.radius.resize(K);
  p.values.resize(K, 3);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (Index k = 0; k < K; ++k) {
    p.radius(k) = 0.1 * std::pow(1.08, double(k));  // 0.1 mm to about 9 mm
    for (int c = 0; c < 3; ++c) p.values(k, c) = scale * kMaterials[c].diffuse_reflectance(p.radius(k)) * (1 + noise * n(rng));
  }
  return p;
}

TEST(DipoleFit, RecoversPlantedCoefficientsWithAnUnknownScale) {
  const DipoleFit fit = fit_dipole(planted_profile(37.0, 0.0, 1));
  ASSERT_EQ(fit.channels.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_a / kMaterials[c].sigma_a, 1.0, 1e-5) << c;
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_s_prime / kMaterials[c].sigma_s_prime, 1.0, 1e-5) << c;
    EXPECT_NEAR(fit.channels[std::size_t(c)].scale / 37.0, 1.0, 1e-5) << c;
    EXPECT_FALSE(fit.channels[std::size_t(c)].at_bound);
  }
}

TEST(DipoleFit, OnePercentNoiseKeepsTheTranslucencyWithinAFewPercent) {
  DipoleFitOptions o;
  o.absolute = true;
  const DipoleFit fit = fit_dipole(planted_profile(1.0, 0.01, 2), o);
  for (int c = 0; c < 3; ++c) {
    const DipoleMaterial& m = kMaterials[c];
    const double str = std::sqrt(3 * m.sigma_a * (m.sigma_a + m.sigma_s_prime));
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_tr / str, 1.0, 0.03) << c;
    EXPECT_NEAR(fit.channels[std::size_t(c)].total_reflectance / m.total_diffuse_reflectance(), 1.0, 0.03) << c;
    EXPECT_NEAR(fit.channels[std::size_t(c)].rms_error, 0.01, 0.004) << c;  // the noise, in log units
  }
}

TEST(DipoleFit, KnownAlbedoFitsOnlyTheTranslucency) {
  DipoleFitOptions o;
  o.albedo.resize(3);
  for (int c = 0; c < 3; ++c) o.albedo(c) = kMaterials[c].total_diffuse_reflectance();
  const DipoleFit fit = fit_dipole(planted_profile(5.0, 0.0, 3), o);
  EXPECT_EQ(fit.summary.method, "dipole-translucency");
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_a / kMaterials[c].sigma_a, 1.0, 1e-5) << c;
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_s_prime / kMaterials[c].sigma_s_prime, 1.0, 1e-5) << c;
  }
  EXPECT_NEAR(dipole_kernels::reduced_albedo_from_total_reflectance(kMaterials[0].total_diffuse_reflectance(), 1.3),
              kMaterials[0].sigma_s_prime / (kMaterials[0].sigma_a + kMaterials[0].sigma_s_prime), 1e-12);
}

TEST(DipoleFit, ProfileOfAnImageOfAPointOfLight) {
  // The camera sees R_d(|x - x0|) around a point of light at (40.3, 30.7), 0.05 mm per pixel.
  const int h = 64, w = 80;
  const double pixel = 0.05, x0 = 40.3, y0 = 30.7;
  Eigen::MatrixXd img(h * w, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const double r = pixel * std::max(0.2, std::hypot(x - x0, y - y0));
        img(Index(y) * w + x, c) = 2.0 * kMaterials[c].diffuse_reflectance(r);
      }
  RadialProfileOptions po;
  po.pixel_size = pixel;
  Eigen::Vector2d centre;
  const RadialProfile p = radial_profile(img, h, w, po, &centre);
  EXPECT_NEAR(centre.x(), x0, 0.3);
  EXPECT_NEAR(centre.y(), y0, 0.3);
  const DipoleFit fit = fit_dipole(p);
  // Annuli average R_d over a pixel-wide ring (not its value at the mean radius): a few percent.
  for (int c = 0; c < 3; ++c) {
    const DipoleMaterial& m = kMaterials[c];
    const double str = std::sqrt(3 * m.sigma_a * (m.sigma_a + m.sigma_s_prime));
    EXPECT_NEAR(fit.channels[std::size_t(c)].sigma_tr / str, 1.0, 0.1) << c;
  }
}

TEST(DipoleFit, BadProfilesAreNamed) {
  RadialProfile p = planted_profile(1, 0, 4);
  p.radius(5) = p.radius(4);
  EXPECT_THROW(fit_dipole(p), InputError);
  p = planted_profile(1, 0, 4);
  DipoleFitOptions o;
  o.floor = 1e9;
  try {
    fit_dipole(p, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("above the floor"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace aptk
