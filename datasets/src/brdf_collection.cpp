#include "aptk/datasets/brdf_collection.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "aptk/core/brdf_io.h"
#include "aptk/core/brdf_table.h"
#include "aptk/core/error.h"
#include "aptk/core/half_difference.h"
#include "aptk/core/neural_brdf.h"

namespace aptk::datasets {

using detail::concat;
namespace fs = std::filesystem;

void BrdfSamplingOptions::validate() const {
  if (theta_h < 1 || theta_d < 1 || phi_d < 1)
    throw InputError(concat("BrdfSamplingOptions: grid ", theta_h, " x ", theta_d, " x ", phi_d,
                            ": every dimension must be >= 1"));
  if (!(max_theta > 0 && max_theta <= 90))
    throw InputError(concat("BrdfSamplingOptions::max_theta = ", max_theta, ": must be in (0, 90] degrees"));
}

BrdfCollection read_brdf_collection(const std::string& path) {
  std::error_code ec;
  BrdfCollection c;
  if (fs::is_directory(path, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path))
      if (e.is_regular_file() && e.path().extension() == ".binary") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw InputError(concat("BRDF folder '", path, "': holds no MERL .binary files"));
    for (const auto& f : files) {
      c.names.push_back(f.stem().string());
      c.brdfs.push_back(std::make_shared<BrdfTable>(read_merl(f.string())));
    }
    return c;
  }
  if (!fs::is_regular_file(path, ec))
    throw InputError(concat("BRDF collection '", path, "': no such file or folder (expected FILE.json of neural BRDFs, ",
                            "a folder of MERL .binary files, or a list of BRDF specs)"));
  if (fs::path(path).extension() == ".json") {
    for (const auto& m : read_neural_brdfs(path)) {
      c.names.push_back(m.set + "/" + m.material);
      c.brdfs.push_back(m.brdf);
    }
    return c;
  }
  std::ifstream in(path);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    line = line.substr(0, line.find('#'));
    const auto first = line.find_first_not_of(" \t\r"), last = line.find_last_not_of(" \t\r");
    if (first == std::string::npos) continue;
    const std::string spec = line.substr(first, last - first + 1);
    try {
      c.brdfs.push_back(load_brdf(spec));
    } catch (const InputError& e) {
      throw InputError(concat("BRDF list '", path, "', line ", number, ": ", e.what()));
    }
    c.names.push_back(spec);
  }
  if (c.brdfs.empty()) throw InputError(concat("BRDF list '", path, "': names no BRDF"));
  return c;
}

SvbrdfMatrix sample_brdf_collection(const BrdfCollection& collection, const BrdfSamplingOptions& o) {
  o.validate();
  if (collection.brdfs.empty()) throw InputError("BRDF collection: holds no BRDF");
  const double min_cos = std::cos(o.max_theta * std::numbers::pi / 180) + 1e-12;
  const HalfDiffGrid grid{o.theta_h, o.theta_d, o.phi_d, ThetaHMapping::Sqrt};
  std::vector<Eigen::Vector3d> wi, wo;
  for (int ih = 0; ih < o.theta_h; ++ih)
    for (int id = 0; id < o.theta_d; ++id)
      for (int ip = 0; ip < o.phi_d; ++ip) {
        const auto [i, out] = from_half_diff(grid.center(ih, id, ip));
        if (i.z() >= min_cos && out.z() >= min_cos) {
          wi.push_back(i.normalized());
          wo.push_back(out.normalized());
        }
      }
  if (wi.size() < 4)
    throw InputError(concat("BrdfSamplingOptions: only ", wi.size(), " direction pairs lie within ", o.max_theta,
                            " degrees of the normal; use a finer grid or a larger max_theta"));
  SvbrdfMatrix m;
  const Eigen::Index S = Eigen::Index(wi.size()), N = Eigen::Index(collection.brdfs.size());
  m.wi.resize(3, S);
  m.wo.resize(3, S);
  for (Eigen::Index s = 0; s < S; ++s) {
    m.wi.col(s) = wi[std::size_t(s)];
    m.wo.col(s) = wo[std::size_t(s)];
  }
  m.values.resize(N, 3 * S);
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index t = 0; t < N; ++t) {
    const Eigen::Matrix3Xd f = collection.brdfs[std::size_t(t)]->eval(m.wi, m.wo);
    m.values.row(t) = Eigen::Map<const Eigen::RowVectorXd>(f.data(), 3 * S);
  }
  for (Eigen::Index t = 0; t < N; ++t)
    for (Eigen::Index k = 0; k < 3 * S; ++k)
      if (!std::isfinite(m.values(t, k)))
        throw InputError(concat("BRDF '", collection.names[std::size_t(t)], "' is ", m.values(t, k), " at wi = (",
                                m.wi.col(k / 3).transpose(), "), wo = (", m.wo.col(k / 3).transpose(),
                                "); expected finite values"));
  m.height = 1;
  m.width = int(N);
  return m;
}

}  // namespace aptk::datasets
