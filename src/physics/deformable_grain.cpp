#include "physics/deformable_grain.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

namespace grainlab {

namespace {

// Signed area (x2) of the triangle a, b, c.
Real orient(const Vec3& a, const Vec3& b, const Vec3& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

bool segments_cross(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Real d1 = orient(c, d, a), d2 = orient(c, d, b), d3 = orient(a, b, c), d4 = orient(a, b, d);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 && d4 != 0;
}

}  // namespace

DeformableGrain DeformableGrain::disk(const Vec3& c, Real R, int rings, Real E, Real nu, Real density) {
  DeformableGrain g;
  g.material = NeoHookean::from_e_nu(E, nu);
  g.density = density;
  rings = std::max(rings, 1);
  std::vector<std::vector<std::uint32_t>> ring(static_cast<std::size_t>(rings) + 1);
  g.X.push_back(c);
  ring[0].push_back(0);
  for (int k = 1; k <= rings; ++k)
    for (int j = 0; j < 6 * k; ++j) {
      const Real a = 2.0 * kPi * j / (6.0 * k), r = R * k / rings;
      ring[k].push_back(static_cast<std::uint32_t>(g.X.size()));
      g.X.push_back(c + Vec3(r * std::cos(a), r * std::sin(a), 0.0));
    }
  auto add = [&](std::uint32_t a, std::uint32_t b, std::uint32_t d) {
    if (orient(g.X[a], g.X[b], g.X[d]) < 0) std::swap(b, d);
    g.tri.push_back({a, b, d});
  };
  for (int j = 0; j < 6; ++j) add(0, ring[1][j], ring[1][(j + 1) % 6]);
  // Zip ring k-1 (a nodes) to ring k (b nodes) in the order of their angles.
  for (int k = 2; k <= rings; ++k) {
    const auto &in = ring[k - 1], &out = ring[k];
    const std::size_t a = in.size(), b = out.size();
    std::size_t i = 0, j = 0;
    while (i < a || j < b) {
      const Real next_in = static_cast<Real>(i + 1) / a, next_out = static_cast<Real>(j + 1) / b;
      if (j < b && (i == a || next_out <= next_in)) {
        add(in[i % a], out[j % b], out[(j + 1) % b]);
        ++j;
      } else {
        add(in[i % a], out[j % b], in[(i + 1) % a]);
        ++i;
      }
    }
  }
  g.boundary = ring[static_cast<std::size_t>(rings)];
  g.x = g.X;
  const std::size_t n = g.X.size();
  g.v.assign(n, Vec3::Zero());
  g.f.assign(n, Vec3::Zero());
  g.load.assign(n, Vec3::Zero());
  g.mass.assign(n, 0.0);
  for (const auto& t : g.tri) {
    g.ref.push_back(TriangleRef::of(g.X[t[0]], g.X[t[1]], g.X[t[2]]));
    for (std::uint32_t q : t) g.mass[q] += density * g.ref.back().area / 3.0;
  }
  return g;
}

Real DeformableGrain::compute_forces() {
  for (std::size_t i = 0; i < x.size(); ++i) f[i] = load[i];
  Real energy = add_triangle_forces(material, tri, ref, x, f);
  plate_force_lo = plate_force_hi = 0.0;
  if (plates)
    for (std::uint32_t b : boundary) {
      const Real y = x[b].y();
      if (y < plate_lo) {
        const Real p = plate_k * (plate_lo - y);
        f[b].y() += p;
        plate_force_lo += p;
        energy += 0.5 * plate_k * (plate_lo - y) * (plate_lo - y);
      } else if (y > plate_hi) {
        const Real p = plate_k * (y - plate_hi);
        f[b].y() -= p;
        plate_force_hi += p;
        energy += 0.5 * plate_k * (y - plate_hi) * (y - plate_hi);
      }
    }
  return energy;
}

Real DeformableGrain::min_J() const { return min_triangle_J(tri, ref, x); }

Real DeformableGrain::area() const { return polygon_area(x, boundary); }

Real DeformableGrain::reference_area() const {
  Real a = 0.0;
  for (const TriangleRef& r : ref) a += r.area;
  return a;
}

bool DeformableGrain::boundary_self_intersects() const {
  const std::size_t m = boundary.size();
  for (std::size_t a = 0; a < m; ++a)
    for (std::size_t b = a + 2; b < m; ++b) {
      if (a == 0 && b == m - 1) continue;  // neighbours through the wrap
      if (segments_cross(x[boundary[a]], x[boundary[(a + 1) % m]], x[boundary[b]], x[boundary[(b + 1) % m]])) return true;
    }
  return false;
}

Mat3 DeformableGrain::displacement_gradient() const {
  // u_i = G_i0 X + G_i1 Y + c_i, least squares over the nodes.
  Eigen::MatrixXd A(static_cast<Eigen::Index>(x.size()), 3);
  Eigen::MatrixXd U(static_cast<Eigen::Index>(x.size()), 2);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    A(r, 0) = X[i].x();
    A(r, 1) = X[i].y();
    A(r, 2) = 1.0;
    U(r, 0) = x[i].x() - X[i].x();
    U(r, 1) = x[i].y() - X[i].y();
  }
  const Eigen::MatrixXd sol = A.colPivHouseholderQr().solve(U);
  Mat3 G = Mat3::Zero();
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) G(i, j) = sol(j, i);
  return G;
}

std::array<Real, 3> DeformableGrain::mean_stress() const {
  std::array<Real, 3> s{0, 0, 0};
  Real area_sum = 0;
  for (std::size_t e = 0; e < tri.size(); ++e) {
    const auto& t = tri[e];
    const TriangleResult r = neo_hookean_triangle(material, ref[e], x[t[0]], x[t[1]], x[t[2]]);
    const Real a = ref[e].area * r.J;  // current area
    for (int k = 0; k < 3; ++k) s[k] += a * r.stress[k];
    area_sum += a;
  }
  for (Real& v : s) v /= area_sum;
  return s;
}

void DeformableGrain::set_boundary_stress(Real sxx, Real syy, Real sxy) {
  std::fill(load.begin(), load.end(), Vec3::Zero());
  const std::size_t m = boundary.size();
  for (std::size_t k = 0; k < m; ++k) {
    const std::uint32_t a = boundary[k], b = boundary[(k + 1) % m];
    const Vec3 e = X[b] - X[a];
    const Vec3 nds(e.y(), -e.x(), 0.0);  // outward normal times length (counter-clockwise boundary)
    const Vec3 t(sxx * nds.x() + sxy * nds.y(), sxy * nds.x() + syy * nds.y(), 0.0);
    load[a] += 0.5 * t;
    load[b] += 0.5 * t;
  }
}

FireResult DeformableGrain::relax(Real tol, int max_iterations) {
  // The explicit stable step of the stiffest element: h / c with c the P-wave speed.
  Real hmin = std::numeric_limits<Real>::infinity();
  for (const TriangleRef& r : ref) hmin = std::min(hmin, std::sqrt(2.0 * r.area));
  const Real dt_max = 0.5 * hmin / std::sqrt((material.lambda + 2.0 * material.mu + plate_k) / density);
  return fire_relax(x, v, f, mass, dt_max, tol, max_iterations, [&] { compute_forces(); }, [&] { return min_J() > 0.0; });
}

}  // namespace grainlab
