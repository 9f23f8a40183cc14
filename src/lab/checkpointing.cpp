#include "lab/checkpointing.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "grainlab/version.hpp"

namespace grainlab {

namespace {

// The only process-wide state: what a signal handler may touch.
volatile std::sig_atomic_t g_stop_signal = 0;
std::atomic<int> g_checkpointing_drivers{0};
std::atomic<bool> g_stepping_began{false};

extern "C" void on_stop_signal(int sig) {
  if (g_checkpointing_drivers.load() == 0 || g_stop_signal != 0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_stop_signal = sig;
}

InputError foreign(const std::string& path, const std::string& why) {
  Diagnostic d;
  d.file = path;
  d.message = why;
  return InputError(d);
}

}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

RunCheckpoints::RunCheckpoints(const Scenario& sc, const RunOptions& opt, std::string driver)
    : settings_(sc.checkpoint), dir_(opt.write_outputs ? opt.out_dir : ""), driver_(std::move(driver)),
      scenario_name_(sc.name), fingerprint_(sc.fingerprint) {
  enabled_ = !dir_.empty() && (settings_.every_steps > 0 || settings_.every_seconds > 0 || settings_.at_end);
  last_time_ = std::chrono::steady_clock::now();
  std::string path = opt.restart_file;
  if (opt.resume && path.empty()) {
    const auto files = list_checkpoints(opt.out_dir);
    for (auto it = files.rbegin(); it != files.rend(); ++it) {
      try {
        resume_ = read_checkpoint(*it);
        path = *it;
        break;
      } catch (const InputError& e) {
        std::fprintf(stderr, "grainlab: warning: skipping %s\n", e.what());
      }
    }
    if (!resume_) {
      // A run stopped before its first checkpoint (while a spring network's packing relaxed, an
      // SVE was cut, or a lab test's genesis packed) has nothing to continue: it starts from the
      // beginning, which gives the outputs it would have given (a lab test's genesis continues
      // from its own checkpoints, labtest.cpp). A folder that holds no run is an error.
      namespace fs = std::filesystem;
      const std::string& d = opt.out_dir;
      const bool a_run = fs::exists(d + "/history.csv.part") || fs::exists(d + "/history.csv") || fs::exists(d + "/genesis") ||
                         fs::exists(d + "/checkpoints");
      if (!a_run)
        throw foreign(d, "holds no run to continue (no checkpoints, no history.csv.part); run without --resume to start one there");
      if (fs::exists(d + "/summary.json"))
        throw foreign(d + "/checkpoints", "no intact checkpoint to continue from, and the run in this folder finished "
                                          "(summary.json): run without --resume to run it again");
      const bool own_genesis = sc.specimen && !sc.specimen->genesis.empty() && fs::exists(d + "/genesis");
      if (!own_genesis)
        std::fprintf(stderr, "grainlab: note: %s has no intact checkpoint (the run stopped before its first): it starts from the "
                             "beginning and gives the outputs it would have given\n",
                     d.c_str());
    }
  } else if (!path.empty()) {
    resume_ = read_checkpoint(path);
  }
  if (!resume_) return;
  source_ = path;
  try {
    RunOutputs::check_state(resume_->outputs);
  } catch (const ArchiveError& e) {
    refuse_damaged(e.what());
  }
  const CheckpointHeader& h = resume_->header;
  std::string why;
  if (h.driver != driver_)
    why = fmt::format("it is a checkpoint of a {} run, and this scenario runs a {} test", h.driver, driver_);
  else if (h.fingerprint != fingerprint_)
    why = fmt::format("it was written by scenario '{}' as it was then; this scenario ('{}') differs from it in some key "
                      "outside [checkpoint] (or in a --set override), so its physics would not continue",
                      h.scenario, sc.name);
  else if (h.version != kVersion)
    why = fmt::format("it was written by grainlab {}, and this is grainlab {}", h.version, kVersion);
  if (!why.empty()) throw foreign(path, "cannot be continued: " + why);
  if (h.revision != kGitRevision)
    std::fprintf(stderr, "grainlab: note: %s was written by revision %s; this is %s\n", path.c_str(), h.revision.c_str(),
                 kGitRevision);
  last_step_ = h.step;
}

RunCheckpoints::~RunCheckpoints() {
  if (armed_) --g_checkpointing_drivers;
}

void RunCheckpoints::accept_stop_requests() {
  if (!armed_) ++g_checkpointing_drivers;
  armed_ = true;
  g_stepping_began = true;
}

bool RunCheckpoints::stepping_began() { return g_stepping_began; }

void RunCheckpoints::refuse_damaged(const std::string& why) const { throw foreign(source_, "not a usable checkpoint: " + why); }

void RunCheckpoints::restore_system(System& sys) const {
  const std::string_view bytes = resume_->system_bytes();
  ByteReader r(bytes.data(), bytes.size(), "the checkpoint's system section");
  try {
    sys.load_state(r);
  } catch (const ArchiveError& e) {
    refuse_damaged(e.what());
  }
  // The header says where the run was; the system section must agree with it to the bit.
  const CheckpointHeader& h = resume_->header;
  if (sys.step != h.step || std::memcmp(&sys.time, &h.time, sizeof(double)) != 0)
    refuse_damaged(fmt::format("its header says step {} at t = {:.17g} s, and its system section step {} at t = {:.17g} s", h.step,
                               h.time, sys.step, sys.time));
  if (h.threads < 1 || h.threads > 1 << 20) refuse_damaged(fmt::format("its header's thread count {} is not a count of threads", h.threads));
  // A run's checkpoint holds a whole system: ghosts belong only to the parts of a decomposition.
  for (std::uint8_t f : sys.particles.fix)
    if (f & kGhostParticle) refuse_damaged("a particle marked as the ghost of a decomposed part");
}

bool RunCheckpoints::due(const System& sys) const {
  if (g_stop_signal != 0) return true;
  if (!enabled_) return false;
  if (settings_.every_steps > 0 && sys.step - last_step_ >= settings_.every_steps) return true;
  return settings_.every_seconds > 0 &&
         std::chrono::duration<double>(std::chrono::steady_clock::now() - last_time_).count() >= settings_.every_seconds;
}

int RunCheckpoints::pending_stop() { return g_stop_signal; }

void RunCheckpoints::request_stop(int signal) {
  if (g_stop_signal == 0) g_stop_signal = signal;
}

void RunCheckpoints::written_elsewhere(std::int64_t step) {
  last_step_ = step;
  last_time_ = std::chrono::steady_clock::now();
  g_stop_signal = 0;
}

void RunCheckpoints::write(const System& sys, RunOutputs& out, const std::string& driver_state) {
  std::string path;
  if (!dir_.empty()) {
    const CheckpointHeader header{kVersion, kGitRevision, scenario_name_, driver_, fingerprint_, sys.step, sys.time,
                                  omp_get_max_threads()};
    path = checkpoint_path(dir_, sys.step);
    write_checkpoint(path, header, sys, out.save_state(), driver_state);
    // Older checkpoints beyond the last `keep` go once the new one is complete.
    const auto files = list_checkpoints(dir_);
    for (std::size_t k = 0; k + static_cast<std::size_t>(settings_.keep) < files.size(); ++k) {
      std::error_code ec;
      std::filesystem::remove(files[k], ec);
    }
  }
  last_step_ = sys.step;
  last_time_ = std::chrono::steady_clock::now();
  if (const int sig = g_stop_signal; sig != 0) {
    g_stop_signal = 0;
    throw Interrupted(fmt::format("stopped by {} at step {}{}", sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "a signal",
                                  sys.step, path.empty() ? "" : "; checkpoint " + path),
                      sig, path);
  }
}

}  // namespace grainlab
