// Outputs: a real run through the command line writes the files of docs/outputs.md, complete and
// under their final names; the VTU files decode to the state; bad input exits with status 2 and
// writes nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include "helpers.hpp"
#include "report/plot.hpp"
#include "report/report.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"

namespace fs = std::filesystem;
using namespace grainlab;

namespace {

std::string read(const fs::path& p) { return test::read_bytes(p); }

using test::run_cli;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / fmt::format("grainlab-{}-{}", name, ::getpid());
  fs::remove_all(d);
  return d;
}

const char* kSmall = R"(
[scenario]
name = "small"
dimension = 2
[domain]
lo = [0.0, -0.001]
hi = [0.02, 0.05]
[particles]
density = 2650.0
[particles.cloud]
count = 60
diameter_lo = 1.0e-3
diameter_up = 1.5e-3
region_lo = [0.0, 0.0]
region_hi = [0.02, 0.04]
[contact]
emod = 1.0e7
krat = 1.5
fric = 0.3
[[walls]]
type = "segment"
p1 = [0.0, 0.0]
p2 = [0.02, 0.0]
emod = 1.0e7
[integration]
gravity = [0.0, -9.81]
local_damping = 0.3
[run]
steps = 2000
[output]
history_every = 100
snapshot_every = 1000
progress = "off"
[[measure]]
shape = "box"
lo = [0.002, 0.001]
hi = [0.018, 0.004]
)";

}  // namespace

TEST(Outputs, RunWritesCompleteFilesUnderFinalNames) {
  const fs::path dir = fresh_dir("run");
  const fs::path scen = fs::temp_directory_path() / fmt::format("grainlab-small-{}.toml", ::getpid());
  std::ofstream(scen) << kSmall;
  std::string out;
  ASSERT_EQ(run_cli(fmt::format("run {} --out {} --threads 1", scen.string(), dir.string()), out), 0) << out;
  for (const char* f : {"summary.json", "history.csv", "breaks.csv", "report.html", "scenario.toml", "snapshots/series.pvd"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    EXPECT_EQ(n.find(".part"), std::string::npos) << n;
    EXPECT_EQ(n.find(".tmp"), std::string::npos) << n;
  }
  const auto s = nlohmann::json::parse(read(dir / "summary.json"));
  for (const char* k : {"particles", "steps", "porosity", "coordination_number", "wall_time_s", "steps_per_s", "units"})
    EXPECT_TRUE(s.contains(k)) << k;
  EXPECT_EQ(s["particles"].get<int>(), 60);
  EXPECT_EQ(s["steps"].get<int>(), 2000);
  EXPECT_GT(s["porosity"].get<double>(), 0.0);
  EXPECT_LT(s["porosity"].get<double>(), 1.0);
  const CsvTable h = read_csv((dir / "history.csv").string());
  EXPECT_EQ(h.rows.size(), 21u);  // steps 0, 100, ..., 2000
  EXPECT_EQ(h.header.front(), "step");
  EXPECT_GE(h.column("m1_porosity"), 0);
  EXPECT_EQ(h.rows.back()[0], 2000.0);
  // Three snapshots (0, 1000, 2000) x three blocks.
  const std::string pvd = read(dir / "snapshots/series.pvd");
  std::size_t count = 0;
  for (std::size_t p = 0; (p = pvd.find("<DataSet", p)) != std::string::npos; ++p) ++count;
  EXPECT_EQ(count, 9u);
  fs::remove_all(dir);
  fs::remove(scen);
}

TEST(Outputs, VtuAppendedDataDecodesToTheParticles) {
  const fs::path dir = fresh_dir("vtu");
  const fs::path scen = fs::temp_directory_path() / fmt::format("grainlab-vtu-{}.toml", ::getpid());
  std::ofstream(scen) << kSmall;
  std::string out;
  ASSERT_EQ(run_cli(fmt::format("run {} --out {} --set run.steps=10", scen.string(), dir.string()), out), 0) << out;
  const std::string vtu = read(dir / "snapshots/particles_000000010.vtu");
  const std::size_t us = vtu.find("encoding=\"raw\">");
  ASSERT_NE(us, std::string::npos);
  const char* base = vtu.data() + vtu.find('_', us) + 1;
  // Walk every DataArray: its offset must point at a block whose UInt64 header gives its size,
  // and the blocks must tile the appended section exactly.
  std::size_t pos = 0, arrays = 0, expected_offset = 0;
  double radius_sum = 0;
  while ((pos = vtu.find("<DataArray", pos)) != std::string::npos && pos < us) {
    const std::size_t end = vtu.find("/>", pos);
    const std::string tag = vtu.substr(pos, end - pos);
    const std::size_t op = tag.find("offset=\"") + 8;
    const std::size_t offset = std::stoul(tag.substr(op));
    EXPECT_EQ(offset, expected_offset) << tag;
    std::uint64_t bytes;
    std::memcpy(&bytes, base + offset, 8);
    if (tag.find("Name=\"radius\"") != std::string::npos) {
      EXPECT_EQ(bytes, 60u * 8u);
      for (int i = 0; i < 60; ++i) {
        double r;
        std::memcpy(&r, base + offset + 8 + 8 * i, 8);
        radius_sum += r;
      }
    }
    expected_offset = offset + 8 + bytes;
    ++arrays;
    pos = end;
  }
  EXPECT_GE(arrays, 12u);
  EXPECT_GT(radius_sum / 60, 0.5e-3 * 0.999);
  EXPECT_LT(radius_sum / 60, 0.75e-3 * 1.001);
  fs::remove_all(dir);
  fs::remove(scen);
}

TEST(Outputs, BadInputExitsWithStatus2AndWritesNothing) {
  const fs::path dir = fresh_dir("bad");
  const fs::path scen = fs::temp_directory_path() / fmt::format("grainlab-bad-{}.toml", ::getpid());
  std::string text = kSmall;
  text.replace(text.find("fric = 0.3"), 10, "fric = -0.3");
  std::ofstream(scen) << text;
  std::string out;
  EXPECT_EQ(run_cli(fmt::format("run {} --out {}", scen.string(), dir.string()), out), 2);
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + text.find("fric = -0.3"), '\n'));
  EXPECT_NE(out.find(fmt::format("{}:{}:", scen.string(), line)), std::string::npos) << out;  // file:line
  EXPECT_NE(out.find("contact.fric"), std::string::npos) << out;
  EXPECT_NE(out.find("= -0.3:"), std::string::npos) << out;  // the value as written
  EXPECT_NE(out.find("[0, inf)"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir));
  EXPECT_EQ(run_cli(fmt::format("check {}", scen.string()), out), 2);
  EXPECT_EQ(run_cli("check /no/such/file.toml", out), 2);
  EXPECT_NE(out.find("no such scenario file"), std::string::npos) << out;
  EXPECT_EQ(run_cli(fmt::format("run {} --set integration.dt=1.0", scen.string()), out), 2);
  // A time step above the critical estimate is refused before anything runs.
  std::ofstream(scen) << kSmall;
  EXPECT_EQ(run_cli(fmt::format("run {} --out {} --set integration.dt=1.0", scen.string(), dir.string()), out), 2);
  EXPECT_NE(out.find("integration.dt"), std::string::npos) << out;
  EXPECT_NE(out.find("critical time step"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir));
  // Not TOML at all.
  std::ofstream(scen) << "[scenario\nname = 1\n";
  EXPECT_EQ(run_cli(fmt::format("check {}", scen.string()), out), 2);
  EXPECT_NE(out.find("not valid TOML"), std::string::npos) << out;
  fs::remove(scen);
}

TEST(Outputs, UnstableRunStopsWithStatus1AndACause) {
  // Forcing a time step ten times the estimate is refused as input; a run that goes unstable
  // anyway (grains generated with a huge overlap) stops with status 1 and says why.
  const fs::path dir = fresh_dir("unstable");
  const fs::path scen = fs::temp_directory_path() / fmt::format("grainlab-unst-{}.toml", ::getpid());
  std::ofstream(scen) << R"(
[scenario]
dimension = 3
[domain]
lo = [-0.01, -0.01, -0.01]
hi = [0.01, 0.01, 0.01]
[particles]
density = 2650.0
[[particles.list]]
position = [0.0, 0.0, 0.0]
radius = 1.0e-3
[[particles.list]]
position = [0.0001, 0.0, 0.0]
radius = 1.0e-3
[contact]
emod = 1.0e9
krat = 1.5
[integration]
safety = 1.0
[run]
steps = 1000
)";
  std::string out;
  EXPECT_EQ(run_cli(fmt::format("run {} --out {}", scen.string(), dir.string()), out), 1) << out;
  EXPECT_TRUE(out.find("unstable") != std::string::npos || out.find("left the domain") != std::string::npos) << out;
  fs::remove_all(dir);
  fs::remove(scen);
}

TEST(Outputs, ExamplesAreValid) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(test::source_dir() + "/examples")) {
    if (e.path().extension() != ".toml") continue;
    std::string out;
    EXPECT_EQ(run_cli("check " + e.path().string(), out), 0) << e.path() << "\n" << out;
    ++n;
  }
  EXPECT_GE(n, 20);
  // The example names the lab-test docs and users rely on (seed 000's example materials).
  for (const char* name : {"ss_contactbonded_ucs", "ss_contactbonded_brazilian", "ss_contactbonded_tension", "ag_linear_triaxial",
                           "granite_parallelbonded_ucs", "granite_parallelbonded_brazilian", "granite_flatjointed_ucs",
                           "granite_flatjointed_brazilian"})
    EXPECT_TRUE(fs::exists(test::source_dir() + "/examples/rock/" + name + ".toml")) << name;
}

TEST(Outputs, LabTestReportMarksThePeakOnTheTestsCurve) {
  // A Brazilian history: the force rises to 5 kN at 0.2 mm and falls; the chart of Figure 16
  // marks that sample.
  CsvTable h;
  h.header = {"step", "time", "phase", "axial_strain", "axial_displacement", "axial_force", "tensile_stress", "ratio",
              "cracks_tensile", "cracks_shear"};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k <= 10; ++k) {
    const double d = 0.02e-3 * k, f = k <= 10 ? 5000.0 * (1.0 - std::abs(k - 10) / 10.0) : 0.0;
    h.rows.push_back({double(k), 1e-4 * k, nan, d / 0.05, d, f, 0.0, 1e-3, double(k > 8 ? k - 8 : 0), 0.0});
  }
  h.rows.push_back({11, 1.1e-3, nan, 0.22e-3 / 0.05, 0.22e-3, 4000.0, 0.0, 1e-3, 5, 0});
  nlohmann::json s = {{"model", "diametral_compression_test"}, {"scenario", "bz"}, {"peak_force_N", 5000.0}, {"bts_Pa", 1.27e6}};
  const std::string html = render_report(s, h, "");
  EXPECT_NE(html.find("Axial force (Figure 16)"), std::string::npos);
  EXPECT_NE(html.find("Cracks by failure mode"), std::string::npos);
  const std::size_t c = html.find("<circle");
  ASSERT_NE(c, std::string::npos);
  EXPECT_EQ(html.find("<circle", c + 1), std::string::npos);  // one marker, at the peak
  EXPECT_NE(html.find("F_max 5 kN: sigma_t 1.27 MPa"), std::string::npos);
  // Its position: x = 0.2 mm on an axis 0..0.25 mm (ticks 0.05 mm) spans (560 - 78 - 16) px from 78.
  const Axis ax = nice_axis({0.0, 0.22e-3, 0.2e-3});
  const double px = 78 + (0.2e-3 - ax.lo) / (ax.hi - ax.lo) * (560 - 78 - 16);
  EXPECT_NE(html.find(fmt::format("cx=\"{:.1f}\"", px), c), std::string::npos) << html.substr(c, 80);
}

TEST(Outputs, AnalyzeVoidsOfASavedSpecimen) {
  // A saved 2D state (square lattice of overlapping disks, r/s = 0.56: one closed void per
  // cell), analysed from its specimen file and from its folder; bad options exit 2.
  const fs::path dir = fresh_dir("voids");
  fs::create_directories(dir);
  System sys;
  sys.dim = 2;
  sys.box.dim = 2;
  const int m = 6;
  const double s = 1e-3 / 0.56;
  sys.box.lo = Vec3::Zero();
  sys.box.hi = Vec3(m * s, m * s, 1.0);
  sys.box.periodic = {true, true, false};
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) sys.particles.add(static_cast<Gid>(j * m + i), Vec3(i * s, j * s, 0), 1e-3, 2650.0, 2);
  const fs::path file = dir / "lattice.specimen.json";
  write_specimen(file.string(), sys, nlohmann::json::object());
  std::string out;
  ASSERT_EQ(run_cli(fmt::format("analyze voids {} --cell {}", file.string(), s / 60), out), 0) << out;
  const auto j = nlohmann::json::parse(read(dir / "voids" / "voids.json"));
  EXPECT_EQ(j["N_v"].get<int>(), m * m) << out;
  EXPECT_EQ(j["percolating_voids"].get<int>(), 0);
  // At s/60 the area is within 2% of the exact interstice (s^2 - pi r^2 + 2 lens per cell);
  // refining from s/30 keeps the count and moves the area by 7% (first-order convergence).
  const double r = 1e-3, lens = 2 * r * r * std::acos(s / (2 * r)) - 0.5 * s * std::sqrt(4 * r * r - s * s);
  EXPECT_NEAR(j["a_v"].get<double>() / (s * s - M_PI * r * r + 2 * lens), 1.0, 0.02);
  EXPECT_EQ(j["resolution_check"]["N_v_change"].get<double>(), 0.0);
  EXPECT_LT(std::abs(j["resolution_check"]["A_v_change"].get<double>()), 0.1) << j.dump(1);
  EXPECT_NEAR(j["packing_fraction"].get<double>(), 1.0 - j["A_v"].get<double>() / (m * s * m * s), 1e-9);
  const std::string csv = read(dir / "voids" / "voids.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), m * m + 1);
  // Its page: the labelled voids and the three PDFs, each also a figure file.
  const std::string page = read(dir / "voids" / "report.html");
  for (const char* id : {"void_labels", "void_size_pdf", "void_aspect_pdf", "void_orientation_pdf"}) {
    EXPECT_NE(page.find(fmt::format("id=\"{}\"", id)), std::string::npos) << id;
    EXPECT_TRUE(fs::exists(dir / "voids" / "figures" / (std::string(id) + ".svg"))) << id;
  }
  EXPECT_NE(page.find(fmt::format("{} voids (one colour each)", m * m)), std::string::npos);
  // The folder works too (its one specimen file), with an output folder of one's choice.
  ASSERT_EQ(run_cli(fmt::format("analyze voids {} --cell {} --out {}", dir.string(), s / 30, (dir / "v2").string()), out), 0) << out;
  EXPECT_TRUE(fs::exists(dir / "v2" / "voids.json"));
  // Bad input: exit 2 with the option named.
  EXPECT_EQ(run_cli(fmt::format("analyze voids {} --connectivity 6", file.string()), out), 2);
  EXPECT_NE(out.find("--connectivity"), std::string::npos) << out;
  EXPECT_EQ(run_cli(fmt::format("analyze voids {}", (dir / "missing.specimen.json").string()), out), 2);
  EXPECT_NE(out.find("no such file"), std::string::npos) << out;
  EXPECT_EQ(run_cli(fmt::format("analyze voids {} --a-min -1", file.string()), out), 2);
  fs::remove_all(dir);
}

TEST(Outputs, BenchPrintsItsContractLineAndRunsALammpsDataFileItWrote) {
  // The last line is the contract of DESIGN.md; a spring network written as a LAMMPS data file
  // and read back is the same workload (particles and bonds); bad names exit 2.
  const fs::path dir = fresh_dir("bench");
  fs::create_directories(dir);
  const fs::path data = dir / "network.data";
  std::string out;
  ASSERT_EQ(run_cli(fmt::format("bench spring_network --n 400 --steps 20 --threads 1 --write-data {}", data.string()), out), 0) << out;
  auto last_line = [](const std::string& text) {
    const std::size_t end = text.find_last_not_of('\n');
    return text.substr(text.rfind('\n', end) + 1, end - text.rfind('\n', end));
  };
  const std::string made = last_line(out);
  EXPECT_EQ(made.rfind("particle_steps_per_s=", 0), 0u) << out;
  for (const char* key : {" particles=400 ", " steps=20 ", " threads=1 ", " bytes_per_particle="})
    EXPECT_NE(made.find(key), std::string::npos) << key << " in " << made;
  const std::size_t bonds_pos = out.find(" bonds,");
  ASSERT_NE(bonds_pos, std::string::npos) << out;
  const std::string bonds_made = out.substr(out.rfind(' ', bonds_pos - 1) + 1, bonds_pos - out.rfind(' ', bonds_pos - 1) - 1);
  ASSERT_EQ(run_cli(fmt::format("bench spring_network --data {} --steps 20 --threads 2", data.string()), out), 0) << out;
  EXPECT_NE(last_line(out).find(" particles=400 "), std::string::npos) << out;
  EXPECT_NE(out.find(" " + bonds_made + " bonds,"), std::string::npos) << bonds_made << " in " << out;
  EXPECT_EQ(run_cli("bench no_such_workload", out), 2);
  EXPECT_NE(out.find("unknown workload"), std::string::npos) << out;
  EXPECT_EQ(run_cli(fmt::format("bench granular_linear --data {}", data.string()), out), 2);
  // soft_grains: the deformable-grain SVE, its nodes the particles, the iterations the steps.
  ASSERT_EQ(run_cli("bench soft_grains --n 1500 --steps 50", out), 0) << out;
  const std::string soft = last_line(out);
  EXPECT_EQ(soft.rfind("particle_steps_per_s=", 0), 0u) << out;
  EXPECT_NE(soft.find(" steps=50 "), std::string::npos) << soft;
  EXPECT_NE(out.find("workload soft_grains:"), std::string::npos) << out;
  fs::remove_all(dir);
}
