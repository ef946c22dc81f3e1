// Colour transports: an RGB camera's transport is one block of rows per channel over the
// same projector pixels. Planted scenes whose channels differ, measured through the
// simulated rig and the folder protocol, stored, relit, dualized and compensated.
#include <gtest/gtest.h>

#include <filesystem>

#include "../test_util.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/datasets/transport_scene.h"

namespace aptk::acquisition {
namespace {

using Eigen::Index;
using Eigen::VectorXd;
using Csr = Eigen::SparseMatrix<double, Eigen::RowMajor>;

TransportFile colour_scene(int side) {
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = side;
  so.channels = 3;
  TransportFile t = TransportFile::csr(datasets::make_transport_scene(so));
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = side;
  t.channels = 3;
  return t;
}

/// Rows of channel k of a colour transport.
Csr channel(const TransportFile& t, int k) {
  return t.sparse()->middleRows(k * t.channel_rows(), t.channel_rows());
}

double relative(const VectorXd& a, const VectorXd& b) { return (a - b).norm() / b.norm(); }

TEST(ColourTransport, ChannelsStackAsPlanesAndProductsActPerChannel) {
  const TransportFile t = colour_scene(16);
  t.validate("colour scene");
  ASSERT_EQ(t.rows(), 3 * 256);
  // The channels differ by more than a scale (tinted albedo), and every channel is light.
  const VectorXd flood = VectorXd::Ones(t.cols());
  const VectorXd r = channel(t, 0) * flood, g = channel(t, 1) * flood, b = channel(t, 2) * flood;
  EXPECT_GT(relative(r / r.sum(), b / b.sum()), 0.1);
  EXPECT_GT(r.minCoeff(), -1e-300);
  // relight_view is every channel's image of the view; dual is T_k^T c_k per channel.
  const VectorXd p = test::uniform(t.cols(), 1, 5);
  const VectorXd y = t.relight_view(p, 0, 0);
  ASSERT_EQ(y.size(), 3 * 256);
  for (int k = 0; k < 3; ++k) EXPECT_LT((y.segment(k * 256, 256) - channel(t, k) * p).norm(), 1e-12 * y.norm());
  const VectorXd c = test::uniform(t.rows(), 1, 6);
  const VectorXd d = t.dual(c);
  ASSERT_EQ(d.size(), 3 * t.cols());
  for (int k = 0; k < 3; ++k) {
    const VectorXd expected = channel(t, k).transpose() * c.segment(k * 256, 256);
    EXPECT_LT((d.segment(k * t.cols(), t.cols()) - expected).norm(), 1e-12 * expected.norm());
  }
  // A gray light for dual_view lights every channel alike.
  const VectorXd white = t.dual_view(VectorXd::Ones(256), 0, 0);
  EXPECT_LT((white - t.dual(VectorXd::Ones(t.rows()))).norm(), 1e-12 * white.norm());
  // Adjointness per channel: <T_k p, c_k> = <p, T_k^T c_k>, summed over channels.
  EXPECT_NEAR(t.relight(p).dot(c), VectorXd(p.replicate(3, 1)).dot(d), 1e-10 * std::abs(t.relight(p).dot(c)));
}

TEST(ColourTransport, TheFileKeepsItsChannelsAndRejectsAMismatch) {
  test::TempDir dir;
  const TransportFile t = colour_scene(8);
  save_transport(dir.file("rgb.h5"), t, make_provenance("test"));
  const TransportFile back = read_transport(h5::File::open(dir.file("rgb.h5")));
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ((*back.sparse() - *t.sparse()).norm(), 0.0);
  {  // one channel claimed for three channels' rows
    h5::File f = h5::File::open(dir.file("rgb.h5"), h5::File::Mode::ReadWrite);
    f.set_attribute("/transport", "channels", std::int64_t(1));
  }
  try {
    read_transport(h5::File::open(dir.file("rgb.h5")));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("disagrees with the image sizes"), std::string::npos) << e.what();
  }
  // A coaxial colour transport is one symmetric transport per channel: valid, as long as the
  // projector and camera views match.
  TransportFile coaxial = t;
  coaxial.coaxial = true;
  EXPECT_NO_THROW(coaxial.validate("coaxial RGB"));
  coaxial.camera_width = 8;
  coaxial.camera_height = 32;
  EXPECT_THROW(coaxial.validate("coaxial RGB"), InputError);
}

TEST(ColourAcquisition, DualPhotographyMeasuresEveryChannel) {
  test::TempDir dir;
  const TransportFile truth = colour_scene(16);
  save_transport(dir.file("rgb.h5"), truth, make_provenance("test"));
  AcquisitionOptions o;
  o.device = "sim:" + dir.file("rgb.h5");
  const AcquisitionResult r = acquire_transport(o);
  ASSERT_EQ(r.transport.channels, 3);
  ASSERT_EQ(r.transport.rows(), truth.rows());
  ASSERT_TRUE(r.truth.has_value());
  EXPECT_LT(r.truth->primal, 0.02);
  EXPECT_LT(r.truth->dual, 0.03);
  // Each channel on its own, not just the stack: the floodlit image and the dual image.
  const VectorXd flood = VectorXd::Ones(truth.cols());
  for (int k = 0; k < 3; ++k) {
    const Csr measured = channel(r.transport, k), expected = channel(truth, k);
    EXPECT_LT(relative(measured * flood, expected * flood), 0.02) << "channel " << k;
    const VectorXd light = VectorXd::Ones(truth.channel_rows());
    EXPECT_LT(relative(measured.transpose() * light, expected.transpose() * light), 0.03) << "channel " << k;
  }
  // The structure is planned once for all channels: no more patterns than for one channel.
  save_transport(dir.file("mono.h5"), [&] {
    datasets::TransportSceneOptions so;
    so.projector_width = so.projector_height = so.camera_width = so.camera_height = 16;
    TransportFile m = TransportFile::csr(datasets::make_transport_scene(so));
    m.projector_width = m.projector_height = m.camera_width = m.camera_height = 16;
    return m;
  }(), make_provenance("test"));
  o.device = "sim:" + dir.file("mono.h5");
  EXPECT_LE(r.stats.patterns, acquire_transport(o).stats.patterns * 5 / 4);
  // The stored result keeps its channels; brute force is exact to the noise in every channel.
  save_acquisition(dir.file("T.h5"), r, make_provenance("test"));
  EXPECT_EQ(read_transport(h5::File::open(dir.file("T.h5"))).channels, 3);
  o.device = "sim:" + dir.file("rgb.h5");
  o.planner = PlannerKind::BruteForce;
  const AcquisitionResult b = acquire_transport(o);
  EXPECT_EQ(b.transport.channels, 3);
  EXPECT_LT(b.truth->frobenius, 0.02);  // 1.2%, where one channel of the same scene gives 1.1%
  // Symmetric photography measures one channel: a colour camera is refused up front.
  o.planner = PlannerKind::Symmetric;
  EXPECT_THROW(acquire_transport(o), InputError);
}

TEST(ColourAcquisition, FolderFramesKeepTheirChannels) {
  test::TempDir dir;
  ProjectorDescription p;
  p.width = p.height = 4;
  CameraDescription c;
  c.width = 4;
  c.height = 2;
  c.bit_depth = 16;
  c.channels = 3;
  std::filesystem::create_directories(dir.path() / "frames");
  Image rgb(4, 2, 3), gray(4, 2, 1);
  for (std::size_t i = 0; i < rgb.pixels.size(); ++i) rgb.pixels[i] = float(100 * (i % 3 + 1) + i / 3);
  write_pfm((dir.path() / "frames" / "frame-000000.pfm").string(), rgb);
  write_pfm((dir.path() / "frames" / "frame-000001.pfm").string(), gray);
  FolderDevice device(dir.path(), p, c, 2.0);
  const std::vector<Frame> frames = device.capture({VectorXd::Ones(16)});
  ASSERT_EQ(frames[0].dn.size(), 24);
  // Planes: all red values first, then green, then blue.
  EXPECT_FLOAT_EQ(float(frames[0].dn(0)), 100.0f);
  EXPECT_FLOAT_EQ(float(frames[0].dn(7)), 107.0f);
  EXPECT_FLOAT_EQ(float(frames[0].dn(8)), 200.0f);
  EXPECT_FLOAT_EQ(float(frames[0].dn(16 + 3)), 303.0f);
  // A gray frame for a colour camera is the rig's error, named as such.
  try {
    device.capture({VectorXd::Ones(16)});
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("has 1 channel, the camera 3"), std::string::npos) << e.what();
  }
  // A monochrome camera averages a colour frame, as before.
  c.channels = 1;
  test::TempDir mono;
  std::filesystem::create_directories(mono.path() / "frames");
  write_pfm((mono.path() / "frames" / "frame-000000.pfm").string(), rgb);
  FolderDevice gray_device(mono.path(), p, c, 2.0);
  EXPECT_FLOAT_EQ(float(gray_device.capture({VectorXd::Ones(16)})[0].dn(0)), 200.0f);
}

TEST(ColourAcquisition, CompensationMatchesColoursWithOnePattern) {
  const TransportFile t = colour_scene(16);
  // A reachable colour target: the image of a known pattern within the projector's range.
  const VectorXd planted = (0.2 + 0.6 * test::uniform(t.cols(), 1, 9).array()).matrix();
  const VectorXd target = t.relight_view(planted, 0, 0);
  CompensationOptions o;
  o.max_iterations = 2000;
  o.tolerance = 1e-10;
  const Compensation c = compensate(t, target, o);
  ASSERT_EQ(c.predicted.size(), target.size());
  EXPECT_LT(c.relative_error, 1e-3);
  EXPECT_LT(c.uniform_relative_error, 1.0);
  EXPECT_GT(c.uniform_relative_error, 10 * c.relative_error);
  // One plane instead of three is named with the channels the transport expects.
  try {
    compensate(t, target.head(256), o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("x 3 channels"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace aptk::acquisition
