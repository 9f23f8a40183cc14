#include "analysis/strength.hpp"

#include <algorithm>
#include <cmath>

namespace grainlab {

namespace {

struct Line {
  Real slope = 0.0, intercept = 0.0, r2 = 0.0;
  bool ok = false;
};

Line fit_line(const std::vector<Real>& x, const std::vector<Real>& y) {
  Line l;
  const std::size_t n = x.size();
  if (n < 2) return l;
  Real mx = 0, my = 0;
  for (std::size_t k = 0; k < n; ++k) {
    mx += x[k];
    my += y[k];
  }
  mx /= static_cast<Real>(n);
  my /= static_cast<Real>(n);
  Real sxx = 0, sxy = 0, syy = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sxx += (x[k] - mx) * (x[k] - mx);
    sxy += (x[k] - mx) * (y[k] - my);
    syy += (y[k] - my) * (y[k] - my);
  }
  if (!(sxx > 0)) return l;
  l.slope = sxy / sxx;
  l.intercept = my - l.slope * mx;
  l.r2 = syy > 0 ? sxy * sxy / (sxx * syy) : 1.0;
  l.ok = true;
  return l;
}

// Golden-section minimum of f on [a, b].
template <class F>
Real golden_min(F&& f, Real a, Real b, int iterations) {
  const Real g = 0.5 * (std::sqrt(5.0) - 1.0);
  Real c = b - g * (b - a), d = a + g * (b - a);
  Real fc = f(c), fd = f(d);
  for (int k = 0; k < iterations; ++k) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

}  // namespace

StrengthEnvelope fit_strength_envelope(const std::vector<PeakPoint>& points) {
  StrengthEnvelope e;
  e.points = points.size();
  std::vector<Real> s3, s1;
  for (const PeakPoint& p : points) {
    s3.push_back(p.sigma3);
    s1.push_back(p.sigma1);
  }
  const Line mc = fit_line(s3, s1);
  if (!mc.ok) return e;
  e.mc_slope = mc.slope;
  e.mc_ucs = mc.intercept;
  e.mc_r2 = mc.r2;
  if (mc.slope >= 1.0 && mc.intercept > 0) {
    const Real k = mc.slope;
    e.friction_angle = std::asin((k - 1.0) / (k + 1.0)) * 180.0 / kPi;
    e.cohesion = mc.intercept / (2.0 * std::sqrt(k));
  }
  // Hoek-Brown by least squares on sigma_1: for each sigma_ci the best m_i in [0, 1e4], and the
  // best sigma_ci over [1e-3, 10] x the largest sigma_1, searched in its logarithm.
  Real top = 0.0, mean1 = 0.0;
  for (const PeakPoint& p : points) {
    top = std::max(top, p.sigma1);
    mean1 += p.sigma1;
  }
  mean1 /= static_cast<Real>(points.size());
  auto sse = [&](Real sci, Real m) {
    Real s2 = 0.0;
    for (const PeakPoint& p : points) {
      const Real r = p.sigma3 + sci * std::sqrt(std::max(0.0, m * p.sigma3 / sci + 1.0)) - p.sigma1;
      s2 += r * r;
    }
    return s2;
  };
  auto best_m = [&](Real sci) { return golden_min([&](Real m) { return sse(sci, m); }, 0.0, 1e4, 160); };
  const Real lo = std::log(1e-3 * top), hi = std::log(10.0 * top);
  const Real lsci = golden_min([&](Real l) { return sse(std::exp(l), best_m(std::exp(l))); }, lo, hi, 120);
  e.hb_sigma_ci = std::exp(lsci);
  e.hb_mi = best_m(e.hb_sigma_ci);
  Real sst = 0.0;
  for (const PeakPoint& p : points) sst += (p.sigma1 - mean1) * (p.sigma1 - mean1);
  e.hb_r2 = sst > 0 ? 1.0 - sse(e.hb_sigma_ci, e.hb_mi) / sst : 1.0;
  e.mc_valid = mc.slope >= 1.0 && mc.intercept > 0;
  // Valid: an interior optimum, and the confinements within Hoek's range for fitting intact
  // rock, 0 <= sigma_3 <= 0.5 sigma_ci.
  Real s3max = 0.0;
  for (const PeakPoint& p : points) s3max = std::max(s3max, p.sigma3);
  e.hb_valid = top > 0 && lsci > lo + 1e-6 * (hi - lo) && lsci < hi - 1e-6 * (hi - lo) && e.hb_mi < 1e4 * (1 - 1e-9) &&
               s3max <= 0.5 * e.hb_sigma_ci;
  return e;
}

}  // namespace grainlab
