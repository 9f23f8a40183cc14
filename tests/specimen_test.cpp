// Bonded materials in the engine: thread-count independence with bonds breaking, the specimen
// file round trip, the cylinder measurement region, and the scenario's rejection of bad material
// parameters.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "genesis/generate.hpp"
#include "genesis/material.hpp"
#include "helpers.hpp"
#include "io/atomic_file.hpp"
#include "io/scenario.hpp"
#include "io/specimen.hpp"
#include "measure/regions.hpp"

namespace grainlab {
namespace {

// 1331 grains on a jittered cubic lattice, parallel-bonded to their touching neighbours with
// weak bonds, shaken by random velocities so that bonds break.
System shaken_bonded_lattice(std::uint64_t seed, MaterialType type = MaterialType::ParallelBonded) {
  System s = dense_cubic_packing(11, 1e-3, seed);  // 1331 grains: above the parallel threshold
  MaterialSpec m;
  m.type = type;
  m.fj_B = 0.8;
  m.fj_G = 0.1;
  m.fj_gap = {1e-6, 0.0};
  m.fj_ten = {2e4, 1e4};
  m.fj_coh = {2e4, 1e4};
  m.fj_rmul_code = 1;
  m.linear = {1e8, 1.5, 0.5};
  m.pb_bemod = 1e8;
  m.pb_bkrat = 1.5;
  m.pb_mcf = 1.0;
  m.pb_ten = {2e4, 1e4};
  m.pb_coh = {2e4, 1e4};
  m.igap = 0.0;
  install_interfaces(s, m, seed);
  s.set_linear({1e8, 1.5, 0.5, 0.0, 0.0});
  s.integration.local_damping = 0.0;
  s.build_neighbors();
  s.integration.dt = 0.2 * s.critical_time_step();
  Rng rng(seed + 7);
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    s.particles.v[i] = 0.05 * Vec3(rng.normal(), rng.normal(), rng.normal());
    s.particles.w[i] = 50.0 * Vec3(rng.normal(), rng.normal(), rng.normal());
  }
  s.start();
  return s;
}

TEST(BondedMaterial, OneAndTwoThreadsGiveBitwiseIdenticalRunsWithBreaks) {
 for (MaterialType type : {MaterialType::ParallelBonded, MaterialType::FlatJointed}) {
  std::vector<System> runs;
  std::vector<std::size_t> breaks;
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    System s = shaken_bonded_lattice(10000, type);
    ASSERT_GT(s.interface_count(), 1024u);  // the interface kernel runs in parallel
    std::size_t nb = 0;
    for (int k = 0; k < 800; ++k) {
      s.advance();
      nb += s.interface_breaks().size();
      s.clear_breaks();
    }
    breaks.push_back(nb);
    runs.push_back(std::move(s));
  }
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_GT(breaks[0], 0u);
  EXPECT_EQ(breaks[0], breaks[1]);
  const auto& a = runs[0].particles;
  const auto& b = runs[1].particles;
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.gid[i], b.gid[i]);
    ASSERT_EQ(a.x[i], b.x[i]) << i;
    ASSERT_EQ(a.w[i], b.w[i]) << i;
  }
 }
}

TEST(BondedMaterial, InterfacesConserveMomentum) {
  System s = shaken_bonded_lattice(10001);
  const Vec3 p0 = s.linear_momentum();
  for (int k = 0; k < 500; ++k) s.advance();
  // Periodic box: linear momentum is conserved exactly up to round-off.
  const Real scale = 1e-3 * 0.05 * std::sqrt(1331.0) * s.particles.mass[0];
  EXPECT_LT((s.linear_momentum() - p0).norm(), 1e-9 * scale);
}

TEST(Specimen, RoundTripRestoresTheStateAndTheRunContinuesIdentically) {
  System s = shaken_bonded_lattice(10002);
  for (int k = 0; k < 300; ++k) s.advance();
  const std::string path = (std::filesystem::temp_directory_path() / "grainlab_specimen_test.json").string();
  write_specimen(path, s, {{"material", "lattice"}});
  nlohmann::json meta;
  System r = read_specimen(path, &meta);
  EXPECT_EQ(meta["material"], "lattice");
  ASSERT_EQ(r.particles.size(), s.particles.size());
  ASSERT_EQ(r.interface_count(), s.interface_count());
  const auto& sa = std::get<InterfaceSet<ParallelBond>>(s.interfaces);
  const auto& sb = std::get<InterfaceSet<ParallelBond>>(r.interfaces);
  for (std::size_t k = 0; k < sa.size(); ++k) {
    ASSERT_EQ(sa.state[k].fn, sb.state[k].fn);
    ASSERT_EQ(sa.state[k].mb, sb.state[k].mb);
    ASSERT_EQ(sa.state[k].flags, sb.state[k].flags);
  }
  // Same forces after the reload: continue both (the pair-law shear history is not part of the
  // specimen, so compare a state at rest: zero every velocity first).
  for (System* x : {&s, &r}) {
    for (auto& v : x->particles.v) v.setZero();
    for (auto& w : x->particles.w) w.setZero();
  }
  r.integration.dt = s.integration.dt;
  r.neighbor = s.neighbor;
  r.build_neighbors();
  r.start();
  s.start();
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    ASSERT_EQ(s.particles.x[i], r.particles.x[r.index_of_gid()[s.particles.gid[i]]]);
  }
  // Every interface gives the same force and moments from the reloaded state.
  for (std::size_t k = 0; k < sa.size(); ++k) {
    ASSERT_EQ(sa.links.gi[k], sb.links.gi[k]);
    ASSERT_EQ(sa.f[k], sb.f[k]) << k;
    ASSERT_EQ(sa.ti[k], sb.ti[k]) << k;
  }
  std::filesystem::remove(path);
}

TEST(Specimen, FlatJointElementsRoundTrip) {
  System s = shaken_bonded_lattice(10003, MaterialType::FlatJointed);
  for (int k = 0; k < 200; ++k) s.advance();
  const std::string path = (std::filesystem::temp_directory_path() / "grainlab_specimen_fj_test.json").string();
  write_specimen(path, s, {});
  System r = read_specimen(path);
  const auto& a = std::get<InterfaceSet<FlatJoint>>(s.interfaces);
  const auto& b = std::get<InterfaceSet<FlatJoint>>(r.interfaces);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.params.shape.size(), b.params.shape.size());
  std::size_t broken = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a.state[k].rbar, b.state[k].rbar);
    ASSERT_EQ(a.state[k].t1, b.state[k].t1);
    ASSERT_EQ(a.state[k].type, b.state[k].type);
    ASSERT_EQ(a.state[k].el.size(), b.state[k].el.size());
    for (std::size_t e = 0; e < a.state[k].el.size(); ++e) {
      ASSERT_EQ(a.state[k].el[e].gap, b.state[k].el[e].gap);
      ASSERT_EQ(a.state[k].el[e].fs, b.state[k].el[e].fs);
      ASSERT_EQ(a.state[k].el[e].m, b.state[k].el[e].m);
      ASSERT_EQ(a.state[k].el[e].flags, b.state[k].el[e].flags);
      broken += !(a.state[k].el[e].flags & kInterfaceBonded);
    }
  }
  EXPECT_GT(broken, 0u);
  std::filesystem::remove(path);
}

TEST(Specimen, Version1FlatJointElementsAreReadIntoTheirFrames) {
  // A version-1 file held each element's shear force and moment as global vectors; the reader
  // takes them along the frame (t1, t2) of the interface's normal at the file's positions. The
  // version-1 file is made from the specimen by writing each element's vectors in global axes.
  System s = shaken_bonded_lattice(10005, MaterialType::FlatJointed);
  for (int k = 0; k < 200; ++k) s.advance();
  nlohmann::json j = specimen_json(s, {});
  const auto& set = std::get<InterfaceSet<FlatJoint>>(s.interfaces);
  const Vec3 L = s.box.length();
  Real fmax = 0.0;
  for (std::size_t k = 0; k < set.size(); ++k) {
    const FlatJoint::State& st = set.state[k];
    Vec3 d = s.particles.x[set.links.j[k]] - s.particles.x[set.links.i[k]];
    for (int a = 0; a < 3; ++a) d[a] -= L[a] * std::round(d[a] / L[a]);
    Vec3 t1, t2;
    FlatJoint::frame(st, d.normalized(), 3, t1, t2);
    nlohmann::json a = nlohmann::json::array({st.rbar, st.t1.x(), st.t1.y(), st.t1.z(), st.ten, st.coh, st.type, st.flags, st.el.size()});
    for (const auto& e : st.el) {
      const Vec3 fs = e.fs[0] * t1 + e.fs[1] * t2, m = e.m[0] * t1 + e.m[1] * t2;
      for (double v : {e.gap, fs.x(), fs.y(), fs.z(), m.x(), m.y(), m.z()}) a.push_back(v);
      fmax = std::max(fmax, e.fs.norm());
    }
    for (const auto& e : st.el) a.push_back(e.flags);
    j["interfaces"]["state"][k] = a;
  }
  j["version"] = 1;
  ASSERT_GT(fmax, 0.0);
  System r = specimen_from_json(j, "version-1 specimen");
  const auto& b = std::get<InterfaceSet<FlatJoint>>(r.interfaces);
  ASSERT_EQ(b.size(), set.size());
  Real worst = 0.0;
  for (std::size_t k = 0; k < set.size(); ++k)
    for (std::size_t e = 0; e < set.state[k].el.size(); ++e) {
      const auto &x = set.state[k].el[e], &y = b.state[k].el[e];
      ASSERT_EQ(x.gap, y.gap);
      ASSERT_EQ(x.flags, y.flags);
      worst = std::max({worst, (x.fs - y.fs).norm(), (x.m - y.m).norm() / 1e-3});
    }
  EXPECT_LT(worst, 1e-12 * fmax);
  // A version this grainlab does not read is refused.
  j["version"] = 3;
  EXPECT_THROW(specimen_from_json(j, "version-3 specimen"), InputError);
}

TEST(Specimen, LinearContactHistoryRoundTripsSoForcesAreTheSame) {
  System s = dense_cubic_packing(7, 1e-3, 10004);
  Rng rng(3);
  for (auto& v : s.particles.v) v = 0.02 * Vec3(rng.normal(), rng.normal(), rng.normal());
  s.start();
  for (int k = 0; k < 300; ++k) s.advance();
  ASSERT_GT(s.linear_contacts().size(), 100u);
  const std::string path = (std::filesystem::temp_directory_path() / "grainlab_specimen_lin_test.json").string();
  write_specimen(path, s, {});
  System r = read_specimen(path);
  for (System* x : {&s, &r}) {
    for (auto& v : x->particles.v) v.setZero();
    for (auto& w : x->particles.w) w.setZero();
  }
  r.integration.dt = s.integration.dt;
  r.neighbor = s.neighbor;
  r.build_neighbors();
  r.start();
  s.start();
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    const std::uint32_t k = r.index_of_gid()[s.particles.gid[i]];
    // Equal up to the order of summation (the reloaded list is built afresh, so a particle may
    // sum its contacts in another order): exact restarts are the checkpoint issue's.
    ASSERT_LE((s.particles.f[i] - r.particles.f[k]).norm(), 1e-12 * (1e-30 + s.particles.f[i].norm() + 1e-3)) << i;
    ASSERT_LE((s.particles.t[i] - r.particles.t[k]).norm(), 1e-12 * (1e-30 + s.particles.t[i].norm() + 1e-9)) << i;
  }
  std::filesystem::remove(path);
}

TEST(Specimen, MissingOrForeignFilesAreInputErrors) {
  EXPECT_THROW(read_specimen("/nonexistent/specimen.json"), InputError);
  const std::string path = (std::filesystem::temp_directory_path() / "grainlab_not_a_specimen.json").string();
  write_file_atomic(path, "{\"format\": \"something else\"}");
  try {
    read_specimen(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a grainlab specimen"), std::string::npos);
  }
  std::filesystem::remove(path);
}

TEST(Specimen, AFixityBeyondTheFlagsIsAnInputErrorNamingTheParticle) {
  // 16 would mark the particle as a decomposed part's ghost (kGhostParticle), which no specimen
  // holds: its interactions would count half in the stress.
  System s = shaken_bonded_lattice(10003);
  const std::string path = (std::filesystem::temp_directory_path() / "grainlab_specimen_fix_test.json").string();
  nlohmann::json j = nlohmann::json::parse(specimen_json(s, {{"material", "lattice"}}).dump());
  j["particles"]["fix"][3] = 16;
  write_file_atomic(path, j.dump());
  try {
    read_specimen(path);
    FAIL() << "a fix of 16 was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'particles.fix[3]' = 16: out of range; allowed [0, 15]"), std::string::npos) << e.what();
  }
  j["particles"]["fix"][3] = 15;
  write_file_atomic(path, j.dump());
  const System r = read_specimen(path);  // 15: every fixity at once, accepted
  EXPECT_EQ(std::count(r.particles.fix.begin(), r.particles.fix.end(), std::uint8_t{15}),
            std::count(s.particles.fix.begin(), s.particles.fix.end(), std::uint8_t{15}) + (s.particles.fix[3] == 15 ? 0 : 1));
  std::filesystem::remove(path);
}

TEST(Regions, SphereCylinderVolumeMatchesExactCases) {
  const Real r = 1.0;
  const Real full = 4.0 / 3.0 * kPi;
  // Inside, outside.
  EXPECT_DOUBLE_EQ(sphere_cylinder_volume(Vec3(0, 0, 5), r, Vec3::Zero(), 3.0, 10.0), full);
  EXPECT_EQ(sphere_cylinder_volume(Vec3(5, 0, 5), r, Vec3::Zero(), 3.0, 10.0), 0.0);
  // Cut by the end plane at distance h from the centre: the volume below the plane.
  for (Real h : {-0.7, 0.0, 0.3, 0.9}) {
    const Real cap = kPi * (r - h) * (r - h) * (2.0 * r + h) / 3.0;  // cap of height r - h
    EXPECT_NEAR(sphere_cylinder_volume(Vec3(0, 0, 10.0 - h), r, Vec3::Zero(), 3.0, 10.0), full - cap, 1e-9 * full) << h;
  }
  // Centred on the side of a very wide cylinder: half the sphere (the side is nearly flat).
  EXPECT_NEAR(sphere_cylinder_volume(Vec3(1e4, 0, 5), r, Vec3::Zero(), 1e4, 10.0), 0.5 * full, 1e-4 * full);
}

// Bad material parameters: every problem reported with the key named.
std::string diagnostics(const std::string& toml) {
  try {
    parse_scenario(toml, "bad.toml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* kGood = R"(
[scenario]
dimension = 3
[material]
cm_matType = 1
cm_densityVal = 1960.0
cm_Dlo = [4e-3]
cm_Dup = [6e-3]
cbm_emod = 3e9
cbm_krat = 1.5
lnm_emod = 3e9
[vessel]
mv_H = 50e-3
mv_W = 50e-3
mv_D = 50e-3
mv_emod = 3e9
[packing]
pk_Pm = 30e6
pk_procCode = 1
)";

TEST(MaterialScenario, AValidGenesisScenarioParses) {
  const Scenario sc = parse_scenario(kGood, "good.toml");
  ASSERT_TRUE(sc.genesis.has_value());
  EXPECT_EQ(sc.genesis->material.type, MaterialType::ContactBonded);
  EXPECT_DOUBLE_EQ(sc.genesis->packing.nc, 0.35);  // the 3D grain-scaling default
  EXPECT_DOUBLE_EQ(sc.genesis->vessel.expand, 1.2);
  EXPECT_EQ(sc.genesis->packing.seed, 10000u);
}

TEST(MaterialScenario, BadParametersAreRejectedNamingTheKey) {
  struct Case {
    std::string from, to, key;
  };
  const std::vector<Case> cases = {
      {"cm_Dup = [6e-3]", "cm_Dup = [3e-3]", "material.cm_Dup"},                                    // D_u < D_l
      {"cm_Dup = [6e-3]", "cm_Dup = [6e-3]\ncm_Vfrac = [0.8]", "material.cm_Vfrac"},                // fractions sum to 0.8
      {"cm_Dlo = [4e-3]", "cm_Dlo = [4e-3, 2e-3]", "material.cm_Dup"},                              // lengths differ
      {"cm_matType = 1", "cm_matType = 1\ncm_localDampFac = 0.8", "material.cm_localDampFac"},      // out of [0, 0.7]
      {"cm_matType = 1", "cm_matType = 5", "material.cm_matType"},                                  // not available
      {"cm_matType = 1", "cm_matType = 6", "material.cm_matType"},                                  // out of [0, 5]
      {"cbm_krat = 1.5", "cbm_krat = 1.5\npbm_mcf = 0.5", "material.pbm_mcf"},                      // another type's key
      {"cbm_emod = 3e9", "cbm_emod = -3e9", "material.cbm_emod"},                                   // negative modulus
      {"cbm_emod = 3e9\n", "", "material.cbm_emod"},                                                // no stiffness
      {"mv_D = 50e-3", "mv_D = 50e-3\nmv_insetLFac = 1.5", "vessel.mv_insetLFac"},                  // out of (0, 1]
      {"mv_D = 50e-3\n", "", "vessel.mv_D"},                                                        // cuboid needs D
      {"mv_emod = 3e9\n", "", "vessel.mv_emod"},                                                    // physical needs E_v*
      {"pk_procCode = 1", "pk_procCode = 0", "packing.pk_vLimit"},                                  // BC needs v_lim
      {"pk_procCode = 1", "pk_procCode = 1\npk_seed = 5", "packing.pk_seed"},                       // S_RN >= 10000
      {"pk_procCode = 1", "pk_procCode = 1\npk_nc = 1.0", "packing.pk_nc"},                         // (0, 1)
      {"pk_Pm = 30e6", "pk_Pm = 0.0", "packing.pk_Pm"},                                             // (0, inf)
      {"mv_W = 50e-3", "mv_W = 50e-3\nmv_shape = 3", "vessel.mv_shape"},                            // {0, 1, 2}
  };
  for (const Case& c : cases) {
    std::string text = kGood;
    const auto at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    const std::string msg = diagnostics(text);
    EXPECT_NE(msg.find(c.key), std::string::npos) << "case '" << c.to << "': " << msg;
  }
  // Flat joints: the bonded and gapped fractions may not exceed 1 together, and are required.
  const std::string fj = R"(
[scenario]
dimension = 3
[material]
cm_matType = 4
cm_densityVal = 2630.0
cm_Dlo = [4e-3]
cm_Dup = [6e-3]
fjm_emod = 40e9
fjm_krat = 2.0
lnm_emod = 40e9
fjm_B_frac = 0.7
fjm_G_frac = 0.4
[vessel]
mv_H = 50e-3
mv_W = 50e-3
mv_D = 50e-3
mv_emod = 40e9
[packing]
pk_Pm = 1e6
pk_procCode = 1
)";
  const std::string msg = diagnostics(fj);
  EXPECT_NE(msg.find("fjm_B_frac + fjm_G_frac"), std::string::npos) << msg;
  std::string fj_ok = fj;
  fj_ok.replace(fj_ok.find("fjm_G_frac = 0.4"), 16, "fjm_G_frac = 0.2");
  EXPECT_EQ(diagnostics(fj_ok), "");
  std::string fj_missing = fj;
  fj_missing.replace(fj_missing.find("fjm_B_frac = 0.7"), 16, "");
  EXPECT_NE(diagnostics(fj_missing).find("material.fjm_B_frac"), std::string::npos);
  std::string fj_nal = fj_ok;
  fj_nal.replace(fj_nal.find("fjm_emod"), 8, "fjm_Nal = 2\nfjm_emod");
  EXPECT_NE(diagnostics(fj_nal).find("material.fjm_Nal"), std::string::npos);
  // 2D: no depth, no cylinder.
  std::string two = kGood;
  two.replace(two.find("dimension = 3"), 13, "dimension = 2");
  EXPECT_NE(diagnostics(two).find("vessel.mv_D"), std::string::npos);
  two.replace(two.find("mv_D = 50e-3"), 12, "mv_shape = 1");
  EXPECT_NE(diagnostics(two).find("vessel.mv_shape"), std::string::npos);
  // [material] with keys of the engine's own scenario.
  EXPECT_NE(diagnostics(std::string(kGood) + "[run]\nsteps = 10\n").find("run"), std::string::npos);
}

}  // namespace
}  // namespace grainlab
