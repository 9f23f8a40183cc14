#include "analysis/microstructure.hpp"

#include "genesis/material.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace grainlab {

MicroStructure measure_microstructure(const System& sys, const Region& region, Real vessel_min_dimension,
                                      Real vessel_volume, int gsd_bins) {
  MicroStructure ms;
  const auto& P = sys.particles;
  const int dim = sys.dim;
  ms.grains = P.size();
  if (ms.grains == 0) return ms;

  // Grain sizes: mean by number, median by volume (the GSD's D50).
  std::vector<std::pair<Real, Real>> dv;  // diameter, volume
  Real sum_d = 0.0, vol = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    const Real v = grain_volume(P.radius[i], dim);
    dv.push_back({2.0 * P.radius[i], v});
    sum_d += 2.0 * P.radius[i];
    vol += v;
  }
  std::sort(dv.begin(), dv.end());
  ms.d_avg = sum_d / static_cast<Real>(ms.grains);
  Real acc = 0.0;
  for (const auto& [d, v] : dv) {
    acc += v;
    if (acc >= 0.5 * vol) {
      ms.d_50 = d;
      break;
    }
  }
  ms.phi_v_avg = vessel_min_dimension / ms.d_avg;
  ms.phi_v_50 = vessel_min_dimension / ms.d_50;
  const Real dmin = dv.front().first, dmax = dv.back().first;
  acc = 0.0;
  std::size_t k = 0;
  for (int b = 1; b <= gsd_bins; ++b) {
    const Real edge = dmin + (dmax - dmin) * b / gsd_bins;
    while (k < dv.size() && (dv[k].first <= edge || b == gsd_bins)) acc += dv[k++].second;
    ms.gsd.push_back({edge, 100.0 * acc / vol});
  }

  const std::vector<std::uint32_t> contacts = sys.contacts_per_particle();
  ms.porosity = measure_region(region, sys, contacts).porosity;
  ms.wall_porosity = vessel_volume > 0 ? 1.0 - vol / vessel_volume : 0.0;

  // Geometric overlaps of every grain pair in the neighbour list.
  const PairList& L = sys.pair_list();
  Real omax = 0.0, omin = std::numeric_limits<Real>::infinity(), osum = 0.0;
  for (std::uint32_t i = 0; i < L.particles(); ++i)
    for (std::uint32_t p = L.start[i]; p < L.start[i + 1]; ++p) {
      const std::uint32_t j = L.j[p];
      const Real ov = P.radius[i] + P.radius[j] - (P.x[j] + sys.pair_shift(p) - P.x[i]).norm();
      if (ov <= 0) continue;
      const Real ratio = ov / std::min(P.radius[i], P.radius[j]);
      omax = std::max(omax, ratio);
      omin = std::min(omin, ratio);
      osum += ratio;
      ++ms.overlapping_pairs;
    }
  if (ms.overlapping_pairs) {
    ms.overlap_max = omax;
    ms.overlap_min = omin;
    ms.overlap_avg = osum / static_cast<Real>(ms.overlapping_pairs);
  }

  const ContactStats cs = sys.contact_stats();
  ms.linear_grain_grain = cs.particle_contacts;
  ms.linear_grain_wall = cs.wall_contacts;
  ms.linear_contacts = cs.particle_contacts + cs.wall_contacts;

  std::size_t bonds = 0;
  std::visit(
      [&](const auto& set) {
        using S = std::decay_t<decltype(set)>;
        if constexpr (!std::is_same_v<S, std::monostate>) {
          using Law = typename S::LawType;
          ms.interfaces = set.size();
          for (const auto& s : set.state)
            if (Law::bonded(s)) ++bonds;
          if constexpr (std::is_same_v<Law, ContactBond>) ms.contact_bonds = bonds;
          if constexpr (std::is_same_v<Law, ParallelBond>) ms.parallel_bonds = bonds;
          if constexpr (std::is_same_v<Law, SoftBond>) ms.soft_bonds = bonds;
          if constexpr (std::is_same_v<Law, FlatJoint>) {
            ms.flat_joint_rbar_min = std::numeric_limits<Real>::infinity();
            for (const auto& st : set.state) {
              if (st.flags & kInterfaceDead) continue;
              ++ms.flat_joint_contacts;
              ++ms.flat_joint_types[std::min<int>(st.type, 2)];
              ms.flat_joint_elements += st.el.size();
              for (const auto& e : st.el) ms.flat_joint_bonds += (e.flags & kInterfaceBonded) ? 1 : 0;
              ms.flat_joint_rbar_min = std::min(ms.flat_joint_rbar_min, st.rbar);
              ms.flat_joint_rbar_max = std::max(ms.flat_joint_rbar_max, st.rbar);
            }
            if (!ms.flat_joint_contacts) ms.flat_joint_rbar_min = 0.0;
            ms.flat_joint_face_overlaps = flat_joint_face_overlaps(sys);
          }
        }
      },
      sys.interfaces);
  ms.bond_coordination_number = 2.0 * static_cast<Real>(bonds) / static_cast<Real>(ms.grains);
  return ms;
}

}  // namespace grainlab
