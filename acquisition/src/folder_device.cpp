#include "aptk/acquisition/folder_device.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <thread>

#include "aptk/core/atomic_file.h"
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

/// Ends a process group: SIGTERM, and SIGKILL if it has not gone within a second.
void end_group(pid_t pid) {
  ::kill(-pid, SIGTERM);
  for (int i = 0; i < 50; ++i) {
    if (::waitpid(pid, nullptr, WNOHANG) == pid) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(-pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
}

/// Runs `cmd` with /bin/sh in a process group of its own, waiting at most `timeout` seconds
/// and asking `keep_going` as it waits; a timeout or a cancel ends the whole group.
void run_capture_command(const std::string& cmd, double timeout, const std::function<bool()>& keep_going) {
  const pid_t pid = ::fork();
  if (pid < 0) throw DeviceError(concat("cannot start the capture command (", std::strerror(errno), "): ", cmd));
  if (pid == 0) {
    ::setpgid(0, 0);
    // exec: the program replaces the shell, so its own exit status or signal reaches us.
    const std::string line = "exec " + cmd;
    ::execl("/bin/sh", "sh", "-c", line.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::setpgid(pid, pid);  // also here: whichever runs first
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
  int status = 0;
  while (true) {
    const pid_t done = ::waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (done < 0 && errno != EINTR) throw DeviceError(concat("lost the capture command (", std::strerror(errno), "): ", cmd));
    if (keep_going && !keep_going()) {
      end_group(pid);
      throw Cancelled("the capture was interrupted; the capture command's processes were ended");
    }
    if (std::chrono::steady_clock::now() >= deadline) {
      end_group(pid);
      throw DeviceError(concat("the capture command did not finish within ", timeout,
                               " s (AcquisitionOptions::timeout_seconds per frame of the batch); its processes were "
                               "ended: ", cmd));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (WIFSIGNALED(status))
    throw DeviceError(concat("the capture command was killed by signal ", WTERMSIG(status), " (", strsignal(WTERMSIG(status)),
                             "): ", cmd));
  if (WIFEXITED(status) && (WEXITSTATUS(status) == 126 || WEXITSTATUS(status) == 127))
    throw DeviceError(concat("the capture command could not be run (exit status ", WEXITSTATUS(status),
                             WEXITSTATUS(status) == 127 ? ": not found" : ": not executable", "): ", cmd));
  if (WIFEXITED(status) && WEXITSTATUS(status) > 128 && WEXITSTATUS(status) < 128 + NSIG)  // a shell's child killed
    throw DeviceError(concat("the capture command failed with exit status ", WEXITSTATUS(status), " (a process it ran was "
                             "killed by signal ", WEXITSTATUS(status) - 128, ", ", strsignal(WEXITSTATUS(status) - 128),
                             "): ", cmd));
  if (WIFEXITED(status) && WEXITSTATUS(status) != 0)
    throw DeviceError(concat("the capture command failed with exit status ", WEXITSTATUS(status), ": ", cmd));
}

/// Whether the program a command line starts (its first word) can be run: a path that is an
/// executable file, or a name found on PATH.
bool runnable(const std::string& command) {
  const std::string program = command.substr(0, command.find_first_of(" \t"));
  if (program.empty()) return false;
  if (program.find('/') != std::string::npos) return ::access(program.c_str(), X_OK) == 0 && !fs::is_directory(program);
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (std::size_t start = 0; start <= dirs.size();) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(end > start ? dirs.substr(start, end - start) : ".") / program;
    if (::access(candidate.c_str(), X_OK) == 0 && !fs::is_directory(candidate)) return true;
    start = end + 1;
  }
  return false;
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
  if (!command_.empty() && !runnable(command_))
    throw InputError(concat("capture command '", command_, "' is not an executable file or a program on PATH"));
  std::error_code ec;
  // dir: the rig's capture software shares an existing folder; a command's exchange folder is ours.
  if (command_.empty() && !fs::is_directory(folder_, ec))
    throw InputError(concat("rig folder '", folder_.string(), "' does not exist: the rig's capture software shares it "
                            "(create it, or check the path)"));
  fs::create_directories(folder_ / "patterns", ec);
  fs::create_directories(folder_ / "frames", ec);
  if (!fs::is_directory(folder_ / "patterns") || !fs::is_directory(folder_ / "frames"))
    throw IoError(concat("folder device: cannot create '", (folder_ / "patterns").string(), "' and 'frames' beside it"));
}

Eigen::VectorXd FolderDevice::read_view(const fs::path& p, const std::string& ext) const {
  int depth = 0;
  Image img;
  try {
    img = ext == ".png" ? read_png(p.string(), &depth) : read_image(p.string());
  } catch (const Error& e) {  // a corrupt or cut-off frame is the rig's failure
    throw DeviceError(concat("frame ", p.string(), " cannot be read: ", e.what()));
  }
  if (img.width != camera_.width || img.height != camera_.height)
    throw DeviceError(concat("frame ", p.string(), " is ", img.width, " x ", img.height, ", the camera ", camera_.width,
                             " x ", camera_.height));
  if (ext == ".png" && depth != 16 && camera_.bit_depth > 8)
    throw DeviceError(concat("frame ", p.string(), " has ", depth, " bits, a ", camera_.bit_depth,
                             "-bit camera needs 16-bit PNG (or .pfm/.exr)"));
  const double scale = ext == ".png" ? double((1u << depth) - 1) : 1.0;
  // A monochrome camera averages a colour frame; a colour camera needs one.
  if (camera_.channels > 1 && img.channels < 3)
    throw DeviceError(concat("frame ", p.string(), " has ", img.channels, " channel", img.channels == 1 ? "" : "s",
                             ", the camera ", camera_.channels, " (RGB frames expected)"));
  const Eigen::Index n = camera_.view_pixels();
  Eigen::VectorXd dn(n * camera_.channels);
  if (camera_.channels == 1) {
    dn = scale * channel_mean(img);
  } else {
    for (int k = 0; k < camera_.channels; ++k)
      for (Eigen::Index i = 0; i < n; ++i) dn(k * n + i) = scale * img.pixels[std::size_t(i * img.channels + k)];
  }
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
  // The rig may say what it used (a camera's nearest exposure step).
  const fs::path reported = folder_ / "frames" / numbered("frame", sequence, ".exposure");
  if (fs::exists(reported)) {
    std::ifstream in(reported);
    double seconds = 0;
    if (!(in >> seconds) || !(seconds > 0) || !std::isfinite(seconds))
      throw DeviceError(concat("frame exposure ", reported.string(), " does not hold a finite number of seconds > 0"));
    f.exposure = seconds;
  }
  f.dn.resize(camera_.values());
  const Eigen::Index n = camera_.view_pixels();
  for (int v = 0; v < camera_.views; ++v) {
    const Eigen::VectorXd view = read_view(files[std::size_t(v)], files[std::size_t(v)].extension().string());
    for (int k = 0; k < camera_.channels; ++k) f.dn.segment(k * camera_.pixels() + v * n, n) = view.segment(k * n, n);
  }
  return f;
}

std::vector<Frame> FolderDevice::capture(const std::vector<Pattern>& patterns) {
  for (std::size_t i = 0; i < patterns.size(); ++i) validate_pattern(patterns[i], projector_, i);
  const std::uint64_t first = next_;
  {
    std::ofstream index(folder_ / "patterns" / "index.txt", std::ios::app);
    for (std::size_t i = 0; i < patterns.size(); ++i) {
      index << numbered("", first + i, "").substr(1);
      // The request first: when the pattern appears, its exposure is there.
      if (exposure_requested_)
        write_file_atomically(folder_ / "patterns" / numbered("pattern", first + i, ".exposure"),
                              [&](std::ostream& out) { out << std::setprecision(17) << camera_.exposure << "\n"; });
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
    run_capture_command(cmd, timeout_ * double(patterns.size()), keep_going_);
  }
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < patterns.size(); ++i) {
    const std::uint64_t seq = first + i;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(command_.empty() ? timeout_ : 0.0);
    while (true) {
      if (frame_files(seq).size() == std::size_t(camera_.views)) break;
      if (!command_.empty())
        throw DeviceError(concat("the capture command exited successfully but wrote no ",
                                 numbered("frame", seq, ".png|.pfm|.exr"), " in '", (folder_ / "frames").string(), "'"));
      if (std::chrono::steady_clock::now() >= deadline)
        throw DeviceError(concat("no frame ", numbered("frame", seq, ".png|.pfm|.exr"), " in '",
                                 (folder_ / "frames").string(), "' after ", timeout_,
                                 " s (the capture timed out; AcquisitionOptions::timeout_seconds)"));
      if (keep_going_ && !keep_going_()) throw Cancelled("the capture was interrupted while waiting for frames");
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    frames.push_back(read_frame(seq));
  }
  next_ = first + patterns.size();
  return frames;
}

bool FolderDevice::set_exposure(double seconds) {
  if (!(seconds > 0) || !std::isfinite(seconds))
    throw InputError(concat("folder device: exposure ", seconds, " s, expected a finite number > 0"));
  camera_.exposure = seconds;
  exposure_requested_ = true;
  return true;
}

}  // namespace aptk::acquisition
