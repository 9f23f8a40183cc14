#pragma once
// The decomposed runs the decomposition tests share (tests/decomposition_test.cpp in one
// process, tests/mpi/decomposition_mpi_test.cpp over MPI ranks; tests/spring_network_test.cpp
// steps the network too): a 2000-particle
// elastic-plastic spring network, loaded so that bonds yield and break within 1500 steps; and a
// walled specimen of 1725 bonded, rotating, frictional spheres under unconfined compression.
#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>

#include "core/rng.hpp"
#include "io/scenario.hpp"
#include "lab/triaxial.hpp"
#include "parallel/decomposition.hpp"
#include "physics/system.hpp"

namespace grainlab::testing {

enum class Loading {
  Extension,          // the box extended along z at 2e-3 per unit time, x and y held
  PressureControlled  // triaxial compression (TXC) at 2e-3 at a mean pressure held by Eq. 4-5
};

// started, or not (so that a test may change it first).
inline System network(Loading loading, bool started = true) {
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
  if (started) s.start();
  return s;
}

// Unconfined compression of a bonded block between two platens: the spheres (radii 0.5 +- 5%)
// of a jittered FCC crystal (nearest neighbours at 1) that lie in a block of 6 x 6 x 12 of its
// cells, with random velocities (up to 0.15), every pair closer than 1.1 bonded by a brittle
// spring (eps_max 0.012), the linear law with friction 0.5 between the rest and with the
// platens, rotation, local damping 0.2. The box is bounded on every axis and wide enough for the
// block to bulge; the platens close at 0.05 each. Within 1500 steps bonds break (the lateral
// ones first) and their pairs become frictional contacts with shear history, and the platens
// carry the load.
enum class Cement {
  Springs,        // brittle spring bonds (eps_max 0.012)
  ParallelBonds   // parallel bonds (interfaces): tensile strength and cohesion 0.5 +- 20%
};

inline System walled_block(Cement cement = Cement::Springs) {
  System s;
  s.dim = 3;
  s.box.dim = 3;
  const int nx = 6, nz = 12;
  const Real a = std::sqrt(2.0);  // FCC cell edge for nearest neighbours at 1
  const Real wx = nx * a, hz = nz * a;
  s.box.lo = Vec3(-0.5 * wx - 4.0, -0.5 * wx - 4.0, -0.5 * hz - 2.0);
  s.box.hi = Vec3(0.5 * wx + 4.0, 0.5 * wx + 4.0, 0.5 * hz + 2.0);
  LinearContact::Params law;
  law.emod = 100.0;
  law.krat = 1.5;
  law.fric = 0.5;
  s.set_linear(law);
  s.rotation = true;
  s.neighbor.skin = 0.1;
  s.integration.local_damping = 0.2;
  // The crystal is turned about x and y, so that no lattice plane lies along a cut of the
  // bisection, and the particles start with random velocities: particles then change part.
  Rng rng(17);
  const Mat3 turn = (Eigen::AngleAxis<Real>(0.35, Vec3::UnitX()) * Eigen::AngleAxis<Real>(0.2, Vec3::UnitY())).toRotationMatrix();
  const Vec3 basis[4] = {Vec3(0, 0, 0), Vec3(0.5, 0.5, 0), Vec3(0.5, 0, 0.5), Vec3(0, 0.5, 0.5)};
  const int reach = static_cast<int>(std::ceil(0.5 * std::sqrt(2 * wx * wx + hz * hz) / a)) + 1;
  Gid gid = 0;
  Real zlo = 1e9, zhi = -1e9;
  for (int i = -reach; i <= reach; ++i)
    for (int j = -reach; j <= reach; ++j)
      for (int k = -reach; k <= reach; ++k)
        for (const Vec3& b : basis) {
          const Vec3 c0 = turn * ((Vec3(i, j, k) + b) * a);
          if (std::abs(c0.x()) >= 0.5 * wx || std::abs(c0.y()) >= 0.5 * wx || std::abs(c0.z()) >= 0.5 * hz) continue;
          Vec3 jitter, v;
          for (int d = 0; d < 3; ++d) jitter[d] = rng.uniform(-0.02, 0.02);
          for (int d = 0; d < 3; ++d) v[d] = rng.uniform(-0.15, 0.15);
          const Vec3 c = c0 + jitter;
          const Real r = 0.5 * (1.0 + rng.uniform(-0.05, 0.05));
          const std::size_t p = s.particles.add(gid++, c, r, 1.0, 3);
          s.particles.v[p] = v;
          zlo = std::min(zlo, c.z() - r);
          zhi = std::max(zhi, c.z() + r);
        }
  const ParticleStore& P = s.particles;
  InterfaceSet<ParallelBond> pb;
  pb.params.linear = {100.0, 1.5, 0.5};
  pb.params.rmul = 1.0;
  pb.params.bemod = 100.0;
  pb.params.bkrat = 1.5;
  pb.params.mcf = 1.0;
  pb.params.tan_fa = std::tan(30.0 * kPi / 180.0);
  for (std::size_t p = 0; p < P.size(); ++p)
    for (std::size_t q = p + 1; q < P.size(); ++q) {
      const Real d = (P.x[q] - P.x[p]).norm();
      if (d >= 1.1) continue;
      const auto ip = static_cast<std::uint32_t>(p), iq = static_cast<std::uint32_t>(q);
      if (cement == Cement::Springs) {
        s.bonds.add(P.gid[p], P.gid[q], ip, iq, 0, d);
      } else {
        ParallelBond::State st;
        st.lin.gr = d - P.radius[p] - P.radius[q];  // installed at the current gap: no force
        st.ten = 0.5 * (1.0 + rng.uniform(-0.2, 0.2));
        st.coh = 0.5 * (1.0 + rng.uniform(-0.2, 0.2));
        st.flags = kInterfaceBonded;
        pb.add(P.gid[p], P.gid[q], ip, iq, st);
      }
    }
  if (cement == Cement::ParallelBonds) s.interfaces = std::move(pb);
  SpringBond::Params bond;
  bond.kb = 60.0;
  bond.eps_p = 0.012;
  bond.eps_max = 0.012;
  bond.gamma = 0.2;
  s.bond_params = ParamTable(bond);
  WallMaterial wm;
  wm.emod = 100.0;
  wm.krat = 1.5;
  wm.fric = 0.5;
  s.walls.push_back(Wall::plane("bottom", 0, Vec3(0, 0, zlo), Vec3::UnitZ(), wm));
  s.walls.push_back(Wall::plane("top", 1, Vec3(0, 0, zhi), -Vec3::UnitZ(), wm));
  s.walls[0].velocity = Vec3(0, 0, 0.05);
  s.walls[1].velocity = Vec3(0, 0, -0.05);
  s.build_neighbors();
  s.integration.dt = 0.2 * s.critical_time_step();
  s.start();
  return s;
}

using Breaks = std::vector<std::tuple<std::int64_t, Gid, Gid>>;

// The interface breaks a system holds now, as a decomposition records them.
inline std::vector<InterfaceBreakRecord> interface_breaks_of(const System& s) {
  std::vector<InterfaceBreakRecord> out;
  visit_interfaces(s.interfaces, [&](const auto& set) {
    for (const InterfaceBreak& e : s.interface_breaks())
      out.push_back({e.step, set.links.gi[e.entry], set.links.gj[e.entry], e.element, e.mode});
  });
  return out;
}

// Steps the single system, recording its breaks as (step, lower gid, higher gid), sorted, and
// its interface breaks (when asked), sorted.
inline Breaks run_whole(System& whole, int steps, std::vector<InterfaceBreakRecord>* interface_breaks = nullptr) {
  Breaks ref;
  for (int k = 0; k < steps; ++k) {
    whole.advance();
    for (const BreakEvent& e : whole.breaks()) ref.emplace_back(e.step, whole.bond_gi(e.bond), whole.bond_gj(e.bond));
    if (interface_breaks)
      for (const InterfaceBreakRecord& b : interface_breaks_of(whole)) interface_breaks->push_back(b);
    whole.clear_breaks();
  }
  std::sort(ref.begin(), ref.end());
  if (interface_breaks) std::sort(interface_breaks->begin(), interface_breaks->end());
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
    for (int k = 0; k < 3; ++k)
      if (a.box.periodic[k]) e[k] -= L[k] * std::round(e[k] / L[k]);
    dx = std::max(dx, e.norm());
  }
  return dx;
}

// Whether two systems hold the same bonds in the same order (ends by gid, the end that evaluates
// each, class and state, bit for bit); and two stores of a decomposition's broken bonds (ends by
// gid).
inline bool same_bonds(const System& a, const System& b) {
  if (a.bonds.size() != b.bonds.size()) return false;
  for (std::size_t k = 0; k < a.bonds.size(); ++k) {
    const SpringBond::State sa = a.bonds.state(k), sb = b.bonds.state(k);
    if (a.bond_gi(k) != b.bond_gi(k) || a.bond_gj(k) != b.bond_gj(k) ||
        a.particles.gid[a.bonds.i[k]] != b.particles.gid[b.bonds.i[k]] || a.bonds.cls[k] != b.bonds.cls[k] || sa.r0 != sb.r0 ||
        sa.req != sb.req || sa.flags != sb.flags)
      return false;
  }
  return true;
}
// Each bond of s (by its ends' gids, the lower first, and r_0) mapped to the gid of the end that
// evaluates it.
inline std::map<std::tuple<Gid, Gid, Real>, Gid> evaluating_ends(const System& s) {
  std::map<std::tuple<Gid, Gid, Real>, Gid> m;
  for (std::size_t k = 0; k < s.bonds.size(); ++k) m[{s.bond_gi(k), s.bond_gj(k), s.bonds.r0[k]}] = s.particles.gid[s.bonds.i[k]];
  return m;
}
inline bool same_bonds_aside(const BondStore& a, const BondStore& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (a.i[k] != b.i[k] || a.j[k] != b.j[k] || a.cls[k] != b.cls[k] || a.r0[k] != b.r0[k] || a.req_of(k) != b.req_of(k) ||
        a.flags[k] != b.flags[k])
      return false;
  return true;
}

}  // namespace grainlab::testing
