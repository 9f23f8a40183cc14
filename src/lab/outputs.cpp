#include "lab/outputs.hpp"

#include <fmt/format.h>

#include <filesystem>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "grainlab/version.hpp"
#include "report/report.hpp"

#include <omp.h>
#include <sys/resource.h>

namespace grainlab {

nlohmann::json summary_header(const Scenario& sc, int dimension) {
  nlohmann::json s;
  s["grainlab_version"] = kVersion;
  s["git_revision"] = kGitRevision;
  s["scenario"] = sc.name;
  s["scenario_file"] = sc.file;
  s["description"] = sc.description;
  s["dimension"] = dimension;
  s["units"] = sc.units;
  s["seed"] = sc.seed;
  s["threads"] = omp_get_max_threads();
  return s;
}


RunOutputs::RunOutputs(std::string dir, bool enabled, bool snapshots, const std::string* resume, bool bonds)
    : dir_(std::move(dir)), enabled_(enabled), snapshots_on_(snapshots), bonds_on_(bonds), pvd_(dir_ + "/snapshots/series.pvd") {
  resumed_ = resume != nullptr;
  std::uint64_t history_bytes = 0, breaks_bytes = 0;
  if (resume) {
    ByteReader r(resume->data(), resume->size(), "the checkpoint's outputs section");
    bool was_enabled = false;
    r(was_enabled, history_bytes, breaks_bytes, snapshots_, last_snapshot_step_, pvd_.entries());
    if (was_enabled != enabled_)
      throw InputError(Diagnostic{dir_, 0, 0, "", "",
                                  fmt::format("cannot continue: the checkpoint was written by a run {} outputs",
                                              was_enabled ? "with" : "without")});
  }
  if (!enabled_) return;
  std::error_code ec;
  std::filesystem::create_directories(dir_ + "/snapshots", ec);
  if (ec)
    throw InputError(Diagnostic{"", 0, 0, "--out", dir_, fmt::format("cannot create the output folder's snapshots/: {}", ec.message())});
  if (resume) {
    // The rows written after the checkpoint are cut: the continued run writes them again. A
    // folder whose streams are missing or shorter than the checkpoint says is not that run's.
    try {
      history_.reopen(dir_ + "/history.csv", history_bytes);
      breaks_.reopen(dir_ + "/breaks.csv", breaks_bytes);
    } catch (const RunError& e) {
      throw InputError(Diagnostic{dir_, 0, 0, "", "", fmt::format("cannot continue the run here: {}", e.what())});
    }
    if (!pvd_.entries().empty()) pvd_.write();
    return;
  }
  history_.open(dir_ + "/history.csv");
  breaks_.open(dir_ + "/breaks.csv");
  breaks_.write(kBreaksHeader);
}

void RunOutputs::check_state(const std::string& state) {
  ByteReader r(state.data(), state.size(), "the checkpoint's outputs section");
  bool enabled = false;
  std::uint64_t history_bytes = 0, breaks_bytes = 0;
  std::int64_t snapshots = 0, last_step = -1;
  PvdSeries pvd("");
  r(enabled, history_bytes, breaks_bytes, snapshots, last_step, pvd.entries());
  if (snapshots < 0 || history_bytes > (std::uint64_t{1} << 50) || breaks_bytes > (std::uint64_t{1} << 50))
    throw ArchiveError("the checkpoint's outputs section holds a negative snapshot count or an impossible stream length");
}

std::string RunOutputs::save_state() {
  ByteWriter w;
  const std::uint64_t history_bytes = history_.sync(), breaks_bytes = breaks_.sync();
  w(enabled_, history_bytes, breaks_bytes, snapshots_, last_snapshot_step_, pvd_.entries());
  return w.take();
}

void RunOutputs::history_header(const std::vector<std::string>& columns) {
  if (!enabled_ || resumed_) return;
  std::string h;
  for (std::size_t k = 0; k < columns.size(); ++k) h += (k ? "," : "") + columns[k];
  history_.write(h + "\n");
}

void RunOutputs::history_row(const std::string& row) {
  if (enabled_) history_.write(row + "\n");
}

void RunOutputs::breaks_rows(const std::string& rows) {
  if (enabled_ && !rows.empty()) breaks_.write(rows);
}

void RunOutputs::snapshot(const System& sys, const std::vector<int>* crack_label) {
  if (!enabled_ || !snapshots_on_ || last_snapshot_step_ == sys.step) return;
  pvd_.add(sys.time, write_snapshot(sys, dir_ + "/snapshots", sys.step, crack_label, bonds_on_));
  ++snapshots_;
  last_snapshot_step_ = sys.step;
}

void RunOutputs::snapshot(const System& sys, const std::vector<CrackShape>& cracks) {
  if (!enabled_ || !snapshots_on_ || last_snapshot_step_ == sys.step) return;
  std::vector<std::string> files = write_snapshot(sys, dir_ + "/snapshots", sys.step, nullptr, bonds_on_);
  const std::string name = fmt::format("cracks_{:09d}.vtu", sys.step);
  write_cracks_vtu(dir_ + "/snapshots/" + name, sys.dim, cracks, &sys);
  files.push_back(name);
  pvd_.add(sys.time, files);
  ++snapshots_;
  last_snapshot_step_ = sys.step;
}

void add_timing(nlohmann::json& s, double loop_s, std::int64_t steps, std::size_t particles,
                std::chrono::steady_clock::time_point begin) {
  s["loop_time_s"] = loop_s;
  s["steps_per_s"] = loop_s > 0 ? static_cast<double>(steps) / loop_s : 0.0;
  s["particle_steps_per_s"] = loop_s > 0 ? static_cast<double>(steps) * static_cast<double>(particles) / loop_s : 0.0;
  s["wall_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
}

double peak_rss_bytes() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) * 1024.0;
}

KernelUsage kernel_usage() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return {ru.ru_minflt, static_cast<double>(ru.ru_stime.tv_sec) + 1e-6 * static_cast<double>(ru.ru_stime.tv_usec)};
}

void RunOutputs::finish(nlohmann::json& summary, const Scenario& sc) {
  summary["peak_memory_bytes"] = peak_rss_bytes();
  if (summary.contains("particles") && summary["particles"].get<double>() > 0)
    summary["peak_memory_bytes_per_particle"] = peak_rss_bytes() / summary["particles"].get<double>();
  if (!enabled_) return;
  history_.finish();
  breaks_.finish();
  write_file_atomic(dir_ + "/summary.json", summary.dump(2) + "\n");
  if (!sc.source_text.empty()) write_file_atomic(dir_ + "/scenario.toml", sc.source_text);
  // The run's results are written: a report that cannot be drawn costs the page, not the run.
  if (sc.report) try {
      write_report(dir_);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "grainlab: warning: report.html not written (%s); the results are in %s (grainlab report %s retries)\n",
                   e.what(), dir_.c_str(), dir_.c_str());
    }
}

}  // namespace grainlab
