#pragma once
// Runs of `grainlab` as processes of their own, at most `jobs` at once: the cases of a sweep, the
// genesis and lab tests of a calibration's evaluations.
//
// The processes share the caller's process group, so a Ctrl-C at the terminal reaches each of
// them once (each writes a checkpoint and stops); SIGTERM sent to the caller alone is passed on
// to them. After either, no further job starts, and run() throws Interrupted once the running
// ones have ended. A job whose caller dies (SIGKILL) gets SIGTERM (GRAINLAB_SWEEP_PARENT names
// the caller; `grainlab run` sets its parent-death signal from it), so no job runs on unattended.
#include <string>
#include <vector>

namespace grainlab {

struct ProcessJob {
  std::string name;               // for the messages
  std::vector<std::string> args;  // the arguments after the executable
  std::string log;                // stdout and stderr are appended here
};

struct ProcessResult {
  int status = 0;  // exit status (128 + signal when killed)
};

// Runs every job with `executable`, at most `jobs` at once, in order of the list; `what` names
// the caller in messages ("sweep", "calibration"). Returns each job's result, in the list's order.
std::vector<ProcessResult> run_processes(const std::string& executable, const std::vector<ProcessJob>& list, int jobs,
                                         const std::string& what);

}  // namespace grainlab
