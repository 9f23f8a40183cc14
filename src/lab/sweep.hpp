#pragma once
// Parameter studies: a base scenario and a product of parameter values, one output folder per
// case, a sweep summary, and resumption (a case whose summary.json exists is not run again).
// For triaxial studies the summary also pairs TXE with TXC at equal parameters and reports the
// ratios of yield and peak shear stress (seed 001, Figure 16). docs/lab/sweep.md.
#include <nlohmann/json.hpp>
#include <functional>
#include <string>

namespace grainlab {

struct SweepOptions {
  std::string out_dir;  // default: runs/<sweep name>
  int threads = 0;      // OpenMP threads per case (0: all cores, or cores / jobs with jobs > 1)
  // Cases at once, each its own `grainlab run` process of `executable` (1: one after another in
  // this process).
  int jobs = 1;
  std::string executable;
  // Under MPI: this process's rank of `ranks`; it runs the unfinished cases k with k mod ranks =
  // rank, then `barrier` waits for every rank, and rank 0 writes the sweep summary.
  int rank = 0, ranks = 1;
  std::function<void()> barrier;
};

nlohmann::json run_sweep(const std::string& sweep_file, const SweepOptions& opt);

// Whether a TOML file is a sweep file (has a [sweep] table).
bool is_sweep_file(const std::string& path);
// Validates a sweep file and every case's scenario without running; returns the case count.
std::size_t check_sweep(const std::string& sweep_file);

}  // namespace grainlab
