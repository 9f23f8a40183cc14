// The domain decomposition (src/parallel/decomposition.hpp, docs/mpi.md): a spring network
// split into parts that hold their own particles and ghosts steps like the whole system: bit for
// bit with one part, to round-off with two and three, with the same breaks, each recorded once,
// and every bond kept through the redistributions that move particles between parts (some of
// them across the periodic boundary, from the last slab to the first or back).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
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
    EXPECT_EQ(evaluating_ends(g), evaluating_ends(whole)) << parts << " parts: a bond is evaluated by another end";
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

namespace {

// Contact histories as (lower gid, higher gid) -> shear force on the higher-id end.
std::map<std::pair<Gid, Gid>, Vec3> contact_history(const System& s) {
  std::map<std::pair<Gid, Gid>, Vec3> m;
  for (const System::SavedContact& c : s.linear_contacts())
    m[{std::min(c.a, c.b), std::max(c.a, c.b)}] = c.a < c.b ? c.shear : Vec3(-c.shear);
  return m;
}

// The largest difference between two systems' histories of the same contacts (between
// particles, and with walls), or infinity when they do not hold the same contacts.
Real history_difference(const System& a, const System& b) {
  const auto ha = contact_history(a), hb = contact_history(b);
  if (ha.size() != hb.size()) return std::numeric_limits<Real>::infinity();
  Real d = 0.0;
  for (const auto& [key, f] : ha) {
    const auto it = hb.find(key);
    if (it == hb.end()) return std::numeric_limits<Real>::infinity();
    d = std::max(d, (f - it->second).norm());
  }
  std::map<std::pair<std::uint32_t, Gid>, Vec3> wa, wb;
  for (const auto& c : a.wall_contact_history()) wa[{c.wall, c.gid}] = c.shear;
  for (const auto& c : b.wall_contact_history()) wb[{c.wall, c.gid}] = c.shear;
  if (wa.size() != wb.size()) return std::numeric_limits<Real>::infinity();
  for (const auto& [key, f] : wa) {
    const auto it = wb.find(key);
    if (it == wb.end()) return std::numeric_limits<Real>::infinity();
    d = std::max(d, (f - it->second).norm());
  }
  return d;
}

// Steps the walled block with its cement whole and in 1-3 parts and compares them.
void check_walled_block(Cement cement) {
  const System start = walled_block(cement);
  const int steps = 1500;
  System whole = start;
  std::vector<InterfaceBreakRecord> ref_interfaces;
  const Breaks ref = run_whole(whole, steps, &ref_interfaces);
  ASSERT_GT(ref.size() + ref_interfaces.size(), 20u);
  const std::size_t contacts = contact_history(whole).size(), wall_contacts = whole.wall_contact_history().size();
  ASSERT_GT(contacts, 20u) << "too few grain contacts with history to test";
  ASSERT_GT(wall_contacts, 20u) << "too few platen contacts with history to test";
  const Real F = whole.walls[1].force.norm(), H = whole.box.length().z();
  ASSERT_GT(F, 0.0);
  std::int64_t migrations = 0;
  for (int parts : {1, 2, 3}) {
    Decomposition d(start, parts, 0.125);
    for (std::size_t k = 0; k < 2; ++k) EXPECT_EQ(d.wall_loads()[k].first, start.walls[k].force) << "before the first step";
    Breaks got;
    std::vector<InterfaceBreakRecord> got_interfaces;
    for (int k = 0; k < steps; ++k) {
      d.advance();
      for (const auto& b : d.take_breaks()) got.push_back(b);
      for (const auto& b : d.take_interface_breaks()) got_interfaces.push_back(b);
    }
    std::sort(got_interfaces.begin(), got_interfaces.end());
    const System g = d.gather();
    ASSERT_EQ(g.particles.size(), whole.particles.size()) << parts;
    ASSERT_EQ(g.bonds.size(), whole.bonds.size()) << parts;
    ASSERT_EQ(g.interface_count(), whole.interface_count()) << parts;  // every interface kept, once
    const Real dx = largest_difference(g, whole), dh = history_difference(g, whole);
    Real dw = 0.0;
    for (std::size_t k = 0; k < g.particles.size(); ++k)
      dw = std::max(dw, (g.particles.w[k] - whole.particles.w[whole.index_of_gid()[g.particles.gid[k]]]).norm());
    Real dF = 0.0;
    const auto loads = d.wall_loads();
    for (std::size_t k = 0; k < 2; ++k) {
      dF = std::max(dF, (loads[k].first - whole.walls[k].force).norm());
      EXPECT_EQ(g.walls[k].force, loads[k].first);
      EXPECT_EQ(g.walls[k].point, whole.walls[k].point);
    }
    if (parts == 1) {
      EXPECT_EQ(dx, 0.0);
      EXPECT_EQ(dw, 0.0);
      EXPECT_EQ(dh, 0.0);
      EXPECT_EQ(dF, 0.0);
    } else {
      EXPECT_LT(dx, 1e-9 * H) << parts << " parts";
      EXPECT_LT(dw, 1e-9) << parts << " parts";
      EXPECT_LT(dh, 1e-9 * F) << parts << " parts";
      EXPECT_LT(dF, 1e-9 * F) << parts << " parts";
      EXPECT_GE(d.distributions(), 2) << "no particle moved far enough to be redistributed";
    }
    migrations += d.migrations();
    EXPECT_EQ(got, ref) << parts << " parts: break sequences differ";
    EXPECT_EQ(got_interfaces, ref_interfaces) << parts << " parts: interface break sequences differ";
    std::printf("%zu particles, %d part(s): %lld distributions, %lld particles changed part, %zu bond and %zu interface breaks, %zu grain and "
                "%zu platen contacts with history; largest differences: position %.3g (height %.3g), spin %.3g, history %.3g "
                "and platen force %.3g (load %.3g)\n",
                whole.particles.size(), parts, static_cast<long long>(d.distributions()), static_cast<long long>(d.migrations()),
                got.size(), got_interfaces.size(), contacts, wall_contacts, dx, H, dw, dh, dF, F);
  }
  // The platens close symmetrically, so the cut across the block's length at its middle sees
  // no particle cross it; the lengthwise cut of 3 parts does.
  EXPECT_GT(migrations, 0) << "no particle changed part";
}

}  // namespace

TEST(Decomposition, AWalledBlockUnderUnconfinedCompressionStepsLikeTheWholeSystem) {
  // A bounded box, two moving platens, frictional contacts with shear history (between grains
  // whose bond broke, and with the platens), rotation and local damping: every part holds the
  // platens and the contacts of its own particles; the histories and the damping go with the
  // particles at each distribution. One part is the single system bit for bit; 2-3 parts agree
  // to round-off in positions, spins, contact histories and platen loads, with the same breaks.
  check_walled_block(Cement::Springs);
}

TEST(Decomposition, AParallelBondedBlockBreaksItsInterfacesAsTheWholeSystem) {
  // The same block cemented by parallel bonds (interfaces with force, moment and linear-part
  // state): a part holds every live interface of its own particles, a break is recorded by the
  // owner of the lower-id end, a dead interface is kept aside until the system is gathered.
  check_walled_block(Cement::ParallelBonds);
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
