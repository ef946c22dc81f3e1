// A translucency scan through the simulated rig over a subsurface slab whose transport is the
// dipole (marble): the fitted coefficients at every point are the slab's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/translucency_scan.h"
#include "aptk/core/error.h"
#include "aptk/core/linear_operator.h"
#include "aptk/datasets/symmetric_scene.h"

namespace aptk::acquisition {
namespace {

/// A marble slab of side x side pixels, no pigment texture and no highlight: every point sees
/// the same material.
datasets::SymmetricSceneOptions plain_slab(int side) {
  datasets::SymmetricSceneOptions so;
  so.kind = datasets::SymmetricSceneKind::Subsurface;
  so.width = so.height = side;
  so.texture = 0;
  so.specular = 0;
  return so;
}

ProjectorDescription square_projector(int side) {
  ProjectorDescription p;
  p.width = p.height = side;
  return p;
}

CameraDescription square_camera(int side, double sensitivity, int channels = 1) {
  CameraDescription c;
  c.width = c.height = side;
  c.bit_depth = 16;
  c.sensitivity = sensitivity;
  c.channels = channels;
  return c;
}

TEST(TranslucencyScan, RecoversTheSlabsTranslucencyAtEveryPoint) {
  const datasets::SymmetricSceneOptions so = plain_slab(48);
  SensorModel noise;
  noise.read_noise = 0;
  noise.shot_noise = false;
  SimulatedRig rig(std::make_shared<datasets::SymmetricScene>(so), square_projector(48), square_camera(48, 2e7), noise, true);
  TranslucencyScanOptions o;
  o.columns = o.rows = 2;
  o.margin = 0.4;
  o.profile.pixel_size = so.size_mm / so.width;
  o.profile.min_radius = 2;
  const TranslucencyScanResult r = scan_translucency(rig, o);
  ASSERT_EQ(r.fits.size(), 4u);
  const DipoleMaterial& m = so.material;
  const double sigma_tr = std::sqrt(3 * m.sigma_a * (m.sigma_a + m.sigma_s_prime));
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(r.fits[k].sigma_tr / sigma_tr, 1.0, 0.1) << k;
    EXPECT_NEAR(r.centres(Eigen::Index(k), 0), r.points(Eigen::Index(k), 0), 1.0) << k;
  }
  EXPECT_GE(r.meterings, 1);
  EXPECT_EQ(rig.frames_captured(), 5u + 2u * unsigned(r.meterings));  // metering pairs, a black frame, one per point
}

TEST(TranslucencyScan, AutoExposureLiftsADimScanOutOfTheNoise) {
  // The CLI's camera (16 bits, 20000 photo-electrons per unit of light, shot and read noise) at
  // 1 s: the slab's fall-off fills 0.3% of the range, and its tail is noise.
  const datasets::SymmetricSceneOptions so = plain_slab(32);
  auto scene = std::make_shared<datasets::SymmetricScene>(so);
  const DipoleMaterial& m = so.material;
  const double sigma_tr = std::sqrt(3 * m.sigma_a * (m.sigma_a + m.sigma_s_prime));
  TranslucencyScanOptions o;
  o.columns = o.rows = 2;
  o.margin = 0.4;
  o.profile.pixel_size = so.size_mm / so.width;
  o.profile.min_radius = 2;
  double worst[2] = {0, 0};
  TranslucencyScanResult runs[2];
  for (bool meter : {false, true}) {
    SimulatedRig rig(scene, square_projector(32), square_camera(32, 20000), SensorModel{}, true);
    o.auto_exposure = meter;
    runs[meter] = scan_translucency(rig, o);
    for (const DipoleChannelFit& f : runs[meter].fits) worst[meter] = std::max(worst[meter], std::abs(f.sigma_tr / sigma_tr - 1));
  }
  EXPECT_LT(runs[0].signal_fill, 0.1);
  ASSERT_FALSE(runs[0].warnings.empty());
  EXPECT_NE(runs[0].warnings.back().find("dim scan"), std::string::npos);
  EXPECT_GT(runs[1].signal_fill, 0.3);
  EXPECT_GT(runs[1].exposure, 10.0);
  EXPECT_LT(worst[1], 0.1);
  EXPECT_GT(worst[0], 2 * worst[1]);
}

TEST(TranslucencyScan, AColourCameraFitsEveryChannelOnItsOwn) {
  // Jensen et al. (2001)'s marble, per channel (1/mm): light travels farther in red than in
  // blue. The slab's three transports stacked as an RGB camera's (docs/file-format.md).
  const double sigma_a[3] = {0.0021, 0.0041, 0.0071}, sigma_s[3] = {2.19, 2.62, 3.00};
  const int side = 32;
  Eigen::MatrixXd stacked(3 * side * side, side * side);
  datasets::SymmetricSceneOptions so = plain_slab(side);
  for (int c = 0; c < 3; ++c) {
    so.material = {sigma_a[c], sigma_s[c], 1.3};
    stacked.middleRows(c * side * side, side * side) = datasets::SymmetricScene(so).dense();
  }
  SensorModel noise;
  noise.read_noise = 0;
  noise.shot_noise = false;
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(stacked), square_projector(side), square_camera(side, 2e7, 3),
                   noise);
  TranslucencyScanOptions o;
  o.columns = o.rows = 1;
  o.profile.pixel_size = so.size_mm / side;
  o.profile.min_radius = 2;
  const TranslucencyScanResult r = scan_translucency(rig, o);
  ASSERT_EQ(r.channels, 3);
  ASSERT_EQ(r.fits.size(), 3u);
  double mean_free_path[3];
  for (int c = 0; c < 3; ++c) {
    const double sigma_tr = std::sqrt(3 * sigma_a[c] * (sigma_a[c] + sigma_s[c]));
    EXPECT_NEAR(r.fits[std::size_t(c)].sigma_tr / sigma_tr, 1.0, 0.1) << "channel " << c;
    mean_free_path[c] = r.fits[std::size_t(c)].mean_free_path;
  }
  // The channels are told apart: sigma_tr grows 1.6x from red to blue.
  EXPECT_GT(r.fits[2].sigma_tr, 1.3 * r.fits[0].sigma_tr);
  EXPECT_GT(mean_free_path[0], mean_free_path[2]);
}

TEST(TranslucencyScan, ABadGridIsNamed) {
  TranslucencyScanOptions o;
  o.margin = 0.5;
  EXPECT_THROW(o.validate(), InputError);
}

}  // namespace
}  // namespace aptk::acquisition
