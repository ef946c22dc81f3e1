// H-matrix build, storage, matvec and error for kernels on 2-D grids
// (1/(1 + r^2/h^2) with h = 0.05, exp(-r/0.1)) at n = 4096, 16384, 65536 and
// eps = 1e-4, 1e-6, with the dense matvec where it fits, and the matvec time
// against the memory-bandwidth bound (stored bytes / measured read bandwidth);
// the same for H²-matrices converted from uncoarsened H-matrices built at eps / 4.
#include <benchmark/benchmark.h>

#include <chrono>
#include <map>
#include <memory>

#include "aptk/algorithms.h"

namespace {

using namespace aptk;

/// Read bandwidth of this machine (bytes/s): a parallel sum over 1 GiB.
double read_bandwidth() {
  static const double bw = [] {
    std::vector<double> a(std::size_t(1) << 27, 1.0);
    double best = 0;
    for (int r = 0; r < 5; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      double s = 0;
#pragma omp parallel for simd reduction(+ : s)  // vector accumulators: a bandwidth, not an add latency
      for (std::size_t i = 0; i < a.size(); ++i) s += a[i];
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      benchmark::DoNotOptimize(s);
      best = std::max(best, double(a.size() * sizeof(double)) / t);
    }
    return best;
  }();
  return bw;
}

struct Built {
  HMatrix H;
  double build_seconds = 0;
  double error = 0;
};

const Built& built(int side, Kernel k, double h, double eps) {
  static std::map<std::tuple<int, int, double>, std::unique_ptr<Built>> cache;
  auto& slot = cache[{side, int(k), eps}];
  if (!slot) {
    const Eigen::MatrixXd pts = unit_grid(side);
    const KernelOracle K(pts, pts, k, h);
    HMatrixOptions o;
    o.eps = eps;
    slot = std::make_unique<Built>();
    Stopwatch c;
    slot->H = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
    slot->build_seconds = c.seconds();
    slot->error = slot->H.error_against(K.as_entries(), 200000, 7).relative_frobenius;
  }
  return *slot;
}

void BM_HMatvec(benchmark::State& state, Kernel k, double h) {
  const int side = int(state.range(0));
  const double eps = state.range(1) == 4 ? 1e-4 : 1e-6;
  const Built& b = built(side, k, h, eps);
  const Eigen::VectorXd x = Eigen::VectorXd::Random(b.H.cols());
  for (auto _ : state) benchmark::DoNotOptimize(b.H.apply(x));
  const double bytes = double(b.H.storage()) * sizeof(double);
  state.counters["n"] = double(b.H.rows());
  state.counters["build_s"] = b.build_seconds;
  state.counters["storage_MiB"] = bytes / double(1 << 20);
  state.counters["rel_err"] = b.error;
  state.counters["bound_ms"] = 1e3 * bytes / read_bandwidth();
  state.counters["x_bound"] = benchmark::Counter(bytes / read_bandwidth(), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["store_per_nlogn"] = double(b.H.storage()) / (double(b.H.rows()) * std::log2(double(b.H.rows())));
}

struct BuiltH2 {
  H2Matrix A;
  double build_seconds = 0, convert_seconds = 0, error = 0;
};

const BuiltH2& built_h2(int side, Kernel k, double h, double eps) {
  static std::map<std::tuple<int, int, double>, std::unique_ptr<BuiltH2>> cache;
  auto& slot = cache[{side, int(k), eps}];
  if (!slot) {
    const Eigen::MatrixXd pts = unit_grid(side);
    const KernelOracle K(pts, pts, k, h);
    HMatrixOptions o;
    o.eps = eps / 4;  // its own error then adds little to the conversion's
    o.coarsen = false;
    slot = std::make_unique<BuiltH2>();
    Stopwatch c;
    const HMatrix H = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
    slot->build_seconds = c.seconds();
    Stopwatch c2;
    slot->A = H2Matrix::from_hmatrix(H, {eps});
    slot->convert_seconds = c2.seconds();
    // The error against the kernel on 2000 rows of products with random vectors (exact rows
    // of K X cost n per entry; E||E x||^2 = ||E||_F^2).
    const Eigen::Index n = pts.cols(), rows = std::min<Eigen::Index>(n, 2000), stride = n / rows;
    const Eigen::MatrixXd X = Eigen::MatrixXd::Random(n, 4), AX = slot->A.apply(X);
    Eigen::MatrixXd KX(rows, 4), AXs(rows, 4);
#pragma omp parallel for schedule(static)
    for (Eigen::Index r = 0; r < rows; ++r)
      for (Eigen::Index v = 0; v < 4; ++v) {
        double sum = 0;
        for (Eigen::Index j = 0; j < n; ++j) sum += K.entry(r * stride, j) * X(j, v);
        KX(r, v) = sum;
        AXs(r, v) = AX(r * stride, v);
      }
    slot->error = (AXs - KX).norm() / KX.norm();
  }
  return *slot;
}

void BM_H2Matvec(benchmark::State& state, Kernel k, double h) {
  const int side = int(state.range(0));
  const double eps = state.range(1) == 4 ? 1e-4 : 1e-6;
  const BuiltH2& b = built_h2(side, k, h, eps);
  const Eigen::VectorXd x = Eigen::VectorXd::Random(b.A.cols());
  const bool transpose = state.range(2) != 0;
  for (auto _ : state) benchmark::DoNotOptimize(transpose ? b.A.apply_transpose(x) : b.A.apply(x));
  const H2Stats s = b.A.stats();
  const double bytes = double(s.storage) * sizeof(double);
  state.counters["n"] = double(b.A.rows());
  state.counters["build_s"] = b.build_seconds;
  state.counters["convert_s"] = b.convert_seconds;
  state.counters["storage_MiB"] = bytes / double(1 << 20);
  state.counters["near_MiB"] = double(s.near_storage) * sizeof(double) / double(1 << 20);
  state.counters["rel_err"] = b.error;
  state.counters["bound_ms"] = 1e3 * bytes / read_bandwidth();
}

void BM_DenseMatvec(benchmark::State& state, Kernel k, double h) {
  const int side = int(state.range(0));
  const Eigen::MatrixXd pts = unit_grid(side);
  const KernelOracle K(pts, pts, k, h);
  Eigen::MatrixXd A(pts.cols(), pts.cols());
#pragma omp parallel for schedule(static)
  for (Eigen::Index j = 0; j < A.cols(); ++j)
    for (Eigen::Index i = 0; i < A.rows(); ++i) A(i, j) = K.entry(i, j);
  const Eigen::VectorXd x = Eigen::VectorXd::Random(A.cols());
  Eigen::VectorXd y;
  for (auto _ : state) {
    y.noalias() = A * x;
    benchmark::DoNotOptimize(y);
  }
  state.counters["n"] = double(A.rows());
  state.counters["bound_ms"] = 1e3 * double(A.size()) * sizeof(double) / read_bandwidth();
}

#define HARGS ArgsProduct({{64, 128, 256}, {4, 6}})->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK_CAPTURE(BM_HMatvec, cauchy_h005, Kernel::Cauchy, 0.05)->HARGS;
BENCHMARK_CAPTURE(BM_HMatvec, exp_h01, Kernel::Exponential, 0.1)->HARGS;
// H²: {side}, {eps exponent}, {0: A x, 1: A^T x}
#define H2ARGS ArgsProduct({{64, 128, 256}, {4, 6}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK_CAPTURE(BM_H2Matvec, cauchy_h005, Kernel::Cauchy, 0.05)->H2ARGS;
BENCHMARK_CAPTURE(BM_H2Matvec, exp_h01, Kernel::Exponential, 0.1)->H2ARGS;
BENCHMARK_CAPTURE(BM_DenseMatvec, cauchy_h005, Kernel::Cauchy, 0.05)
    ->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ReadBandwidth(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(read_bandwidth());
  state.counters["GB_per_s"] = read_bandwidth() / 1e9;
}
BENCHMARK(BM_ReadBandwidth)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
