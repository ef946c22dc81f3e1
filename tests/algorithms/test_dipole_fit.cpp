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

TEST(DipoleFit, LineAndEdgeResponsesIntegrateThePointResponse) {
  const DipoleMaterial m{0.5, 5.0, 1.3};  // mean free path 0.35 mm
  const double total = m.total_diffuse_reflectance(), extent = 40;
  // Half the plane lit: at the edge itself, half of the total diffuse reflectance.
  EXPECT_NEAR(dipole_falloff(FalloffGeometry::Edge, m, 0.0, extent) / (total / 2), 1.0, 2e-3);
  // The edge response falls by the line-spread function: dE/dx = -L(x).
  for (double x : {0.1, 0.5, 1.5}) {
    const double h = 1e-4;
    const double dE = (dipole_falloff(FalloffGeometry::Edge, m, x + h, extent) -
                       dipole_falloff(FalloffGeometry::Edge, m, x - h, extent)) / (2 * h);
    EXPECT_NEAR(-dE / dipole_falloff(FalloffGeometry::Line, m, x, extent), 1.0, 5e-3) << x;
  }
  // The line-spread function integrates to the total (trapezoid over both sides).
  double sum = 0;
  const double du = 0.002;
  for (double u = du / 2; u < 20; u += du) sum += 2 * du * dipole_falloff(FalloffGeometry::Line, m, u, extent);
  EXPECT_NEAR(sum / total, 1.0, 5e-3);
}

TEST(DipoleFit, RecoversPlantedCoefficientsFromAnEdgeAndALineInAnImage) {
  const DipoleMaterial m{0.05, 1.2, 1.3};
  RadialProfile p;
  const Eigen::Index K = 40;
  p.radius.resize(K);
  p.values.resize(K, 1);
  for (Eigen::Index k = 0; k < K; ++k) p.radius(k) = 0.05 + 0.25 * double(k);
  for (Eigen::Index k = 0; k < K; ++k)
    p.values(k, 0) = 4.0 * dipole_falloff(FalloffGeometry::Edge, m, p.radius(k), 10 * p.radius(K - 1));
  DipoleFitOptions o;
  o.geometry = FalloffGeometry::Edge;
  const DipoleFit edge = fit_dipole(p, o);
  EXPECT_NEAR(edge.channels[0].sigma_a / m.sigma_a, 1.0, 1e-4);
  EXPECT_NEAR(edge.channels[0].sigma_s_prime / m.sigma_s_prime, 1.0, 1e-4);
  EXPECT_EQ(edge.summary.method, "dipole-edge");
  // A vertical line of light at x = 30.4 in an image, 0.1 mm per pixel.
  const int h = 6, w = 64;
  Eigen::MatrixXd img(h * w, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(Eigen::Index(y) * w + x, 0) = dipole_falloff(FalloffGeometry::Line, m, 0.1 * std::abs(x - 30.4), 40);
  RadialProfileOptions po;
  po.pixel_size = 0.1;
  po.centre = {30.4, 0};
  const RadialProfile lp = line_profile(img, h, w, FalloffGeometry::Line, po);
  o.geometry = FalloffGeometry::Line;
  const DipoleFit line = fit_dipole(lp, o);
  const double str = std::sqrt(3 * m.sigma_a * (m.sigma_a + m.sigma_s_prime));
  EXPECT_NEAR(line.channels[0].sigma_tr / str, 1.0, 0.02);  // the integrals' reach differs (40 against 10 x 3.4 mm)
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
