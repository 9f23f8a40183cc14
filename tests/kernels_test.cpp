// The optimised kernels equal simple reference implementations: the spring bond's division-free
// evaluation against Eq. 1 as written, and the engine's bond and pair forces (bonds sorted by
// owner, owned sums, reverse gathers, symmetric virial) against a direct sum over bonds and
// pairs on random configurations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "core/rng.hpp"
#include "genesis/material.hpp"
#include "genesis/spring_network.hpp"
#include "physics/bond_spring.hpp"
#include "physics/flat_joint.hpp"
#include "physics/kick_drift.hpp"
#include "physics/linear_pairs.hpp"
#include "physics/pair_spring.hpp"
#include "physics/system.hpp"

using namespace grainlab;

namespace {

// Round-off agreement of two forces of the scale `scale`.
void expect_close(double a, double b, double scale, const char* what) {
  EXPECT_NEAR(a, b, 1e-12 * std::max(1.0, scale)) << what;
}

// A bulk spring network of seed 001 (binder bonds elastic to eps = 0.5, drag 0.1).
System bulk_network(std::size_t particles, std::uint64_t seed) {
  SpringNetworkSpec spec;
  spec.particles = particles;
  spec.bond = {SpringBond::Params{1.0, 0.5, 0.5, 0.1}, SpringBond::Params{1.0, 0.5, 0.5, 0.1},
               SpringBond::Params{10.0, 1e9, 1e9, 0.1}};
  spec.pair = {SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}, SpringPair::Params{1.0, 0.1}};
  Rng rng(seed);
  SpringNetworkInfo info;
  return make_spring_network(spec, rng, info);
}

// System s stretched by g about its box's centre, box and positions.
void stretch(System& s, const Vec3& g) {
  const Vec3 c = s.box.center();
  s.box.lo = c + (s.box.lo - c).cwiseProduct(g);
  s.box.hi = c + (s.box.hi - c).cwiseProduct(g);
  for (auto& x : s.particles.x) x = c + (x - c).cwiseProduct(g);
}

// The net force on s's particles over N times the largest: round-off where every interaction's
// two forces are opposite.
double net_force_share(const System& s) {
  Vec3 net = Vec3::Zero();
  double scale = 0.0;
  for (const Vec3& fi : s.particles.f) {
    net += fi;
    scale = std::max(scale, fi.norm());
  }
  return net.norm() / (s.particles.size() * scale);
}

// Steps a and b once each, which must break as many bonds; returns a's breaks of the step.
std::size_t advance_both(System& a, System& b) {
  a.advance();
  b.advance();
  EXPECT_EQ(a.breaks().size(), b.breaks().size());
  const std::size_t broke = a.breaks().size();
  a.clear_breaks();
  b.clear_breaks();
  return broke;
}

// Two point particles 0 and 1 on the x axis, r0 apart in a periodic 6^3 box, bonded (class BB,
// law p) with r_0 = r0, pulled apart at a fixed velocity of 1e-3 each (dt = 0.05), no pair
// dashpot; started.
System pulled_bonded_pair(const SpringBond::Params& p, double r0, double skin) {
  System s;
  s.dim = 3;
  s.rotation = false;
  s.box.lo = Vec3::Zero();
  s.box.hi = Vec3::Constant(6.0);
  s.box.periodic = {true, true, true};
  s.pair_model = PairInteraction<SpringPair>{ParamTable<SpringPair::Params>(SpringPair::Params{1.0, 0.0}), {}};
  s.bond_params = ParamTable<SpringBond::Params>(3, p);
  s.particles.add_point(0, Vec3(2.0, 3.0, 3.0), 0.5, 1.0);
  s.particles.add_point(1, Vec3(2.0 + r0, 3.0, 3.0), 0.5, 1.0);
  s.bonds.add(0, 1, 0, 1, kBB, r0);
  s.particles.v[0] = Vec3(-1e-3, 0, 0);
  s.particles.v[1] = Vec3(1e-3, 0, 0);
  s.particles.fix[0] = s.particles.fix[1] = kFixVelocity;
  s.neighbor.skin = skin;
  s.integration.dt = 0.05;
  s.build_neighbors();
  s.start();
  return s;
}

}  // namespace

TEST(Kernels, SpringBondFastEvaluationEqualsTheReferenceAlongRandomHistories) {
  // Elastic and elastic-plastic bonds driven through random lengths (compression, tension,
  // plateau, plastic flow both ways, breaking): force, r_eq and flags agree at every step.
  Rng rng(7);
  int broke = 0, plastic = 0, stretched = 0, compressed = 0;
  for (int trial = 0; trial < 400; ++trial) {
    SpringBond::Params p;
    p.kb = rng.uniform(0.5, 20.0);
    p.eps_max = rng.uniform(0.05, 0.5);
    p.eps_p = trial % 2 ? p.eps_max : rng.uniform(0.01, 0.9 * p.eps_max);
    p.gamma = rng.uniform(0.0, 0.2);
    const double eps_pd = 0.05;
    SpringBond::State ref{rng.uniform(0.8, 1.5), 0.0, 0};
    ref.req = ref.r0;
    SpringBond::State fast = ref;
    double r = ref.r0;
    for (int k = 0; k < 60 && !(ref.flags & kBondBroken); ++k) {
      r = std::max(0.3 * ref.r0, r + ref.r0 * rng.uniform(-0.03, 0.035));
      const double vn = rng.normal() * 0.1;
      const double f_ref = SpringBond::evaluate(p, ref, r, vn, eps_pd);
      const double f_fast = SpringBond::evaluate_fast(p, fast, r, 1.0 / r, vn, eps_pd);
      expect_close(f_fast, f_ref, p.kb * ref.r0, "bond force");
      // Ties of a length test (r exactly at a threshold) may round either way; none occur here.
      ASSERT_EQ(fast.flags, ref.flags) << "trial " << trial << " step " << k;
      EXPECT_NEAR(fast.req, ref.req, 1e-14 * ref.r0);
      compressed += r < ref.req;
    }
    broke += (ref.flags & kBondBroken) != 0;
    plastic += (ref.flags & kBondPlastic) != 0;
    stretched += (ref.flags & kBondStretched) != 0;
  }
  // Every branch was exercised.
  EXPECT_GT(broke, 20);
  EXPECT_GT(plastic, 20);
  EXPECT_GT(stretched, 50);
  EXPECT_GT(compressed, 500);
}

TEST(Kernels, EngineBondAndPairForcesEqualADirectSumOnARandomNetwork) {
  // A small spring network (genesis), its particles displaced at random so that bonds are
  // compressed and stretched, some bonds broken so that the pair law acts across them; the
  // engine's per-particle forces and virial against a direct sum of Eq. 1-3 over bonds and pairs.
  System s = bulk_network(1500, 3);
  for (std::size_t b = 0; b < s.bonds.size(); b += 7) s.bonds.flags[b] |= kBondBroken;
  Rng jig(5);
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    s.particles.x[i] += Vec3(jig.normal(), jig.normal(), jig.normal()) * 0.04;
    s.particles.v[i] = Vec3(jig.normal(), jig.normal(), jig.normal()) * 0.01;
  }
  s.integration.dt = 0.01;
  s.build_neighbors();
  s.start();

  const std::size_t n = s.particles.size();
  const Vec3 L = s.box.length();
  auto min_image = [&](Vec3 d) {
    for (int a = 0; a < 3; ++a) d[a] -= L[a] * std::round(d[a] / L[a]);
    return d;
  };
  std::vector<Vec3> f(n, Vec3::Zero());
  Mat3 virial = Mat3::Zero();
  std::vector<std::vector<std::uint32_t>> bonded(n);
  for (std::size_t b = 0; b < s.bonds.size(); ++b) {
    const std::uint32_t i = s.bonds.i[b], j = s.bonds.j[b];
    if (s.bonds.broken(b)) continue;
    bonded[i].push_back(j);
    bonded[j].push_back(i);
    const Vec3 d = min_image(s.particles.x[j] - s.particles.x[i]);
    const double r = d.norm();
    const Vec3 rhat = d / r;
    SpringBond::State st = s.bonds.state(b);
    st.flags = 0;
    const double fs = SpringBond::evaluate(s.bond_params.at(s.bonds.cls[b], s.bonds.cls[b]), st, r,
                                           rhat.dot(s.particles.v[j] - s.particles.v[i]), s.plastic_stretch);
    f[j] += fs * rhat;
    f[i] -= fs * rhat;
    virial += d * (fs * rhat).transpose();
  }
  const auto& pp = std::get<PairInteraction<SpringPair>>(s.pair_model).params;
  std::size_t pairs = 0;
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t j = i + 1; j < n; ++j) {
      const Vec3 d = min_image(s.particles.x[j] - s.particles.x[i]);
      const double reach = s.particles.radius[i] + s.particles.radius[j];
      if (d.squaredNorm() >= reach * reach) continue;
      if (std::find(bonded[i].begin(), bonded[i].end(), j) != bonded[i].end()) continue;
      PairGeom g;
      g.dist = d.norm();
      g.n = d / g.dist;
      g.reach = reach;
      g.overlap = reach - g.dist;
      g.v_rel = s.particles.v[j] - s.particles.v[i];
      SpringPair::History h;
      const auto& prm = pp.at(s.particles.type[i], s.particles.type[j]);
      const PairResult res = SpringPair::evaluate(prm, SpringPair::stiffness(prm, 0, 0, 3), g, 0.0, h);
      f[j] += res.force;
      f[i] -= res.force;
      virial += d * res.force.transpose();
      ++pairs;
    }
  EXPECT_GT(pairs, 100u);  // the pair law acts across the broken bonds
  double scale = 0;
  for (const Vec3& v : f) scale = std::max(scale, v.norm());
  ASSERT_GT(scale, 1e-3);
  for (std::size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) ASSERT_NEAR(s.particles.f[i][a], f[i][a], 1e-12 * scale) << "particle " << i;
  // The engine's stress includes the kinetic part -sum m v v / V.
  Mat3 kinetic = Mat3::Zero();
  for (std::size_t i = 0; i < n; ++i) kinetic += s.particles.mass[i] * s.particles.v[i] * s.particles.v[i].transpose();
  const Mat3 sigma_ref = -(kinetic + virial) / s.box.volume();
  const Mat3 sigma = s.stress();
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) EXPECT_NEAR(sigma(a, b), sigma_ref(a, b), 1e-10 * sigma_ref.norm());
}

TEST(Kernels, BondsStaySortedByOwnerAndBreakEventsFollowARe_sort) {
  // Particles re-sorted at every build (sort_every = 1): the bond store is re-sorted with them,
  // and a break reported before the re-sort still names the bond that broke.
  System s = bulk_network(800, 11);
  s.neighbor.sort_every = 1;
  s.integration.dt = 0.02;
  s.build_neighbors();
  s.start();
  // Pull two particles apart until their bond breaks.
  const std::uint32_t i0 = s.bonds.i[0], j0 = s.bonds.j[0];
  const Gid gi = s.bond_gi(0), gj = s.bond_gj(0);
  const Vec3 away = (s.particles.x[j0] + s.bond_shift(0) - s.particles.x[i0]).normalized();
  s.particles.v[i0] = -2.0 * away;
  s.particles.v[j0] = 2.0 * away;
  s.particles.fix[i0] = s.particles.fix[j0] = kFixVelocity;
  for (int k = 0; k < 2000 && s.breaks().empty(); ++k) s.advance();
  ASSERT_FALSE(s.breaks().empty());
  // Displace everything so that the Morton order changes, then rebuild (re-sorting). Every bond
  // keeps its two particles (by global id, the lower first), the end that evaluates it, and its
  // state.
  auto bonds_by_gid = [&] {
    std::vector<std::tuple<Gid, Gid, Gid, Real, std::uint8_t>> v;
    for (std::size_t b = 0; b < s.bonds.size(); ++b) {
      EXPECT_LT(s.bond_gi(b), s.bond_gj(b));
      v.emplace_back(s.bond_gi(b), s.bond_gj(b), s.particles.gid[s.bonds.i[b]], s.bonds.r0[b], s.bonds.flags[b] & kBondBroken);
    }
    std::sort(v.begin(), v.end());
    return v;
  };
  const auto before = bonds_by_gid();
  const std::vector<Gid> gid_before = s.particles.gid;
  Rng jig(2);
  for (auto& x : s.particles.x) x += Vec3(jig.normal(), jig.normal(), jig.normal()) * 0.3;
  s.build_neighbors();
  ASSERT_NE(s.particles.gid, gid_before);  // the particles were re-sorted
  EXPECT_EQ(bonds_by_gid(), before);
  bool found = false;
  for (const BreakEvent& e : s.breaks()) {
    EXPECT_TRUE(s.bonds.broken(e.bond));
    found |= s.bond_gi(e.bond) == gi && s.bond_gj(e.bond) == gj;
  }
  EXPECT_TRUE(found);
  for (std::size_t b = 1; b < s.bonds.size(); ++b) {
    ASSERT_LE(s.bonds.i[b - 1], s.bonds.i[b]);
    if (s.bonds.i[b - 1] == s.bonds.i[b]) {
      ASSERT_LT(s.bonds.j[b - 1], s.bonds.j[b]);
    }
  }
}

namespace {
// The bonds of s by their ends' global ids (lower first) with r_0, each mapped to the global id of
// the end that evaluates it.
std::map<std::tuple<Gid, Gid, Real>, Gid> evaluating_ends(const BondStore& bonds, const std::vector<Gid>& gid) {
  std::map<std::tuple<Gid, Gid, Real>, Gid> m;
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    const Gid a = gid[bonds.i[b]], c = gid[bonds.j[b]];
    EXPECT_TRUE(m.emplace(std::tuple(std::min(a, c), std::max(a, c), bonds.r0[b]), a).second) << "two bonds alike";
  }
  return m;
}
}  // namespace

TEST(Kernels, EachBondIsEvaluatedByAnEndOfAtMostEightBondsWhereTheNetworkAllows) {
  // The genesis chose the end that evaluates each bond (balance_bond_ends): the bond kernel takes a
  // particle's bonds 8 at a time, and a network of 15 bonds a particle evaluated from the end of
  // the lower gid runs 1.4 groups of 8 a particle (41% of the particles evaluate more than 8), for
  // 1.0 once balanced (none evaluates more than 8).
  const System s = bulk_network(3000, 7);
  const std::vector<Gid>& gid = s.particles.gid;
  const std::size_t n = gid.size();
  const BondBalance got = bond_balance(s.bonds, gid);
  BondStore lower = s.bonds;  // the same bonds, each evaluated by its end of the lower gid
  lower_gid_ends(lower, gid);
  const BondBalance before = bond_balance(lower, gid);
  std::printf("bonds per particle %.2f; groups of 8 a particle: %.3f from the lower gid, %.3f balanced; "
              "%zu and %zu of %zu particles evaluate more than 8; %zu bonds reversed\n",
              2.0 * s.bonds.size() / n, before.groups_per_particle(), got.groups_per_particle(), before.over, got.over, n,
              got.reversed);
  EXPECT_EQ(before.reversed, 0u);
  EXPECT_GT(before.groups_per_particle(), 1.3);
  EXPECT_LT(got.groups_per_particle(), 1.01);
  EXPECT_EQ(got.over, 0u);
  EXPECT_GT(got.reversed, s.bonds.size() / 10);
  // The same bonds (ends, r_0), only some evaluated from the other end.
  EXPECT_EQ(evaluating_ends(s.bonds, gid).size(), s.bonds.size());
  auto keys = [&](const BondStore& B) {
    std::vector<std::tuple<Gid, Gid, Real>> k;
    for (const auto& [key, end] : evaluating_ends(B, gid)) k.push_back(key);
    return k;
  };
  EXPECT_EQ(keys(s.bonds), keys(lower));
  // No bond's i end evaluates more than 8 while its other end evaluates fewer.
  std::vector<std::uint32_t> own(n, 0);
  for (std::size_t b = 0; b < s.bonds.size(); ++b) ++own[s.bonds.i[b]];
  std::size_t movable = 0;
  for (std::size_t b = 0; b < s.bonds.size(); ++b) movable += own[s.bonds.i[b]] > kBondLanes && own[s.bonds.j[b]] < kBondLanes;
  EXPECT_EQ(movable, 0u);
  // Balancing again changes nothing, and balancing from the lower-gid ends gives the same ends.
  BondStore again = s.bonds;
  balance_bond_ends(again, gid);
  EXPECT_EQ(again.i, s.bonds.i);
  EXPECT_EQ(again.j, s.bonds.j);
  balance_bond_ends(lower, gid);
  EXPECT_EQ(evaluating_ends(lower, gid), evaluating_ends(s.bonds, gid));
}

TEST(Kernels, ADenserNetworkIsBalancedToWholeGroupsAndASearchWithoutRoomEndsAtOnce) {
  // Bonds within 2.2 d: 54 a particle, 27 evaluated each on average, so the default cap is 4
  // groups of 8 and no particle stays over it. Forced to a cap of 8 the same network has room for
  // 8 of every 27 bonds: most searches find none, each marks what it reached and later searches
  // skip it, so the balance ends within the test's second; no bond is left whose i end is over the
  // cap and whose other end is under it. Neither runs more groups than the lower-gid ends.
  SpringNetworkSpec spec;
  spec.particles = 1500;
  spec.bond_cutoff = 2.2;
  Rng rng(21);
  SpringNetworkInfo info;
  const System s = make_spring_network(spec, rng, info);
  const std::vector<Gid>& gid = s.particles.gid;
  const std::size_t n = gid.size(), nb = s.bonds.size();
  BondStore lower = s.bonds;
  lower_gid_ends(lower, gid);
  const BondBalance before = bond_balance(lower, gid);
  for (const std::uint32_t cap : {0u, 8u}) {
    SCOPED_TRACE(cap);
    BondStore B = lower;
    const BondBalance got = balance_bond_ends(B, gid, cap);
    const std::uint32_t c = cap ? cap : 32u;
    std::vector<std::uint32_t> own(n, 0);
    for (std::size_t b = 0; b < nb; ++b) ++own[B.i[b]];
    std::size_t over = 0, movable = 0;
    for (std::uint32_t k : own) over += k > c;
    for (std::size_t b = 0; b < nb; ++b) movable += own[B.i[b]] > c && own[B.j[b]] < c;
    std::printf("%.1f bonds a particle, cap %u: groups of 8 a particle %.3f from the lower gid, %.3f balanced; "
                "%zu of %zu particles over the cap\n",
                2.0 * nb / n, c, before.groups_per_particle(), got.groups_per_particle(), over, n);
    EXPECT_LE(got.groups, before.groups);
    if (got.reversed > 0) {  // not kept at the lower-gid ends
      EXPECT_EQ(movable, 0u);
    }
    if (cap == 0) {
      EXPECT_EQ(over, 0u);
      EXPECT_LT(got.groups, before.groups);
    } else {
      EXPECT_GT(over, n / 2);
    }
  }
}

TEST(Kernels, TheEndThatEvaluatesEachBondDependsOnTheNetworkNotOnTheLocalOrder) {
  // The same network with its particles and its bonds stored in reverse order (and every bond's
  // ends swapped) is balanced to the same evaluating ends, by global id.
  const System s = bulk_network(2000, 9);
  const std::size_t n = s.particles.size(), nb = s.bonds.size();
  std::vector<Gid> gid(n);
  std::vector<std::uint32_t> new_index(n);
  for (std::size_t k = 0; k < n; ++k) {
    new_index[k] = static_cast<std::uint32_t>(n - 1 - k);
    gid[n - 1 - k] = s.particles.gid[k];
  }
  BondStore other = s.bonds;
  other.renumber(new_index);
  std::vector<std::uint32_t> order(nb);
  for (std::size_t b = 0; b < nb; ++b) order[b] = static_cast<std::uint32_t>(nb - 1 - b);
  other.permute(order);
  for (std::size_t b = 0; b < nb; ++b) other.reverse(b);
  ASSERT_NE(evaluating_ends(other, gid), evaluating_ends(s.bonds, s.particles.gid));
  balance_bond_ends(other, gid);
  EXPECT_EQ(evaluating_ends(other, gid), evaluating_ends(s.bonds, s.particles.gid));
}

TEST(Kernels, BondedPairsStayOutOfTheListAndABreakHandsItsPairBackAtOnce) {
  // Two point particles bonded at r_0 = 0.97 (the pair law reaches 1.0) pulled apart at a fixed
  // velocity: while the bond holds, the Verlet list is empty; the bond breaks at r = 0.97 x 1.01,
  // still inside the pair law's reach and long before the skin asks for a new list, so its pair
  // must join the list at once and the Eq. 3 repulsion act from the next step.
  const SpringPair::Params pp{1.0, 0.0};
  System s = pulled_bonded_pair(SpringBond::Params{1.0, 0.01, 0.01, 0.0}, 0.97, 0.3);
  EXPECT_EQ(s.pair_list().pairs(), 0u);
  EXPECT_TRUE(s.particles.w.empty() && s.particles.q.empty());  // point particles: no rotational arrays
  const std::int64_t builds = s.neighbor_builds();
  int step_of_break = -1;
  for (int k = 0; k < 400 && step_of_break < 0; ++k) {
    s.advance();
    EXPECT_EQ(s.pair_list().pairs(), s.breaks().empty() ? 0u : 1u);
    if (!s.breaks().empty()) step_of_break = k;
  }
  ASSERT_GE(step_of_break, 0);
  EXPECT_EQ(s.neighbor_builds(), builds);  // no rebuild was needed for it
  const double r_break = s.particles.x[1].x() - s.particles.x[0].x();
  EXPECT_GT(r_break, 0.97 * 1.01);
  EXPECT_LT(r_break, 1.0);
  s.advance();
  ASSERT_EQ(s.pair_list().pairs(), 1u);
  const double r = s.particles.x[1].x() - s.particles.x[0].x();
  PairGeom g;
  g.dist = r;
  g.n = Vec3::UnitX();
  g.reach = 1.0;
  g.overlap = 1.0 - r;
  g.v_rel = s.particles.v[1] - s.particles.v[0];
  SpringPair::History h;
  const PairResult res = SpringPair::evaluate(pp, SpringPair::stiffness(pp, 0, 0, 3), g, 0.0, h);
  EXPECT_GT(res.force.x(), 0.0);  // repulsive: pushes particle 1 along +x
  EXPECT_NEAR(s.particles.f[1].x(), res.force.x(), 1e-14);
  EXPECT_NEAR(s.particles.f[0].x(), -res.force.x(), 1e-14);
}

TEST(Kernels, TheBondKernelsBiggestBlocksGiveTheDirectSumAndTheScalarKernelsBits) {
  // The bond kernel's blocks grow with the system, to 8192 particles from 16 x 8192 particles on:
  // a 2200-particle network replicated 4 x 4 x 4 (140 800 particles, 18 blocks, bonds balanced
  // again after the copy). At the start every force is a bond force (a bulk network holds no
  // unbonded pair in reach), equal to a direct sum over the bonds; then, stretched 60% along x,
  // the vector and scalar kernels step alike bit for bit while bonds break, and the net force stays
  // zero.
  System a = bulk_network(2200, 4);
  replicate_network(a, {4, 4, 4});
  balance_bond_ends(a.bonds, a.particles.gid);
  ASSERT_GE(a.particles.size(), 16u * 8192u);
  ASSERT_EQ(a.bond_virial_blocks(), (a.particles.size() + 8191) / 8192);  // blocks of 8192
  a.integration.dt = 0.02;
  a.track_stress = true;
  a.build_neighbors();
  a.start();
  {
    const std::size_t n = a.particles.size();
    const Vec3 L = a.box.length();
    std::vector<Vec3> f(n, Vec3::Zero());
    for (std::size_t b = 0; b < a.bonds.size(); ++b) {
      const std::uint32_t i = a.bonds.i[b], j = a.bonds.j[b];
      Vec3 d = a.particles.x[j] - a.particles.x[i];
      for (int c = 0; c < 3; ++c) d[c] -= L[c] * std::round(d[c] / L[c]);
      const double r = d.norm();
      SpringBond::State st = a.bonds.state(b);
      const double fs = SpringBond::evaluate(a.bond_params.at(a.bonds.cls[b], a.bonds.cls[b]), st, r,
                                             (d / r).dot(a.particles.v[j] - a.particles.v[i]), a.plastic_stretch);
      f[j] += fs * d / r;
      f[i] -= fs * d / r;
    }
    double scale = 0;
    for (const Vec3& v : f) scale = std::max(scale, v.norm());
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(a.particles.f[i][c], f[i][c], 1e-12 * std::max(1.0, scale)) << "particle " << i;
  }
  stretch(a, Vec3(1.6, 1.0, 1.0));
  System b = a;
  b.vector_bonds = false;
  for (System* s : {&a, &b}) s->build_neighbors();
  std::size_t broke = 0;
  for (int k = 0; k < 4; ++k) {
    broke += advance_both(a, b);
    ASSERT_EQ(a.particles.f, b.particles.f) << "step " << k;
    ASSERT_EQ(a.bonds.flags, b.bonds.flags) << "step " << k;
    ASSERT_EQ(a.virial(), b.virial()) << "step " << k;
    ASSERT_LT(net_force_share(a), 1e-11) << "step " << k;
  }
  EXPECT_GT(broke, 1000u);
}

TEST(Kernels, ForcesStayBalancedWhileBondsWithinAndBetweenKernelBlocksBreak) {
  // A network of 2200 particles (three blocks of the bond kernel) stretched 60% along x at once:
  // bonds break within blocks and between them for several steps. Every bond's two forces are
  // opposite wherever they are summed (block accumulator or slot), so the net force on the
  // periodic network stays zero to round-off, and the kinetic energy stays finite.
  System s = bulk_network(2200, 4);
  ASSERT_EQ(s.bond_virial_blocks(), 3u);  // of 1024 particles
  s.integration.dt = 0.02;
  stretch(s, Vec3(1.6, 1.0, 1.0));
  s.build_neighbors();
  s.start();
  std::size_t broke = 0;
  for (int k = 0; k < 40; ++k) {
    s.advance();
    broke += s.breaks().size();
    s.clear_breaks();
    ASSERT_LT(net_force_share(s), 1e-11) << "step " << k;
  }
  EXPECT_GT(broke, 200u);
  EXPECT_GT(s.pair_list().pairs(), 0u);  // the broken bonds' pairs joined the list
}

TEST(Kernels, ABondHoldsItsEquilibriumLengthOnlyInAPlasticClassAndItFollowsTheLaw) {
  // Two point particles bonded at r_0 = 1 and pulled apart at a fixed velocity to 10% stretch.
  // Plastic class (eps_p = 0.02 < eps_max = 0.5): the store holds r_eq, which is the law's at
  // every step (r_eq = r / (1 + eps_p) once past the plateau, so the bond's own stretch stays
  // eps_p). Elastic class (eps_p = eps_max): no r_eq is stored, and it reads as r_0.
  for (const double eps_p : {0.02, 0.5}) {
    const SpringBond::Params p{1.0, eps_p, 0.5, 0.0};
    System s = pulled_bonded_pair(p, 1.0, System{}.neighbor.skin);
    SpringBond::State ref{1.0, 1.0, 0};
    bool plastic = false;
    for (int k = 0; k < 1000; ++k) {
      s.advance();
      const double r = s.particles.x[s.bonds.j[0]].x() - s.particles.x[s.bonds.i[0]].x();
      SpringBond::evaluate(p, ref, r, 2e-3, s.plastic_stretch);
      ASSERT_EQ(s.bonds.req_of(0), ref.req) << "step " << k << ", eps_p " << eps_p;
      ASSERT_EQ(s.bonds.flags[0] & (kBondPlastic | kBondBroken), ref.flags & (kBondPlastic | kBondBroken));
      plastic = plastic || (ref.flags & kBondPlastic);
    }
    const double r = s.particles.x[s.bonds.j[0]].x() - s.particles.x[s.bonds.i[0]].x();
    ASSERT_GT(r, 1.09);
    if (eps_p < 0.5) {
      EXPECT_TRUE(plastic);
      EXPECT_TRUE(s.bonds.holds_req());
      EXPECT_NEAR(s.bonds.req_of(0), r / (1.0 + eps_p), 1e-14);
    } else {
      EXPECT_FALSE(plastic);
      EXPECT_FALSE(s.bonds.holds_req());
      EXPECT_EQ(s.bonds.req_of(0), 1.0);
    }
  }
}

// The bond kernel that evaluates 8 bonds at a time (AVX-512, where the CPU has it) gives the
// scalar kernel's forces, flags, breaks and virial bit for bit: a stretched network with random
// velocities, bonds breaking within and between blocks, stepped by both; with the network's
// elastic classes, with a plastic class whose bonds yield (r_eq moves) and unload, and with every
// seventh particle a ghost (a decomposed part's virial counts a bond to a ghost by half).
TEST(Kernels, VectorBondKernelEqualsTheScalarKernelBitForBit) {
  for (const int variant : {0, 1, 2}) {
    const bool plastic = variant == 1, ghosts = variant == 2;
    SCOPED_TRACE(plastic ? "plastic class" : ghosts ? "ghosts" : "elastic classes");
    System a = bulk_network(2200, 5);
    if (plastic) a.bond_params = ParamTable<SpringBond::Params>(3, SpringBond::Params{1.0, 0.05, 0.5, 0.1});
    if (ghosts)
      for (std::size_t i = 0; i < a.particles.size(); i += 7) a.particles.fix[i] |= kGhostParticle;
    a.integration.dt = 0.02;
    a.track_stress = true;
    stretch(a, Vec3(1.5, 1.0, 0.9));
    Rng rng(11);
    for (auto& v : a.particles.v) v = Vec3(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1));
    System b = a;
    b.vector_bonds = false;
    for (System* s : {&a, &b}) {
      s->build_neighbors();
      s->start();
    }
    std::size_t broke = 0;
    for (int k = 0; k < 30; ++k) {
      broke += advance_both(a, b);
      for (std::size_t i = 0; i < a.particles.size(); ++i) {
        ASSERT_EQ(a.particles.f[i], b.particles.f[i]) << "particle " << i << ", step " << k;
        ASSERT_EQ(a.particles.x[i], b.particles.x[i]) << "particle " << i << ", step " << k;
      }
      ASSERT_EQ(a.bonds.flags, b.bonds.flags) << "step " << k;
      ASSERT_EQ(a.bonds.req, b.bonds.req) << "step " << k;
      ASSERT_EQ(a.virial(), b.virial()) << "step " << k;
    }
    EXPECT_GT(broke, 100u);
    if (plastic) {
      ASSERT_TRUE(a.bonds.holds_req());
      std::size_t yielded = 0;
      for (std::size_t q = 0; q < a.bonds.size(); ++q) yielded += (a.bonds.flags[q] & kBondPlastic) ? 1 : 0;
      EXPECT_GT(yielded, 1000u);
    }
  }
}

namespace {

// Two floating-point arrays are the same bit for bit (a -0.0 where +0.0 was counts as a change).
template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// The particles' positions, velocities, spins, forces and moments of a and b are the same bit for
// bit; otherwise names the first array that differs.
::testing::AssertionResult same_particle_state(const System& a, const System& b) {
  const ParticleStore &p = a.particles, &q = b.particles;
  if (!same_bits(p.x, q.x)) return ::testing::AssertionFailure() << "positions differ";
  if (!same_bits(p.v, q.v)) return ::testing::AssertionFailure() << "velocities differ";
  if (!same_bits(p.w, q.w)) return ::testing::AssertionFailure() << "spins differ";
  if (!same_bits(p.f, q.f)) return ::testing::AssertionFailure() << "forces differ";
  if (!same_bits(p.t, q.t)) return ::testing::AssertionFailure() << "moments differ";
  return ::testing::AssertionSuccess();
}

// A dense periodic packing of spheres (3D) or disks (2D) of 10^3 or 30^2 lattice sites, radii
// 0.45-0.6 d, moving and spinning at random, linear contacts with friction 0.3 (and dashpots),
// compressed at 20/s: contacts that close, slide and open every step.
System random_granular(int dim, bool dashpots, std::uint64_t seed) {
  System s;
  s.dim = dim;
  s.box.dim = dim;
  const int side = dim == 3 ? 10 : 30;
  const double d = 1e-3, h = 0.99 * d;
  s.box.lo = Vec3::Zero();
  s.box.hi = dim == 3 ? Vec3::Constant(side * h) : Vec3(side * h, side * h, 1.0);
  s.box.periodic = {true, true, dim == 3};
  Rng rng(seed);
  Gid id = 0;
  for (int k = 0; k < (dim == 3 ? side : 1); ++k)
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        Vec3 x = (Vec3(i, j, dim == 3 ? k : 0) + Vec3(0.5, 0.5, dim == 3 ? 0.5 : 0.0)) * h;
        for (int a = 0; a < dim; ++a) x[a] += rng.uniform(-0.1, 0.1) * h;
        const std::size_t p = s.particles.add(id++, x, d * rng.uniform(0.45, 0.6), 2650.0, dim);
        for (int a = 0; a < dim; ++a) s.particles.v[p][a] = rng.uniform(-0.05, 0.05);
        s.particles.w[p] = dim == 3 ? Vec3(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-50, 50))
                                    : Vec3(0, 0, rng.uniform(-50, 50));
      }
  s.set_linear({1e8, 1.5, 0.3, dashpots ? 0.2 : 0.0, dashpots ? 0.3 : 0.0});
  s.neighbor.skin = 0.1 * d;
  s.track_stress = true;
  s.box.strain_rate = dim == 3 ? Vec3::Constant(-20.0) : Vec3(-20.0, -20.0, 0.0);
  s.build_neighbors();
  s.integration.dt = 0.2 * s.critical_time_step();
  return s;
}

}  // namespace

TEST(Kernels, VectorKickAndDriftEqualTheScalarPassBitForBit) {
  // The first half kick and the drift 8 particles at a time (kick_drift.cpp) against the scalar
  // pass, over 80 steps: positions, velocities, spins and orientations bit for bit. With local
  // damping, components and spins held fixed, a few spins large enough that the turn leaves the
  // series (h^2 >= 1e-6) and orientations off unit length, which take the scalar turn; in 3D and
  // 2D (900 particles: 4 past the last group) and for point particles.
  if (!kick_drift_vector()) GTEST_SKIP() << "this CPU has no AVX-512: only the scalar pass runs";
  for (const int variant : {0, 1, 2}) {
    const int dim = variant == 1 ? 2 : 3;
    const bool points = variant == 2;
    SCOPED_TRACE(fmt::format("dim {}, point particles {}", dim, points));
    System a = random_granular(dim, true, 41 + variant);
    a.integration.local_damping = 0.3;
    if (points) a.rotation = false;
    std::size_t big = 0;
    for (std::size_t i = 0; i < a.particles.size(); ++i) {
      if (i % 7 == 0) a.particles.fix[i] |= kFixVelocityY;
      if (i % 11 == 0) a.particles.fix[i] |= kFixSpin;
      if (i % 13 == 0) a.particles.fix[i] |= kFixVelocityX | kFixVelocityZ;
      if (i % 17 == 3) {  // h = |w| dt / 2 of about 2e-3: the library's sine and cosine
        a.particles.w[i] = Vec3(0.0, 0.0, 4e-3 / a.integration.dt);
        ++big;
      }
      if (i % 19 == 5) a.particles.q[i].coeffs() *= 1.01;  // renormalised by division
    }
    System b = a;
    b.vector_kicks = false;
    a.start();
    b.start();
    for (int k = 0; k < 80; ++k) {
      a.advance();
      b.advance();
      ASSERT_TRUE(same_bits(a.particles.x, b.particles.x)) << "step " << k;
      ASSERT_TRUE(same_bits(a.particles.v, b.particles.v)) << "step " << k;
      ASSERT_TRUE(same_bits(a.particles.w, b.particles.w)) << "step " << k;
      ASSERT_TRUE(same_bits(a.particles.q, b.particles.q)) << "step " << k;
    }
    // The state moved: the kicks and turns were not empty.
    EXPECT_GT(big, 10u);
    if (!points) {
      double turn = 0.0;
      for (const Quat& q : a.particles.q) turn = std::max(turn, 1.0 - std::abs(q.w()));
      EXPECT_GT(turn, 1e-4);
    }
  }
}

TEST(Kernels, FlatJointsInLanesEqualEachInterfaceStepAloneBitForBit) {
  // The flat joints' whole step 8 interfaces at a time (FlatJoint::step_lanes: geometry, frame,
  // elements, record) against each interface's geometry and frame alone (interface_lanes off),
  // over 150 steps of the periodic 3D and 2D packings above with weak flat joints (bonded, gapped
  // and slit), moving and spinning at random: some grains spin fast enough that their frames
  // turn by more than 1e-3 rad a step (those interfaces are left to the scalar code). Every
  // grain's state, force and moment, every interface's frame, elements and results, and the
  // virial, bit for bit.
  if (!FlatJoint::batches()) GTEST_SKIP() << "this CPU has no AVX-512: only the scalar kernel runs";
  for (const int dim : {3, 2}) {
    SCOPED_TRACE(fmt::format("dim {}", dim));
    System a = random_granular(dim, false, 77 + dim);
    MaterialSpec m;
    m.type = MaterialType::FlatJointed;
    m.fj_B = 0.7;
    m.fj_G = 0.15;
    m.fj_gap = {2e-7, 1e-7};
    m.fj_ten = {2e6, 1e6};
    m.fj_coh = {4e6, 1e6};
    m.fj_fa = 20.0;
    m.fj_rmul_code = 1;
    m.linear = {1e8, 1.5, 0.5};
    m.igap = 0.05e-3;
    ASSERT_GT(install_interfaces(a, m, 5), 100u);
    a.integration.dt = 0.2 * a.critical_time_step();
    std::size_t fast = 0;
    for (std::size_t i = 0; i < a.particles.size(); i += 23) {  // |w| dt of about 4e-3
      a.particles.w[i] = Vec3(0.0, 0.0, 4e-3 / a.integration.dt);
      ++fast;
    }
    System b = a;
    b.interface_lanes = false;
    a.start();
    b.start();
    const auto& sa = std::get<InterfaceSet<FlatJoint>>(a.interfaces);
    const auto& sb = std::get<InterfaceSet<FlatJoint>>(b.interfaces);
    for (int k = 0; k < 150; ++k) {
      a.advance();
      b.advance();
      ASSERT_TRUE(same_particle_state(a, b)) << "step " << k;
      ASSERT_TRUE(same_bits(sa.f, sb.f)) << "step " << k;
      ASSERT_TRUE(same_bits(sa.ti, sb.ti)) << "step " << k;
      ASSERT_TRUE(same_bits(sa.tj, sb.tj)) << "step " << k;
      ASSERT_TRUE(same_bits(sa.fn, sb.fn)) << "step " << k;
      ASSERT_EQ(sa.size(), sb.size());
      for (std::size_t q = 0; q < sa.size(); ++q) {
        ASSERT_EQ(sa.state[q].flags, sb.state[q].flags) << "step " << k << " interface " << q;
        ASSERT_TRUE(same_bits(std::vector<Vec3>{sa.state[q].t1}, std::vector<Vec3>{sb.state[q].t1})) << "step " << k;
        ASSERT_EQ(sa.state[q].el.size(), sb.state[q].el.size());
        for (std::size_t e = 0; e < sa.state[q].el.size(); ++e) {  // field by field: not the padding
          const FlatJoint::Element &ea = sa.state[q].el[e], &eb = sb.state[q].el[e];
          ASSERT_TRUE(same_bits(std::vector<Real>{ea.gap, ea.fs[0], ea.fs[1], ea.m[0], ea.m[1]},
                                std::vector<Real>{eb.gap, eb.fs[0], eb.fs[1], eb.m[0], eb.m[1]}))
              << "step " << k << " interface " << q << " element " << e;
          ASSERT_EQ(ea.flags, eb.flags);
        }
      }
      const Mat3 va = a.stress(), vb = b.stress();
      ASSERT_EQ(std::memcmp(va.data(), vb.data(), sizeof(Mat3)), 0) << "step " << k;
    }
    // The joints worked: elements broke, and some interfaces slide or opened.
    std::size_t broken = 0, open = 0, bonded = 0;
    for (const auto& st : sa.state)
      for (const auto& e : st.el) {
        broken += (e.flags & (kInterfaceBrokeTension | kInterfaceBrokeShear)) != 0;
        open += !(e.flags & kInterfaceBonded) && e.gap >= 0.0;
        bonded += (e.flags & kInterfaceBonded) != 0;
      }
    EXPECT_GT(broken, 20u);
    EXPECT_GT(open, 20u);
    EXPECT_GT(bonded, 20u);
    EXPECT_GT(fast, 10u);
    std::printf("dim %d: %zu interfaces, %zu elements bonded, %zu broken, %zu open\n", dim, sa.size(), bonded, broken, open);
  }
}

TEST(Kernels, VectorPairKernelEqualsTheScalarKernelBitForBit) {
  // The linear law 8 pairs at a time (linear_pairs.cpp) against the scalar loop of
  // System::pair_kernel, over 60 steps: every particle's state, every pair's history, force,
  // moments, normal force and state, and the virial.
  if (!linear_pairs_vector()) GTEST_SKIP() << "this CPU has no AVX-512: only the scalar kernel runs";
  for (const int variant : {0, 1, 2, 3}) {
    const int dim = variant == 3 ? 2 : 3;
    const bool dashpots = variant >= 1, ghosts = variant == 2;
    SCOPED_TRACE(fmt::format("dim {}, dashpots {}, ghosts {}", dim, dashpots, ghosts));
    System a = random_granular(dim, dashpots, 17 + variant);
    if (ghosts)  // a decomposed part: pairs with a ghost count by share in the virial
      for (std::size_t i = 0; i < a.particles.size(); i += 5) a.particles.fix[i] |= kGhostParticle;
    System b = a;
    b.vector_pairs = false;
    ASSERT_TRUE(a.pairs_in_lanes());
    ASSERT_FALSE(b.pairs_in_lanes());
    a.start();
    b.start();
    std::size_t sliding = 0, opened = 0, closed = 0;
    std::vector<std::uint8_t> before = a.pair_state().active;
    for (int k = 0; k < 60; ++k) {
      a.advance();
      b.advance();
      const auto& pa = a.pair_state();
      const auto& pb = b.pair_state();
      ASSERT_TRUE(same_particle_state(a, b)) << "step " << k;
      ASSERT_TRUE(same_bits(pa.history, pb.history)) << "step " << k;
      ASSERT_TRUE(same_bits(pa.f, pb.f)) << "step " << k;
      ASSERT_TRUE(same_bits(pa.ti, pb.ti)) << "step " << k;
      ASSERT_TRUE(same_bits(pa.tj, pb.tj)) << "step " << k;
      ASSERT_TRUE(same_bits(pa.fn, pb.fn)) << "step " << k;
      ASSERT_EQ(pa.active, pb.active) << "step " << k;
      const Mat3 va = a.virial(), vb = b.virial();
      ASSERT_EQ(std::memcmp(va.data(), vb.data(), sizeof(Mat3)), 0) << "step " << k;
      if (pa.active.size() == before.size())
        for (std::size_t p = 0; p < pa.active.size(); ++p) {
          opened += before[p] != 0 && pa.active[p] == 0;
          closed += before[p] == 0 && pa.active[p] != 0;
        }
      for (const std::uint8_t s : pa.active) sliding += s == 2;
      before = pa.active;
    }
    // The histories took every branch: sliding, contacts opening (state cleared) and closing.
    EXPECT_GT(sliding, 1000u);
    EXPECT_GT(opened, 50u);
    EXPECT_GT(closed, 50u);
  }
  // Type pairs of different materials take the scalar loop; several copies of one set, the lanes.
  System c = random_granular(3, false, 1);
  auto& law = std::get<PairInteraction<LinearContact>>(c.pair_model);
  law.params = ParamTable<LinearContact::Params>(2, LinearContact::Params{1e8, 1.5, 0.3, 0.0, 0.0});
  EXPECT_TRUE(c.pairs_in_lanes());
  law.params.set(0, 1, LinearContact::Params{1e8, 1.5, 0.5, 0.0, 0.0});
  EXPECT_FALSE(c.pairs_in_lanes());
}
