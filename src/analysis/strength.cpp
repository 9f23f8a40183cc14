#include "analysis/strength.hpp"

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

}  // namespace

StrengthEnvelope fit_strength_envelope(const std::vector<PeakPoint>& points) {
  StrengthEnvelope e;
  e.points = points.size();
  std::vector<Real> s3, s1, d2;
  for (const PeakPoint& p : points) {
    s3.push_back(p.sigma3);
    s1.push_back(p.sigma1);
    d2.push_back((p.sigma1 - p.sigma3) * (p.sigma1 - p.sigma3));
  }
  const Line mc = fit_line(s3, s1);
  const Line hb = fit_line(s3, d2);
  if (!mc.ok || !hb.ok) return e;
  e.mc_slope = mc.slope;
  e.mc_ucs = mc.intercept;
  e.mc_r2 = mc.r2;
  if (mc.slope >= 1.0 && mc.intercept > 0) {
    const Real k = mc.slope;
    e.friction_angle = std::asin((k - 1.0) / (k + 1.0)) * 180.0 / kPi;
    e.cohesion = mc.intercept / (2.0 * std::sqrt(k));
  }
  e.hb_r2 = hb.r2;
  if (hb.intercept > 0) {
    e.hb_sigma_ci = std::sqrt(hb.intercept);
    e.hb_mi = hb.slope / e.hb_sigma_ci;
  }
  e.mc_valid = mc.slope >= 1.0 && mc.intercept > 0;
  e.hb_valid = hb.intercept > 0;
  return e;
}

}  // namespace grainlab
