// The distributed algorithms under mpirun (MPI builds): strong scaling (a fixed
// problem over P processes) and weak scaling (fixed rows per process), with the
// bytes each process sends per iteration (docs/scaling.md).
//
//   mpirun -np P bench/bench_distributed --benchmark_filter=Strong
//   mpirun --oversubscribe -np 8 bench/bench_distributed --benchmark_filter=Weak
//
// Every process runs the same benchmarks with fixed iteration counts (the
// collectives must match); the time reported is the slowest process's. Each
// process generates only its own rows, seeded by the global row index, so the
// data do not depend on P.
#include <benchmark/benchmark.h>

#include "aptk/algorithms.h"
#include "aptk/core/mpi.h"
#include "aptk/core/rng.h"

namespace {

using Eigen::Index;
using Eigen::MatrixXd;

const aptk::Communicator* world = &aptk::serial_communicator();

/// Rows [first, first + count) of a non-negative rank-16 matrix with n columns plus noise.
MatrixXd rows_of_data(Index first, Index count, Index n) {
  constexpr int kRank = 16;
  MatrixXd H(kRank, n);
  aptk::Rng rh(7, 0);
  for (Index i = 0; i < H.size(); ++i) H.data()[i] = rh.uniform();
  MatrixXd W(count, kRank);
  for (Index i = 0; i < count; ++i) {
    aptk::Rng r(7, std::uint64_t(first + i) + 1);
    for (int j = 0; j < kRank; ++j) W(i, j) = r.uniform();
  }
  MatrixXd X = W * H;
  aptk::Rng noise(8, std::uint64_t(first) + 1);
  for (Index i = 0; i < X.size(); ++i) X.data()[i] += 0.01 * noise.uniform();
  return X;
}

/// This process's block: `total` rows split over the processes (strong), or `total`
/// rows per process (weak).
MatrixXd my_block(Index total, Index n, bool weak) {
  const int P = world->size(), r = world->rank();
  if (weak) return rows_of_data(Index(r) * total, total, n);
  const aptk::RowBlock b = aptk::row_block(std::size_t(total), r, P);
  return rows_of_data(Index(b.first), Index(b.count), n);
}

/// Times `run` on every process and reports the slowest, with bytes sent per iteration.
template <class Run>
void time_collective(benchmark::State& state, int iterations_per_run, Run&& run) {
  const std::uint64_t sent0 = world->bytes_sent();
  for (auto _ : state) {
    aptk::Stopwatch clock;
    run();
    state.SetIterationTime(world->max(clock.seconds()));
  }
  const double sent = double(world->bytes_sent() - sent0) / double(state.iterations());
  state.counters["processes"] = world->size();
  state.counters["bytes_per_iter"] = world->max(sent) / iterations_per_run;  // the busiest process
}

void BM_NmfHals(benchmark::State& state) {
  const bool weak = state.range(0) == 1;
  const MatrixXd X = my_block(weak ? 6000 : 24000, 400, weak);
  aptk::NmfOptions o;
  o.rank = 16;
  o.init = aptk::NmfInit::Random;
  o.stop.max_iterations = 20;
  o.stop.tolerance = 0;
  time_collective(state, o.stop.max_iterations, [&] { benchmark::DoNotOptimize(aptk::nmf(X, o, *world)); });
}

void BM_RandomizedSvd(benchmark::State& state) {
  const bool weak = state.range(0) == 1;
  const MatrixXd X = my_block(weak ? 6000 : 24000, 400, weak);
  aptk::SvdOptions o;
  o.rank = 16;
  o.method = aptk::SvdMethod::Randomized;
  o.power_iterations = 4;
  time_collective(state, o.power_iterations + 1,
                  [&] { benchmark::DoNotOptimize(aptk::truncated_svd(X, o, *world)); });
}

void BM_Acls(benchmark::State& state) {
  const bool weak = state.range(0) == 1;
  const MatrixXd X = my_block(weak ? 3000 : 12000, 200, weak);
  aptk::AclsOptions o;
  o.rank = 4;
  o.init = aptk::AclsInit::Random;
  o.w.sum = aptk::SumConstraint::Equal;
  o.stop.max_iterations = 10;
  o.stop.tolerance = 0;
  time_collective(state, o.stop.max_iterations, [&] { benchmark::DoNotOptimize(aptk::acls(X, o, *world)); });
}

void BM_Kmeans(benchmark::State& state) {
  const bool weak = state.range(0) == 1;
  const MatrixXd X = my_block(weak ? 6000 : 24000, 400, weak);
  aptk::KmeansOptions o;
  o.clusters = 16;
  o.stop.max_iterations = 20;
  o.stop.tolerance = 0;
  time_collective(state, o.stop.max_iterations, [&] { benchmark::DoNotOptimize(aptk::kmeans(X, o, *world)); });
}

void BM_StHosvd(benchmark::State& state) {
  // 128 x 128 x 16 P (weak) or x 128 (strong), split along the last mode.
  constexpr std::size_t kSide = 128;
  const bool weak = state.range(0) == 1;
  const std::size_t last = weak ? 16 * std::size_t(world->size()) : kSide;
  const aptk::RowBlock b = aptk::row_block(last, world->rank(), world->size());
  aptk::Tensor<double> T({kSide, kSide, b.count});
  for (std::size_t i = 0; i < kSide * kSide; ++i)
    for (std::size_t k = 0; k < b.count; ++k) {
      const double x = double(i % kSide) / kSide, y = double(i / kSide) / kSide, z = double(b.first + k) / double(last);
      T[i * b.count + k] = std::sin(3 * x + z) * std::cos(2 * y - z) + 0.1 * std::sin(7 * x * y * z);
    }
  aptk::TuckerOptions o;
  o.ranks = {8, 8, 8};
  time_collective(state, 1, [&] { benchmark::DoNotOptimize(aptk::tucker(T, o, *world)); });
}

void strong(benchmark::internal::Benchmark* b) { b->Arg(0)->Iterations(3)->UseManualTime()->Unit(benchmark::kMillisecond); }
void weak(benchmark::internal::Benchmark* b) { b->Arg(1)->Iterations(3)->UseManualTime()->Unit(benchmark::kMillisecond); }

BENCHMARK(BM_NmfHals)->Name("Strong/NmfHals/24000x400/k16")->Apply(strong);
BENCHMARK(BM_RandomizedSvd)->Name("Strong/RandomizedSvd/24000x400/k16")->Apply(strong);
BENCHMARK(BM_Acls)->Name("Strong/Acls/12000x200/k4")->Apply(strong);
BENCHMARK(BM_Kmeans)->Name("Strong/Kmeans/24000x400/k16")->Apply(strong);
BENCHMARK(BM_StHosvd)->Name("Strong/StHosvd/128x128x128/r8")->Apply(strong);
BENCHMARK(BM_NmfHals)->Name("Weak/NmfHals/6000x400-per-process/k16")->Apply(weak);
BENCHMARK(BM_RandomizedSvd)->Name("Weak/RandomizedSvd/6000x400-per-process/k16")->Apply(weak);
BENCHMARK(BM_Acls)->Name("Weak/Acls/3000x200-per-process/k4")->Apply(weak);
BENCHMARK(BM_Kmeans)->Name("Weak/Kmeans/6000x400-per-process/k16")->Apply(weak);
BENCHMARK(BM_StHosvd)->Name("Weak/StHosvd/128x128x16-per-process/r8")->Apply(weak);

/// Reports nothing: the processes other than rank 0.
class Silent : public benchmark::BenchmarkReporter {
 public:
  bool ReportContext(const Context&) override { return true; }
  void ReportRuns(const std::vector<Run>&) override {}
};

}  // namespace

int main(int argc, char** argv) {
  aptk::mpi::Session mpi(argc, argv);
  world = &mpi.world();
  // Only rank 0 reports, and only rank 0 writes --benchmark_out.
  std::vector<char*> args(argv, argv + argc);
  if (!world->is_root())
    std::erase_if(args, [](const char* a) { return std::string_view(a).starts_with("--benchmark_out"); });
  int count = int(args.size());
  benchmark::Initialize(&count, args.data());
  if (world->is_root()) {
    benchmark::RunSpecifiedBenchmarks();
  } else {
    Silent silent;
    benchmark::RunSpecifiedBenchmarks(&silent);
  }
  benchmark::Shutdown();
  return 0;
}
