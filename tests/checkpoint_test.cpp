// Checkpoints (docs/checkpoints.md): a restored system takes the same steps bit for bit as the
// one saved, whatever the thread count; damaged, truncated and foreign files are refused whole;
// a compression test killed at random moments and resumed each time writes the same outputs,
// byte for byte, as one that ran through.
#include <gtest/gtest.h>
#include <omp.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "core/memory.hpp"
#include "core/rng.hpp"
#include "genesis/rock_block.hpp"
#include "helpers.hpp"
#include "io/checkpoint.hpp"
#include "io/scenario.hpp"
#include "lab/triaxial.hpp"
#include "lab_helpers.hpp"
#include "physics/bond_spring.hpp"
#include "physics/pair_spring.hpp"

namespace fs = std::filesystem;
using namespace grainlab;

namespace {

std::string read(const fs::path& p) { return test::read_bytes(p); }

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Everything a later step depends on that can be compared without padding bytes.
void expect_same_state(const System& a, const System& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.time, b.time);
  EXPECT_TRUE(same_bits(a.particles.gid, b.particles.gid));
  EXPECT_TRUE(same_bits(a.particles.x, b.particles.x));
  EXPECT_TRUE(same_bits(a.particles.v, b.particles.v));
  EXPECT_TRUE(same_bits(a.particles.w, b.particles.w));
  EXPECT_TRUE(same_bits(a.particles.f, b.particles.f));
  EXPECT_TRUE(same_bits(a.particles.t, b.particles.t));
  EXPECT_TRUE(a.box.lo == b.box.lo && a.box.hi == b.box.hi);
  ASSERT_EQ(a.bonds.size(), b.bonds.size());
  for (std::size_t k = 0; k < a.bonds.size(); ++k) {
    EXPECT_EQ(a.bonds.r0[k], b.bonds.r0[k]);
    EXPECT_EQ(a.bonds.req_of(k), b.bonds.req_of(k));
    ASSERT_EQ(a.bonds.flags[k], b.bonds.flags[k]) << "bond " << k;
  }
  ASSERT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t w = 0; w < a.walls.size(); ++w) EXPECT_TRUE(a.walls[w].point == b.walls[w].point && a.walls[w].force == b.walls[w].force);
  ASSERT_EQ(a.interfaces.index(), b.interfaces.index());
  visit_interfaces(a.interfaces, [&](const auto& sa) {
    const auto& sb = std::get<std::decay_t<decltype(sa)>>(b.interfaces);
    EXPECT_TRUE(same_bits(sa.f, sb.f));
    EXPECT_TRUE(same_bits(sa.ti, sb.ti));
    EXPECT_TRUE(same_bits(sa.fn, sb.fn));
  });
  const Mat3 sa = a.stress(), sb = b.stress();
  EXPECT_EQ(std::memcmp(sa.data(), sb.data(), sizeof(double) * 9), 0);
}

std::size_t broken_interfaces(const System& s) {
  std::size_t n = 0;
  visit_interfaces(s.interfaces, [&](const auto& set) {
    for (const auto& st : set.state)
      if (!(st.flags & kInterfaceBonded)) ++n;
  });
  return n;
}

// Saves after `before` steps, runs `after` more on 2 threads; restores the saved state into a new
// system and runs the same steps on 1 thread: both must end in the same state.
void check_continuation(System sys, int before, int after, const std::string& what) {
  omp_set_num_threads(2);
  sys.start();
  for (int k = 0; k < before; ++k) sys.advance();
  sys.clear_breaks();
  ByteWriter w;
  sys.save_state(w);
  const std::string saved = w.take();
  const std::int64_t builds = sys.neighbor_builds();
  const std::size_t broken = broken_interfaces(sys);
  std::size_t bond_breaks = 0;
  for (int k = 0; k < after; ++k) {
    sys.advance();
    bond_breaks += sys.breaks().size();
    sys.clear_breaks();
  }
  omp_set_num_threads(1);
  System restored;
  ByteReader r(saved.data(), saved.size(), what);
  restored.load_state(r);
  EXPECT_EQ(r.remaining(), 0u);
  for (int k = 0; k < after; ++k) {
    restored.advance();
    restored.clear_breaks();
  }
  omp_set_num_threads(omp_get_num_procs());
  expect_same_state(sys, restored, what);
  // The continuation crossed neighbour rebuilds (and re-sorts) and broke bonds.
  EXPECT_GT(sys.neighbor_builds(), builds) << what;
  EXPECT_GT(broken_interfaces(sys) - broken + bond_breaks, 0u) << what;
  std::printf("%s: %zu-byte state (%.0f B per particle), %lld builds and %zu breaks after the save, continued bit for bit\n",
              what.c_str(), saved.size(), static_cast<double>(saved.size()) / sys.particles.size(),
              static_cast<long long>(sys.neighbor_builds() - builds), broken_interfaces(sys) - broken + bond_breaks);
}

}  // namespace

TEST(Checkpoint, ARestoredSpringNetworkContinuesBitForBitOnAnotherThreadCount) {
  const Scenario sc = parse_scenario(R"(
[scenario]
units = "reduced"
seed = 3
[spring_network]
particles = 1500
grains = 4
material = "elastic_plastic_weak"
[integration]
dt = 0.05
[neighbor]
sort_every = 1
)",
                                     "ck.toml");
  Prepared p = prepare_spring_network(sc, nullptr);
  System& s = p.system;
  s.pressure_control = {true, 0.02 * 1.24, 2e-2};
  s.box.strain_rate = triaxial_rates("TXC", 2e-3);
  check_continuation(std::move(s), 300, 700, "spring network under pressure control and TXC");
}

TEST(Checkpoint, ARestoredRockOfEveryInterfaceLawContinuesBitForBit) {
  for (MaterialType type : {MaterialType::ContactBonded, MaterialType::ParallelBonded, MaterialType::SoftBonded,
                            MaterialType::FlatJointed}) {
    System s = make_rock_block(343, type);
    s.neighbor.sort_every = 1;
    s.neighbor.skin = 2e-6;  // lists rebuilt (and re-sorted) every few dozen steps
    s.build_neighbors();
    for (Wall& w : s.walls) w.velocity *= 400.0;  // fast enough to break bonds within the test
    check_continuation(std::move(s), 200, 3000, material_type_name(type));
  }
}

TEST(Checkpoint, DamagedTruncatedAndForeignFilesAreRefusedWhole) {
  System s = make_rock_block(64, MaterialType::FlatJointed);
  s.start();
  for (int k = 0; k < 20; ++k) s.advance();
  Checkpoint c;
  c.header = {"v", "r", "scenario", "compression", 42, s.step, s.time, 2};
  ByteWriter w;
  s.save_state(w);
  c.system = w.take();
  c.outputs = "outputs";
  c.driver = "driver";
  const std::string bytes = encode_checkpoint(c);
  const Checkpoint back = decode_checkpoint(bytes, "ok.grainlab");
  // The file written in pieces is the encoded file; the checksum fed in pieces of any size is the
  // checksum of the whole.
  const std::string path = (fs::temp_directory_path() / fmt::format("grainlab_ck_{}.grainlab", ::getpid())).string();
  write_checkpoint(path, c);
  EXPECT_TRUE(read(path) == bytes);
  EXPECT_EQ(read_checkpoint(path).system_bytes(), c.system);
  fs::remove(path);
  {
    Rng cut(9);
    Checksum64 pieces;
    for (std::size_t at = 0; at < bytes.size();) {
      const std::size_t n = std::min<std::size_t>(bytes.size() - at, cut.below(70));
      pieces.update(bytes.data() + at, n);
      at += n;
    }
    EXPECT_EQ(pieces.value(), checksum64(bytes.data(), bytes.size()));
  }
  EXPECT_EQ(back.header.fingerprint, 42u);
  EXPECT_EQ(back.header.step, s.step);
  EXPECT_EQ(back.system, c.system);
  EXPECT_EQ(back.driver, "driver");

  auto refused = [&](const std::string& b, const char* expect) {
    try {
      decode_checkpoint(b, "bad.grainlab");
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("bad.grainlab"), std::string::npos) << m;
      EXPECT_NE(m.find(expect), std::string::npos) << m;
      return true;
    }
    return false;
  };
  Rng rng(5);
  for (int k = 0; k < 60; ++k) {  // truncated anywhere
    const std::size_t n = rng.below(bytes.size());
    EXPECT_TRUE(refused(bytes.substr(0, n), "not a usable checkpoint")) << n;
  }
  for (int k = 0; k < 200; ++k) {  // one bit flipped anywhere
    std::string b = bytes;
    const std::size_t at = rng.below(b.size());
    b[at] = static_cast<char>(b[at] ^ (1 << rng.below(8)));
    EXPECT_TRUE(refused(b, "not a usable checkpoint")) << at;
  }
  std::string v = bytes;
  v[16] = static_cast<char>(kCheckpointFormat + 1);  // a later format version
  EXPECT_TRUE(refused(v, fmt::format("format version {}", kCheckpointFormat + 1).c_str()));
  EXPECT_TRUE(refused("plain text, not a checkpoint at all", "checkpoint mark"));

  // A system section whose checksum is right but whose content is not: refused by the reader, the
  // system left as it was.
  System target = s;
  for (int k = 0; k < 300; ++k) {
    std::string junk = c.system.substr(0, rng.below(c.system.size()));
    if (k % 2 && !junk.empty()) junk[rng.below(junk.size())] ^= 0x5a;
    ByteReader r(junk.data(), junk.size(), "junk");
    EXPECT_THROW(target.load_state(r), ArchiveError);
  }
  EXPECT_EQ(target.step, s.step);
  EXPECT_EQ(target.particles.size(), s.particles.size());
}

namespace {

// Starts `grainlab args...` with stdout and stderr to `log`; returns its pid.
pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    std::vector<char*> argv;
    std::string bin = test::binary();
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

int wait_status(pid_t pid, bool& signalled) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  signalled = WIFSIGNALED(st);
  return WIFEXITED(st) ? WEXITSTATUS(st) : WTERMSIG(st);
}

nlohmann::json summary_without_timing(const fs::path& dir) {
  nlohmann::json j = nlohmann::json::parse(read(dir / "summary.json"));
  for (const char* k : {"loop_time_s", "steps_per_s", "particle_steps_per_s", "wall_time_s", "peak_memory_bytes",
                        "peak_memory_bytes_per_particle", "threads", "resumed_from_step", "genesis_time_s"})
    j.erase(k);
  return j;
}

// Continues the run in base/a from its middle checkpoint (of `files`) in a copy of the folder,
// base/b, on 1 thread; returns the continued run's summary.
nlohmann::json continue_copy_from_middle(const fs::path& base, const Scenario& sc, const std::vector<std::string>& files,
                                         std::string* checkpoint = nullptr) {
  fs::remove_all(base / "b");
  fs::copy(base / "a", base / "b", fs::copy_options::recursive);
  fs::remove(base / "b" / "summary.json");
  RunOptions r;
  r.out_dir = (base / "b").string();
  r.restart_file = (base / "b" / "checkpoints" / fs::path(files[files.size() / 2]).filename()).string();
  r.threads = 1;
  if (checkpoint) *checkpoint = fs::path(r.restart_file).filename().string();
  const nlohmann::json cont = run_scenario(sc, r);
  omp_set_num_threads(omp_get_num_procs());
  return cont;
}

}  // namespace

TEST(Checkpoint, AKilledCompressionTestResumedFiveTimesWritesTheSameOutputsByteForByte) {
  const fs::path base = fs::temp_directory_path() / fmt::format("grainlab_kill_{}", ::getpid());
  fs::remove_all(base);
  fs::create_directories(base);
  const std::string scenario = (base / "ct.toml").string();
  std::ofstream(scenario) << fmt::format(R"([scenario]
name = "ct_kill"
dimension = 2
[specimen]
file = "{}"
[compression]
ct_testType = 0
ct_Pc = 1.0e6
ct_eRate = 0.5
[output]
history_every = 100
snapshot_every = 20000
report = false
[checkpoint]
every_steps = 4000
keep = 2
)",
                                         test::small_specimen());
  const fs::path ref = base / "ref", cut = base / "cut";
  const std::string log = (base / "log.txt").string();
  bool sig = false;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(wait_status(spawn({"run", scenario, "--out", ref.string(), "--threads", "2"}, log), sig), 0) << read(log);
  const double full_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Five interruptions at random moments: SIGKILL four times, SIGTERM once (which must write a
  // checkpoint and exit with 128 + 15). Each continuation alternates 1 and 2 threads.
  Rng rng(2026);
  int landed = 0, resumed = 0;
  bool finished = false;
  for (int round = 0; round < 5 && !finished; ++round) {
    std::vector<std::string> args = {"run", scenario, "--threads", round % 2 ? "2" : "1"};
    if (list_checkpoints(cut.string()).empty()) {
      args.insert(args.end(), {"--out", cut.string()});
    } else {
      args.insert(args.end(), {"--resume", cut.string()});
      ++resumed;
    }
    const pid_t pid = spawn(args, log);
    std::this_thread::sleep_for(std::chrono::duration<double>(rng.uniform(0.08, 0.16) * full_s));
    const bool term = round == 2;
    ::kill(pid, term ? SIGTERM : SIGKILL);
    const int rc = wait_status(pid, sig);
    if (rc == 0 && !sig) {
      finished = true;
    } else if (term) {
      EXPECT_EQ(rc, 128 + SIGTERM) << read(log);
      EXPECT_FALSE(sig);
      ++landed;
    } else {
      EXPECT_TRUE(sig && rc == SIGKILL);
      ++landed;
    }
  }
  EXPECT_GE(landed, 3);
  EXPECT_GE(resumed, 2);
  // A changed scenario does not continue this run.
  EXPECT_EQ(wait_status(spawn({"run", scenario, "--resume", cut.string(), "--set", "compression.ct_Pc=2e6"}, log), sig), 2);
  if (!finished) {
    ASSERT_EQ(wait_status(spawn({"run", scenario, "--resume", cut.string(), "--threads", "2"}, log), sig), 0) << read(log);
  }

  for (const char* f : {"history.csv", "breaks.csv", "snapshots/series.pvd"})
    EXPECT_TRUE(read(ref / f) == read(cut / f)) << f << " differs after " << landed << " interruptions";
  std::size_t vtus = 0;
  for (const auto& e : fs::directory_iterator(ref / "snapshots")) {
    EXPECT_TRUE(read(e.path()) == read(cut / "snapshots" / e.path().filename())) << e.path();
    ++vtus;
  }
  EXPECT_EQ(summary_without_timing(ref), summary_without_timing(cut));
  EXPECT_FALSE(fs::exists(cut / "history.csv.part"));
  std::printf("compression test of %.1f s interrupted %d times (4 SIGKILL, 1 SIGTERM), resumed %d times on 1 and 2 threads: "
              "history, breaks, %zu snapshot files and summary identical\n",
              full_s, landed, resumed, vtus);
  fs::remove_all(base);
}

TEST(Faults, ASpecimenTooLargeForTheMachineIsRefusedBeforeAllocationWithItsEstimate) {
  const Scenario sc = parse_scenario("[scenario]\nunits = \"reduced\"\n[spring_network]\nparticles = 1000000000\n", "huge.toml");
  try {
    prepare_spring_network(sc, nullptr);
    FAIL() << "a 10^9-particle genesis was not refused";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("spring_network.particles"), std::string::npos) << m;
    EXPECT_NE(m.find("2000.0 GB"), std::string::npos) << m;
  }
  // A genesis vessel of 1 m x 1 m filled with 4-6 mm disks (4.6e10 grains, 0.28 PB) and a plain
  // run of 5e8 particles: refused with the estimate while reading (check) and before any grain
  // is made, naming the file and key.
  const std::string genesis = test::source_dir() + "/examples/rock/ss_contactbonded_2d_genesis.toml";
  const Scenario big = load_scenario(genesis, {{"vessel.mv_W", "1000"}, {"vessel.mv_H", "1000"}});
  try {
    run_scenario(big, RunOptions{});
    FAIL() << "a genesis of 4.6e10 grains was not refused";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(genesis + ": key 'vessel.mv_W'"), std::string::npos) << m;
    EXPECT_NE(m.find("GB of memory (4.6"), std::string::npos) << m;
  }
  if (machine_memory_bytes() > 4e11) return;  // a machine where 5e8 particles fit
  try {
    parse_scenario(test::read_bytes(test::source_dir() + "/examples/settle_2d.toml"), "settle.toml",
                   {{"particles.cloud.count", "500000000"}});
    FAIL() << "a plain run of 5e8 particles was not refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("500.0 GB of memory"), std::string::npos) << e.what();
  }
}

TEST(Checkpoint, BrazilianAndDirectTensionTestsContinueFromACheckpointToTheSameOutputs) {
  const fs::path base = fs::temp_directory_path() / fmt::format("grainlab_ck_labs_{}", ::getpid());
  fs::remove_all(base);
  const std::string tests[2] = {
      fmt::format("[scenario]\nname = \"bz\"\ndimension = 2\n[specimen]\nfile = \"{}\"\ncarve = \"disk\"\ncarve_W = 36.0e-3\n"
                  "[diametral]\ndc_eRate = 0.5\n",
                  test::block_specimen()),
      fmt::format("[scenario]\nname = \"tt\"\ndimension = 2\n[specimen]\nfile = \"{}\"\n[tension]\ntt_eRate = 0.5\n",
                  test::small_specimen())};
  for (const std::string& body : tests) {
    const Scenario sc =
        parse_scenario(body + "[output]\nhistory_every = 100\nreport = false\n[checkpoint]\nevery_steps = 1000\nkeep = 100\n", "lab.toml");
    RunOptions o;
    o.out_dir = (base / "a").string();
    const nlohmann::json full = run_scenario(sc, o);
    const auto files = list_checkpoints(o.out_dir);
    ASSERT_GE(files.size(), 2u) << sc.name;
    // Continue from the middle checkpoint in a copy of the folder, on 1 thread.
    std::string from;
    const nlohmann::json cont = continue_copy_from_middle(base, sc, files, &from);
    for (const char* f : {"history.csv", "breaks.csv", "snapshots/series.pvd"})
      EXPECT_TRUE(read(base / "a" / f) == read(base / "b" / f)) << sc.name << " " << f;
    EXPECT_EQ(summary_without_timing(base / "a"), summary_without_timing(base / "b")) << sc.name;
    EXPECT_GT(cont["resumed_from_step"].get<std::int64_t>(), 0) << sc.name;
    std::printf("%s: %lld steps, continued from %s: the same history, breaks and summary\n", sc.name.c_str(),
                static_cast<long long>(full["steps"].get<long long>()), from.c_str());
    fs::remove_all(base);
  }
}

TEST(Checkpoint, ASpringNetworkTestContinuesFromItsPreloadAndFromItsLoadingToTheSameOutputs) {
  const fs::path base = fs::temp_directory_path() / fmt::format("grainlab_ck_sn_{}", ::getpid());
  fs::remove_all(base);
  const Scenario sc = parse_scenario(R"(
[scenario]
name = "sn"
units = "reduced"
seed = 8
[spring_network]
particles = 2000
grains = 8
material = "elastic_plastic_weak"
[triaxial]
pressure = 0.05
strain_rate = 4e-4
max_strain = 0.03
sample_every = 50
relax_time = 20.0
[integration]
dt = 0.05
[output]
report = false
snapshot_every = 1000
[checkpoint]
every_steps = 200
keep = 100
)",
                                     "sn.toml");
  RunOptions o;
  o.out_dir = (base / "a").string();
  o.threads = 2;
  const nlohmann::json full = run_scenario(sc, o);
  const std::int64_t preload = full["preload_steps"].get<std::int64_t>();
  ASSERT_GT(preload, 200);
  EXPECT_GT(full["bonds_broken"]["BG"].get<int>() + full["bonds_broken"]["BB"].get<int>(), 0);
  for (std::int64_t step : {std::int64_t{200}, (preload / 200 + 2) * 200}) {  // preload phase, loading phase
    fs::remove_all(base / "b");
    fs::copy(base / "a", base / "b", fs::copy_options::recursive);
    fs::remove(base / "b" / "summary.json");
    RunOptions r;
    r.out_dir = (base / "b").string();
    r.restart_file = checkpoint_path(r.out_dir, step);
    r.threads = 1;
    run_scenario(sc, r);
    for (const char* f : {"history.csv", "breaks.csv", "snapshots/series.pvd"})
      EXPECT_TRUE(read(base / "a" / f) == read(base / "b" / f)) << "from step " << step << ": " << f;
    EXPECT_EQ(summary_without_timing(base / "a"), summary_without_timing(base / "b")) << "from step " << step;
  }
  omp_set_num_threads(omp_get_num_procs());
  fs::remove_all(base);
}

TEST(Checkpoint, APlainGranularRunContinuesFromACheckpointToTheSameOutputs) {
  // 300 disks settling under gravity in a bin (walls, friction: contact histories), checkpoints
  // every 2000 steps; continued on 1 thread from the middle one in a copy of the folder: the same
  // history, snapshots and summary as the uninterrupted run.
  const fs::path base = fs::temp_directory_path() / fmt::format("grainlab_ck_plain_{}", ::getpid());
  fs::remove_all(base);
  const std::string text = test::read_bytes(test::source_dir() + "/examples/settle_2d.toml");
  const Scenario sc = parse_scenario(text + "\n[checkpoint]\nevery_steps = 2000\nkeep = 100\n", "settle.toml",
                                     {{"particles.cloud.count", "300"}, {"run.steps", "10000"}, {"output.history_every", "500"},
                                      {"output.snapshot_every", "2500"}, {"output.report", "false"}});
  RunOptions o;
  o.out_dir = (base / "a").string();
  run_scenario(sc, o);
  const auto files = list_checkpoints(o.out_dir);
  ASSERT_GE(files.size(), 4u);
  const nlohmann::json cont = continue_copy_from_middle(base, sc, files);
  EXPECT_GT(cont["resumed_from_step"].get<std::int64_t>(), 0);
  for (const char* f : {"history.csv", "snapshots/series.pvd"}) EXPECT_TRUE(read(base / "a" / f) == read(base / "b" / f)) << f;
  for (const auto& e : fs::directory_iterator(base / "a" / "snapshots"))
    EXPECT_TRUE(read(e.path()) == read(base / "b" / "snapshots" / e.path().filename())) << e.path();
  EXPECT_EQ(summary_without_timing(base / "a"), summary_without_timing(base / "b"));
  fs::remove_all(base);
}

TEST(Checkpoint, AMaterialGenesisContinuesFromEachPhaseToTheSameSpecimen) {
  // SS_ContactBonded in 2D packed by grain scaling and by boundary contraction, checkpoints every
  // 1000 steps; continued on 1 thread from the first checkpoint (the grains still growing) and
  // from the middle one (scaling or contraction): the same history, specimen and summary.
  const std::string text = test::read_bytes(test::source_dir() + "/examples/rock/ss_contactbonded_2d_genesis.toml");
  for (const char* proc : {"1", "0"}) {
    const fs::path base = fs::temp_directory_path() / fmt::format("grainlab_ck_genesis_{}_{}", ::getpid(), proc);
    fs::remove_all(base);
    std::vector<Override> set = {{"packing.pk_procCode", proc}, {"output.report", "false"}};
    if (proc[0] == '0') set.insert(set.end(), {{"packing.pk_nc", "0.25"}, {"packing.pk_vLimit", "1.0"}});
    const Scenario sc = parse_scenario(text + "\n[checkpoint]\nevery_steps = 1000\nkeep = 1000\n", "g.toml", set);
    RunOptions o;
    o.out_dir = (base / "a").string();
    o.threads = 2;
    const nlohmann::json full = run_scenario(sc, o);
    const auto files = list_checkpoints(o.out_dir);
    ASSERT_GE(files.size(), 6u) << proc;
    const std::string specimen = full["specimen_file"].get<std::string>();
    for (std::size_t pick : {std::size_t{0}, files.size() / 2}) {
      fs::remove_all(base / "b");
      fs::copy(base / "a", base / "b", fs::copy_options::recursive);
      fs::remove(base / "b" / "summary.json");
      RunOptions r;
      r.out_dir = (base / "b").string();
      r.restart_file = (base / "b" / "checkpoints" / fs::path(files[pick]).filename()).string();
      r.threads = 1;
      const nlohmann::json cont = run_scenario(sc, r);
      EXPECT_GT(cont["resumed_from_step"].get<std::int64_t>(), 0);
      for (const std::string& f : {std::string("history.csv"), specimen})
        EXPECT_TRUE(read(base / "a" / f) == read(base / "b" / f)) << "procedure " << proc << " from " << files[pick] << ": " << f;
      EXPECT_EQ(summary_without_timing(base / "a"), summary_without_timing(base / "b")) << proc << " " << files[pick];
    }
    std::printf("procedure %s: %lld packing steps, %zu checkpoints; continued from the first and the middle one\n", proc,
                static_cast<long long>(full["steps"].get<long long>()), files.size());
    omp_set_num_threads(omp_get_num_procs());
    fs::remove_all(base);
  }
}

TEST(Faults, ABondThatLosesItsBrokenStateOrBreaksTwiceStopsTheRun) {
  // Two point particles bonded at r0 = 1 and pulled apart past eps_max = 0.1: the bond breaks
  // once, its record counted. Then its state is damaged by hand: healed (intact again), or healed
  // while still stretched so that it breaks a second time; the next neighbour build stops the run.
  for (const bool twice : {false, true}) {
    System s;
    s.dim = 3;
    s.rotation = false;
    for (int a = 0; a < 3; ++a) {
      s.box.lo[a] = -10;
      s.box.hi[a] = 10;
    }
    s.pair_model = PairInteraction<SpringPair>{ParamTable<SpringPair::Params>(SpringPair::Params{1.0, 0.0}), {}};
    s.bond_params = ParamTable<SpringBond::Params>(3, SpringBond::Params{1.0, 0.1, 0.1, 0.0});
    s.particles.add_point(0, Vec3(0, 0, 0), 0.45, 1.0);
    s.particles.add_point(1, Vec3(1, 0, 0), 0.45, 1.0);
    s.particles.v[0] = Vec3(-0.5, 0, 0);
    s.particles.v[1] = Vec3(0.5, 0, 0);
    s.bonds.add(0, 1, 0, 1, 0, 1.0);
    s.neighbor.skin = 0.3;
    s.integration.dt = 0.01;
    s.build_neighbors();
    s.start();
    int steps = 0;
    while (!s.bonds.broken(0) && steps < 1000) {
      s.advance();
      ++steps;
    }
    ASSERT_TRUE(s.bonds.broken(0));
    EXPECT_EQ(s.breaks().size(), 1u);
    s.build_neighbors();  // consistent: one mark, one record
    s.bonds.flags[0] = 0;
    if (twice) s.advance();  // still stretched: broken and recorded again
    try {
      s.build_neighbors();
      ADD_FAILURE() << "a damaged break record was not noticed";
    } catch (const RunError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(twice ? "1 bonds or flat-joint elements are marked broken, but 2 breaks were recorded"
                                : "0 bonds or flat-joint elements are marked broken, but 1 breaks were recorded"),
                std::string::npos)
          << what;
      EXPECT_NE(what.find("lost its broken state"), std::string::npos) << what;
    }
  }
}
