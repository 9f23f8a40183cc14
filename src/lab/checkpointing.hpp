#pragma once
// Checkpoints of a lab test's run (docs/checkpoints.md): when to write one, writing it (keeping
// the last K), finding the one to continue from, and the stop requests of SIGINT and SIGTERM.
//
// A driver that supports checkpoints describes its loop state with one archive function and
// calls, at each history sample, `if (ck.due(sys)) ck.write(sys, out, state)`. A resumed driver
// first rebuilds what the scenario alone determines (its walls, its constants), then takes the
// system, the outputs and its loop state from resume_point() and goes on from there.
#include <chrono>
#include <csignal>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "io/scenario.hpp"
#include "lab/outputs.hpp"
#include "lab/runner.hpp"
#include "physics/system.hpp"

namespace grainlab {

// Thrown after the checkpoint of a stop request (SIGINT, SIGTERM) is written: the run ends with
// its outputs flushed, resumable with --resume.
class Interrupted : public RunError {
 public:
  Interrupted(const std::string& what, int signal, std::string checkpoint)
      : RunError(what), signal_(signal), checkpoint_(std::move(checkpoint)) {}
  int signal() const { return signal_; }
  const std::string& checkpoint() const { return checkpoint_; }

 private:
  int signal_;
  std::string checkpoint_;
};

// Installs the SIGINT/SIGTERM handlers of `grainlab run`. While a checkpointing driver runs, the
// first signal asks it to stop at its next history sample with a checkpoint; a second signal, or
// a signal while no such driver runs, ends the process at once (the default action).
void install_stop_handlers();

class RunCheckpoints {
 public:
  // Finds the checkpoint to continue from: opt.restart_file, or with opt.resume the newest intact
  // one in opt.out_dir/checkpoints (damaged ones are skipped with a warning). InputError when
  // the checkpoint does not belong to this scenario or driver, or none is found.
  RunCheckpoints(const Scenario& sc, const RunOptions& opt, std::string driver);
  ~RunCheckpoints();
  RunCheckpoints(const RunCheckpoints&) = delete;
  RunCheckpoints& operator=(const RunCheckpoints&) = delete;

  bool resuming() const { return resume_.has_value(); }
  const Checkpoint& resume_point() const { return *resume_; }
  // The outputs state to hand to RunOutputs (null for a new run).
  const std::string* outputs_state() const { return resume_ ? &resume_->outputs : nullptr; }
  // Restores the checkpoint's system.
  void restore_system(System& sys) const;

  // From now on (the test's loop), SIGINT and SIGTERM ask for a checkpoint and a stop instead of
  // ending the process (before: the specimen's genesis, which a signal simply ends).
  void accept_stop_requests();
  // Whether a checkpoint is due now: by steps or wall time since the last one, or a stop request.
  bool due(const System& sys) const;
  // Writes a checkpoint (and deletes those beyond the last `keep`); throws Interrupted after it
  // when a stop was requested.
  void write(const System& sys, RunOutputs& out, const std::string& driver_state);
  bool at_end() const { return settings_.at_end && enabled_; }
  std::int64_t written() const { return written_; }

 private:
  CheckpointSettings settings_;
  std::string dir_, driver_, scenario_name_;
  std::uint64_t fingerprint_ = 0;
  bool enabled_ = false;
  std::optional<Checkpoint> resume_;
  std::int64_t last_step_ = 0;
  std::chrono::steady_clock::time_point last_time_;
  std::int64_t written_ = 0;
  bool armed_ = false;
};

}  // namespace grainlab
