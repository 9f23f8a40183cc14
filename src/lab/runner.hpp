#pragma once
// Drives a scenario from its parsed form to its outputs: builds the system, chooses the time
// step, steps until a stop condition, and writes summary.json, history.csv, breaks.csv,
// snapshots/ and report.html into the output folder (docs/outputs.md).
#include <nlohmann/json.hpp>
#include <string>

#include "io/scenario.hpp"
#include "physics/system.hpp"

namespace grainlab {

class Communicator;

struct RunOptions {
  std::string out_dir;   // created if missing
  int threads = 0;       // 0: leave OpenMP's default
  bool write_outputs = true;
  // Continue from a checkpoint (docs/checkpoints.md): this file, or with `resume` the newest good
  // one in out_dir/checkpoints.
  std::string restart_file;
  bool resume = false;
  // The ranks one specimen is decomposed over (docs/mpi.md); null or one rank: this process
  // alone. Only spring-network scenarios run decomposed; rank 0 writes the outputs.
  Communicator* comm = nullptr;
  // `grainlab check`: the run's own set-up and validation (the specimen read and carved, the
  // walls, the time step), then a return before the first step with what was set up, writing
  // nothing. A specimen that the test's genesis scenario makes is not made: that scenario is
  // validated instead.
  bool check_only = false;
};

struct Prepared {
  System system;
  Real critical_dt = 0.0;  // estimate (s)
};

// Builds the system and sets its time step. Throws InputError when the scenario cannot be set up
// (a cloud that does not fit, a time step above the critical estimate, ...).
Prepared prepare(const Scenario& sc);
// Sets the system's time step from the scenario (a given dt, or safety x the critical estimate
// of the system as it is) and records the estimate. InputError if a given dt exceeds it.
void choose_time_step(Prepared& p, const Scenario& sc);

// Runs the scenario; returns the summary (also written to summary.json when writing outputs).
// Throws RunError on a failure while running; outputs written so far stay complete.
nlohmann::json run_scenario(const Scenario& sc, const RunOptions& opt, System* final_state = nullptr);

}  // namespace grainlab
