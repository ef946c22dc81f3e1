#include "aptk/algorithms/brdf_fit_io.h"

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

namespace {

std::vector<std::string> parameter_names(const BrdfModel& model) {
  std::vector<std::string> names;
  for (const auto& p : model.parameters()) names.push_back(p.name);
  return names;
}

BrdfModel model_of(const h5::File& f) {
  const auto spec = f.string_attribute("/params", "model");
  if (!spec) throw InputError(concat(f.where("/params"), ": has no model attribute; not an aptk BRDF fit"));
  return BrdfModel::parse(*spec);
}

constexpr Status kStatuses[] = {Status::Success, Status::NoConvergence, Status::NumericalIssue, Status::Cancelled,
                                Status::Infeasible};

}  // namespace

void write_brdf_fit(h5::File& f, const BrdfFit& fit) {
  if (int(fit.params.size()) != fit.model.parameter_count())
    throw InputError(concat("BRDF fit: ", fit.params.size(), " parameters for the model ", fit.model.spec(), " (",
                            fit.model.parameter_count(), ")"));
  f.write_vector("/params", Eigen::Map<const Eigen::VectorXd>(fit.params.data(), Index(fit.params.size())));
  f.set_attribute("/params", "model", fit.model.spec());
  f.write_strings("/parameter_names", parameter_names(fit.model));
  f.set_attribute("/", "rms", fit.rms);
  f.set_attribute("/", "cost", fit.cost);
  write_summary(f, "/", fit.summary);
}

BrdfFit read_brdf_fit(const h5::File& f) {
  BrdfFit fit;
  fit.model = model_of(f);
  const Eigen::VectorXd p = f.read_vector("/params");
  if (p.size() != fit.model.parameter_count())
    throw InputError(concat(f.where("/params"), ": ", p.size(), " values for the model ", fit.model.spec(), ", which has ",
                            fit.model.parameter_count(), " parameters"));
  fit.params.assign(p.data(), p.data() + p.size());
  fit.rms = f.number_attribute("/", "rms").value_or(0);
  fit.cost = f.number_attribute("/", "cost").value_or(0);
  fit.summary = read_summary(f, "/");
  return fit;
}

void write_svbrdf_fit(h5::File& f, const SvbrdfFit& fit) {
  const std::size_t H = std::size_t(fit.height), W = std::size_t(fit.width), P = std::size_t(fit.params.cols());
  if (Index(H * W) != fit.params.rows() || fit.rms.size() != fit.params.rows() || fit.status.size() != H * W)
    throw InputError(concat("SVBRDF fit: ", fit.params.rows(), " texels for a ", fit.width, " x ", fit.height,
                            " grid; set SvbrdfFit::height and width"));
  Tensor<double> params({H, W, P}, {"y", "x", "parameter"});
  params.matrix(2) = fit.params;
  f.write("/params", params);
  f.set_attribute("/params", "model", fit.model.spec());
  Tensor<double> rms({H, W}, {"y", "x"});
  Tensor<std::int64_t> status({H, W}, {"y", "x"});
  for (std::size_t t = 0; t < H * W; ++t) {
    rms[t] = fit.rms(Index(t));
    status[t] = std::int64_t(fit.status[t]);
  }
  f.write("/rms", rms);
  if (fit.cost.size() == fit.params.rows()) {
    Tensor<double> cost({H, W}, {"y", "x"});
    for (std::size_t t = 0; t < H * W; ++t) cost[t] = fit.cost(Index(t));
    f.write("/cost", cost);
    f.set_attribute("/cost", "meaning", "1/2 sum of robustified squared residuals in the fit's space");
  }
  f.write("/status", status);
  f.set_attribute("/status", "codes", "0 success, 1 no-convergence, 2 numerical-issue, 3 cancelled");
  f.write_strings("/parameter_names", parameter_names(fit.model));
  write_summary(f, "/", fit.summary);
}

SvbrdfFit read_svbrdf_fit(const h5::File& f) {
  SvbrdfFit fit;
  fit.model = model_of(f);
  const Tensor<double> params = f.read<double>("/params");
  if (params.order() != 3 || int(params.dim(2)) != fit.model.parameter_count())
    throw InputError(concat(f.where("/params"), ": shape ", params.shape_string(), ", expected H x W x ",
                            fit.model.parameter_count(), " (the parameters of ", fit.model.spec(), ")"));
  fit.height = int(params.dim(0));
  fit.width = int(params.dim(1));
  fit.params = params.matrix(2);
  const std::size_t texels = params.dim(0) * params.dim(1);
  const Tensor<double> rms = f.read<double>("/rms");
  if (rms.size() != texels) throw InputError(concat(f.where("/rms"), ": ", rms.size(), " values for ", texels, " texels"));
  fit.rms = Eigen::Map<const Eigen::VectorXd>(rms.data(), Index(texels));
  if (f.is_dataset("/cost")) {  // absent in files written before it was kept
    const Tensor<double> cost = f.read<double>("/cost");
    if (cost.size() != texels)
      throw InputError(concat(f.where("/cost"), ": ", cost.size(), " values for ", texels, " texels"));
    fit.cost = Eigen::Map<const Eigen::VectorXd>(cost.data(), Index(texels));
  }
  fit.status.assign(texels, Status::Success);
  if (f.is_dataset("/status")) {
    const Tensor<std::int64_t> st = f.read<std::int64_t>("/status");
    if (st.size() != texels) throw InputError(concat(f.where("/status"), ": ", st.size(), " values for ", texels, " texels"));
    for (std::size_t t = 0; t < texels; ++t) {
      if (st[t] < 0 || st[t] > 4) throw InputError(concat(f.where("/status"), ": entry ", t, " = ", st[t], ", expected 0..4"));
      fit.status[t] = kStatuses[st[t]];
    }
  }
  fit.summary = read_summary(f, "/");
  return fit;
}

}  // namespace aptk
