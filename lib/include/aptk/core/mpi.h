// MPI for aptk's distributed algorithms, in builds made with -DAPTK_WITH_MPI=ON
// (aptk/core/version.h defines APTK_WITH_MPI to 1 there). Without MPI the
// functions below still link: launched() is false and Session refuses to start.
//
//   int main(int argc, char** argv) {
//     aptk::mpi::Session mpi(argc, argv);      // MPI_Init when started by mpirun
//     const aptk::Communicator& comm = mpi.world();   // serial_communicator() otherwise
//     ...
//   }
#pragma once

#include "aptk/core/communicator.h"

namespace aptk::mpi {

/// True when this build has MPI.
bool built_with_mpi() noexcept;
/// True when this process was started by an MPI launcher (mpirun, mpiexec, srun)
/// in a build with MPI. Read from the launcher's environment, before MPI starts.
bool launched() noexcept;

/// MPI_Init_thread (funneled: aptk calls MPI from the thread that owns the
/// computation; OpenMP threads only compute) when launched(), MPI_Finalize at the
/// end. Without a launcher it starts nothing and world() is serial_communicator().
/// In a build without MPI started by a launcher with several processes, it throws
/// InputError (each process would run the whole job).
class Session {
 public:
  Session(int& argc, char**& argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// MPI_COMM_WORLD, or the serial communicator when MPI was not started.
  const Communicator& world() const;
  bool active() const { return active_; }
  /// Ends every process of the job (MPI_Abort): for errors that leave a collective half done.
  [[noreturn]] void abort(int code) const;
  /// After an error on this process: returns when every process reaches this call
  /// within `seconds` (the error was collective, the job can end normally), and
  /// aborts the job with `code` otherwise, so that no process waits forever.
  void settle_error(int code, double seconds = 10) const;

 private:
  bool active_ = false;
};

}  // namespace aptk::mpi
