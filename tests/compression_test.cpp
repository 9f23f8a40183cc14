// The compression test (docs/lab/compression.md): the analytic elastic constants of a bonded
// hexagonal lattice, the confining servo, the termination rule, and the displacement-gradient fit.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "genesis/material.hpp"
#include "io/checkpoint.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"
#include "lab/compression.hpp"
#include "lab/runner.hpp"
#include "lab_helpers.hpp"

namespace grainlab {
namespace {

using test::hexagonal_constants;
using test::read_csv;
using test::small_specimen;
using test::write_lattice_specimen;

namespace fs = std::filesystem;

TEST(Compression, BadTestParametersAreRejectedNamingTheKey) {
  const std::string dir = fs::temp_directory_path().string();
  const std::string spec = dir + "/grainlab_ct_dummy.specimen.json";
  {
    std::ofstream(spec) << "{}";
  }
  auto msg = [&](const std::string& body) {
    try {
      parse_scenario("[scenario]\ndimension = 2\n" + body, dir + "/ct.toml");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string ok = "[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\nct_eRate = 0.1\n";
  EXPECT_EQ(msg(ok), "");
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\nct_testType = 0\nct_eRate = 0.1\n").find("compression.ct_Pc"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\nct_Pc = 1e6\nct_eRate = 0.1\n").find("compression.ct_Pc"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\n").find("compression.ct_eRate"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\nct_eRate = 0.1\nct_loadFac = 1.0\n").find("compression.ct_loadFac"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"missing.json\"\n[compression]\nct_eRate = 0.1\n").find("specimen.file"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\ngenesis = \"x.toml\"\n[compression]\nct_eRate = 0.1\n").find("exactly one"), std::string::npos);
  EXPECT_NE(msg("[specimen]\nfile = \"grainlab_ct_dummy.specimen.json\"\n[compression]\nct_eRate = 0.1\nct_loadCode = 1\n").find("compression.ct_stages"), std::string::npos);
  fs::remove(spec);
}

TEST(Compression, DisplacementGradientFitRecoversAnAffineField) {
  Mat3 G;
  G << 1e-3, 2e-4, 0, -5e-4, -2e-3, 0, 0, 0, 0;
  std::vector<Vec3> a, b;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j) {
      const Vec3 x(0.1 * i, 0.13 * j + 0.01 * i, 0.0);
      a.push_back(x);
      b.push_back(x + G * x + Vec3(0.3, -0.2, 0.0));
    }
  const Mat3 fit = fit_displacement_gradient(a, b, 2);
  EXPECT_LT((fit - G).norm(), 1e-12);
}

TEST(Compression, HexagonalLatticeGivesTheAnalyticYoungModulusAndPoissonRatio) {
  const Real R = 1e-3, emod = 1e8, krat = 2.0;
  const std::string path = write_lattice_specimen(16, 30, R, emod, krat);
  const std::string scenario = fmt::format(R"(
[scenario]
name = "hex"
dimension = 2
[specimen]
file = "{}"
[compression]
ct_testType = 1
ct_eRate = 0.02
max_strain = 2e-4
[integration]
safety = 0.2
[output]
history_every = 100
)",
                                           path);
  const Scenario sc = parse_scenario(scenario, "hex.toml");
  RunOptions opt;
  opt.out_dir = (fs::temp_directory_path() / fmt::format("grainlab_ct_hex_{}", ::getpid())).string();
  const nlohmann::json s = run_scenario(sc, opt);
  Real E, nu;
  hexagonal_constants(emod, emod / krat, E, nu);
  // The peak is the end of loading here (no failure): the moduli come from 25-50% of it.
  EXPECT_NEAR(s["young_modulus_Pa"].get<double>() / E, 1.0, 0.02) << s.dump(1);
  EXPECT_NEAR(s["poisson_ratio"].get<double>() / nu, 1.0, 0.02) << s.dump(1);
  // Gauge grains (Table 8): the gauge strains of the last sample give the lattice's nu too, and
  // the gauge axial strain is the platens' less the grain-platen contact deformation.
  const auto rows = read_csv(opt.out_dir + "/history.csv");
  const auto& h = rows[0];
  auto col = [&](const char* name) { return static_cast<std::size_t>(std::find(h.begin(), h.end(), name) - h.begin()); };
  const Real ea = std::stod(rows.back()[col("axial_strain")]), eg = std::stod(rows.back()[col("axial_strain_gauge")]);
  const Real erg = std::stod(rows.back()[col("radial_strain_gauge")]);
  // (the gauges span the centres of the end grains, h - 2R, and feel the lattice's free edges)
  EXPECT_NEAR(eg / ea, 1.0, 0.05);
  EXPECT_NEAR(-erg / eg / nu, 1.0, 0.1) << erg << " " << eg;
  std::printf("hexagonal lattice: E = %.5g Pa (analytic %.5g), nu = %.4f (analytic %.4f); gauges: axial %.4g (platens %.4g), nu %.4f\n",
              s["young_modulus_Pa"].get<double>(), E, s["poisson_ratio"].get<double>(), nu, eg, ea, -erg / eg);
  fs::remove(path);
  fs::remove_all(opt.out_dir);
}

// A load-unload cycle on the elastic lattice: the unloading branch gives the lattice's analytic
// modulus and Poisson ratio (resilient_modulus_Pa, resilient_poisson_ratio). The axial strain is
// the platens', which includes the grain-platen contacts' deformation (a few per cent here).
TEST(Compression, TheUnloadingBranchOfALatticeGivesItsAnalyticModuli) {
  const Real R = 1e-3, emod = 1e8, krat = 2.0;
  const std::string path = write_lattice_specimen(16, 30, R, emod, krat);
  const std::string scenario = fmt::format(R"(
[scenario]
name = "hex_stages"
dimension = 2
[specimen]
file = "{}"
[compression]
ct_testType = 1
ct_eRate = 0.02
ct_loadCode = 1
ct_stages = [2e-4, -1e-4, 1e-4]
[integration]
safety = 0.2
[output]
history_every = 100
)",
                                           path);
  const Scenario sc = parse_scenario(scenario, "hex_stages.toml");
  RunOptions opt;
  opt.out_dir = (fs::temp_directory_path() / fmt::format("grainlab_ct_hexst_{}", ::getpid())).string();
  const nlohmann::json s = run_scenario(sc, opt);
  Real E, nu;
  hexagonal_constants(emod, emod / krat, E, nu);
  EXPECT_NEAR(s["resilient_modulus_Pa"].get<double>() / E, 1.0, 0.08) << s.dump(1);
  EXPECT_NEAR(s["resilient_poisson_ratio"].get<double>() / nu, 1.0, 0.03) << s.dump(1);
  std::printf("hexagonal lattice, unloading: E_r = %.5g Pa (analytic %.5g), nu_r = %.4f (analytic %.4f)\n",
              s["resilient_modulus_Pa"].get<double>(), E, s["resilient_poisson_ratio"].get<double>(), nu);
  fs::remove(path);
  fs::remove_all(opt.out_dir);
}

nlohmann::json run_test(const std::string& body, const std::string& out) {
  const std::string text = fmt::format("[scenario]\nname = \"ct\"\ndimension = 2\n[specimen]\nfile = \"{}\"\n{}\n[output]\nhistory_every = 100\nreport = false\n",
                                       small_specimen(), body);
  const Scenario sc = parse_scenario(text, "ct.toml");
  RunOptions o;
  o.out_dir = out;
  return run_scenario(sc, o);
}

TEST(Compression, ConfiningPressureIsHeldThroughLoadingToFailure) {
  const std::string out = (fs::temp_directory_path() / "grainlab_ct_confined").string();
  const nlohmann::json s = run_test("[compression]\nct_testType = 0\nct_Pc = 1.0e6\nct_eRate = 0.2\n", out);
  EXPECT_EQ(s["stop_reason"], "post_peak");
  const auto rows = read_csv(out + "/history.csv");
  ASSERT_GT(rows.size(), 20u);
  const auto& h = rows[0];
  const std::size_t col = std::find(h.begin(), h.end(), "radial_stress") - h.begin();
  const std::size_t dcol = std::find(h.begin(), h.end(), "deviator_stress") - h.begin();
  const Real peak = s["peak_deviator_stress_Pa"].get<double>();
  // Up to failure (the peak): the servo holds P_c within eps_P = 1%.
  Real worst = 0.0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    worst = std::max(worst, std::abs(std::stod(rows[r][col]) - 1e6) / 1e6);
    if (std::abs(std::stod(rows[r][dcol]) - peak) <= 1e-8 * peak) break;
  }
  EXPECT_LE(worst, 0.01);
  EXPECT_GT(s["peak_deviator_stress_Pa"].get<double>(), 0.0);
  std::printf("confined at 1 MPa: peak deviator %.4g Pa, largest confining error %.3g%% over %zu samples\n",
              s["peak_deviator_stress_Pa"].get<double>(), 100 * worst, rows.size() - 1);
}

TEST(Compression, LoadingStopsAtTheFirstSampleBelowAlphaOfThePeak) {
  const std::string out = (fs::temp_directory_path() / "grainlab_ct_ucs").string();
  const nlohmann::json s = run_test("[compression]\nct_testType = 1\nct_eRate = 0.2\nct_loadFac = 0.9\n", out);
  ASSERT_EQ(s["stop_reason"], "post_peak");
  const auto rows = read_csv(out + "/history.csv");
  const auto& h = rows[0];
  const std::size_t col = std::find(h.begin(), h.end(), "deviator_stress") - h.begin();
  const Real peak = s["ucs_Pa"].get<double>();
  std::size_t peak_row = 0;
  for (std::size_t r = 1; r < rows.size(); ++r)
    if (std::abs(std::stod(rows[r][col]) - peak) <= 1e-8 * peak) peak_row = r;
  ASSERT_GT(peak_row, 0u);
  // Every sample between the peak and the last is above alpha of the peak; the last is not.
  for (std::size_t r = peak_row; r + 1 < rows.size(); ++r) EXPECT_GT(std::stod(rows[r][col]), 0.9 * peak) << r;
  EXPECT_LE(std::stod(rows.back()[col]), 0.9 * peak);
  EXPECT_GT(s["cracks_tensile"].get<std::size_t>(), 0u);
  // Cracks are in breaks.csv, one row each.
  const std::size_t cracks = s["cracks_tensile"].get<std::size_t>() + s["cracks_shear"].get<std::size_t>();
  EXPECT_EQ(read_csv(out + "/breaks.csv").size() - 1, cracks);
  // And in snapshots/cracks.vtu, one segment each (2D).
  std::ifstream vtu(out + "/snapshots/cracks.vtu", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(vtu)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find(fmt::format("NumberOfCells=\"{}\"", cracks)), std::string::npos);
  EXPECT_NE(text.find(fmt::format("NumberOfPoints=\"{}\"", 2 * cracks)), std::string::npos);
  fs::remove_all(out);
}

TEST(Faults, AConfinedTestWhoseServoCannotSeatTheSpecimenStopsWithTheTargetAndWhatToChange) {
  // 200 steps are too few to bring the specimen to 1 MPa in equilibrium: the run stops (RunError,
  // exit status 1) naming the limit, the stresses reached and the target, and keeps its outputs.
  const std::string out = (fs::temp_directory_path() / "grainlab_ct_unseated").string();
  try {
    run_test("[compression]\nct_testType = 0\nct_Pc = 1.0e6\nct_eRate = 0.2\nct_stepLimit = 200\n", out);
    FAIL() << "an unseated specimen was loaded";
  } catch (const RunError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("ct_stepLimit = 200"), std::string::npos) << m;
    EXPECT_NE(m.find("P_c = 1e+06 Pa"), std::string::npos) << m;
    EXPECT_NE(m.find("radial stress"), std::string::npos) << m;
  }
  EXPECT_TRUE(fs::exists(out + "/history.csv.part"));
  fs::remove_all(out);
}

TEST(Faults, AConfinedTestWhoseServoLosesTheSpecimenStopsInsteadOfReportingTheWrongConfinement) {
  // The radial walls may move at 1e-3 m/s at most while the platens load at 40/s: the radial
  // stress runs away from P_c, and after 50 samples more than half off the run stops, with a
  // checkpoint of the state.
  const std::string out = (fs::temp_directory_path() / "grainlab_ct_servo_lost").string();
  fs::remove_all(out);
  try {
    run_test("[compression]\nct_testType = 0\nct_Pc = 1.0e6\nct_eRate = 40\nct_vLimit = 1e-3\nct_stepLimit = 400000\n"
             "[checkpoint]\nevery_steps = 100000000\n", out);
    FAIL() << "the test went on without its confinement";
  } catch (const RunError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("confining servo lost the specimen"), std::string::npos) << m;
    EXPECT_NE(m.find("newest checkpoint"), std::string::npos) << m;
  }
  EXPECT_FALSE(list_checkpoints(out).empty());
  fs::remove_all(out);
}

}  // namespace
}  // namespace grainlab
