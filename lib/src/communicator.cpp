#include "aptk/core/communicator.h"

#include <new>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;

double Communicator::sum(double value) const {
  sum(&value, 1);
  return value;
}

double Communicator::max(double value) const {
  max(&value, 1);
  return value;
}

bool Communicator::agree(bool decision) const {
  char d = decision ? 1 : 0;
  broadcast(&d, 1, 0);
  return d != 0;
}

StopDecision agree_on_stop(const Communicator& comm, bool cancelled, bool stop, bool converged) {
  StopDecision d = cancelled ? StopDecision::Cancelled
                   : stop    ? (converged ? StopDecision::Converged : StopDecision::Stopped)
                             : StopDecision::Continue;
  comm.broadcast(&d, sizeof d, 0);
  return d;
}

void Communicator::broadcast(std::string& text, int root) const {
  std::uint64_t length = text.size();
  broadcast(&length, sizeof length, root);
  text.resize(length);
  broadcast(text.data(), length, root);
}

namespace {

// The kinds of exception check() carries from one process to all.
enum class ErrorKind : int { Input = 1, Io, Numerical, Device, Cancelled, OutOfMemory, Other };

ErrorKind classify(std::exception_ptr error, std::string& message) {
  try {
    std::rethrow_exception(error);
  } catch (const InputError& e) {
    message = e.what();
    return ErrorKind::Input;
  } catch (const IoError& e) {
    message = e.what();
    return ErrorKind::Io;
  } catch (const NumericalError& e) {
    message = e.what();
    return ErrorKind::Numerical;
  } catch (const DeviceError& e) {
    message = e.what();
    return ErrorKind::Device;
  } catch (const Cancelled& e) {
    message = e.what();
    return ErrorKind::Cancelled;
  } catch (const std::bad_alloc&) {
    message = "out of memory";
    return ErrorKind::OutOfMemory;
  } catch (const std::exception& e) {
    message = e.what();
    return ErrorKind::Other;
  } catch (...) {
    message = "unknown exception";
    return ErrorKind::Other;
  }
}

[[noreturn]] void throw_kind(ErrorKind kind, const std::string& message) {
  switch (kind) {
    case ErrorKind::Input: throw InputError(message);
    case ErrorKind::Io: throw IoError(message);
    case ErrorKind::Numerical: throw NumericalError(message);
    case ErrorKind::Device: throw DeviceError(message);
    case ErrorKind::Cancelled: throw Cancelled(message);
    case ErrorKind::OutOfMemory: throw std::bad_alloc();
    case ErrorKind::Other: break;
  }
  throw std::runtime_error(message);
}

}  // namespace

void Communicator::check(std::exception_ptr error) const {
  if (size() == 1) {
    if (error) std::rethrow_exception(error);
    return;
  }
  // The lowest failing rank r reports size - r, the largest such value.
  const double code = max(error ? double(size() - rank()) : 0.0);
  if (code == 0) return;
  const int root = size() - int(code);
  std::string message;
  int kind = 0;
  if (rank() == root) kind = int(classify(error, message));
  broadcast(&kind, sizeof kind, root);
  broadcast(message, root);
  throw_kind(ErrorKind(kind), concat("rank ", root, " of ", size(), ": ", message));
}

namespace {

class SerialCommunicator final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void sum(double*, std::size_t) const override {}
  void max(double*, std::size_t) const override {}
  void broadcast(void*, std::size_t, int) const override {}
  std::vector<double> gather_all(std::span<const double> local) const override {
    return {local.begin(), local.end()};
  }
  std::vector<double> gather(std::span<const double> local, int) const override {
    return {local.begin(), local.end()};
  }
  std::uint64_t bytes_sent() const override { return 0; }
};

Eigen::MatrixXd stack_rows(std::vector<double> row_major, Eigen::Index cols) {
  if (cols == 0) return {};
  const Eigen::Index rows = Eigen::Index(row_major.size()) / cols;
  return Eigen::Map<const Eigen::MatrixXd>(row_major.data(), cols, rows).transpose();
}

}  // namespace

const Communicator& serial_communicator() {
  static const SerialCommunicator serial;
  return serial;
}

RowBlock row_block(std::size_t total, int rank, int size) {
  APTK_CHECK(size >= 1 && rank >= 0 && rank < size, "rank ", rank, " of ", size);
  const std::size_t base = total / std::size_t(size), extra = total % std::size_t(size), r = std::size_t(rank);
  return {r * base + std::min(r, extra), base + (r < extra ? 1 : 0)};
}

std::vector<RowBlock> row_blocks(std::size_t total, int size) {
  std::vector<RowBlock> blocks;
  for (int r = 0; r < size; ++r) blocks.push_back(row_block(total, r, size));
  return blocks;
}

RowLayout row_layout(const Communicator& comm, std::size_t local_rows) {
  const double mine = double(local_rows);
  const std::vector<double> counts = comm.gather_all({&mine, 1});
  RowLayout layout;
  layout.count = local_rows;
  for (int r = 0; r < comm.size(); ++r) {
    if (r < comm.rank()) layout.first += std::size_t(counts[std::size_t(r)]);
    layout.total += std::size_t(counts[std::size_t(r)]);
  }
  return layout;
}

void require_rows_on_every_process(const Communicator& comm, const RowLayout& rows, std::string_view what,
                                   std::string_view hint) {
  if (comm.size() == 1 || comm.max(rows.count == 0 ? 1.0 : 0.0) == 0) return;
  throw InputError(concat(what, ": ", rows.total, " rows over ", comm.size(),
                          " processes leave a process without any; run at most ", rows.total, " processes",
                          hint.empty() ? "" : ", or ", hint));
}

Eigen::MatrixXd gather_rows(const Communicator& comm, const Eigen::MatrixXd& local, int root) {
  const Eigen::MatrixXd t = local.transpose();  // each row contiguous
  std::vector<double> all = comm.gather({t.data(), std::size_t(t.size())}, root);
  if (comm.rank() != root) return {};
  return stack_rows(std::move(all), local.cols());
}

Eigen::MatrixXd gather_all_rows(const Communicator& comm, const Eigen::MatrixXd& local) {
  const Eigen::MatrixXd t = local.transpose();
  return stack_rows(comm.gather_all({t.data(), std::size_t(t.size())}), local.cols());
}

}  // namespace aptk
