#pragma once
// The output folder of a run (docs/outputs.md): history.csv and breaks.csv streamed (complete
// under their final names only when the run ends), VTU snapshots with their .pvd series, and at
// the end summary.json, scenario.toml and report.html. Nothing is created when disabled.
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/atomic_file.hpp"
#include "io/scenario.hpp"
#include "io/vtu.hpp"
#include "physics/system.hpp"

namespace grainlab {

// Header of breaks.csv, shared by every test: one row per broken bond.
inline constexpr const char* kBreaksHeader =
    "step,time,x,y,z,x0,y0,z0,bond_class,failure_mode,size,strain\n";

// Peak resident memory of the process so far (bytes).
double peak_rss_bytes();
// The process's page faults served without I/O (first touches of fresh memory among them), and its
// CPU time in the kernel, so far.
struct KernelUsage {
  long minor_faults = 0;
  double system_s = 0;
};
KernelUsage kernel_usage();

// Throughput keys of summary.json: loop_time_s, steps_per_s, particle_steps_per_s (over the
// stepping loop) and wall_time_s (the whole run since `begin`).
void add_timing(nlohmann::json& summary, double loop_seconds, std::int64_t steps, std::size_t particles,
                std::chrono::steady_clock::time_point begin);

// The keys every summary.json starts with: version, scenario, units, seed, threads.
nlohmann::json summary_header(const Scenario& sc, int dimension);

class ByteWriter;
class ByteReader;

class RunOutputs {
 public:
  // `resume`: the outputs state of a checkpoint (save_state), to continue the streams of the run
  // that wrote it (cut to their lengths then) instead of starting new ones; null for a new run.
  // snapshots: sc.snapshots; bonds: sc.snapshot_bonds (the bonds block of each snapshot).
  RunOutputs(std::string dir, bool enabled, bool snapshots, const std::string* resume = nullptr, bool bonds = true);
  bool enabled() const { return enabled_; }
  const std::string& dir() const { return dir_; }

  void history_header(const std::vector<std::string>& columns);
  void history_row(const std::string& row);
  void breaks_rows(const std::string& rows);
  // Writes the three (or four, with bonds) snapshot blocks and adds them to the series.
  void snapshot(const System& sys, const std::vector<int>* crack_label = nullptr);
  // The same, with the cracks so far as a further block (cracks_<step>.vtu) of the series.
  void snapshot(const System& sys, const std::vector<CrackShape>& cracks);
  // Adds the peak memory to the summary, finishes the streams and writes summary.json,
  // scenario.toml and (if asked) report.html.
  void finish(nlohmann::json& summary, const Scenario& sc);
  std::int64_t snapshots() const { return snapshots_; }
  bool resumed() const { return resumed_; }
  // Flushes the streams to disk and records their lengths and the snapshot series.
  std::string save_state();
  // Whether `state` (a checkpoint's outputs section) reads as save_state wrote it: ArchiveError
  // with what is wrong when not.
  static void check_state(const std::string& state);
  std::int64_t last_snapshot_step() const { return last_snapshot_step_; }

 private:
  std::string dir_;
  bool enabled_, snapshots_on_, bonds_on_;
  StreamingFile history_, breaks_;
  PvdSeries pvd_;
  std::int64_t snapshots_ = 0, last_snapshot_step_ = -1;
  bool resumed_ = false;
};

}  // namespace grainlab
