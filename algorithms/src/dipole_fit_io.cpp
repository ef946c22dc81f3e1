#include "aptk/algorithms/dipole_fit_io.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include "aptk/core/dipole.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

RadialProfile read_radial_profile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(concat("cannot open radial profile '", path, "'"));
  std::vector<std::vector<double>> rows;
  bool with_counts = false;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::replace(line.begin(), line.end(), '\t', ' ');
    std::istringstream s(line);
    std::vector<std::string> fields;
    for (std::string f; s >> f;) fields.push_back(f);
    if (fields.empty()) continue;
    std::vector<double> v;
    bool numeric = true;
    for (const std::string& f : fields) {
      try {
        std::size_t used = 0;
        v.push_back(std::stod(f, &used));
        numeric = numeric && used == f.size();
      } catch (const std::exception&) {
        numeric = false;
      }
    }
    if (!numeric) {
      if (rows.empty()) {  // a header
        std::string last = fields.back();
        std::transform(last.begin(), last.end(), last.begin(), ::tolower);
        with_counts = last == "count" || last == "counts";
        continue;
      }
      throw InputError(concat("'", path, "' line ", number, ": '", line.substr(0, 60), "' is not a row of numbers"));
    }
    const std::size_t channels = v.size() - 1 - (with_counts ? 1 : 0);
    if (channels != 1 && channels != 3)
      throw InputError(concat("'", path, "' line ", number, ": ", v.size(), " columns; expected r and 1 or 3 values",
                              with_counts ? " and a count" : ""));
    if (!rows.empty() && rows.front().size() != v.size())
      throw InputError(concat("'", path, "' line ", number, ": ", v.size(), " columns, the first row has ", rows.front().size()));
    rows.push_back(std::move(v));
  }
  if (rows.empty()) throw InputError(concat("radial profile '", path, "' has no rows"));
  const Index K = Index(rows.size()), C = Index(rows.front().size()) - 1 - (with_counts ? 1 : 0);
  RadialProfile p;
  p.radius.resize(K);
  p.values.resize(K, C);
  if (with_counts) p.counts.resize(K);
  for (Index k = 0; k < K; ++k) {
    p.radius(k) = rows[std::size_t(k)][0];
    for (Index c = 0; c < C; ++c) p.values(k, c) = rows[std::size_t(k)][std::size_t(c + 1)];
    if (with_counts) p.counts(k) = rows[std::size_t(k)].back();
  }
  try {
    p.validate();
  } catch (const InputError& e) {
    throw InputError(concat("'", path, "': ", e.what()));
  }
  return p;
}

void write_dipole_channels(h5::File& f, const std::string& group, const std::vector<DipoleChannelFit>& fits,
                           int columns) {
  APTK_CHECK(columns >= 1 && fits.size() % std::size_t(columns) == 0, "write_dipole_channels: fits not rows x columns");
  const auto write = [&](const char* name, auto member) {
    Eigen::MatrixXd v(Index(fits.size()) / columns, columns);
    for (std::size_t k = 0; k < fits.size(); ++k) v(Index(k) / columns, Index(k) % columns) = fits[k].*member;
    if (columns == 1) f.write_vector(group + "/" + name, v.col(0));
    else f.write_matrix(group + "/" + name, v);
  };
  write("sigma_a", &DipoleChannelFit::sigma_a);
  write("sigma_s_prime", &DipoleChannelFit::sigma_s_prime);
  write("scale", &DipoleChannelFit::scale);
  write("sigma_tr", &DipoleChannelFit::sigma_tr);
  write("mean_free_path", &DipoleChannelFit::mean_free_path);
  write("reduced_albedo", &DipoleChannelFit::reduced_albedo);
  write("total_reflectance", &DipoleChannelFit::total_reflectance);
  write("rms_error", &DipoleChannelFit::rms_error);
}

void write_dipole_fit(h5::File& f, const DipoleFit& fit, const RadialProfile& profile) {
  const Index C = Index(fit.channels.size());
  write_dipole_channels(f, "/dipole", fit.channels);
  f.write_vector("/dipole/profile/radius", profile.radius);
  f.write_matrix("/dipole/profile/values", profile.values);
  if (profile.counts.size()) f.write_vector("/dipole/profile/counts", profile.counts);
  Eigen::MatrixXd fitted(profile.radius.size(), C);
  for (Index c = 0; c < C; ++c)
    for (Index k = 0; k < profile.radius.size(); ++k) fitted(k, c) = fit.value(std::size_t(c), profile.radius(k));
  f.write_matrix("/dipole/profile/fitted", fitted);
  f.set_attribute("/dipole", "eta", fit.eta);
  f.set_attribute("/dipole", "geometry", to_string(fit.geometry));
  write_summary(f, "/dipole", fit.summary);
}

}  // namespace aptk
