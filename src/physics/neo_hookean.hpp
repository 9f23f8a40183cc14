#pragma once
// Compressible neo-Hookean triangle in plane strain: the element of grainlab's deformable grains
// (docs/models/deformable_grain.md). The strain energy density is seed 002's Eq. (1),
//   W = mu [ (I1 - 3) / 2 - ln J + nu / (1 - 2 nu) (ln J)^2 ],  mu = E / (2 (1 + nu)),
// with I1 = tr(F^T F) and J = det F of the plane-strain deformation gradient (F_33 = 1), so
// I1 - 3 = tr(F2^T F2) - 2 for the in-plane block F2. A triangle of three nodes (particles) with
// a constant F (linear interpolation) carries the energy A_0 W (per unit thickness); its nodal
// forces are minus the gradient, -A_0 P Dm^-T with the first Piola-Kirchhoff stress
//   P = mu (F - F^-T) + lambda ln J F^-T,  lambda = 2 mu nu / (1 - 2 nu).
// The ln J terms make the energy grow without bound as J -> 0: an element cannot be inverted by
// a finite force. Small strains give linear elasticity with E and nu (plane strain).
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct NeoHookean {
  Real mu = 0.0, lambda = 0.0;  // Lame constants (Pa)
  static NeoHookean from_e_nu(Real E, Real nu) {
    NeoHookean m;
    m.mu = E / (2.0 * (1.0 + nu));
    m.lambda = 2.0 * m.mu * nu / (1.0 - 2.0 * nu);
    return m;
  }
  // 2D (plane strain) small-strain constants of the 3D material: E' = E / (1 - nu^2) and
  // nu' = nu / (1 - nu) relate in-plane uniaxial stress to in-plane strains.
  static Real plane_strain_modulus(Real E, Real nu) { return E / (1.0 - nu * nu); }
  static Real plane_strain_poisson(Real nu) { return nu / (1.0 - nu); }
};

// A triangle's reference shape: the inverse of its edge matrix Dm = [X1 - X0, X2 - X0] and its
// area A_0 (counter-clockwise nodes: A_0 > 0).
struct TriangleRef {
  Real dm_inv[2][2] = {{0, 0}, {0, 0}};
  Real area = 0.0;
  static TriangleRef of(const Vec3& X0, const Vec3& X1, const Vec3& X2) {
    TriangleRef t;
    const Real a = X1.x() - X0.x(), b = X2.x() - X0.x(), c = X1.y() - X0.y(), d = X2.y() - X0.y();
    const Real det = a * d - b * c;
    t.area = 0.5 * det;
    t.dm_inv[0][0] = d / det;
    t.dm_inv[0][1] = -b / det;
    t.dm_inv[1][0] = -c / det;
    t.dm_inv[1][1] = a / det;
    return t;
  }
};

struct TriangleResult {
  Real energy = 0.0;  // A_0 W (J per m of thickness); +inf when inverted
  Real J = 1.0;       // det F
  Vec3 f[3];          // nodal forces (N per m)
  Real stress[3] = {0, 0, 0};  // Cauchy stress sigma_xx, sigma_yy, sigma_xy (Pa)
};

// Energy and forces of one triangle at current node positions x0, x1, x2. An inverted or
// degenerate triangle (J <= 0) reports infinite energy and no force.
inline TriangleResult neo_hookean_triangle(const NeoHookean& m, const TriangleRef& ref, const Vec3& x0, const Vec3& x1,
                                           const Vec3& x2) {
  TriangleResult r;
  const Real ds[2][2] = {{x1.x() - x0.x(), x2.x() - x0.x()}, {x1.y() - x0.y(), x2.y() - x0.y()}};
  Real F[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) F[i][j] = ds[i][0] * ref.dm_inv[0][j] + ds[i][1] * ref.dm_inv[1][j];
  const Real J = F[0][0] * F[1][1] - F[0][1] * F[1][0];
  r.J = J;
  for (Vec3& v : r.f) v = Vec3::Zero();
  if (!(J > 0.0)) {
    r.energy = std::numeric_limits<Real>::infinity();
    return r;
  }
  const Real lnJ = std::log(J);
  const Real I1m3 = F[0][0] * F[0][0] + F[0][1] * F[0][1] + F[1][0] * F[1][0] + F[1][1] * F[1][1] - 2.0;
  r.energy = ref.area * (m.mu * (0.5 * I1m3 - lnJ) + 0.5 * m.lambda * lnJ * lnJ);
  // F^-T = cof(F) / J.
  const Real FinvT[2][2] = {{F[1][1] / J, -F[1][0] / J}, {-F[0][1] / J, F[0][0] / J}};
  Real P[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) P[i][j] = m.mu * (F[i][j] - FinvT[i][j]) + m.lambda * lnJ * FinvT[i][j];
  // H = -A_0 P Dm^-T: columns are the forces on nodes 1 and 2; node 0 balances them.
  for (int i = 0; i < 2; ++i) {
    const Real h1 = -ref.area * (P[i][0] * ref.dm_inv[0][0] + P[i][1] * ref.dm_inv[0][1]);
    const Real h2 = -ref.area * (P[i][0] * ref.dm_inv[1][0] + P[i][1] * ref.dm_inv[1][1]);
    r.f[1][i] = h1;
    r.f[2][i] = h2;
    r.f[0][i] = -h1 - h2;
  }
  // Cauchy stress sigma = P F^T / J.
  r.stress[0] = (P[0][0] * F[0][0] + P[0][1] * F[0][1]) / J;
  r.stress[1] = (P[1][0] * F[1][0] + P[1][1] * F[1][1]) / J;
  r.stress[2] = (P[0][0] * F[1][0] + P[0][1] * F[1][1]) / J;
  return r;
}

using Triangle = std::array<std::uint32_t, 3>;  // counter-clockwise node indices

// Adds the forces of every triangle of a mesh into f; returns their energy (+inf if one is
// inverted).
inline Real add_triangle_forces(const NeoHookean& m, const std::vector<Triangle>& tri, const std::vector<TriangleRef>& ref,
                                const std::vector<Vec3>& x, std::vector<Vec3>& f) {
  Real energy = 0.0;
  for (std::size_t e = 0; e < tri.size(); ++e) {
    const Triangle& t = tri[e];
    const TriangleResult r = neo_hookean_triangle(m, ref[e], x[t[0]], x[t[1]], x[t[2]]);
    energy += r.energy;
    for (int q = 0; q < 3; ++q) f[t[q]] += r.f[q];
  }
  return energy;
}

// The smallest J = current / reference area over the triangles.
inline Real min_triangle_J(const std::vector<Triangle>& tri, const std::vector<TriangleRef>& ref, const std::vector<Vec3>& x) {
  Real m = std::numeric_limits<Real>::infinity();
  for (std::size_t e = 0; e < tri.size(); ++e) {
    const Triangle& t = tri[e];
    const Vec3 a = x[t[1]] - x[t[0]], b = x[t[2]] - x[t[0]];
    m = std::min(m, 0.5 * (a.x() * b.y() - a.y() * b.x()) / ref[e].area);
  }
  return m;
}

}  // namespace grainlab
