#pragma once
// Measurement regions (PFC's measurement spheres, boxes, and cylinders): porosity from the exact volume of
// the grains inside the region (grains cut by its boundary count by the part inside), and the
// coordination number of the grains whose centres are inside. See docs/outputs.md.
#include <string>
#include <vector>

#include "core/types.hpp"
#include "physics/system.hpp"

namespace grainlab {

struct Region {
  std::string name;
  bool sphere = false;    // otherwise an axis-aligned box
  bool cylinder = false;  // 3D: a cylinder about the z-axis through center, radius, z in [lo.z, hi.z)
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  Vec3 center = Vec3::Zero();
  Real radius = 0.0;
  int dim = 3;

  Real volume() const;  // area x unit thickness in 2D
  bool contains(const Vec3& x) const;
  // Volume (area in 2D) of a grain of radius r at x that lies inside the region.
  Real grain_volume_inside(const Vec3& x, Real r) const;
};

struct RegionMeasure {
  Real porosity = 0.0;
  Real solid_volume = 0.0;
  Real coordination_number = 0.0;  // mean contacts (grain-grain and grain-wall) per grain inside
  std::size_t grains = 0;          // grains whose centres are inside
  std::size_t links = 0;           // their contacts (the coordination number's numerator)
};

// Of a decomposed part, its own grains only (the parts' solid volumes, grains and links add up
// to the whole system's).
RegionMeasure measure_region(const Region& region, const System& sys, const std::vector<std::uint32_t>& contacts);

// Exact geometric pieces, exposed for tests.
Real disk_rect_area(Real cx, Real cy, Real r, Real x0, Real y0, Real x1, Real y1);
Real sphere_box_volume(const Vec3& c, Real r, const Vec3& lo, const Vec3& hi);
Real sphere_sphere_volume(Real d, Real r1, Real r2);
Real disk_disk_area(Real d, Real r1, Real r2);
// Volume of a sphere (centre c, radius r) inside a cylinder about the z-axis through `base`,
// z in [base.z, base.z + height]; numerical in z (relative error below 1e-9).
Real sphere_cylinder_volume(const Vec3& c, Real r, const Vec3& base, Real radius, Real height);

}  // namespace grainlab
