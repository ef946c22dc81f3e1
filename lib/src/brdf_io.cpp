#include "aptk/core/brdf_io.h"

#include <filesystem>
#include <sstream>

#include "aptk/core/brdf_model.h"
#include "aptk/core/brdf_table.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/neural_brdf.h"

namespace aptk {

using detail::concat;

namespace {
BrdfPtr from_params_dataset(const h5::File& f, const std::string& dataset) {
  const auto model = f.string_attribute(dataset, "model");
  if (!model)
    throw InputError(concat(f.where(dataset), ": has no 'model' attribute naming the BRDF model of its parameters"));
  const Eigen::VectorXd p = f.read_vector(dataset);
  return std::make_shared<AnalyticBrdf>(BrdfModel::parse(*model), std::vector<double>(p.data(), p.data() + p.size()));
}
}  // namespace

BrdfPtr load_brdf(const std::string& spec) {
  if (const auto eq = spec.find('='); eq != std::string::npos) {
    const BrdfModel model = BrdfModel::parse(spec.substr(0, eq));
    std::vector<double> values;
    std::stringstream ss(spec.substr(eq + 1));
    std::string item;
    while (std::getline(ss, item, ',')) {
      try {
        std::size_t used = 0;
        values.push_back(std::stod(item, &used));
        if (used != item.size()) throw std::invalid_argument(item);
      } catch (const std::exception&) {
        throw InputError(concat("BRDF '", spec, "': '", item, "' is not a number"));
      }
    }
    return std::make_shared<AnalyticBrdf>(model, values);
  }
  auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (!std::filesystem::exists(file))
    throw InputError(concat("BRDF '", spec, "': no such file, and not of the form MODEL=p1,p2,... "
                            "(e.g. lambertian+ward=0.5,0.5,0.5,0.1,0.1,0.1,0.2)"));
  const std::string ext = std::filesystem::path(file).extension().string();
  if (ext == ".binary") return std::make_shared<BrdfTable>(read_merl(file));
  if (ext == ".json") {
    // parse_dataset_spec names an HDF5 path; a material is the name without the leading '/'.
    if (!dataset.empty()) return read_neural_brdf(file, dataset.substr(dataset.front() == '/' ? 1 : 0));
    const auto all = read_neural_brdfs(file);
    if (all.size() == 1) return all.front().brdf;
    throw InputError(concat("BRDF '", spec, "': the file holds ", all.size(), " neural BRDFs; name one as ", file,
                            ":MATERIAL (e.g. ", file, ":", all.front().material, ")"));
  }
  const h5::File f = h5::File::open(file);
  if (!dataset.empty()) return from_params_dataset(f, dataset);
  if (f.is_dataset("/brdf")) return std::make_shared<BrdfTable>(read_brdf_table(file));
  if (f.is_dataset("/params")) return from_params_dataset(f, "/params");
  throw InputError(concat("BRDF file '", file, "' holds neither /brdf (a table) nor /params (a fit); name a parameter ",
                          "dataset as FILE.h5:/dataset"));
}

}  // namespace aptk
