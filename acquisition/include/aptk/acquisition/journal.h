// The capture journal: every captured batch of frames is written durably (one
// HDF5 file per batch, written to a temporary and renamed) with a hash of the
// patterns it answers. Planners are deterministic given their frames, so a run
// resumed after a crash, a kill or Ctrl-C replays the journal into a fresh
// planner and continues: no pattern is captured twice, no frame is lost.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "aptk/acquisition/device.h"
#include "aptk/acquisition/planner.h"
#include "aptk/core/progress.h"

namespace aptk::acquisition {

/// XXH64 of the patterns' sizes and values (16 hex digits): what a journaled batch must answer.
std::string pattern_hash(const std::vector<Pattern>& patterns);

class Journal {
 public:
  /// Opens (creating) the folder. `resume = false` refuses a folder that already holds batches.
  /// `run` names what the frames depend on (device, scene, planner and options); a resumed
  /// journal must have been started with the same one.
  Journal(std::filesystem::path folder, bool resume, const std::string& run = "");
  /// The journaled frames of batch `index` if it was captured, checking that they answer `patterns`.
  std::optional<std::vector<Frame>> replay(std::size_t index, const std::vector<Pattern>& patterns) const;
  void append(std::size_t index, const std::vector<Pattern>& patterns, const std::vector<Frame>& frames) const;
  std::size_t batches() const;
  const std::filesystem::path& folder() const noexcept { return folder_; }
  /// FOLDER/batch-NNNNNN.h5, where batch `index` is journaled.
  std::filesystem::path batch_path(std::size_t index) const;
  /// The run's metering (FOLDER/metering.txt): the exposure, the frames it took and the flood's
  /// fill, kept so that a resumed run continues at the same exposure without metering again.
  struct Metering {
    double exposure = 0, fill = 0;
    std::uint64_t frames = 0;
  };
  void record_metering(const Metering& m) const;
  /// InputError when the file is there but malformed.
  std::optional<Metering> metering() const;

 private:
  std::filesystem::path folder_;
};

struct AcquireReport {
  std::size_t batches = 0, patterns = 0, replayed = 0, captured = 0;
  /// Per-level HDR: frames taken longer than the base exposure (replayed ones included), and
  /// frames captured again at the base exposure because the longer one saturated.
  std::size_t lengthened = 0, recaptured = 0;
  double longest_relative_exposure = 1;  ///< The longest exposure used, over the base one.
};

/// Per-level HDR in the capture loop: a frame the planner predicts dim (Planner::predicted_peaks)
/// is taken at a longer exposure, so that its brightest pixel fills about `fill` of the camera's
/// range, in powers of two up to `max_scale` times the base exposure (max_scale itself as the
/// last step); frames of one exposure are captured together. A group that saturates all the
/// same is captured again at the base exposure. Devices whose exposure is fixed capture
/// everything at the base exposure.
struct PerLevelExposure {
  double fill = 0.5;       ///< Target fill of the brightest predicted pixel (0, 1).
  double max_scale = 64;   ///< Longest exposure, as a multiple of the base exposure (>= 1).
  void validate() const;
};

/// Drives the planner against the device to the end, journaling every batch (journal may be null).
/// `frames_before`: frames the device took for this run before the planner's (metering), so that
/// a resumed device numbers its frames after them and the journaled ones.
/// `exposure`: per-level HDR (null: every frame at the device's exposure).
AcquireReport acquire(Planner& planner, Device& device, const Journal* journal, const ProgressCallback& progress = {},
                      std::uint64_t frames_before = 0, const PerLevelExposure* exposure = nullptr);

}  // namespace aptk::acquisition
