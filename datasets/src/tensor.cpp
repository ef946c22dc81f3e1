#include "aptk/datasets/tensor.h"

#include <Eigen/QR>

#include <cmath>

#include "aptk/algorithms/multilinear.h"
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/provenance.h"
#include "aptk/core/rng.h"

namespace aptk::datasets {

using detail::concat;

void PlantedTuckerOptions::validate() const {
  if (shape.size() < 2) throw InputError(concat("planted tensor: shape ", shape_to_string(shape), " needs >= 2 modes"));
  if (ranks.size() != shape.size())
    throw InputError(concat("planted tensor: ", ranks.size(), " ranks for ", shape.size(), " modes"));
  for (std::size_t n = 0; n < shape.size(); ++n)
    if (ranks[n] < 1 || std::size_t(ranks[n]) > shape[n])
      throw InputError(concat("planted tensor: rank ", ranks[n], " of mode ", n, " outside 1..", shape[n]));
  if (!(noise >= 0)) throw InputError("planted tensor: noise must be >= 0");
  if (!axes.empty() && axes.size() != shape.size())
    throw InputError(concat("planted tensor: ", axes.size(), " axis names for ", shape.size(), " modes"));
}

namespace {

struct Planted {
  Tensor<double> core;
  std::vector<Eigen::MatrixXd> factors;
  double noise_scale = 0;  // per-entry standard deviation of E
};

Planted make(const PlantedTuckerOptions& o) {
  Planted p;
  Shape cs;
  for (int r : o.ranks) cs.push_back(std::size_t(r));
  p.core = Tensor<double>(cs);
  Rng rng(o.seed, 0);
  for (auto& v : p.core.storage()) v = rng.normal();
  for (std::size_t n = 0; n < o.shape.size(); ++n) {
    Rng rn(o.seed, 1 + n);
    Eigen::MatrixXd A(Eigen::Index(o.shape[n]), o.ranks[n]);
    for (Eigen::Index j = 0; j < A.cols(); ++j)
      for (Eigen::Index i = 0; i < A.rows(); ++i) A(i, j) = rn.normal();
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
    p.factors.push_back(qr.householderQ() * Eigen::MatrixXd::Identity(A.rows(), A.cols()));
  }
  // ||E||_F = noise ||G||_F with E ~ N(0, s^2) over every entry.
  p.noise_scale = o.noise * std::sqrt(squared_norm(p.core) / double(shape_product(o.shape)));
  return p;
}

Tensor<double> block(const Planted& p, const PlantedTuckerOptions& o, std::size_t r0, std::size_t rows) {
  Tensor<double> B = mode_product(p.core, p.factors[0].middleRows(Eigen::Index(r0), Eigen::Index(rows)), 0);
  for (std::size_t n = 1; n < o.shape.size(); ++n) B = mode_product(B, p.factors[n], n);
  if (p.noise_scale > 0) {
    const std::size_t row = shape_product(o.shape, 1);
#pragma omp parallel for schedule(static)
    for (std::size_t r = 0; r < rows; ++r) {
      Rng rng(o.seed, 1000003 + r0 + r);  // one stream per row: the same tensor for any block size
      for (std::size_t i = 0; i < row; ++i) B[r * row + i] += p.noise_scale * rng.normal();
    }
  }
  return B;
}

}  // namespace

Tensor<double> planted_tucker(const PlantedTuckerOptions& o) {
  o.validate();
  const Planted p = make(o);
  Tensor<double> T = block(p, o, 0, o.shape[0]);
  if (!o.axes.empty()) T.set_axes(o.axes);
  return T;
}

double write_planted_tucker(const std::string& path, const PlantedTuckerOptions& o, const ProgressCallback& progress) {
  o.validate();
  const Planted p = make(o);
  const std::size_t row_bytes = shape_product(o.shape, 1) * sizeof(double);
  const std::size_t rows = std::max<std::size_t>(1, std::min(o.shape[0], o.block_bytes / std::max<std::size_t>(1, row_bytes)));
  AtomicOutput out(path);
  double t2 = 0;
  {
    h5::File f = h5::File::create(out.temporary_string());
    h5::WriteOptions wo;
    wo.compress_above_bytes = SIZE_MAX;  // noise does not compress; chunk by rows only
    f.create_dataset("/T", o.shape, o.float32 ? h5::DType::Float32 : h5::DType::Float64, wo, false);
    ProgressReporter rep(progress, "writing planted tensor", (o.shape[0] + rows - 1) / rows);
    std::size_t done = 0;
    for (std::size_t r0 = 0; r0 < o.shape[0]; r0 += rows) {
      const std::size_t n = std::min(rows, o.shape[0] - r0);
      const Tensor<double> B = block(p, o, r0, n);
      t2 += squared_norm(B);
      if (o.float32) f.write_rows("/T", r0, B.cast<float>());
      else f.write_rows("/T", r0, B);
      if (!rep.update(++done)) throw Cancelled("tensor generation cancelled; nothing was written");
    }
    if (!o.axes.empty()) f.set_attribute("/T", "axes", join_axes(o.axes));
    f.write("/truth/core", p.core);
    for (std::size_t n = 0; n < p.factors.size(); ++n) f.write_matrix("/truth/factors/" + std::to_string(n), p.factors[n]);
    f.set_attribute("/", "dataset", "planted tucker tensor");
    f.set_attribute("/", "noise", o.noise);
    f.set_attribute("/", "seed", std::int64_t(o.seed));
    write_provenance(f, "/", make_provenance("aptk::datasets::write_planted_tucker"));
  }
  out.commit();
  const double e2 = p.noise_scale * p.noise_scale * double(shape_product(o.shape));
  return t2 > 0 ? std::sqrt(e2 / t2) : 0.0;
}

}  // namespace aptk::datasets
