#pragma once
// The output folder of a run, taken for the run's whole life (docs/outputs.md, "The run folder").
//
// One process writes a folder at a time: the folder holds `.grainlab.lock`, locked (flock) by
// the run that writes it and holding that run's process id. A second run given the same folder
// is refused while the first lives; the kernel drops the lock of a process that dies, however it
// dies, so the lock file a killed run leaves behind is recognised (no process holds it) and taken
// over. A refusal of bad input found after the folder was taken (exit status 2) removes what
// the run wrote, so that such a run leaves the folder as it found it.
#include <string>
#include <vector>

namespace grainlab {

class RunFolder {
 public:
  static constexpr const char* kLockName = ".grainlab.lock";

  // Creates `dir` (and its parents) when missing and locks it. InputError (exit 2) when the
  // folder cannot be made or written, or another process holds its lock. Temporary files of
  // atomic writes (`*.tmp-<pid>`) whose process no longer runs are removed: a run killed while
  // writing leaves them.
  explicit RunFolder(std::string dir);
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::string& dir() const { return dir_; }
  // Whether the lock file was there, unheld, when this run took the folder (a run was killed).
  bool stale_lock() const { return stale_; }
  // Stale temporary files removed when the folder was taken.
  std::size_t stale_temporaries() const { return removed_tmp_; }
  // Removes every file and folder under dir that was not there when the folder was taken (the
  // folder itself too when this run made it).
  void discard_new();

 private:
  std::string dir_;
  int fd_ = -1;
  bool created_ = false, stale_ = false;
  std::size_t removed_tmp_ = 0;
  std::vector<std::string> before_;  // sorted paths relative to dir_
};

}  // namespace grainlab
