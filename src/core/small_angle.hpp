#pragma once
// Turns by the small angles of one time step. A flat joint's frame turns by spin dt, a particle's
// orientation by |w| dt / 2, typically 1e-9 to 1e-4 rad.
#include <cmath>

#include "core/types.hpp"

namespace grainlab {

// cos a and sin a / a from a^2, for |a| < 1e-3: the series to a^4 (truncated at a^6 / 720 <
// 1.4e-21, far below the rounding of 1), as exact as the library's functions and several times
// cheaper.
inline Real cos_small(Real a2) { return 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0)); }
inline Real sinc_small(Real a2) { return 1.0 - a2 * ((1.0 / 6.0) - a2 * (1.0 / 120.0)); }

// cos a and sin a: the series below 1e-3 rad (BM_FlatJointEvaluate 7-9% faster than the library's
// functions), those above.
inline void small_sincos(Real a, Real& c, Real& s) {
  if (std::abs(a) < 1e-3) {
    const Real a2 = a * a;
    c = cos_small(a2);
    s = a * sinc_small(a2);
    return;
  }
  c = std::cos(a);
  s = std::sin(a);
}

// Orientation q turned by the angular velocity w (world frame, |w|^2 = w2 > 0) over dt: the unit
// quaternion (cos h, sin h w / |w|), h = |w| dt / 2, applied before q. Below h = 1e-3 its two
// terms are the series in h^2 = w2 dt^2 / 4, c = cos h and k = sin h / |w| = (dt / 2)(1 - h^2 / 6
// + h^4 / 120), so the turn needs no square root and no division. The product is brought back to
// unit length by one Newton step of 1 / sqrt(|r|^2), r (3 - |r|^2) / 2, exact to O((|r|^2 - 1)^2),
// while |r|^2 is within 1e-6 of 1 (always, for a unit q); otherwise it is divided by its norm.
inline Quat turned(const Quat& q, const Vec3& w, Real w2, Real dt) {
  const Real h2 = 0.25 * (dt * dt) * w2;
  Real c, k;
  if (h2 < 1e-6) {
    c = cos_small(h2);
    k = (0.5 * dt) * sinc_small(h2);
  } else {
    const Real wn = std::sqrt(w2), h = 0.5 * wn * dt;
    c = std::cos(h);
    k = std::sin(h) / wn;
  }
  Quat r = Quat(c, k * w.x(), k * w.y(), k * w.z()) * q;
  const Real n2 = r.squaredNorm();
  if (std::abs(n2 - 1.0) < 1e-6)
    r.coeffs() *= 1.5 - 0.5 * n2;
  else
    r.normalize();
  return r;
}

}  // namespace grainlab
