// An outside program using the installed aptk: a truncated SVD of a planted rank-3 matrix,
// as a dense matrix and through the operator interface as a CSR matrix.
#include <aptk/algorithms.h>

#include <cstdio>

int main() {
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(60, 3) * Eigen::MatrixXd::Random(3, 40);
  aptk::SvdOptions options;
  options.rank = 3;
  const aptk::Factorization f = aptk::truncated_svd(X, options);
  const double err = f.relative_error(X);
  std::printf("%s, relative error %.3g\n", f.summary.brief().c_str(), err);
  if (err > 1e-10) return 1;
  const aptk::SparseOperator S{aptk::SparseOperator::Csr(X.sparseView())};
  const aptk::Factorization g = aptk::truncated_svd(S, options);
  std::printf("%s (%s)\n", g.summary.brief().c_str(), S.describe().c_str());
  if ((g.singular_values - f.singular_values).norm() > 1e-10 * f.singular_values(0)) return 1;
  std::printf("singular values recovered\n");
  return 0;
}
