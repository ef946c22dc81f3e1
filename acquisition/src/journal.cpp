#include "aptk/acquisition/journal.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include <cstring>
#include <fstream>
#include <iterator>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/provenance.h"

namespace aptk::acquisition {

using detail::concat;
namespace fs = std::filesystem;

std::string pattern_hash(const std::vector<Pattern>& patterns) {
  Xxh64 h;
  for (const Pattern& p : patterns) {
    const std::int64_t n = p.size();
    h.update(&n, sizeof n);
    h.update(p.data(), sizeof(double) * std::size_t(p.size()));
  }
  return h.hex();
}

namespace {
/// Where two run keys ("device D planner P block B ...") first differ, as "planner is 'brute'
/// in the journal, 'adaptive' here", naming the field by the word before the difference.
std::string first_difference(const std::string& stored, const std::string& run) {
  auto words = [](const std::string& s) {
    std::vector<std::string> w;
    std::istringstream in(s);
    for (std::string x; in >> x;) w.push_back(x);
    return w;
  };
  const std::vector<std::string> a = words(stored), b = words(run);
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  auto at = [](const std::vector<std::string>& w, std::size_t k) { return k < w.size() ? "'" + w[k] + "'" : "nothing"; };
  // The field: the nearest word before the difference that is not a number.
  std::string field = "the key";
  for (std::size_t k = i; k-- > 0;)
    if (!a[k].empty() && !std::isdigit(static_cast<unsigned char>(a[k][0])) && a[k][0] != '-' && a[k][0] != '.') {
      field = a[k];
      break;
    }
  return concat(field, " is ", at(a, i), " in the journal, ", at(b, i), " here");
}
}  // namespace

Journal::Journal(fs::path folder, bool resume, const std::string& run) : folder_(std::move(folder)) {
  std::error_code ec;
  // Resuming from a folder that holds no run is a mistyped path, not a fresh start.
  if (resume && !fs::exists(folder_ / "run.txt", ec) && !fs::exists(folder_ / "batch-000000.h5", ec))
    throw InputError(concat("journal '", folder_.string(), "' holds no run to resume (no run.txt, no batch-*.h5); ",
                            "check the path, or start without AcquisitionOptions::resume"));
  // As an output file's folder must exist, so must the journal's parent: a mistyped path is
  // said, not created as a tree of folders.
  const fs::path named = folder_.has_filename() ? folder_ : folder_.parent_path();  // "run/" is "run"
  const fs::path parent = named.has_parent_path() ? named.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec))
    throw InputError(concat("journal '", folder_.string(), "': folder '", parent.string(),
                            "' does not exist; create it, or choose another journal folder"));
  fs::create_directory(folder_, ec);
  if (ec || !fs::is_directory(folder_))
    throw IoError(concat("journal: cannot create the folder '", folder_.string(), "': ", ec.message()));
  if (!resume && batches() > 0)
    throw InputError(concat("journal '", folder_.string(), "' already holds ", batches(),
                            " batches; continue that run (AcquisitionOptions::resume) or choose another folder"));
  const fs::path key = folder_ / "run.txt";
  if (fs::exists(key)) {
    std::ifstream in(key);
    const std::string stored((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (stored != run) throw InputError(concat("journal '", folder_.string(), "' belongs to another run: ",
                                               first_difference(stored, run),
                                               "; resume with the run's own options, or choose another journal folder"));
  } else {
    write_file_atomically(key, [&](std::ostream& out) { out << run; });
  }
}

fs::path Journal::batch_path(std::size_t index) const {
  char name[32];
  std::snprintf(name, sizeof name, "batch-%06zu.h5", index);
  return folder_ / name;
}

void Journal::record_metering(const Metering& m) const {
  write_file_atomically(folder_ / "metering.txt", [&](std::ostream& out) {
    out.precision(17);
    out << "exposure " << m.exposure << " frames " << m.frames << " fill " << m.fill << "\n";
  });
}

std::optional<Journal::Metering> Journal::metering() const {
  const fs::path p = folder_ / "metering.txt";
  if (!fs::exists(p)) return std::nullopt;
  std::ifstream in(p);
  std::string w1, w2, w3;
  Metering m;
  if (!(in >> w1 >> m.exposure >> w2 >> m.frames >> w3 >> m.fill) || w1 != "exposure" || w2 != "frames" ||
      w3 != "fill" || !(m.exposure > 0) || !std::isfinite(m.exposure) || !std::isfinite(m.fill))
    throw InputError(concat("journal ", p.string(), ": expected 'exposure SECONDS frames COUNT fill FRACTION'"));
  return m;
}

std::size_t Journal::batches() const {
  std::size_t n = 0;
  while (fs::exists(batch_path(n))) ++n;
  return n;
}

std::optional<std::vector<Frame>> Journal::replay(std::size_t index, const std::vector<Pattern>& patterns) const {
  const fs::path p = batch_path(index);
  if (!fs::exists(p)) return std::nullopt;
  const h5::File f = h5::File::open(p.string());
  const auto hash = f.string_attribute("/", "pattern_hash");
  if (!hash || *hash != pattern_hash(patterns))
    throw InputError(concat("journal ", p.string(), ": its frames answer other patterns than the planner now asks for ",
                            "(another scene, device or planner option?); resume with the run's own options"));
  const Eigen::MatrixXd dn = f.read_matrix("/frames");
  const Eigen::VectorXd exposure = f.read_vector("/exposure");
  if (dn.rows() != Eigen::Index(patterns.size()))
    throw InputError(concat("journal ", p.string(), ": ", dn.rows(), " frames for ", patterns.size(), " patterns"));
  if (exposure.size() != dn.rows())
    throw InputError(concat("journal ", p.string(), ": ", exposure.size(), " exposures for ", dn.rows(),
                            " frames, expected one per frame"));
  if (!(exposure.array() > 0).all() || !exposure.allFinite())
    throw InputError(concat("journal ", p.string(), ": an exposure is not a finite positive number of seconds"));
  if (!dn.allFinite()) throw InputError(concat("journal ", p.string(), ": a frame holds non-finite values"));
  const auto first = std::uint64_t(f.integer_attribute("/", "first_sequence", 0, INT64_MAX / 2).value_or(0));
  std::vector<Frame> frames;
  // Per-level HDR captures a batch in groups, so each frame's number is kept (older journals: in order).
  const Eigen::VectorXd sequence = f.exists("/sequence") ? f.read_vector("/sequence") : Eigen::VectorXd();
  if (sequence.size() != 0 && (sequence.size() != dn.rows() || !(sequence.array() >= 0).all() || !sequence.allFinite()))
    throw InputError(concat("journal ", p.string(), ": ", sequence.size(), " frame numbers for ", dn.rows(),
                            " frames, expected one non-negative number per frame"));
  for (Eigen::Index i = 0; i < dn.rows(); ++i)
    frames.push_back({dn.row(i).transpose(),
                      sequence.size() ? std::uint64_t(sequence(i)) : first + std::uint64_t(i), exposure(i)});
  return frames;
}

void Journal::append(std::size_t index, const std::vector<Pattern>& patterns, const std::vector<Frame>& frames) const {
  if (frames.size() != patterns.size())
    throw DeviceError(concat("journal: ", frames.size(), " frames for ", patterns.size(), " patterns (a dropped frame?)"));
  Eigen::MatrixXd dn(Eigen::Index(frames.size()), frames.empty() ? 0 : frames.front().dn.size());
  Eigen::VectorXd exposure(dn.rows()), sequence(dn.rows());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].dn.size() != dn.cols())
      throw DeviceError(concat("journal: frame ", i, " of batch ", index, " has ", frames[i].dn.size(), " pixels, frame 0 ",
                               dn.cols()));
    if (i > 0 && frames[i].sequence == frames[i - 1].sequence)
      throw DeviceError(concat("journal: frames ", i - 1, " and ", i, " of batch ", index, " are the same frame (",
                               frames[i].sequence, "): a duplicated frame"));
    dn.row(Eigen::Index(i)) = frames[i].dn.transpose();
    exposure(Eigen::Index(i)) = frames[i].exposure;
    sequence(Eigen::Index(i)) = double(frames[i].sequence);
  }
  h5::write_atomically(batch_path(index).string(), [&](h5::File& f) {
    f.write_matrix("/frames", dn);
    f.write_vector("/exposure", exposure);
    f.write_vector("/sequence", sequence);
    f.set_attribute("/", "pattern_hash", pattern_hash(patterns));
    f.set_attribute("/", "batch", std::int64_t(index));
    f.set_attribute("/", "first_sequence", std::int64_t(frames.empty() ? 0 : sequence.minCoeff()));
  });
}

void PerLevelExposure::validate() const {
  if (!(fill > 0 && fill < 1)) throw InputError(concat("PerLevelExposure::fill = ", fill, ": must be in (0, 1)"));
  if (!(max_scale >= 1) || !std::isfinite(max_scale))
    throw InputError(concat("PerLevelExposure::max_scale = ", max_scale, ": must be a finite number >= 1"));
}

namespace {

/// Throws DeviceError naming the first frame with saturated pixels, if any.
void refuse_saturated(const std::vector<Frame>& frames, const CameraDescription& camera) {
  for (const Frame& f : frames) {
    const Eigen::Index saturated = (f.dn.array() >= camera.max_dn()).count();
    if (saturated > 0)
      throw DeviceError(concat("frame ", f.sequence, " has ", saturated, " saturated pixels (at ", camera.max_dn(),
                               " DN); lower the exposure or merge brackets (HDR)"));
  }
}

bool any_saturated(const std::vector<Frame>& frames, const CameraDescription& camera) {
  for (const Frame& f : frames)
    if ((f.dn.array() >= camera.max_dn()).any()) return true;
  return false;
}

/// Per pattern, the exposure over the base one: the power of two that brings its predicted
/// peak nearest below `fill` of the range, 1 .. max_scale (a frame predicted dark: max_scale).
std::vector<double> exposure_scales(const std::vector<double>& peaks, std::size_t count, const CameraDescription& camera,
                                    double base, const PerLevelExposure& e) {
  std::vector<double> scale(count, 1.0);
  if (peaks.size() != count) return scale;
  const double full = (camera.max_dn() - camera.black_level) / (camera.gain * camera.sensitivity * base);
  for (std::size_t k = 0; k < count; ++k) {
    const double wanted = peaks[k] > 0 ? e.fill * full / peaks[k] : e.max_scale;
    scale[k] = wanted >= 2 ? std::min(std::exp2(std::floor(std::log2(wanted))), e.max_scale) : 1.0;
  }
  return scale;
}

/// Sets the device back to the base exposure when it leaves scope, on errors too: a rig left
/// at a lengthened exposure would mislabel the frames of a run resumed without metering.
class BaseExposure {
 public:
  BaseExposure(Device& device, double base) : device_(device), base_(base) {}
  ~BaseExposure() {
    if (!changed_) return;
    try {
      device_.set_exposure(base_);
    } catch (...) {  // a destructor must not throw; the next set_exposure reports the rig's trouble
    }
  }
  BaseExposure(const BaseExposure&) = delete;
  BaseExposure& operator=(const BaseExposure&) = delete;
  /// Asks for `seconds`; false when the device's exposure is fixed.
  bool set(double seconds) {
    changed_ = true;
    return device_.set_exposure(seconds);
  }

 private:
  Device& device_;
  double base_;
  bool changed_ = false;
};

/// Captures the batch, each frame at its exposure (frames of one exposure together), the
/// base exposure again for a group that saturated; the device is left at the base exposure.
std::vector<Frame> capture_at(Device& device, const std::vector<Pattern>& patterns, const std::vector<double>& scale,
                              double base, bool& fixed, AcquireReport& r) {
  std::vector<double> stops(scale);
  std::sort(stops.begin(), stops.end());
  stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
  if (stops.size() == 1 && stops[0] == 1) return device.capture(patterns);
  std::vector<Frame> frames(patterns.size());
  BaseExposure restore(device, base);
  for (double stop : stops) {
    std::vector<std::size_t> which;
    std::vector<Pattern> group;
    for (std::size_t k = 0; k < patterns.size(); ++k)
      if (scale[k] == stop) {
        which.push_back(k);
        group.push_back(patterns[k]);
      }
    bool longer = stop > 1 && !fixed;
    if (longer && !restore.set(base * stop)) fixed = longer = false;
    std::vector<Frame> got = device.capture(group);
    if (got.size() != group.size())
      throw DeviceError(concat("device returned ", got.size(), " frames for ", group.size(), " patterns"));
    if (longer && any_saturated(got, device.camera())) {
      r.recaptured += group.size();
      restore.set(base);
      got = device.capture(group);
      if (got.size() != group.size())
        throw DeviceError(concat("device returned ", got.size(), " frames for ", group.size(), " patterns"));
      longer = false;
    }
    if (longer) {
      r.lengthened += group.size();
      r.longest_relative_exposure = std::max(r.longest_relative_exposure, stop);
    }
    for (std::size_t i = 0; i < which.size(); ++i) frames[which[i]] = std::move(got[i]);
  }
  return frames;
}

}  // namespace

AcquireReport acquire(Planner& planner, Device& device, const Journal* journal, const ProgressCallback& progress,
                      std::uint64_t frames_before, const PerLevelExposure* exposure) {
  if (exposure) exposure->validate();
  AcquireReport r;
  ProgressReporter bar(progress, "acquire");
  // The planner's noise model holds at the exposure it calibrated at: the device's now.
  const double base = device.camera().exposure;
  bool fixed = false;                  // the device refused an exposure: no longer asked
  std::uint64_t resume_at = frames_before;  // after the last journaled frame
  std::vector<Pattern> patterns;  // kept across batches: the planner may reuse its storage
  while (!planner.done()) {
    planner.next_into(patterns);
    if (patterns.empty()) break;
    std::optional<std::vector<Frame>> frames = journal ? journal->replay(r.batches, patterns) : std::nullopt;
    if (frames) {
      for (const Frame& f : *frames) {
        if (f.dn.size() != device.camera().values())
          throw InputError(concat("journal ", journal->batch_path(r.batches).string(), ": its frames have ", f.dn.size(),
                                  " values, the camera ", device.camera().values(),
                                  " (another camera, view count or channel count?)"));
        resume_at = std::max(resume_at, f.sequence + 1);
        if (f.exposure > base * (1 + 1e-12)) {  // lengthened when it was captured
          ++r.lengthened;
          r.longest_relative_exposure = std::max(r.longest_relative_exposure, f.exposure / base);
        }
      }
      r.replayed += patterns.size();
    } else {
      resume_at = std::max(resume_at, frames_before + r.replayed);
      if (r.captured == 0 && device.frames_captured() < resume_at) device.resume_after(resume_at);
      const std::vector<double> scale =
          exposure && !fixed ? exposure_scales(planner.predicted_peaks(), patterns.size(), device.camera(), base, *exposure)
                             : std::vector<double>(patterns.size(), 1.0);
      frames = capture_at(device, patterns, scale, base, fixed, r);
      if (frames->size() != patterns.size())
        throw DeviceError(concat("device returned ", frames->size(), " frames for ", patterns.size(), " patterns"));
      // A saturated pixel is not a measurement: stop before journaling, so the journal
      // holds only usable frames, and say how to fix the capture.
      refuse_saturated(*frames, device.camera());
      if (journal) journal->append(r.batches, patterns, *frames);
      r.captured += patterns.size();
    }
    std::vector<Eigen::VectorXd> radiance;
    std::vector<double> relative;
    for (const Frame& f : *frames) {
      radiance.push_back(linearize(f, device.camera()));
      relative.push_back(f.exposure / base);
    }
    planner.observe(radiance, relative);
    ++r.batches;
    r.patterns += patterns.size();
    if (!bar.update(r.patterns, concat("level ", planner.stats().level, ", ", patterns.size(), " patterns in the batch, ",
                                       planner.stats().max_blocks_in_parallel, " blocks at most in one")))
      throw Cancelled(journal ? concat("acquisition cancelled; the frames so far are in the journal '",
                                       journal->folder().string(), "': resume from it (AcquisitionOptions::resume)")
                              : std::string("acquisition cancelled; nothing was kept (AcquisitionOptions::journal "
                                            "keeps the frames of an interrupted run)"));
  }
  return r;
}

}  // namespace aptk::acquisition
