#pragma once
#include <array>
#include <string>

#include "parallel/communicator.hpp"

namespace grainlab {

struct BenchOptions {
  std::string name;
  long n = 0;       // particles (0: the workload's default)
  long steps = 0;   // timed steps (0: default)
  int threads = 0;  // 0: OpenMP default
  std::string data_file;   // spring_network: read the specimen from this LAMMPS data file
  std::string write_data;  // spring_network: write the specimen it made to this LAMMPS data file
  std::array<int, 3> replicate{1, 1, 1};  // spring_network: copies of the specimen along x, y, z
  std::string checkpoint;  // write a checkpoint of the final state here and time it (docs/checkpoints.md)
  bool scalar_bonds = false;  // step spring bonds by the scalar kernel even where the CPU has AVX-512
  bool scalar_pairs = false;  // the same for the linear contacts
};

// Runs a named benchmark workload and prints its set-up and, last, the line
// particle_steps_per_s=<x> particles=<N> steps=<S> threads=<T> bytes_per_particle=<peak RSS / N>.
int run_bench(const BenchOptions& opt);

// The spring_network workload decomposed over the ranks of `comm` (docs/mpi.md): rank 0 makes
// the specimen and prints per-rank particles, ghosts and memory, then the same last line with
// ranks=<R> and engine_bytes_per_particle (the parts' engine memory over all ranks / N).
int run_bench_ranks(const BenchOptions& opt, Communicator& comm);

}  // namespace grainlab
