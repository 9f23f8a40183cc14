#pragma once
// The linear contact-bond law (seed 000, Table 3: cbm_*; docs/models/bonded_materials.md).
//
// The linear model (cbm_emod, cbm_krat, cbm_fric) with a bond at the contact point: a pair of
// springs of vanishing size that carries a tensile and a shear force.
//   bonded:    Fn = kn (g_r - g_s), tension allowed;  Fs incremental, no slip
//              breaks in tension when -Fn >= F_t, else in shear when |Fs| >= F_s
//              (F_t = T_sigma A, F_s = S_sigma A, A = pi R_min^2 in 3D, 2 R_min t in 2D, t = 1:
//              the area the linear model's deformability uses)
//   unbonded:  the linear model between the reference surfaces (compression only, slip at mu Fn);
//              a tensile break also clears the shear force
// The reference gap g_r is the surface gap at installation, so a new bond carries no force.
#include <algorithm>

#include "physics/interface_law.hpp"

namespace grainlab {

struct ContactBond {
  static constexpr const char* kName = "contact_bond";

  struct Params {
    LinearGroup linear;  // cbm_emod, cbm_krat, cbm_fric
  };
  struct State {
    LinearPart lin;
    Real tens_force = 0.0;   // F_t (N)
    Real shear_force = 0.0;  // F_s (N)
    std::uint8_t flags = 0;
  };

  static Real area(Real r_i, Real r_j, int dim) {
    const Real r = std::min(r_i, r_j);
    return dim == 3 ? kPi * r * r : 2.0 * r;
  }
  static bool bonded(const State& s) { return s.flags & kInterfaceBonded; }

  static InterfaceStiffness stiffness(const Params& p, const State&, Real r_i, Real r_j, int dim) {
    const Stiffness k = p.linear.stiffness(r_i, r_j, dim);
    return {k.kn, k.ks, 0.0};
  }

  static InterfaceResult evaluate(const Params& p, State& s, const InterfaceGeom& g) {
    InterfaceResult res;
    const Stiffness k = p.linear.stiffness(g.r_i, g.r_j, g.dim);
    const bool bond = bonded(s);
    const Real fn = s.lin.update(k, p.linear.fric, g, bond, res.sliding);
    if (bond) {
      if (-fn >= s.tens_force) {
        s.flags = static_cast<std::uint8_t>((s.flags & ~kInterfaceBonded) | kInterfaceBrokeTension);
        res.broke = kInterfaceBrokeTension;
        s.lin.fs.setZero();
      } else if (s.lin.fs.norm() >= s.shear_force) {
        s.flags = static_cast<std::uint8_t>((s.flags & ~kInterfaceBonded) | kInterfaceBrokeShear);
        res.broke = kInterfaceBrokeShear;
        res.sliding = cap_norm(s.lin.fs, p.linear.fric * std::max<Real>(fn, 0.0));
      }
    }
    const Real fn_now = bonded(s) ? fn : std::max<Real>(fn, 0.0);
    if (!bonded(s) && separated(g.gap, s.lin.gr)) s.flags |= kInterfaceDead;
    res.force = fn_now * g.n + s.lin.fs;
    res.fn = fn_now;
    return res;
  }

  static Real energy(const Params& p, const State& s, Real r_i, Real r_j, Real gap, int dim) {
    return s.lin.energy(p.linear.stiffness(r_i, r_j, dim), gap, bonded(s));
  }
};

}  // namespace grainlab
