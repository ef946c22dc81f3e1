// Reflection-component separation against planted diffuse and specular parts.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "../test_util.h"
#include "aptk/algorithms/reflection_separation.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::Index;
using Eigen::MatrixX3d;
using Eigen::Vector3d;

// A 40 x 40 view of four patches of chromatic diffuse colour under smooth shading, with a
// Gaussian highlight of the source's colour that moves from image to image.
struct Planted {
  int size = 40;
  std::vector<MatrixX3d> images, diffuse, specular;
  Vector3d source{1.0, 0.9, 0.7};
};

Planted planted(int n) {
  Planted s;
  const Vector3d colours[] = {{0.8, 0.3, 0.2}, {0.2, 0.7, 0.3}, {0.3, 0.35, 0.9}, {0.7, 0.6, 0.15}};
  const Index P = Index(s.size) * s.size;
  for (int j = 0; j < n; ++j) {
    MatrixX3d d(P, 3), sp(P, 3);
    const double cx = 10 + 20 * ((j % 2) ? 0.9 : 0.1) + 2 * j, cy = 12 + 3 * j;
    for (int y = 0; y < s.size; ++y)
      for (int x = 0; x < s.size; ++x) {
        const Index p = Index(y) * s.size + x;
        const int patch = (y >= 20) * 2 + (x >= 20);
        const double shade = 0.4 + 0.5 * (0.5 + 0.5 * std::sin(0.1 * x + 0.07 * y + 0.6 * j));
        const double r2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
        d.row(p) = shade * colours[patch].transpose();
        sp.row(p) = 0.5 * std::exp(-r2 / (2 * 16.0)) * s.source.transpose();
      }
    s.diffuse.push_back(d);
    s.specular.push_back(sp);
    s.images.push_back(d + sp);
  }
  return s;
}

double relative_rms(const MatrixX3d& a, const MatrixX3d& b) { return (a - b).norm() / b.norm(); }

TEST(ReflectionSeparation, PolarizationPairGivesTwiceTheCrossedAndTheDifference) {
  MatrixX3d d = test::uniform(50, 3, 1), s = test::uniform(50, 3, 2) * 0.3;
  MatrixX3d crossed = d / 2, parallel = d / 2 + s;
  parallel(7, 1) = crossed(7, 1) - 0.01;  // a misaligned filter at one pixel
  const PolarizationSeparation r = separate_polarization(parallel, crossed, 0.001);
  EXPECT_LT((r.diffuse - d).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(r.negative_pixels, 1);
  EXPECT_NEAR(r.most_negative, -0.01, 1e-12);
  EXPECT_EQ(r.specular(7, 1), 0.0);
  s(7, 1) = 0;
  EXPECT_LT((r.specular - s).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(separate_polarization(parallel, crossed.topRows(10)), InputError);
}

TEST(ReflectionSeparation, DichromaticSingleImageWithKnownSourceUsesSpatialCoherence) {
  const Planted s = planted(1);
  DichromaticOptions o;
  o.source_colour = s.source;
  o.tolerance = 1e-4;
  o.max_iterations = 200;
  const DichromaticSeparation r = separate_dichromatic(s.images, s.size, s.size, {}, o);
  const double before = relative_rms(s.images[0], s.diffuse[0]);
  const double after = relative_rms(r.diffuse[0], s.diffuse[0]);
  EXPECT_GT(before, 0.1);
  EXPECT_LT(after, 0.01) << "before " << before;
  EXPECT_LT(relative_rms(r.specular[0], s.specular[0]), 0.05);
}

TEST(ReflectionSeparation, DichromaticStackEstimatesTheSourceAndSharesChromaticity) {
  const Planted s = planted(6);
  const Vector3d est = estimate_source_colour(s.images, s.size, s.size, {});
  EXPECT_LT(std::acos(std::min(1.0, est.dot(s.source.normalized()))) * 180 / std::numbers::pi, 0.5);
  // Noise-free, and some pixels have a highlight in half the views: the least specular view.
  DichromaticOptions o;
  o.view_quantile = 1;
  const DichromaticSeparation r = separate_dichromatic(s.images, s.size, s.size, {}, o);
  EXPECT_TRUE(r.source_estimated);
  EXPECT_EQ(r.max_chromaticity.cols(), 1);
  for (std::size_t j = 0; j < s.images.size(); ++j) EXPECT_LT(relative_rms(r.diffuse[j], s.diffuse[j]), 0.01) << j;
  // The diffuse stack of a scene whose diffuse shading varies in one way per patch: removing
  // the highlights brings it much nearer low rank.
  Eigen::MatrixXd before(6, s.images[0].size()), after(6, s.images[0].size());
  for (int j = 0; j < 6; ++j) {
    before.row(j) = Eigen::Map<const Eigen::RowVectorXd>(s.images[std::size_t(j)].data(), s.images[0].size());
    after.row(j) = Eigen::Map<const Eigen::RowVectorXd>(r.diffuse[std::size_t(j)].data(), s.images[0].size());
  }
  EXPECT_LT(energy_beyond_rank(after, 3), 0.2 * energy_beyond_rank(before, 3));
}

TEST(ReflectionSeparation, NoHighlightMeansNoSourceEstimate) {
  Planted s = planted(4);
  try {
    estimate_source_colour(s.diffuse, s.size, s.size, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("give the source colour"), std::string::npos) << e.what();
  }
}

TEST(ReflectionSeparation, EnergyBeyondRankOfALowRankMatrixIsZero) {
  const Eigen::MatrixXd M = test::gaussian(8, 3, 4) * test::gaussian(3, 30, 5);
  EXPECT_LT(energy_beyond_rank(M, 3), 1e-12);
  EXPECT_GT(energy_beyond_rank(M, 2), 1e-3);
}

}  // namespace
}  // namespace aptk
