#pragma once
// The linear parallel-bond law (seed 000, Table 4: pbm_*; docs/models/bonded_materials.md).
//
// The linear model (pbm_emod, pbm_krat, pbm_fric; compression only, slip at mu Fn) in parallel
// with a bond of finite size: a disk (3D) or a rectangle of unit thickness (2D) of radius
// R_bar = lambda_bar min(R_i, R_j), whose springs carry a normal force, a shear force, a twisting
// moment and a bending moment, updated incrementally from zero at installation:
//   kn_bar = E_bar* / (R_i + R_j)  (stress/length),  ks_bar = kn_bar / kappa_bar*
//   dFn  =  kn_bar A dDelta_n    (tension positive; dDelta_n > 0 opens the gap)
//   dFs  = -ks_bar A dDelta_s    dMt = -ks_bar J dTheta_t    dMb = -kn_bar I dTheta_b
// Largest stresses on the bond periphery, with the moment-contribution factor beta_bar:
//   sigma_bar = Fn / A + beta_bar |Mb| R_bar / I
//   tau_bar   = |Fs| / A + beta_bar |Mt| R_bar / J     (2D: |Fs| / A)
// The bond breaks in tension when sigma_bar >= sigma_c; otherwise in shear when
// tau_bar >= c - (Fn / A) tan(phi). Then its force and moments vanish and the linear part remains.
#include <algorithm>
#include <cmath>

#include "physics/interface_law.hpp"

namespace grainlab {

struct ParallelBond {
  static constexpr const char* kName = "parallel_bond";

  struct Params {
    LinearGroup linear;   // pbm_emod, pbm_krat, pbm_fric
    Real rmul = 1.0;      // lambda_bar, pbm_rmul
    Real bemod = 0.0;     // E_bar*, pbm_bemod (Pa)
    Real bkrat = 1.0;     // kappa_bar*, pbm_bkrat
    Real mcf = 0.0;       // beta_bar, pbm_mcf
    Real tan_fa = 0.0;    // tan(phi_bar), pbm_fa
  };
  struct State {
    LinearPart lin;
    Real fn = 0.0;                 // bond normal force, tension positive (N)
    Vec3 fs = Vec3::Zero();        // bond shear force on j (N)
    Real mt = 0.0;                 // bond twisting moment on j, about n (N m)
    Vec3 mb = Vec3::Zero();        // bond bending moment on j (N m)
    Real ten = 0.0;                // sigma_c, tensile strength (Pa)
    Real coh = 0.0;                // c, cohesion (Pa)
    std::uint8_t flags = 0;
  };

  static bool bonded(const State& s) { return s.flags & kInterfaceBonded; }
  static BondSection section(const Params& p, Real r_i, Real r_j, int dim) {
    return BondSection(p.rmul * std::min(r_i, r_j), dim);
  }
  // Bond normal and shear stiffness (stress/length).
  static void bond_stiffness(const Params& p, Real r_i, Real r_j, Real& kn, Real& ks) {
    kn = p.bemod / (r_i + r_j);
    ks = p.bkrat > 0 ? kn / p.bkrat : 0.0;
  }

  static InterfaceStiffness stiffness(const Params& p, const State& s, Real r_i, Real r_j, int dim) {
    const Stiffness k = p.linear.stiffness(r_i, r_j, dim);
    InterfaceStiffness out{k.kn, k.ks, 0.0};
    if (bonded(s)) {
      const BondSection b = section(p, r_i, r_j, dim);
      Real kn, ks;
      bond_stiffness(p, r_i, r_j, kn, ks);
      out.kn += kn * b.area;
      out.ks += ks * b.area;
      out.kr = kn * b.inertia + ks * b.polar;
    }
    return out;
  }

  // Peripheral stresses of the bond as it is.
  static void stresses(const Params& p, const State& s, const BondSection& b, Real& sigma, Real& tau) {
    sigma = s.fn / b.area + p.mcf * s.mb.norm() * b.radius / b.inertia;
    tau = s.fs.norm() / b.area + (b.polar > 0 ? p.mcf * std::abs(s.mt) * b.radius / b.polar : 0.0);
  }

  static InterfaceResult evaluate(const Params& p, State& s, const InterfaceGeom& g) {
    InterfaceResult res;
    const Stiffness k = p.linear.stiffness(g.r_i, g.r_j, g.dim);
    const Real fn_lin = s.lin.update(k, p.linear.fric, g, false, res.sliding);
    res.force = fn_lin * g.n + s.lin.fs;
    res.fn = fn_lin;
    if (bonded(s)) {
      const BondSection b = section(p, g.r_i, g.r_j, g.dim);
      Real kn, ks;
      bond_stiffness(p, g.r_i, g.r_j, kn, ks);
      increment_bond(s.fn, s.fs, s.mt, s.mb, kn, ks, b, g);
      Real sigma, tau;
      stresses(p, s, b, sigma, tau);
      std::uint8_t broke = 0;
      if (sigma >= s.ten) broke = kInterfaceBrokeTension;
      else if (tau >= s.coh - (s.fn / b.area) * p.tan_fa) broke = kInterfaceBrokeShear;
      if (broke) {
        s.flags = static_cast<std::uint8_t>((s.flags & ~kInterfaceBonded) | broke);
        res.broke = broke;
        s.fn = 0.0;
        s.fs.setZero();
        s.mt = 0.0;
        s.mb.setZero();
      } else {
        res.force += -s.fn * g.n + s.fs;
        res.moment = s.mt * g.n + s.mb;
        res.fn -= s.fn;
      }
    }
    if (!bonded(s) && separated(g.gap, s.lin.gr)) s.flags |= kInterfaceDead;
    return res;
  }

  static Real energy(const Params& p, const State& s, Real r_i, Real r_j, Real gap, int dim) {
    Real e = s.lin.energy(p.linear.stiffness(r_i, r_j, dim), gap, false);
    if (bonded(s)) {
      const BondSection b = section(p, r_i, r_j, dim);
      Real kn, ks;
      bond_stiffness(p, r_i, r_j, kn, ks);
      e += 0.5 * s.fn * s.fn / (kn * b.area) + 0.5 * s.mb.squaredNorm() / (kn * b.inertia);
      if (ks > 0) e += 0.5 * s.fs.squaredNorm() / (ks * b.area);
      if (ks > 0 && b.polar > 0) e += 0.5 * s.mt * s.mt / (ks * b.polar);
    }
    return e;
  }
};

}  // namespace grainlab
