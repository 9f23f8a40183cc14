// Void segmentation and statistics (seed 002) on geometries with known answers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "analysis/voids.hpp"
#include "core/rng.hpp"

using namespace grainlab;

namespace {

Box periodic_box(const Vec3& L, int dim) {
  Box b;
  b.dim = dim;
  b.lo = Vec3::Zero();
  b.hi = L;
  b.periodic = {true, true, dim == 3};
  return b;
}

// Square lattice of m x m equal disks of radius r at spacing s (centres at the cell corners).
VoidStats square_lattice(int m, Real s, Real r, Real h) {
  std::vector<Vec3> c;
  std::vector<Real> rad;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) {
      c.push_back(Vec3(i * s, j * s, 0));
      rad.push_back(r);
    }
  VoidOptions o;
  o.cell = h;
  return analyze_voids(c, rad, periodic_box(Vec3(m * s, m * s, 1), 2), 2, o);
}

// Void area of one cell of the square lattice with s/2 < r < s/sqrt(2): the cell minus four
// quarter disks plus the halves of the four lenses counted twice.
Real lattice_void_area(Real s, Real r) {
  const Real lens = 2 * r * r * std::acos(s / (2 * r)) - 0.5 * s * std::sqrt(4 * r * r - s * s);
  return s * s - kPi * r * r + 2 * lens;
}

// A solid mask with elliptical holes: centre (cx, cy), semi-axes a (major), b, major axis at
// angle theta from the y axis.
struct Ellipse {
  Real cx, cy, a, b, theta;
};
std::vector<std::uint8_t> mask_with_holes(int nx, int ny, Real h, const std::vector<Ellipse>& holes) {
  std::vector<std::uint8_t> m(static_cast<std::size_t>(nx) * ny, 1);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Real x = (i + 0.5) * h, y = (j + 0.5) * h;
      for (const Ellipse& e : holes) {
        // Minimum image in a periodic nx h by ny h box.
        Real dx = x - e.cx, dy = y - e.cy;
        dx -= nx * h * std::round(dx / (nx * h));
        dy -= ny * h * std::round(dy / (ny * h));
        // Major axis direction (sin theta, cos theta): theta from y.
        const Real u = dx * std::sin(e.theta) + dy * std::cos(e.theta);
        const Real v = dx * std::cos(e.theta) - dy * std::sin(e.theta);
        if ((u * u) / (e.a * e.a) + (v * v) / (e.b * e.b) < 1.0) m[static_cast<std::size_t>(j) * nx + i] = 0;
      }
    }
  return m;
}

}  // namespace

TEST(Voids, SquareLatticeHasOneVoidPerCellUntilAllVanishTogether) {
  // The seed's square-packing limit: overlapping disks on a square lattice close one interstice
  // per cell; compressing the lattice uniformly shrinks every void at the same rate, the count
  // stays at one per cell, and all vanish together at s = sqrt(2) r.
  const int m = 8;
  const Real r = 1.0;
  for (Real ratio : {0.52, 0.56, 0.60, 0.64, 0.69}) {  // r / s
    const Real s = r / ratio;
    const VoidStats v = square_lattice(m, s, r, s / 80);
    EXPECT_EQ(v.count(), static_cast<std::size_t>(m * m)) << "r/s = " << ratio;
    const Real exact = lattice_void_area(s, r);
    // The areas converge as the voids are resolved (at r/s = 0.69 a void is a few cells).
    const Real tol = ratio < 0.61 ? 0.02 : 0.5;
    for (const VoidShape& vs : v.voids) {
      EXPECT_NEAR(vs.size / exact, 1.0, tol) << "r/s = " << ratio;
      EXPECT_FALSE(vs.percolating);
      if (ratio < 0.61) {
        EXPECT_NEAR(vs.aspect_ratio, 1.0, 0.02);  // four-fold symmetric
      }
    }
    // Every void the same: the lattice shrinks them all at the same rate.
    for (const VoidShape& vs : v.voids) EXPECT_EQ(vs.cells, v.voids[0].cells);
  }
  EXPECT_EQ(square_lattice(m, r / 0.72, r, r / 0.72 / 80).count(), 0u);  // past s = sqrt(2) r: fully dense
  // Disks that do not touch leave one connected void that wraps the periodic box.
  const VoidStats open = square_lattice(m, 2.5, r, 2.5 / 40);
  ASSERT_EQ(open.count(), 1u);
  EXPECT_TRUE(open.voids[0].percolating);
}

TEST(Voids, EllipticalVoidsHaveTheirAreaAspectRatioAndOrientation) {
  const Real h = 1.0;
  const std::vector<Ellipse> holes = {{100, 100, 30, 10, 30 * kPi / 180}, {250, 220, 24, 12, 75 * kPi / 180},
                                      {260, 80, 20, 20, 0}};
  const auto mask = mask_with_holes(400, 300, h, holes);
  const VoidStats v = analyze_void_mask(mask, {400, 300, 1}, Vec3(h, h, 1), Vec3::Zero(), {true, true, false}, 2, 4, 0.0);
  ASSERT_EQ(v.count(), 3u);
  // Voids come in the order of their first cell (row by row from y = 0).
  const VoidShape* byc[3] = {nullptr, nullptr, nullptr};
  for (const VoidShape& s : v.voids)
    for (int e = 0; e < 3; ++e)
      if ((s.centroid - Vec3(holes[e].cx, holes[e].cy, 0)).norm() < 2.0) byc[e] = &s;
  for (int e = 0; e < 3; ++e) {
    ASSERT_NE(byc[e], nullptr) << e;
    const Ellipse& el = holes[e];
    EXPECT_NEAR(byc[e]->size / (kPi * el.a * el.b), 1.0, 0.02) << e;
    EXPECT_NEAR(byc[e]->aspect_ratio / (el.a / el.b), 1.0, 0.02) << e;
    EXPECT_NEAR(byc[e]->equivalent_radius, std::sqrt(el.a * el.b), 0.02 * std::sqrt(el.a * el.b)) << e;
  }
  EXPECT_NEAR(byc[0]->orientation_deg, 30.0, 0.6);
  EXPECT_NEAR(byc[1]->orientation_deg, 75.0, 1.5);
  EXPECT_NEAR(v.void_fraction * 400 * 300, v.total, 1e-9);
}

TEST(Voids, AVoidSplitByThePeriodicBoundaryIsOneVoid) {
  const Real h = 1.0;
  // An ellipse centred on the corner of the box: four pieces in the raw grid.
  const auto mask = mask_with_holes(200, 160, h, {{0.0, 0.0, 25, 12, 40 * kPi / 180}});
  const VoidStats per = analyze_void_mask(mask, {200, 160, 1}, Vec3(h, h, 1), Vec3::Zero(), {true, true, false}, 2, 4, 0.0);
  ASSERT_EQ(per.count(), 1u);
  EXPECT_NEAR(per.voids[0].size / (kPi * 25 * 12), 1.0, 0.02);
  EXPECT_NEAR(per.voids[0].aspect_ratio, 25.0 / 12.0, 0.04);
  EXPECT_NEAR(per.voids[0].orientation_deg, 40.0, 0.8);
  const Vec3 c = per.voids[0].centroid;  // at the corner, wrapped into the box
  EXPECT_LT(std::min(c.x(), 200 - c.x()), 0.5);
  EXPECT_LT(std::min(c.y(), 160 - c.y()), 0.5);
  // The same grid with bounded axes: four voids.
  const VoidStats bounded = analyze_void_mask(mask, {200, 160, 1}, Vec3(h, h, 1), Vec3::Zero(), {false, false, false}, 2, 4, 0.0);
  EXPECT_EQ(bounded.count(), 4u);
}

TEST(Voids, TwoVoidsJoinedByAThinChannelAreOneAndScreeningCountsSmallOnes) {
  const Real h = 1.0;
  auto mask = mask_with_holes(200, 100, h, {{50, 50, 20, 20, 0}, {150, 50, 20, 20, 0}, {100, 90, 2, 2, 0}});
  const auto count = [&](int conn, Real a_min) {
    return analyze_void_mask(mask, {200, 100, 1}, Vec3(h, h, 1), Vec3::Zero(), {true, true, false}, 2, conn, a_min);
  };
  EXPECT_EQ(count(4, 0.0).count(), 3u);
  // Screening: the small hole (about 12 cells) is below a_min = 50.
  const VoidStats s = count(4, 50.0);
  EXPECT_EQ(s.count(), 2u);
  EXPECT_EQ(s.screened, 1u);
  // A one-cell-wide channel along y = 50 joins the two large voids.
  for (int i = 70; i <= 130; ++i) mask[50 * 200 + i] = 0;
  EXPECT_EQ(count(4, 50.0).count(), 1u);
  // A diagonal chain of cells joins them only through corners: one void with 8-connectivity,
  // two with 4.
  for (int i = 70; i <= 130; ++i) mask[50 * 200 + i] = 1;
  for (int k = 0; k <= 60; ++k) mask[static_cast<std::size_t>(50 + k % 2) * 200 + 70 + k] = 0;  // a staircase
  EXPECT_EQ(count(4, 50.0).count(), 2u);
  EXPECT_EQ(count(8, 50.0).count(), 1u);
}

TEST(Voids, CountsDoNotDependOnTheGridOrigin) {
  // A disordered assembly whose features the grid resolves (a jittered square lattice of
  // polydisperse overlapping disks: every contact overlaps by at least 0.058 s, six cells):
  // shifting every grain by half a cell (the grid by minus half a cell) leaves the labelling
  // unchanged. (Random overlapping disks make necks of any thinness, which a grid resolves only
  // down to its cell: there the count depends on the origin at every resolution.)
  Rng rng(12);
  std::vector<Vec3> c;
  std::vector<Real> r;
  const int m = 10;
  const Real s = 1.0;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) {
      c.push_back(Vec3((i + rng.uniform(-0.02, 0.02)) * s, (j + rng.uniform(-0.02, 0.02)) * s, 0));
      r.push_back(0.56 * s * rng.uniform(0.98, 1.02));
    }
  VoidOptions o;
  o.cell = s / 100;
  const Box box = periodic_box(Vec3(m * s, m * s, 1), 2);
  const VoidStats a = analyze_voids(c, r, box, 2, o);
  for (Vec3& x : c) x += Vec3(0.5 * o.cell, 0.5 * o.cell, 0);
  const VoidStats b = analyze_voids(c, r, box, 2, o);
  EXPECT_EQ(a.count(), static_cast<std::size_t>(m * m));
  EXPECT_EQ(a.count(), b.count());
  EXPECT_NEAR(a.total / b.total, 1.0, 0.01);
  // Each void keeps its size to within a few cells of its boundary.
  std::vector<Real> sa, sb;
  for (const auto& v : a.voids) sa.push_back(v.size);
  for (const auto& v : b.voids) sb.push_back(v.size);
  std::sort(sa.begin(), sa.end());
  std::sort(sb.begin(), sb.end());
  for (std::size_t k = 0; k < sa.size() && k < sb.size(); ++k) EXPECT_NEAR(sa[k] / sb[k], 1.0, 0.03);
}

TEST(Voids, SimpleCubicSpheresCloseOneVoidPerCellIn3D) {
  // Spheres at the corners of cubes of edge s with s / sqrt(2) < r < s sqrt(3) / 2: the faces are
  // closed and one cavity remains at each cube centre; below, the cavities join through the faces.
  const int m = 4;
  const Real r = 1.0;
  auto lattice = [&](Real s, int conn) {
    std::vector<Vec3> c;
    std::vector<Real> rad;
    for (int k = 0; k < m; ++k)
      for (int j = 0; j < m; ++j)
        for (int i = 0; i < m; ++i) {
          c.push_back(Vec3(i, j, k) * s);
          rad.push_back(r);
        }
    VoidOptions o;
    o.cell = s / 30;
    o.connectivity = conn;
    return analyze_voids(c, rad, periodic_box(Vec3::Constant(m * s), 3), 3, o);
  };
  const VoidStats closed = lattice(r / 0.75, 6);
  EXPECT_EQ(closed.count(), static_cast<std::size_t>(m * m * m));
  for (const VoidShape& v : closed.voids) EXPECT_NEAR(v.aspect_ratio, 1.0, 0.03);
  EXPECT_EQ(lattice(r / 0.75, 26).count(), static_cast<std::size_t>(m * m * m));
  const VoidStats open = lattice(r / 0.65, 6);
  ASSERT_EQ(open.count(), 1u);
  EXPECT_TRUE(open.voids[0].percolating);
}

TEST(Voids, DensityHistogramIntegratesToOne) {
  const std::vector<Real> x = {0.1, 0.2, 0.25, 0.7, 0.9, 1.5};
  const auto p = density_histogram(x, 0.0, 1.0, 4);
  Real integral = 0;
  for (Real v : p) integral += v * 0.25;
  EXPECT_NEAR(integral, 1.0, 1e-12);
  EXPECT_NEAR(p[0], 2.0 / 5.0 / 0.25, 1e-12);  // 0.1 and 0.2 of the five values in [0, 1]
}
