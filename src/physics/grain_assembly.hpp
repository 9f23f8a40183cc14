#pragma once
// Many deformable grains (physics/deformable_grain.hpp) in a periodic rectangular cell: the
// soft-granular assemblies of seed 002. Grains touch through node-to-segment penalty contact
// (every boundary node of a grain against the boundary segments of the others and of its own
// periodic images, both ways, minimum image; at a corner along the bisector) with Coulomb
// friction; the cell is compacted in uniaxial strain (eps_xx = 0) by an affine shortening of
// its height, each increment relaxed to static equilibrium by FIRE.
// docs/models/deformable_grain.md.
#include <array>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "core/types.hpp"
#include "physics/deformable_grain.hpp"

namespace grainlab {

struct GrainAssembly {
  NeoHookean material;
  Real density = 1000.0;
  Real Lx = 1.0, Ly = 1.0;     // the periodic cell [0, Lx) x [0, Ly)
  Real contact_k = 0.0;        // penalty stiffness (Pa: N per m of thickness per m of overlap)
  Real capture = 0.0;          // deepest overlap a node is pushed back from (m); deeper ones are missed
  // Coulomb friction at the contacts: a tangential spring of stiffness friction_k (Pa; 0: the
  // normal penalty's) from the material point of the segment where the node first touched (or
  // last slipped), capped at mu times the normal force; the anchor slides when the cap is reached.
  Real mu = 0.0, friction_k = 0.0;

  std::vector<Vec3> X, x, v, f;
  std::vector<Vec3> load;  // external nodal forces (N per m), zero unless set
  std::vector<Real> mass;
  std::vector<Triangle> tri;
  std::vector<TriangleRef> ref;
  struct Grain {
    std::uint32_t node0 = 0, nodes = 0;
    std::vector<std::uint32_t> boundary;  // global node indices, counter-clockwise
  };
  std::vector<Grain> grains;
  std::vector<std::uint32_t> grain_of;  // per node

  // Appends a grain (its mesh and material must match the assembly's).
  void add(const DeformableGrain& g);
  std::size_t nodes() const { return x.size(); }

  // Element and contact forces into f; returns the energy (J per m; +inf if an element inverted).
  Real compute_forces();
  Real min_J() const;
  FireResult relax(Real tol, int max_iterations);

  // Uniaxial-strain compaction: the cell height becomes new_Ly and every node moves with the
  // affine map y -> y new_Ly / Ly (x unchanged).
  void compress_to(Real new_Ly);
  // psi: the grains' current area (their boundary polygons) over the cell's.
  Real packing_fraction() const;
  // The cell's mean Cauchy stress (1 / A_cell) sum_e A_e sigma_e: (xx, yy, xy), Pa.
  std::array<Real, 3> mean_stress() const;
  // Per grain: the area-weighted mean sigma_yy of its elements.
  std::vector<Real> grain_stress_yy() const;
  // The boundary polygons, each unwrapped around its first node and shifted so that the node
  // lies in the cell (for rasterisation).
  std::vector<std::vector<Vec3>> polygons() const;

  // Contacts found in the last compute_forces (node-segment pairs with overlap).
  std::size_t contacts = 0, sliding = 0;  // sliding: at the Coulomb limit
  Real max_overlap = 0;  // deepest overlap of the last compute_forces (m)

  // The friction anchors: per contact (node, other grain), the segment and its parameter where
  // the tangential spring is attached. Contacts that open are forgotten.
  struct Anchor {
    std::uint32_t a = 0, b = 0;  // the segment's nodes
    Real t = 0.0;
  };
  std::unordered_map<std::uint64_t, Anchor> anchors;
};

}  // namespace grainlab
