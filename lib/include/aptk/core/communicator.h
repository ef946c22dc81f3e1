// The processes that share one computation, and their collective operations.
//
// aptk's distributed algorithms (docs/scaling.md) are written once, against this
// interface: each process holds a contiguous block of the data's rows and the
// small factors are summed across processes. The serial entry points run the same
// code on serial_communicator(), one process on which every collective is the
// identity, so a single process computes exactly what it always did; the MPI build
// (APTK_WITH_MPI, aptk/core/mpi.h) runs it on MPI_COMM_WORLD.
//
// Every process must make the same collective calls in the same order, so every
// decision that ends a loop is taken from reduced (identical) values or agreed
// with agree(). An error on one process becomes, through check() or
// collectively(), the same error on every process: no process is left waiting.
#pragma once

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <exception>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/core/eigen.h"

namespace aptk {

class Communicator {
 public:
  virtual ~Communicator() = default;

  virtual int rank() const = 0;
  virtual int size() const = 0;
  bool is_root() const { return rank() == 0; }

  /// Elementwise sum over the processes, in place; every process gets the same values.
  virtual void sum(double* data, std::size_t count) const = 0;
  /// Elementwise maximum over the processes, in place.
  virtual void max(double* data, std::size_t count) const = 0;
  /// Every process gets `root`'s bytes.
  virtual void broadcast(void* data, std::size_t bytes, int root) const = 0;
  /// The concatenation of every process's `local`, in rank order, on every process.
  virtual std::vector<double> gather_all(std::span<const double> local) const = 0;
  /// The concatenation on `root` (empty elsewhere).
  virtual std::vector<double> gather(std::span<const double> local, int root) const = 0;
  /// Bytes this process has handed to the network so far (0 for one process).
  virtual std::uint64_t bytes_sent() const = 0;
  /// The MPI_Comm behind this communicator (a const MPI_Comm*), or null.
  virtual const void* native_handle() const { return nullptr; }

  void sum(Eigen::MatrixXd& m) const { sum(m.data(), std::size_t(m.size())); }
  void sum(Eigen::VectorXd& v) const { sum(v.data(), std::size_t(v.size())); }
  /// Sums several dense Eigen objects in one allreduce (one message, not one each).
  template <class... Parts>
  void sum_together(Parts&... parts) const {
    if (size() == 1) return;
    std::vector<double> packed;
    (packed.insert(packed.end(), parts.data(), parts.data() + parts.size()), ...);
    sum(packed.data(), packed.size());
    const double* next = packed.data();
    ((std::copy(next, next + parts.size(), parts.data()), next += parts.size()), ...);
  }
  double sum(double value) const;
  double max(double value) const;
  /// Rank 0's `decision` on every process.
  bool agree(bool decision) const;
  /// `root`'s text on every process.
  void broadcast(std::string& text, int root) const;

  /// Collective error check. When `error` (this process's exception, or null) is
  /// set on any process, every process throws the same exception: the kind and
  /// message of the lowest failing rank, prefixed "rank R of N: " when N > 1.
  void check(std::exception_ptr error) const;
};

/// What an iterative method does after an iteration, as rank 0 sees it.
enum class StopDecision { Continue, Cancelled, Converged, Stopped };
/// Rank 0's decision on every process (one broadcast): cancelled wins over
/// stopping; `converged` says whether a stop is convergence.
StopDecision agree_on_stop(const Communicator& comm, bool cancelled, bool stop, bool converged);

/// One process: every collective is the identity.
const Communicator& serial_communicator();

/// Runs `body` on every process and turns an exception on any of them into the
/// same exception on all (check()). For the steps that read or validate each
/// process's own part of the input.
template <class Body>
void collectively(const Communicator& comm, Body&& body) {
  std::exception_ptr error;
  try {
    body();
  } catch (...) {
    error = std::current_exception();
  }
  comm.check(error);
}

/// A contiguous block of rows [first, first + count).
struct RowBlock {
  std::size_t first = 0;
  std::size_t count = 0;
};

/// Balanced blocks of `total` rows over `size` processes, in rank order: the first
/// total % size processes get one row more. Blocks may be empty when size > total.
RowBlock row_block(std::size_t total, int rank, int size);
std::vector<RowBlock> row_blocks(std::size_t total, int size);

/// This process's place in a row-distributed matrix whose blocks lie in rank order.
struct RowLayout {
  std::size_t first = 0;  ///< Global index of this process's first row.
  std::size_t count = 0;  ///< Rows on this process.
  std::size_t total = 0;  ///< Rows on all processes.
};
/// Collective: every process gives its own row count.
RowLayout row_layout(const Communicator& comm, std::size_t local_rows);
/// Collective: InputError on every process when some process holds no rows (more
/// processes than rows); `what` names the data and `hint` says what to change.
void require_rows_on_every_process(const Communicator& comm, const RowLayout& rows, std::string_view what,
                                   std::string_view hint = "");

/// Every process's rows of a row-distributed matrix, stacked in rank order on
/// `root` (an empty matrix elsewhere). All blocks share the column count.
Eigen::MatrixXd gather_rows(const Communicator& comm, const Eigen::MatrixXd& local, int root = 0);
/// The stacked matrix on every process.
Eigen::MatrixXd gather_all_rows(const Communicator& comm, const Eigen::MatrixXd& local);

}  // namespace aptk
