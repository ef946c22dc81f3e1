// Analytic BRDF evaluation throughput and per-texel fits (Ward, Cook-Torrance)
// over a 512 x 512 SVBRDF with 64 samples per texel (8 lights x 8 views).
// APTK_BENCH_TEXELS=N fits only the first N texels (for a quick look); APTK_MEASURED_BRDFS=FILE.json
// adds fits to measured BRDFs.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>

#include "aptk/algorithms.h"
#include "aptk/datasets.h"
#include "aptk/datasets/brdf_collection.h"

namespace {

using namespace aptk;

void BM_Eval(benchmark::State& state, std::string spec, std::vector<double> params) {
  const AnalyticBrdf brdf(BrdfModel::parse(spec), params);
  const Eigen::Matrix3Xd dirs = datasets::hemisphere_directions(1024, 1.3);
  Eigen::Matrix3Xd wi(3, 1 << 16), wo(3, 1 << 16);
  for (Eigen::Index i = 0; i < wi.cols(); ++i) {
    wi.col(i) = dirs.col(i % 1024);
    wo.col(i) = dirs.col((i * 7 + 3) % 1024);
  }
  for (auto _ : state) benchmark::DoNotOptimize(brdf.eval(wi, wo));
  state.SetItemsProcessed(int64_t(state.iterations()) * wi.cols());
}
BENCHMARK_CAPTURE(BM_Eval, lambertian_ward, "lambertian+ward", {0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 0.2});
BENCHMARK_CAPTURE(BM_Eval, cook_torrance, "lambertian+cook-torrance", {0.3, 0.3, 0.3, 0.5, 0.5, 0.5, 0.2, 1.5});
BENCHMARK_CAPTURE(BM_Eval, lafortune3, "lambertian+lafortune:3",
                  {0.3, 0.3, 0.3, 0.5, 0.5, 0.5, -1, 20, 0.2, 0.2, 0.2, -0.8, 5, 0.1, 0.1, 0.1, 0.5, 2});

const datasets::SvbrdfDataset& svbrdf512() {
  static const datasets::SvbrdfDataset ds = [] {
    datasets::SvbrdfOptions o;
    o.width = o.height = 512;
    o.lights = 8;
    o.views = 8;
    o.noise = 0.01;
    return datasets::make_svbrdf(o);
  }();
  return ds;
}

/// The README's demo SVBRDF: 96 x 96 texels, 40 lights x 5 views = 200 samples per texel.
const datasets::SvbrdfDataset& svbrdf_demo() {
  static const datasets::SvbrdfDataset ds = datasets::make_svbrdf(datasets::SvbrdfOptions{});
  return ds;
}

/// Per-texel fits at the library's defaults (4 starts) with either solver; the Ceres solver
/// also with one start, as this benchmark measured it before the batched solver existed.
void BM_FitSvbrdf(benchmark::State& state, const datasets::SvbrdfDataset& (*data)(), std::string spec,
                  FitSolver solver, int starts) {
  const auto& ds = data();
  Eigen::Matrix3Xd wi, wo;
  svbrdf_sample_directions(ds.lights, ds.views, wi, wo);
  Eigen::MatrixXd V = ds.data.matrix(2).cast<double>();
  if (const char* n = std::getenv("APTK_BENCH_TEXELS"))
    V.conservativeResize(std::min<Eigen::Index>(V.rows(), std::atol(n)), Eigen::NoChange);
  BrdfFitOptions o;
  o.model = BrdfModel::parse(spec);
  o.solver = solver;
  o.starts = starts;
  SvbrdfFit fit;
  for (auto _ : state) fit = fit_svbrdf(wi, wo, V, o);
  state.counters["texels"] = double(V.rows());
  state.counters["texels_per_s"] = benchmark::Counter(double(V.rows()) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["mean_rms"] = fit.rms.mean();
  state.counters["converged"] =
      double(std::count(fit.status.begin(), fit.status.end(), Status::Success)) / double(V.rows());
}
#define APTK_FIT_BENCH(name, data, spec, solver, starts)                                           \
  BENCHMARK_CAPTURE(BM_FitSvbrdf, name, data, spec, solver, starts)                                \
      ->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime()
APTK_FIT_BENCH(ward_batched, svbrdf512, "lambertian+ward", FitSolver::Batched, 4);
APTK_FIT_BENCH(ward_ceres_1start, svbrdf512, "lambertian+ward", FitSolver::Ceres, 1);
APTK_FIT_BENCH(cook_torrance_batched, svbrdf512, "lambertian+cook-torrance", FitSolver::Batched, 4);
APTK_FIT_BENCH(cook_torrance_ceres_1start, svbrdf512, "lambertian+cook-torrance", FitSolver::Ceres, 1);
APTK_FIT_BENCH(demo_cook_torrance_batched, svbrdf_demo, "cook-torrance", FitSolver::Batched, 4);
APTK_FIT_BENCH(demo_cook_torrance_ceres, svbrdf_demo, "cook-torrance", FitSolver::Ceres, 4);
APTK_FIT_BENCH(demo_ward_batched, svbrdf_demo, "lambertian+ward", FitSolver::Batched, 4);
APTK_FIT_BENCH(demo_ward_ceres, svbrdf_demo, "lambertian+ward", FitSolver::Ceres, 4);

/// Real reflectance: the measured materials of APTK_MEASURED_BRDFS (a neural-BRDF JSON, e.g. the
/// 59 of the development set), each one "texel" sampled on the half/difference grid that
/// `aptk fit` and `aptk materials` use, fitted in log space as measured BRDFs are. Both solvers
/// run; the counters compare their costs texel by texel and their speeds.
void BM_FitMeasured(benchmark::State& state, std::string spec) {
  const char* path = std::getenv("APTK_MEASURED_BRDFS");
  if (!path) {
    state.SkipWithError("set APTK_MEASURED_BRDFS to a neural-BRDF JSON file");
    return;
  }
  const datasets::SvbrdfMatrix m =
      datasets::sample_brdf_collection(datasets::read_brdf_collection(path), datasets::BrdfSamplingOptions{});
  BrdfFitOptions o;
  o.model = BrdfModel::parse(spec);
  o.space = FitSpace::Log;
  BrdfFitOptions ceres = o;
  ceres.solver = FitSolver::Ceres;
  const SvbrdfFit reference = fit_svbrdf(m.wi, m.wo, m.values, ceres);
  SvbrdfFit fit;
  for (auto _ : state) fit = fit_svbrdf(m.wi, m.wo, m.values, o);
  const Eigen::Index n = m.values.rows();
  int lower_or_equal = 0;
  double worst = 0;
  for (Eigen::Index t = 0; t < n; ++t) {
    const double ratio = fit.cost(t) / reference.cost(t);
    lower_or_equal += ratio <= 1 + 1e-6;
    worst = std::max(worst, ratio);
  }
  state.counters["materials"] = double(n);
  state.counters["samples"] = double(m.wi.cols());
  state.counters["texels_per_s"] = benchmark::Counter(double(n) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["ceres_texels_per_s"] = double(n) / reference.summary.total_seconds;
  state.counters["cost_le_ceres"] = double(lower_or_equal) / double(n);
  state.counters["worst_cost_ratio"] = worst;
  state.counters["mean_cost"] = fit.cost.mean();
  state.counters["ceres_mean_cost"] = reference.cost.mean();
}
BENCHMARK_CAPTURE(BM_FitMeasured, lambertian_ward, "lambertian+ward")->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_FitMeasured, lambertian_cook_torrance, "lambertian+cook-torrance")
    ->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_FitMeasured, lambertian_lafortune, "lambertian+lafortune")
    ->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
