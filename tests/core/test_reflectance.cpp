#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "aptk/core/brdf_model.h"
#include "aptk/core/error.h"
#include "aptk/core/frame.h"
#include "aptk/core/half_difference.h"
#include "aptk/core/rng.h"

namespace aptk {
namespace {

Eigen::Vector3d random_upper(Rng& rng) {
  const double z = rng.uniform(0.05, 1.0), phi = rng.uniform(-std::numbers::pi, std::numbers::pi);
  const double r = std::sqrt(1 - z * z);
  return {r * std::cos(phi), r * std::sin(phi), z};
}

TEST(Frame, FromNormalIsOrthonormal) {
  Rng rng(1);
  for (int i = 0; i < 100; ++i) {
    Eigen::Vector3d n(rng.normal(), rng.normal(), rng.normal());
    n.normalize();
    const Frame f = Frame::from_normal(n);
    EXPECT_NEAR(f.t.dot(f.b), 0, 1e-12);
    EXPECT_NEAR(f.t.dot(f.n), 0, 1e-12);
    EXPECT_NEAR(f.t.norm(), 1, 1e-12);
    EXPECT_NEAR((f.t.cross(f.b) - f.n).norm(), 0, 1e-12);
    const Eigen::Vector3d v(0.3, -0.2, 0.9);
    EXPECT_NEAR((f.to_world(f.to_local(v)) - v).norm(), 0, 1e-12);
  }
}

TEST(HalfDiff, RoundTripAndKnownCases) {
  Rng rng(2);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d wi = random_upper(rng), wo = random_upper(rng);
    const HalfDiff hd = to_half_diff(wi, wo);
    const auto [wi2, wo2] = from_half_diff(hd);
    ASSERT_NEAR((wi2 - wi).norm(), 0, 1e-10);
    ASSERT_NEAR((wo2 - wo).norm(), 0, 1e-10);
    ASSERT_LE(hd.theta_h, std::numbers::pi / 2 + 1e-12);
    ASSERT_LE(hd.theta_d, std::numbers::pi / 2 + 1e-12);
    // Reciprocity: swapping the directions shifts phi_d by pi.
    const HalfDiff sw = to_half_diff(wo, wi);
    ASSERT_NEAR(sw.theta_h, hd.theta_h, 1e-10);
    ASSERT_NEAR(sw.theta_d, hd.theta_d, 1e-10);
    ASSERT_NEAR(reduce_reciprocal(sw).phi_d, reduce_reciprocal(hd).phi_d, 1e-9);
  }
  // Mirror configuration: h = n, theta_h = 0, theta_d = theta_i.
  const Eigen::Vector3d wi = from_spherical(0.6, 0.0), wo = from_spherical(0.6, std::numbers::pi);
  const HalfDiff hd = to_half_diff(wi, wo);
  EXPECT_NEAR(hd.theta_h, 0, 1e-12);
  EXPECT_NEAR(hd.theta_d, 0.6, 1e-12);
  EXPECT_THROW(to_half_diff(wi, -wi), InputError);
}

TEST(BrdfModel, ParseAndValidate) {
  const BrdfModel m = BrdfModel::parse("lambertian+lafortune:3");
  EXPECT_EQ(m.terms().size(), 4u);
  EXPECT_EQ(m.parameter_count(), 3 + 3 * 5);
  EXPECT_EQ(m.spec(), "lambertian+lafortune:3");
  EXPECT_EQ(m.parameters()[3].name, "lafortune1.rho_r");
  EXPECT_THROW(BrdfModel::parse("lambertian+glossy"), InputError);
  EXPECT_THROW(BrdfModel::parse("lafortune:0"), InputError);
  const BrdfModel w = BrdfModel::parse("ward");
  EXPECT_THROW(w.validate(std::vector<double>{0.1, 0.1, 0.1, 0.0}), InputError);  // alpha below its range
  EXPECT_NO_THROW(w.validate(std::vector<double>{0.1, 0.1, 0.1, 0.2}));
}

TEST(BrdfModel, LambertianIsRhoOverPi) {
  const AnalyticBrdf lam(BrdfModel::parse("lambertian"), {0.2, 0.5, 0.8});
  const Eigen::Vector3d f = lam.eval(from_spherical(0.3, 0.1), from_spherical(1.0, 2.0));
  EXPECT_NEAR(f[1], 0.5 / std::numbers::pi, 1e-15);
  EXPECT_EQ(lam.eval(from_spherical(0.3, 0.1), Eigen::Vector3d(0, 0.6, -0.8)).norm(), 0.0);  // below horizon
}

}  // namespace
}  // namespace aptk
