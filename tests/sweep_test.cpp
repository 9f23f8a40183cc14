// Sweeps: the product of parameter values runs one case per folder, a finished case is not run
// again (resumption), and TXC/TXE pairs give the TXE/TXC ratios.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "core/error.hpp"
#include "lab/sweep.hpp"

namespace fs = std::filesystem;
using namespace grainlab;

TEST(Sweep, RunsTheProductResumesAndPairsTxcWithTxe) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab-sweep-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "base.toml") << R"(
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
  std::ofstream(dir / "sweep.toml") << R"(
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
  EXPECT_TRUE(is_sweep_file((dir / "sweep.toml").string()));
  EXPECT_EQ(check_sweep((dir / "sweep.toml").string()), 4u);
  const SweepOptions opt{(dir / "out").string(), 1};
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
