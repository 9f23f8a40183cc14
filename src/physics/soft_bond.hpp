#pragma once
// The soft-bond law (seed 000, Table 5: sbm_*; docs/models/bonded_materials.md).
//
// One set of springs, distributed over a cross-section of radius R = lambda min(R_i, R_j) (a disk
// in 3D, a rectangle of unit thickness in 2D), with kn = E* / (R_i + R_j) (stress/length) and
// ks = kn / kappa*, used both bonded and unbonded.
//
// Bonded (incremental from zero at installation; tension positive):
//   dFn = kn A dDelta_n,  dFs = -ks A dDelta_s,  dMt = -ks J dTheta_t,  dMb = -kn I dTheta_b
//   sigma_e = Fn / A + beta |Mb| R / I, the elastic peripheral stress, and kappa its largest value
//   so far. Below the tensile strength sigma_c the bond is elastic. Beyond it the bond softens:
//   the peripheral stress it can carry falls linearly with kappa,
//     sigma_s = sigma_c (1 - (kappa / sigma_c - 1) / zeta),
//   i.e. with slope -kn / zeta against the peripheral elongation, and the tensile normal force and
//   the bending moment are the elastic ones scaled by sigma_s / kappa (unloading is secant). The
//   bond breaks in tension when sigma_s <= gamma sigma_c: zeta = 0 or gamma = 1 is a brittle
//   break at sigma_c (no softening), gamma = 0 softens all the way to zero stress. It breaks in
//   shear when |Fs| / A + beta |Mt| R / J >= c - (Fn / A) tan(phi), Fn the carried normal force.
// Unbonded (after a break): compression only, Fn = kn A (g_r - g_s) while g_s < g_r, and the
//   shear force, bending and twisting moments capped by friction:
//     |Fs| <= mu Fn,  |Mb| <= lambda_b mu R Fn,  |Mt| <= lambda_t mu R Fn.
// At the break the bond's shear force and moments are cleared and the contact continues from the
// current gap as reference (so the break itself does not load the grains).
#include <algorithm>
#include <cmath>

#include "physics/interface_law.hpp"

namespace grainlab {

struct SoftBond {
  static constexpr const char* kName = "soft_bond";

  struct Params {
    Real rmul = 1.0;    // lambda, sbm_rmul
    Real emod = 0.0;    // E*, sbm_emod (Pa)
    Real krat = 1.0;    // kappa*, sbm_krat
    Real mcf = 0.0;     // beta, sbm_mcf
    Real tan_fa = 0.0;  // tan(phi), sbm_fa
    Real soft = 0.0;    // zeta, sbm_soft
    Real cut = 0.0;     // gamma, sbm_cut
    Real fric = 0.0;    // mu, sbm_fric (unbonded)
    Real bmul = 0.0;    // lambda_b, sbm_bmul (unbonded)
    Real tmul = 0.0;    // lambda_t, sbm_tmul (unbonded)
  };
  struct State {
    Real fn = 0.0;           // elastic normal force, tension positive (bonded); compression positive (unbonded) (N)
    Vec3 fs = Vec3::Zero();  // shear force on j (N)
    Real mt = 0.0;           // twisting moment on j (N m)
    Vec3 mb = Vec3::Zero();  // elastic bending moment on j (N m)
    Real kappa = 0.0;        // largest elastic peripheral stress reached (Pa)
    Real gr = 0.0;           // reference gap of the unbonded contact (m)
    Real ten = 0.0;          // sigma_c (Pa)
    Real coh = 0.0;          // c (Pa)
    std::uint8_t flags = 0;
  };

  static bool bonded(const State& s) { return s.flags & kInterfaceBonded; }
  static BondSection section(const Params& p, Real r_i, Real r_j, int dim) {
    return BondSection(p.rmul * std::min(r_i, r_j), dim);
  }
  static void springs(const Params& p, Real r_i, Real r_j, Real& kn, Real& ks) {
    kn = p.emod / (r_i + r_j);
    ks = p.krat > 0 ? kn / p.krat : 0.0;
  }

  static InterfaceStiffness stiffness(const Params& p, const State&, Real r_i, Real r_j, int dim) {
    const BondSection b = section(p, r_i, r_j, dim);
    Real kn, ks;
    springs(p, r_i, r_j, kn, ks);
    return {kn * b.area, ks * b.area, kn * b.inertia + ks * b.polar};
  }

  // Fraction of the elastic tension and bending the bond carries (1 below the strength).
  static Real carried_fraction(const Params& p, const State& s) {
    if (s.kappa <= s.ten || s.kappa <= 0.0) return 1.0;
    return std::max<Real>(0.0, softened_strength(p, s)) / s.kappa;
  }
  static Real softened_strength(const Params& p, const State& s) {
    if (p.soft <= 0.0) return s.kappa <= s.ten ? s.ten : 0.0;
    return s.ten * (1.0 - (s.kappa / s.ten - 1.0) / p.soft);
  }

  static InterfaceResult evaluate(const Params& p, State& s, const InterfaceGeom& g) {
    InterfaceResult res;
    const BondSection b = section(p, g.r_i, g.r_j, g.dim);
    Real kn, ks;
    springs(p, g.r_i, g.r_j, kn, ks);
    if (bonded(s)) {
      increment_bond(s.fn, s.fs, s.mt, s.mb, kn, ks, b, g);
      const Real sigma_e = s.fn / b.area + p.mcf * s.mb.norm() * b.radius / b.inertia;
      s.kappa = std::max(s.kappa, sigma_e);
      std::uint8_t broke = 0;
      if (s.kappa > s.ten) {
        s.flags |= kInterfaceSoftening;
        if (softened_strength(p, s) <= p.cut * s.ten) broke = kInterfaceBrokeTension;
      }
      const Real frac = carried_fraction(p, s);
      const Real fn = s.fn > 0.0 ? frac * s.fn : s.fn;  // tension positive
      const Vec3 mb = frac * s.mb;
      if (!broke) {
        const Real tau = s.fs.norm() / b.area + (b.polar > 0 ? p.mcf * std::abs(s.mt) * b.radius / b.polar : 0.0);
        if (tau >= s.coh - (fn / b.area) * p.tan_fa) broke = kInterfaceBrokeShear;
      }
      if (!broke) {
        res.force = -fn * g.n + s.fs;
        res.moment = s.mt * g.n + mb;
        res.fn = -fn;
        return res;
      }
      s.flags = static_cast<std::uint8_t>((s.flags & ~(kInterfaceBonded | kInterfaceSoftening)) | broke);
      res.broke = broke;
      s.fn = 0.0;
      s.fs.setZero();
      s.mt = 0.0;
      s.mb.setZero();
      s.gr = g.gap;
    }

    // Unbonded: compression-only springs with friction-capped shear, bending and twisting.
    if (g.gap >= s.gr) {  // open: nothing carried
      s.fn = 0.0;
      s.fs.setZero();
      s.mt = 0.0;
      s.mb.setZero();
      if (separated(g.gap, s.gr)) s.flags |= kInterfaceDead;
      return res;
    }
    Real fn_unused = 0.0;
    increment_bond(fn_unused, s.fs, s.mt, s.mb, kn, ks, b, g);
    s.fn = kn * b.area * (s.gr - g.gap);  // absolute: compression positive
    const Real limit = p.fric * s.fn;
    res.sliding = cap_norm(s.fs, limit);
    cap_norm(s.mb, p.bmul * limit * b.radius);
    const Real tlim = p.tmul * limit * b.radius;
    s.mt = std::clamp(s.mt, -tlim, tlim);
    res.force = s.fn * g.n + s.fs;
    res.moment = s.mt * g.n + s.mb;
    res.fn = s.fn;
    return res;
  }

  static Real energy(const Params& p, const State& s, Real r_i, Real r_j, Real, int dim) {
    const BondSection b = section(p, r_i, r_j, dim);
    Real kn, ks;
    springs(p, r_i, r_j, kn, ks);
    const Real frac = bonded(s) ? carried_fraction(p, s) : 1.0;
    Real e = 0.5 * frac * (s.fn * s.fn / (kn * b.area) + s.mb.squaredNorm() / (kn * b.inertia));
    if (ks > 0) e += 0.5 * s.fs.squaredNorm() / (ks * b.area);
    if (ks > 0 && b.polar > 0) e += 0.5 * s.mt * s.mt / (ks * b.polar);
    return e;
  }
};

}  // namespace grainlab
