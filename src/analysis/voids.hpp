#pragma once
// Void population of an assembly (seed 002, section 3 and Appendix B; docs/analysis/voids.md):
// the space between the grains is rasterised on a grid, its connected components (periodic
// axes wrap) are the voids, voids smaller than a_min are screened, and each void gets its size
// (area in 2D, volume in 3D), equivalent radius, aspect ratio and orientation from the second
// moments of its cells. Works on any assembly: disks or spheres, 2D or 3D, periodic or bounded.
#include <array>
#include <cstdint>
#include <vector>

#include "core/types.hpp"
#include "model/box.hpp"

namespace grainlab {

struct VoidOptions {
  Real cell = 0.0;       // grid spacing (m); <= 0: a tenth of the smallest grain radius
  int connectivity = 0;  // 2D: 4 (edges) or 8 (edges and corners); 3D: 6 (faces) or 26; 0: 4 / 6
  Real a_min = 0.0;      // voids smaller than this (m^2 in 2D, m^3 in 3D) are screened
  bool keep_labels = false;  // fill VoidStats::labels (a picture of the labelled voids)
};

struct VoidShape {
  Real size = 0.0;               // area (2D) or volume (3D)
  Real equivalent_radius = 0.0;  // sqrt(A / pi) or cbrt(3 V / (4 pi))
  Real aspect_ratio = 1.0;       // sqrt(largest / smallest eigenvalue of the second moments)
  Real orientation_deg = 0.0;    // angle of the major axis from the loading axis (y in 2D, z in 3D), [0, 90]
  Vec3 centroid = Vec3::Zero();  // wrapped into the box
  std::size_t cells = 0;
  bool percolating = false;      // connected to its own periodic image (wraps the box): moments undefined
};

struct VoidStats {
  std::vector<VoidShape> voids;  // the counted voids, in the order of their first cell
  std::size_t screened = 0;      // components smaller than a_min
  Real total = 0.0;              // A_v: total size of the counted voids
  Real mean = 0.0;               // a_v = A_v / N_v
  Real void_fraction = 0.0;      // all void cells / all cells (screened voids included)
  std::array<int, 3> n{1, 1, 1}; // cells per axis
  Vec3 cell = Vec3::Zero();      // cell edge per axis (the box length over the count)
  int connectivity = 0;
  // With keep_labels, per cell (the mask's order): the index of its void in `voids`,
  // kSolidCell or kScreenedCell.
  std::vector<std::int32_t> labels;
  static constexpr std::int32_t kSolidCell = -1, kScreenedCell = -2;
  std::size_t count() const { return voids.size(); }  // N_v
};

// Voids of a solid mask on a regular grid (cell (i, j, k) at index (k n_y + j) n_x + i; nonzero
// = solid), cell edges h, lower corner `origin`.
VoidStats analyze_void_mask(const std::vector<std::uint8_t>& solid, const std::array<int, 3>& n, const Vec3& h,
                            const Vec3& origin, const std::array<bool, 3>& periodic, int dim, int connectivity,
                            Real a_min, bool keep_labels = false);

// Rasterises disks (dim 2, in the x-y plane) or spheres on the box (a cell is solid when its
// centre lies inside a grain; periodic axes wrap) and analyses the mask.
VoidStats analyze_voids(const std::vector<Vec3>& centres, const std::vector<Real>& radii, const Box& box, int dim,
                        const VoidOptions& opt);

// The solid mask alone (for the convergence study and the tests).
std::vector<std::uint8_t> rasterise_grains(const std::vector<Vec3>& centres, const std::vector<Real>& radii,
                                           const Box& box, int dim, const std::array<int, 3>& n);

// The solid mask of 2D polygons (deformable grains: their boundary loops) on the box's grid: a
// cell is solid when its centre lies inside a polygon (even-odd rule); periodic axes wrap, so a
// polygon may extend past the box.
std::vector<std::uint8_t> rasterise_polygons(const std::vector<std::vector<Vec3>>& polygons, const Box& box,
                                             const std::array<int, 3>& n);
// Voids of an assembly of 2D polygons (as analyze_voids for disks); opt.cell must be positive.
VoidStats analyze_polygon_voids(const std::vector<std::vector<Vec3>>& polygons, const Box& box, const VoidOptions& opt);

// Histogram as a probability density over [lo, hi] with `bins` equal bins (integrates to 1 over
// the values inside the range).
std::vector<Real> density_histogram(const std::vector<Real>& values, Real lo, Real hi, int bins);

}  // namespace grainlab
