#pragma once
// A deformable 2D grain (seed 002): a disk meshed into nodes (particles) and plane-strain
// neo-Hookean triangles (physics/neo_hookean.hpp). This file holds the mesh, its forces and
// energy, a FIRE relaxation to static equilibrium under nodal loads and frictionless rigid
// plates, and the checks the calibration relies on (no inverted element, a simple boundary).
// docs/models/deformable_grain.md.
#include <array>
#include <cstdint>
#include <vector>

#include "core/types.hpp"
#include "physics/fire.hpp"
#include "physics/neo_hookean.hpp"

namespace grainlab {

// Signed area of a closed polygon (shoelace; positive counter-clockwise): the points of `loop`
// in order, or the indices `loop` into x.
inline Real polygon_area(const std::vector<Vec3>& loop) {
  Real a = 0.0;
  for (std::size_t k = 0; k < loop.size(); ++k) {
    const Vec3 &p = loop[k], &q = loop[(k + 1) % loop.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}
inline Real polygon_area(const std::vector<Vec3>& x, const std::vector<std::uint32_t>& loop) {
  Real a = 0.0;
  for (std::size_t k = 0; k < loop.size(); ++k) {
    const Vec3 &p = x[loop[k]], &q = x[loop[(k + 1) % loop.size()]];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

struct DeformableGrain {
  NeoHookean material;
  Real density = 1000.0;                   // kg/m^3 (lumped into the nodes; statics do not depend on it)
  std::vector<Vec3> X, x, v, f, load;      // reference and current positions, velocities, forces, applied loads
  std::vector<Real> mass;                  // per node (kg per m of thickness)
  std::vector<Triangle> tri;  // counter-clockwise node triples
  std::vector<TriangleRef> ref;
  std::vector<std::uint32_t> boundary;     // the outer ring, counter-clockwise

  // A disk of radius R centred at c: a centre node and `rings` rings (ring k: 6k nodes at radius
  // k R / rings), zipped into 6 rings^2 triangles. E, nu: seed 002's Eq. (1) constants.
  static DeformableGrain disk(const Vec3& c, Real R, int rings, Real E, Real nu, Real density = 1000.0);

  std::size_t nodes() const { return x.size(); }
  // Internal (element) forces plus the applied loads into f; returns the elastic energy (J per m;
  // +inf if an element is inverted).
  Real compute_forces();
  Real min_J() const;
  // Current area (the polygon of the boundary), and the reference area.
  Real area() const;
  Real reference_area() const;
  // Whether the boundary polygon crosses itself (a tangled grain).
  bool boundary_self_intersects() const;
  // Least-squares affine fit of the displacements, u = G X + c: returns G.
  Mat3 displacement_gradient() const;
  // Area-weighted mean Cauchy stress of the elements (sigma_xx, sigma_yy, sigma_xy).
  std::array<Real, 3> mean_stress() const;

  // Nodal loads of a uniform nominal (reference-configuration) stress on the boundary:
  // each boundary edge carries sigma . n ds, split between its two nodes.
  void set_boundary_stress(Real sxx, Real syy, Real sxy);

  // Two frictionless rigid plates y = y_lo (pushing up) and y = y_hi (pushing down) acting on the
  // boundary nodes with penalty stiffness k (Pa: N per m of thickness per m of overlap); their
  // reactions are in plate_force_lo / plate_force_hi (N per m).
  bool plates = false;
  Real plate_lo = 0, plate_hi = 0, plate_k = 0;
  Real plate_force_lo = 0, plate_force_hi = 0;

  // FIRE (physics/fire.hpp) to static equilibrium: until the largest nodal force is below tol
  // or max_iterations. A step that would invert an element is undone and the step halved.
  FireResult relax(Real tol, int max_iterations);
};

}  // namespace grainlab
