#pragma once
// What a decomposed run needs from its transport (docs/mpi.md): the library names these
// collective operations and the executable supplies them over MPI (app/mpi.hpp,
// MpiCommunicator), so the library itself never links MPI. Every call is collective: each rank
// makes the same calls in the same order.
#include <string>
#include <vector>

namespace grainlab {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Every rank's values (the same count from each), in rank order, on every rank.
  virtual std::vector<double> allgather(const std::vector<double>& mine) = 0;
  // Rank 0 gets every rank's bytes, its own included, in rank order; the others get nothing.
  virtual std::vector<std::string> gather(std::string mine) = 0;
  // Rank 0 passes one buffer per rank and keeps the first; the others pass nothing and get theirs.
  virtual std::string scatter(std::vector<std::string> parts) = 0;
  // Rank 0's bytes to every rank (the others' argument is ignored).
  virtual std::string broadcast(std::string bytes) = 0;
  // Every rank to every rank: send[q] goes to rank q (send has one entry per rank, empty ones
  // included); the result's entry q is what rank q sent this one (its own entry passed through).
  virtual std::vector<std::string> alltoall(std::vector<std::string> send) = 0;
  // Point to point, all ranks at once: send[q] goes to rank q, and recv[q], which the caller has
  // sized to what rank q sends it, is filled from q. Empty entries are neither sent nor awaited.
  virtual void exchange(const std::vector<std::vector<double>>& send, std::vector<std::vector<double>>& recv) = 0;
};

}  // namespace grainlab
