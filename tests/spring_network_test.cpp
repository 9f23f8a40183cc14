// The spring-network model of seed 001: the bond law along Fig. 1(b), the elastic constants of an
// FCC lattice of bonds, a bulk binder sample's B and nu, Lode angles of TXC and TXE with the
// pressure held, crack clustering on hand-made break sets, LAMMPS data round trips, determinism.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>

#include "analysis/cracks.hpp"
#include "analysis/invariants.hpp"
#include "core/error.hpp"
#include "genesis/spring_network.hpp"
#include "io/lammps_data.hpp"
#include "io/scenario.hpp"
#include "lab/runner.hpp"
#include "lab/triaxial.hpp"
#include "decomposition_cases.hpp"
#include "physics/bond_spring.hpp"

#include <fmt/format.h>
#include <unistd.h>

using namespace grainlab;
namespace fs = std::filesystem;

namespace {

// Eq. 1 and the r_eq rule, written out again from the seed's text for the test.
struct ReferenceBond {
  double k, ep, emax, r0, req;
  bool plastic = false, broken = false;
  double force(double r) {  // on j along r_hat, positive repulsive
    if (broken) return 0.0;
    if (r / r0 - 1.0 > emax) {  // strain from r_0 beyond eps_max: breaks
      broken = true;
      return 0.0;
    }
    if (ep < emax) {
      if (r / req - 1.0 > ep) {  // tension beyond eps_p: r_eq lags the length by eps_p
        req = r / (1.0 + ep);
        plastic = true;
      } else if (plastic && r / req - 1.0 < -ep) {  // compression beyond eps_p, never below r_0
        req = std::max(r0, r / (1.0 - ep));
      }
    }
    const double eps = r / req - 1.0;
    if (eps <= 0) return 0.5 * k * req * (req * req / (r * r) - 1.0);
    if (eps <= ep) return -k * req * eps;
    return -k * req * ep;
  }
};

}  // namespace

TEST(SpringBond, FollowsFigure1bAndBreaksOnceAtEpsMax) {
  // r/r_0: 0.9 -> 1.3 -> 0.9 -> 1.6 in steps of 1e-4 (k_b = 1, eps_max = 0.5, eps_p = 0.05).
  const SpringBond::Params p{1.0, 0.05, 0.5, 0.0};
  SpringBond::State s{1.0, 1.0, 0};
  ReferenceBond ref{1.0, 0.05, 0.5, 1.0, 1.0};
  std::vector<double> path;
  const double h = 1e-4;
  for (double r = 0.9; r < 1.3; r += h) path.push_back(r);
  for (double r = 1.3; r > 0.9; r -= h) path.push_back(r);
  for (double r = 0.9; r < 1.6; r += h) path.push_back(r);
  int breaks = 0;
  double break_at = 0, last = SpringBond::elastic_force(p, path[0], 1.0), max_jump = 0;
  bool was_broken = false, reached_floor_from_above = false;
  for (double r : path) {
    const double f = SpringBond::evaluate(p, s, r, 0.0, 0.05);
    const double fr = ref.force(r);
    ASSERT_NEAR(f, fr, 1e-12) << "r/r0 = " << r;
    ASSERT_GE(s.req, s.r0 * (1 - 1e-15)) << "r_eq below r_0 at r/r0 = " << r;
    const bool broken = s.flags & kBondBroken;
    if (broken && !was_broken) {
      ++breaks;
      break_at = r;
    }
    if (!broken) {
      max_jump = std::max(max_jump, std::abs(f - last));  // continuity along the path
      last = f;
      if ((s.flags & kBondPlastic) && s.req == s.r0 && r < 0.95) reached_floor_from_above = true;
    }
    was_broken = broken;
  }
  EXPECT_EQ(breaks, 1);
  EXPECT_NEAR(break_at, 1.5, 1.5 * h);   // where r/r0 - 1 first exceeds eps_max
  EXPECT_GT(break_at, 1.5);
  EXPECT_LT(max_jump, 2.5 * h);          // |df/dr| <= ~k r_eq/r...: no jump anywhere
  EXPECT_TRUE(reached_floor_from_above); // the unloading reached the r_eq = r_0 floor
  // After unloading to 0.9 the plastic bond has r_eq = r_0 again: the reloading starts on the
  // virgin curve and yields at r = r_0 (1 + eps_p).
}

TEST(SpringBond, ElasticBondsKeepTheirReferenceLength) {
  const SpringBond::Params p{1.0, 0.5, 0.5, 0.0};
  SpringBond::State s{1.0, 1.0, 0};
  for (double r : {0.8, 1.2, 1.45, 0.7, 1.49}) {
    SpringBond::evaluate(p, s, r, 0.0, 0.05);
    EXPECT_EQ(s.req, 1.0);
  }
  EXPECT_FALSE(s.flags & kBondBroken);
  EXPECT_EQ(SpringBond::evaluate(p, s, 1.51, 0.0, 0.05), 0.0);
  EXPECT_TRUE(s.flags & kBondBroken);
}

namespace {

// A periodic FCC lattice of point particles bonded to their 12 nearest neighbours (distance d),
// in its conventional cubic cell (rotated = false) or rotated 45 degrees about z (cell d x d x
// sqrt(2) d with two particles). Returns the stress after an affine strain (no internal
// relaxation: every particle is a centre of inversion).
Mat3 fcc_stress(const Vec3& strain, bool rotated, int cells = 4) {
  const double d = 1.0, a = std::sqrt(2.0) * d;
  std::vector<Vec3> basis;
  Vec3 cell;
  if (!rotated) {
    cell = Vec3::Constant(a);
    basis = {Vec3(0, 0, 0), Vec3(0.5, 0.5, 0), Vec3(0.5, 0, 0.5), Vec3(0, 0.5, 0.5)};
  } else {
    cell = Vec3(d, d, a);
    basis = {Vec3(0, 0, 0), Vec3(0.5, 0.5, 0.5)};
  }
  System s;
  s.dim = 3;
  s.rotation = false;
  s.track_stress = true;
  s.box.lo = Vec3::Zero();
  s.box.hi = cells * cell;
  s.box.periodic = {true, true, true};
  s.pair_model = PairInteraction<SpringPair>{ParamTable<SpringPair::Params>(SpringPair::Params{1.0, 0.0}), {}};
  s.bond_params = ParamTable<SpringBond::Params>(3, SpringBond::Params{1.0, 0.5, 0.5, 0.0});
  Gid id = 0;
  for (int k = 0; k < cells; ++k)
    for (int j = 0; j < cells; ++j)
      for (int i = 0; i < cells; ++i)
        for (const Vec3& b : basis) s.particles.add_point(id++, (Vec3(i, j, k) + b).cwiseProduct(cell), 0.475, 1.0);
  // Bonds: nearest neighbours, found by brute force with the minimum image.
  const Vec3 L = s.box.length();
  const std::size_t n = s.particles.size();
  for (std::uint32_t p = 0; p < n; ++p)
    for (std::uint32_t q = p + 1; q < n; ++q) {
      Vec3 dv = s.particles.x[q] - s.particles.x[p];
      for (int c = 0; c < 3; ++c) dv[c] -= L[c] * std::round(dv[c] / L[c]);
      if (std::abs(dv.norm() - d) < 1e-9) s.bonds.add(p, q, p, q, kBB, dv.norm());
    }
  EXPECT_EQ(s.bonds.size(), 6 * n);  // 12 neighbours each
  // Affine strain of box and positions.
  const Vec3 f(std::exp(strain.x()), std::exp(strain.y()), std::exp(strain.z()));
  s.box.hi = s.box.lo + L.cwiseProduct(f);
  for (auto& x : s.particles.x) x = x.cwiseProduct(f);
  s.neighbor.skin = 0.1;
  s.integration.dt = 0.01;
  s.build_neighbors();
  s.start();
  return s.stress();
}

}  // namespace

TEST(SpringNetwork, FccLatticeElasticConstants) {
  // Nearest-neighbour springs k on FCC with cube edge a = sqrt(2) d:
  // C11 = 2k/a, C12 = C44 = k/a, B = (C11 + 2 C12)/3 = 4k/(3a). Stress is tension positive, so
  // sigma = C : eps. Central differences at +-1e-6 remove the second-order terms.
  const double a = std::sqrt(2.0), e = 1e-6;
  const Mat3 sp = fcc_stress(Vec3(e, 0, 0), false), sm = fcc_stress(Vec3(-e, 0, 0), false);
  const double C11 = (sp(0, 0) - sm(0, 0)) / (2 * e), C12 = (sp(1, 1) - sm(1, 1)) / (2 * e);
  EXPECT_NEAR(C11 / (2.0 / a), 1.0, 1e-3);
  EXPECT_NEAR(C12 / (1.0 / a), 1.0, 1e-3);
  const Mat3 hp = fcc_stress(Vec3::Constant(e), false), hm = fcc_stress(Vec3::Constant(-e), false);
  const double B = -((-hp.trace() / 3) - (-hm.trace() / 3)) / (2 * 3 * e);
  EXPECT_NEAR(B / (4.0 / (3.0 * a)), 1.0, 1e-3);
  // Rotated 45 degrees about z: C11' = (C11 + C12)/2 + C44.
  const Mat3 rp = fcc_stress(Vec3(e, 0, 0), true), rm = fcc_stress(Vec3(-e, 0, 0), true);
  const double C11r = (rp(0, 0) - rm(0, 0)) / (2 * e);
  const double C44 = C11r - 0.5 * (C11 + C12);
  EXPECT_NEAR(C44 / (1.0 / a), 1.0, 1e-3);
  std::printf("FCC: C11 a/k = %.6f (2), C12 a/k = %.6f (1), C44 a/k = %.6f (1), B a/k = %.6f (4/3)\n", C11 * a, C12 * a,
              C44 * a, B * a);
}

TEST(SpringNetwork, BulkBinderModuliMatchTheSeed) {
  const Scenario sc = parse_scenario(R"(
[scenario]
units = "reduced"
seed = 11
[spring_network]
particles = 2500
[triaxial]
mode = "moduli"
modulus_ramp_time = 150.0
modulus_hold_time = 300.0
[integration]
dt = 0.05
)",
                                     "binder.toml");
  RunOptions opt;
  opt.write_outputs = false;
  const auto s = run_scenario(sc, opt);
  std::printf("binder: %.3f bonds/particle, B = %.4f k/d, nu = %.4f\n", s["bonds_per_particle"].get<double>(),
              s["bulk_modulus"].get<double>(), s["poisson_ratio"].get<double>());
  EXPECT_NEAR(s["bonds_per_particle"].get<double>(), 15.0, 1.0);
  EXPECT_NEAR(s["bulk_modulus"].get<double>() / 1.24, 1.0, 0.05);
  EXPECT_NEAR(s["poisson_ratio"].get<double>(), 0.25, 0.02);
  // The two routes to nu (lateral stress ratio; B with G from the constrained modulus) agree.
  EXPECT_NEAR(s["poisson_ratio"].get<double>(), s["poisson_ratio_from_B_and_G"].get<double>(), 0.01);
}

TEST(SpringNetwork, LodeAnglesOfTxcAndTxeWithThePressureHeld) {
  // One composite specimen (20000 particles, 64 grains: the size at which the Lode angle's
  // sample-to-sample spread is well inside 2%; at 8000 particles and 27 grains it is 0.976-0.993
  // of pi/6 over seeds 5-7), loaded in TXC, saved as a LAMMPS data file, and loaded again in TXE.
  const fs::path dir = fs::temp_directory_path() / fmt::format("grainlab-lode-{}", ::getpid());
  fs::remove_all(dir);
  const std::string text = R"(
[scenario]
units = "reduced"
seed = 5
[spring_network]
particles = 20000
grains = 64
material = "elastic_strong"
[triaxial]
strain_rate = 1e-4
max_strain = 0.02
sample_every = 100
[integration]
dt = 0.05
[output]
snapshots = false
report = false
lammps_data = true
)";
  for (const char* mode : {"TXC", "TXE"}) {
    std::vector<Override> ov{{"triaxial.mode", std::string("\"") + mode + "\""}};
    if (std::string(mode) == "TXE") ov.push_back({"spring_network.data_file", "\"" + (dir / "TXC" / "specimen.data").string() + "\""});
    const Scenario sc = parse_scenario(text, "composite.toml", ov);
    RunOptions opt;
    opt.out_dir = (dir / mode).string();
    const auto s = run_scenario(sc, opt);
    const double lode = s["lode_angle_before_failure"].get<double>();
    const double expect = std::string(mode) == "TXC" ? -kPi / 6 : kPi / 6;
    std::printf("%s: Lode angle %.4f (expected %.4f), max |P - P_T| = %.2e B\n", mode, lode, expect,
                s["pressure_deviation_before_peak"].get<double>());
    EXPECT_NEAR(lode / expect, 1.0, 0.02) << mode;
    EXPECT_LT(s["pressure_deviation_before_peak"].get<double>(), 0.005) << mode;
    EXPECT_GT(s["peak_shear_stress"].get<double>(), 0.01) << mode;  // it was loaded
    EXPECT_EQ(s["particles"].get<int>(), 20000);
  }
  fs::remove_all(dir);
}

TEST(Cracks, HandMadeBreakSets) {
  const Vec3 lo = Vec3::Zero(), L = Vec3::Constant(20.0);
  // Two separated square planes of breaks (z = 5 and z = 15), 6 x 6 points 0.5 apart.
  std::vector<Vec3> pts;
  for (double z : {5.2, 15.2})
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) pts.push_back(Vec3(4.1 + 0.5 * i, 4.1 + 0.5 * j, z));
  pts.push_back(Vec3(12.3, 2.3, 10.3));  // one isolated break
  CrackStats c = cluster_cracks(pts, lo, L, 1.0);
  ASSERT_EQ(c.cracks.size(), 2u);
  for (const Crack& k : c.cracks) {
    EXPECT_EQ(k.bonds, 36u);                             // area
    EXPECT_NEAR(k.length, std::hypot(2.5, 2.5), 1e-12);  // diagonal of the 2.5 x 2.5 x 0 box
  }
  EXPECT_EQ(c.label.back(), -1);  // the isolated break is not a crack

  // A plane that wraps across the periodic boundary in x: one crack, not two.
  std::vector<Vec3> wrap;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 4; ++j) wrap.push_back(Vec3(std::fmod(17.2 + 0.8 * i, 20.0), 3.2 + 0.8 * j, 7.5));
  c = cluster_cracks(wrap, lo, L, 1.0);
  ASSERT_EQ(c.cracks.size(), 1u);
  EXPECT_EQ(c.cracks[0].bonds, 32u);
  EXPECT_NEAR(c.cracks[0].length, std::hypot(0.8 * 7, 0.8 * 3), 1e-9);  // bounding box across the boundary

  // Second nearest neighbours join (edge-sharing cells); third nearest (corners) do not.
  c = cluster_cracks({Vec3(0.5, 0.5, 0.5), Vec3(1.5, 1.5, 0.5)}, lo, L, 1.0);
  EXPECT_EQ(c.cracks.size(), 1u);
  c = cluster_cracks({Vec3(0.5, 0.5, 0.5), Vec3(1.5, 1.5, 1.5)}, lo, L, 1.0);
  EXPECT_EQ(c.cracks.size(), 0u);
  // A crack that spans the box along x (and closes on itself across the boundary): its length is
  // the box length less the largest gap between breaks, never more than the box diagonal.
  std::vector<Vec3> line;
  for (int i = 0; i < 40; ++i) line.push_back(Vec3(0.5 * i + 0.25, 9.5, 9.5));
  c = cluster_cracks(line, lo, L, 1.0);
  ASSERT_EQ(c.cracks.size(), 1u);
  EXPECT_NEAR(c.cracks[0].length, 19.5, 1e-12);
  EXPECT_LE(c.cracks[0].length, L.norm());
}

TEST(LammpsData, RoundTripPreservesIdsPositionsBondsAndBox) {
  SpringNetworkSpec spec;
  spec.particles = 600;
  spec.grains = 4;
  Rng rng(3);
  SpringNetworkInfo info;
  const System a = make_spring_network(spec, rng, info);
  const LammpsData d1 = to_lammps_data(a, "round trip");
  const fs::path p = fs::temp_directory_path() / fmt::format("grainlab-rt-{}.data", ::getpid());
  write_lammps_data(p.string(), d1);
  SpringNetworkSpec spec2 = spec;
  spec2.data_file = p.string();
  SpringNetworkInfo info2;
  Rng rng2(99);
  const System b = make_spring_network(spec2, rng2, info2);
  const LammpsData d2 = to_lammps_data(b, "round trip");
  EXPECT_EQ(lammps_data_text(d1), lammps_data_text(d2));  // byte for byte
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    EXPECT_EQ(a.particles.gid[i], b.particles.gid[i]);
    EXPECT_EQ(a.particles.x[i], b.particles.x[i]);
    EXPECT_EQ(a.particles.type[i], b.particles.type[i]);
  }
  ASSERT_EQ(a.bonds.size(), b.bonds.size());
  for (std::size_t k = 0; k < a.bonds.size(); ++k) {
    EXPECT_EQ(a.bond_gi(k), b.bond_gi(k));
    EXPECT_EQ(a.bond_gj(k), b.bond_gj(k));
    // The file's bonds are balanced as the genesis balanced its own: the same evaluating ends.
    EXPECT_EQ(a.particles.gid[a.bonds.i[k]], b.particles.gid[b.bonds.i[k]]);
    EXPECT_EQ(a.bonds.cls[k], b.bonds.cls[k]);
    EXPECT_DOUBLE_EQ(a.bonds.r0[k], b.bonds.r0[k]);
  }
  EXPECT_EQ(a.box.lo, b.box.lo);
  EXPECT_EQ(a.box.hi, b.box.hi);
  EXPECT_EQ(info.bonds, info2.bonds);
  // Malformed files are refused with the file and line.
  std::ofstream(p) << "title\n\n3 atoms\n0 bonds\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms # bond\n\n1 0 1 0.1 0.1 0.1\n2 0 1 0.2 x 0.2\n";
  try {
    read_lammps_data(p.string());
    FAIL() << "accepted a malformed file";
  } catch (const InputError& e) {
    EXPECT_EQ(e.diagnostics()[0].line, 13);
    EXPECT_NE(std::string(e.what()).find("not a number"), std::string::npos) << e.what();
  }
  fs::remove(p);
}

// A replicated network is the original tiled: the same bonds in every copy, and, being periodic
// at the original's box, the same stress under the same loading (to round-off: the sums run over
// the copies in another order).
TEST(SpringNetwork, AReplicatedNetworkCarriesTheOriginalsStressUnderTheSameLoading) {
  SpringNetworkSpec spec;
  spec.particles = 600;
  spec.grains = 4;
  spec.bond = {SpringBond::Params{1.0, 0.5, 0.5, 0.1}, SpringBond::Params{1.0, 0.5, 0.05, 0.1},
               SpringBond::Params{10.0, 1e9, 1e9, 0.1}};
  spec.pair = {SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}};
  const auto make = [&](std::array<int, 3> copies, SpringNetworkInfo& info) {
    SpringNetworkSpec sp = spec;
    sp.replicate = copies;
    Rng rng(3);
    System s = make_spring_network(sp, rng, info);
    s.integration.dt = 0.05;
    s.track_stress = true;
    s.box.strain_rate = Vec3(1e-3, 1e-3, -2e-3);  // fast enough to break weak interface bonds
    s.build_neighbors();
    s.start();
    return s;
  };
  SpringNetworkInfo ia, ib;
  System a = make({1, 1, 1}, ia);
  System b = make({2, 1, 3}, ib);
  ASSERT_EQ(b.particles.size(), 6 * a.particles.size());
  ASSERT_EQ(b.bonds.size(), 6 * a.bonds.size());
  for (int c = 0; c < 3; ++c) EXPECT_EQ(ib.bonds[c], 6 * ia.bonds[c]);
  EXPECT_EQ(ib.grains, 24u);
  EXPECT_DOUBLE_EQ(ib.bonds_per_particle, ia.bonds_per_particle);
  EXPECT_EQ(b.box.length(), Vec3(2 * a.box.length().x(), a.box.length().y(), 3 * a.box.length().z()));
  // Global ids are unique and copy c of particle k has gid k + N c.
  std::vector<Gid> gids(b.particles.gid.begin(), b.particles.gid.end());
  std::sort(gids.begin(), gids.end());
  EXPECT_EQ(std::adjacent_find(gids.begin(), gids.end()), gids.end());
  EXPECT_EQ(gids.back(), 6 * a.particles.size() - 1);
  const Real scale = std::max(1.0, a.stress().cwiseAbs().maxCoeff());
  EXPECT_LT((a.stress() - b.stress()).cwiseAbs().maxCoeff(), 1e-12 * scale);
  for (int step = 0; step < 400; ++step) {
    a.advance();
    b.advance();
  }
  const Real peak = a.stress().cwiseAbs().maxCoeff();
  EXPECT_GT(peak, 1e-3);  // it was loaded
  EXPECT_LT((a.stress() - b.stress()).cwiseAbs().maxCoeff(), 1e-9 * peak);
  EXPECT_GT(a.bonds.size() - a.bonds.intact(), 0u);
  EXPECT_EQ(b.bonds.size() - b.bonds.intact(), 6 * (a.bonds.size() - a.bonds.intact()));
  // Ids past the largest a checkpoint can hold are refused.
  SpringNetworkSpec big = spec;
  big.particles = 20;
  big.grains = 0;
  big.replicate = {1000, 1000, 1000};
  Rng rng(1);
  SpringNetworkInfo info;
  EXPECT_THROW(make_spring_network(big, rng, info), InputError);
  // So is a replica beyond the machine's memory, before anything is made.
  const Scenario huge = parse_scenario(
      "[scenario]\nname = \"r\"\nunits = \"reduced\"\n[spring_network]\nparticles = 1000000\n"
      "replicate = [100, 100, 100]\n[triaxial]\nmode = \"TXC\"\n",
      "replicate.toml");
  try {
    check_spring_network_memory(huge);
    FAIL() << "a replica of 10^12 particles was not refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("spring_network.replicate"), std::string::npos) << e.what();
  }
}

TEST(SpringNetwork, OneAndTwoThreadsGiveIdenticalBreakSequencesAndStresses) {
  const Scenario sc = parse_scenario(R"(
[scenario]
units = "reduced"
seed = 8
[spring_network]
particles = 3000
grains = 8
material = "elastic_weak"
[triaxial]
strain_rate = 4e-4
max_strain = 0.04
sample_every = 50
[integration]
dt = 0.05
)",
                                     "det.toml");
  std::vector<std::uint64_t> sig;
  for (int threads : {1, 2}) {
    RunOptions opt;
    opt.threads = threads;
    opt.write_outputs = false;
    System fin;
    const auto s = run_scenario(sc, opt, &fin);
    EXPECT_GT(s["bonds_broken"]["BG"].get<int>(), 50);  // breaks happened
    std::uint64_t h = 1469598103934665603ULL;
    auto mix = [&](const void* p, std::size_t n) {
      const auto* c = static_cast<const unsigned char*>(p);
      for (std::size_t k = 0; k < n; ++k) h = (h ^ c[k]) * 1099511628211ULL;
    };
    mix(fin.particles.x.data(), fin.particles.x.size() * sizeof(Vec3));
    for (std::size_t b = 0; b < fin.bonds.size(); ++b) {
      const SpringBond::State st = fin.bonds.state(b);
      mix(&st.r0, sizeof st.r0);
      mix(&st.req, sizeof st.req);
      mix(&st.flags, sizeof st.flags);
    }
    const Mat3 st = fin.stress();
    mix(st.data(), sizeof(double) * 9);
    const double peak = s["peak_shear_stress"].get<double>();
    mix(&peak, sizeof peak);
    sig.push_back(h);
  }
  EXPECT_EQ(sig[0], sig[1]);
  omp_set_num_threads(omp_get_num_procs());
}

// Which end evaluates a bond is the engine's choice (balance_bond_ends), not the model's: a
// network stepped with the ends its genesis chose and with every bond evaluated from its end of
// the lower gid moves alike to round-off, with the same breaks at the same steps.
TEST(SpringNetwork, WhichEndEvaluatesEachBondChangesTheRunOnlyAtRoundOff) {
  System a = grainlab::testing::network(grainlab::testing::Loading::Extension, false);  // 2000 particles, bonds yield and break
  System b = a;
  lower_gid_ends(b.bonds, b.particles.gid);
  ASSERT_GT(bond_balance(a.bonds, a.particles.gid).reversed, a.bonds.size() / 10);
  ASSERT_EQ(bond_balance(b.bonds, b.particles.gid).reversed, 0u);
  for (System* s : {&a, &b}) {
    s->build_neighbors();  // b's bonds re-sorted by their new i ends (a's as they were)
    s->start();
  }
  const grainlab::testing::Breaks ba = grainlab::testing::run_whole(a, 1500), bb = grainlab::testing::run_whole(b, 1500);
  EXPECT_GT(ba.size(), 20u);
  EXPECT_EQ(ba, bb);
  const Real dx = grainlab::testing::largest_difference(a, b), L = a.box.length().x();
  std::printf("%zu breaks; largest position difference %.3g (box %.3g)\n", ba.size(), dx, L);
  EXPECT_LT(dx, 1e-9 * L);
  EXPECT_GT(dx, 0.0);  // the sums differ in order: this is not the same run twice
}

TEST(Invariants, YieldAndPeakDetection) {
  // Linear to 3% strain, then a softer slope, peak at 6%, then softening; an offset start (as
  // after a preload) must not trigger yield inside the fit window.
  std::vector<Real> e, s;
  for (int k = 0; k <= 100; ++k) {
    const Real x = 0.001 * k;
    e.push_back(x);
    s.push_back(x <= 0.03 ? 0.002 + 2.0 * x : x <= 0.06 ? 0.062 + 0.5 * (x - 0.03) : 0.077 - 1.0 * (x - 0.06));
  }
  const YieldPeak yp = find_yield_and_peak(e, s);
  ASSERT_TRUE(yp.found);
  EXPECT_NEAR(yp.slope, 2.0, 1e-9);
  EXPECT_NEAR(yp.peak_strain, 0.06, 1e-12);
  EXPECT_NEAR(yp.peak_stress, 0.077, 1e-12);
  // Line 0.002 + 2x against data 0.062 + 0.5 (x - 0.03): 1.5x - 0.045 > 0.1 (0.002 + 2x) first
  // beyond x = 0.03477, so the first sample past it, 0.035.
  EXPECT_NEAR(yp.yield_strain, 0.035, 1e-12);
  // Triaxial invariants: TXC stress -pi/6, TXE +pi/6, J2 and J3 of diag(a, a, -2a).
  Mat3 txc = Mat3::Zero();
  txc.diagonal() << 0.1, 0.1, -0.2;
  const StressInvariants v = invariants(txc - 0.3 * Mat3::Identity());
  EXPECT_NEAR(v.pressure, 0.3, 1e-15);
  EXPECT_NEAR(v.J2, 3 * 0.01, 1e-15);
  EXPECT_NEAR(v.J3, -2 * 0.001, 1e-15);
  EXPECT_NEAR(v.lode, -kPi / 6, 1e-12);
  EXPECT_NEAR(invariants(-txc).lode, kPi / 6, 1e-12);
}
