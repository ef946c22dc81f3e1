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

std::string numbered(const char* stem, std::uint64_t n, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s-%06llu%s", stem, static_cast<unsigned long long>(n), ext);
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
                           double timeout_seconds, std::string command)
    : folder_(std::move(folder)), projector_(projector), camera_(camera), timeout_(timeout_seconds),
      command_(std::move(command)) {
  projector_.validate();
  camera_.validate();
  if (!(timeout_ > 0)) throw InputError(concat("folder device: timeout ", timeout_, " s, must be > 0"));
  std::error_code ec;
  fs::create_directories(folder_ / "patterns", ec);
  fs::create_directories(folder_ / "frames", ec);
  if (!fs::is_directory(folder_ / "patterns") || !fs::is_directory(folder_ / "frames"))
    throw IoError(concat("folder device: cannot create '", (folder_ / "patterns").string(), "' and 'frames' beside it"));
}

Frame FolderDevice::read_frame(std::uint64_t sequence) const {
  for (const char* ext : {".png", ".pfm", ".exr"}) {
    const fs::path p = folder_ / "frames" / numbered("frame", sequence, ext);
    if (!fs::exists(p)) continue;
    int depth = 0;
    const Image img = std::string(ext) == ".png" ? read_png(p.string(), &depth) : read_image(p.string());
    if (img.width != camera_.width || img.height != camera_.height)
      throw DeviceError(concat("frame ", p.string(), " is ", img.width, " x ", img.height, ", the camera ", camera_.width,
                               " x ", camera_.height));
    if (std::string(ext) == ".png" && depth != 16 && camera_.bit_depth > 8)
      throw DeviceError(concat("frame ", p.string(), " has ", depth, " bits, a ", camera_.bit_depth,
                               "-bit camera needs 16-bit PNG (or .pfm/.exr)"));
    Frame f;
    f.sequence = sequence;
    f.exposure = camera_.exposure;
    const double scale = std::string(ext) == ".png" ? double((1u << depth) - 1) : 1.0;
    f.dn = scale * channel_mean(img);
    if (!f.dn.allFinite()) throw DeviceError(concat("frame ", p.string(), " holds non-finite values"));
    return f;
  }
  throw DeviceError(concat("frame ", numbered("frame", sequence, ""), " is missing from '", (folder_ / "frames").string(),
                           "'"));
}

std::vector<Frame> FolderDevice::capture(const std::vector<Pattern>& patterns) {
  for (std::size_t i = 0; i < patterns.size(); ++i) validate_pattern(patterns[i], projector_, i);
  const std::uint64_t first = next_;
  {
    std::ofstream index(folder_ / "patterns" / "index.txt", std::ios::app);
    for (std::size_t i = 0; i < patterns.size(); ++i) {
      const std::string name = numbered("pattern", first + i, ".png");
      write_pattern_png((folder_ / "patterns" / name).string(), patterns[i], projector_);
      index << numbered("", first + i, "").substr(1) << " " << name << "\n";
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
      bool present = false;
      for (const char* ext : {".png", ".pfm", ".exr"}) present |= fs::exists(folder_ / "frames" / numbered("frame", seq, ext));
      if (present) break;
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
