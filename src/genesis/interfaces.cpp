// The bonded materials' interfaces (docs/models/bonded_materials.md): installed at every grain
// pair within the installation gap with strengths drawn per interface, and the flat joints'
// face-overlap check and radius reduction (fjm_rmulCode).
#include <algorithm>
#include <cmath>

#include "core/rng.hpp"
#include "genesis/material.hpp"

namespace grainlab {

namespace {

Real draw_strength(const StrengthDist& d, Rng& rng) {
  if (d.sd <= 0) return d.mean;
  Real x;
  do {
    x = d.mean + d.sd * rng.normal();
  } while (x < 0.0);
  return x;
}

// Installs the material's interfaces at every grain-grain pair whose surface gap is at most g_i.
template <class Law, class MakeState>
void install(System& sys, typename Law::Params params, MakeState make) {
  if (sys.has_interfaces()) {  // their pairs are not in the list: replace them with a list of every pair
    sys.interfaces = std::monostate{};
    sys.build_neighbors();
  }
  InterfaceSet<Law> set;
  set.params = params;
  const PairList& L = sys.pair_list();
  const auto& P = sys.particles;
  for (std::uint32_t i = 0; i < L.particles(); ++i)
    for (std::uint32_t p = L.start[i]; p < L.start[i + 1]; ++p) {
      std::uint32_t a = i, b = L.j[p];
      Vec3 d = P.x[b] + sys.pair_shift(p) - P.x[a];
      if (P.gid[a] > P.gid[b]) {  // the gap exactly as the interface kernel will compute it (lower gid first)
        std::swap(a, b);
        d = -d;
      }
      const Real gap = d.norm() - P.radius[a] - P.radius[b];
      typename Law::State s;
      if (!make(gap, P.radius[a], P.radius[b], s)) continue;
      set.add(P.gid[a], P.gid[b], a, b, s);
    }
  sys.interfaces = std::move(set);
}

}  // namespace

std::size_t install_interfaces(System& sys, const MaterialSpec& m, std::uint64_t seed) {
  const int dim = sys.dim;
  Rng brng(seed);
  const Real gi = m.igap;
  if (m.type == MaterialType::ContactBonded) {
    install<ContactBond>(sys, ContactBond::Params{m.linear}, [&](Real gap, Real ri, Real rj, ContactBond::State& s) {
      if (gap > gi) return false;
      s.lin.gr = gap;
      const Real area = ContactBond::area(ri, rj, dim);
      s.tens_force = draw_strength(m.cb_tens, brng) * area;
      s.shear_force = draw_strength(m.cb_shear, brng) * area;
      s.flags = kInterfaceBonded;
      return true;
    });
  } else if (m.type == MaterialType::ParallelBonded) {
    ParallelBond::Params p;
    p.linear = m.linear;
    p.rmul = m.pb_rmul;
    p.bemod = m.pb_bemod;
    p.bkrat = m.pb_bkrat;
    p.mcf = m.pb_mcf;
    p.tan_fa = std::tan(m.pb_fa * kPi / 180.0);
    install<ParallelBond>(sys, p, [&](Real gap, Real, Real, ParallelBond::State& s) {
      if (gap > gi) return false;
      s.lin.gr = gap;
      s.ten = draw_strength(m.pb_ten, brng);
      s.coh = draw_strength(m.pb_coh, brng);
      s.flags = kInterfaceBonded;
      return true;
    });
  } else if (m.type == MaterialType::SoftBonded) {
    SoftBond::Params p;
    p.rmul = m.sb_rmul;
    p.emod = m.sb_emod;
    p.krat = m.sb_krat;
    p.mcf = m.sb_mcf;
    p.tan_fa = std::tan(m.sb_fa * kPi / 180.0);
    p.soft = m.sb_soft;
    p.cut = m.sb_cut;
    p.fric = m.sb_fric;
    p.bmul = m.sb_bmul;
    p.tmul = m.sb_tmul;
    install<SoftBond>(sys, p, [&](Real gap, Real, Real, SoftBond::State& s) {
      if (gap > gi) return false;
      s.gr = gap;
      s.ten = draw_strength(m.sb_ten, brng);
      s.coh = draw_strength(m.sb_coh, brng);
      s.flags = kInterfaceBonded;
      return true;
    });
  } else if (m.type == MaterialType::FlatJointed) {
    FlatJoint::Params p;
    p.emod = m.linear.emod;
    p.krat = m.linear.krat;
    p.fric = m.linear.fric;
    p.tan_fa = std::tan(m.fj_fa * kPi / 180.0);
    p.nr = m.fj_nr;
    p.nal = m.fj_nal;
    p.dim = dim;
    FlatJoint::make_shapes(p);
    install<FlatJoint>(sys, p, [&](Real gap, Real ri, Real rj, FlatJoint::State& s) {
      if (gap > gi) return false;
      const Real u = brng.uniform();
      const std::uint8_t type = u < m.fj_B ? kFjBonded : u < m.fj_B + m.fj_G ? kFjGapped : kFjSlit;
      const Real g0 = type == kFjGapped ? draw_strength(m.fj_gap, brng) : 0.0;
      s = FlatJoint::make_state(p, m.fj_rmul * std::min(ri, rj), Vec3::UnitX(), type, g0, draw_strength(m.fj_ten, brng),
                                draw_strength(m.fj_coh, brng));
      return true;
    });
    auto& set = std::get<InterfaceSet<FlatJoint>>(sys.interfaces);
    // The element frame starts perpendicular to each interface's normal.
    for (std::size_t k = 0; k < set.size(); ++k) {
      const Vec3 d = sys.particles.x[set.links.j[k]] - sys.particles.x[set.links.i[k]];
      set.state[k].t1 = d.normalized().unitOrthogonal();
    }
    if (m.fj_rmul_code == 1) shrink_overlapping_faces(sys);
  }
  return sys.interface_count();
}

namespace {

// The faces of every grain: one per flat joint, a disk (segment in 2D) of radius R_bar centred on
// the contact point, perpendicular to the normal, seen from the grain's centre at distance
// d = R + g_s / 2 within the half-angle atan(R_bar / d).
struct Face {
  std::uint32_t iface;
  Vec3 n;  // outward from the grain
  Real d;
};

std::vector<std::vector<Face>> grain_faces(const System& sys, const InterfaceSet<FlatJoint>& set) {
  std::vector<std::vector<Face>> faces(sys.particles.size());
  const auto& P = sys.particles;
  for (std::size_t k = 0; k < set.size(); ++k) {
    if (set.state[k].flags & kInterfaceDead) continue;
    const std::uint32_t i = set.links.i[k], j = set.links.j[k];
    const Vec3 dv = P.x[j] + sys.interface_shift(k) - P.x[i];
    const Real dist = dv.norm();
    const Vec3 n = dv / dist;
    const Real gap = dist - P.radius[i] - P.radius[j];
    faces[i].push_back({static_cast<std::uint32_t>(k), n, P.radius[i] + 0.5 * gap});
    faces[j].push_back({static_cast<std::uint32_t>(k), -n, P.radius[j] + 0.5 * gap});
  }
  return faces;
}

Real angle_between(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

}  // namespace

std::size_t flat_joint_face_overlaps(const System& sys) {
  const auto* set = std::get_if<InterfaceSet<FlatJoint>>(&sys.interfaces);
  if (!set) return 0;
  const auto faces = grain_faces(sys, *set);
  std::size_t count = 0;
  for (const auto& fs : faces)
    for (std::size_t a = 0; a < fs.size(); ++a)
      for (std::size_t b = a + 1; b < fs.size(); ++b) {
        const Real ba = std::atan(set->state[fs[a].iface].rbar / fs[a].d);
        const Real bb = std::atan(set->state[fs[b].iface].rbar / fs[b].d);
        if (angle_between(fs[a].n, fs[b].n) < ba + bb) ++count;
      }
  return count;
}

void shrink_overlapping_faces(System& sys) {
  auto& set = std::get<InterfaceSet<FlatJoint>>(sys.interfaces);
  const auto faces = grain_faces(sys, set);
  for (int pass = 0; pass < 100; ++pass) {
    bool changed = false;
    for (const auto& fs : faces)
      for (std::size_t a = 0; a < fs.size(); ++a)
        for (std::size_t b = a + 1; b < fs.size(); ++b) {
          Real& ra = set.state[fs[a].iface].rbar;
          Real& rb = set.state[fs[b].iface].rbar;
          const Real theta = angle_between(fs[a].n, fs[b].n);
          auto sum = [&](Real f) { return std::atan(f * ra / fs[a].d) + std::atan(f * rb / fs[b].d); };
          if (sum(1.0) <= theta) continue;
          // Both faces shrink by the factor that makes them meet edge to edge (bisection), less 1e-9.
          Real lo = 0.0, hi = 1.0;
          for (int it = 0; it < 60; ++it) {
            const Real mid = 0.5 * (lo + hi);
            (sum(mid) > theta ? hi : lo) = mid;
          }
          ra *= lo * (1.0 - 1e-9);
          rb *= lo * (1.0 - 1e-9);
          changed = true;
        }
    if (!changed) break;
  }
}

}  // namespace grainlab
