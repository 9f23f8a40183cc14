#pragma once
// Elastic-plastic breakable spring bond of the spring-network model (seed 001, Eq. 1 and 2;
// docs/models/spring_network.md). With eps = r / r_eq - 1, the force on j along r_hat (i -> j) is
//
//   f_B = 0.5 k_b r_eq ([r_eq / r]^2 - 1)     eps <= 0            (repulsive, diverges as r -> 0)
//       = -k_b r_eq eps                       0 < eps <= eps_p     (linear tension)
//       = -k_b r_eq eps_p                     eps_p < eps          (perfectly plastic plateau)
//       = 0, and the bond breaks              r / r_0 - 1 > eps_max
//
// plus the radial drag of Eq. 2, -Gamma (r_hat . dv) r_hat.
//
// Plasticity (only when eps_p < eps_max): once eps reaches eps_p in tension the bond is plastic and
// r_eq tracks the current length, lagging it by eps_p in tension (r_eq = r / (1 + eps_p) while
// stretched beyond) and in compression (r_eq = r / (1 - eps_p) while compressed beyond), never
// below r_0. Both plateaus are Eq. 1 evaluated at eps = +-eps_p, so the force is continuous through
// every transition, including the moment r_eq reaches its floor r_0 (there Eq. 1 with r_eq = r_0
// takes over with the same value: the vertical shift the seed describes is zero in this form).
//
// Breaking: the strain measured from r_0, r / r_0 - 1, first exceeds eps_max. (Relative to r_eq
// the strain can never pass eps_p once plastic; LAMMPS's bpm/spring/plastic also measures breaking
// from the initial length.) Elastic bonds have eps_p = eps_max, so r_eq = r_0 for ever.
#include <algorithm>
#include <cstdint>

#include "core/types.hpp"

namespace grainlab {

enum BondFlags : std::uint8_t {
  kBondBroken = 1u << 0,
  kBondPlastic = 1u << 1,    // eps has reached eps_p in tension (r_eq has moved)
  kBondStretched = 1u << 2,  // r / r_0 - 1 has reached the analysis threshold eps_pd
};

struct SpringBond {
  struct Params {
    Real kb = 1.0;       // k_b, bond stiffness (k)
    Real eps_p = 0.5;    // eps_p, plastic onset strain
    Real eps_max = 0.5;  // eps_max, breaking strain (from r_0)
    Real gamma = 0.1;    // Gamma, radial drag (m / tau)
  };
  struct State {
    Real r0 = 0.0;   // initial length
    Real req = 0.0;  // equilibrium length, >= r0
    std::uint8_t flags = 0;
  };

  // Force of Eq. 1 for a given r_eq (no drag, no state change).
  static Real elastic_force(const Params& p, Real r, Real req) {
    const Real eps = r / req - 1.0;
    if (eps <= 0.0) {
      const Real q = req / r;
      return 0.5 * p.kb * req * (q * q - 1.0);
    }
    return -p.kb * req * std::min(eps, p.eps_p);
  }

  // Plasticity (eps_p < eps_max): r_eq follows r beyond +-eps_p (see the header).
  static void plastic_flow(const Params& p, State& s, Real r) {
    const Real eps = r / s.req - 1.0;
    if (eps > p.eps_p) {
      s.req = r / (1.0 + p.eps_p);
      s.flags |= kBondPlastic;
    } else if ((s.flags & kBondPlastic) && eps < -p.eps_p) {
      s.req = std::max(s.r0, r / (1.0 - p.eps_p));
    }
  }

  // Updates the state for the current length r and returns the force on j along r_hat (positive
  // repulsive), drag included; vn = r_hat . (v_j - v_i). Sets kBondBroken (and returns 0) when the
  // bond breaks. eps_pd: strain from r_0 that marks a bond as plastically stretched (analysis).
  static Real evaluate(const Params& p, State& s, Real r, Real vn, Real eps_pd) {
    const Real e0 = r / s.r0 - 1.0;
    if (e0 > p.eps_max) {
      s.flags |= kBondBroken;
      return 0.0;
    }
    if (e0 >= eps_pd) s.flags |= kBondStretched;
    if (p.eps_p < p.eps_max) plastic_flow(p, s, r);
    return elastic_force(p, r, s.req) - p.gamma * vn;
  }

  // The same law for the bond kernel, with r and 1/r given and no other division: the strain
  // tests become length tests (r / r_0 - 1 > eps_max <=> r > r_0 (1 + eps_max)) and the tension
  // force k_b r_eq eps is k_b (r - r_eq). Agrees with evaluate() to round-off
  // (tests/kernels_test.cpp); the plastic branch keeps its divisions (it moves r_eq).
  static Real evaluate_fast(const Params& p, State& s, Real r, Real inv_r, Real vn, Real eps_pd) {
    if (r > s.r0 * (1.0 + p.eps_max)) {
      s.flags |= kBondBroken;
      return 0.0;
    }
    if (r >= s.r0 * (1.0 + eps_pd)) s.flags |= kBondStretched;
    if (p.eps_p < p.eps_max) plastic_flow(p, s, r);
    // Both branches, then a select: compression and tension alternate from bond to bond, and a
    // mispredicted branch costs more than the few multiplications.
    const Real req = s.req;
    const Real q = req * inv_r;  // r_eq / r
    const Real fc = 0.5 * p.kb * req * (q * q - 1.0);
    const Real ft = -p.kb * std::min(r - req, req * p.eps_p);
    const Real m = static_cast<Real>(r <= req);  // 1 compressed, 0 stretched
    return ft + m * (fc - ft) - p.gamma * vn;
  }

  // Elastic energy of Eq. 1 at length r (the plateau stores 1/2 k_b (r_eq eps_p)^2).
  static Real energy(const Params& p, const State& s, Real r) {
    const Real req = s.req;
    const Real eps = r / req - 1.0;
    if (eps <= 0.0) return 0.5 * p.kb * req * (req * req / r + r - 2.0 * req);
    const Real e = std::min(eps, p.eps_p) * req;
    return 0.5 * p.kb * e * e;
  }
};

}  // namespace grainlab
