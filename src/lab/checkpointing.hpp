#pragma once
// Checkpoints of a lab test's run (docs/checkpoints.md): when to write one, writing it (keeping
// the last K), finding the one to continue from, and the stop requests of SIGINT and SIGTERM.
//
// A driver that supports checkpoints describes its loop state with one archive function and
// calls ck.sample(sys, out, loop) at each history sample. A resumed driver first rebuilds what
// the scenario and the specimen alone determine (its walls, its constants), then takes the
// system and its loop state from ck.restore(sys, loop), the outputs from outputs_state(), and
// goes on from there.
#include <chrono>
#include <csignal>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/archive.hpp"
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
  // Restores the system and the driver's loop state (one archive() describes it).
  template <class Loop>
  void restore(System& sys, Loop& loop) const {
    restore_system(sys);
    const std::string& d = resume_->driver;
    ByteReader r(d.data(), d.size(), "the checkpoint's " + driver_ + " section");
    try {
      r(loop);
    } catch (const ArchiveError& e) {
      refuse_damaged(e.what());
    }
  }

  // A new run's start: neighbour lists, the time step (safety x the critical estimate) and the
  // initial forces; a resumed run's: the checkpoint's system and loop state.
  template <class Loop>
  void start(System& sys, Loop& loop, Real safety) const {
    if (resuming()) {
      restore(sys, loop);
      return;
    }
    sys.build_neighbors();
    sys.integration.dt = sys.safe_time_step(safety);
    sys.start();
  }

  // From now on (the test's loop), SIGINT and SIGTERM ask for a checkpoint and a stop instead of
  // ending the process (before: the specimen's genesis, which a signal simply ends).
  void accept_stop_requests();
  // Whether any driver of this process has begun its loop (accept_stop_requests): from then on a
  // run has results worth keeping, whatever stops it.
  static bool stepping_began();
  // Whether a checkpoint is due now: by steps or wall time since the last one, or a stop request.
  bool due(const System& sys) const;
  // Writes a checkpoint (and deletes those beyond the last `keep`); throws Interrupted after it
  // when a stop was requested.
  void write(const System& sys, RunOutputs& out, const std::string& driver_state);
  template <class Loop>
  void write_loop(const System& sys, RunOutputs& out, Loop& loop) {
    ByteWriter w;
    w(loop);
    write(sys, out, w.take());
  }
  // At a history sample: a checkpoint if one is due.
  template <class Loop>
  void sample(const System& sys, RunOutputs& out, Loop& loop) {
    if (due(sys)) write_loop(sys, out, loop);
  }
  // After the loop: the final checkpoint if [checkpoint] asks for one.
  template <class Loop>
  void finish(const System& sys, RunOutputs& out, Loop& loop) {
    if (at_end()) write_loop(sys, out, loop);
  }
  bool at_end() const { return settings_.at_end && enabled_; }
  // For a run decomposed over ranks, whose rank 0 alone writes: the stop signal this process
  // has received (0: none), a stop asked for on its behalf (another rank's signal), and the
  // bookkeeping of a checkpoint another rank has written at `step`.
  static int pending_stop();
  static void request_stop(int signal);
  void written_elsewhere(std::int64_t step);
  bool enabled() const { return enabled_; }

 private:
  [[noreturn]] void refuse_damaged(const std::string& why) const;

  CheckpointSettings settings_;
  std::string dir_, driver_, scenario_name_, source_;  // source_: the checkpoint file resumed
  std::uint64_t fingerprint_ = 0;
  bool enabled_ = false;
  std::optional<Checkpoint> resume_;
  std::int64_t last_step_ = 0;
  std::chrono::steady_clock::time_point last_time_;
  bool armed_ = false;
};

}  // namespace grainlab
