#include "transport_common.h"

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
