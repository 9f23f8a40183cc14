#pragma once
// The decomposed runs the decomposition tests share (tests/decomposition_test.cpp in one
// process, tests/mpi/decomposition_mpi_test.cpp over MPI ranks): a 2000-particle
// elastic-plastic spring network, loaded so that bonds yield and break within 1500 steps.
#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>
#include <vector>

#include "io/scenario.hpp"
#include "lab/triaxial.hpp"
#include "physics/system.hpp"

namespace grainlab::testing {

enum class Loading {
  Extension,          // the box extended along z at 2e-3 per unit time, x and y held
  PressureControlled  // triaxial compression (TXC) at 2e-3 at a mean pressure held by Eq. 4-5
};

inline System network(Loading loading) {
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
  if (loading == Loading::Extension) {
    s.box.strain_rate = Vec3(0.0, 0.0, 2e-3);
  } else {
    s.box.strain_rate = triaxial_rates("TXC", 2e-3);
    s.pressure_control = {true, -2e-3, 0.05};
  }
  s.start();
  return s;
}

using Breaks = std::vector<std::tuple<std::int64_t, Gid, Gid>>;

// Steps the single system, recording its breaks as (step, lower gid, higher gid), sorted.
inline Breaks run_whole(System& whole, int steps) {
  Breaks ref;
  for (int k = 0; k < steps; ++k) {
    whole.advance();
    for (const BreakEvent& e : whole.breaks()) ref.emplace_back(e.step, whole.bonds.gi[e.bond], whole.bonds.gj[e.bond]);
    whole.clear_breaks();
  }
  std::sort(ref.begin(), ref.end());
  return ref;
}

inline std::map<Gid, Vec3> positions(const System& s) {
  std::map<Gid, Vec3> m;
  for (std::size_t k = 0; k < s.particles.size(); ++k) m[s.particles.gid[k]] = s.particles.x[k];
  return m;
}

// The largest distance between the positions of the same particles (minimum image in `a`'s box).
inline Real largest_difference(const System& a, const System& b) {
  const auto xb = positions(b);
  const Vec3 L = a.box.length();
  Real dx = 0.0;
  for (const auto& [gid, x] : positions(a)) {
    Vec3 e = x - xb.at(gid);
    for (int k = 0; k < 3; ++k) e[k] -= L[k] * std::round(e[k] / L[k]);
    dx = std::max(dx, e.norm());
  }
  return dx;
}

}  // namespace grainlab::testing
