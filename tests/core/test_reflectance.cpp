#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/albedo.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/brdf_table.h"
#include "aptk/core/dipole.h"
#include "aptk/core/render.h"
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

namespace aptk {
namespace {

/// Every model with plausible parameters, and whether the monograph calls it reciprocal.
std::vector<std::pair<AnalyticBrdf, bool>> all_models() {
  return {
      {AnalyticBrdf(BrdfModel::parse("lambertian"), {0.5, 0.4, 0.3}), true},
      {AnalyticBrdf(BrdfModel::parse("phong"), {0.3, 0.3, 0.3, 20}), false},
      {AnalyticBrdf(BrdfModel::parse("blinn-phong"), {0.3, 0.3, 0.3, 20}), true},
      {AnalyticBrdf(BrdfModel::parse("blinn-phong-normalized"), {0.3, 0.3, 0.3, 20}), true},
      {AnalyticBrdf(BrdfModel::parse("lafortune:2"), {0.5, 0.5, 0.5, -1.0, 15, 0.2, 0.2, 0.2, 0.7, 3}), true},
      {AnalyticBrdf(BrdfModel::parse("lafortune-aniso"), {0.5, 0.5, 0.5, -1.1, -0.8, 12}), true},
      {AnalyticBrdf(BrdfModel::parse("ward"), {0.2, 0.2, 0.2, 0.15}), true},
      {AnalyticBrdf(BrdfModel::parse("ward-aniso"), {0.2, 0.2, 0.2, 0.1, 0.3}), true},
      {AnalyticBrdf(BrdfModel::parse("cook-torrance"), {0.8, 0.8, 0.8, 0.3, 1.5}), true},
  };
}

TEST(BrdfModel, ReciprocityHoldsExceptForPhong) {
  Rng rng(7);
  for (const auto& [brdf, reciprocal] : all_models()) {
    EXPECT_EQ(brdf.reciprocal(), reciprocal) << brdf.name();
    double worst = 0;
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector3d wi = random_upper(rng), wo = random_upper(rng);
      const Eigen::Vector3d a = brdf.eval(wi, wo), b = brdf.eval(wo, wi);
      worst = std::max(worst, (a - b).norm() / std::max(1e-12, a.norm()));
    }
    if (reciprocal)
      EXPECT_LT(worst, 1e-12) << brdf.name();
    else
      EXPECT_GT(worst, 1e-3) << brdf.name() << " should violate reciprocity";
  }
}

TEST(BrdfModel, BatchEvaluationMatchesSingle) {
  Rng rng(8);
  Eigen::Matrix3Xd wi(3, 50), wo(3, 50);
  for (int i = 0; i < 50; ++i) {
    wi.col(i) = random_upper(rng);
    wo.col(i) = random_upper(rng);
  }
  for (const auto& [brdf, r] : all_models()) {
    const Eigen::Matrix3Xd batch = brdf.eval(wi, wo);
    for (int i = 0; i < 50; ++i)
      ASSERT_EQ((batch.col(i) - brdf.eval(Eigen::Vector3d(wi.col(i)), Eigen::Vector3d(wo.col(i)))).norm(), 0.0);
  }
}

TEST(Albedo, LambertianAlbedoIsRho) {
  const AnalyticBrdf lam(BrdfModel::parse("lambertian"), {0.25, 0.5, 0.9});
  for (double t : {0.0, 0.5, 1.2}) {
    const Eigen::Vector3d rho = directional_albedo(lam, from_spherical(t, 0.3));
    EXPECT_NEAR(rho[0], 0.25, 1e-12);
    EXPECT_NEAR(rho[2], 0.9, 1e-12);
  }
}

TEST(Albedo, PhysicalModelsConserveEnergy) {
  // With unit colour amplitudes these lobes reflect at most all incident light (eq. 1.7).
  const std::vector<AnalyticBrdf> models = {
      AnalyticBrdf(BrdfModel::parse("ward"), {1, 1, 1, 0.2}),
      AnalyticBrdf(BrdfModel::parse("cook-torrance"), {1, 1, 1, 0.3, 1.5}),
      AnalyticBrdf(BrdfModel::parse("lambertian+cook-torrance"), {0.6, 0.6, 0.6, 0.3, 0.3, 0.3, 0.2, 1.5}),
  };
  AlbedoOptions o{384, 768};
  for (const auto& b : models)
    for (double t : {0.0, 0.4, 0.8, 1.2}) {
      const double rho = directional_albedo(b, from_spherical(t, 0.0), o)[0];
      EXPECT_LE(rho, 1.0) << b.name() << " at theta " << t;
      EXPECT_GT(rho, 0.01) << b.name();
    }
  // An unnormalized Blinn-Phong lobe with a large amplitude does not.
  const AnalyticBrdf bright(BrdfModel::parse("blinn-phong"), {5, 5, 5, 10});
  EXPECT_GT(directional_albedo(bright, Eigen::Vector3d::UnitZ(), o)[0], 1.0);
}

TEST(BrdfTable, MerlRoundTripAndTabulatedPoints) {
  test::TempDir dir;
  const AnalyticBrdf ward(BrdfModel::parse("lambertian+ward"), {0.3, 0.2, 0.1, 0.1, 0.1, 0.1, 0.2});
  BrdfTable t = resample(ward, HalfDiffGrid{});
  // Cells outside the hemisphere are marked unmeasured.
  std::size_t unmeasured = 0;
  for (std::size_t c = 0; c < t.grid().cells(); ++c) unmeasured += t.confidence(c) == 0;
  EXPECT_GT(unmeasured, 0u);
  write_merl(t, dir.file("w.binary"));
  EXPECT_EQ(std::filesystem::file_size(dir.file("w.binary")), 12u + 3u * 90 * 90 * 180 * 8);
  const BrdfTable back = read_merl(dir.file("w.binary"));
  for (std::size_t c = 0; c < t.grid().cells(); c += 97) {
    ASSERT_EQ(back.confidence(c), t.confidence(c));
    for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(back.value(ch, c), t.value(ch, c), 1e-15 * (1 + t.value(ch, c)));
  }
  // Evaluating at a cell centre's directions returns that cell's value.
  const HalfDiffGrid& g = back.grid();
  for (auto [ih, id, ip] : {std::array<int, 3>{3, 10, 40}, {40, 20, 100}, {70, 5, 170}}) {
    const auto [wi, wo] = from_half_diff(g.center(ih, id, ip));
    if (wi.z() <= 0 || wo.z() <= 0) continue;
    const Eigen::Vector3d v = back.eval(wi, wo);
    EXPECT_NEAR(v[0], back.value(0, g.index(ih, id, ip)), 1e-15);
    EXPECT_NEAR(v[0], ward.eval(wi, wo)[0], 1e-9 * (1 + v[0]));
  }
  // HDF5 tables round trip too.
  write_brdf_table(back, dir.file("w.h5"));
  const BrdfTable h = read_brdf_table(dir.file("w.h5"));
  EXPECT_EQ(h.values(), back.values());
}

TEST(BrdfTable, BadMerlFiles) {
  test::TempDir dir;
  {
    std::ofstream f(dir.file("short.binary"), std::ios::binary);
    f << "abc";
  }
  EXPECT_THROW(read_merl(dir.file("short.binary")), InputError);
  {
    std::ofstream f(dir.file("dims.binary"), std::ios::binary);
    const std::int32_t d[3] = {90, 90, 90};
    f.write(reinterpret_cast<const char*>(d), sizeof d);
  }
  try {
    read_merl(dir.file("dims.binary"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("expected 90x90x180"), std::string::npos) << e.what();
  }
  {
    std::ofstream f(dir.file("size.binary"), std::ios::binary);
    const std::int32_t d[3] = {90, 90, 180};
    f.write(reinterpret_cast<const char*>(d), sizeof d);
    f << "truncated";
  }
  EXPECT_THROW(read_merl(dir.file("size.binary")), InputError);
}

TEST(Dipole, ProfileIntegratesToTheClosedForm) {
  const DipoleMaterial m;  // skim milk, green
  // Integral of R_d(r) 2 pi r dr by the trapezoid rule on a log grid.
  double total = 0, r0 = 0, f0 = m.diffuse_reflectance(0) * 0;
  for (int i = 1; i <= 200000; ++i) {
    const double r = 1e-6 * std::pow(1.0001, i);
    const double f = m.diffuse_reflectance(r) * 2 * std::numbers::pi * r;
    total += 0.5 * (f + f0) * (r - r0);
    r0 = r;
    f0 = f;
    if (r > 200) break;
  }
  EXPECT_NEAR(total, m.total_diffuse_reflectance(), 1e-3 * m.total_diffuse_reflectance());
  EXPECT_GT(m.diffuse_reflectance(0.1), m.diffuse_reflectance(1.0));
  EXPECT_GT(m.bssrdf(1.0, 1.0, 0.5), m.bssrdf(0.1, 0.1, 0.5));  // Fresnel transmission falls at grazing angles
  DipoleMaterial bad;
  bad.sigma_a = -1;
  EXPECT_THROW(bad.validate(), InputError);
}

TEST(Directions, BadDirectionsAreRejected) {
  EXPECT_THROW(require_unit(Eigen::Vector3d(0, 0, 2), "light"), InputError);
  EXPECT_THROW(require_upper_hemisphere(Eigen::Vector3d(0, 0.6, -0.8), "view"), InputError);
  EXPECT_NO_THROW(require_unit(Eigen::Vector3d(0, 0.6, 0.8), "view"));
}

TEST(Render, SphereOfLambertianIsBrightestTowardTheLight) {
  const AnalyticBrdf lam(BrdfModel::parse("lambertian"), {1, 1, 1});
  SphereOptions o;
  o.size = 64;
  o.light = Eigen::Vector3d::UnitZ();
  const Image img = render_sphere(lam, o);
  EXPECT_NEAR(img.at(32, 32, 0), 1.0, 0.01);  // white Lambertian facing the light renders at 1
  EXPECT_LT(img.at(60, 32, 0), 0.5);
}

}  // namespace
}  // namespace aptk
