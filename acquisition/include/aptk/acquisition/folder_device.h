// Real-rig devices by file exchange (docs/devices.md):
//
//  Folder: aptk writes each pattern as FOLDER/patterns/pattern-NNNNNN.png (16-bit
//          gray, written to a temporary and renamed) and appends "NNNNNN
//          pattern-NNNNNN.png" to FOLDER/patterns/index.txt; the rig's capture
//          software shows it, captures, and drops FOLDER/frames/frame-NNNNNN.png
//          (16-bit: value x (2^bits - 1) = DN), .pfm or .exr (the DN themselves),
//          renamed into place when complete. aptk waits for each frame up to a
//          timeout and validates its size.
//  Command: the same exchange, but aptk runs a program once per batch,
//          PROGRAM PATTERNS_DIR FRAMES_DIR FIRST COUNT, in a process group of its
//          own, and expects the frames when it exits (a non-zero exit, a signal or
//          missing frames are device errors); a program that runs longer than the
//          timeout per frame of the batch is ended with its children.
// Exposure: once asked (set_exposure), aptk writes FOLDER/patterns/pattern-NNNNNN.exposure
// (the seconds, as text) before the pattern itself; the rig captures at that exposure and may
// write FOLDER/frames/frame-NNNNNN.exposure with the exposure it used (a camera's nearest
// step), which then is the frame's.
// A colour camera (CameraDescription::channels = 3) keeps a frame's R, G and B as planes; a
// monochrome one averages a colour frame.
// NNNNNN is the device's frame sequence number, so a batch's files never collide.
// A rig of several projectors and cameras (views > 1) exchanges one file per view:
// pattern-NNNNNN-vK.png for projector K (the index line lists them all) and
// frame-NNNNNN-vK.png|pfm|exr for camera K; a frame is complete when every view's is.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

class FolderDevice final : public Device {
 public:
  /// `command` empty: the folder protocol (wait for frames); else run it per batch.
  /// `coaxial`: the rig's projectors and cameras pair up through beam splitters.
  FolderDevice(std::filesystem::path folder, ProjectorDescription projector, CameraDescription camera,
               double timeout_seconds = 60, std::string command = "", bool coaxial = false);
  const ProjectorDescription& projector() const override { return projector_; }
  const CameraDescription& camera() const override { return camera_; }
  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override;
  std::uint64_t frames_captured() const override { return next_; }
  /// Numbering continues after the replayed frames (a frame the rig wrote for the same
  /// pattern before a crash is then used, not captured again).
  void resume_after(std::uint64_t frames) override { next_ = frames; }
  bool coaxial() const override { return coaxial_; }
  /// Writes the request beside every later pattern (pattern-NNNNNN.exposure).
  bool set_exposure(double seconds) override;
  /// Asked about every 20 ms while the device waits for frames or for the command; false
  /// stops the capture with Cancelled (a running command's process group is ended).
  void set_keep_going(std::function<bool()> keep_going) { keep_going_ = std::move(keep_going); }

 private:
  Frame read_frame(std::uint64_t sequence) const;
  Eigen::VectorXd read_view(const std::filesystem::path& file, const std::string& ext) const;
  /// The frame files of one sequence number that exist (one per view when complete).
  std::vector<std::filesystem::path> frame_files(std::uint64_t sequence) const;
  std::filesystem::path folder_;
  ProjectorDescription projector_;
  CameraDescription camera_;
  double timeout_;
  std::string command_;
  bool coaxial_ = false;
  std::uint64_t next_ = 0;
  bool exposure_requested_ = false;  // set_exposure was called: the patterns carry requests
  std::function<bool()> keep_going_;
};

}  // namespace aptk::acquisition
