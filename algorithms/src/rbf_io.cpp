#include "aptk/algorithms/rbf_io.h"

#include <vector>

namespace aptk {

using detail::concat;

void write_rbf(h5::File& f, const RbfInterpolator& r) {
  const RbfOptions& o = r.options();
  f.write_matrix("/centers", r.centers());
  f.write_matrix("/values", r.values());
  if (r.coefficients().size()) {
    f.write_matrix("/coefficients", r.coefficients());
    f.set_attribute("/coefficients", "layout", "N lambdas, then the tail's monomial coefficients (graded order)");
  }
  write_summary(f, "/", r.summary());
  f.set_attribute("/", "model", "rbf");
  f.set_attribute("/", "kernel", std::string(to_string(o.kernel)));
  f.set_attribute("/", "epsilon", o.epsilon);
  f.set_attribute("/", "degree", o.tail_degree());
  f.set_attribute("/", "smoothing", o.smoothing);
  f.set_attribute("/", "neighbors", o.neighbors);
  if (o.axis_scale.size())
    f.set_attribute("/", "axis_scale", std::vector<double>(o.axis_scale.data(), o.axis_scale.data() + o.axis_scale.size()));
}

RbfInterpolator read_rbf(const h5::File& f) {
  if (f.string_attribute("/", "model").value_or("") != "rbf")
    throw InputError(concat(f.where("/"), ": is not an aptk RBF (no model = rbf; write one with aptk rbf fit)"));
  RbfOptions o;
  o.kernel = parse_rbf_kernel(f.string_attribute("/", "kernel").value_or("thin_plate_spline"));
  o.epsilon = f.number_attribute("/", "epsilon").value_or(1.0);
  o.degree = int(f.integer_attribute("/", "degree", -2, 64).value_or(-2));
  o.smoothing = f.number_attribute("/", "smoothing").value_or(0);
  o.neighbors = int(f.integer_attribute("/", "neighbors", 0, INT32_MAX).value_or(0));
  if (auto s = f.numbers_attribute("/", "axis_scale")) o.axis_scale = Eigen::Map<const Eigen::VectorXd>(s->data(), Eigen::Index(s->size()));
  return RbfInterpolator(f.read_matrix("/centers"), f.read_matrix("/values"), o);
}

}  // namespace aptk
