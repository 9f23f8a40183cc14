// The Verlet list equals a brute-force search on random configurations: 2D and 3D, bounded or
// periodic, polydisperse, and after the box has been deformed (positions remapped affinely).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/rng.hpp"
#include "neighbor/cell_grid.hpp"
#include "neighbor/pair_list.hpp"
#include "physics/system.hpp"

using namespace grainlab;

namespace {

std::vector<PairEntry> list_entries(const PairList& L) {
  std::vector<PairEntry> out;
  for (std::uint32_t i = 0; i < L.particles(); ++i)
    for (std::uint32_t p = L.start[i]; p < L.start[i + 1]; ++p) out.push_back({i, L.j[p], L.image[p]});
  std::sort(out.begin(), out.end());
  return out;
}

// Whether the list holds the pair (a, b), owned by either end.
bool listed(const PairList& L, std::uint32_t a, std::uint32_t b) {
  for (std::uint32_t p = L.start[a]; p < L.start[a + 1]; ++p)
    if (L.j[p] == b) return true;
  for (std::uint32_t p = L.start[b]; p < L.start[b + 1]; ++p)
    if (L.j[p] == a) return true;
  return false;
}

}  // namespace

TEST(NeighborList, EqualsBruteForceOn50RandomConfigurations) {
  Rng rng(77);
  int periodic_cases = 0, deformed_cases = 0, pairs_total = 0;
  CellGrid reused_grid;
  PairList reused_list;
  for (int c = 0; c < 50; ++c) {
    const int dim = c % 2 ? 3 : 2;
    const bool periodic = (c / 2) % 2 == 1;
    const bool deformed = (c / 4) % 2 == 1;
    Box box;
    box.dim = dim;
    const Vec3 L(rng.uniform(8, 14), rng.uniform(8, 14), dim == 3 ? rng.uniform(8, 14) : 1.0);
    box.lo = Vec3(-1.0, 2.0, dim == 3 ? -3.0 : -0.5);
    box.hi = box.lo + L;
    box.periodic = {periodic, periodic && c % 3 != 0, periodic && dim == 3};
    const std::size_t n = 150 + rng.below(250);
    std::vector<Vec3> x(n);
    std::vector<Real> r(n);
    for (std::size_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) x[i][a] = a < dim ? rng.uniform(box.lo[a], box.hi[a]) : 0.0;
      r[i] = rng.uniform(0.2, 0.6);
    }
    const Real skin = rng.uniform(0.05, 0.4);
    if (deformed) {
      // Strain the box (different on each axis) about its centre and remap the positions.
      const Vec3 centre = box.center();
      Vec3 s(rng.uniform(0.8, 1.2), rng.uniform(0.8, 1.2), dim == 3 ? rng.uniform(0.8, 1.2) : 1.0);
      for (auto& xi : x) xi = centre + (xi - centre).cwiseProduct(s);
      const Vec3 L1 = L.cwiseProduct(s);
      box.lo = centre - 0.5 * L1;
      box.hi = centre + 0.5 * L1;
      ++deformed_cases;
    }
    if (periodic) ++periodic_cases;
    CellGrid grid;
    grid.build(x, box, 2 * 0.6 + skin);
    PairList list;
    list.build(x, r, box, grid, skin);
    // A grid and list built again over the last case's (more or fewer particles and pairs, a
    // grid of another shape) are the same as fresh ones.
    reused_grid.build(x, box, 2 * 0.6 + skin);
    EXPECT_EQ(reused_grid.n, grid.n) << "case " << c;
    EXPECT_EQ(reused_grid.cell_start, grid.cell_start) << "case " << c;
    EXPECT_EQ(reused_grid.items, grid.items) << "case " << c;
    EXPECT_EQ(reused_grid.cell_of, grid.cell_of) << "case " << c;
    // Each cell lists its own particles, in index order, and every particle once.
    ASSERT_EQ(grid.cell_start.size(), grid.cells() + 1);
    EXPECT_EQ(grid.cell_start[0], 0u);
    EXPECT_EQ(grid.cell_start[grid.cells()], n);
    for (std::size_t cell = 0; cell < grid.cells(); ++cell)
      for (std::uint32_t k = grid.cell_start[cell]; k < grid.cell_start[cell + 1]; ++k) {
        EXPECT_EQ(grid.cell_of[grid.items[k]], cell);
        if (k > grid.cell_start[cell]) {
          EXPECT_LT(grid.items[k - 1], grid.items[k]);
        }
      }
    reused_list.build(x, r, box, reused_grid, skin);
    EXPECT_EQ(reused_list.start, list.start) << "case " << c;
    EXPECT_EQ(reused_list.j, list.j) << "case " << c;
    EXPECT_EQ(reused_list.image, list.image) << "case " << c;
    EXPECT_EQ(reused_list.rstart, list.rstart) << "case " << c;
    EXPECT_EQ(reused_list.rpair, list.rpair) << "case " << c;
    const auto fast = list_entries(list);
    const auto ref = brute_force_pairs(x, r, box, skin);
    ASSERT_EQ(fast.size(), ref.size()) << "case " << c << " dim " << dim << " periodic " << periodic;
    EXPECT_TRUE(fast == ref) << "case " << c;
    pairs_total += static_cast<int>(ref.size());
    // With every third pair excluded (linked), the list holds exactly the others.
    PairExclusions skip;
    std::vector<PairEntry> left;
    skip.start.assign(n + 1, 0);
    for (std::size_t k = 0; k < ref.size(); ++k) {
      if (k % 3) {
        left.push_back(ref[k]);
        continue;
      }
      ++skip.start[ref[k].i + 1];
      skip.j.push_back(ref[k].j);
      skip.image.push_back(ref[k].image);
    }
    for (std::size_t i = 0; i < n; ++i) skip.start[i + 1] += skip.start[i];
    PairList thinned;
    thinned.build(x, r, box, grid, skin, &skip);
    EXPECT_TRUE(list_entries(thinned) == left) << "case " << c;
    // Reverse index: every pair appears once in its j's reverse list, in increasing pair order.
    std::vector<int> seen(list.pairs(), 0);
    ASSERT_EQ(list.rstart.size(), n + 1);
    EXPECT_EQ(list.rstart[0], 0u);
    EXPECT_EQ(list.rstart[n], list.pairs());
    for (std::uint32_t j = 0; j < n; ++j)
      for (std::uint32_t k = list.rstart[j]; k < list.rstart[j + 1]; ++k) {
        EXPECT_EQ(list.j[list.rpair[k]], j);
        if (k > list.rstart[j]) {
          EXPECT_LT(list.rpair[k - 1], list.rpair[k]);
        }
        ++seen[list.rpair[k]];
      }
    EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int v) { return v == 1; }));
  }
  EXPECT_GT(periodic_cases, 10);
  EXPECT_GT(deformed_cases, 10);
  EXPECT_GT(pairs_total, 5000);
}

TEST(NeighborList, SystemRebuildKeepsEveryTouchingPairWhileParticlesMove) {
  // Particles moving through a periodic, deforming box: at every step every touching pair must be
  // in the list the system uses (checked against brute force with zero skin).
  System s;
  s.dim = 3;
  s.box.dim = 3;
  s.box.lo = Vec3::Zero();
  s.box.hi = Vec3::Constant(10.0);
  s.box.periodic = {true, true, true};
  s.box.strain_rate = Vec3(-0.02, 0.01, 0.0);
  s.set_linear({1.0, 1.5, 0.0, 0.0, 0.0});
  Rng rng(5);
  for (Gid id = 0; id < 300; ++id) {
    s.particles.add(id, Vec3(rng.uniform(0, 10), rng.uniform(0, 10), rng.uniform(0, 10)), rng.uniform(0.2, 0.5), 1.0, 3);
    s.particles.v[id] = Vec3(rng.normal(), rng.normal(), rng.normal());
  }
  s.neighbor.skin = 0.3;
  s.neighbor.sort_every = 3;
  s.integration.dt = 0.01;
  s.start();
  for (int step = 0; step < 300; ++step) {
    s.advance();
    const auto touching = brute_force_pairs(s.particles.x, s.particles.radius, s.box, 0.0);
    const PairList& L = s.pair_list();
    for (const PairEntry& e : touching)
      ASSERT_TRUE(listed(L, e.i, e.j)) << "step " << step << ": touching pair missing from the list";
  }
  EXPECT_GT(s.neighbor_builds(), 3);
}

TEST(NeighborList, AHomogeneousCompressionRebuildsAsOftenInALargeBoxAsInASmallOne) {
  // A periodic box compressed by 45% (L <- 0.998 L each step) with slowly moving particles at 5%
  // volume fraction, in a box of side 10 and one of side 24 at the same density. The build
  // positions move with the box, so the rebuilds follow the particles' motion relative to the
  // homogeneous compression and the compression's strain, neither of which depends on the box's
  // size: measured from the build positions instead, a particle at the large box's edge moves
  // 0.024 a step, and the lists would be rebuilt every 3 or 4 steps. At every other step every
  // touching pair must be in the list.
  auto run = [](Real side, unsigned seed) {
    System s;
    s.dim = 3;
    s.box.dim = 3;
    s.box.lo = Vec3::Zero();
    s.box.hi = Vec3::Constant(side);
    s.box.periodic = {true, true, true};
    s.box.strain_rate = Vec3::Constant(-0.2);
    s.set_linear({1e-3, 1.5, 0.0, 0.0, 0.0});
    Rng rng(seed);
    const Gid n = static_cast<Gid>(0.05 * side * side * side / (4.0 / 3.0 * kPi * 0.35 * 0.35 * 0.35));
    for (Gid id = 0; id < n; ++id) {
      s.particles.add(id, Vec3(rng.uniform(0, side), rng.uniform(0, side), rng.uniform(0, side)), rng.uniform(0.2, 0.5),
                      1.0, 3);
      s.particles.v[id] = Vec3(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1));
    }
    s.neighbor.skin = 0.3;
    s.integration.dt = 0.01;
    s.start();
    const auto builds0 = s.neighbor_builds();
    for (int step = 0; step < 300; ++step) {
      s.advance();
      if (step % 2) continue;
      // The touching pairs, by a list of zero skin built over the positions wrapped into the box
      // (the list builder equals brute force: the first test).
      std::vector<Vec3> x = s.particles.x;
      const Vec3 lo = s.box.lo, len = s.box.length();
      for (Vec3& xi : x)
        for (int a = 0; a < 3; ++a) {
          xi[a] -= len[a] * std::floor((xi[a] - lo[a]) / len[a]);
          if (xi[a] >= lo[a] + len[a]) xi[a] = lo[a];
        }
      CellGrid grid;
      grid.build(x, s.box, 1.0);
      PairList zero_skin;
      zero_skin.build(x, s.particles.radius, s.box, grid, 0.0);
      const auto touching = list_entries(zero_skin);
      const PairList& L = s.pair_list();
      for (const PairEntry& e : touching)
        if (!listed(L, e.i, e.j)) {
          ADD_FAILURE() << "side " << side << ", step " << step << ": touching pair missing from the list";
          return std::int64_t{-1};
        }
    }
    EXPECT_NEAR(s.box.length()[0], side * std::pow(0.998, 300), 1e-9 * side);
    return static_cast<std::int64_t>(s.neighbor_builds() - builds0);
  };
  const std::int64_t small = run(10.0, 11), large = run(24.0, 12);
  // The compression alone asks for a build once 1 - L / L_build exceeds skin / (2 r_max + skin)
  // = 0.23, every 130 steps; the particles' motion (|v| dt <= 0.0017 a step) sooner: 5 builds in
  // each box. Measured from build positions that stay, the two boxes were rebuilt 36 and 83 times.
  EXPECT_GE(small, 2);
  EXPECT_LE(small, 8);
  EXPECT_LE(large, small + 1);
}
