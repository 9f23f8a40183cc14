#pragma once
// What every bonded-interface law sees (the contact-bond, parallel-bond and soft-bond laws of the
// bonded rock materials; docs/models/bonded_materials.md), and the pieces they share.
//
// An interface is a persistent contact between two grains i and j: it is installed at material
// finalization, lives in the system's interface store (not in the Verlet list), acts whether the
// grains overlap or not, and is removed ("dead") once it is unbonded and its surfaces have
// separated past the reference gap; a contact that forms later uses the pair law (the linear
// material group).
//
// Sign convention, as for pair laws (physics/pair_law.hpp): n is the unit normal from i to j,
// velocities are of j relative to i, and a law returns the force and the moment on j; i receives
// their negatives, and each grain also the moment of the force about its centre (the force acts
// at the contact point, midway across the gap or overlap).
//
// A law is a struct with
//   kName                        name used in outputs ("contact_bond", ...)
//   Params, State                per material; per interface (strengths drawn at installation)
//   stiffness(p, s, r_i, r_j, d) {kn, ks, kr} for the time-step estimate
//   evaluate(p, s, geom)         -> InterfaceResult, updating s
//   energy(p, s, r_i, r_j, d)    stored elastic energy
//   bonded(s)                    whether the bond is intact
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/types.hpp"
#include "physics/contact_linear.hpp"

namespace grainlab {

struct InterfaceGeom {
  Vec3 n;        // unit normal i -> j
  Real gap;      // surface gap g_s = distance - (R_i + R_j); negative while overlapping (m)
  Vec3 v_rel;    // velocity of j relative to i at the contact point (m/s)
  Vec3 w_rel;    // angular velocity of j minus that of i (rad/s)
  Real r_i, r_j; // radii (m)
  Real dt;       // increment time step (s); 0 at the first evaluation
  int dim;
  Real spin_n = 0.0;  // mean spin of the two grains about n (rad/s): turns an interface's in-plane frame
};

struct InterfaceResult {
  Vec3 force = Vec3::Zero();   // on j (N)
  Vec3 moment = Vec3::Zero();  // couple on j (N m), besides the moment of the force
  Real fn = 0.0;               // normal force, compression positive (N)
  std::uint8_t broke = 0;      // kInterfaceBrokeTension or kInterfaceBrokeShear when the bond broke now
  bool sliding = false;
};

struct InterfaceStiffness {
  Real kn = 0.0, ks = 0.0;  // translational (N/m)
  Real kr = 0.0;            // rotational (N m / rad)
};

enum InterfaceFlags : std::uint8_t {
  kInterfaceBonded = 1u << 0,
  kInterfaceBrokeTension = 1u << 1,  // the bond broke in tension
  kInterfaceBrokeShear = 1u << 2,    // the bond broke in shear
  kInterfaceDead = 1u << 3,          // unbonded and separated: removed, the pair law takes over
  kInterfaceSoftening = 1u << 4,     // soft bond past its tensile strength
};

// Cross-section of a bond of radius rb: area A, moment of inertia I (bending) and polar moment J
// (twisting). 3D: a disk; 2D: a rectangle of width 2 rb and unit thickness (J = 0: no twisting).
struct BondSection {
  Real radius = 0.0, area = 0.0, inertia = 0.0, polar = 0.0;
  BondSection() = default;
  BondSection(Real rb, int dim) : radius(rb) {
    if (dim == 3) {
      area = kPi * rb * rb;
      inertia = 0.25 * kPi * rb * rb * rb * rb;
      polar = 0.5 * kPi * rb * rb * rb * rb;
    } else {
      area = 2.0 * rb;
      inertia = 2.0 * rb * rb * rb / 3.0;
      polar = 0.0;
    }
  }
};

// Keeps a vector stored in the contact plane in the current plane: removes its normal component
// and restores its magnitude (the rotation of the contact plane is small in one step).
inline void rotate_into_plane(Vec3& v, const Vec3& n) {
  const Real old2 = v.squaredNorm();
  if (old2 <= 0.0) return;
  v -= v.dot(n) * n;
  const Real now2 = v.squaredNorm();
  if (now2 > 0.0) v *= std::sqrt(old2 / now2);
}

// Whether an unbonded interface with reference gap g_r is gone at surface gap g_s: its surfaces
// have separated past the reference gap and the grains no longer overlap. (An interface
// installed with an overlap keeps its pair until the grains are apart; handing the pair to the
// pair law earlier would release the installation overlap as a force.)
inline bool separated(Real gap, Real gr) { return gap > std::max<Real>(gr, 0.0); }

// Caps the magnitude of v at limit (>= 0); returns whether it was capped.
inline bool cap_norm(Vec3& v, Real limit) {
  const Real v2 = v.squaredNorm();
  if (v2 <= limit * limit) return false;
  v *= v2 > 0.0 ? limit / std::sqrt(v2) : 0.0;
  return true;
}

// The linear part of an interface: the linear model (physics/contact_linear.hpp) between
// notional surfaces at the reference gap g_r. It is active while g_s < g_r, with normal force
// kn (g_r - g_s) and an incremental shear force capped by mu Fn; `tension` lets the normal force
// go negative and suppresses slip (a contact bond while bonded).
struct LinearPart {
  Real gr = 0.0;                // reference gap g_r (m)
  Vec3 fs = Vec3::Zero();       // shear force on j (N)

  // Returns the normal force (compression positive); updates fs; sets `sliding`.
  Real update(const Stiffness& k, Real fric, const InterfaceGeom& g, bool tension, bool& sliding) {
    sliding = false;
    if (!tension && g.gap >= gr) {
      fs.setZero();
      return 0.0;
    }
    const Vec3 vs = g.v_rel - g.v_rel.dot(g.n) * g.n;
    rotate_into_plane(fs, g.n);
    fs -= k.ks * g.dt * vs;
    const Real fn = k.kn * (gr - g.gap);
    if (!tension) sliding = cap_norm(fs, fric * fn);
    return fn;
  }
  Real energy(const Stiffness& k, Real gap, bool tension) const {
    Real e = 0.0;
    if ((tension || gap < gr) && k.kn > 0) e += 0.5 * k.kn * (gr - gap) * (gr - gap);
    if (k.ks > 0) e += 0.5 * fs.squaredNorm() / k.ks;
    return e;
  }
};

// The linear group of a bonded material (E*, kappa*, mu): stiffnesses as the linear model.
struct LinearGroup {
  Real emod = 0.0;  // E* (Pa)
  Real krat = 1.0;  // kappa*
  Real fric = 0.0;  // mu
  Stiffness stiffness(Real r_i, Real r_j, int dim) const {
    return LinearContact::stiffness(LinearContact::Params{emod, krat, fric, 0.0, 0.0}, r_i, r_j, dim);
  }
};

// Splits a relative rotation increment into twisting (about n, a scalar) and bending (in the
// contact plane). In 2D the rotation is about z and n lies in the xy-plane: all bending.
inline void split_rotation(const Vec3& dtheta, const Vec3& n, Real& twist, Vec3& bend) {
  twist = dtheta.dot(n);
  bend = dtheta - twist * n;
}

// The incremental update of a bond's springs over a cross-section (parallel and soft bonds):
// normal force fn (tension positive), shear force fs, twisting moment mt about n and bending
// moment mb on j, from the step's relative motion, with kn, ks in stress/length.
inline void increment_bond(Real& fn, Vec3& fs, Real& mt, Vec3& mb, Real kn, Real ks, const BondSection& b,
                           const InterfaceGeom& g) {
  const Vec3 vs = g.v_rel - g.v_rel.dot(g.n) * g.n;
  Real dtwist;
  Vec3 dbend;
  split_rotation(g.w_rel * g.dt, g.n, dtwist, dbend);
  rotate_into_plane(fs, g.n);
  rotate_into_plane(mb, g.n);
  fn += kn * b.area * g.v_rel.dot(g.n) * g.dt;
  fs -= ks * b.area * g.dt * vs;
  mt -= ks * b.polar * dtwist;
  mb -= kn * b.inertia * dbend;
}

}  // namespace grainlab
