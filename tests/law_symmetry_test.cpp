// Generic checks of an interaction law (every law gets them): Newton's third law and symmetry
// under exchanging i and j, on random contact states, including the history it carries; and the
// shear history carried across a neighbour-list rebuild and a re-sort with the right orientation.
#include <gtest/gtest.h>

#include "core/rng.hpp"
#include "helpers.hpp"
#include "genesis/generate.hpp"
#include "genesis/rock_block.hpp"
#include "physics/contact_linear.hpp"

using namespace grainlab;

TEST(LawSymmetry, LinearContactIsAntisymmetricUnderSwappingIAndJ) {
  Rng rng(11);
  for (int c = 0; c < 1000; ++c) {
    const LinearContact::Params p{rng.uniform(1e6, 1e9), rng.uniform(0.5, 3), rng.uniform(0, 1), rng.uniform(0, 0.5),
                                  rng.uniform(0, 0.5)};
    const Real ri = rng.uniform(0.5e-3, 2e-3), rj = rng.uniform(0.5e-3, 2e-3);
    const auto kij = LinearContact::stiffness(p, ri, rj, 3), kji = LinearContact::stiffness(p, rj, ri, 3);
    ASSERT_EQ(kij.kn, kji.kn);
    ASSERT_EQ(kij.ks, kji.ks);
    const Vec3 n = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    const Vec3 v = Vec3(rng.normal(), rng.normal(), rng.normal()) * 0.05;
    const Real overlap = rng.uniform(1e-8, 1e-5), mc = rng.uniform(1e-6, 1e-4), dt = 1e-7;
    LinearContact::History hij;
    hij.shear = (Vec3(rng.normal(), rng.normal(), rng.normal()) * 1e-3).eval();
    hij.shear -= hij.shear.dot(n) * n;
    LinearContact::History hji = hij;
    LinearContact::swap_history(hji);
    const PairGeom gij{n, 2e-3, 2e-3 + overlap, overlap, v, mc}, gji{-n, 2e-3, 2e-3 + overlap, overlap, -v, mc};
    const auto a = LinearContact::evaluate(p, kij, gij, dt, hij);
    const auto b = LinearContact::evaluate(p, kji, gji, dt, hji);
    EXPECT_LT((a.force + b.force).norm(), 1e-12 * a.force.norm()) << "case " << c;
    LinearContact::swap_history(hji);
    EXPECT_LT((hij.shear - hji.shear).norm(), 1e-12 * (1e-30 + hij.shear.norm())) << "case " << c;
    EXPECT_EQ(a.sliding, b.sliding);
    // The normal spring force is kn * overlap; friction never exceeds mu Fn.
    EXPECT_DOUBLE_EQ(a.fn, kij.kn * overlap);
    EXPECT_LE(hij.shear.norm(), p.fric * a.fn * (1 + 1e-12));
  }
}

TEST(LawSymmetry, ShearHistorySurvivesRebuildsAndResorting) {
  // Two grains pressed together, one driven slowly over the other: the shear force must be the
  // same whether the list is never rebuilt or rebuilt (and re-sorted, which swaps which grain is
  // "i") over a hundred times on the way, and equal to ks times the shear displacement.
  auto run = [](Real skin, int sort_every, Real& expect, std::int64_t& builds) {
    System s = test::open_system(3, {1e8, 1.5, 100.0, 0.0, 0.0});  // mu = 100: no slip
    const Real R = 1e-3;
    s.particles.add(0, Vec3(5e-3, 0, 0), R, 2650, 3);
    s.particles.add(1, Vec3(5e-3, 0, 2 * R - 1e-6), R, 2650, 3);
    s.particles.fix[0] = kFixVelocity | kFixSpin;
    s.particles.fix[1] = kFixVelocity | kFixSpin;
    s.particles.v[1] = Vec3(1e-3, 0, 0);
    s.neighbor.skin = skin;
    s.neighbor.sort_every = sort_every;
    s.build_neighbors();
    s.integration.dt = 0.1 * s.critical_time_step();
    s.start();
    for (int n = 0; n < 10000; ++n) s.advance();
    builds = s.neighbor_builds();
    expect = LinearContact::stiffness({1e8, 1.5, 100.0, 0.0, 0.0}, R, R, 3).ks * 1e-3 * s.time;
    const std::size_t i1 = s.particles.gid[0] == 1 ? 0 : 1, i0 = 1 - i1;
    const Vec3 n = (s.particles.x[i1] - s.particles.x[i0]).normalized();
    const Vec3 f1 = s.particles.f[i1];
    return Vec3(f1 - f1.dot(n) * n);
  };
  Real expect;
  std::int64_t builds_once, builds_many;
  const Vec3 once = run(1e-4, 0, expect, builds_once);
  const Vec3 many = run(2e-7, 1, expect, builds_many);
  EXPECT_EQ(builds_once, 1);
  EXPECT_GT(builds_many, 40);
  EXPECT_LT((once - many).norm(), 1e-12 * once.norm());
  EXPECT_NEAR(many.norm() / expect, 1.0, 1e-3);
  EXPECT_LT(many.x(), 0.0);  // opposes the sliding
}

TEST(LawSymmetry, RebuildFindsTheSameHistoriesByTheOldListAsByGlobalIds) {
  // A rebuild finds each contact's shear history again through the old list when the particles
  // kept their indices, and by global ids when it has only saved contacts (a specimen read, a
  // decomposition's parts). The same packing rebuilt both ways, every second build re-sorted,
  // must hold the same list and the same histories, bit for bit. The grains, undamped, move fast
  // enough to change cells, so a re-sort reorders them and many pairs change their owning end.
  System a = dense_cubic_packing(12, 1e-3, 77);  // 1728 grains: above the parallel threshold
  a.neighbor.sort_every = 2;
  a.integration.local_damping = 0.0;
  Rng rng(5);
  for (Vec3& v : a.particles.v) v = Vec3(rng.normal(), rng.normal(), rng.normal()) * 5.0;  // m/s
  a.start();
  using PI = PairInteraction<LinearContact>;
  std::size_t carried = 0;
  for (int round = 0; round < 4; ++round) {
    for (int k = 0; k < 40; ++k) a.advance();
    System b = a;
    b.saved_contacts = b.linear_contacts();
    ASSERT_GT(b.saved_contacts.size(), 1000u);
    b.forget_lists();
    a.build_neighbors();
    b.build_neighbors();
    const PairList &la = a.pair_list(), &lb = b.pair_list();
    ASSERT_EQ(la.start, lb.start) << "round " << round;
    ASSERT_EQ(la.j, lb.j);
    const auto &sa = std::get<PI>(a.pair_model).state, &sb = std::get<PI>(b.pair_model).state;
    ASSERT_EQ(sa.active, sb.active);
    for (std::size_t p = 0; p < la.j.size(); ++p) {
      ASSERT_EQ(sa.history[p].shear, sb.history[p].shear) << "round " << round << ", pair " << p;
      carried += sa.active[p] != 0;
    }
  }
  EXPECT_GT(carried, 4000u);
}

TEST(LawSymmetry, EveryInterfaceLawGivesTheSameForcesWithEveryLinkReversed) {
  // The same bonded block twice, the second with its global ids reversed, so that every
  // interface has its i and j ends exchanged (links are stored with gi < gj) and every pair is
  // seen from the other grain. Stepped side by side while the platens load it, up to its first
  // break (after which round-off decides which of two nearly critical bonds goes first), the
  // forces and moments on each grain must agree to round-off: the sums run in another order.
  // Without local damping: its force -alpha |F| sign(v) jumps where a velocity component
  // changes sign, which turns round-off into differences that grow (by e every ~30 steps here).
  // Measured: 1e-14 for the parallel bond, soft bond and flat joint; 5e-8 for the contact bond,
  // where a grain's contact with a platen starts at zero gap a step apart in the two runs (a
  // threshold that round-off decides; the difference then stays constant, it does not grow).
  for (MaterialType type : {MaterialType::ContactBonded, MaterialType::ParallelBonded, MaterialType::SoftBonded,
                            MaterialType::FlatJointed}) {
    System a = make_rock_block(216, type, false, true), b = make_rock_block(216, type, true, true);
    for (System* s : {&a, &b}) {
      for (Wall& w : s->walls) w.velocity *= 10.0;  // a strain rate of 1/s
      s->integration.local_damping = 0.0;
      s->start();
    }
    const std::size_t n = a.particles.size();
    ASSERT_EQ(b.particles.size(), n);
    Real worst_f = 0.0, worst_t = 0.0, fmax = 0.0, tmax = 0.0;
    int steps = 0;
    for (; steps < 3000; ++steps) {
      a.advance();
      b.advance();
      if (!a.interface_breaks().empty() || !b.interface_breaks().empty()) break;
      if (steps % 10) continue;
      Real fm = 0.0, tm = 0.0, df = 0.0, dt = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t j = b.index_of_gid()[static_cast<Gid>(n - 1) - a.particles.gid[i]];
        fm = std::max(fm, a.particles.f[i].norm());
        tm = std::max(tm, a.particles.t[i].norm());
        df = std::max(df, (a.particles.f[i] - b.particles.f[j]).norm());
        dt = std::max(dt, (a.particles.t[i] - b.particles.t[j]).norm());
      }
      worst_f = std::max(worst_f, df);
      worst_t = std::max(worst_t, dt);
      fmax = std::max(fmax, fm);
      tmax = std::max(tmax, tm);
    }
    worst_f /= fmax;
    worst_t /= tmax;
    EXPECT_GT(steps, 1000) << material_type_name(type);
    EXPECT_GT(fmax, 0.0) << material_type_name(type);
    EXPECT_LT(worst_f, 1e-6) << material_type_name(type);
    EXPECT_LT(worst_t, 1e-6) << material_type_name(type);
    std::printf("%s: %d steps to the first break; with every link reversed the forces agree to %.2g and the moments "
                "to %.2g (relative)\n",
                material_type_name(type), steps, worst_f, worst_t);
  }
}
