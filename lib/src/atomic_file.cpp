#include "aptk/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>

#include "aptk/core/error.h"

namespace aptk {
namespace fs = std::filesystem;

void check_writable_output(const fs::path& path) {
  std::error_code ec;
  if (path.empty()) throw InputError("output path is empty");
  if (fs::is_directory(path, ec))
    throw InputError(detail::concat("output '", path.string(), "' is a directory, expected a file name"));
  fs::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw InputError(detail::concat("cannot write output '", path.string(), "': folder '", dir.string(),
                                    "' does not exist"));
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError(detail::concat("cannot write output '", path.string(), "': folder '", dir.string(),
                                    "' is not writable"));
  if (fs::exists(path, ec) && ::access(path.c_str(), W_OK) != 0)
    throw InputError(detail::concat("cannot write output '", path.string(), "': the file exists and is read-only"));
}

namespace {

/// The file a spec names ("file.h5:/dataset" -> "file.h5"; a plain path as it is).
fs::path file_of(const std::string& spec) {
  std::error_code ec;
  if (fs::exists(spec, ec)) return spec;
  for (std::size_t pos = spec.rfind(':'); pos != std::string::npos && pos > 0; pos = spec.rfind(':', pos - 1))
    if (fs::exists(spec.substr(0, pos), ec)) return spec.substr(0, pos);
  return spec;
}

}  // namespace

void check_writable_output(const fs::path& path, const std::vector<std::string>& inputs) {
  check_writable_output(path);
  std::error_code ec;
  if (!fs::exists(path, ec)) return;  // a new file cannot be an input
  for (const std::string& input : inputs) {
    const fs::path in = file_of(input);
    if (fs::equivalent(path, in, ec))
      throw InputError(detail::concat("output '", path.string(), "' is the input '", in.string(),
                                      "': choose another output name (an input is never overwritten)"));
  }
}

OutputSet::OutputSet(std::vector<std::string> inputs) : inputs_(std::move(inputs)) {}

std::string OutputSet::add(const fs::path& path) {
  check_writable_output(path, inputs_);
  std::error_code ec;
  for (const auto& o : outputs_)
    if (o->destination() == path || (fs::exists(path, ec) && fs::equivalent(o->destination(), path, ec)))
      throw InputError(detail::concat("output '", path.string(), "' is written twice by this command"));
  outputs_.push_back(std::make_unique<AtomicOutput>(path));
  return outputs_.back()->temporary_string();
}

void OutputSet::commit() {
  for (std::size_t i = outputs_.size(); i-- > 1;) outputs_[i]->commit();  // siblings first, the main file last
  if (!outputs_.empty()) outputs_.front()->commit();
}

std::vector<std::string> OutputSet::paths() const {
  std::vector<std::string> p;
  for (const auto& o : outputs_) p.push_back(o->destination().string());
  return p;
}

namespace {

/// Live temporaries and their destinations, so messages name the file the user asked for
/// and a library writer handed a temporary does not make a temporary of it.
struct Temporaries {
  std::mutex mutex;
  std::map<fs::path, fs::path> destination;
};
Temporaries& temporaries() {
  static Temporaries t;
  return t;
}

}  // namespace

std::string AtomicOutput::name_for_messages(const fs::path& path) {
  Temporaries& t = temporaries();
  const std::lock_guard lock(t.mutex);
  fs::path p = path;
  for (auto it = t.destination.find(p); it != t.destination.end(); it = t.destination.find(p)) p = it->second;
  return p.string();
}

AtomicOutput::AtomicOutput(fs::path destination) : destination_(std::move(destination)) {
  check_writable_output(destination_);
  Temporaries& t = temporaries();
  const std::lock_guard lock(t.mutex);
  if (t.destination.count(destination_)) {
    nested_ = true;
    temporary_ = destination_;
    return;
  }
  static std::atomic<unsigned> counter{0};
  // ".name.tmp-PID-N.ext": hidden, unique, and with the destination's extension, which
  // writers that choose the format by it (PNG, PFM, EXR) see on the temporary too.
  const std::string name = "." + destination_.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                           std::to_string(counter++) + destination_.extension().string();
  temporary_ = destination_.parent_path() / name;
  t.destination[temporary_] = destination_;
}

AtomicOutput::~AtomicOutput() {
  if (nested_) return;  // the outer output owns the file
  {
    Temporaries& t = temporaries();
    const std::lock_guard lock(t.mutex);
    t.destination.erase(temporary_);
  }
  if (!committed_) {
    std::error_code ec;
    fs::remove(temporary_, ec);
  }
}

void AtomicOutput::commit() {
  if (nested_) {
    committed_ = true;
    return;
  }
  std::error_code ec;
  fs::rename(temporary_, destination_, ec);
  if (ec)
    throw IoError(detail::concat("cannot move finished output into place at '", destination_.string(),
                                 "': ", ec.message()));
  committed_ = true;
}

void write_file_atomically(const fs::path& path, const std::function<void(std::ostream&)>& body) {
  AtomicOutput out(path);
  std::ofstream f(out.temporary(), std::ios::binary);
  if (!f) throw IoError(detail::concat("cannot write '", path.string(), "': ", std::strerror(errno)));
  body(f);
  errno = 0;
  f.close();
  if (f.fail())
    throw IoError(detail::concat("cannot write '", path.string(), "': ", errno ? std::strerror(errno) : "write failed"));
  out.commit();
}

}  // namespace aptk
