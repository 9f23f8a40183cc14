// Carving, the diametral-compression (Brazilian) test and the direct-tension test
// (docs/lab/specimens.md, docs/lab/diametral.md, docs/lab/tension.md), and the measurement-based
// against the wall-based stress of a confined specimen at rest.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "analysis/strength.hpp"
#include "core/error.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"
#include "lab/diametral.hpp"
#include "lab/labtest.hpp"
#include "lab/runner.hpp"
#include "lab/sweep.hpp"
#include "lab_helpers.hpp"

namespace grainlab {
namespace {

namespace fs = std::filesystem;
using test::block_specimen;
using test::hexagonal_constants;
using test::read_csv;
using test::small_specimen;
using test::write_lattice_specimen;

Vec3 jvec(const nlohmann::json& j) { return Vec3(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); }

TEST(Carving, KeepsTheGrainsInsideTheShapeAndOnlyTheirInterfaces) {
  const Real R = 1e-3;
  const std::string path = write_lattice_specimen(16, 30, R, 1e8, 2.0);
  nlohmann::json j = read_specimen_json(path);
  const std::size_t n0 = j["particles"]["gid"].size();
  // The lattice's grain extents are centred at (-R/2, 0): rows alternate by half a spacing.
  CarveSpec c;
  c.shape = "disk";
  c.W = 20e-3;
  c.center = Vec3(0.0, 0.0, 0.0);
  std::set<Gid> expect;
  for (std::size_t i = 0; i < n0; ++i) {
    const Vec3 x = jvec(j["particles"]["x"][i]);
    if (std::hypot(x.x(), x.y()) <= 10e-3) expect.insert(j["particles"]["gid"][i].get<Gid>());
  }
  const std::size_t removed = carve_specimen_json(j, c, 2);
  const auto& p = j["particles"];
  EXPECT_EQ(removed, n0 - expect.size());
  ASSERT_EQ(p["gid"].size(), expect.size());
  for (const std::string key : {"x", "v", "w", "q", "x0", "radius", "mass", "inertia", "fix", "type"}) EXPECT_EQ(p[key].size(), expect.size()) << key;
  std::set<Gid> kept;
  for (const auto& g : p["gid"]) kept.insert(g.get<Gid>());
  EXPECT_EQ(kept, expect);
  // Every interface left joins two kept grains, and every lattice bond between kept grains is
  // left: in a hexagonal lattice each bond joins centres 2R apart.
  std::size_t lattice_bonds = 0;
  std::vector<Vec3> xs;
  for (const auto& x : p["x"]) xs.push_back(jvec(x));
  for (std::size_t a = 0; a < xs.size(); ++a)
    for (std::size_t b = a + 1; b < xs.size(); ++b)
      if (std::abs((xs[a] - xs[b]).norm() - 2 * R) < 1e-9) ++lattice_bonds;
  const auto& it = j["interfaces"];
  EXPECT_EQ(it["gi"].size(), lattice_bonds);
  EXPECT_EQ(it["state"].size(), lattice_bonds);
  for (std::size_t k = 0; k < it["gi"].size(); ++k) {
    EXPECT_TRUE(kept.count(it["gi"][k].get<Gid>()));
    EXPECT_TRUE(kept.count(it["gj"][k].get<Gid>()));
  }
  EXPECT_TRUE(j["walls"].empty());
  EXPECT_EQ(j["meta"]["carved"]["shape"], "disk");
  // The carved specimen loads, and its geometry is the carving's.
  nlohmann::json meta = j["meta"];
  const System s = specimen_from_json(j, "carved");
  const SpecimenGeometry g = specimen_geometry(s, meta);
  EXPECT_EQ(g.shape, "disk");
  EXPECT_TRUE(g.carved);
  EXPECT_DOUBLE_EQ(g.W, 20e-3);
  fs::remove(path);
}

TEST(Carving, AShapeLargerThanTheBlockIsRefusedNamingTheKey) {
  const std::string path = write_lattice_specimen(8, 8, 1e-3, 1e8, 2.0);
  nlohmann::json j = read_specimen_json(path);
  CarveSpec c;
  c.shape = "rectangle";
  c.W = 10e-3;
  c.H = 100e-3;
  try {
    carve_specimen_json(j, c, 2);
    ADD_FAILURE() << "a rectangle taller than the block was carved";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("specimen.carve"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not fit"), std::string::npos) << e.what();
  }
  fs::remove(path);
}

TEST(LabScenario, BadSpecimenDiametralAndTensionParametersAreRejectedNamingTheKey) {
  const std::string dir = fs::temp_directory_path().string();
  const std::string spec = dir + "/grainlab_lab_dummy.specimen.json";
  std::ofstream(spec) << "{}";
  auto msg = [&](int dim, const std::string& body) {
    try {
      parse_scenario(fmt::format("[scenario]\ndimension = {}\n[specimen]\nfile = \"grainlab_lab_dummy.specimen.json\"\n{}", dim, body),
                     dir + "/lab.toml");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(msg(2, "carve = \"disk\"\ncarve_W = 0.05\n[diametral]\ndc_eRate = 0.1\n"), "");
  EXPECT_EQ(msg(3, "carve = \"cylinder\"\ncarve_W = 0.05\ncarve_H = 0.02\n[diametral]\ndc_eRate = 0.1\ndc_w = 0.01\ndc_d = 0.03\n"), "");
  EXPECT_EQ(msg(3, "[tension]\ntt_eRate = 0.1\ntt_tg = 0.005\n"), "");
  EXPECT_NE(msg(2, "carve = \"cylinder\"\ncarve_W = 0.05\ncarve_H = 0.02\n[diametral]\ndc_eRate = 0.1\n").find("specimen.carve"), std::string::npos);
  EXPECT_NE(msg(2, "carve = \"disk\"\n[diametral]\ndc_eRate = 0.1\n").find("specimen.carve_W"), std::string::npos);
  EXPECT_NE(msg(2, "carve = \"disk\"\ncarve_W = 0.05\ncarve_H = 0.05\n[diametral]\ndc_eRate = 0.1\n").find("specimen.carve_H"), std::string::npos);
  EXPECT_NE(msg(3, "carve = \"cuboid\"\ncarve_W = 0.05\ncarve_H = 0.05\n[tension]\ntt_eRate = 0.1\n").find("specimen.carve_D"), std::string::npos);
  EXPECT_NE(msg(2, "carve_W = 0.05\n[diametral]\ndc_eRate = 0.1\n").find("specimen.carve_W"), std::string::npos);
  EXPECT_NE(msg(2, "[diametral]\n").find("diametral.dc_eRate"), std::string::npos);
  EXPECT_NE(msg(2, "[diametral]\ndc_eRate = 0.1\ndc_d = 0.01\n").find("diametral.dc_d"), std::string::npos);
  EXPECT_NE(msg(2, "[diametral]\ndc_eRate = 0.1\ndc_loadFac = 1.5\n").find("diametral.dc_loadFac"), std::string::npos);
  EXPECT_NE(msg(2, "[diametral]\ndc_eRate = 0.1\ndc_loadCode = 1\n").find("diametral.dc_stages"), std::string::npos);
  EXPECT_NE(msg(2, "[tension]\ntt_eRate = -0.1\n").find("tension.tt_eRate"), std::string::npos);
  EXPECT_NE(msg(2, "[tension]\ntt_eRate = 0.1\ntt_tg = 0\n").find("tension.tt_tg"), std::string::npos);
  EXPECT_NE(msg(2, "[tension]\ntt_eRate = 0.1\n[diametral]\ndc_eRate = 0.1\n").find("one lab test per scenario"), std::string::npos);
  fs::remove(spec);
}

nlohmann::json run_lab(const std::string& specimen, int dim, const std::string& body, const std::string& out, System* final = nullptr) {
  const std::string text = fmt::format("[scenario]\nname = \"lab\"\ndimension = {}\n[specimen]\nfile = \"{}\"\n{}\n"
                                       "[integration]\nsafety = 0.2\n[output]\nhistory_every = 100\nreport = false\nsnapshots = false\n",
                                       dim, specimen, body);
  const Scenario sc = parse_scenario(text, "lab.toml");
  RunOptions o;
  o.out_dir = out;
  return run_scenario(sc, o, final);
}

TEST(Diametral, TheBrazilianStrengthIsTwoFmaxOverPiDtAndTheFirstCracksAreTensileAlongTheLoadedDiameter) {
  const std::string out = (fs::temp_directory_path() / "grainlab_dc").string();
  const nlohmann::json s =
      run_lab(block_specimen(), 2, "carve = \"disk\"\ncarve_W = 38.0e-3\n[diametral]\ndc_eRate = 0.2\n", out);
  ASSERT_EQ(s["stop_reason"], "post_peak") << s.dump(1);
  const Real F = s["peak_force_N"], D = s["diameter_m"], t = s["thickness_m"];
  EXPECT_DOUBLE_EQ(D, 38.0e-3);
  EXPECT_DOUBLE_EQ(t, 1.0);
  EXPECT_NEAR(s["bts_Pa"].get<double>(), 2.0 * F / (kPi * D * t), 1e-12 * s["bts_Pa"].get<double>());
  // The recorded peak is the largest force of the history (written to 9 digits).
  const auto rows = read_csv(out + "/history.csv");
  const std::size_t col = std::find(rows[0].begin(), rows[0].end(), "axial_force") - rows[0].begin();
  Real fmax = 0.0;
  for (std::size_t r = 1; r < rows.size(); ++r) fmax = std::max(fmax, std::stod(rows[r][col]));
  EXPECT_NEAR(fmax, F, 1e-8 * F);
  // The first cracks (10% of those at the peak, at least 5): tensile, and near the loaded
  // diameter x = x_c (a uniform spread over the disk would give a mean |x - x_c| / R of 0.42).
  EXPECT_GE(s["early_cracks"].get<int>(), 5);
  EXPECT_GE(s["early_cracks_tensile_fraction"].get<double>(), 0.8) << s.dump(1);
  EXPECT_LT(s["early_cracks_mean_offset_over_radius"].get<double>(), 0.3) << s.dump(1);
  // Termination: the last sample is the first at or below alpha of the peak, after it.
  const Real last = std::stod(rows.back()[col]);
  EXPECT_LE(last, 0.9 * F);
  std::printf("Brazilian disk (%d grains): F_max %.5g N, sigma_t %.4g Pa, early cracks %.2f tensile at mean |x|/R %.3f\n",
              s["particles"].get<int>(), F, s["bts_Pa"].get<double>(), s["early_cracks_tensile_fraction"].get<double>(),
              s["early_cracks_mean_offset_over_radius"].get<double>());
}

TEST(Diametral, ASpecimenThatIsNotADiskIsRefused) {
  const std::string out = (fs::temp_directory_path() / "grainlab_dc_bad").string();
  EXPECT_THROW(run_lab(small_specimen(), 2, "[diametral]\ndc_eRate = 0.2\n", out), InputError);
  try {
    run_lab(block_specimen(), 2, "carve = \"disk\"\ncarve_W = 38.0e-3\n[diametral]\ndc_eRate = 0.2\ndc_g0 = 1e-3\n", out);
    ADD_FAILURE() << "a platen gap smaller than the disk was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("diametral.dc_g0"), std::string::npos) << e.what();
  }
}

TEST(Tension, AHexagonalLatticeGivesTheAnalyticYoungModulusAndTheGripsCarryTheSectionForce) {
  const Real R = 1e-3, emod = 1e8, krat = 2.0;
  const std::string path = write_lattice_specimen(16, 30, R, emod, krat);
  const std::string out = (fs::temp_directory_path() / "grainlab_tt_hex").string();
  System sys;
  const nlohmann::json s = run_lab(path, 2, "[tension]\ntt_eRate = 0.02\nmax_strain = 2e-4\n", out, &sys);
  Real E, nu;
  hexagonal_constants(emod, emod / krat, E, nu);
  EXPECT_NEAR(s["tensile_young_modulus_Pa"].get<double>() / E, 1.0, 0.02) << s.dump(1);
  // The grips hold the ends' axial motion only, so the ends contract nearly freely; the region's
  // lateral strain still feels them a little (5%).
  EXPECT_NEAR(s["tensile_poisson_ratio"].get<double>() / nu, 1.0, 0.05) << s.dump(1);
  // Quasi-static equilibrium: the force each grip pulls with is the force through the mid-height
  // section (the bonds that cross it).
  const auto& P = sys.particles;
  Real ymid = 0.0;
  for (const Vec3& x : P.x) ymid += x.y();
  ymid /= static_cast<Real>(P.size());
  Real f_top = 0.0, f_bottom = 0.0, f_section = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i)
    if (P.fix[i]) (P.x[i].y() > ymid ? f_top : f_bottom) += P.f[i].y();
  visit_interfaces(sys.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k) {
      const auto i = set.links.i[k], j = set.links.j[k];
      if ((P.x[i].y() - ymid) * (P.x[j].y() - ymid) < 0) f_section += (P.x[j].y() > P.x[i].y() ? 1.0 : -1.0) * set.f[k].y();
    }
  });
  EXPECT_GT(f_section, 0.0);
  EXPECT_NEAR(-f_top / f_section, 1.0, 0.01);
  EXPECT_NEAR(f_bottom / f_section, 1.0, 0.01);
  std::printf("hexagonal lattice in tension: E = %.5g Pa (analytic %.5g), nu = %.4f (analytic %.4f); section %.5g N/m, grips %.5g / %.5g N/m\n",
              s["tensile_young_modulus_Pa"].get<double>(), E, s["tensile_poisson_ratio"].get<double>(), nu, f_section, -f_top, f_bottom);
  fs::remove(path);
}

TEST(Tension, ABondedSpecimenBreaksInTensionAndStopsAtAlphaOfThePeak) {
  const std::string out = (fs::temp_directory_path() / "grainlab_tt").string();
  const nlohmann::json s = run_lab(small_specimen(), 2, "[tension]\ntt_eRate = 0.2\n", out);
  ASSERT_EQ(s["stop_reason"], "post_peak") << s.dump(1);
  const Real peak = s["tensile_strength_Pa"];
  EXPECT_GT(peak, 0.0);
  // The cracks are tensile (bond tensile strength 1 MPa, shear 20 MPa).
  EXPECT_GT(s["cracks_tensile"].get<int>(), 0);
  EXPECT_GE(s["cracks_tensile"].get<double>(), 0.9 * (s["cracks_tensile"].get<double>() + s["cracks_shear"].get<double>()));
  // Below the bond strength: a bonded section carries at most sigma_c over its bonded fraction.
  EXPECT_LT(peak, 1.0e6);
  EXPECT_NEAR(s["peak_grip_stress_Pa"].get<double>() / peak, 1.0, 0.15) << s.dump(1);
  const auto rows = read_csv(out + "/history.csv");
  const std::size_t col = std::find(rows[0].begin(), rows[0].end(), "axial_stress_measured") - rows[0].begin();
  EXPECT_LE(std::stod(rows.back()[col]), 0.9 * peak);
  for (std::size_t r = 1; r + 1 < rows.size(); ++r)
    if (std::stod(rows[r][col]) >= peak * (1 - 1e-8)) {
      for (std::size_t q = r; q + 1 < rows.size(); ++q) EXPECT_GT(std::stod(rows[q][col]), 0.9 * peak) << q;
      break;
    }
  std::printf("direct tension: %.4g Pa (grips %.4g Pa), %d tensile / %d shear cracks\n", peak, s["peak_grip_stress_Pa"].get<double>(),
              s["cracks_tensile"].get<int>(), s["cracks_shear"].get<int>());
}

TEST(Compression, MeasurementAndWallStressesAgreeAtRestUnderConfinement) {
  const std::string out = (fs::temp_directory_path() / "grainlab_ct_rest").string();
  const nlohmann::json s =
      run_lab(block_specimen(), 2, "[compression]\nct_testType = 0\nct_Pc = 1.0e6\nct_eRate = 0.2\nmax_strain = 1e-5\n", out);
  const Real wa = s["seated_wall_axial_stress_Pa"], wr = s["seated_wall_radial_stress_Pa"];
  const Real ma = s["seated_measurement_axial_stress_Pa"], mr = s["seated_measurement_radial_stress_Pa"];
  EXPECT_NEAR(wa / 1e6, 1.0, 0.01);
  EXPECT_NEAR(wr / 1e6, 1.0, 0.01);
  EXPECT_NEAR(ma / wa, 1.0, 0.02) << s.dump(1);
  EXPECT_NEAR(mr / wr, 1.0, 0.02) << s.dump(1);
  std::printf("at rest under 1 MPa: walls %.5g / %.5g Pa, measurement region %.5g / %.5g Pa (axial / radial)\n", wa, wr, ma, mr);
}

}  // namespace
}  // namespace grainlab

namespace grainlab {
namespace {

TEST(StrengthEnvelope, RecoversMohrCoulombAndHoekBrownParametersFromTheirOwnCurves) {
  // Mohr-Coulomb, c = 10 MPa, phi = 30 degrees: k = 3, sigma_c = 2 c sqrt(3).
  const Real c = 10e6, phi = 30.0 * kPi / 180.0;
  const Real k = (1 + std::sin(phi)) / (1 - std::sin(phi)), sc = 2 * c * std::cos(phi) / (1 - std::sin(phi));
  std::vector<PeakPoint> mc;
  for (Real s3 : {0.0, 5e6, 10e6, 20e6}) mc.push_back({s3, sc + k * s3});
  const StrengthEnvelope e = fit_strength_envelope(mc);
  ASSERT_TRUE(e.mc_valid);
  EXPECT_NEAR(e.cohesion / c, 1.0, 1e-12);
  EXPECT_NEAR(e.friction_angle, 30.0, 1e-10);
  EXPECT_NEAR(e.mc_r2, 1.0, 1e-12);
  // Hoek-Brown intact rock, m_i = 12, sigma_ci = 150 MPa.
  const Real mi = 12.0, sci = 150e6;
  std::vector<PeakPoint> hb;
  for (Real s3 : {0.0, 5e6, 10e6, 30e6, 60e6}) hb.push_back({s3, s3 + sci * std::sqrt(mi * s3 / sci + 1.0)});
  const StrengthEnvelope h = fit_strength_envelope(hb);
  ASSERT_TRUE(h.hb_valid);
  EXPECT_NEAR(h.hb_mi / mi, 1.0, 1e-6);
  EXPECT_NEAR(h.hb_sigma_ci / sci, 1.0, 1e-6);
  EXPECT_NEAR(h.hb_r2, 1.0, 1e-10);
  // Too few pressures: no envelope.
  EXPECT_FALSE(fit_strength_envelope({{1e6, 5e6}}).mc_valid);
  EXPECT_FALSE(fit_strength_envelope({{1e6, 5e6}, {1e6, 6e6}}).mc_valid);
}

TEST(StrengthEnvelope, ASweepOfConfinedCompressionTestsReportsCohesionFrictionAndMi) {
  const fs::path dir = fs::temp_directory_path() / "grainlab_envelope_sweep";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "base.toml") << fmt::format(R"(
[scenario]
dimension = 2
[specimen]
file = "{}"
[compression]
ct_testType = 0
ct_Pc = 1.0e6
ct_eRate = 0.2
[integration]
safety = 0.2
[output]
history_every = 100
snapshots = false
report = false
)",
                                                  small_specimen());
  std::ofstream(dir / "sweep.toml") << R"(
[sweep]
name = "envelope"
scenario = "base.toml"
[[sweep.parameter]]
key = "compression.ct_Pc"
values = [0.5e6, 2.0e6, 4.0e6]
)";
  SweepOptions so;
  so.out_dir = (dir / "out").string();
  const nlohmann::json s = run_sweep((dir / "sweep.toml").string(), so);
  ASSERT_EQ(s["strength_envelopes"].size(), 1u) << s.dump(1);
  const auto& e = s["strength_envelopes"][0];
  EXPECT_EQ(e["tests"].get<int>(), 3);
  // The peak strength rises with confinement (friction), and the fit says so.
  std::vector<double> peaks;
  for (const auto& c : s["cases"]) peaks.push_back(c["peak_deviator_stress_Pa"].get<double>() + c["confining_pressure_Pa"].get<double>());
  EXPECT_LT(peaks[0], peaks[1]);
  EXPECT_LT(peaks[1], peaks[2]);
  EXPECT_GT(e["mohr_coulomb"]["friction_angle_deg"].get<double>(), 5.0);
  EXPECT_LT(e["mohr_coulomb"]["friction_angle_deg"].get<double>(), 70.0);
  EXPECT_GT(e["mohr_coulomb"]["cohesion_Pa"].get<double>(), 0.0);
  EXPECT_TRUE(e["mohr_coulomb"]["valid"].get<bool>());
  std::printf("envelope of %d confined tests: c = %.4g Pa, phi = %.3g deg (r2 %.3f); Hoek-Brown m_i = %.3g, sigma_ci = %.4g Pa\n",
              e["tests"].get<int>(), e["mohr_coulomb"]["cohesion_Pa"].get<double>(), e["mohr_coulomb"]["friction_angle_deg"].get<double>(),
              e["mohr_coulomb"]["r2"].get<double>(), e["hoek_brown"]["m_i"].get<double>(), e["hoek_brown"]["sigma_ci_Pa"].get<double>());
}

}  // namespace
}  // namespace grainlab
