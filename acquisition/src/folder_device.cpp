#include "aptk/acquisition/folder_device.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "aptk/core/error.h"
#include "aptk/acquisition/patterns.h"
#include "aptk/core/image.h"

namespace aptk::acquisition {

using detail::concat;
namespace fs = std::filesystem;

namespace {

std::string numbered(const char* stem, std::uint64_t n, const char* ext, int view = -1) {
  char buf[80];
  if (view < 0) std::snprintf(buf, sizeof buf, "%s-%06llu%s", stem, static_cast<unsigned long long>(n), ext);
  else std::snprintf(buf, sizeof buf, "%s-%06llu-v%d%s", stem, static_cast<unsigned long long>(n), view, ext);
  return buf;
}

/// Single-quoted for /bin/sh.
std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

FolderDevice::FolderDevice(fs::path folder, ProjectorDescription projector, CameraDescription camera,
                           double timeout_seconds, std::string command, bool coaxial)
    : folder_(std::move(folder)), projector_(projector), camera_(camera), timeout_(timeout_seconds),
      command_(std::move(command)), coaxial_(coaxial) {
  projector_.validate();
  camera_.validate();
  if (coaxial_ && (projector_.width != camera_.width || projector_.height != camera_.height ||
                   projector_.views != camera_.views))
    throw InputError(concat("folder device: a coaxial rig pairs equal views; the projectors are ", projector_.views,
                            " x ", projector_.width, " x ", projector_.height, ", the cameras ", camera_.views, " x ",
                            camera_.width, " x ", camera_.height));
  if (!(timeout_ > 0)) throw InputError(concat("folder device: timeout ", timeout_, " s, must be > 0"));
  std::error_code ec;
  fs::create_directories(folder_ / "patterns", ec);
  fs::create_directories(folder_ / "frames", ec);
  if (!fs::is_directory(folder_ / "patterns") || !fs::is_directory(folder_ / "frames"))
    throw IoError(concat("folder device: cannot create '", (folder_ / "patterns").string(), "' and 'frames' beside it"));
}

Eigen::VectorXd FolderDevice::read_view(const fs::path& p, const std::string& ext) const {
  int depth = 0;
  const Image img = ext == ".png" ? read_png(p.string(), &depth) : read_image(p.string());
  if (img.width != camera_.width || img.height != camera_.height)
    throw DeviceError(concat("frame ", p.string(), " is ", img.width, " x ", img.height, ", the camera ", camera_.width,
                             " x ", camera_.height));
  if (ext == ".png" && depth != 16 && camera_.bit_depth > 8)
    throw DeviceError(concat("frame ", p.string(), " has ", depth, " bits, a ", camera_.bit_depth,
                             "-bit camera needs 16-bit PNG (or .pfm/.exr)"));
  const double scale = ext == ".png" ? double((1u << depth) - 1) : 1.0;
  Eigen::VectorXd dn = scale * channel_mean(img);
  if (!dn.allFinite()) throw DeviceError(concat("frame ", p.string(), " holds non-finite values"));
  return dn;
}

std::vector<fs::path> FolderDevice::frame_files(std::uint64_t sequence) const {
  std::vector<fs::path> found;
  for (int v = 0; v < camera_.views; ++v)
    for (const char* ext : {".png", ".pfm", ".exr"}) {
      const fs::path p = folder_ / "frames" / numbered("frame", sequence, ext, camera_.views > 1 ? v : -1);
      if (fs::exists(p)) {
        found.push_back(p);
        break;
      }
    }
  return found;
}

Frame FolderDevice::read_frame(std::uint64_t sequence) const {
  const std::vector<fs::path> files = frame_files(sequence);
  if (files.size() != std::size_t(camera_.views))
    throw DeviceError(concat("frame ", numbered("frame", sequence, ""), camera_.views > 1 ? "-vK" : "", " is missing from '",
                             (folder_ / "frames").string(), "' (", files.size(), " of ", camera_.views, " views)"));
  Frame f;
  f.sequence = sequence;
  f.exposure = camera_.exposure;
  f.dn.resize(camera_.pixels());
  for (int v = 0; v < camera_.views; ++v)
    f.dn.segment(v * camera_.view_pixels(), camera_.view_pixels()) =
        read_view(files[std::size_t(v)], files[std::size_t(v)].extension().string());
  return f;
}

std::vector<Frame> FolderDevice::capture(const std::vector<Pattern>& patterns) {
  for (std::size_t i = 0; i < patterns.size(); ++i) validate_pattern(patterns[i], projector_, i);
  const std::uint64_t first = next_;
  {
    std::ofstream index(folder_ / "patterns" / "index.txt", std::ios::app);
    for (std::size_t i = 0; i < patterns.size(); ++i) {
      index << numbered("", first + i, "").substr(1);
      for (int v = 0; v < projector_.views; ++v) {
        const std::string name = numbered("pattern", first + i, ".png", projector_.views > 1 ? v : -1);
        write_pattern_png((folder_ / "patterns" / name).string(), patterns[i], projector_, v);
        index << " " << name;
      }
      index << "\n";
    }
    if (!index) throw IoError(concat("folder device: cannot append to ", (folder_ / "patterns" / "index.txt").string()));
  }
  if (!command_.empty()) {
    const std::string cmd = command_ + " " + quoted((folder_ / "patterns").string()) + " " +
                            quoted((folder_ / "frames").string()) + " " + std::to_string(first) + " " +
                            std::to_string(patterns.size());
    const int rc = std::system(cmd.c_str());
    if (rc != 0) throw DeviceError(concat("capture command failed (exit status ", rc, "): ", cmd));
  }
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < patterns.size(); ++i) {
    const std::uint64_t seq = first + i;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(command_.empty() ? timeout_ : 0.0);
    while (true) {
      if (frame_files(seq).size() == std::size_t(camera_.views)) break;
      if (std::chrono::steady_clock::now() >= deadline)
        throw DeviceError(concat("no frame ", numbered("frame", seq, ".png|.pfm|.exr"), " in '",
                                 (folder_ / "frames").string(), "' after ", command_.empty() ? timeout_ : 0.0,
                                 " s (the capture timed out)"));
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    frames.push_back(read_frame(seq));
  }
  next_ = first + patterns.size();
  return frames;
}

}  // namespace aptk::acquisition
