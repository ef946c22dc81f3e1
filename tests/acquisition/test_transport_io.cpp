// Transports on disk in every format, what the simulated rig renders from, and a whole
// acquisition run through the library (the path the CLI and the Python module take).
#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/datasets/symmetric_scene.h"
#include "aptk/datasets/transport_scene.h"

namespace aptk::acquisition {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

TransportFile scene_transport(int side) {
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = side;
  TransportFile t = TransportFile::csr(datasets::make_transport_scene(so));
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = side;
  return t;
}

void expect_same_products(const TransportFile& a, const TransportFile& b, double tol) {
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_EQ(a.cols(), b.cols());
  const VectorXd p = test::uniform(a.cols(), 1, 3), c = test::uniform(a.rows(), 1, 4);
  EXPECT_LE((a.relight(p) - b.relight(p)).norm(), tol * b.relight(p).norm());
  EXPECT_LE((a.dual(c) - b.dual(c)).norm(), tol * b.dual(c).norm());
}

TEST(TransportIo, EveryFormatRoundTripsWithItsGeometry) {
  test::TempDir dir;
  const TransportFile csr = scene_transport(16);
  TransportFile dense;
  dense.T = std::make_shared<const DenseOperator<double>>(csr.T->to_dense());
  dense.format = TransportFormat::Dense;
  dense.projector_width = dense.projector_height = dense.camera_width = dense.camera_height = 16;
  dense.coaxial = true;
  for (const TransportFile* t : {&csr, static_cast<const TransportFile*>(&dense)}) {
    const std::string path = dir.file(std::string(to_string(t->format)) + ".h5");
    save_transport(path, *t, make_provenance("test"));
    const TransportFile back = read_transport(h5::File::open(path));
    EXPECT_EQ(back.format, t->format);
    EXPECT_EQ(back.coaxial, t->coaxial);
    EXPECT_EQ(back.camera_width, 16);
    expect_same_products(back, *t, t->format == TransportFormat::Dense ? 1e-7 : 1e-15);  // dense is stored float32 on read
  }
  EXPECT_NE(read_transport(h5::File::open(dir.file("csr.h5"))).sparse(), nullptr);
  // A procedural scene is stored by its parameters, never as a transport.
  datasets::SymmetricSceneOptions so;
  so.width = so.height = 8;
  TransportFile scene;
  scene.T = std::make_shared<const datasets::SymmetricScene>(so);
  scene.format = TransportFormat::Scene;
  scene.projector_width = scene.projector_height = scene.camera_width = scene.camera_height = 8;
  EXPECT_THROW(save_transport(dir.file("scene.h5"), scene, make_provenance("test")), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("scene.h5")));
}

TEST(TransportIo, CorruptCsrArraysAreNamed) {
  test::TempDir dir;
  save_transport(dir.file("t.h5"), scene_transport(8), make_provenance("test"));
  {  // a row pointer that goes back
    h5::File f = h5::File::open(dir.file("t.h5"), h5::File::Mode::ReadWrite);
    Tensor<std::int64_t> indptr = f.read<std::int64_t>("/transport/indptr");
    indptr[10] = indptr[9] - 1;  // row 9 would end before it starts
    f.write("/transport/indptr", indptr);
  }
  try {
    read_transport(h5::File::open(dir.file("t.h5")));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/transport/indptr"), std::string::npos) << e.what();
  }
}

TEST(TransportIo, MatrixSourcesOfTransportsAndDatasets) {
  test::TempDir dir;
  save_transport(dir.file("t.h5"), scene_transport(8), make_provenance("test"));
  const MatrixSource m = open_matrix_source(dir.file("t.h5"));
  EXPECT_EQ(m.op->rows(), 64);
  ASSERT_TRUE(m.source.grid.has_value());
  EXPECT_EQ(*m.source.grid, std::make_pair(8, 8));
  {
    h5::File f = h5::File::create(dir.file("x.h5"));
    f.write_matrix("/X", test::gaussian(50, 6, 1));
  }
  EXPECT_FALSE(open_matrix_source(dir.file("x.h5")).streamed);
  const MatrixSource s = open_matrix_source(dir.file("x.h5:X"), {}, 1000);  // 2400 bytes as double: streamed
  EXPECT_TRUE(s.streamed);
  EXPECT_LT((s.op->to_dense() - h5::File::open(dir.file("x.h5")).read_matrix("/X")).norm(), 1e-15);
}

TEST(AcquireTransport, DualPhotographyThroughTheLibrary) {
  test::TempDir dir;
  save_transport(dir.file("scene.h5"), scene_transport(16), make_provenance("test"));
  AcquisitionOptions o;
  o.device = "sim:" + dir.file("scene.h5");
  const AcquisitionResult r = acquire_transport(o);
  EXPECT_EQ(r.summary.status, Status::Success);
  EXPECT_EQ(r.planner, "dual-photography");
  ASSERT_TRUE(r.truth.has_value());
  EXPECT_LT(r.truth->primal, 0.02);
  EXPECT_LT(r.truth->dual, 0.03);
  EXPECT_EQ(r.inputs, std::vector<std::string>{dir.file("scene.h5")});
  save_acquisition(dir.file("T.h5"), r, make_provenance("test", r.inputs));
  const h5::File f = h5::File::open(dir.file("T.h5"));
  EXPECT_EQ(f.string_attribute("/", "planner").value(), "dual-photography");
  EXPECT_EQ(read_summary(f, "/transport").method, "dual-photography");
  // The brute-force baseline has per-level statistics with no levels: still a valid file.
  o.planner = PlannerKind::BruteForce;
  o.batch = 64;
  const AcquisitionResult b = acquire_transport(o);
  save_acquisition(dir.file("B.h5"), b, make_provenance("test"));
  EXPECT_EQ(read_transport(h5::File::open(dir.file("B.h5"))).sparse()->rows(), 256);
}

TEST(AcquireTransport, SymmetricPhotographyFromAStoredCoaxialTransport) {
  test::TempDir dir;
  // The truth: a corner scene's transport stored densely, coaxial (as a renderer would write it).
  datasets::SymmetricSceneOptions so;
  so.width = so.height = 16;
  const datasets::SymmetricScene scene(so);
  TransportFile t;
  t.T = std::make_shared<const DenseOperator<double>>(scene.dense());
  t.format = TransportFormat::Dense;
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = 16;
  t.coaxial = true;
  save_transport(dir.file("dense.h5"), t, make_provenance("test"));
  AcquisitionOptions o;
  o.device = "sim:" + dir.file("dense.h5");
  o.planner = PlannerKind::Symmetric;
  const AcquisitionResult r = acquire_transport(o);
  ASSERT_NE(r.transport.h_matrix(), nullptr);
  EXPECT_TRUE(r.transport.coaxial);
  ASSERT_TRUE(r.truth.has_value());
  EXPECT_LT(r.truth->relighting, 0.03);
  EXPECT_LT(r.stats.patterns, std::size_t(256 / 2));
  // ...and the acquired H-matrix serves the next simulation in turn.
  save_acquisition(dir.file("H.h5"), r, make_provenance("test"));
  o.device = "sim:" + dir.file("H.h5");
  EXPECT_LT(acquire_transport(o).truth->relighting, 0.03);
  // A transport that is not coaxial cannot be measured by symmetric photography.
  save_transport(dir.file("csr.h5"), scene_transport(16), make_provenance("test"));
  o.device = "sim:" + dir.file("csr.h5");
  try {
    acquire_transport(o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not coaxial"), std::string::npos) << e.what();
  }
}

TEST(AcquireTransport, SpecsPlannersAndTheExposureRule) {
  EXPECT_EQ(parse_device_spec("dir:/tmp/x").kind, DeviceKind::Folder);
  EXPECT_EQ(parse_device_spec("cmd:./capture.sh").where, "./capture.sh");
  EXPECT_THROW(parse_device_spec("usb:0"), InputError);
  EXPECT_THROW(parse_device_spec("sim:"), InputError);
  for (const std::string& name : planner_kind_names()) EXPECT_EQ(to_string(parse_planner_kind(name)), name);
  EXPECT_THROW(parse_planner_kind("greedy"), InputError);
  // The floodlit peak fills 80% of the range above black after the rule, never more than given.
  const DenseOperator<double> T{MatrixXd(MatrixXd::Constant(4, 4, 0.5))};  // flood: 2 units per pixel
  CameraDescription c;
  c.bit_depth = 12;
  c.black_level = 64;
  c.sensitivity = 2000;
  c.gain = 1;
  const double e = exposure_below_saturation(T, c);
  EXPECT_NEAR(2.0 * e * c.sensitivity * c.gain, 0.8 * (c.max_dn() - c.black_level), 1e-9);
  c.exposure = e / 2;
  EXPECT_EQ(exposure_below_saturation(T, c), e / 2);
}

}  // namespace
}  // namespace aptk::acquisition
