#pragma once
// FIRE (Bitzek et al., PRL 97, 170201, 2006): relaxation to static equilibrium by damped
// dynamics that mixes the velocity towards the force and restarts when the power turns
// negative. Constants: N_min 5, f_inc 1.1, f_dec 0.5, alpha_0 0.1, f_alpha 0.99. A step after
// which `valid()` is false (an inverted element) is undone and the step halved. Used by the
// deformable grains (docs/models/deformable_grain.md).
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct FireResult {
  int iterations = 0;
  Real max_force = 0;  // largest nodal force at the end
  bool converged = false;
};

// forces(): recomputes f from x. Converged when the largest |f| is below tol.
template <class Forces, class Valid>
FireResult fire_relax(std::vector<Vec3>& x, std::vector<Vec3>& v, std::vector<Vec3>& f, const std::vector<Real>& mass, Real dt_max,
                      Real tol, int max_iterations, Forces&& forces, Valid&& valid) {
  const std::size_t n = x.size();
  Real dt = 0.25 * dt_max, alpha = 0.1;
  int since_negative = 0;
  FireResult res;
  std::vector<Vec3> x_prev(n);
  for (auto& vi : v) vi.setZero();
  forces();
  auto restart = [&]() {
    for (auto& vi : v) vi.setZero();
    dt *= 0.5;
    alpha = 0.1;
    since_negative = 0;
  };
  for (res.iterations = 0; res.iterations < max_iterations; ++res.iterations) {
    Real fmax = 0, power = 0, vnorm2 = 0, fnorm2 = 0;
    for (std::size_t i = 0; i < n; ++i) {
      fmax = std::max(fmax, f[i].norm());
      power += f[i].dot(v[i]);
      vnorm2 += v[i].squaredNorm();
      fnorm2 += f[i].squaredNorm();
    }
    res.max_force = fmax;
    if (fmax < tol) {
      res.converged = true;
      break;
    }
    if (power > 0) {
      const Real s = fnorm2 > 0 ? std::sqrt(vnorm2 / fnorm2) : 0.0;
      for (std::size_t i = 0; i < n; ++i) v[i] = (1 - alpha) * v[i] + alpha * s * f[i];
      if (++since_negative > 5) {
        dt = std::min(1.1 * dt, dt_max);
        alpha *= 0.99;
      }
    } else {
      restart();
    }
    // Semi-implicit Euler.
    x_prev = x;
    for (std::size_t i = 0; i < n; ++i) {
      v[i] += dt * f[i] / mass[i];
      x[i] += dt * v[i];
    }
    if (!valid()) {
      x = x_prev;
      restart();
    }
    forces();
  }
  return res;
}

}  // namespace grainlab
