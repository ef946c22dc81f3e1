// SVD, NMF and k-means at the sizes: 20000 x 2000 (rank 8) and
// 100000 x 400. Setup is outside the timed loop; items = matrix entries.
#include <benchmark/benchmark.h>


#include "aptk/algorithms.h"
#include "bench_data.h"

namespace {

using Eigen::MatrixXd;


void set_items(benchmark::State& state, const MatrixXd& X) {
  state.SetItemsProcessed(int64_t(state.iterations()) * X.size());
}

void BM_RandomizedSvd(benchmark::State& state) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::SvdOptions o;
  o.rank = 16;
  o.method = aptk::SvdMethod::Randomized;
  o.power_iterations = 4;
  for (auto _ : state) benchmark::DoNotOptimize(aptk::truncated_svd(X, o));
  set_items(state, X);
}

void BM_LanczosSvd(benchmark::State& state) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::SvdOptions o;
  o.rank = 16;
  o.method = aptk::SvdMethod::Lanczos;
  o.lanczos_tolerance = 1e-8;
  for (auto _ : state) benchmark::DoNotOptimize(aptk::truncated_svd(X, o));
  set_items(state, X);
}

void BM_NmfIteration(benchmark::State& state, aptk::NmfSolver solver) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::NmfOptions o;
  o.rank = 8;
  o.solver = solver;
  o.init = aptk::NmfInit::Random;
  o.stop.max_iterations = 20;
  o.stop.tolerance = 0;
  double per_iter = 0;
  for (auto _ : state) {
    const aptk::Factorization f = aptk::nmf(X, o);
    per_iter = (f.summary.total_seconds - f.summary.init_seconds) / f.summary.iterations;
  }
  state.counters["s_per_iter"] = per_iter;
  set_items(state, X);
}

void BM_Kmeans(benchmark::State& state, aptk::KmeansAssign assign) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::KmeansOptions o;
  o.clusters = 8;
  o.assign = assign;
  o.stop.max_iterations = 20;
  o.stop.tolerance = 0;
  o.one_hot_w = false;
  int iterations = 0;
  for (auto _ : state) iterations = aptk::kmeans(X, o).summary.iterations;
  state.counters["iterations"] = iterations;
  set_items(state, X);
}

/// One thin product with a 200000 x 500 matrix (the issue-21 NMF data's shape), by element
/// type and layout: X B (range(0) = 0), W^T X (1), X^T X B (2) or its sketch (3, float sums for
/// float32), k = range(1) columns on the thin side.
/// bytes = X's storage, so the reported rate compares with the machine's read bandwidth.
template <class T, int Layout>
void BM_SkinnyPass(benchmark::State& state) {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Layout>;
  constexpr Eigen::Index m = 200000, n = 500;
  static const Matrix X = aptk::bench::rank8_data(m, n).cast<T>();
  const Eigen::Index k = state.range(1);
  const MatrixXd B = MatrixXd::Random(n, k), W = MatrixXd::Random(m, k);
  const aptk::DenseOperator<T, Layout> A(X);
  MatrixXd Y;
  for (auto _ : state) {
    switch (state.range(0)) {
      case 0: A.apply(B, Y); break;
      case 1: A.apply_transpose(W, Y); break;
      case 2: A.apply_gram(B, Y); break;         // one read of X, two products, double sums
      default: A.apply_gram_sketch(B, Y); break;  // the same in float sums where X is float32
    }
    benchmark::DoNotOptimize(Y.data());
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(X.size()) * int64_t(sizeof(T)));
}

// Arguments: product (0 X B, 1 W^T X, 2 X^T X B, 3 X^T X B as a sketch), thin width.
#define PASSES                                                                                              \
  Args({0, 6})->Args({1, 6})->Args({0, 26})->Args({1, 26})->Args({2, 16})->Args({3, 16})->Args({2, 26})->Args({3, 26}) \
      ->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK_TEMPLATE(BM_SkinnyPass, float, Eigen::ColMajor)->PASSES;
BENCHMARK_TEMPLATE(BM_SkinnyPass, float, Eigen::RowMajor)->PASSES;
BENCHMARK_TEMPLATE(BM_SkinnyPass, double, Eigen::ColMajor)->PASSES;
BENCHMARK_TEMPLATE(BM_SkinnyPass, double, Eigen::RowMajor)->PASSES;

#define SIZES Args({20000, 2000})->Args({100000, 400})->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK(BM_RandomizedSvd)->SIZES->Repetitions(3)->ReportAggregatesOnly();
BENCHMARK(BM_LanczosSvd)->SIZES->Iterations(1);
BENCHMARK_CAPTURE(BM_NmfIteration, hals, aptk::NmfSolver::Hals)->SIZES->Iterations(1)->Repetitions(3)->ReportAggregatesOnly();
BENCHMARK_CAPTURE(BM_NmfIteration, mu, aptk::NmfSolver::MultiplicativeUpdate)->SIZES->Iterations(1)->Repetitions(3)->ReportAggregatesOnly();
BENCHMARK_CAPTURE(BM_Kmeans, gemm, aptk::KmeansAssign::Gemm)->SIZES->Iterations(1)->Repetitions(3)->ReportAggregatesOnly();
BENCHMARK_CAPTURE(BM_Kmeans, hamerly, aptk::KmeansAssign::Hamerly)->SIZES->Iterations(1)->Repetitions(3)->ReportAggregatesOnly();

}  // namespace

BENCHMARK_MAIN();
