#include "transport_common.h"

#include "aptk/acquisition/folder_device.h"
#include "aptk/core.h"
#include "common.h"

namespace aptk::cli {

using detail::concat;
using namespace aptk::acquisition;

DeviceSpec parse_device(const std::string& text) {
  const auto colon = text.find(':');
  DeviceSpec d{text.substr(0, colon), colon == std::string::npos ? "" : text.substr(colon + 1)};
  if ((d.kind != "sim" && d.kind != "dir" && d.kind != "cmd") || d.where.empty())
    throw InputError(concat("--device '", text, "': expected sim:SCENE.h5, dir:FOLDER or cmd:PROGRAM"));
  return d;
}

RigFlags::RigFlags() {
  camera.bit_depth = 16;
  camera.sensitivity = 20000;
}

std::string RigFlags::key() const {
  return concat(" camera ", camera.bit_depth, "/", camera.sensitivity, "/", camera.exposure, " black ",
                projector.black_level);
}

void add_rig_flags(CLI::App* d, RigFlags& a) {
  d->add_option("--timeout", a.timeout, "Seconds to wait for each frame (dir:)")->capture_default_str();
  d->add_option("--exchange", a.exchange, "Folder of the pattern and frame files (cmd:; default OUTPUT.exchange)");
  d->add_option("--journal", a.journal, "Folder journaling every batch of frames (for --resume)");
  d->add_flag("--resume", a.resume, "Continue the run journaled in --journal");
  d->add_option("--black-dn", a.camera.black_level, "Camera black level (DN)")->capture_default_str();
  d->add_option("--gain", a.camera.gain, "Camera DN per photo-electron")->capture_default_str();
  d->add_option("--sensitivity", a.camera.sensitivity, "Photo-electrons per unit of light per second")->capture_default_str();
  d->add_option("--bit-depth", a.camera.bit_depth, "Camera bits")->capture_default_str();
  d->add_option("--exposure-time", a.camera.exposure, "Camera exposure (s)")->capture_default_str();
  d->add_option("--black-level", a.projector.black_level, "Projector black level (fraction of white)")->capture_default_str();
  d->add_option("--read-noise", a.sensor.read_noise, "sim: read noise (electrons)")->capture_default_str();
  d->add_option("--seed", a.sensor.seed, "sim: noise seed")->capture_default_str();
  d->add_option("--picture-exposure", a.picture_exposure, "Scale of the primal picture")->capture_default_str();
  d->add_flag("--no-pictures", a.no_pictures, "Do not write PNG pictures");
}

std::unique_ptr<Device> exchange_device(const DeviceSpec& spec, const RigFlags& a, const std::string& output,
                                        bool coaxial, std::string& run_id) {
  APTK_CHECK(spec.kind == "dir" || spec.kind == "cmd", "an exchange device");
  const std::string folder = spec.kind == "dir" ? spec.where : (a.exchange.empty() ? output + ".exchange" : a.exchange);
  run_id = spec.kind == "dir" ? "folder " + spec.where : "command " + spec.where + " in " + folder;
  return std::make_unique<FolderDevice>(folder, a.projector, a.camera, a.timeout, spec.kind == "cmd" ? spec.where : "",
                                        coaxial);
}

std::optional<Journal> open_journal(const RigFlags& a, const std::string& run) {
  if (a.journal.empty()) {
    if (a.resume) throw InputError("--resume needs --journal DIR (the folder of the interrupted run)");
    return std::nullopt;
  }
  return Journal(a.journal, a.resume, run);
}

std::pair<int, int> parse_size(const std::string& text, const std::string& flag) {
  const auto x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument(text);
    std::size_t u1 = 0, u2 = 0;
    const int w = std::stoi(text.substr(0, x), &u1), h = std::stoi(text.substr(x + 1), &u2);
    if (u1 != x || u2 != text.size() - x - 1) throw std::invalid_argument(text);
    return {w, h};
  } catch (const std::exception&) {
    throw InputError(flag + " '" + text + "': expected WIDTHxHEIGHT, e.g. 64x48");
  }
}

void write_transport_file(const std::string& path, const TransportFile& t, const std::vector<std::string>& inputs,
                          const nlohmann::json& attributes, const PlannerStats* stats) {
  AtomicOutput out(path);
  h5::File f = h5::File::create(out.temporary_string());
  write_transport(f, t);
  for (const auto& [k, v] : attributes.items()) {
    if (v.is_string()) f.set_attribute("/", k, v.get<std::string>());
    else if (v.is_number_integer()) f.set_attribute("/", k, std::int64_t(v.get<long long>()));
    else if (v.is_number()) f.set_attribute("/", k, v.get<double>());
  }
  if (stats) {
    auto ints = [](const std::vector<std::size_t>& v) { return std::vector<std::int64_t>(v.begin(), v.end()); };
    f.set_attribute("/", "patterns_per_level", ints(stats->patterns_per_level));
    f.set_attribute("/", "blocks_per_level", ints(stats->blocks_per_level));
    f.set_attribute("/", "max_blocks_in_parallel", std::int64_t(stats->max_blocks_in_parallel));
    f.set_attribute("/", "recorded_energy", stats->recorded_energy);
  }
  write_provenance(f, "/", make_provenance(command_line(), inputs));
  f.close();
  out.commit();
}

Image gray_image(const Eigen::VectorXd& v, int w, int h, double exposure) {
  Image img(w, h, 3);
  for (Eigen::Index i = 0; i < v.size(); ++i)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(i) * 3 + std::size_t(c)] = float(std::max(0.0, v(i)) * exposure);
  return img;
}

Image enlarged(const Image& img) { return upscale(img, std::max(1, 256 / std::max(1, img.width))); }

Eigen::VectorXd read_plane(const std::string& path, int w, int h, const std::string& flag) {
  const Image img = read_image(path);
  if (img.width != w || img.height != h)
    throw InputError(concat(flag, " '", path, "' is ", img.width, " x ", img.height, ", expected ", w, " x ", h));
  return channel_mean(img);
}

}  // namespace aptk::cli
