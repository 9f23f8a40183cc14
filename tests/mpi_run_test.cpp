// Rock lab tests decomposed over MPI ranks (`mpirun -np N grainlab run`, docs/mpi.md): the same
// outputs as the one-process run, to the round-off of the ranks' sums.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lab_helpers.hpp"
#include "process_helpers.hpp"

namespace grainlab {
namespace {

namespace fs = std::filesystem;
using test::csv_difference;
using test::csv_fields;
using test::read;
using test::spawn_group;
using test::wait_exit;

#ifdef GRAINLAB_MPIRUN

// The 2D specimens: a 30 x 50 mm contact-bonded sandstone of 2-3 mm grains (about 300 grains)
// and a 40 x 40 mm block of it to carve a disk from (made once per process).
const std::string& sandstone() {
  static const std::string path = test::make_sandstone_2d("mpi_ct", 30.0e-3, 50.0e-3, 2.0e-3, 3.0e-3);
  return path;
}

// A lab test's scenario: `specimen` lines of [specimen] after its file, then `test`.
std::string lab_scenario(const fs::path& dir, const std::string& name, const std::string& file, const std::string& specimen,
                         const std::string& test) {
  const std::string path = (dir / (name + ".toml")).string();
  std::ofstream(path) << fmt::format(R"([scenario]
name = "{}"
dimension = 2
[specimen]
file = "{}"
{}
{}
[integration]
safety = 0.2
[output]
history_every = 100
snapshot_every = 2000
report = false
)",
                                     name, file, specimen, test);
  return path;
}

// Runs `scenario` as one process and under mpirun on each rank count; history.csv and breaks.csv
// must hold the same rows, every number within `rel` of its column's scale, and the summary the
// same steps, stop reason and crack counts.
// `numbers`: summary values equal to `rel`; `counts`: further summary values equal.
void expect_same_outputs_on_ranks(const fs::path& dir, const std::string& scenario, const std::vector<const char*>& ranks,
                                  double rel, std::size_t min_cracks, const std::vector<const char*>& numbers,
                                  const std::vector<const char*>& counts) {
  test::expect_ranks_match_one_process(
      dir, scenario, ranks, rel, min_cracks, [&](const char* np, const nlohmann::json& s1, const nlohmann::json& s, double dh, double db) {
        for (const char* key : {"stop_reason", "cracks_tensile", "cracks_shear", "cracks_tensile_at_peak", "cracks_shear_at_peak", "particles"})
          EXPECT_EQ(s[key], s1[key]) << key << " on " << np << " ranks";
        for (const char* key : counts) EXPECT_EQ(s[key], s1[key]) << key << " on " << np << " ranks";
        for (const char* key : numbers)
          EXPECT_NEAR(s[key].get<double>(), s1[key].get<double>(), rel * std::abs(s1[key].get<double>())) << key << " on " << np << " ranks";
        std::printf("%s ranks: history.csv largest difference %.3g of its column, breaks.csv %.3g; %zu + %zu cracks; %s %.12g against "
                    "%.12g\n",
                    np, dh, db, s["cracks_tensile"].get<std::size_t>(), s["cracks_shear"].get<std::size_t>(), numbers.front(),
                    s[numbers.front()].get<double>(), s1[numbers.front()].get<double>());
      });
}

TEST(MpiRun, AnUnconfinedCompressionTestDecomposedOverRanksGivesTheOneProcessOutputs) {
  // Platens closing on the specimen to past its peak: the platen loads, the measurement region's
  // strains and stress, the gauges and every crack (contact bonds breaking in tension and shear,
  // recorded by the rank of the lower-id grain, gathered at each history row) as in one process,
  // on 2 and 3 ranks (oversubscribed).
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_ucs_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  expect_same_outputs_on_ranks(dir, lab_scenario(dir, "ucs", sandstone(), "", "[compression]\nct_testType = 1\nct_eRate = 0.2"), {"2", "3"}, 1e-9, 40,
                               {"peak_deviator_stress_Pa", "young_modulus_Pa", "poisson_ratio", "measurement_region_porosity"},
                               {"measurement_region_grains"});
  fs::remove_all(dir);
}

TEST(MpiRun, AConfinedCompressionTestsServoSeesEveryRanksWallContacts) {
  // Seating at P_c = 1 MPa (3500 steps) and loading with the side walls servo-controlled: each
  // servo's gain divides by the wall's active contacts over every rank, and its stress by their
  // normal forces. The loading stops at 0.19% axial strain (about 113 000 steps, 6 cracks). Run
  // on, the two agree to 1e-12 of every column up to step 121 400 and then part: the stresses
  // by 1e-9 at step 121 500, the 14th crack 9 steps apart, the peak (at 0.36%) by 0.04%, as two
  // runs of a brittle specimen whose positions differ by round-off (1e-13) do.
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_txc_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  expect_same_outputs_on_ranks(dir, lab_scenario(dir, "txc", sandstone(), "", "[compression]\nct_testType = 0\nct_Pc = 1.0e6\nct_eRate = 0.2\nmax_strain = 0.0019"),
                               {"2"}, 1e-9, 4, {"peak_deviator_stress_Pa", "seated_measurement_axial_stress_Pa", "young_modulus_Pa"},
                               {"seating_steps", "measurement_region_grains"});
  fs::remove_all(dir);
}

TEST(MpiRun, ADirectTensionTestsGripsMoveTheirGrainsOnEveryRank) {
  // Grip grains at both ends pulled apart (each rank sets the velocity of the grips it holds;
  // the grip-based strain of every step is the grips' mean positions summed over the ranks), to
  // past the tensile peak, on 2 ranks.
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_tension_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  expect_same_outputs_on_ranks(dir, lab_scenario(dir, "tension", sandstone(), "", "[tension]\ntt_eRate = 0.2"), {"2"}, 1e-9, 4,
                               {"tensile_strength_Pa", "peak_grip_stress_Pa", "tensile_young_modulus_Pa"}, {"grip_grains"});
  fs::remove_all(dir);
}

TEST(MpiRun, ABrazilianDiskTestDecomposedOverRanksGivesTheOneProcessOutputs) {
  // A 38 mm disk carved from a block of 2-3 mm grains, seated and split between flat platens, on
  // 2 ranks: the platen force, the cracks and where the first ones are. (3 ranks give the same,
  // byte for byte; only the unconfined test runs on 3 here, because 3 ranks on 2 cores pay a
  // context switch per collective, several per step.)
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_bts_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  expect_same_outputs_on_ranks(dir,
                               lab_scenario(dir, "bts", test::block_specimen(), "carve = \"disk\"\ncarve_W = 38.0e-3",
                                            "[diametral]\ndc_eRate = 0.2"),
                               {"2"}, 1e-9, 4, {"peak_force_N", "bts_Pa", "early_cracks_mean_offset_over_radius"},
                               {"seating_steps", "early_cracks"});
  fs::remove_all(dir);
}

TEST(MpiRun, TheModuliProtocolDecomposedOverRanksGivesTheOneProcessModuli) {
  // A 2000-particle elastic spring network probed by a small hydrostatic and then, from the same
  // state (rank 0 keeps it, the parts are cut again from it), a uniaxial strain, on 2 ranks.
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_moduli_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = (dir / "moduli.toml").string();
  std::ofstream(scenario) << R"([scenario]
units = "reduced"
seed = 2
[spring_network]
particles = 2000
grains = 4
material = "elastic_weak"
[triaxial]
mode = "moduli"
[integration]
dt = 0.05
[output]
report = false
)";
  const std::string log1 = (dir / "one.log").string(), log2 = (dir / "two.log").string();
  pid_t pid = spawn_group({GRAINLAB_BINARY, "run", scenario, "--out", (dir / "one").string(), "--threads", "1"}, log1);
  ASSERT_EQ(wait_exit(pid), 0) << read(log1);
  pid = spawn_group({GRAINLAB_MPIRUN, "-np", "2", "--oversubscribe", GRAINLAB_BINARY, "run", scenario, "--out", (dir / "two").string(),
                     "--threads", "1"},
                    log2);
  ASSERT_EQ(wait_exit(pid), 0) << read(log2);
  EXPECT_NE(read(log2).find("finished on 2 ranks"), std::string::npos) << read(log2);
  const nlohmann::json s1 = nlohmann::json::parse(read(dir / "one" / "summary.json"));
  const nlohmann::json s2 = nlohmann::json::parse(read(dir / "two" / "summary.json"));
  EXPECT_EQ(s1["steps"], s2["steps"]);
  for (const char* key : {"bulk_modulus", "poisson_ratio", "shear_modulus", "constrained_modulus"})
    EXPECT_NEAR(s2[key].get<double>(), s1[key].get<double>(), 1e-9 * std::abs(s1[key].get<double>())) << key;
  csv_difference(dir / "one" / "history.csv", dir / "two" / "history.csv", 1e-9);
  std::printf("moduli on 2 ranks: B = %.12g (one process %.12g), nu = %.12g (%.12g)\n", s2["bulk_modulus"].get<double>(),
              s1["bulk_modulus"].get<double>(), s2["poisson_ratio"].get<double>(), s1["poisson_ratio"].get<double>());
  fs::remove_all(dir);
}

TEST(MpiRun, ADecomposedCompressionTestContinuesFromItsCheckpoint) {
  // The unconfined test above on 2 ranks with a checkpoint every 20 000 steps (rank 0 writes the
  // whole system gathered, with the loop state: the curve, the peak, the crack log), continued
  // from the first on 2 ranks (byte for byte) and as one process (to 1e-9).
  test::allow_mpirun_here();
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab_mpi_ct_resume_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = lab_scenario(dir, "ucs", sandstone(), "",
                                            "[compression]\nct_testType = 1\nct_eRate = 0.2\n[checkpoint]\nevery_steps = 20000\n"
                                            "every_seconds = 0\nkeep = 10");
  test::expect_resumed_runs_match(dir, scenario, 20000, {40000, 60000}, {"2", "1"});
  fs::remove_all(dir);
}

#endif

}  // namespace
}  // namespace grainlab
