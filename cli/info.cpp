// aptk info: what an HDF5 file holds.
#include <iostream>

#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct InfoArgs {
  std::string file;
  CommonFlags common;
};

void run_info(const InfoArgs& a) {
  const h5::File f = h5::File::open(a.file);
  const auto objects = f.list();
  const auto root = f.info("/");
  if (a.common.json) {
    nlohmann::json j;
    j["file"] = a.file;
    auto attrs = [](const std::vector<h5::AttributeInfo>& v) {
      nlohmann::json o = nlohmann::json::object();
      for (const auto& at : v) o[at.name] = at.value;
      return o;
    };
    j["attributes"] = attrs(root.attributes);
    j["objects"] = nlohmann::json::array();
    for (const auto& o : objects) {
      nlohmann::json e = {{"path", o.path}, {"kind", o.is_group ? "group" : "dataset"}, {"attributes", attrs(o.attributes)}};
      if (!o.is_group) {
        e["shape"] = o.shape;
        e["type"] = o.type;
        e["chunked"] = o.chunked;
        e["filters"] = o.filters;
      }
      j["objects"].push_back(e);
    }
    print_json(j);
    return;
  }
  std::cout << a.file << "\n";
  for (const auto& at : root.attributes) std::cout << "  @" << at.name << " = " << at.value << "\n";
  for (const auto& o : objects) {
    if (o.is_group) {
      std::cout << o.path << "/  (group)\n";
    } else {
      std::cout << o.path << "  " << shape_to_string(o.shape) << " " << o.type;
      if (o.chunked) std::cout << "  chunked";
      if (!o.filters.empty()) std::cout << " " << o.filters;
      std::cout << "\n";
    }
    for (const auto& at : o.attributes) std::cout << "    @" << at.name << " = " << at.value << "\n";
  }
}
}  // namespace

void add_info_command(CLI::App& app) {
  auto args = std::make_shared<InfoArgs>();
  CLI::App* c = app.add_subcommand("info", "List the datasets, shapes, types and attributes of an HDF5 file");
  c->add_option("file", args->file, "FILE.h5")->required();
  add_common_flags(c, args->common, false);
  c->callback([args] { run_info(*args); });
}

}  // namespace aptk::cli
