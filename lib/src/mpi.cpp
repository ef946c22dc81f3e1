#include "aptk/core/mpi.h"

#include <chrono>
#include <cstdlib>
#include <thread>

#include "aptk/core/error.h"
#include "aptk/core/version.h"

#if APTK_WITH_MPI
#include <mpi.h>  // the C API only: CMake defines OMPI_SKIP_MPICXX
#endif

namespace aptk::mpi {

bool built_with_mpi() noexcept { return APTK_WITH_MPI != 0; }

bool launched() noexcept {
  if (!built_with_mpi()) return false;
  // Open MPI, MPICH/Hydra and Slurm's PMI set these in every process they start.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "SLURM_PROCID"})
    if (std::getenv(v)) return true;
  return false;
}

#if APTK_WITH_MPI

namespace {

void require(int rc, const char* what) {
  if (rc != MPI_SUCCESS) {
    char text[MPI_MAX_ERROR_STRING];
    int length = 0;
    MPI_Error_string(rc, text, &length);
    throw IoError(detail::concat(what, " failed: ", std::string(text, std::size_t(length))));
  }
}

/// MPI_COMM_WORLD; counts the bytes each collective sends from this process with
/// the textbook cost of the algorithm Open MPI uses for it (docs/scaling.md).
class WorldCommunicator final : public Communicator {
 public:
  WorldCommunicator() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void sum(double* data, std::size_t count) const override { reduce(data, count, MPI_SUM); }
  void max(double* data, std::size_t count) const override { reduce(data, count, MPI_MAX); }

  void broadcast(void* data, std::size_t bytes, int root) const override {
    if (size_ == 1 || bytes == 0) return;
    for (std::size_t done = 0; done < bytes;) {  // MPI counts are int
      const int chunk = int(std::min<std::size_t>(bytes - done, std::size_t(1) << 30));
      require(MPI_Bcast(static_cast<char*>(data) + done, chunk, MPI_BYTE, root, MPI_COMM_WORLD), "MPI_Bcast");
      done += std::size_t(chunk);
    }
    sent_ += std::uint64_t(binomial_children(root)) * bytes;
  }

  std::vector<double> gather_all(std::span<const double> local) const override {
    std::vector<int> counts, offsets;
    const int total = exchange_counts(local.size(), counts, offsets);
    std::vector<double> all(std::size_t(total), 0.0);
    require(MPI_Allgatherv(local.data(), int(local.size()), MPI_DOUBLE, all.data(), counts.data(), offsets.data(),
                           MPI_DOUBLE, MPI_COMM_WORLD),
            "MPI_Allgatherv");
    sent_ += std::uint64_t(size_ - 1) * local.size() * sizeof(double);  // a ring: each block passes P - 1 times
    return all;
  }

  std::vector<double> gather(std::span<const double> local, int root) const override {
    std::vector<int> counts, offsets;
    const int total = exchange_counts(local.size(), counts, offsets);
    std::vector<double> all(rank_ == root ? std::size_t(total) : 0, 0.0);
    require(MPI_Gatherv(local.data(), int(local.size()), MPI_DOUBLE, all.data(), counts.data(), offsets.data(),
                        MPI_DOUBLE, root, MPI_COMM_WORLD),
            "MPI_Gatherv");
    if (rank_ != root) sent_ += local.size() * sizeof(double);
    return all;
  }

  std::uint64_t bytes_sent() const override { return sent_; }
  const void* native_handle() const override { return &comm_; }

 private:
  void reduce(double* data, std::size_t count, MPI_Op op) const {
    if (size_ == 1 || count == 0) return;
    for (std::size_t done = 0; done < count;) {
      const int chunk = int(std::min<std::size_t>(count - done, std::size_t(1) << 27));
      require(MPI_Allreduce(MPI_IN_PLACE, data + done, chunk, MPI_DOUBLE, op, MPI_COMM_WORLD), "MPI_Allreduce");
      done += std::size_t(chunk);
    }
    // Bandwidth-optimal allreduce (reduce-scatter + allgather): 2 (P - 1) / P of the data.
    sent_ += std::uint64_t(2.0 * double(size_ - 1) / double(size_) * double(count * sizeof(double)));
  }

  /// How many processes this one sends to in a binomial broadcast tree from `root`.
  int binomial_children(int root) const {
    const int relative = (rank_ - root + size_) % size_;
    int mask = 1;
    while (mask < size_ && !(relative & mask)) mask <<= 1;  // the bit that names the parent
    int children = 0;
    for (mask >>= 1; mask > 0; mask >>= 1)
      if (relative + mask < size_) ++children;
    return children;
  }

  int exchange_counts(std::size_t local, std::vector<int>& counts, std::vector<int>& offsets) const {
    if (local > std::size_t(1) << 30) throw InputError("a distributed gather of more than 2^30 values from one rank");
    int mine = int(local);
    counts.assign(std::size_t(size_), 0);
    require(MPI_Allgather(&mine, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD), "MPI_Allgather");
    sent_ += std::uint64_t(size_ - 1) * sizeof(int);
    offsets.assign(std::size_t(size_), 0);
    long total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[std::size_t(r)] = int(total);
      total += counts[std::size_t(r)];
    }
    if (total > (1l << 31) - 1) throw InputError("a distributed gather of more than 2^31 values");
    return int(total);
  }

  MPI_Comm comm_ = MPI_COMM_WORLD;
  int rank_ = 0, size_ = 1;
  mutable std::uint64_t sent_ = 0;
};

}  // namespace

Session::Session(int& argc, char**& argv) {
  if (!launched()) return;
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (!initialized) {
    int provided = 0;
    require(MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  }
  active_ = true;
}

Session::~Session() {
  if (!active_) return;
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

const Communicator& Session::world() const {
  if (!active_) return serial_communicator();
  static const WorldCommunicator world;
  return world;
}

void Session::abort(int code) const {
  if (active_) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

void Session::settle_error(int code, double seconds) const {
  if (!active_ || world().size() == 1) return;
  MPI_Request request;
  if (MPI_Ibarrier(MPI_COMM_WORLD, &request) != MPI_SUCCESS) abort(code);
  const double deadline = MPI_Wtime() + seconds;
  int done = 0;
  while (!done && MPI_Wtime() < deadline) {
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (!done) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!done) abort(code);
}

#else  // no MPI in this build

Session::Session(int&, char**&) {
  // Started by mpirun with several processes, each would run the whole job alone.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* size = std::getenv(v); size && std::atoi(size) > 1)
      throw InputError(detail::concat("started by an MPI launcher with ", size,
                                      " processes, but this aptk was built without MPI; build with "
                                      "-DAPTK_WITH_MPI=ON (docs/scaling.md) or run one process"));
}
Session::~Session() = default;
const Communicator& Session::world() const { return serial_communicator(); }
void Session::abort(int code) const { std::exit(code); }
void Session::settle_error(int, double) const {}

#endif

}  // namespace aptk::mpi
