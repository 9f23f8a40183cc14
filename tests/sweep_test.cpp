// Sweeps: the product of parameter values runs one case per folder, a finished case is not run
// again (resumption), and TXC/TXE pairs give the TXE/TXC ratios.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "core/error.hpp"
#include "lab/sweep.hpp"
#include "process_helpers.hpp"

namespace fs = std::filesystem;
using namespace grainlab;
using namespace grainlab::test;

namespace {

const char* kBase = R"(
[scenario]
units = "reduced"
seed = 2
[spring_network]
particles = 600
grains = 2
material = "elastic_weak"
[triaxial]
strain_rate = 1e-3
max_strain = 0.01
sample_every = 20
[integration]
dt = 0.05
[output]
snapshots = false
report = false
)";

const char* kSweep = R"(
[sweep]
name = "tiny"
scenario = "base.toml"
[[sweep.parameter]]
key = "triaxial.pressure"
values = [0.0, 0.02]
[[sweep.parameter]]
key = "triaxial.mode"
values = ["TXC", "TXE"]
)";

// Options for a sweep into `out` with one thread per case, `jobs` at once.
SweepOptions options(const fs::path& out, int jobs = 1) {
  SweepOptions o;
  o.out_dir = out.string();
  o.threads = 1;
  o.jobs = jobs;
  o.executable = GRAINLAB_BINARY;
  return o;
}

fs::path tiny_sweep(const std::string& tag, const std::string& base_extra = "") {
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab-sweep-{}-{}", tag, ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "base.toml") << kBase << base_extra;
  std::ofstream(dir / "sweep.toml") << kSweep;
  return dir;
}

}  // namespace

TEST(Sweep, RunsTheProductResumesAndPairsTxcWithTxe) {
  const fs::path dir = tiny_sweep("product");
  EXPECT_TRUE(is_sweep_file((dir / "sweep.toml").string()));
  EXPECT_EQ(check_sweep((dir / "sweep.toml").string()), 4u);
  const SweepOptions opt = options(dir / "out");
  auto s = run_sweep((dir / "sweep.toml").string(), opt);
  EXPECT_EQ(s["ran"].get<int>(), 4);
  EXPECT_EQ(s["cases"].size(), 4u);
  ASSERT_EQ(s["ratios"].size(), 2u);  // one per pressure
  for (const auto& r : s["ratios"]) {
    const double ratio = r["peak_shear_stress_TXE_over_TXC"].get<double>();
    EXPECT_GT(ratio, 0.5);
    EXPECT_LT(ratio, 1.5);
  }
  // Resumption: everything finished is skipped; a case that lost its summary runs again.
  s = run_sweep((dir / "sweep.toml").string(), opt);
  EXPECT_EQ(s["ran"].get<int>(), 0);
  EXPECT_EQ(s["skipped_finished"].get<int>(), 4);
  const std::string one = s["cases"][1]["folder"].get<std::string>();
  fs::remove(dir / "out" / one / "summary.json");
  s = run_sweep((dir / "sweep.toml").string(), opt);
  EXPECT_EQ(s["ran"].get<int>(), 1);
  EXPECT_TRUE(fs::exists(dir / "out" / "sweep_summary.json"));
  EXPECT_TRUE(fs::exists(dir / "out" / "sweep.csv"));
  // The sweep page: peak and yield against pressure per mode, the TXE/TXC ratios, a link per case.
  std::ifstream page(dir / "out" / "sweep_report.html");
  const std::string html((std::istreambuf_iterator<char>(page)), {});
  for (const char* id : {"sweep_peak_shear_stress", "sweep_yield_shear_stress", "sweep_txe_txc"}) {
    EXPECT_NE(html.find(fmt::format("id=\"{}\"", id)), std::string::npos) << id;
    EXPECT_TRUE(fs::exists(dir / "out" / "figures" / (std::string(id) + ".svg"))) << id;
  }
  for (const auto& c : s["cases"]) EXPECT_NE(html.find(c["folder"].get<std::string>() + "/report.html"), std::string::npos);
  EXPECT_NE(html.find("mode TXC"), std::string::npos);
  // A bad value in any case fails the whole sweep before anything runs.
  std::ofstream(dir / "bad.toml") << "[sweep]\nscenario = \"base.toml\"\n[[sweep.parameter]]\nkey = \"triaxial.pressure\"\nvalues = [0.0, -1.0]\n";
  EXPECT_THROW(check_sweep((dir / "bad.toml").string()), InputError);
  fs::remove_all(dir);
}

TEST(Sweep, CasesInSeparateProcessesGiveTheSameResultsAsOneAfterAnother) {
  const fs::path dir = tiny_sweep("pool");
  const std::string file = (dir / "sweep.toml").string();
  run_sweep(file, options(dir / "one"));
  const nlohmann::json s = run_sweep(file, options(dir / "pool", 2));
  EXPECT_EQ(s["ran"].get<int>(), 4);
  EXPECT_EQ(s["jobs"].get<int>(), 2);
  EXPECT_EQ(read(dir / "one" / "sweep.csv"), read(dir / "pool" / "sweep.csv"));
  for (const auto& c : s["cases"]) EXPECT_TRUE(fs::exists(dir / "pool" / c["folder"].get<std::string>() / "run.log"));
  fs::remove_all(dir);
}

TEST(Sweep, AKilledSweepRunsOnlyItsUnfinishedCasesAgainAndEndsWithTheSameResults) {
  // Cases with checkpoints every 50 steps, two at a time; the whole sweep (its process group) is
  // killed with SIGKILL as soon as the first case has finished. Run again, it skips the finished
  // cases, continues the interrupted ones from their checkpoints and starts the rest.
  const fs::path dir = tiny_sweep("kill", "[checkpoint]\nevery_steps = 50\nkeep = 2\n");
  const std::string file = (dir / "sweep.toml").string();
  run_sweep(file, options(dir / "ref"));
  const std::string cut = (dir / "cut").string();
  const pid_t pid = spawn_group({GRAINLAB_BINARY, "sweep", file, "--out", cut, "--jobs", "2", "--threads", "1"},
                                (dir / "log.txt").string());
  ASSERT_GT(pid, 0);
  // Killed once a case has finished and another is part-way with a checkpoint (or after 120 s).
  int finished = 0, with_checkpoint = 0;
  auto count = [&]() {
    finished = with_checkpoint = 0;
    if (!fs::exists(cut)) return;
    for (const auto& e : fs::directory_iterator(cut)) {
      if (!e.is_directory()) continue;
      if (fs::exists(e.path() / "summary.json")) ++finished;
      else if (fs::exists(e.path() / "checkpoints") && !fs::is_empty(e.path() / "checkpoints")) ++with_checkpoint;
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  while (!(finished >= 1 && with_checkpoint >= 1) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    count();
  }
  ::kill(-pid, SIGKILL);
  wait_exit(pid);
  count();
  ASSERT_GE(finished, 1);
  ASSERT_LT(finished, 4);
  const nlohmann::json s = run_sweep(file, options(cut));
  EXPECT_EQ(s["skipped_finished"].get<int>(), finished);
  EXPECT_EQ(s["ran"].get<int>(), 4 - finished);
  EXPECT_EQ(read(dir / "ref" / "sweep.csv"), read(dir / "cut" / "sweep.csv"));
  for (const auto& c : s["cases"]) {
    const std::string f = c["folder"].get<std::string>();
    EXPECT_EQ(read(dir / "ref" / f / "history.csv"), read(dir / "cut" / f / "history.csv")) << f;
    EXPECT_EQ(read(dir / "ref" / f / "breaks.csv"), read(dir / "cut" / f / "breaks.csv")) << f;
  }
  std::printf("killed after %d of 4 cases had finished (%d interrupted with a checkpoint); run again: %d skipped, %d run\n",
              finished, with_checkpoint, s["skipped_finished"].get<int>(), s["ran"].get<int>());
  fs::remove_all(dir);
}

#ifdef GRAINLAB_MPIRUN
TEST(Sweep, UnderMpirunTheRanksShareTheCasesAndRankZeroWritesTheSameSummary) {
  // 2 and 3 ranks (oversubscribed on 2 cores, loopback only): the cases split k mod ranks, and
  // sweep.csv equals the one-process sweep's byte for byte.
  allow_mpirun_here();
  const fs::path dir = tiny_sweep("mpi");
  const std::string file = (dir / "sweep.toml").string();
  run_sweep(file, options(dir / "one"));
  for (const char* np : {"2", "3"}) {
    const std::string out = (dir / fmt::format("np{}", np)).string();
    const std::string log = (dir / fmt::format("np{}.log", np)).string();
    const pid_t pid = spawn_group({GRAINLAB_MPIRUN, "-np", np, "--oversubscribe", GRAINLAB_BINARY, "sweep", file, "--out", out,
                                   "--threads", "1"},
                                  log);
    ASSERT_GT(pid, 0);
    ASSERT_EQ(wait_exit(pid), 0) << read(log);
    EXPECT_EQ(read(dir / "one" / "sweep.csv"), read(fs::path(out) / "sweep.csv")) << np << " ranks";
    const nlohmann::json s = nlohmann::json::parse(read(fs::path(out) / "sweep_summary.json"));
    EXPECT_EQ(s["ranks"].get<int>(), std::atoi(np));
    EXPECT_EQ(s["ran"].get<int>(), 4);
    EXPECT_NE(read(log).find(fmt::format("4 case(s) run on {} ranks", np)), std::string::npos) << read(log);
  }
  fs::remove_all(dir);
}

namespace {

// A pressure-held TXC test of a 2000-particle elastic-plastic network: 660 steps, 42 breaks.
const char* kDecomposedTxc = R"([scenario]
units = "reduced"
seed = 2
[spring_network]
particles = 2000
grains = 4
material = "elastic_plastic_weak"
[triaxial]
strain_rate = 1e-3
max_strain = 0.03
sample_every = 20
pressure = 0.02
[integration]
dt = 0.05
)";

}  // namespace

TEST(Sweep, OneSpringNetworkSpecimenRunsDecomposedOverRanksWithTheOneProcessOutputs) {
  // A pressure-held TXC test of a 2000-particle elastic-plastic network (42 bonds break) as one
  // process and under mpirun -np 2 and -np 3 (one specimen decomposed over the ranks; rank 0
  // writes): history.csv and breaks.csv hold the same rows, every number equal to 1e-9 of its
  // column's scale (the decomposition's round-off is about 1e-14), the breaks in the same order,
  // and the same snapshots.
  allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_run_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = (dir / "txc.toml").string();
  std::ofstream(scenario) << kDecomposedTxc << R"([output]
snapshot_every = 200
snapshot_bonds = false
report = false
)";
  expect_ranks_match_one_process(dir, scenario, {"2", "3"}, 1e-9, 10,
                                 [&](const char* np, const nlohmann::json& one, const nlohmann::json& s, double dh, double db) {
                                   EXPECT_EQ(s["bonds_broken"], one["bonds_broken"]);
                                   EXPECT_NEAR(s["peak_shear_stress"].get<double>(), one["peak_shear_stress"].get<double>(),
                                               1e-9 * one["peak_shear_stress"].get<double>());
                                   // The snapshots (of the system gathered on rank 0): as many, of as many particles.
                                   EXPECT_EQ(s["snapshots"], one["snapshots"]);
                                   const std::string last =
                                       read(dir / fmt::format("np{}", np) / "snapshots" / "particles_000000660.vtu");
                                   EXPECT_NE(last.find("NumberOfPoints=\"2000\""), std::string::npos) << last.substr(0, 400);
                                   std::printf("%s ranks: history.csv largest difference %.3g of its column, breaks.csv %.3g; peak "
                                               "%.12g against %.12g\n",
                                               np, dh, db, s["peak_shear_stress"].get<double>(), one["peak_shear_stress"].get<double>());
                                 });
  // A weak-interface composite of 1500 particles loaded fast (2138 breaks in 1100 steps): some
  // break while an end lies just outside the periodic box, wrapped on 2 ranks (the parts build
  // at every distribution) and not yet in one process. breaks.csv writes each midpoint wrapped
  // into the box, so the rows agree (before, 2 of them were one period apart).
  {
    const fs::path weak = dir / "weak";
    fs::create_directories(weak);
    const std::string weak_scenario = (weak / "weak.toml").string();
    std::ofstream(weak_scenario) << R"([scenario]
units = "reduced"
seed = 1
[spring_network]
particles = 1500
grains = 4
material = "elastic_weak"
[triaxial]
strain_rate = 2e-3
max_strain = 0.1
sample_every = 100
[integration]
dt = 0.05
[output]
report = false
)";
    expect_ranks_match_one_process(weak, weak_scenario, {"2"}, 1e-9, 1000,
                                   [&](const char*, const nlohmann::json& one, const nlohmann::json& s, double dh, double db) {
                                     EXPECT_EQ(s["bonds_broken"], one["bonds_broken"]);
                                     std::printf("weak composite on 2 ranks: history.csv largest difference %.3g, breaks.csv %.3g of "
                                                 "its column\n",
                                                 dh, db);
                                   });
  }
  pid_t pid = -1;
  // A granular settling (the first 5000 steps of examples/settle_3d.toml: 2000 spheres poured
  // onto a floor between walls, linear contacts with friction, rotation, gravity) decomposed over
  // 2 ranks: history.csv to 1e-9 of each column, but for neighbor_builds (the parts also build
  // their lists when they are cut again). The two runs agree to 1e-12 up to step 6000; from there
  // the pour's collisions amplify the round-off (the floor's shear force apart by 1e-10 at step
  // 6500, by 9e-6 at 7500). A soft-grain compaction, which is not decomposed, runs on rank 0 alone
  // with a warning, and rank 1 leaves.
  const std::string settle = std::string(GRAINLAB_SOURCE_DIR) + "/examples/settle_3d.toml";
  for (const char* np : {"1", "2"}) {
    const std::string log = (dir / fmt::format("settle{}.log", np)).string();
    const std::string out = (dir / fmt::format("settle{}", np)).string();
    if (std::string(np) == "1")
      pid = spawn_group({GRAINLAB_BINARY, "run", settle, "--out", out, "--set", "run.steps=5000", "--threads", "1"}, log);
    else
      pid = spawn_group({GRAINLAB_MPIRUN, "-np", np, "--oversubscribe", GRAINLAB_BINARY, "run", settle, "--out", out, "--set",
                         "run.steps=5000", "--threads", "1"},
                        log);
    ASSERT_EQ(wait_exit(pid), 0) << read(log);
  }
  EXPECT_NE(read(dir / "settle2.log").find("finished on 2 ranks"), std::string::npos) << read(dir / "settle2.log");
  const double ds = csv_difference(dir / "settle1" / "history.csv", dir / "settle2" / "history.csv", 1e-9, {"neighbor_builds"});
  std::printf("granular settling on 2 ranks: history.csv largest difference %.3g of its column\n", ds);
  const nlohmann::json s1 = nlohmann::json::parse(read(dir / "settle1" / "summary.json"));
  const nlohmann::json s2 = nlohmann::json::parse(read(dir / "settle2" / "summary.json"));
  for (const char* key : {"particles", "steps", "contacts", "wall_contacts", "sliding_contacts", "snapshots"}) EXPECT_EQ(s1[key], s2[key]) << key;
  EXPECT_NEAR(s1["porosity"].get<double>(), s2["porosity"].get<double>(), 1e-9);
  const std::string lattice = std::string(GRAINLAB_SOURCE_DIR) + "/examples/voids/square_lattice.toml";
  const std::string alone = (dir / "alone.log").string();
  pid = spawn_group({GRAINLAB_BINARY, "run", lattice, "--out", (dir / "lattice1").string(), "--threads", "1"}, alone);
  ASSERT_EQ(wait_exit(pid), 0) << read(alone);
  pid = spawn_group({GRAINLAB_MPIRUN, "-np", "2", "--oversubscribe", GRAINLAB_BINARY, "run", lattice, "--out", (dir / "lattice2").string(),
                     "--threads", "1"},
                    alone);
  ASSERT_EQ(wait_exit(pid), 0) << read(alone);
  EXPECT_NE(read(alone).find("is not decomposed over MPI ranks yet"), std::string::npos) << read(alone);
  EXPECT_EQ(read(dir / "lattice1" / "history.csv"), read(dir / "lattice2" / "history.csv"));
  fs::remove_all(dir);
}

TEST(Sweep, ADecomposedRunContinuesFromItsCheckpointBitForBitOnAnyRankCount) {
  // The TXC test above on 2 ranks with a checkpoint every 200 steps (rank 0 writes the whole
  // system gathered, and the parts are cut again from it). Its outputs cut back to the first
  // checkpoint (the later ones removed) and continued with --resume: on 2 ranks history.csv and
  // breaks.csv are byte for byte the uninterrupted run's; on 3 ranks and on one process, equal
  // to 1e-9 of each column (and byte for byte in practice).
  allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_resume_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = (dir / "txc.toml").string();
  std::ofstream(scenario) << kDecomposedTxc << R"([output]
snapshots = false
report = false
[checkpoint]
every_steps = 200
every_seconds = 0
keep = 10
)";
  expect_resumed_runs_match(dir, scenario, 200, {400, 600}, {"2", "3", "1"});
  fs::remove_all(dir);
}
#endif
