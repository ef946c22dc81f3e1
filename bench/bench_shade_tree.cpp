// ACLS against NMF-HALS per iteration at equal rank (20000 x 2000, rank 8), and
// a full inverse-shade-tree build on a 256 x 256 texel x 1000 direction-pair
// SVBRDF (200 lights x 5 views), with its peak resident memory.
#include <benchmark/benchmark.h>
#include <sys/resource.h>


#include "aptk/algorithms.h"
#include "aptk/datasets/svbrdf.h"
#include "bench_data.h"

namespace {

using Eigen::MatrixXd;


double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;  // Linux reports KiB
}

void BM_HalsIteration(benchmark::State& state) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::NmfOptions o;
  o.rank = 8;
  o.solver = aptk::NmfSolver::Hals;
  o.init = aptk::NmfInit::Random;
  o.stop = {10, 0, 0};
  double per_iter = 0;
  for (auto _ : state) {
    const aptk::Factorization f = aptk::nmf(X, o);
    per_iter = (f.summary.total_seconds - f.summary.init_seconds) / f.summary.iterations;
  }
  state.counters["s_per_iter"] = per_iter;
}

/// ACLS with the constraints of the notes: W >= 0 rows summing to 1, H >= 0, pairwise sparsity.
void BM_AclsIteration(benchmark::State& state, bool constrained) {
  const MatrixXd& X = aptk::bench::rank8_data(state.range(0), state.range(1));
  aptk::AclsOptions o;
  o.rank = 8;
  o.init = aptk::AclsInit::Random;
  o.stop = {10, 0, 0};
  if (constrained) {
    o.w.sum = aptk::SumConstraint::Equal;
    o.sparsity = 1e-3 * X.rowwise().squaredNorm().mean();
    o.sparsity_form = aptk::SparsityForm::PairwiseProducts;
  }
  double per_iter = 0;
  for (auto _ : state) {
    const aptk::Factorization f = aptk::acls(X, o);
    per_iter = (f.summary.total_seconds - f.summary.init_seconds) / f.summary.iterations;
  }
  state.counters["s_per_iter"] = per_iter;
}

void BM_ShadeTreeBuild(benchmark::State& state) {
  aptk::datasets::SvbrdfOptions so;
  so.width = so.height = int(state.range(0));
  so.lights = int(state.range(1));
  so.views = 5;
  const aptk::datasets::SvbrdfDataset ds = aptk::datasets::make_svbrdf(so);
  const MatrixXd V = ds.data.matrix(2).cast<double>();
  const aptk::TreeShape shape;  // the defaults: 4 materials, 6 terms, 2 curve terms
  double level1 = 0, whole = 0;
  for (auto _ : state) {
    const aptk::ShadeTree t = aptk::build_shade_tree(V, ds.lights, ds.views, so.height, so.width, shape);
    level1 = t.level_errors[0];
    whole = t.level_errors[1];
  }
  state.counters["pairs"] = double(so.lights * so.views);
  state.counters["level1_error"] = level1;
  state.counters["tree_error"] = whole;
  state.counters["data_MiB"] = double(V.size()) * 8 / (1 << 20);
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}

}  // namespace

BENCHMARK(BM_HalsIteration)->Args({20000, 2000})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_AclsIteration, nonnegative, false)->Args({20000, 2000})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_AclsIteration, sum_to_one_sparse, true)
    ->Args({20000, 2000})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_ShadeTreeBuild)->Args({256, 200})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_MAIN();
