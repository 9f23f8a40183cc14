#include "analysis/compaction.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "analysis/fit.hpp"

namespace grainlab {

std::vector<Real> pchip(const std::vector<Real>& x, const std::vector<Real>& y, const std::vector<Real>& xq) {
  const std::size_t n = x.size();
  std::vector<Real> out(xq.size(), std::numeric_limits<Real>::quiet_NaN());
  if (n == 0 || y.size() != n) return out;
  if (n == 1) {
    std::fill(out.begin(), out.end(), y[0]);
    return out;
  }
  std::vector<Real> h(n - 1), del(n - 1), d(n, 0.0);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    h[k] = x[k + 1] - x[k];
    del[k] = (y[k + 1] - y[k]) / h[k];
  }
  if (n == 2) {
    d[0] = d[1] = del[0];
  } else {
    // Interior: weighted harmonic mean where the secants agree in sign, else 0 (a local extremum).
    for (std::size_t k = 1; k + 1 < n; ++k) {
      if (del[k - 1] * del[k] <= 0) continue;
      const Real w1 = 2 * h[k] + h[k - 1], w2 = h[k] + 2 * h[k - 1];
      d[k] = (w1 + w2) / (w1 / del[k - 1] + w2 / del[k]);
    }
    // Ends: the shape-preserving three-point formula.
    auto end = [](Real h0, Real h1, Real d0, Real d1) {
      Real s = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
      if (s * d0 <= 0) s = 0;
      else if (d0 * d1 <= 0 && std::abs(s) > std::abs(3 * d0)) s = 3 * d0;
      return s;
    };
    d[0] = end(h[0], h[1], del[0], del[1]);
    d[n - 1] = end(h[n - 2], h[n - 3], del[n - 2], del[n - 3]);
  }
  for (std::size_t q = 0; q < xq.size(); ++q) {
    const Real t = xq[q];
    if (!(t > x[0])) {
      out[q] = y[0];
      continue;
    }
    if (!(t < x[n - 1])) {
      out[q] = y[n - 1];
      continue;
    }
    const std::size_t k = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), t) - x.begin()) - 1;
    const Real s = (t - x[k]) / h[k], s2 = s * s, s3 = s2 * s;
    out[q] = (2 * s3 - 3 * s2 + 1) * y[k] + (s3 - 2 * s2 + s) * h[k] * d[k] + (-2 * s3 + 3 * s2) * y[k + 1] + (s3 - s2) * h[k] * d[k + 1];
  }
  return out;
}

VoidPeak void_peak(const std::vector<Real>& psi, const std::vector<Real>& n_v) {
  VoidPeak p;
  if (n_v.empty() || psi.size() != n_v.size()) return p;
  for (std::size_t i = 1; i < n_v.size(); ++i)
    if (n_v[i] > n_v[p.index]) p.index = i;
  p.psi_th = psi[p.index];
  p.ratio = n_v[0] > 0 ? n_v[p.index] / n_v[0] : 0.0;
  return p;
}


Eq13Fit fit_eq13(const std::vector<Real>& delta, const std::vector<Real>& psi, Real psi0) {
  Eq13Fit fit;
  std::vector<Real> la, lb;
  for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k) {
    const Real y = 1.0 - psi[k] * (1.0 - delta[k]) / psi0;
    if (delta[k] > 0 && delta[k] < 1 && y > 0) {
      la.push_back(std::log(delta[k]));
      lb.push_back(std::log(y));
    }
  }
  // The start: the log-linear fit where 1 - psi (1 - D) / psi0 > 0 at two or more states, else
  // alpha = the mean of that quantity over D, n = 1.
  Real alpha = 0.0, n = 1.0;
  Real c0, c1;
  if (least_squares_line(la, lb, c0, c1) && std::isfinite(c0) && std::isfinite(c1)) {
    alpha = std::exp(c0);
    n = c1;
  } else {
    Real sy = 0, sd = 0;
    for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k)
      if (delta[k] > 0 && delta[k] < 1) {
        sy += 1.0 - psi[k] * (1.0 - delta[k]) / psi0;
        sd += delta[k];
      }
    if (!(sd > 0)) return fit;
    alpha = sy / sd;
  }
  // Levenberg-Marquardt on r_k = psi_k - psi0 (1 - alpha D^n) / (1 - D): a step is taken only
  // if it lowers the sum of squares (the data of nearly incompressible grains, alpha << 1, make
  // plain Gauss-Newton overshoot in n).
  auto model = [&](Real a, Real e, Real D) { return psi0 * (1.0 - a * std::pow(D, e)) / (1.0 - D); };
  auto sum_sq = [&](Real a, Real e) {
    Real ss = 0;
    for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k)
      if (delta[k] > 0 && delta[k] < 1) ss += std::pow(psi[k] - model(a, e, delta[k]), 2);
    return ss;
  };
  Real lambda = 1e-3, current = sum_sq(alpha, n);
  for (int it = 0; it < 200 && std::isfinite(current); ++it) {
    Real jtj[2][2] = {{0, 0}, {0, 0}}, jtr[2] = {0, 0};
    for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k) {
      const Real D = delta[k];
      if (!(D > 0 && D < 1)) continue;
      const Real Dn = std::pow(D, n), r = psi[k] - model(alpha, n, D);
      const Real ja = psi0 * Dn / (1.0 - D), jn = psi0 * alpha * Dn * std::log(D) / (1.0 - D);  // d(model)/d(alpha, n) negated
      const Real j[2] = {ja, jn};
      for (int p = 0; p < 2; ++p) {
        jtr[p] += j[p] * r;
        for (int q = 0; q < 2; ++q) jtj[p][q] += j[p] * j[q];
      }
    }
    bool improved = false, converged = false;
    for (int tries = 0; tries < 30 && !improved; ++tries) {
      const Real a00 = jtj[0][0] * (1 + lambda), a11 = jtj[1][1] * (1 + lambda), a01 = jtj[0][1];
      const Real det = a00 * a11 - a01 * a01;
      if (!(std::abs(det) > 0)) break;
      // r = psi - model, d(model)/d(theta) = -j: the step is -(J^T J)^-1 J^T r in terms of j.
      const Real da = -(a11 * jtr[0] - a01 * jtr[1]) / det, dn = -(a00 * jtr[1] - a01 * jtr[0]) / det;
      const Real trial = sum_sq(alpha + da, n + dn);
      if (std::isfinite(trial) && trial <= current) {
        converged = std::abs(da) <= 1e-14 * std::abs(alpha) && std::abs(dn) <= 1e-14 * std::abs(n);
        alpha += da;
        n += dn;
        current = trial;
        lambda = std::max(lambda / 10, 1e-12);
        improved = true;
      } else {
        lambda *= 10;
      }
    }
    if (!improved || converged) break;
  }
  Real ss = 0, st = 0, mean = 0;
  std::size_t m = 0;
  for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k)
    if (delta[k] > 0 && delta[k] < 1) mean += psi[k], ++m;
  mean /= std::max<std::size_t>(m, 1);
  for (std::size_t k = 0; k < delta.size() && k < psi.size(); ++k) {
    if (!(delta[k] > 0 && delta[k] < 1)) continue;
    ss += std::pow(psi[k] - model(alpha, n, delta[k]), 2);
    st += std::pow(psi[k] - mean, 2);
  }
  fit.alpha = alpha;
  fit.n = n;
  fit.r2 = st > 0 ? 1.0 - ss / st : 1.0;
  fit.valid = std::isfinite(alpha) && std::isfinite(n);
  return fit;
}

Eq14Fit fit_eq14(const std::vector<Real>& delta, const std::vector<Real>& sigma, Real delta_th) {
  std::vector<Real> ld, ls, D;
  for (std::size_t k = 0; k < delta.size() && k < sigma.size(); ++k)
    if (delta[k] > 0 && std::abs(sigma[k]) > 0) {
      D.push_back(delta[k]);
      ld.push_back(std::log(delta[k]));
      ls.push_back(std::log(std::abs(sigma[k])));
    }
  auto fit_at = [&](Real th) {
    Eq14Fit f;
    f.delta_th = th;
    std::vector<Real> a0, b0, a1, b1;
    for (std::size_t k = 0; k < D.size(); ++k) {
      const bool before = D[k] <= th;
      (before ? a0 : a1).push_back(ld[k]);
      (before ? b0 : b1).push_back(ls[k]);
    }
    Real c0, c1, e0, e1;
    if (!least_squares_line(a0, b0, c0, c1) || !least_squares_line(a1, b1, e0, e1)) return f;
    f.S0 = std::exp(c0);
    f.beta0 = c1;
    f.S1 = std::exp(e0);
    f.beta1 = e1;
    Real ss = 0;
    for (std::size_t k = 0; k < a0.size(); ++k) ss += std::pow(b0[k] - c0 - c1 * a0[k], 2);
    for (std::size_t k = 0; k < a1.size(); ++k) ss += std::pow(b1[k] - e0 - e1 * a1[k], 2);
    f.rms_log = std::sqrt(ss / static_cast<Real>(D.size()));
    f.valid = true;
    return f;
  };
  if (delta_th > 0) return fit_at(delta_th);
  Eq14Fit best;
  for (std::size_t k = 1; k + 2 < D.size(); ++k) {  // at least two points on each side
    const Eq14Fit f = fit_at(D[k]);
    if (f.valid && (!best.valid || f.rms_log < best.rms_log)) best = f;
  }
  return best;
}

Real marshall_permeability(const std::vector<Real>& void_areas, Real porosity, int classes) {
  if (void_areas.empty() || classes < 1) return 0.0;
  std::vector<Real> a = void_areas;
  std::sort(a.begin(), a.end(), std::greater<Real>());
  Real total = 0;
  for (Real v : a) total += v;
  if (!(total > 0)) return 0.0;
  const Real share = total / classes;
  // Walk the voids largest first, filling class after class with area `share`.
  std::vector<Real> rsum(static_cast<std::size_t>(classes), 0.0), asum(static_cast<std::size_t>(classes), 0.0);
  std::size_t c = 0;
  Real room = share;
  for (Real v : a) {
    const Real r = std::sqrt(v / kPi);
    Real left = v;
    while (left > 0 && c < rsum.size()) {
      const Real put = std::min(left, room);
      rsum[c] += put * r;
      asum[c] += put;
      left -= put;
      room -= put;
      if (room <= 1e-15 * share) {
        ++c;
        room = share;
      }
    }
  }
  Real sum = 0;
  for (std::size_t i = 0; i < rsum.size(); ++i) {
    const Real r = asum[i] > 0 ? rsum[i] / asum[i] : 0.0;
    sum += static_cast<Real>(2 * i + 1) * r * r;
  }
  return porosity * porosity * sum / (8.0 * classes * classes);
}

}  // namespace grainlab
