// grainlab command line: run, check, bench, report, docs.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <sys/prctl.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include "app/bench.hpp"
#include "app/mpi.hpp"
#include "core/error.hpp"
#include "genesis/material.hpp"
#include "grainlab/version.hpp"
#include "report/report.hpp"
#include "lab/voids_run.hpp"
#include "io/run_folder.hpp"
#include "io/scenario.hpp"
#include "io/schema.hpp"
#include "lab/calibration.hpp"
#include "lab/checkpointing.hpp"
#include "lab/compaction_run.hpp"
#include "lab/runner.hpp"
#include "lab/sweep.hpp"
#include "lab/triaxial.hpp"

#include <fmt/format.h>

using namespace grainlab;

namespace {

std::vector<Override> parse_overrides(const std::vector<std::string>& sets) {
  std::vector<Override> out;
  for (const std::string& s : sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError(Diagnostic{"--set", 0, 0, s, "", "expected key=value, e.g. --set contact.emod=1e8"});
    out.push_back({s.substr(0, eq), s.substr(eq + 1)});
  }
  return out;
}

// The run's output folder, taken for its whole run (io/run_folder.hpp), with a note when a
// run killed there left its lock or temporary files.
std::unique_ptr<RunFolder> take_run_folder(const std::string& dir, bool resume) {
  auto folder = std::make_unique<RunFolder>(dir);
  if (folder->stale_lock() && !resume)
    std::fprintf(stderr, "grainlab: note: a run in %s was killed before it finished; this run starts anew there (to continue "
                         "that one instead: grainlab run SCENARIO --resume %s)\n",
                 dir.c_str(), dir.c_str());
  if (folder->stale_temporaries() > 0)
    std::fprintf(stderr, "grainlab: note: removed %zu temporary file(s) that a killed run left in %s\n", folder->stale_temporaries(),
                 dir.c_str());
  return folder;
}

// This executable's path, for the processes of `sweep --jobs`.
std::string self_executable() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{fmt::format("grainlab {} ({}): a bonded-particle materials laboratory", kVersion, kGitRevision)};
  app.require_subcommand(1);
  app.set_version_flag("--version", fmt::format("grainlab {} ({})", kVersion, kGitRevision));

  std::string scenario_path, out_dir, report_dir;
  int threads = 0;
  std::vector<std::string> sets;
  auto* run = app.add_subcommand("run", "Run a scenario and write its outputs");
  run->add_option("scenario", scenario_path, "Scenario file (TOML)")->required();
  run->add_option("--out", out_dir, "Output folder (default: runs/<scenario name>)");
  run->add_option("--threads", threads, "OpenMP threads (default: all cores)")->check(CLI::Range(1, 1024));
  run->add_option("--set", sets, "Override a scenario key: --set key=value (TOML value)");
  std::string restart_file, resume_dir;
  run->add_option("--restart", restart_file, "Continue from this checkpoint file (docs/checkpoints.md)");
  run->add_option("--resume", resume_dir, "Continue the run in this output folder from its newest intact checkpoint");

  std::string check_path;
  std::vector<std::string> check_sets;
  auto* check = app.add_subcommand("check", "Validate a scenario without running it");
  check->add_option("scenario", check_path, "Scenario file (TOML)")->required();
  check->add_option("--set", check_sets, "Override a scenario key: --set key=value");

  BenchOptions bopt;
  auto* bench = app.add_subcommand("bench", "Run a named benchmark workload");
  bench->add_option("name", bopt.name,
                    "spring_network, bonded_rock, flat_joint_rock, granular_linear or bandwidth")->required();
  bench->add_option("--n", bopt.n, "Particles");
  bench->add_option("--steps", bopt.steps, "Timed steps");
  bench->add_option("--threads", bopt.threads, "OpenMP threads");
  bench->add_option("--data", bopt.data_file, "spring_network: LAMMPS data file (atom style bond) to run instead");
  bench->add_option("--write-data", bopt.write_data, "spring_network: write the specimen made to this LAMMPS data file");
  bench->add_option("--replicate", bopt.replicate, "spring_network: copies of the specimen along x, y, z (3 integers)")
      ->delimiter(',')->check(CLI::Range(1, 1000));
  bench->add_option("--checkpoint", bopt.checkpoint, "Write a checkpoint of the final state to this file and time it");
  bench->add_flag("--scalar-bonds", bopt.scalar_bonds,
                  "Step spring bonds by the scalar kernel even where the CPU has AVX-512 (the same results)");
  bench->add_flag("--scalar-pairs", bopt.scalar_pairs,
                  "Step linear contacts by the scalar kernel even where the CPU has AVX-512 (the same results)");

  auto* analyze = app.add_subcommand("analyze", "Analyse a saved state");
  analyze->require_subcommand(1);
  std::string voids_path;
  VoidRunOptions vopt;
  auto* voids = analyze->add_subcommand("voids", "Void population of a specimen file, a soft-grain snapshot, or a run folder "
                                                 "holding one (docs/analysis/voids.md)");
  voids->add_option("path", voids_path,
                    "*.specimen.json, a soft-grain compaction's snapshots/grains_<k>.vtu, or a folder holding either "
                    "(a compaction run folder: its last state)")
      ->required();
  voids->add_option("--cell", vopt.voids.cell,
                    "Grid spacing (m); default: a compaction run's own grid, else --cell-fraction of the smallest radius");
  voids->add_option("--cell-fraction", vopt.cell_fraction, "Grid spacing as a fraction of the smallest radius (0.1)");
  voids->add_option("--connectivity", vopt.voids.connectivity, "2D: 4 or 8; 3D: 6 or 26 (default 4 / 6)");
  voids->add_option("--a-min", vopt.voids.a_min, "Screen voids smaller than this (m^2 in 2D, m^3 in 3D); default: a compaction run's own, else 0");
  voids->add_option("--bins", vopt.bins, "Bins of the PDFs (20)");
  voids->add_option("--out", vopt.out_dir, "Output folder (default: <state's folder>/voids)");

  std::string compaction_dir;
  std::vector<std::string> compaction_sets;
  auto* compaction = analyze->add_subcommand(
      "compaction", "Repeat the void analysis and fits of a soft-grain compaction run from its saved states (docs/lab/compaction.md)");
  compaction->add_option("dir", compaction_dir, "Run output folder")->required();
  compaction->add_option("--set", compaction_sets,
                         "An analysis key: compaction.void_resolution, connectivity, screen_a_min, birth_death_a_min, "
                         "permeability_classes, pdf_bins or fit_sigma_min, as --set compaction.screen_a_min=0.01");

  auto* report = app.add_subcommand("report", "Regenerate report.html and figures/ of a run folder (sweep_report.html of a sweep folder)");
  report->add_option("dir", report_dir, "Run output folder")->required();

  std::string sweep_path, sweep_out;
  int sweep_threads = 0, sweep_jobs = 1;
  auto* sweep = app.add_subcommand("sweep", "Run a parameter study: a base scenario and a product of values");
  sweep->add_option("sweep", sweep_path, "Sweep file (TOML)")->required();
  sweep->add_option("--out", sweep_out, "Output folder (default: runs/<sweep name>)");
  sweep->add_option("--threads", sweep_threads, "OpenMP threads per case")->check(CLI::Range(1, 1024));
  sweep->add_option("--jobs", sweep_jobs, "Cases at once, each its own grainlab process (default 1: one after another)")
      ->check(CLI::Range(1, 1024));

  std::string calibration_path, calibration_out, calibration_resume;
  CalibrationOptions copt;
  auto* calibrate = app.add_subcommand("calibrate", "Find a material's micro-parameters for its measured properties (docs/calibration.md)");
  calibrate->add_option("calibration", calibration_path, "Calibration file (TOML)")->required();
  calibrate->add_option("--out", calibration_out, "Output folder (default: runs/<calibration name>)");
  calibrate->add_option("--resume", calibration_resume, "Continue the calibration in this folder where it stopped");
  calibrate->add_option("--jobs", copt.jobs, "Runs at once, each its own grainlab process (default 1)")->check(CLI::Range(1, 1024));
  calibrate->add_option("--threads", copt.threads, "OpenMP threads per run (default: cores / jobs)")->check(CLI::Range(1, 1024));

  std::string doc_name;
  auto* docs = app.add_subcommand("docs", "Print generated documentation");
  docs->add_option("name", doc_name, "scenario-reference")->required()->check(CLI::IsMember({"scenario-reference"}));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  try {
    if (*run) {
      const Scenario sc = load_scenario(scenario_path, parse_overrides(sets));
      // Decomposed over ranks: every scenario but a material genesis and a soft-grain compaction
      // (docs/mpi.md).
      const bool decomposed = !sc.genesis && !sc.soft_grains;
      if (const int ranks = launched_ranks(); ranks > 1 && !decomposed) {
        // Not decomposed over ranks yet: rank 0 runs the scenario as one process (the same
        // outputs), and the other ranks leave at once, before MPI starts, so they take no core.
        if (launched_rank() != 0) return 0;
        std::fprintf(stderr,
                     "grainlab: warning: %s is not decomposed over MPI ranks yet (docs/mpi.md): rank 0 runs it as one process and "
                     "the other %d rank(s) exit; to use them, spread a study's cases over the ranks with grainlab sweep\n",
                     sc.genesis ? "a material genesis" : "a soft-grain compaction", ranks - 1);
      } else if (ranks > 1) {
        // One specimen decomposed over the ranks (docs/mpi.md); an error on one rank ends them all.
        MpiSession mpi(&argc, &argv);
        const std::unique_ptr<Communicator> comm = mpi_communicator(mpi);
        RunOptions opt;
        opt.out_dir = out_dir.empty() ? "runs/" + sc.name : out_dir;
        opt.threads = threads;
        opt.comm = comm.get();
        if (!resume_dir.empty()) {
          if (!out_dir.empty() && out_dir != resume_dir)
            throw InputError(Diagnostic{"--resume", 0, 0, "--resume", resume_dir,
                                        fmt::format("continues the run in its own folder; --out {} names another", out_dir)});
          opt.out_dir = resume_dir;
        }
        // Rank 0 reads the checkpoint and writes every output; the others step their parts.
        if (mpi.rank() == 0) {
          opt.restart_file = restart_file;
          opt.resume = !resume_dir.empty();
        } else {
          opt.write_outputs = false;
        }
        install_stop_handlers();
        std::unique_ptr<RunFolder> folder;
        try {
          if (mpi.rank() == 0) folder = take_run_folder(opt.out_dir, opt.resume);
          const auto summary = run_scenario(sc, opt);
          if (mpi.rank() == 0)
            std::printf("grainlab: %s finished on %d ranks: %lld steps (%s) in %.2f s, %.4g steps/s; results in %s\n",
                        sc.name.c_str(), mpi.size(), static_cast<long long>(summary["steps"].get<long long>()),
                        summary["stop_reason"].get<std::string>().c_str(), summary["wall_time_s"].get<double>(),
                        summary["steps_per_s"].get<double>(), opt.out_dir.c_str());
        } catch (const Interrupted& e) {
          // Every rank stops at the same step once rank 0 has written the checkpoint.
          if (mpi.rank() == 0)
            std::fprintf(stderr, "grainlab: %s; continue with: mpirun -np %d grainlab run %s --resume %s\n", e.what(), mpi.size(),
                         scenario_path.c_str(), opt.out_dir.c_str());
          return 128 + e.signal();
        } catch (const std::exception& e) {
          std::fprintf(stderr, "error: rank %d: %s\n", mpi.rank(), e.what());
          const bool input = dynamic_cast<const InputError*>(&e) != nullptr;
          if (input && folder && !RunCheckpoints::stepping_began()) folder->discard_new();
          mpi.abort(input ? 2 : 1);
        }
        return 0;
      }
      RunOptions opt;
      opt.out_dir = out_dir.empty() ? "runs/" + sc.name : out_dir;
      opt.threads = threads;
      opt.restart_file = restart_file;
      if (!resume_dir.empty()) {
        if (!out_dir.empty() && out_dir != resume_dir)
          throw InputError(Diagnostic{"--resume", 0, 0, "--resume", resume_dir,
                                      fmt::format("continues the run in its own folder; --out {} names another", out_dir)});
        if (!restart_file.empty())
          throw InputError(Diagnostic{"--resume", 0, 0, "--resume", resume_dir, "give --resume DIR or --restart FILE, not both"});
        opt.out_dir = resume_dir;
        opt.resume = true;
      }
      if (const char* parent = std::getenv("GRAINLAB_SWEEP_PARENT")) {
        // A case of `sweep --jobs`: stopped with a checkpoint (SIGTERM) if the sweep dies.
        ::prctl(PR_SET_PDEATHSIG, SIGTERM);
        if (::getppid() != std::atoi(parent)) std::raise(SIGTERM);
      }
      install_stop_handlers();
      const std::unique_ptr<RunFolder> folder = take_run_folder(opt.out_dir, opt.resume);
      nlohmann::json summary;
      try {
        summary = run_scenario(sc, opt);
      } catch (const InputError&) {
        // Bad input leaves nothing behind; found once the run has begun stepping (a lab test's
        // carving after its genesis), it keeps what was made.
        if (!RunCheckpoints::stepping_began()) folder->discard_new();
        throw;
      }
      std::printf("grainlab: %s finished: %lld steps (%s) in %.2f s, %.4g steps/s; results in %s\n", sc.name.c_str(),
                  static_cast<long long>(summary["steps"].get<long long>()),
                  summary["stop_reason"].get<std::string>().c_str(), summary["wall_time_s"].get<double>(),
                  summary["steps_per_s"].get<double>(), opt.out_dir.c_str());
      return 0;
    }
    if (*check) {
      if (is_calibration_file(check_path)) {
        const CalibrationSpec c = load_calibration(check_path);
        std::size_t runs = 0;
        for (const CalibrationTest& t : c.tests) runs += std::max<std::size_t>(1, t.pressures.size());
        std::printf("%s: valid calibration; %zu parameter(s), %zu target(s), %zu test run(s)%s for each of %d realization(s), at most "
                    "%d evaluations\n",
                    check_path.c_str(), c.parameters.size(), c.targets.size(), runs, c.material.empty() ? "" : " and a genesis",
                    c.realizations, c.max_evaluations);
        return 0;
      }
      if (is_sweep_file(check_path)) {
        const auto cases = check_sweep(check_path);
        std::printf("%s: valid sweep; %zu case(s), each a valid scenario\n", check_path.c_str(), cases);
        return 0;
      }
      const Scenario sc = load_scenario(check_path, parse_overrides(check_sets));
      if (sc.spring_network) {
        // The specimen is made when the test runs (its genesis is part of the run): report what
        // it will be without making it.
        const auto& n = *sc.spring_network;
        check_spring_network_memory(sc);
        if (!n.data_file.empty()) {
          // A network read from a data file is set up as the run sets it up (the file validated,
          // the bonds made, the time step chosen); only a generated network waits for the run.
          SpringNetworkInfo info;
          const Prepared p = prepare_spring_network(sc, &info);
          std::printf("%s: valid; spring network of %zu particles and %zu bonds read from %s, %s in %s; time step %.4g "
                      "(critical estimate %.4g)\n",
                      check_path.c_str(), p.system.particles.size(), p.system.bonds.size(), n.data_file.c_str(),
                      n.material.c_str(), sc.triaxial ? sc.triaxial->mode.c_str() : "TXC", p.system.integration.dt,
                      p.critical_dt);
          return 0;
        }
        std::printf("%s: valid; spring network of %s particles%s, %s in %s; the specimen and its time step are made "
                    "and checked when it runs (about %.1f GB of memory at the 2.0 kB per particle peak measured for 1e6 particles)\n",
                    check_path.c_str(), n.data_file.empty() ? std::to_string(n.particles).c_str() : "the data file's",
                    n.grains ? fmt::format(" with {} grains", n.grains).c_str() : "", n.material.c_str(),
                    sc.triaxial ? sc.triaxial->mode.c_str() : "TXC", 2.0e3 * static_cast<double>(n.particles) / 1e9);
        return 0;
      }
      if (sc.soft_grains) {
        const auto& g = *sc.soft_grains;
        const std::string what = g.distribution == "square_lattice"
                                     ? fmt::format("a square lattice of {0} x {0} grains of radius {1:g} m", g.lattice_count, g.r_max)
                                     : fmt::format("a {} SVE (l_sve {:g} m, psi_0 {:g}, realisation {})", g.distribution, g.sve_size,
                                                   g.packing_fraction, g.realisation);
        std::printf("%s: valid; soft-grain compaction of %s, E %g Pa, nu %g, to psi %g; the assembly is made when it runs\n",
                    check_path.c_str(), what.c_str(), g.E, g.nu, sc.compaction->end_psi);
        return 0;
      }
      if (sc.specimen) {
        const auto& src = *sc.specimen;
        std::string test;
        if (sc.compression) {
          const auto& c = *sc.compression;
          test = fmt::format("{} compression test at {}/s", c.test_type == 0 ? "confined" : c.test_type == 1 ? "unconfined" : "uniaxial-strain",
                             c.e_rate);
        } else if (sc.diametral) {
          test = fmt::format("diametral-compression (Brazilian) test at {}/s", sc.diametral->e_rate);
        } else {
          test = fmt::format("direct-tension test at {}/s", sc.tension->e_rate);
        }
        // The test's own set-up, stopped before its first step (RunOptions::check_only).
        RunOptions copt;
        copt.write_outputs = false;
        copt.check_only = true;
        const nlohmann::json r = run_scenario(sc, copt);
        const std::string made =
            r.value("specimen_made_when_run", false)
                ? fmt::format(" (about {} grains; the specimen, its walls and time step are made when it runs)",
                              r.value("particles", std::size_t{0}))
                : fmt::format(": {} grains{}, {} interfaces, time step {:.4g} s (critical estimate {:.4g} s)",
                              r.value("particles", std::size_t{0}),
                              src.carve.shape.empty() ? "" : fmt::format(" after carving {}", r.value("grains_removed_by_carving", std::size_t{0})),
                              r.value("interfaces", std::size_t{0}), r.value("time_step_s", 0.0), r.value("critical_time_step_s", 0.0));
        std::printf("%s: valid; %s of the specimen %s%s%s\n", check_path.c_str(), test.c_str(),
                    (src.genesis.empty() ? src.file : "made by " + src.genesis).c_str(),
                    src.carve.shape.empty() ? "" : (", carved to a " + src.carve.shape).c_str(), made.c_str());
        return 0;
      }
      if (sc.genesis) {
        const auto& g = *sc.genesis;
        std::size_t grains = 0;
        try {
          grains = genesis_grain_count(g, sc.dim);
        } catch (const InputError& e) {
          std::vector<Diagnostic> ds = e.diagnostics();
          for (Diagnostic& d : ds) d.file = check_path;
          throw InputError(std::move(ds));
        }
        std::printf("%s: valid; %s material %s of %zu grains, made in a %s vessel by %s to %g Pa; the specimen is made when it runs\n",
                    check_path.c_str(), material_type_name(g.material.type), g.material.name.c_str(), grains,
                    g.vessel.type == 1 ? "periodic" : g.vessel.shape == 0 ? "cuboid" : g.vessel.shape == 1 ? "cylindrical" : "spherical",
                    g.packing.proc == 0 ? "boundary contraction" : "grain scaling", g.packing.Pm);
        return 0;
      }
      const Prepared p = prepare(sc);
      std::printf("%s: valid; %zu particles, %zu walls, time step %.4g s (critical estimate %.4g s)\n", check_path.c_str(),
                  p.system.particles.size(), p.system.walls.size(), p.system.integration.dt, p.critical_dt);
      return 0;
    }
    if (*bench) {
      if (launched_ranks() <= 1) return run_bench(bopt);
      // One specimen decomposed over the ranks; an error on one rank ends them all.
      MpiSession mpi(&argc, &argv);
      const std::unique_ptr<Communicator> comm = mpi_communicator(mpi);
      try {
        return run_bench_ranks(bopt, *comm);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "error: rank %d: %s\n", mpi.rank(), e.what());
        mpi.abort(dynamic_cast<const InputError*>(&e) ? 2 : 1);
      }
    }
    if (*voids) {
      const auto s = run_void_analysis(voids_path, vopt);
      std::printf("grainlab: %zu voids (N_v; %zu screened below a_min, %zu percolating), A_v = %.6g, a_v = %.6g, "
                  "packing fraction %.4f on a %dx%dx%d grid (cell %.4g m, %d-connected); refining from a grid twice "
                  "as coarse changed N_v by %+.2f%%, A_v by %+.2f%%; results in %s\n",
                  s["N_v"].get<std::size_t>(), s["screened_voids"].get<std::size_t>(),
                  s["percolating_voids"].get<std::size_t>(), s["A_v"].get<double>(), s["a_v"].get<double>(),
                  s["packing_fraction"].get<double>(), s["grid_cells"][0].get<int>(), s["grid_cells"][1].get<int>(),
                  s["grid_cells"][2].get<int>(), s["cell_m"].get<double>(), s["connectivity"].get<int>(),
                  100.0 * s["resolution_check"]["N_v_change"].get<double>(),
                  100.0 * s["resolution_check"]["A_v_change"].get<double>(), s["out_dir"].get<std::string>().c_str());
      return 0;
    }
    if (*compaction) {
      const auto s = reanalyse_compaction(compaction_dir, parse_overrides(compaction_sets));
      std::printf("grainlab: %s reanalysed: N_v^0 %g, peak N_v / N_v^0 = %.4g at psi_th = %.4f (Delta_bar %.4g); results rewritten in %s\n",
                  compaction_dir.c_str(), s["N_v0"].get<double>(), s["void_peak_ratio"].get<double>(), s["psi_th"].get<double>(),
                  s["delta_th"].get<double>(), compaction_dir.c_str());
      return 0;
    }
    if (*sweep) {
      // Under mpirun the ranks share the cases (docs/mpi.md); an error on one rank ends them all.
      MpiSession mpi(&argc, &argv);
      SweepOptions so;
      so.out_dir = sweep_out;
      so.threads = sweep_threads;
      so.jobs = sweep_jobs;
      so.executable = self_executable();
      so.rank = mpi.rank();
      so.ranks = mpi.size();
      if (mpi.active()) so.barrier = [&mpi]() { mpi.barrier(); };
      nlohmann::json summary;
      if (sweep_jobs == 1) install_stop_handlers();  // the case running here stops with a checkpoint
      try {
        summary = run_sweep(sweep_path, so);
      } catch (const Interrupted& e) {
        throw Interrupted(std::string(e.what()) + "; run the sweep again to finish it (finished cases are kept, "
                                                  "interrupted ones continue from their checkpoints)",
                          e.signal(), "");
      } catch (const std::exception& e) {
        if (!mpi.active() || mpi.size() == 1) throw;
        std::fprintf(stderr, "error: rank %d: %s\n", mpi.rank(), e.what());
        mpi.abort(dynamic_cast<const InputError*>(&e) ? 2 : 1);
      }
      if (mpi.rank() == 0)
        std::printf("grainlab: sweep %s: %d case(s) run%s, %d already finished; summary and sweep_report.html in %s\n",
                    summary["sweep"].get<std::string>().c_str(), summary["ran"].get<int>(),
                    mpi.size() > 1 ? fmt::format(" on {} ranks", mpi.size()).c_str() : "",
                    summary["skipped_finished"].get<int>(),
                    (sweep_out.empty() ? "runs/" + summary["sweep"].get<std::string>() : sweep_out).c_str());
      return 0;
    }
    if (*calibrate) {
      // Under mpirun the ranks share each evaluation's runs (docs/mpi.md).
      MpiSession mpi(&argc, &argv);
      copt.out_dir = calibration_out;
      if (!calibration_resume.empty()) {
        if (!calibration_out.empty() && calibration_out != calibration_resume)
          throw InputError(Diagnostic{"--resume", 0, 0, "--resume", calibration_resume,
                                      fmt::format("continues the calibration in its own folder; --out {} names another", calibration_out)});
        copt.out_dir = calibration_resume;
        copt.resume = true;
      }
      copt.executable = self_executable();
      copt.rank = mpi.rank();
      copt.ranks = mpi.size();
      if (mpi.active()) copt.barrier = [&mpi]() { mpi.barrier(); };
      nlohmann::json s;
      try {
        s = run_calibration(calibration_path, copt);
      } catch (const Interrupted& e) {
        throw Interrupted(std::string(e.what()) + "; continue with: grainlab calibrate " + calibration_path + " --resume <its output folder>",
                          e.signal(), "");
      } catch (const std::exception& e) {
        if (!mpi.active() || mpi.size() == 1) throw;
        std::fprintf(stderr, "error: rank %d: %s\n", mpi.rank(), e.what());
        mpi.abort(dynamic_cast<const InputError*>(&e) ? 2 : 1);
      }
      if (mpi.rank() == 0) {
        const std::string dir = copt.out_dir.empty() ? "runs/" + s["calibration"].get<std::string>() : copt.out_dir;
        std::printf("grainlab: calibration %s: %s after %d evaluation(s) in %.0f s (%s); %s, calibration.csv and calibration_report.html in %s\n",
                    s["calibration"].get<std::string>().c_str(), s["met"].get<bool>() ? "every target met" : "not every target met",
                    s["evaluations"].get<int>(), s["wall_time_s"].get<double>(), s["stop_reason"].get<std::string>().c_str(),
                    s["calibrated_file"].get<std::string>().c_str(), dir.c_str());
      }
      return 0;
    }
    if (*report) {
      if (std::filesystem::exists(report_dir + "/calibration_summary.json")) {
        write_calibration_report(report_dir);
        std::printf("%s/calibration_report.html\n", report_dir.c_str());
        return 0;
      }
      if (std::filesystem::exists(report_dir + "/sweep_summary.json") && !std::filesystem::exists(report_dir + "/summary.json")) {
        write_sweep_report(report_dir);
        std::printf("%s/sweep_report.html\n", report_dir.c_str());
      } else {
        write_report(report_dir);
        std::printf("%s/report.html\n", report_dir.c_str());
      }
      return 0;
    }
    if (*docs) {
      std::cout << scenario_reference_markdown();
      return 0;
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const Interrupted& e) {
    std::fprintf(stderr, "grainlab: %s; outputs flushed%s\n", e.what(),
                 e.checkpoint().empty() ? "" : "; continue with: grainlab run SCENARIO --resume <its output folder>");
    return 128 + e.signal();
  } catch (const RunError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
