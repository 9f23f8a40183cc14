#pragma once
// The executable's MPI session (docs/mpi.md): started only when this process was launched by
// mpirun (its environment names a rank), so every other use of grainlab is untouched by MPI.
#include <memory>
#include <string>

#include "parallel/communicator.hpp"

namespace grainlab {

class MpiSession {
 public:
  // Starts MPI when launched by mpirun and grainlab was built with it. Launched by mpirun with
  // more than one rank but built without MPI: InputError (every rank would run the same work).
  MpiSession(int* argc, char*** argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  bool active() const { return active_; }
  int rank() const { return rank_; }
  int size() const { return size_; }
  void barrier() const;
  // Ends every rank (after an error on one of them, so the others do not wait forever).
  [[noreturn]] void abort(int status) const;

 private:
  bool active_ = false;
  int rank_ = 0, size_ = 1;
};

// The transport of a decomposed run over MPI_COMM_WORLD (parallel/communicator.hpp). Valid while
// the session is active; its calls are made by the main thread only.
std::unique_ptr<Communicator> mpi_communicator(const MpiSession& session);

// The rank count mpirun gave this process (its environment), 1 when not launched by mpirun.
int launched_ranks();
// This process's rank in that launch (0 when not launched by one), from the environment alone.
int launched_rank();

}  // namespace grainlab
