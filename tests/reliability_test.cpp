// Bad input of every kind reaches the user as exit status 2 with the file, key and value, never as
// a crash or a silently wrong run; an interrupted run continues exactly; a run folder is one run's.
// Each test is built from a reproducer of a defect class (docs/fuzzing.md, "Classes found").
#include <gtest/gtest.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "helpers.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/lammps_data.hpp"
#include "io/run_folder.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"
#include "io/toml_text.hpp"
#include "lab_helpers.hpp"
#include "lab/runner.hpp"

namespace grainlab {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::run_cli;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

fs::path scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / fmt::format("grainlab_reliability_{}_{}", name, ::getpid());
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// ------------------------------------------------------------------ specimen files

const json& lattice_specimen() {
  static const json j = [] {
    const std::string path = test::write_lattice_specimen(6, 5, 1e-3, 1e8, 1.5);
    json r = json::parse(test::read_bytes(path));
    fs::remove(path);
    return r;
  }();
  return j;
}

// Every member a reader meets is checked: ids resolve, values are finite and in range.
TEST(SpecimenCheck, EachKindOfDamageIsAnInputErrorNamingTheMember) {
  const json& base = lattice_specimen();
  ASSERT_NO_THROW(check_specimen_json(base, "s.json"));
  ASSERT_GE(base["interfaces"]["gi"].size(), 2u);
  const auto gid0 = base["particles"]["gid"][0];
  struct Case {
    const char* what;
    std::function<void(json&)> damage;
    const char* expect;
  };
  const std::vector<Case> cases = {
      {"an interface end naming no grain", [](json& j) { j["interfaces"]["gi"][0] = 99999; }, "key 'interfaces.gi[0]' = 99999: names no grain"},
      {"a negative id", [](json& j) { j["particles"]["gid"][0] = -5; }, "key 'particles.gid[0]' = -5: out of range"},
      {"a duplicated id", [&](json& j) { j["particles"]["gid"][1] = gid0; }, "key 'particles.gid[1]'"},
      {"an id too large for the engine's index", [](json& j) { j["particles"]["gid"][3] = 1000000000000000LL; }, "key 'particles.gid[3]'"},
      {"a changed id", [](json& j) { j["particles"]["gid"][3] = 5000; }, "names no grain"},
      {"a negative radius", [](json& j) { j["particles"]["radius"][2] = -1e-3; }, "key 'particles.radius[2]' = -0.001: out of range; allowed (0, inf)"},
      {"a zero radius", [](json& j) { j["particles"]["radius"][2] = 0; }, "key 'particles.radius[2]' = 0"},
      {"a zero mass", [](json& j) { j["particles"]["mass"][4] = 0.0; }, "key 'particles.mass[4]'"},
      {"a negative modulus", [](json& j) { j["interfaces"]["params"]["linear"]["emod"] = -1e9; }, "key 'interfaces.params.linear.emod'"},
      {"local damping beyond the schema", [](json& j) { j["local_damping"] = 5; }, "key 'local_damping' = 5: out of range; allowed [0, 0.7]"},
      {"a self-interface", [](json& j) { j["interfaces"]["gj"][0] = j["interfaces"]["gi"][0]; }, "joins a grain to itself"},
      {"a second interface between the same grains",
       [](json& j) {
         auto& it = j["interfaces"];
         it["gi"].push_back(it["gi"][0]);
         it["gj"].push_back(it["gj"][0]);
         it["state"].push_back(it["state"][0]);
       },
       "a second interface between grains"},
      {"a particle outside its box", [](json& j) { j["particles"]["x"][0][0] = 1e3; }, "lies outside the box along x"},
      {"an array of the wrong length", [](json& j) { j["particles"]["radius"].erase(0); }, "key 'particles.radius': has 29 entries; must have 30"},
      {"a non-finite value", [](json& j) { j["particles"]["v"][1][2] = "NaN"; }, "key 'particles.v[1]'"},
      {"a state of the wrong size", [](json& j) { j["interfaces"]["state"][1].erase(0); }, "key 'interfaces.state[1]': must be an array of 7 numbers"},
      {"an unknown wall type",
       [](json& j) {
         j["walls"] = json::array({{{"name", "w"}, {"gid", 0}, {"type", "banana"}, {"point", {0, 0, 0}}, {"normal", {0, 1, 0}},
                                    {"p1", {0, 0, 0}}, {"p2", {0, 0, 0}}, {"axis", {0, 0, 1}}, {"radius", 0}, {"height", 0},
                                    {"emod", 1e9}, {"krat", 1}, {"fric", 0}}});
       },
       "key 'walls[0].type' = \"banana\""},
      {"a missing member", [](json& j) { j["particles"].erase("mass"); }, "key 'particles.mass': missing"},
  };
  for (const Case& c : cases) {
    json j = base;
    c.damage(j);
    const std::string m = message_of([&] { check_specimen_json(j, "s.json"); });
    EXPECT_NE(m.find(c.expect), std::string::npos) << c.what << ": " << m;
    EXPECT_EQ(m.rfind("error: s.json: ", 0), 0u) << c.what << ": the file first: " << m;
    // What the engine reads is refused before any of it is built.
    EXPECT_THROW(specimen_from_json(j, "s.json"), InputError) << c.what;
  }
}

// `check` runs the run's own validation of a lab test's specimen file; `run` refuses it with exit
// status 2 and leaves no output folder behind.
TEST(SpecimenCheck, CheckAndRunRefuseADamagedSpecimenWithExitStatusTwoWritingNothing) {
  const fs::path dir = scratch("lab");
  json j = lattice_specimen();
  j["interfaces"]["gj"][3] = 424242;
  write_file_atomic((dir / "s.json").string(), j.dump());
  std::ofstream(dir / "ucs.toml") << "[scenario]\nname = \"probe\"\ndimension = 2\n[specimen]\nfile = \"s.json\"\n"
                                     "[compression]\nct_testType = 1\nct_eRate = 0.2\n";
  std::string out;
  EXPECT_EQ(run_cli("check " + (dir / "ucs.toml").string(), out), 2) << out;
  EXPECT_NE(out.find("key 'interfaces.gj[3]' = 424242: names no grain"), std::string::npos) << out;
  EXPECT_EQ(run_cli("run " + (dir / "ucs.toml").string() + " --out " + (dir / "out").string(), out), 2) << out;
  EXPECT_FALSE(fs::exists(dir / "out")) << "a refused run left its output folder";
  // A folder given as the specimen file is named as such.
  std::ofstream(dir / "dot.toml") << "[scenario]\nname = \"probe\"\ndimension = 2\n[specimen]\nfile = \".\"\n"
                                     "[compression]\nct_testType = 1\nct_eRate = 0.2\n";
  EXPECT_EQ(run_cli("check " + (dir / "dot.toml").string(), out), 2) << out;
  EXPECT_NE(out.find("is a directory; expected a specimen file"), std::string::npos) << out;
  // The intact file passes the same check, which reports what the run would set up.
  write_file_atomic((dir / "s.json").string(), lattice_specimen().dump());
  EXPECT_EQ(run_cli("check " + (dir / "ucs.toml").string(), out), 0) << out;
  EXPECT_NE(out.find("30 grains"), std::string::npos) << out;
  fs::remove_all(dir);
}

// ------------------------------------------------------------------ TOML limits

TEST(TomlLimits, KeysOfTensOfThousandsOfPartsAreRefusedWithTheirLineBeforeParsing) {
  std::string key = "a";
  for (int k = 0; k < 40000; ++k) key += ".a";
  for (const std::string& text : {"[scenario]\nname = \"x\"\n" + key + " = 1\n", "[scenario]\nname = \"x\"\n[" + key + "]\n",
                                  "[scenario]\nname = \"x\"\n[[" + key + "]]\n"}) {
    const std::string m = message_of([&] { parse_scenario(text, "deep.toml"); });
    EXPECT_NE(m.find("deep.toml:3: a dotted key or table header of more than 32 parts"), std::string::npos) << m.substr(0, 300);
  }
  // Nested arrays and inline tables.
  const std::string m = message_of([] { parse_scenario("x = " + std::string(40, '[') + std::string(40, ']') + "\n", "nest.toml"); });
  EXPECT_NE(m.find("nest.toml:1: arrays, inline tables and headers nested more than 32 deep"), std::string::npos) << m;
  // A --set key of as many parts.
  const std::string ms = message_of([&] { parse_scenario("[scenario]\nname = \"x\"\n", "s.toml", {{key, "1"}}); });
  EXPECT_NE(ms.find("grainlab reads keys of at most 32 parts"), std::string::npos) << ms.substr(0, 300);
  // Larger than the size limit.
  const std::string big(kTomlMaxBytes + 1, '#');
  EXPECT_NE(message_of([&] { check_toml_limits(big, "big.toml"); }).find("may be at most 16 MiB"), std::string::npos);
}

TEST(TomlLimits, DotsAndBracketsInsideStringsAndCommentsDoNotCount) {
  std::string dots(100, '.');
  const std::string text = "a = \"" + dots + "\"\nb = '" + dots + "'\nc = \"\"\"\n" + dots + "\n\"\"\"\nd = '''" + dots +
                           "'''\n# " + dots + std::string(100, '[') + "\ne = \"\\\"" + dots + "\"\nf = [1.5, 2.5, 3.5]\n"
                           "\"g.h.i\".j = 1\nk = \"\"\"a\"\"\"\"\nl." + dots.substr(0, 0) + "m = 2\n";
  EXPECT_NO_THROW(check_toml_limits(text, "ok.toml"));
  EXPECT_NO_THROW(parse_toml_text(text, "ok.toml"));
  // 31 dots (32 parts) pass; 32 are refused, on the right line.
  std::string k31 = "a";
  for (int k = 0; k < 31; ++k) k31 += ".a";
  EXPECT_NO_THROW(check_toml_limits(k31 + " = 1\n", "k.toml"));
  EXPECT_NE(message_of([&] { check_toml_limits("x = 1\n\n" + k31 + ".a = 1\n", "k.toml"); }).find("k.toml:3:"), std::string::npos);
}

TEST(TomlLimits, ADirectoryGivenAsTheScenarioIsNamedAsSuch) {
  const fs::path dir = scratch("dir");
  const std::string m = message_of([&] { load_scenario(dir.string()); });
  EXPECT_NE(m.find("is a directory; expected a scenario file (TOML)"), std::string::npos) << m;
  fs::remove_all(dir);
}

// ------------------------------------------------------------------ memory guards, set-up checks

TEST(MemoryGuard, EveryParticleSourceIsRefusedBeforeItsAllocation) {
  const std::string lattice = R"([scenario]
dimension = 2
[domain]
lo = [-1.0, -1.0]
hi = [1e7, 1e7]
[particles]
density = 2650.0
[particles.lattice]
kind = "square"
counts = [1000000, 1000000]
spacing = 1.0
radius = 0.5
[contact]
emod = 1e7
krat = 1.5
[run]
steps = 10
)";
  const std::string m = message_of([&] { parse_scenario(lattice, "lattice.toml"); });
  EXPECT_NE(m.find("key 'particles.lattice.counts' = [1000000, 1000000]: asks for 1e+12 particles"), std::string::npos) << m;
  std::string soft = R"([scenario]
dimension = 2
[soft_grains]
distribution = "square_lattice"
lattice_count = 1000
rings = 100
[compaction]
)";
  const std::string ms = message_of([&] { parse_scenario(soft, "soft.toml"); });
  EXPECT_NE(ms.find("key 'soft_grains.lattice_count'"), std::string::npos) << ms;
  // A LAMMPS data file is refused at its header's atom count, before its atoms are read.
  std::istringstream data("t\n\n1000000000000 atoms\n");
  const std::string md = message_of([&] { parse_lammps_data(data, "big.data"); });
  EXPECT_NE(md.find("big.data:3: key 'atoms' = 1000000000000: the atoms need about"), std::string::npos) << md;
}

std::string plain_scenario(const std::string& particles, const std::string& extra = "") {
  return "[scenario]\nname = \"p\"\ndimension = 3\n[domain]\nlo = [0.0, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]\n[particles]\n"
         "density = 2650.0\n" +
         particles + "[contact]\nemod = 1e7\nkrat = 1.5\n[run]\nsteps = 10\n" + extra;
}

TEST(SetupCheck, TimeStepsThatAreNotNumbersAndCoincidentParticlesAreInputErrors) {
  const Scenario tiny = parse_scenario(plain_scenario("[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 1e-300\n"
                                                      "[[particles.list]]\nposition = [0.6, 0.5, 0.5]\nradius = 1e-300\n"),
                                       "tiny.toml");
  const std::string m = message_of([&] { prepare(tiny); });
  EXPECT_NE(m.find("error: tiny.toml: the critical time step estimate is inf s"), std::string::npos) << m;
  const Scenario same = parse_scenario(plain_scenario("[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 0.01\n"
                                                      "[[particles.list]]\nposition = [0.3, 0.5, 0.5]\nradius = 0.01\n"
                                                      "[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 0.01\n"),
                                       "same.toml");
  const std::string ms = message_of([&] { prepare(same); });
  EXPECT_NE(ms.find("key 'particles.list[3]': particles particles.list[1] and particles.list[3] are at the same point"),
            std::string::npos)
      << ms;
}

TEST(SetupCheck, AScenarioNameIsAPlainNameNotAPath) {
  for (const char* bad : {"../../x", "a/b", "..", "x\\ny"}) {
    const std::string m =
        message_of([&] { parse_scenario(plain_scenario("", "") + "", "n.toml", {{"scenario.name", fmt::format("\"{}\"", bad)}}); });
    EXPECT_NE(m.find("key 'scenario.name'"), std::string::npos) << bad << ": " << m;
  }
  EXPECT_NO_THROW(parse_scenario(plain_scenario("[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 0.01\n"), "n.toml",
                                 {{"scenario.name", "\"case001_P=0.1\""}}));
}

// ------------------------------------------------------------------ LAMMPS data files

TEST(LammpsData, AFileThatIsNotOneConsistentSpecimenIsRefused) {
  const std::string head = "t\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n\n";
  const std::string masses = "Masses\n\n1 1.0\n\n";
  const std::string atoms = "Atoms # bond\n\n1 0 1 1.0 1.0 1.0\n2 0 1 2.0 1.0 1.0\n\n";
  const std::string bonds = "Bonds\n\n1 1 1 2\n";
  auto refusal = [](const std::string& text) {
    std::istringstream in(text);
    return message_of([&] { parse_lammps_data(in, "d.data"); });
  };
  EXPECT_EQ(refusal(head + masses + atoms + bonds), "");
  EXPECT_NE(refusal("").find("holds no atoms"), std::string::npos);
  EXPECT_NE(refusal("t\n\n0 atoms\n").find("holds no atoms"), std::string::npos);
  for (const char* m : {"0.0", "-1"}) {
    std::string t = head + "Masses\n\n1 " + m + "\n\n" + atoms + bonds;
    EXPECT_NE(refusal(t).find("masses must be positive"), std::string::npos) << m;
  }
  std::string dup = head + masses + atoms + "Bonds\n\n1 1 1 2\n2 1 2 1\n";
  dup.replace(dup.find("1 bonds"), 7, "2 bonds");
  EXPECT_NE(refusal(dup).find("bond 2 joins atoms 2 and 1, which bond 1 joins already"), std::string::npos);
  std::string far = head + masses + "Atoms # bond\n\n1 0 1 1.0 1.0 1.0\n2 0 1 2.0 99.0 1.0\n\n" + bonds;
  EXPECT_NE(refusal(far).find("d.data:19: atom 2 lies at y = 99, more than a box length outside the box"), std::string::npos)
      << refusal(far);
}

// A spring-network test refused for its data file leaves no output folder.
TEST(LammpsData, ARefusedSpringNetworkRunWritesNothing) {
  const fs::path dir = scratch("sn");
  std::ofstream(dir / "bad.data") << "t\n\n2 atoms\n1 atom types\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n\nMasses\n\n1 -1\n";
  std::ofstream(dir / "sn.toml") << "[scenario]\nname = \"sn\"\nunits = \"reduced\"\n[spring_network]\nmaterial = \"elastic_strong\"\n"
                                    "data_file = \"bad.data\"\n";
  std::string out;
  EXPECT_EQ(run_cli("run " + (dir / "sn.toml").string() + " --out " + (dir / "out").string(), out), 2) << out;
  EXPECT_NE(out.find("masses must be positive"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_EQ(run_cli("check " + (dir / "sn.toml").string(), out), 2) << out;
  fs::remove_all(dir);
}

// ------------------------------------------------------------------ the run folder

TEST(RunFolder, ASecondRunOnAFolderInUseIsRefusedAndAKilledRunsLockAndTemporariesAreTakenOver) {
  const fs::path dir = scratch("lock");
  const std::string scenario = (dir / "p.toml").string();
  std::ofstream(scenario) << plain_scenario("[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 0.01\n");
  {
    // Another live process holds the folder.
    fs::create_directories(dir / "out");
    const int fd = ::open((dir / "out" / RunFolder::kLockName).c_str(), O_RDWR | O_CREAT, 0644);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::flock(fd, LOCK_EX), 0);
    ASSERT_EQ(::write(fd, "4242\n", 5), 5);
    std::string out;
    EXPECT_EQ(run_cli("run " + scenario + " --out " + (dir / "out").string(), out), 2) << out;
    EXPECT_NE(out.find("is being written by another grainlab run (process 4242)"), std::string::npos) << out;
    ::close(fd);  // the holder dies: its lock goes with it, the file stays
  }
  // A temporary file of a process that no longer runs.
  const pid_t child = ::fork();
  if (child == 0) _exit(0);
  ::waitpid(child, nullptr, 0);
  const fs::path tmp = dir / "out" / fmt::format("summary.json.tmp-{}", child);
  std::ofstream(tmp) << "half";
  std::string out;
  EXPECT_EQ(run_cli("run " + scenario + " --out " + (dir / "out").string(), out), 0) << out;
  EXPECT_NE(out.find("a run in"), std::string::npos) << out;
  EXPECT_NE(out.find("removed 1 temporary file(s)"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_FALSE(fs::exists(dir / "out" / RunFolder::kLockName)) << "a finished run leaves no lock";
  // A folder that cannot be made is bad input.
  EXPECT_EQ(run_cli("run " + scenario + " --out " + scenario + "/sub", out), 2) << out;
  fs::remove_all(dir);
}

// ------------------------------------------------------------------ checkpoints and resume

TEST(Resume, ACheckpointWhoseHeaderDisagreesWithItsSystemIsRefused) {
  const fs::path dir = scratch("hdr");
  const std::string scenario = (dir / "p.toml").string();
  std::ofstream(scenario) << plain_scenario("[[particles.list]]\nposition = [0.5, 0.5, 0.5]\nradius = 0.01\n",
                                            "[checkpoint]\nat_end = true\n");
  std::string out;
  ASSERT_EQ(run_cli("run " + scenario + " --out " + (dir / "out").string(), out), 0) << out;
  const auto files = list_checkpoints((dir / "out").string());
  ASSERT_EQ(files.size(), 1u);
  const Checkpoint good = read_checkpoint(files[0]);
  for (int k = 0; k < 3; ++k) {
    Checkpoint c = decode_checkpoint(read_file(files[0]), files[0]);
    if (k == 0) c.header.step += 1;
    if (k == 1) c.header.time *= 1.5;
    if (k == 2) c.header.threads = 0;
    const std::string bad = (dir / "bad.grainlab").string();
    write_checkpoint(bad, c);
    EXPECT_EQ(run_cli("run " + scenario + " --restart " + bad + " --out " + (dir / "out2").string(), out), 2) << out;
    EXPECT_NE(out.find("not a usable checkpoint: its header"), std::string::npos) << out;
  }
  (void)good;
  fs::remove_all(dir);
}

// A plain granular run continued from a checkpoint written at a snapshot step has that
// step's snapshot in its series, as the run without the interruption has.
TEST(Resume, APlainRunContinuedFromASnapshotStepKeepsEverySnapshot) {
  const fs::path dir = scratch("snap");
  const std::string scenario = (dir / "p.toml").string();
  std::ofstream(scenario) << "[scenario]\nname = \"p\"\ndimension = 2\nseed = 3\n[domain]\nlo = [0.0, 0.0]\nhi = [0.05, 0.1]\n"
                             "periodic = [true, false]\n"
                             "[particles]\ndensity = 2650.0\n[particles.cloud]\ncount = 150\ndiameter_lo = 2e-3\n"
                             "diameter_up = 3e-3\nregion_lo = [0.0, 0.0]\nregion_hi = [0.05, 0.09]\n"
                             "[contact]\nemod = 1e7\nkrat = 1.5\nfric = 0.5\n[integration]\ngravity = [0.0, -9.81]\n"
                             "[[walls]]\nname = \"floor\"\ntype = \"segment\"\np1 = [0.0, 0.0]\np2 = [0.05, 0.0]\nemod = 1e7\n"
                             "[run]\nsteps = 1200\n[output]\nhistory_every = 100\nsnapshot_every = 300\nreport = false\n"
                             "[checkpoint]\nevery_steps = 300\nkeep = 10\n";
  std::string out;
  ASSERT_EQ(run_cli("run " + scenario + " --out " + (dir / "ref").string(), out), 0) << out;
  const auto files = list_checkpoints((dir / "ref").string());
  ASSERT_GE(files.size(), 2u);
  // The folder as a run killed just after its checkpoint at step 600 leaves it.
  const std::string at = checkpoint_path((dir / "ref").string(), 600);
  ASSERT_TRUE(fs::exists(at)) << at;
  fs::copy(dir / "ref", dir / "cut", fs::copy_options::recursive);
  for (const auto& f : list_checkpoints((dir / "cut").string()))
    if (fs::path(f).filename() != fs::path(at).filename()) fs::remove(f);
  fs::remove(dir / "cut" / "summary.json");
  ASSERT_EQ(run_cli("run " + scenario + " --resume " + (dir / "cut").string(), out), 0) << out;
  EXPECT_EQ(test::read_bytes(dir / "ref" / "snapshots" / "series.pvd"), test::read_bytes(dir / "cut" / "snapshots" / "series.pvd"));
  EXPECT_EQ(test::read_bytes(dir / "ref" / "history.csv"), test::read_bytes(dir / "cut" / "history.csv"));
  const json a = json::parse(test::read_bytes(dir / "ref" / "summary.json")), b = json::parse(test::read_bytes(dir / "cut" / "summary.json"));
  EXPECT_EQ(a["snapshots"], b["snapshots"]);
  fs::remove_all(dir);
}

// A lab test stopped while its own genesis made its specimen continues that genesis from its
// checkpoint and then runs the test: the outputs of the run without the interruption.
TEST(Resume, ALabTestStoppedDuringItsGenesisContinuesIt) {
  const fs::path dir = scratch("gen");
  const std::string scenario = test::source_dir() + "/examples/rock/ss_contactbonded_2d_ucs.toml";
  const std::string sets = " --set checkpoint.every_steps=3000 --set checkpoint.keep=100 --set output.report=false";
  std::string out;
  ASSERT_EQ(run_cli("run " + scenario + " --out " + (dir / "ref").string() + sets, out), 0) << out;
  const auto genesis_ckpts = list_checkpoints((dir / "ref" / "genesis").string());
  ASSERT_GE(genesis_ckpts.size(), 3u);
  // The folder as a kill after the genesis's second checkpoint leaves it: the genesis's streams
  // and that checkpoint, nothing of the test.
  fs::create_directories(dir / "cut");
  fs::copy(dir / "ref" / "genesis", dir / "cut" / "genesis", fs::copy_options::recursive);
  for (std::size_t k = 0; k < genesis_ckpts.size(); ++k)
    if (k != 1) fs::remove(dir / "cut" / "genesis" / "checkpoints" / fs::path(genesis_ckpts[k]).filename());
  fs::remove(dir / "cut" / "genesis" / "summary.json");
  for (const auto& e : fs::directory_iterator(dir / "cut" / "genesis"))
    if (e.path().string().find(".specimen.json") != std::string::npos) fs::remove(e.path());
  ASSERT_EQ(run_cli("run " + scenario + " --resume " + (dir / "cut").string() + sets, out), 0) << out;
  for (const char* f : {"history.csv", "breaks.csv", "genesis/history.csv", "genesis/SS_ContactBonded_2D.specimen.json"})
    EXPECT_EQ(test::read_bytes(dir / "ref" / f), test::read_bytes(dir / "cut" / f)) << f;
  json a = json::parse(test::read_bytes(dir / "ref" / "summary.json")), b = json::parse(test::read_bytes(dir / "cut" / "summary.json"));
  for (json* s : {&a, &b})
    for (const char* k : {"wall_time_s", "loop_time_s", "steps_per_s", "particle_steps_per_s", "peak_memory_bytes",
                          "peak_memory_bytes_per_particle", "resumed_from_step"})
      s->erase(k);
  a["genesis"].erase("genesis_time_s");
  b["genesis"].erase("genesis_time_s");
  EXPECT_EQ(a.dump(), b.dump());
  fs::remove_all(dir);
}

// ------------------------------------------------------------------ walls

// Segment walls find their candidates through the cell grid: the same particles, in the same
// order, as a scan of every particle would.
TEST(WallCandidates, SegmentsCulledByTheGridFindWhatAFullScanFinds) {
  System s = test::open_system(2, {1e7, 1.5, 0.5, 0.0, 0.0}, 0.2);
  Rng rng(7);
  for (Gid k = 0; k < 400; ++k)
    s.particles.add(k, Vec3(rng.uniform(-0.19, 0.19), rng.uniform(-0.19, 0.19), 0.0), rng.uniform(2e-3, 4e-3), 2650.0, 2);
  for (Gid w = 0; w < 60; ++w) {
    Wall wl;
    wl.type = WallType::Segment;
    wl.gid = w;
    wl.p1 = Vec3(rng.uniform(-0.25, 0.25), rng.uniform(-0.25, 0.25), 0.0);
    wl.p2 = wl.p1 + Vec3(rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.0);
    wl.material.emod = 1e7;
    s.walls.push_back(wl);
  }
  s.neighbor.skin = 2e-3;
  s.build_neighbors();
  for (std::size_t w = 0; w < s.walls.size(); ++w) {
    std::vector<std::uint32_t> expect;
    for (std::size_t i = 0; i < s.particles.size(); ++i) {
      Real d;
      Vec3 n, v;
      if (s.walls[w].nearest(s.particles.x[i], d, n, v, false) && d < s.particles.radius[i] + s.neighbor.skin)
        expect.push_back(static_cast<std::uint32_t>(i));
    }
    EXPECT_EQ(s.wall_contacts()[w].idx, expect) << "wall " << w;
  }
}

}  // namespace
}  // namespace grainlab
