// Camera frames as a rig's capture software leaves them: the first byte picks PNG, PFM or
// EXR, the rest is the file. Read by the image readers and by the folder device, which
// must answer a bad frame with a device error.
#include "aptk/acquisition/folder_device.h"
#include "aptk/core/image.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const char* const extensions[] = {".png", ".pfm", ".exr"};
  const std::string ext = extensions[data[0] % 3];
  const std::filesystem::path rig = fuzz::scratch_dir() / "rig";
  std::filesystem::create_directories(rig / "patterns");
  std::filesystem::create_directories(rig / "frames");
  for (const char* e : extensions) std::filesystem::remove(rig / "frames" / ("frame-000000" + std::string(e)));
  const std::string frame = (rig / "frames" / ("frame-000000" + ext)).string();
  fuzz::write_bytes(frame, data + 1, size - 1);
  fuzz::expect_success_or_aptk_error([&] {
    int depth = 0;
    const Image img = ext == ".png" ? read_png(frame, &depth) : read_image(frame);
    (void)img;
  });
  acquisition::ProjectorDescription projector;
  projector.width = projector.height = 4;
  acquisition::CameraDescription camera;
  camera.width = camera.height = 8;
  acquisition::FolderDevice device(rig, projector, camera, /*timeout_seconds=*/0.001);
  fuzz::expect_success_or_aptk_error([&] { (void)device.capture({Eigen::VectorXd::Ones(16)}); });
  return 0;
}
