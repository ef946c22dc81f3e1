#include <gtest/gtest.h>

#include <cmath>

#include "../test_util.h"
#include "aptk/algorithms/reflectance_sharing.h"
#include "aptk/algorithms/reflectance_sharing_io.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"
#include "aptk/datasets/known_shape.h"

namespace aptk {
namespace {

using Eigen::MatrixX3d;

/// RMS over the covered pixels of a set of images.
double rms(const ShapeGeometry& g, const std::vector<MatrixX3d>& a, const std::vector<MatrixX3d>& b) {
  double e = 0;
  Eigen::Index n = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (Eigen::Index p = 0; p < g.pixels(); ++p)
      if (g.mask[std::size_t(p)]) {
        e += (a[i].row(p) - b[i].row(p)).squaredNorm();
        n += 3;
      }
  return std::sqrt(e / double(n));
}

const datasets::KnownShapeDataset& sphere() {
  static const datasets::KnownShapeDataset d = [] {
    datasets::KnownShapeOptions o;
    o.size = 32;
    return datasets::make_known_shape(o);
  }();
  return d;
}

TEST(ReflectanceSharing, PredictsHeldOutLightsBetterThanPerPixelLambertian) {
  const auto& d = sphere();
  SharingOptions o;
  const SharedReflectance model = share_reflectance(d.geometry, d.images, o);
  ASSERT_EQ(model.cross_validation.size(), o.alpha_candidates.size());
  std::vector<MatrixX3d> shared, lambert;
  const MatrixX3d albedo = lambertian_per_pixel(d.geometry, d.images);
  for (Eigen::Index i = 0; i < d.test.lights.cols(); ++i) {
    shared.push_back(model.render(d.test.lights.col(i), d.test.views.col(i), d.images.irradiance));
    lambert.push_back(render_lambertian(d.geometry, albedo, d.test.lights.col(i), d.images.light_colour,
                                        d.images.irradiance));
  }
  // eval() is the SVBRDF render() shades with.
  const Eigen::Index centre = d.geometry.pixels() / 2 + d.geometry.width / 2;
  const Eigen::Vector3d l = d.test.lights.col(0);
  const double cos_i = d.geometry.normals.col(centre).dot(l);
  EXPECT_LT((d.images.irradiance * cos_i * model.eval(centre, l, Eigen::Vector3d::UnitZ()).transpose() -
             shared[0].row(centre)).norm(), 1e-12);
  double scale = 0;
  for (const auto& t : d.test.radiance) scale += t.squaredNorm();
  scale = std::sqrt(scale / double(d.test.radiance.size() * d.geometry.pixels() * 3));
  const double e_shared = rms(d.geometry, shared, d.test.radiance), e_lambert = rms(d.geometry, lambert, d.test.radiance);
  RecordProperty("rms_shared", std::to_string(e_shared));
  RecordProperty("rms_lambertian", std::to_string(e_lambert));
  EXPECT_LT(e_shared, 0.5 * e_lambert) << "shared " << e_shared << ", Lambertian " << e_lambert;
  EXPECT_LT(e_shared, 0.08 * scale) << "shared " << e_shared << ", image RMS " << scale;
}

TEST(ReflectanceSharing, TheModelRoundTripsWithItsSummaryAndCancels) {
  const auto& d = sphere();
  SharingOptions o;
  o.alpha = 1.0;
  const SharedReflectance model = share_reflectance(d.geometry, d.images, o);
  EXPECT_EQ(model.summary.status, Status::Success);
  EXPECT_EQ(model.summary.option("alpha"), "1");  // the alpha used
  test::TempDir dir;
  h5::write_atomically(dir.file("m.h5"), [&](h5::File& f) { write_shared_reflectance(f, model); });
  const SharedReflectance back = read_shared_reflectance(h5::File::open(dir.file("m.h5")));
  EXPECT_EQ(back.summary.method, "reflectance-sharing");
  EXPECT_EQ(back.summary.message, model.summary.message);
  const Eigen::Vector3d l = d.test.lights.col(0), v = d.test.views.col(0);
  EXPECT_LT((back.render(l, v, d.images.irradiance) - model.render(l, v, d.images.irradiance)).norm(), 1e-12);
  // Cross-validation stops at the first progress call that says so, with the status to show for it.
  SharingOptions cv;
  cv.progress = [](const ProgressEvent&) { return false; };
  const SharedReflectance cancelled = share_reflectance(d.geometry, d.images, cv);
  EXPECT_EQ(cancelled.summary.status, Status::Cancelled);
  EXPECT_FALSE(cancelled.rbf.has_value());
}

TEST(ReflectanceSharing, DichromaticSeparationRecoversTheDiffuseAlbedo) {
  const auto& d = sphere();
  SharingOptions o;
  o.alpha = 1.0;         // fixed: this test is about step 1 and 2
  o.albedo_prior = 0;    // per-pixel diffuse fits, as published: the albedo has sharp edges here
  const SharedReflectance model = share_reflectance(d.geometry, d.images, o);
  double worst = 0, sum2 = 0;
  Eigen::Index n = 0;
  for (Eigen::Index p = 0; p < d.geometry.pixels(); ++p) {
    if (!d.geometry.mask[std::size_t(p)]) continue;
    worst = std::max(worst, (model.albedo.row(p) - d.diffuse_albedo.row(p)).cwiseAbs().maxCoeff());
    sum2 += (model.albedo.row(p) - d.diffuse_albedo.row(p)).squaredNorm();
    n += 3;
  }
  // Albedos are 0.1..0.55; the noise (0.5%) biases the minimum over images of S/|UV| a little.
  EXPECT_LT(std::sqrt(sum2 / double(n)), 0.01) << "worst " << worst;
  EXPECT_LT(worst, 0.1);
  EXPECT_EQ(model.inseparable_pixels, 0);
}

TEST(ReflectanceSharing, AMatteObjectFallsBackToItsDiffusePartAndTheGridWidens) {
  // The sphere without its specular lobes: the specular samples are noise and the cross-validated
  // gain falls below 1. It does not reach 0: the model stays within 1.5x of per-pixel Lambertian
  // here (1.3x measured), not at it (docs/performance.md).
  datasets::KnownShapeDataset d = sphere();
  for (std::size_t i = 0; i < d.images.radiance.size(); ++i)
    d.images.radiance[i] = render_lambertian(d.geometry, d.diffuse_albedo, d.images.lights.col(Eigen::Index(i)),
                                             d.images.light_colour, d.images.irradiance);
  Rng rng(5);
  for (auto& r : d.images.radiance)
    for (Eigen::Index k = 0; k < r.size(); ++k) r.data()[k] *= 1 + 0.01 * rng.normal();
  SharingOptions o;
  o.alpha_candidates = {8, 16};  // both far too spatial: the grid must widen downward
  const SharedReflectance model = share_reflectance(d.geometry, d.images, o);
  ASSERT_TRUE(model.summary.usable()) << model.summary.message;
  EXPECT_GT(model.cross_validation.size(), 2u);
  EXPECT_NE(model.summary.message.find("widened"), std::string::npos) << model.summary.message;
  EXPECT_LT(model.options.specular_gain, 0.8);
  std::vector<MatrixX3d> shared, lambert, truth;
  const MatrixX3d albedo = lambertian_per_pixel(d.geometry, d.images);
  for (Eigen::Index i = 0; i < d.test.lights.cols(); ++i) {
    shared.push_back(model.render(d.test.lights.col(i), d.test.views.col(i), d.images.irradiance));
    lambert.push_back(render_lambertian(d.geometry, albedo, d.test.lights.col(i), d.images.light_colour, d.images.irradiance));
    truth.push_back(render_lambertian(d.geometry, d.diffuse_albedo, d.test.lights.col(i), d.images.light_colour,
                                      d.images.irradiance));
  }
  EXPECT_LT(rms(d.geometry, shared, truth), 1.5 * rms(d.geometry, lambert, truth));
}

TEST(ReflectanceSharing, BadInputsAreNamed) {
  const auto& d = sphere();
  ShapeImages im = d.images;
  im.lights.col(2) *= 2;
  try {
    share_reflectance(d.geometry, im, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("light direction of image 2 has length 2"), std::string::npos) << e.what();
  }
  im = d.images;
  im.radiance[1] = MatrixX3d::Zero(10, 3);
  EXPECT_THROW(share_reflectance(d.geometry, im, {}), InputError);
  SharingOptions o;
  o.alpha_candidates = {1, -2};
  EXPECT_THROW(share_reflectance(d.geometry, d.images, o), InputError);
  ShapeGeometry g = d.geometry;
  g.normals.col(g.pixels() / 2 + g.width / 2) *= 3;
  EXPECT_THROW(share_reflectance(g, d.images, {}), InputError);
}

}  // namespace
}  // namespace aptk
