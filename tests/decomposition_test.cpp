// The slab decomposition (src/parallel/slab_decomposition.hpp, docs/mpi.md): a spring network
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
#include "parallel/slab_decomposition.hpp"

using namespace grainlab;

namespace {

System network() {
  const Scenario sc = parse_scenario(R"(
[scenario]
units = "reduced"
seed = 4
[spring_network]
particles = 2000
grains = 4
material = "elastic_plastic_weak"
[integration]
dt = 0.05
)",
                                     "decomposition.toml");
  System s = prepare_spring_network(sc, nullptr).system;
  // Extension along z at 2e-3 per unit time (TXE-like, the box's x and y held): bonds stretch,
  // yield and break.
  s.box.strain_rate = Vec3(0.0, 0.0, 2e-3);
  s.start();
  return s;
}

std::map<Gid, Vec3> positions(const System& s) {
  std::map<Gid, Vec3> m;
  for (std::size_t k = 0; k < s.particles.size(); ++k) m[s.particles.gid[k]] = s.particles.x[k];
  return m;
}

}  // namespace

TEST(SlabDecomposition, PartsStepLikeTheWholeSystemWithTheSameBreaksEachRecordedOnce) {
  const System start = network();
  const int steps = 1500;
  System whole = start;
  std::vector<std::tuple<std::int64_t, Gid, Gid>> ref;
  for (int k = 0; k < steps; ++k) {
    whole.advance();
    for (const BreakEvent& e : whole.breaks()) ref.emplace_back(e.step, whole.bonds.gi[e.bond], whole.bonds.gj[e.bond]);
    whole.clear_breaks();
  }
  std::sort(ref.begin(), ref.end());
  ASSERT_GT(ref.size(), 20u);
  const auto x_ref = positions(whole);
  const Real L = whole.box.length().x();
  for (int parts : {1, 2, 3}) {
    SlabDecomposition d(start, parts, 0.05);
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
    Real dx = 0.0;
    for (const auto& [gid, x] : positions(g)) {
      Vec3 e = x - x_ref.at(gid);
      for (int a = 0; a < 3; ++a) e[a] -= whole.box.length()[a] * std::round(e[a] / whole.box.length()[a]);
      dx = std::max(dx, e.norm());
    }
    if (parts == 1) {
      EXPECT_EQ(dx, 0.0);
    } else {
      EXPECT_LT(dx, 1e-9 * L) << parts << " parts";
      EXPECT_GE(d.distributions(), 2) << "no particle moved far enough to be redistributed";
      EXPECT_GT(d.migrations(), 0) << "no particle changed part";
      if (parts == 3) EXPECT_GT(d.periodic_migrations(), 0) << "no particle went across the periodic boundary";
    }
    EXPECT_EQ(got, ref) << parts << " parts: break sequences differ";
    std::printf("%d part(s): %zu ghosts, %lld distributions, %lld particles changed part (%lld across the periodic boundary), "
                "%zu breaks, largest position difference %.3g (box %.3g)\n",
                parts, ghosts, static_cast<long long>(d.distributions()), static_cast<long long>(d.migrations()),
                static_cast<long long>(d.periodic_migrations()), got.size(), dx, L);
  }
}

TEST(SlabDecomposition, SlabsNarrowerThanTheHaloAreRefused) {
  const System s = network();
  EXPECT_THROW(SlabDecomposition bad(s, 12, 0.3), InputError);
}
