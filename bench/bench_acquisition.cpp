// Dual photography on the sparse synthetic scene: patterns used versus projector
// pixels (32^2 .. 1024 x 768) against brute force (n + 2) and the fixed 8 x 8
// block scan, the relative error of relighting at the stated noise level, and
// the planner's own CPU time per pattern (capture excluded; the one-off assembly of the
// sparse transport at the end, with the least-squares refit, reported apart), and at
// 1024 x 768 the same without the refit.
// APTK_BENCH_PLOT=FILE.png writes the log-log plot of patterns versus pixels.
// BM_TransportProducts: the CSR transport's thin products (what relighting, the dual image and
// the SVD of a transport run on), A X, A^T X and A^T A X fused or as two products.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <map>

#include "aptk/acquisition.h"
#include "aptk/core.h"
#include "aptk/datasets.h"

namespace {

using namespace aptk;
using namespace aptk::acquisition;

std::map<double, double>& measured() {
  static std::map<double, double> m;  // projector pixels -> patterns
  return m;
}

void BM_DualPhotography(benchmark::State& state) {
  datasets::TransportSceneOptions so;
  so.projector_width = so.camera_width = int(state.range(0));
  so.projector_height = so.camera_height = int(state.range(1));
  const Eigen::SparseMatrix<double> T = datasets::make_transport_scene(so);
  ProjectorDescription p;
  p.width = so.projector_width;
  p.height = so.projector_height;
  CameraDescription c;
  c.width = so.camera_width;
  c.height = so.camera_height;
  c.bit_depth = 16;
  c.sensitivity = 20000;
  double planner_s = 0, transport_s = 0, error = 0;
  std::size_t patterns = 0;
  for (auto _ : state) {
    SimulatedRig rig(T, p, c, SensorModel{});
    DualPhotographyOptions options;
    options.refit = state.range(2) != 0;
    DualPhotographyPlanner planner(p, c.pixels(), options);
    planner_s = 0;
    std::vector<Pattern> batch;  // reused, as aptk::acquisition::acquire does
    while (!planner.done()) {
      auto t0 = std::chrono::steady_clock::now();
      planner.next_into(batch);
      planner_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (batch.empty()) break;
      std::vector<Eigen::VectorXd> r;
      for (const acquisition::Frame& f : rig.capture(batch)) r.push_back(linearize(f, c));
      t0 = std::chrono::steady_clock::now();
      planner.observe(r);
      planner_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    const auto t_assemble = std::chrono::steady_clock::now();
    const Eigen::SparseMatrix<double> measured_T = planner.transport();
    transport_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_assemble).count();
    const Eigen::VectorXd pat = Eigen::VectorXd::Ones(T.cols());
    error = (measured_T * pat - T * pat).norm() / (T * pat).norm();
    patterns = planner.stats().patterns;
  }
  const double n = double(p.pixels());
  if (state.range(2) != 0) measured()[n] = double(patterns);
  state.counters["projector_pixels"] = n;
  state.counters["patterns"] = double(patterns);
  state.counters["brute_force"] = n + 2;
  state.counters["fixed_block_8"] = std::ceil(p.width / 8.0) * std::ceil(p.height / 8.0) + 1;
  state.counters["relight_rel_error"] = error;
  state.counters["planner_ms_per_pattern"] = 1e3 * planner_s / double(patterns);
  state.counters["transport_s"] = transport_s;  // assembling the sparse matrix once, at the end
}

/// A 65536 x 36864 scene transport (256^2 camera, 192^2 projector) times a block of
/// range(1) columns (128: four panels of 32, a block of patterns relit at once): range(0) = 0
/// A X, 1 A^T X, 2 A^T A X fused, 3 A^T A X as two products.
void BM_TransportProducts(benchmark::State& state) {
  static const SparseOperator A = [] {
    datasets::TransportSceneOptions so;
    so.camera_width = so.camera_height = 256;
    so.projector_width = so.projector_height = 192;
    return SparseOperator(SparseOperator::Csr(datasets::make_transport_scene(so)));
  }();
  const Eigen::Index k = state.range(1);
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(A.cols(), k), Z = Eigen::MatrixXd::Random(A.rows(), k);
  Eigen::MatrixXd Y, tmp;
  for (auto _ : state) {
    switch (state.range(0)) {
      case 0: A.apply(X, Y); break;
      case 1: A.apply_transpose(Z, Y); break;
      case 2: A.apply_gram(X, Y); break;
      default: A.apply(X, tmp); A.apply_transpose(tmp, Y);
    }
    benchmark::DoNotOptimize(Y.data());
  }
  state.counters["entries"] = double(A.matrix().nonZeros());
}

}  // namespace

BENCHMARK(BM_TransportProducts)
    ->ArgNames({"product", "columns"})
    ->ArgsProduct({{0, 1, 2, 3}, {1, 16, 26, 128}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK(BM_DualPhotography)
    ->ArgNames({"width", "height", "refit"})
    ->Args({32, 32, 1})
    ->Args({64, 64, 1})
    ->Args({128, 128, 1})
    ->Args({256, 256, 1})
    ->Args({512, 384, 1})
    ->Args({1024, 768, 1})
    ->Args({1024, 768, 0})  // the paper's even split, no frames kept
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (const char* path = std::getenv("APTK_BENCH_PLOT"); path && !measured().empty()) {
    aptk::PlotSeries adaptive{"dual photography (adaptive)", {}, {}, true, true};
    aptk::PlotSeries brute{"brute force (n + 2)", {}, {}, true, false, true};
    aptk::PlotSeries fixed{"fixed 8 x 8 block scan (block resolution)", {}, {}, true, false, true};
    for (auto [n, k] : measured()) {
      adaptive.x.push_back(n);
      adaptive.y.push_back(k);
      brute.x.push_back(n);
      brute.y.push_back(n + 2);
      fixed.x.push_back(n);
      fixed.y.push_back(n / 64 + 1);
    }
    aptk::PlotOptions po;
    po.title = "patterns to measure the sparse scene's transport";
    po.x_label = "projector pixels";
    po.y_label = "patterns (camera frames)";
    po.log_x = po.log_y = true;
    aptk::write_png(path, aptk::plot({adaptive, brute, fixed}, po));
  }
  return 0;
}
