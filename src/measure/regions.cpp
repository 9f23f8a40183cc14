#include "measure/regions.hpp"

#include <algorithm>
#include <cmath>

#include "core/parallel.hpp"
#include "model/particles.hpp"

namespace grainlab {

namespace {

// Area of the disk X^2 + Y^2 < r^2 inside [0, a] x [0, b], a, b >= 0.
Real quadrant_area(Real a, Real b, Real r) {
  a = std::min(a, r);
  b = std::min(b, r);
  if (a * a + b * b <= r * r) return a * b;
  const Real as = std::sqrt(std::max<Real>(0.0, r * r - b * b));  // where the circle meets Y = b
  auto prim = [r](Real x) {  // integral of sqrt(r^2 - x^2)
    const Real s = std::sqrt(std::max<Real>(0.0, r * r - x * x));
    return 0.5 * (x * s + r * r * std::asin(std::clamp(x / r, -1.0, 1.0)));
  };
  return as * b + prim(a) - prim(as);
}

Real signed_area(Real x, Real y, Real r) {
  const Real sx = x < 0 ? -1.0 : 1.0, sy = y < 0 ? -1.0 : 1.0;
  return sx * sy * quadrant_area(std::abs(x), std::abs(y), r);
}

}  // namespace

Real disk_rect_area(Real cx, Real cy, Real r, Real x0, Real y0, Real x1, Real y1) {
  if (r <= 0) return 0.0;
  x0 -= cx, x1 -= cx, y0 -= cy, y1 -= cy;
  return signed_area(x1, y1, r) - signed_area(x0, y1, r) - signed_area(x1, y0, r) + signed_area(x0, y0, r);
}

Real sphere_box_volume(const Vec3& c, Real r, const Vec3& lo, const Vec3& hi) {
  const Real za = std::max(lo.z(), c.z() - r), zb = std::min(hi.z(), c.z() + r);
  if (zb <= za) return 0.0;
  // The slice area is smooth between the heights where the slice circle touches a rectangle
  // edge or corner; split there and integrate each piece by 8-point Gauss-Legendre.
  std::vector<Real> cuts{za, zb};
  const Real ex[2] = {lo.x() - c.x(), hi.x() - c.x()}, ey[2] = {lo.y() - c.y(), hi.y() - c.y()};
  std::vector<Real> dists;
  for (Real e : ex) dists.push_back(std::abs(e));
  for (Real e : ey) dists.push_back(std::abs(e));
  for (Real a : ex)
    for (Real b : ey) dists.push_back(std::hypot(a, b));
  for (Real e : dists) {
    if (e >= r) continue;
    const Real h = std::sqrt(r * r - e * e);
    for (Real z : {c.z() - h, c.z() + h})
      if (z > za && z < zb) cuts.push_back(z);
  }
  std::sort(cuts.begin(), cuts.end());
  static const Real gx[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290, -0.1834346424956498,
                             0.1834346424956498,  0.5255324099163290,  0.7966664774136267,  0.9602898564975363};
  static const Real gw[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873, 0.3626837833783620,
                             0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763};
  Real vol = 0.0;
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    const Real a = cuts[k], b = cuts[k + 1];
    if (b <= a) continue;
    const Real m = 0.5 * (a + b), h = 0.5 * (b - a);
    for (int q = 0; q < 8; ++q) {
      const Real z = m + h * gx[q];
      const Real rs = std::sqrt(std::max<Real>(0.0, r * r - (z - c.z()) * (z - c.z())));
      vol += h * gw[q] * disk_rect_area(c.x(), c.y(), rs, lo.x(), lo.y(), hi.x(), hi.y());
    }
  }
  return vol;
}

Real sphere_sphere_volume(Real d, Real r1, Real r2) {
  if (d >= r1 + r2) return 0.0;
  const Real rmin = std::min(r1, r2);
  if (d <= std::abs(r1 - r2)) return 4.0 / 3.0 * kPi * rmin * rmin * rmin;
  const Real t = r1 + r2 - d;
  return kPi * t * t * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r2 * r1 - 3 * r1 * r1) / (12 * d);
}

Real disk_disk_area(Real d, Real r1, Real r2) {
  if (d >= r1 + r2) return 0.0;
  const Real rmin = std::min(r1, r2);
  if (d <= std::abs(r1 - r2)) return kPi * rmin * rmin;
  const Real a1 = std::acos(std::clamp((d * d + r1 * r1 - r2 * r2) / (2 * d * r1), -1.0, 1.0));
  const Real a2 = std::acos(std::clamp((d * d + r2 * r2 - r1 * r1) / (2 * d * r2), -1.0, 1.0));
  const Real k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2);
  return r1 * r1 * a1 + r2 * r2 * a2 - 0.5 * std::sqrt(std::max<Real>(0.0, k));
}

Real sphere_cylinder_volume(const Vec3& c, Real r, const Vec3& base, Real radius, Real height) {
  const Real s = std::hypot(c.x() - base.x(), c.y() - base.y());
  const Real z_lo = base.z(), z_hi = base.z() + height;
  if (c.z() + r <= z_lo || c.z() - r >= z_hi || s - r >= radius) return 0.0;
  if (s + r <= radius && c.z() - r >= z_lo && c.z() + r <= z_hi) return grain_volume(r, 3);
  // Slices z = c_z + r sin(t): a disk of radius r cos(t) at distance s from the axis, cut by the
  // cylinder's circle; dz = r cos(t) dt makes the integrand smooth. Composite 5-point Gauss.
  const Real t0 = std::asin(std::clamp((std::max(z_lo, c.z() - r) - c.z()) / r, -1.0, 1.0));
  const Real t1 = std::asin(std::clamp((std::min(z_hi, c.z() + r) - c.z()) / r, -1.0, 1.0));
  static const Real gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
  static const Real gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
  const int pieces = 32;
  const Real h = (t1 - t0) / pieces;
  Real sum = 0.0;
  for (int k = 0; k < pieces; ++k) {
    const Real mid = t0 + (k + 0.5) * h;
    for (int q = 0; q < 5; ++q) {
      const Real t = mid + 0.5 * h * gx[q];
      const Real rho = r * std::cos(t);
      sum += gw[q] * disk_disk_area(s, rho, radius) * r * std::cos(t);
    }
  }
  return 0.5 * h * sum;
}

Real Region::volume() const {
  if (cylinder) return kPi * radius * radius * (hi.z() - lo.z());
  if (sphere) return dim == 3 ? 4.0 / 3.0 * kPi * radius * radius * radius : kPi * radius * radius;
  const Vec3 L = hi - lo;
  return dim == 3 ? L.x() * L.y() * L.z() : L.x() * L.y();
}

bool Region::contains(const Vec3& x) const {
  if (cylinder)
    return std::hypot(x.x() - center.x(), x.y() - center.y()) < radius && x.z() >= lo.z() && x.z() < hi.z();
  if (sphere) {
    Vec3 d = x - center;
    if (dim == 2) d.z() = 0;
    return d.squaredNorm() < radius * radius;
  }
  for (int a = 0; a < dim; ++a)
    if (x[a] < lo[a] || x[a] >= hi[a]) return false;
  return true;
}

Real Region::grain_volume_inside(const Vec3& x, Real r) const {
  if (cylinder) return sphere_cylinder_volume(x, r, Vec3(center.x(), center.y(), lo.z()), radius, hi.z() - lo.z());
  if (sphere) {
    Vec3 d = x - center;
    if (dim == 2) d.z() = 0;
    return dim == 3 ? sphere_sphere_volume(d.norm(), radius, r) : disk_disk_area(d.norm(), radius, r);
  }
  // Quick accept / reject before the exact computation.
  bool inside = true;
  for (int a = 0; a < dim; ++a) {
    if (x[a] + r <= lo[a] || x[a] - r >= hi[a]) return 0.0;
    if (x[a] - r < lo[a] || x[a] + r > hi[a]) inside = false;
  }
  if (inside) return grain_volume(r, dim);
  return dim == 3 ? sphere_box_volume(x, r, lo, hi) : disk_rect_area(x.x(), x.y(), r, lo.x(), lo.y(), hi.x(), hi.y());
}

RegionMeasure measure_region(const Region& region, const System& sys, const std::vector<std::uint32_t>& contacts) {
  RegionMeasure m;
  const auto& P = sys.particles;
  const std::size_t n = P.size();
  // Periodic images are not folded in: regions are meant to lie inside the domain.
  auto own = [&](std::size_t i) { return sys.owns(static_cast<std::uint32_t>(i)); };
  m.solid_volume = deterministic_sum(n, 0.0, [&](std::size_t i) { return own(i) ? region.grain_volume_inside(P.x[i], P.radius[i]) : 0.0; });
  std::size_t inside = 0, links = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!own(i) || !region.contains(P.x[i])) continue;
    ++inside;
    links += contacts[i];
  }
  m.grains = inside;
  m.links = links;
  m.coordination_number = inside ? static_cast<Real>(links) / static_cast<Real>(inside) : 0.0;
  m.porosity = 1.0 - m.solid_volume / region.volume();
  return m;
}

}  // namespace grainlab
