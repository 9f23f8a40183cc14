// The soft-grain compaction of seed 002 end to end (lab/compaction_run.hpp): the size
// distribution of Eq. (16), the parent assembly and its SVEs (Appendix A), the square-packing
// limit (one void per cell throughout), a random SVE compacted past the void peak with the
// kinematic identity Eq. (3), the birth-death fit of Eq. (4) on data made by the model, the
// scenario's refusals, and the sweep's statistics over realisations.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "genesis/soft_assembly.hpp"
#include "helpers.hpp"
#include "io/checkpoint.hpp"
#include "io/scenario.hpp"
#include "lab/compaction_run.hpp"
#include "lab/runner.hpp"
#include "lab/sweep.hpp"
#include "report/report.hpp"

using namespace grainlab;
namespace fs = std::filesystem;

namespace {

std::string temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("grainlab-soft-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// A small u-PSD SVE (about 8 grains of the seed's radii in a 35 mm cell), coarse mesh, large
// increments: the seed's physics at a test's cost.
const char* kSmallUniform = R"(
[scenario]
name = "small"
dimension = 2
seed = 7
[soft_grains]
distribution = "uniform"
sve_size = 0.035
rings = 4
sve_samples = 200
[compaction]
increment = 0.01
end_psi = 0.995
void_resolution = 30
)";

}  // namespace

TEST(SoftAssembly, BetaDistributionOfEq16) {
  // I_x(1, 1) = x; I_x(2, 3) = 6x^2(1-x)^2 + 4x^3(1-x) + x^4; symmetric a = b: I_0.5 = 1/2.
  for (double x : {0.0, 0.1, 0.37, 0.5, 0.9, 1.0}) {
    EXPECT_NEAR(beta_cdf(x, 1, 1), x, 1e-14);
    const double exact = 6 * x * x * (1 - x) * (1 - x) + 4 * x * x * x * (1 - x) + x * x * x * x;
    EXPECT_NEAR(beta_cdf(x, 2, 3), exact, 1e-13) << x;
    EXPECT_NEAR(beta_quantile(beta_cdf(x, 2.5, 0.7), 2.5, 0.7), x, 1e-12) << x;
  }
  EXPECT_NEAR(beta_cdf(0.5, 3, 3), 0.5, 1e-14);
  EXPECT_NEAR(beta_cdf(0.5, 0.3, 0.3), 0.5, 1e-12);
  // Draws by number: the u-PSD's mean radius 6.25 mm and standard deviation 2.5 / sqrt(12) mm;
  // beta(3, 3)'s SD is the range / sqrt(28).
  Rng rng(3);
  BetaSizeDistribution u{5e-3, 7.5e-3, 1, 1}, g{4e-3, 6e-3, 3, 3};
  const int n = 200000;
  double su = 0, suu = 0, sg = 0, sgg = 0;
  for (int k = 0; k < n; ++k) {
    const double a = u.draw(rng), b = g.draw(rng);
    ASSERT_GE(a, 5e-3);
    ASSERT_LE(a, 7.5e-3);
    su += a, suu += a * a, sg += b, sgg += b * b;
  }
  EXPECT_NEAR(su / n, 6.25e-3, 0.005 * 6.25e-3);
  EXPECT_NEAR(std::sqrt(suu / n - su * su / n / n), 2.5e-3 / std::sqrt(12.0), 0.01 * 2.5e-3 / std::sqrt(12.0));
  EXPECT_NEAR(std::sqrt(sgg / n - sg * sg / n / n), 2e-3 / std::sqrt(28.0), 0.01 * 2e-3 / std::sqrt(28.0));
}

TEST(SoftAssembly, ParentAndSvesAreOverlapFreeAndTheSvesAreClosestToTheParentFirst) {
  Rng rng(11);
  const BetaSizeDistribution psd{5e-3, 7.5e-3, 1, 1};
  const DiskPacking parent = pack_parent(psd, 0.12, 0.80, rng, 1e-4, 400000);
  ASSERT_TRUE(parent.converged) << parent.max_overlap;
  EXPECT_NEAR(parent.packing_fraction(), 0.80, 1e-12);  // the side is set from the drawn areas
  EXPECT_GT(parent.r.size(), 80u);
  // Every pair, minimum image: no overlap deeper than the tolerance.
  for (std::size_t i = 0; i < parent.c.size(); ++i)
    for (std::size_t j = i + 1; j < parent.c.size(); ++j) {
      Vec3 d = parent.c[j] - parent.c[i];
      d.x() -= parent.Lx * std::round(d.x() / parent.Lx);
      d.y() -= parent.Ly * std::round(d.y() / parent.Ly);
      ASSERT_GT(d.norm(), (parent.r[i] + parent.r[j]) - 1.01e-4 * std::min(parent.r[i], parent.r[j]));
    }
  const SveSelection sel = select_sves(parent, 0.04, 300, rng);
  EXPECT_EQ(sel.sampled, 300u);
  ASSERT_GT(sel.kept.size(), 10u);
  EXPECT_LT(sel.kept.size(), sel.sampled);
  for (std::size_t k = 0; k < sel.kept.size(); ++k) {
    EXPECT_LE(std::abs(sel.kept[k].psi - sel.parent_psi), sel.sd_psi);
    if (k) {
      EXPECT_GE(std::abs(sel.kept[k].psi - sel.parent_psi), std::abs(sel.kept[k - 1].psi - sel.parent_psi));
    }
  }
  // The window's disks keep their radii and the window's packing fraction in the periodic SVE.
  const DiskPacking sve = sve_from_window(parent, sel.kept[0], 0.04, 1e-4, 100000);
  EXPECT_EQ(sve.r.size(), sel.kept[0].members.size());
  EXPECT_NEAR(sve.packing_fraction(), sel.kept[0].psi, 1e-12);
  for (const Vec3& c : sve.c) {
    EXPECT_GE(c.x(), 0.0);
    EXPECT_LT(c.x(), 0.04);
  }
}

TEST(SoftCompaction, TheSquareLatticeKeepsOneVoidPerCellToTheEnd) {
  // Seed 002, Fig. 4's square-packing limit: N_v / N_v^0 = 1 throughout, every void alike.
  const std::string dir = temp_dir("lattice");
  std::string log;
  ASSERT_EQ(test::run_cli("run " + test::source_dir() + "/examples/voids/square_lattice.toml --out " + dir, log), 0) << log;
  const CsvTable h = read_csv(dir + "/history.csv");
  const auto n = h.values("N_v"), psi = h.values("psi"), sigma = h.values("sigma_bar"), var = h.values("grain_stress_variance");
  ASSERT_GT(n.size(), 15u);
  // One void per cell at every state, until they all fall below a_min together: 9 or none.
  for (std::size_t k = 0; k + 1 < n.size(); ++k) EXPECT_EQ(n[k], 9.0) << "state " << k;
  EXPECT_TRUE(n.back() == 9.0 || n.back() == 0.0) << n.back();
  for (std::size_t k = 0; k < n.size(); ++k) {
    EXPECT_LT(var[k], 1e-12) << "state " << k;  // alike grains carry alike stresses
    if (k) {
      EXPECT_GT(psi[k], psi[k - 1]);
      EXPECT_GT(sigma[k], sigma[k - 1]);
    }
  }
  std::ifstream in(dir + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["void_peak_ratio"].get<double>(), 1.0);
  if (n.back() == 0.0) {
    EXPECT_EQ(s["stop_reason"], "no_voids");
    EXPECT_GT(psi.back(), 0.98);
  } else {
    EXPECT_EQ(s["stop_reason"], "end_psi");
    EXPECT_GE(psi.back(), 0.99);
  }
  EXPECT_EQ(s["void_grid"]["coarse"]["N_v"].get<int>(), 9);
  EXPECT_EQ(s["void_grid"]["fine"]["N_v"].get<int>(), 9);
  EXPECT_TRUE(fs::exists(dir + "/report.html"));
  EXPECT_TRUE(fs::exists(dir + "/snapshots/grains.pvd"));
  fs::remove_all(dir);
}

TEST(SoftCompaction, ARandomSveFragmentsItsVoidsAndTheRatesObeyEq3) {
  const std::string dir = temp_dir("random");
  const Scenario sc = parse_scenario(kSmallUniform, "small.toml");
  RunOptions ro;
  ro.out_dir = dir;
  const nlohmann::json s = run_soft_grain_compaction(sc, ro);
  EXPECT_EQ(s["model"], "soft_grain_compaction");
  EXPECT_NEAR(s["psi0"].get<double>(), 0.80, 0.05);  // a window within one SD of the parent's 0.80
  EXPECT_EQ(s["unconverged_states"].get<int>(), 0);
  const CsvTable h = read_csv(dir + "/history.csv");
  const auto n = h.values("N_v"), psi = h.values("psi"), av = h.values("A_v_fraction"), avp = h.values("A_v_polygon_fraction");
  const auto ratio = h.values("N_v_ratio"), eps = h.values("eps_p"), overlap = h.values("max_overlap_ratio"), minj = h.values("min_J");
  ASSERT_GT(psi.size(), 10u);
  EXPECT_EQ(ratio.front(), 1.0);
  for (std::size_t k = 1; k < psi.size(); ++k) {
    EXPECT_GT(psi[k], psi[k - 1]);
    EXPECT_GT(minj[k], 0.0);
    EXPECT_LT(overlap[k], 0.5);  // no contact near the depth at which it would be missed
  }
  // The raster's void area against the polygons' complement: within the cells along the grain
  // boundaries while voids are open.
  EXPECT_NEAR(av.front(), avp.front(), 0.01);
  // The void population fragments before it vanishes (seed 002, Fig. 4): it rises above N_v^0
  // and falls from its peak by the end.
  const double peak = s["void_peak_ratio"].get<double>();
  EXPECT_GT(peak, 1.2);
  EXPECT_LT(ratio.back(), peak);
  EXPECT_GT(s["psi_th"].get<double>(), 0.9);
  // The grains' areal strain is their mean pressure over the plane-strain bulk modulus
  // lambda + mu (the cell's mean stress is psi times the grains'): nearly incompressible grains
  // give up a few percent of area only at the stresses of the dense end.
  const auto sxx = h.values("sigma_xx_bar"), syy = h.values("sigma_bar");
  const double E = 0.45e6, nu = 0.495, e_star = E / (1 - nu * nu), bulk = E * nu / ((1 + nu) * (1 - 2 * nu)) + E / (2 * (1 + nu));
  for (std::size_t k = 0; k < eps.size(); ++k) {
    if (eps[k] < 1e-4) continue;
    const double p = e_star * 0.5 * (sxx[k] + syy[k]) / psi[k];
    EXPECT_NEAR(eps[k], p / bulk, 0.1 * p / bulk) << "psi " << psi[k];
  }
  EXPECT_GT(eps.back(), 0.01);
  // Eq. (3) on the simulated path: the rates from the states' differences satisfy the identity
  // up to its discretisation term N~ A~ a~ dpsi^2 / 4, exactly (the analysis' a_v is A_v / N_v);
  // that term is second order in the steps.
  EXPECT_GT(s["eq3"]["intervals"].get<int>(), 10);
  {
    std::vector<double> total, mean;
    for (std::size_t k = 0; k < n.size(); ++k) {
      total.push_back(av[k]);
      mean.push_back(n[k] > 0 ? av[k] / n[k] : 0.0);
    }
    const Eq3Check e = check_eq3(psi, n, total, mean);
    ASSERT_GT(e.psi.size(), 10u);
    for (std::size_t k = 0; k < e.psi.size(); ++k) {
      const double term = e.rate_N[k] * e.rate_A[k] * e.rate_a[k] * e.dpsi[k] * e.dpsi[k] / 4;
      const double scale = std::abs(e.rate_N[k]) + std::abs(e.rate_A[k]) + std::abs(e.rate_a[k]);
      EXPECT_NEAR(e.residual[k], term, 1e-9 * scale) << "interval " << k;
    }
  }
  ASSERT_TRUE(s.contains("eq14"));
  EXPECT_GT(s["eq14"]["beta1"].get<double>(), s["eq14"]["beta0"].get<double>());  // stiffening past Delta_th
  ASSERT_TRUE(s.contains("eq13"));
  EXPECT_GT(s["eq13"]["r2"].get<double>(), 0.99);
  // PDFs for every analysed state: 3 quantities x 20 bins each.
  std::ifstream pdfs(dir + "/void_pdfs.csv");
  std::string line;
  int rows = -1;
  while (std::getline(pdfs, line)) ++rows;
  EXPECT_EQ(rows, static_cast<int>(psi.size()) * 3 * 20);
  // `grainlab analyze voids` on the run folder analyses its last state on the run's own grid
  // and screening: the same count as the run's last row.
  std::string log;
  ASSERT_EQ(test::run_cli("analyze voids " + dir, log), 0) << log;
  std::ifstream vj(dir + "/voids/voids.json");
  const nlohmann::json v = nlohmann::json::parse(vj);
  EXPECT_EQ(v["N_v"].get<double>(), n.back());
  EXPECT_EQ(v["grain_shape"], "polygon");
  EXPECT_EQ(v["grains"].get<int>(), s["grains"].get<int>());
  // The report: Figure 4's chart, the fits over Figure 5's data, Table 3 beside the fits (a u-PSD
  // at nu = 0.495), and the grains drawn at the first, peak and last states.
  ASSERT_EQ(test::run_cli("report " + dir, log), 0) << log;
  std::ifstream page(dir + "/report.html");
  const std::string html((std::istreambuf_iterator<char>(page)), std::istreambuf_iterator<char>());
  for (const char* needle : {"Voids against packing fraction (Figure 4)", "Eq. (14) fit", "Eq. (13) fit", "seed 002, Table 3 (nu = 0.495)",
                             "id=\"grains_0\"", "void peak (psi_th)", "final: Delta_bar"})
    EXPECT_NE(html.find(needle), std::string::npos) << needle;
  // `grainlab analyze compaction`: the same settings repeat the run's void columns exactly; a
  // larger a_min screens more (never more voids at any state); the mechanical columns are the
  // run's; a key of the simulation is refused.
  ASSERT_EQ(test::run_cli("analyze compaction " + dir, log), 0) << log;
  const CsvTable same = read_csv(dir + "/history.csv");
  EXPECT_EQ(same.values("N_v"), n);
  EXPECT_EQ(same.values("A_v_fraction"), av);
  ASSERT_EQ(test::run_cli("analyze compaction " + dir + " --set compaction.screen_a_min=0.02", log), 0) << log;
  const CsvTable re = read_csv(dir + "/history.csv");
  const auto n2 = re.values("N_v");
  ASSERT_EQ(n2.size(), n.size());
  for (std::size_t k = 0; k < n.size(); ++k) EXPECT_LE(n2[k], n[k]) << k;
  EXPECT_EQ(re.values("psi"), psi);
  EXPECT_EQ(re.values("sigma_bar"), h.values("sigma_bar"));
  std::ifstream sj(dir + "/summary.json");
  const nlohmann::json s2 = nlohmann::json::parse(sj);
  EXPECT_EQ(s2["reanalysed"]["compaction.screen_a_min"], "0.02");
  EXPECT_EQ(test::run_cli("analyze compaction " + dir + " --set compaction.increment=0.02", log), 2) << log;
  EXPECT_NE(log.find("only the void analysis and fit keys"), std::string::npos) << log;
  // This run wrote no checkpoints ([checkpoint] not given): --resume has nothing to continue from.
  EXPECT_EQ(test::run_cli("run " + test::source_dir() + "/examples/voids/square_lattice.toml --resume " + dir, log), 2) << log;
  EXPECT_NE(log.find("no intact checkpoint"), std::string::npos) << log;
  fs::remove_all(dir);
}

TEST(SoftCompaction, Eq3IsExactForAlikeVoidsAndEq4RecoversTheModelsRates) {
  // Eq. (3) with N_v fixed: A~ = a~, N~ = 0.
  const std::vector<double> psi = {0.8, 0.82, 0.84, 0.86}, n4 = {10, 10, 10, 10}, a = {1.0, 0.8, 0.6, 0.4};
  std::vector<double> at;
  for (double x : a) at.push_back(10 * x);
  const Eq3Check e = check_eq3(psi, n4, at, a);
  ASSERT_EQ(e.psi.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(e.residual[k], 0.0, 1e-12);
  // Eq. (4): N_v integrated from N~ = r (1 - N / K) - m with K = A_v / a_min, A_v falling
  // linearly; r = 30, m = 5 before psi_th = 0.9, r = 10, m = 60 after. The fit of the
  // differences recovers them to the discretisation of 400 steps.
  std::vector<double> p, N, A;
  const double a_min = 0.05;
  double Nv = 20;
  for (int k = 0; k <= 400; ++k) {
    const double x = 0.8 + 0.15 * k / 400.0, Av = 30.0 * (1.0 - (x - 0.8) / 0.2);
    p.push_back(x);
    N.push_back(Nv);
    A.push_back(Av);
    const double xm = x + 0.5 * 0.15 / 400, Am = 30.0 * (1.0 - (xm - 0.8) / 0.2);
    const double r = xm <= 0.9 ? 30 : 10, m = xm <= 0.9 ? 5 : 60;
    // Midpoint (second-order) step of dN/dpsi = N (r (1 - N / K) - m).
    auto rate = [&](double n) { return n * (r * (1 - n / (Am / a_min)) - m); };
    const double h = 0.15 / 400;
    Nv += h * rate(Nv + 0.5 * h * rate(Nv));
  }
  std::vector<double> mean;
  for (std::size_t k = 0; k < N.size(); ++k) mean.push_back(A[k] / N[k]);
  const Eq3Check rates = check_eq3(p, N, A, mean);
  const Eq4Fit f = fit_eq4(rates, p, N, A, a_min, 0.9);
  ASSERT_TRUE(f.pre && f.post);
  EXPECT_NEAR(f.r_pre, 30, 0.3);
  EXPECT_NEAR(f.m_pre, 5, 0.3);
  EXPECT_NEAR(f.r_post, 10, 0.3);
  EXPECT_NEAR(f.m_post, 60, 0.3);
  EXPECT_GT(f.r2_pre, 0.999);
}

TEST(SoftCompaction, BadScenariosAreRefusedWithTheKeyAndWhatIsAllowed) {
  auto refused = [](const std::string& text, const std::string& needle) {
    try {
      parse_scenario(text, "bad.toml");
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << text;
  };
  const std::string base = "[scenario]\ndimension = 2\n";
  refused("[scenario]\ndimension = 3\n[soft_grains]\n[compaction]\n", "scenario.dimension");
  refused(base + "[soft_grains]\n", "compaction");
  refused(base + "[soft_grains]\nnu = 0.5\n[compaction]\n", "soft_grains.nu");
  refused(base + "[soft_grains]\nr_min = 8e-3\n[compaction]\n", "soft_grains.r_max");
  refused(base + "[soft_grains]\nsve_size = 0.02\n[compaction]\n", "soft_grains.sve_size");
  refused(base + "[soft_grains]\ndistribution = \"beta\"\n[compaction]\n", "soft_grains.beta_a");
  refused(base + "[soft_grains]\ndistribution = \"lognormal\"\n[compaction]\n", "soft_grains.distribution");
  refused(base + "[soft_grains]\n[compaction]\nconnectivity = 6\n", "compaction.connectivity");
  refused(base + "[soft_grains]\npacking_fraction = 0.84\ngap = 0.05\n[compaction]\n", "soft_grains.gap");
  refused(base + "[soft_grains]\n[compaction]\nend_psi = 1.5\n", "compaction.end_psi");
  refused(base + "[soft_grains]\n[compaction]\n[domain]\nlo = [0, 0]\nhi = [1, 1]\n", "domain");
  // The three examples the issue names load.
  for (const char* f : {"square_lattice", "uniform_nu0495", "uniform_nu020"}) {
    EXPECT_NO_THROW(load_scenario(test::source_dir() + "/examples/voids/" + f + ".toml")) << f;
    std::string log;
    EXPECT_EQ(test::run_cli(std::string("check ") + test::source_dir() + "/examples/voids/" + f + ".toml", log), 0) << log;
    EXPECT_NE(log.find("soft-grain compaction"), std::string::npos) << log;
  }
  std::string log;
  EXPECT_EQ(test::run_cli("check " + test::source_dir() + "/examples/voids/uniform_sweep.toml", log), 0) << log;
  EXPECT_NE(log.find("6 case(s)"), std::string::npos) << log;
}

TEST(SoftCompaction, ASweepAveragesRealisationsAtCommonDisplacements) {
  const std::string dir = temp_dir("sweep");
  {
    std::ofstream f(dir + "/base.toml");
    f << kSmallUniform;
    std::ofstream w(dir + "/sweep.toml");
    w << "[sweep]\nname = \"s\"\nscenario = \"base.toml\"\n[[sweep.parameter]]\nkey = \"soft_grains.realisation\"\nvalues = [1, 2]\n"
         "[[sweep.parameter]]\nkey = \"compaction.end_psi\"\nvalues = [0.9]\n";
  }
  SweepOptions so;
  so.out_dir = dir + "/out";
  const nlohmann::json s = run_sweep(dir + "/sweep.toml", so);
  ASSERT_TRUE(s.contains("compaction_groups"));
  ASSERT_EQ(s["compaction_groups"].size(), 1u);
  const nlohmann::json& g = s["compaction_groups"][0];
  EXPECT_EQ(g["realisations"].get<int>(), 2);
  // The two realisations are different SVEs: their psi0 differ, and the group's mean lies
  // between them with the SD of two values |a - b| / sqrt(2).
  double p[2];
  for (int k = 0; k < 2; ++k) {
    std::ifstream in(so.out_dir + "/" + g["cases"][k].get<std::string>() + "/summary.json");
    p[k] = nlohmann::json::parse(in)["psi0"].get<double>();
  }
  EXPECT_NE(p[0], p[1]);
  EXPECT_NEAR(g["psi0"]["mean"].get<double>(), 0.5 * (p[0] + p[1]), 1e-12);
  EXPECT_NEAR(g["psi0"]["sd"].get<double>(), std::abs(p[0] - p[1]) / std::sqrt(2.0), 1e-12);
  // The averaged curves start at the mean psi0 with N_v / N_v^0 = 1 for both.
  const CsvTable c = read_csv(so.out_dir + "/" + g["curves"].get<std::string>());
  ASSERT_GT(c.rows.size(), 10u);
  EXPECT_NEAR(c.values("psi_mean").front(), 0.5 * (p[0] + p[1]), 1e-7);
  EXPECT_EQ(c.values("N_v_ratio_mean").front(), 1.0);
  EXPECT_EQ(c.values("N_v_ratio_sd").front(), 0.0);
  const auto pm = c.values("psi_mean");
  for (std::size_t k = 1; k < pm.size(); ++k) EXPECT_GE(pm[k], pm[k - 1]);  // PCHIP keeps it monotone
  // The sweep page: the group's statistics and its averaged Figure 4 with the one-SD band.
  std::ifstream page(so.out_dir + "/sweep_report.html");
  const std::string html((std::istreambuf_iterator<char>(page)), std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("Compaction: statistics over the realisations"), std::string::npos);
  EXPECT_TRUE(fs::exists(so.out_dir + "/figures/compaction_group0_voids.svg"));
  fs::remove_all(dir);
}

TEST(SoftCompaction, ARunContinuedFromACheckpointWritesTheSameOutputs) {
  // The small u-PSD SVE (friction anchors at its contacts), checkpoints every 4 states; continued
  // from the middle one in a copy of the folder: the same history, PDFs, snapshots and summary.
  namespace fs = std::filesystem;
  const fs::path base(temp_dir("checkpoint"));
  const Scenario sc = parse_scenario(std::string(kSmallUniform) + "[checkpoint]\nevery_steps = 4\nkeep = 100\n", "small.toml");
  RunOptions o;
  o.out_dir = (base / "a").string();
  const nlohmann::json full = run_scenario(sc, o);
  const auto files = list_checkpoints(o.out_dir);
  ASSERT_GE(files.size(), 3u);
  fs::copy(base / "a", base / "b", fs::copy_options::recursive);
  fs::remove(base / "b" / "summary.json");
  RunOptions r;
  r.out_dir = (base / "b").string();
  r.restart_file = (base / "b" / "checkpoints" / fs::path(files[files.size() / 2]).filename()).string();
  const nlohmann::json cont = run_scenario(sc, r);
  EXPECT_GT(cont["resumed_from_step"].get<std::int64_t>(), 0);
  auto bytes = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  for (const char* f : {"history.csv", "void_pdfs.csv", "snapshots/grains.pvd"})
    EXPECT_TRUE(bytes(base / "a" / f) == bytes(base / "b" / f)) << f;
  for (const auto& e : fs::directory_iterator(base / "a" / "snapshots"))
    EXPECT_TRUE(bytes(e.path()) == bytes(base / "b" / "snapshots" / e.path().filename())) << e.path();
  for (const char* k : {"psi_final", "psi_th", "void_peak_ratio", "eq13", "eq14", "stop_reason", "states"})
    EXPECT_EQ(full[k], cont[k]) << k;
  std::printf("%lld states, continued from %s\n", static_cast<long long>(full["states"].get<long long>()),
              fs::path(r.restart_file).filename().c_str());
  fs::remove_all(base);
}
