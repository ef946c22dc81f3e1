// Auto-exposure against the simulated rig (whose brightest pixel is known from its transport),
// devices whose exposure is fixed or that ignore the request, and a metered run resumed from
// its journal, which must continue at the metered exposure with the frames numbered after it.
#include <gtest/gtest.h>

#include <Eigen/SparseCore>

#include "../test_util.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/datasets/transport_scene.h"

namespace aptk::acquisition {
namespace {

namespace fs = std::filesystem;

struct Scene {
  ProjectorDescription p;
  CameraDescription c;
  Eigen::SparseMatrix<double> T;
  Scene() {
    p.width = p.height = c.width = c.height = 24;
    c.bit_depth = 16;
    c.sensitivity = 20000;
    datasets::TransportSceneOptions so;
    so.projector_width = so.projector_height = so.camera_width = so.camera_height = 24;
    T = datasets::make_transport_scene(so);
  }
  /// The fill an exposure gives, from the transport (noise-free).
  double fill(double exposure) const {
    const double peak = (T * Eigen::VectorXd::Ones(T.cols())).maxCoeff();
    return peak * c.gain * c.sensitivity * exposure / (c.max_dn() - c.black_level);
  }
};

/// A device that says it takes the request and keeps its own exposure (a capture program that
/// never reads the request files).
class DeafDevice final : public Device {
 public:
  explicit DeafDevice(Device& inner) : inner_(inner) {}
  const ProjectorDescription& projector() const override { return inner_.projector(); }
  const CameraDescription& camera() const override { return camera_ = inner_.camera(), camera_.exposure = asked_, camera_; }
  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override {
    std::vector<Frame> f = inner_.capture(patterns);
    for (Frame& x : f) x.exposure = asked_;  // it claims the request, never reports its own
    return f;
  }
  std::uint64_t frames_captured() const override { return inner_.frames_captured(); }
  bool set_exposure(double s) override { return asked_ = s, true; }

 private:
  Device& inner_;
  double asked_ = 1;
  mutable CameraDescription camera_;
};

/// A device with a fixed exposure (the interface's default).
class FixedDevice final : public Device {
 public:
  explicit FixedDevice(Device& inner) : inner_(inner) {}
  const ProjectorDescription& projector() const override { return inner_.projector(); }
  const CameraDescription& camera() const override { return inner_.camera(); }
  std::vector<Frame> capture(const std::vector<Pattern>& p) override { return inner_.capture(p); }
  std::uint64_t frames_captured() const override { return inner_.frames_captured(); }

 private:
  Device& inner_;
};

TEST(AutoExposure, SettlesNearTheTargetFromFarTooDimAndFarTooBright) {
  const Scene s;
  for (double start : {1e-5, 1.0, 400.0}) {
    CameraDescription c = s.c;
    c.exposure = start;
    SimulatedRig rig(s.T, s.p, c, SensorModel{});
    const AutoExposure a = meter_exposure(rig);
    EXPECT_TRUE(a.settled) << start << ": " << a.note;
    EXPECT_GE(a.fill, 0.55) << start;
    EXPECT_LE(a.fill, 0.9) << start;
    // The measured fill is the scene's (within its noise), and the rig is left at the exposure.
    EXPECT_NEAR(a.fill, s.fill(a.exposure), 0.02) << start;
    EXPECT_EQ(rig.camera().exposure, a.exposure);
    EXPECT_EQ(rig.frames_captured(), a.frames);
    EXPECT_LE(a.meterings, 6) << start;
  }
}

TEST(AutoExposure, AFixedExposureIsLeftAloneAndADeafRigIsSetBack) {
  const Scene s;
  SimulatedRig rig(s.T, s.p, s.c, SensorModel{});
  FixedDevice fixed(rig);
  const AutoExposure f = meter_exposure(fixed);
  EXPECT_FALSE(f.settled);
  EXPECT_EQ(f.frames, 0u);
  EXPECT_NE(f.note.find("fixed"), std::string::npos) << f.note;

  CameraDescription dim = s.c;
  dim.exposure = 0.05;  // about 1% of the range
  SimulatedRig rig2(s.T, s.p, dim, SensorModel{});
  DeafDevice deaf(rig2);
  deaf.set_exposure(0.05);
  const AutoExposure d = meter_exposure(deaf);
  EXPECT_FALSE(d.settled);
  EXPECT_EQ(d.exposure, 0.05);
  EXPECT_EQ(deaf.camera().exposure, 0.05);
  EXPECT_NE(d.note.find("does not seem to change its exposure"), std::string::npos) << d.note;
}

TEST(AutoExposure, DeafRigsAreCaughtAtSmallStepsAndWhenAlwaysSaturated) {
  const Scene s;
  // Just below the band: every step asks for about 1.7x more, and nothing changes.
  const double start = 0.47 / s.fill(1.0);
  CameraDescription c = s.c;
  c.exposure = start;
  SimulatedRig rig(s.T, s.p, c, SensorModel{});
  DeafDevice deaf(rig);
  deaf.set_exposure(start);
  const AutoExposure a = meter_exposure(deaf);
  EXPECT_FALSE(a.settled);
  EXPECT_EQ(a.exposure, start);
  EXPECT_NE(a.note.find("does not seem to change its exposure"), std::string::npos) << a.note;
  // Saturated at every exposure asked: set back, not left at the shortest one asked.
  CameraDescription bright = s.c;
  bright.exposure = 500;
  SimulatedRig rig2(s.T, s.p, bright, SensorModel{});
  DeafDevice deaf2(rig2);
  deaf2.set_exposure(500);
  const AutoExposure b = meter_exposure(deaf2);
  EXPECT_FALSE(b.settled);
  EXPECT_EQ(b.exposure, 500);
  EXPECT_NE(b.note.find("saturates at every exposure"), std::string::npos) << b.note;
}

TEST(AutoExposure, NoLightAtAnyExposureKeepsTheStart) {
  const Scene s;
  Eigen::SparseMatrix<double> dark(s.T.rows(), s.T.cols());  // the projector lights nothing the camera sees
  SensorModel noisy;
  noisy.read_noise = 3;
  SimulatedRig rig(dark, s.p, s.c, noisy);
  const AutoExposure a = meter_exposure(rig);
  EXPECT_FALSE(a.settled);
  EXPECT_EQ(a.exposure, s.c.exposure);
  EXPECT_EQ(rig.camera().exposure, s.c.exposure);
  EXPECT_NE(a.note.find("no light above the black frame's noise"), std::string::npos) << a.note;
}

TEST(AutoExposure, OptionsOutsideTheirRangesAreRefusedByName) {
  AutoExposureOptions o;
  o.target_fill = 1.2;
  EXPECT_THROW(o.validate(), InputError);
  o = {};
  o.low_fill = 0.85;  // above the target
  EXPECT_THROW(o.validate(), InputError);
  o = {};
  o.max_exposure = 0;
  EXPECT_THROW(o.validate(), InputError);
  // The default band follows the target.
  o = {};
  o.target_fill = 0.3;
  EXPECT_NO_THROW(o.validate());
  EXPECT_EQ(o.low(), 0.3);
  o.target_fill = 0.95;
  EXPECT_NO_THROW(o.validate());
  EXPECT_EQ(o.high(), 0.95);
}

TEST(AutoExposure, AResumedRunKeepsTheMeteredExposureAndItsFrames) {
  test::TempDir dir;
  const Scene s;
  acquisition::TransportFile t = TransportFile::csr(s.T);
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = 24;
  save_transport(dir.file("scene.h5"), t, make_provenance("test"));
  AcquisitionOptions o;
  o.device = "sim:" + dir.file("scene.h5");
  o.camera.exposure = 0.01;  // far too dim to start from
  const AcquisitionResult whole = acquire_transport(o);
  ASSERT_TRUE(whole.auto_exposure);
  EXPECT_TRUE(whole.auto_exposure->settled);
  EXPECT_GT(whole.signal_fill, 0.5);

  // The same run, cancelled after a few batches, then resumed from its journal.
  o.journal = dir.file("journal");
  int batches = 0;
  o.progress = [&](const ProgressEvent& e) { return e.stage != "acquire" || ++batches < 4; };
  EXPECT_THROW(acquire_transport(o), Cancelled);
  o.progress = {};
  o.resume = true;
  const AcquisitionResult resumed = acquire_transport(o);
  ASSERT_TRUE(resumed.auto_exposure);
  EXPECT_EQ(resumed.auto_exposure->frames, 0u);  // not metered again
  EXPECT_EQ(resumed.exposure, whole.exposure);
  EXPECT_GT(resumed.report.replayed, 0u);
  // Frames numbered (and drawn) after the metering and the journal: the uninterrupted run's.
  EXPECT_EQ(resumed.stats.patterns, whole.stats.patterns);
  EXPECT_EQ(resumed.transport.sparse()->nonZeros(), whole.transport.sparse()->nonZeros());
  EXPECT_NEAR(resumed.truth->relighting, whole.truth->relighting, 1e-12);
  EXPECT_EQ(resumed.auto_exposure->fill, whole.auto_exposure->fill);
  EXPECT_TRUE(resumed.auto_exposure->note.empty());

  // A fresh run into a folder that holds only an earlier metering meters anew.
  test::TempDir dir2;
  o.resume = false;
  o.journal = dir2.file("journal");
  fs::create_directories(o.journal);
  Journal(o.journal, false, "").record_metering({1e-3, 0.01, 2});
  fs::remove(fs::path(o.journal) / "run.txt");
  const AcquisitionResult fresh = acquire_transport(o);
  EXPECT_GT(fresh.auto_exposure->frames, 0u);
  EXPECT_NEAR(fresh.exposure, whole.exposure, 0.05 * whole.exposure);
}

}  // namespace
}  // namespace aptk::acquisition
