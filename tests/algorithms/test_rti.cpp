// Reflectance transformation imaging: PTM and HSH fits against planted functions, the
// normals at their maxima, and the PTM 1.2 and HSH .rti files byte for byte.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <random>

#include "../test_util.h"
#include "aptk/algorithms/rti.h"
#include "aptk/algorithms/rti_io.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;

// n lights spread over the upper hemisphere (a spiral), elevation at least ~10 degrees.
Eigen::Matrix3Xd spiral_lights(int n) {
  Eigen::Matrix3Xd L(3, n);
  for (int j = 0; j < n; ++j) {
    const double z = 0.18 + 0.8 * (j + 0.5) / n, r = std::sqrt(1 - z * z), phi = 2.39996323 * j;
    L.col(j) = Vector3d(r * std::cos(phi), r * std::sin(phi), z);
  }
  return L;
}

TEST(Rti, HemisphericalHarmonicsAreOrthonormalOverTheHemisphere) {
  // Midpoint quadrature in (z = cos theta, phi): d omega = dz dphi.
  const int nz = 400, nphi = 400, T = 16;
  MatrixXd gram = MatrixXd::Zero(T, T);
  for (int i = 0; i < nz; ++i)
    for (int k = 0; k < nphi; ++k) {
      const double z = (i + 0.5) / nz, phi = 2 * std::numbers::pi * (k + 0.5) / nphi, r = std::sqrt(1 - z * z);
      const Eigen::VectorXd b = rti_basis_values(RtiBasis::Hsh, 4, Vector3d(r * std::cos(phi), r * std::sin(phi), z));
      gram += b * b.transpose() * (2 * std::numbers::pi / (nz * nphi));
    }
  EXPECT_LT((gram - MatrixXd::Identity(T, T)).cwiseAbs().maxCoeff(), 2e-3);
  // Orders 2 and 3 are the leading 4 and 9 terms of order 4.
  const Vector3d d = Vector3d(0.3, -0.2, 0.9).normalized();
  EXPECT_LT((rti_basis_values(RtiBasis::Hsh, 3, d) - rti_basis_values(RtiBasis::Hsh, 4, d).head(9)).norm(), 1e-15);
}

TEST(Rti, PtmFitRecoversPlantedPolynomialsInBothColourModes) {
  const int h = 5, w = 7, P = h * w, N = 20;
  const Eigen::Matrix3Xd L = spiral_lights(N);
  std::mt19937 rng(test::test_seed(3));
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  MatrixXd coef(P, 18);
  for (Index p = 0; p < P; ++p)
    for (int k = 0; k < 18; ++k) coef(p, k) = u(rng) + (k % 6 == 5 ? 0.6 : 0.0);
  std::vector<Eigen::MatrixX3d> images(N, Eigen::MatrixX3d(P, 3));
  for (int j = 0; j < N; ++j) {
    const Eigen::VectorXd b = rti_basis_values(RtiBasis::Ptm, 0, L.col(j));
    for (int c = 0; c < 3; ++c) images[std::size_t(j)].col(c) = coef.middleCols(6 * c, 6) * b;
  }
  RtiOptions o;
  o.colour = RtiColour::Rgb;
  const RtiFit rgb = fit_rti(images, L, h, w, {}, o);
  EXPECT_LT((rgb.rti.coefficients - coef).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(rgb.rms_error, 1e-8);  // the default ridge (1e-10 relative) biases by about that
  // LRGB: channels that are multiples of one polynomial are represented exactly.
  const Vector3d tint(0.5, 1.0, 0.25);
  for (int j = 0; j < N; ++j)
    for (int c = 0; c < 3; ++c) images[std::size_t(j)].col(c) = images[std::size_t(j)].col(1) * tint(c);
  o.colour = RtiColour::Lrgb;
  const RtiFit lrgb = fit_rti(images, L, h, w, {}, o);
  EXPECT_LT(lrgb.rms_error, 1e-8);
  for (Index p = 0; p < P; ++p) EXPECT_LT((lrgb.rti.pixel_colour.row(p).transpose() - tint).norm(), 1e-10);
  EXPECT_LT((lrgb.rti.coefficients - coef.middleCols(6, 6)).cwiseAbs().maxCoeff(), 1e-8);
  // Rendering reproduces an input image.
  EXPECT_LT((lrgb.rti.render(L.col(4)) - images[4]).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Rti, PtmNormalIsTheMaximumOfThePolynomial) {
  // L = 0.8 - k((u - u0)^2 + (v - v0)^2) + c (u - u0)(v - v0): maximum at (u0, v0).
  Rti r;
  r.basis = RtiBasis::Ptm;
  r.colour = RtiColour::Lrgb;
  r.height = 1;
  r.width = 3;
  r.mask.assign(3, 1);
  r.pixel_colour = Eigen::MatrixX3d::Ones(3, 3);
  r.coefficients.resize(3, 6);
  const double u0[] = {0.2, -0.5, 0.0}, v0[] = {-0.3, 0.1, 0.6};
  for (int p = 0; p < 3; ++p) {
    const double k = 0.7, c = 0.3, a = u0[p], b = v0[p];
    // -k u^2 - k v^2 + c u v + (2 k a - c b) u + (2 k b - c a) v + const
    r.coefficients.row(p) << -k, -k, c, 2 * k * a - c * b, 2 * k * b - c * a, 0.8;
  }
  const Eigen::Matrix3Xd n = r.normals();
  for (int p = 0; p < 3; ++p) {
    EXPECT_NEAR(n(0, p), u0[p], 1e-12);
    EXPECT_NEAR(n(1, p), v0[p], 1e-12);
    EXPECT_NEAR(n.col(p).norm(), 1.0, 1e-12);
  }
}

TEST(Rti, HshNormalsOfALambertianSurfaceFollowItsNormals) {
  // Unshadowed Lambertian pixels (n . l > 0 for every light): the HSH fit's maximum lies near n.
  const int N = 40, P = 25;
  const Eigen::Matrix3Xd L = spiral_lights(N);
  Eigen::Matrix3Xd normals(3, P);
  for (int p = 0; p < P; ++p) {
    const double theta = 0.02 * p, phi = 0.9 * p;
    normals.col(p) = Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
  }
  std::vector<Eigen::MatrixX3d> images(N, Eigen::MatrixX3d(P, 3));
  for (int j = 0; j < N; ++j)
    for (int p = 0; p < P; ++p) images[std::size_t(j)].row(p).setConstant(std::max(0.0, normals.col(p).dot(L.col(j))));
  RtiOptions o;
  o.basis = RtiBasis::Hsh;
  o.order = 3;
  o.colour = RtiColour::Rgb;
  const RtiFit fit = fit_rti(images, L, 5, 5, {}, o);
  const Eigen::Matrix3Xd n = fit.rti.normals();
  for (int p = 0; p < P; ++p) {
    const double deg = std::acos(std::clamp(n.col(p).dot(normals.col(p)), -1.0, 1.0)) * 180 / std::numbers::pi;
    EXPECT_LT(deg, 3.0) << "pixel " << p;
  }
}

TEST(Rti, TooFewLightsAreNamed) {
  std::vector<Eigen::MatrixX3d> images(5, Eigen::MatrixX3d::Ones(4, 3));
  try {
    fit_rti(images, spiral_lights(5), 2, 2, {}, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("need at least 6 lights"), std::string::npos) << e.what();
  }
}

// A PTM written from the published description by hand: 2 x 2 LRGB, rows bottom-up.
TEST(Rti, ReadsAHandWrittenPtm12File) {
  test::TempDir dir;
  const std::string path = dir.file("hand.ptm");
  {
    std::ofstream out(path, std::ios::binary);
    out << "PTM_1.2\nPTM_FORMAT_LRGB\n2\n2\n2 2 2 2 2 2\n10 20 30 40 50 60\n";
    // Coefficients: pixel i (file order) has bytes base + i for coefficient t.
    for (int i = 0; i < 4; ++i)
      for (int t = 0; t < 6; ++t) out.put(char(100 + 10 * i + t));
    for (int i = 0; i < 4; ++i)
      for (int c = 0; c < 3; ++c) out.put(char(50 * i + c));
  }
  const Rti r = read_ptm(path);
  ASSERT_EQ(r.width, 2);
  ASSERT_EQ(r.height, 2);
  const int bias[] = {10, 20, 30, 40, 50, 60};
  for (int i = 0; i < 4; ++i) {
    // File pixel i is row (1 - i / 2) from the top, column i % 2.
    const Index p = Index(1 - i / 2) * 2 + i % 2;
    for (int t = 0; t < 6; ++t) EXPECT_DOUBLE_EQ(r.coefficients(p, t) * 255, (100 + 10 * i + t - bias[t]) * 2.0);
    for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(r.pixel_colour(p, c) * 255, 50 * i + c);
  }
  // Cut off: the message names the file and what is missing.
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 5);
  try {
    read_ptm(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("hand.ptm"), std::string::npos) << e.what();
  }
}

TEST(Rti, PtmAndHshFilesRoundTripWithinTheirQuantization) {
  test::TempDir dir;
  const int h = 6, w = 4, P = h * w, N = 24;
  const Eigen::Matrix3Xd L = spiral_lights(N);
  std::vector<Eigen::MatrixX3d> images(N, Eigen::MatrixX3d(P, 3));
  for (int j = 0; j < N; ++j)
    for (int p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c)
        images[std::size_t(j)](p, c) = 0.2 + 0.5 * std::max(0.0, L(2, j) + 0.1 * (p % 5) * L(0, j)) * (1 - 0.2 * c);
  for (RtiColour colour : {RtiColour::Lrgb, RtiColour::Rgb}) {
    RtiOptions o;
    o.colour = colour;
    const RtiFit fit = fit_rti(images, L, h, w, {}, o);
    write_ptm(dir.file("a.ptm"), fit.rti);
    const Rti back = load_rti(dir.file("a.ptm"));
    ASSERT_EQ(back.colour, colour);
    // One byte step of each coefficient's range (at most 1/254 of it) bounds the rendering error.
    for (int j = 0; j < N; j += 5) EXPECT_LT((back.render(L.col(j)) - fit.rti.render(L.col(j))).cwiseAbs().maxCoeff(), 0.03);
  }
  RtiOptions o;
  o.basis = RtiBasis::Hsh;
  o.colour = RtiColour::Rgb;
  const RtiFit fit = fit_rti(images, L, h, w, {}, o);
  write_hsh_rti(dir.file("a.rti"), fit.rti);
  const Rti back = load_rti(dir.file("a.rti"));
  ASSERT_EQ(back.basis, RtiBasis::Hsh);
  ASSERT_EQ(back.order, 3);
  for (int j = 0; j < N; j += 5) EXPECT_LT((back.render(L.col(j)) - fit.rti.render(L.col(j))).cwiseAbs().maxCoeff(), 0.03);
  // The header as the format describes it.
  std::ifstream in(dir.file("a.rti"), std::ios::binary);
  std::string l1, l2, l3, l4;
  std::getline(in, l1), std::getline(in, l2), std::getline(in, l3), std::getline(in, l4);
  EXPECT_EQ(l1, "#HSH1.2");
  EXPECT_EQ(l2, "3");
  EXPECT_EQ(l3, "4 6 3");
  EXPECT_EQ(l4, "9 2 1");
  // A PTM cannot go into a .rti file.
  EXPECT_THROW(write_hsh_rti(dir.file("b.rti"), fit_rti(images, L, h, w, {}, {}).rti), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.rti")));
}

}  // namespace
}  // namespace aptk
