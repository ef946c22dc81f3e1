#include "aptk/acquisition/journal.h"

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
  fs::create_directories(folder_, ec);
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
  for (Eigen::Index i = 0; i < dn.rows(); ++i) frames.push_back({dn.row(i).transpose(), first + std::uint64_t(i), exposure(i)});
  return frames;
}

void Journal::append(std::size_t index, const std::vector<Pattern>& patterns, const std::vector<Frame>& frames) const {
  if (frames.size() != patterns.size())
    throw DeviceError(concat("journal: ", frames.size(), " frames for ", patterns.size(), " patterns (a dropped frame?)"));
  Eigen::MatrixXd dn(Eigen::Index(frames.size()), frames.empty() ? 0 : frames.front().dn.size());
  Eigen::VectorXd exposure(dn.rows());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].dn.size() != dn.cols())
      throw DeviceError(concat("journal: frame ", i, " of batch ", index, " has ", frames[i].dn.size(), " pixels, frame 0 ",
                               dn.cols()));
    if (i > 0 && frames[i].sequence == frames[i - 1].sequence)
      throw DeviceError(concat("journal: frames ", i - 1, " and ", i, " of batch ", index, " are the same frame (",
                               frames[i].sequence, "): a duplicated frame"));
    dn.row(Eigen::Index(i)) = frames[i].dn.transpose();
    exposure(Eigen::Index(i)) = frames[i].exposure;
  }
  h5::write_atomically(batch_path(index).string(), [&](h5::File& f) {
    f.write_matrix("/frames", dn);
    f.write_vector("/exposure", exposure);
    f.set_attribute("/", "pattern_hash", pattern_hash(patterns));
    f.set_attribute("/", "batch", std::int64_t(index));
    f.set_attribute("/", "first_sequence", std::int64_t(frames.empty() ? 0 : frames.front().sequence));
  });
}

AcquireReport acquire(Planner& planner, Device& device, const Journal* journal, const ProgressCallback& progress,
                      std::uint64_t frames_before) {
  AcquireReport r;
  ProgressReporter bar(progress, "acquire");
  std::vector<Pattern> patterns;  // kept across batches: the planner may reuse its storage
  while (!planner.done()) {
    planner.next_into(patterns);
    if (patterns.empty()) break;
    std::optional<std::vector<Frame>> frames = journal ? journal->replay(r.batches, patterns) : std::nullopt;
    if (frames) {
      for (const Frame& f : *frames)
        if (f.dn.size() != device.camera().pixels())
          throw InputError(concat("journal ", journal->batch_path(r.batches).string(), ": its frames have ", f.dn.size(),
                                  " pixels, the camera ", device.camera().pixels(), " (another camera or view count?)"));
      r.replayed += patterns.size();
    } else {
      if (r.captured == 0 && device.frames_captured() < frames_before + r.replayed)
        device.resume_after(frames_before + r.replayed);
      frames = device.capture(patterns);
      if (frames->size() != patterns.size())
        throw DeviceError(concat("device returned ", frames->size(), " frames for ", patterns.size(), " patterns"));
      // A saturated pixel is not a measurement: stop before journaling, so the journal
      // holds only usable frames, and say how to fix the capture.
      for (std::size_t k = 0; k < frames->size(); ++k) {
        const Eigen::VectorXd& dn = (*frames)[k].dn;
        const Eigen::Index saturated = (dn.array() >= device.camera().max_dn()).count();
        if (saturated > 0)
          throw DeviceError(concat("frame ", (*frames)[k].sequence, " has ", saturated, " saturated pixels (at ",
                                   device.camera().max_dn(), " DN); lower the exposure or merge brackets (HDR)"));
      }
      if (journal) journal->append(r.batches, patterns, *frames);
      r.captured += patterns.size();
    }
    std::vector<Eigen::VectorXd> radiance;
    for (const Frame& f : *frames) radiance.push_back(linearize(f, device.camera()));
    planner.observe(radiance);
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
