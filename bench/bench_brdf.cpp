// Analytic BRDF evaluation throughput and per-texel fits (Ward, Cook-Torrance)
// over a 512 x 512 SVBRDF with 64 samples per texel (8 lights x 8 views).
// APTK_BENCH_TEXELS=N fits only the first N texels (for a quick look).
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "aptk/algorithms.h"
#include "aptk/datasets.h"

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

void BM_FitSvbrdf(benchmark::State& state, std::string spec) {
  const auto& ds = svbrdf512();
  Eigen::Matrix3Xd wi, wo;
  svbrdf_sample_directions(ds.lights, ds.views, wi, wo);
  Eigen::MatrixXd V = ds.data.matrix(2).cast<double>();
  if (const char* n = std::getenv("APTK_BENCH_TEXELS")) V.conservativeResize(std::atol(n), Eigen::NoChange);
  BrdfFitOptions o;
  o.model = BrdfModel::parse(spec);
  o.starts = 1;
  double rms = 0;
  for (auto _ : state) rms = fit_svbrdf(wi, wo, V, o).rms.mean();
  state.counters["texels"] = double(V.rows());
  state.counters["texels_per_s"] = benchmark::Counter(double(V.rows()) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["mean_rms"] = rms;
}
BENCHMARK_CAPTURE(BM_FitSvbrdf, ward, "lambertian+ward")->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_FitSvbrdf, cook_torrance, "lambertian+cook-torrance")
    ->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
