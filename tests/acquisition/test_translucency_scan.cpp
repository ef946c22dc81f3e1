// A translucency scan through the simulated rig over a subsurface slab whose transport is the
// dipole (marble): the fitted coefficients at every point are the slab's.
#include <gtest/gtest.h>

#include <cmath>

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/translucency_scan.h"
#include "aptk/core/error.h"
#include "aptk/datasets/symmetric_scene.h"

namespace aptk::acquisition {
namespace {

TEST(TranslucencyScan, RecoversTheSlabsTranslucencyAtEveryPoint) {
  datasets::SymmetricSceneOptions so;
  so.kind = datasets::SymmetricSceneKind::Subsurface;
  so.width = so.height = 48;
  so.texture = 0;   // no pigment texture: every point sees the same material
  so.specular = 0;
  auto scene = std::make_shared<datasets::SymmetricScene>(so);
  ProjectorDescription p;
  p.width = p.height = 48;
  CameraDescription c;
  c.width = c.height = 48;
  c.bit_depth = 16;
  c.sensitivity = 2e7;
  SensorModel noise;
  noise.read_noise = 0;
  noise.shot_noise = false;
  SimulatedRig rig(scene, p, c, noise, true);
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
  EXPECT_EQ(rig.frames_captured(), 5u);  // a black frame and one per point
}

TEST(TranslucencyScan, ABadGridIsNamed) {
  TranslucencyScanOptions o;
  o.margin = 0.5;
  EXPECT_THROW(o.validate(), InputError);
}

}  // namespace
}  // namespace aptk::acquisition
