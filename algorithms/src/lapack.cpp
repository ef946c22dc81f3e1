#include "lapack.h"

#include <algorithm>
#include <vector>

#include "aptk/core/error.h"

extern "C" void dgesdd_(const char* jobz, const int* m, const int* n, double* a, const int* lda, double* s, double* u,
                        const int* ldu, double* vt, const int* ldvt, double* work, const int* lwork, int* iwork,
                        int* info);
extern "C" void dgeqrf_(const int* m, const int* n, double* a, const int* lda, double* tau, double* work,
                        const int* lwork, int* info);
extern "C" void dormqr_(const char* side, const char* trans, const int* m, const int* n, const int* k, const double* a,
                        const int* lda, const double* tau, double* c, const int* ldc, double* work, const int* lwork,
                        int* info);

namespace aptk::detail {

namespace {
void gesdd(const Eigen::MatrixXd& A, char jobz, Eigen::MatrixXd* U, Eigen::VectorXd& S, Eigen::MatrixXd* V) {
  const int m = int(A.rows()), n = int(A.cols()), k = std::min(m, n);
  S.resize(k);
  if (k == 0) {
    if (U) U->resize(m, 0);
    if (V) V->resize(n, 0);
    return;
  }
  Eigen::MatrixXd a = A;
  Eigen::MatrixXd u(jobz == 'N' ? 1 : m, jobz == 'N' ? 1 : k), vt(jobz == 'N' ? 1 : k, jobz == 'N' ? 1 : n);
  const int ldu = std::max(1, int(u.rows())), ldvt = std::max(1, int(vt.rows())), lda = std::max(1, m);
  std::vector<int> iwork(static_cast<std::size_t>(8 * k));
  int info = 0, lwork = -1;
  double query = 0;
  dgesdd_(&jobz, &m, &n, a.data(), &lda, S.data(), u.data(), &ldu, vt.data(), &ldvt, &query, &lwork, iwork.data(),
          &info);
  lwork = std::max(1, int(query));
  std::vector<double> work(static_cast<std::size_t>(lwork));
  dgesdd_(&jobz, &m, &n, a.data(), &lda, S.data(), u.data(), &ldu, vt.data(), &ldvt, work.data(), &lwork,
          iwork.data(), &info);
  if (info != 0) throw NumericalError(concat("LAPACK dgesdd failed on a ", m, "x", n, " matrix (info ", info, ")"));
  if (U) *U = std::move(u);
  if (V) *V = vt.transpose();
}
}  // namespace

void thin_svd(const Eigen::MatrixXd& A, Eigen::MatrixXd& U, Eigen::VectorXd& S, Eigen::MatrixXd& V) {
  gesdd(A, 'S', &U, S, &V);
}

void householder_qr(Eigen::Ref<Eigen::MatrixXd> A, Eigen::VectorXd& tau) {
  const int m = int(A.rows()), n = int(A.cols()), lda = std::max<int>(1, int(A.outerStride()));
  tau.resize(std::min(m, n));
  if (tau.size() == 0) return;
  thread_local std::vector<double> work;
  const int lwork = std::max(1, 32 * n);  // a block of 32 reflectors, as OpenBLAS's ilaenv picks
  if (work.size() < std::size_t(lwork)) work.resize(std::size_t(lwork));
  int info = 0;
  dgeqrf_(&m, &n, A.data(), &lda, tau.data(), work.data(), &lwork, &info);
  if (info != 0) throw NumericalError(concat("LAPACK dgeqrf failed on a ", m, "x", n, " matrix (info ", info, ")"));
}

void apply_householder_q(const Eigen::Ref<const Eigen::MatrixXd>& QR, const Eigen::VectorXd& tau,
                         Eigen::Ref<Eigen::MatrixXd> C) {
  const int m = int(C.rows()), n = int(C.cols()), k = int(tau.size());
  if (m == 0 || n == 0 || k == 0) return;
  const int lda = std::max<int>(1, int(QR.outerStride())), ldc = std::max<int>(1, int(C.outerStride()));
  thread_local std::vector<double> work;
  const int lwork = 64 * n + 65 * 64;  // n x nb for the product, LAPACK's largest block reflector (nb <= 64)
  if (work.size() < std::size_t(lwork)) work.resize(std::size_t(lwork));
  int info = 0;
  const char side = 'L', trans = 'N';
  dormqr_(&side, &trans, &m, &n, &k, QR.data(), &lda, tau.data(), C.data(), &ldc, work.data(), &lwork, &info);
  if (info != 0) throw NumericalError(concat("LAPACK dormqr failed on a ", m, "x", n, " matrix (info ", info, ")"));
}

Eigen::VectorXd singular_values(const Eigen::MatrixXd& A) {
  Eigen::VectorXd S;
  gesdd(A, 'N', nullptr, S, nullptr);
  return S;
}

}  // namespace aptk::detail
