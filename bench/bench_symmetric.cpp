// Symmetric photography on the dense scenes (diffuse interreflection in a
// corner, dipole subsurface scattering): patterns used versus pixels per device
// (32^2 .. 128^2) at eps 5%, 2% and 1%, against brute force (n + 2) and the
// dual-photography planner on the same transport; 9 coaxial views at 64^2; and
// relighting time with the acquired H-matrix against a dense product.
// Errors are against the scene's exact transport: the worst relative relighting
// error over the flood and 5 random binary patterns, and the Frobenius error
// estimated with 8 Gaussian probes.
// APTK_BENCH_PLOT=FILE.png writes the log-log plot of patterns versus pixels.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <map>

#include "aptk/acquisition.h"
#include "aptk/core.h"
#include "aptk/datasets.h"

namespace {

using namespace aptk;
using namespace aptk::acquisition;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

using Series = std::map<double, double>;  // pixels -> patterns
std::map<std::string, Series>& measured() {
  static std::map<std::string, Series> m;
  return m;
}

std::shared_ptr<datasets::SymmetricScene> make_scene(int kind, int side, int views) {
  datasets::SymmetricSceneOptions o;
  o.kind = kind == 0 ? datasets::SymmetricSceneKind::Corner : datasets::SymmetricSceneKind::Subsurface;
  o.width = o.height = side;
  o.views = views;
  return std::make_shared<datasets::SymmetricScene>(o);
}

/// The scene is its own operator: the rig renders from it directly.
std::shared_ptr<const LinearOperator> as_operator(const std::shared_ptr<datasets::SymmetricScene>& s) { return s; }

CameraDescription camera_for(const datasets::SymmetricScene& s) {
  CameraDescription c;
  c.width = s.options().width;
  c.height = s.options().height;
  c.views = s.options().views;
  c.bit_depth = 16;
  c.sensitivity = 20000;
  // Every projector floodlit stays below saturation.
  const double peak = s.apply(VectorXd(VectorXd::Ones(s.pixels()))).maxCoeff();
  const double limit = 0.8 * (c.max_dn() - c.black_level) / (c.gain * c.sensitivity);
  if (peak > limit) c.exposure = limit / peak;
  return c;
}

ProjectorDescription projector_for(const CameraDescription& c) {
  ProjectorDescription p;
  p.width = c.width;
  p.height = c.height;
  p.views = c.views;
  return p;
}

const char* kind_name(int kind) { return kind == 0 ? "corner" : "subsurface"; }

void BM_SymmetricPhotography(benchmark::State& state) {
  const int kind = int(state.range(0)), side = int(state.range(1)), views = int(state.range(3));
  const double eps = double(state.range(2)) / 1000;
  const auto scene = make_scene(kind, side, views);
  const CameraDescription c = camera_for(*scene);
  const ProjectorDescription p = projector_for(c);
  SymmetricPhotographyOptions o;
  o.eps = eps;
  std::size_t patterns = 0;
  TransportErrors err;
  HMatrixStats hs;
  for (auto _ : state) {
    SimulatedRig rig(as_operator(scene), p, c, SensorModel{}, true);
    SymmetricPhotographyPlanner planner(rig, o);
    acquire(planner, rig, nullptr);
    const HMatrix H = planner.hmatrix();
    patterns = planner.stats().patterns;
    hs = H.stats();
    err = compare_transports(H, *scene);
  }
  const double n = double(p.pixels());
  if (views == 1) measured()[std::string(kind_name(kind)) + " eps " + std::to_string(int(eps * 100)) + "%"][n] = double(patterns);
  state.SetLabel(kind_name(kind));
  state.counters["pixels"] = n;
  state.counters["patterns"] = double(patterns);
  state.counters["brute_force"] = n + 2;
  state.counters["fraction_pct"] = 100.0 * double(patterns) / (n + 2);
  state.counters["relight_err"] = err.relighting;
  state.counters["frobenius_err"] = err.frobenius;
  state.counters["storage_per_pixel"] = double(hs.storage) / n;
  state.counters["dense_blocks"] = double(hs.dense_blocks);
}

void BM_DualPhotographyOnDenseScene(benchmark::State& state) {
  const int kind = int(state.range(0)), side = int(state.range(1));
  const auto scene = make_scene(kind, side, 1);
  const CameraDescription c = camera_for(*scene);
  const ProjectorDescription p = projector_for(c);
  std::size_t patterns = 0;
  TransportErrors err;
  for (auto _ : state) {
    SimulatedRig rig(as_operator(scene), p, c, SensorModel{});
    DualPhotographyPlanner planner(p, c.pixels());
    acquire(planner, rig, nullptr);
    const SparseOperator T{SparseOperator::Csr(planner.transport())};
    patterns = planner.stats().patterns;
    err = compare_transports(T, *scene);
  }
  const double n = double(p.pixels());
  measured()[std::string("dual photography, ") + kind_name(kind)][n] = double(patterns);
  state.SetLabel(kind_name(kind));
  state.counters["pixels"] = n;
  state.counters["patterns"] = double(patterns);
  state.counters["fraction_pct"] = 100.0 * double(patterns) / (n + 2);
  state.counters["relight_err"] = err.relighting;
  state.counters["frobenius_err"] = err.frobenius;
}

/// Relighting one pattern: the acquired H-matrix against the dense transport (built once).
void BM_Relight(benchmark::State& state) {
  const int side = int(state.range(0));
  const bool dense = state.range(1) == 1;
  const auto scene = make_scene(0, side, 1);
  const CameraDescription c = camera_for(*scene);
  SimulatedRig rig(as_operator(scene), projector_for(c), c, SensorModel{}, true);
  SymmetricPhotographyPlanner planner(rig);
  acquire(planner, rig, nullptr);
  const HMatrix H = planner.hmatrix();
  const MatrixXd T = dense ? scene->dense() : MatrixXd();
  const VectorXd x = VectorXd::Ones(scene->pixels());
  VectorXd y;
  for (auto _ : state) {
    y = dense ? VectorXd(T * x) : H.apply(x);
    benchmark::DoNotOptimize(y.data());
  }
  state.SetLabel(dense ? "dense product" : "H-matrix");
  state.counters["pixels"] = double(scene->pixels());
  state.counters["numbers_stored"] = dense ? double(T.size()) : double(H.storage());
}

}  // namespace

BENCHMARK(BM_SymmetricPhotography)
    ->ArgsProduct({{0, 1}, {32, 64, 128}, {50, 20, 10}, {1}})
    ->Args({0, 64, 10, 9})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);
BENCHMARK(BM_DualPhotographyOnDenseScene)->ArgsProduct({{0, 1}, {32, 64}})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_Relight)->ArgsProduct({{32, 64}, {0, 1}})->Args({128, 0})->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (const char* path = std::getenv("APTK_BENCH_PLOT"); path && !measured().empty()) {
    std::vector<PlotSeries> series;
    Series brute;
    for (const auto& [name, points] : measured()) {
      PlotSeries s{name, {}, {}, true, true};
      if (name.rfind("dual", 0) == 0) s.dashed = true;
      for (auto [n, k] : points) {
        s.x.push_back(n);
        s.y.push_back(k);
        brute[n] = n + 2;
      }
      series.push_back(std::move(s));
    }
    PlotSeries b{"brute force (n + 2)", {}, {}, true, false, true};
    for (auto [n, k] : brute) {
      b.x.push_back(n);
      b.y.push_back(k);
    }
    series.push_back(std::move(b));
    PlotOptions po;
    po.title = "patterns to measure a dense, data-sparse transport";
    po.x_label = "pixels per device";
    po.y_label = "patterns (camera frames)";
    po.log_x = po.log_y = true;
    write_png(path, plot(series, po));
  }
  return 0;
}
