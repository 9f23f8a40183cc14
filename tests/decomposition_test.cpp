// The domain decomposition (src/parallel/decomposition.hpp, docs/mpi.md): a spring network
// split into parts that hold their own particles and ghosts steps like the whole system: bit for
// bit with one part, to round-off with two and three, with the same breaks, each recorded once,
// and every bond kept through the redistributions that move particles between parts (some of
// them across the periodic boundary, from the last slab to the first or back).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "core/error.hpp"
#include "io/scenario.hpp"
#include "lab/triaxial.hpp"
#include "core/rng.hpp"
#include "parallel/decomposition.hpp"
#include "decomposition_cases.hpp"

using namespace grainlab;

using namespace grainlab::testing;

TEST(Decomposition, PartsStepLikeTheWholeSystemWithTheSameBreaksEachRecordedOnce) {
  const System start = network(Loading::Extension);
  const int steps = 1500;
  System whole = start;
  const Breaks ref = run_whole(whole, steps);
  ASSERT_GT(ref.size(), 20u);
  const Real L = whole.box.length().x();
  std::int64_t periodic = 0;
  for (int parts : {1, 2, 3, 4}) {
    Decomposition d(start, parts, 0.05);
    std::size_t ghosts = 0;
    for (int r = 0; r < parts; ++r) ghosts += d.part(r).particles.size() - d.owned(r);
    std::vector<std::tuple<std::int64_t, Gid, Gid>> got;
    for (int k = 0; k < steps; ++k) {
      d.advance();
      for (const auto& b : d.take_breaks()) got.push_back(b);
    }
    const System g = d.gather();
    ASSERT_EQ(g.particles.size(), whole.particles.size()) << parts;
    ASSERT_EQ(g.bonds.size(), whole.bonds.size()) << parts;  // every bond kept, once
    const Real dx = largest_difference(g, whole);
    if (parts == 1) {
      EXPECT_EQ(dx, 0.0);
    } else {
      EXPECT_LT(dx, 1e-9 * L) << parts << " parts";
      EXPECT_GE(d.distributions(), 2) << "no particle moved far enough to be redistributed";
      EXPECT_GT(d.migrations(), 0) << "no particle changed part";
    }
    EXPECT_EQ(got, ref) << parts << " parts: break sequences differ";
    periodic += d.periodic_migrations();
    std::printf("%d part(s): %zu ghosts, %lld distributions, %lld particles changed part (%lld across the periodic boundary), "
                "%zu breaks, largest position difference %.3g (box %.3g)\n",
                parts, ghosts, static_cast<long long>(d.distributions()), static_cast<long long>(d.migrations()),
                static_cast<long long>(d.periodic_migrations()), got.size(), dx, L);
  }
  EXPECT_GT(periodic, 0) << "no particle changed part as it went across a periodic boundary";
}

TEST(Decomposition, PressureControlDrivesEveryPartWithTheWholeSystemsPressure) {
  // Triaxial compression at a held mean pressure (Eq. 4-5): each part's box follows the pressure
  // of the parts' stress sums added in part order, in which an interaction with a ghost end
  // counts half. With one part that is the single system bit for bit; with 2-4 the box lengths
  // and positions agree to round-off and the breaks are the same.
  const System start = network(Loading::PressureControlled);
  const int steps = 1500;
  System whole = start;
  const Breaks ref = run_whole(whole, steps);
  ASSERT_GT(ref.size(), 20u);
  const Real L = whole.box.length().x();
  EXPECT_GT(std::abs(L / start.box.length().x() - 1.0), 1e-3) << "the pressure control moved the lateral sides too little to test";
  for (int parts : {1, 2, 3, 4}) {
    Decomposition d(start, parts, 0.05);
    Breaks got;
    for (int k = 0; k < steps; ++k) {
      d.advance();
      for (const auto& b : d.take_breaks()) got.push_back(b);
    }
    const System g = d.gather();
    const Real dx = largest_difference(g, whole);
    const Real dL = (g.box.length() - whole.box.length()).cwiseAbs().maxCoeff();
    if (parts == 1) {
      EXPECT_EQ(dx, 0.0);
      EXPECT_EQ(dL, 0.0);
    } else {
      EXPECT_LT(dx, 1e-9 * L) << parts << " parts";
      EXPECT_LT(dL, 1e-12 * L) << parts << " parts";
    }
    // The whole system's stress from the parts' sums, against the single system's.
    const Mat3 sigma = d.stress();
    EXPECT_LT((sigma - whole.stress()).norm(), 1e-9 * whole.stress().norm()) << parts << " parts";
    EXPECT_EQ(got, ref) << parts << " parts: break sequences differ";
    std::printf("%d part(s): box %.6g -> %.6g (x), %zu breaks, largest position difference %.3g, box length %.3g\n", parts,
                start.box.length().x(), g.box.length().x(), got.size(), dx, dL);
  }
}

TEST(Decomposition, BisectionBalancesParticlesClusteredInACorner) {
  // 20 000 points, 90% of them in the corner box [0, 0.2)^3 of the unit cell, the rest anywhere:
  // the sub-domains cut at the medians hold equal shares (max/mean below 1.2, the bound)
  // for every part count, cover the cell without overlap, and each point lies in exactly one.
  Rng rng(9);
  std::vector<Vec3> pts;
  for (int k = 0; k < 20000; ++k) {
    const Real s = k % 10 == 0 ? 1.0 : 0.2;
    pts.emplace_back(rng.uniform(0, s), rng.uniform(0, s), rng.uniform(0, s));
  }
  for (int parts : {2, 3, 5, 8, 16, 64}) {
    const std::vector<FracBox> boxes = rcb_partition(pts, parts, Vec3(10.0, 10.0, 20.0), 3);
    ASSERT_EQ(boxes.size(), static_cast<std::size_t>(parts));
    Real volume = 0.0;
    for (const FracBox& b : boxes) volume += (b.hi - b.lo).prod();
    EXPECT_NEAR(volume, 1.0, 1e-12) << parts;
    std::vector<int> count(static_cast<std::size_t>(parts), 0);
    for (const Vec3& p : pts) {
      int in = 0;
      for (int r = 0; r < parts; ++r) {
        const FracBox& b = boxes[static_cast<std::size_t>(r)];
        if ((p.array() >= b.lo.array()).all() && (p.array() < b.hi.array()).all()) {
          ++in;
          ++count[static_cast<std::size_t>(r)];
        }
      }
      ASSERT_EQ(in, 1) << parts << " parts";
    }
    const double mean = 20000.0 / parts, most = *std::max_element(count.begin(), count.end());
    EXPECT_LT(most / mean, 1.2) << parts << " parts";
    std::printf("%d parts: max/mean %.4f\n", parts, most / mean);
  }
}
