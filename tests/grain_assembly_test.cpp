// Deformable grains in contact (physics/grain_assembly.hpp): contact forces balance, and the
// seed 002 square-packing limit: a square lattice of equal grains compacted in uniaxial strain
// keeps one void per cell until all the voids vanish together.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "analysis/voids.hpp"
#include "physics/grain_assembly.hpp"

using namespace grainlab;

namespace {

GrainAssembly square_lattice(int m, double R, int rings, double nu) {
  GrainAssembly a;
  a.Lx = a.Ly = 2 * R * m;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) a.add(DeformableGrain::disk(Vec3((2 * i + 1) * R, (2 * j + 1) * R, 0), R, rings, 0.45e6, nu));
  a.contact_k = 100.0 * 0.45e6;
  a.capture = 1.5 * R / rings;
  return a;
}

}  // namespace

TEST(GrainAssembly, ContactForcesBalanceAndPushOverlappingGrainsApart) {
  // Two grains overlapping by a tenth of a radius across the periodic boundary.
  const double R = 5e-3;
  GrainAssembly a;
  a.Lx = 40e-3;
  a.Ly = 20e-3;
  a.add(DeformableGrain::disk(Vec3(1e-3, 10e-3, 0), R, 4, 0.45e6, 0.34));
  a.add(DeformableGrain::disk(Vec3(40e-3 + 1e-3 - 2 * R + 0.5e-3, 10e-3, 0), R, 4, 0.45e6, 0.34));
  a.contact_k = 100 * 0.45e6;
  a.capture = 0.5 * R / 4;
  a.compute_forces();
  EXPECT_GT(a.contacts, 0u);
  Vec3 total = Vec3::Zero(), on_first = Vec3::Zero();
  for (std::size_t i = 0; i < a.nodes(); ++i) {
    total += a.f[i];
    if (a.grain_of[i] == 0) on_first += a.f[i];
  }
  EXPECT_LT(total.norm(), 1e-9 * on_first.norm());
  EXPECT_GT(on_first.x(), 0.0);  // the first grain is pushed away from the second (its image at -x)
  // Relaxed, they no longer overlap (beyond the penalty's own overlap under no load: none).
  const auto res = a.relax(1e-6 * 0.45e6 * R, 200000);
  ASSERT_TRUE(res.converged);
  EXPECT_LT(a.max_overlap, 1e-9);
}

TEST(GrainAssembly, ASquarePackingCompactsInUniaxialStrainWithOneShrinkingVoidPerCell) {
  // The seed's square-packing limit: one grain in a periodic square cell is a square lattice
  // whose cells stay alike (a larger frictionless lattice shears into staggered rows: below).
  // Compacted by 1% steps of the height at eps_xx = 0 (nu = 0.495: to psi = 0.97; nu = 0.2, whose
  // grain gives up area and so fills the cell slowly: 15 steps), its one void shrinks with
  // A_v = (1 - psi) A_cell (the grain fills the rest: the kinematics behind Eq. 3).
  const double R = 5e-3, E = 0.45e6;
  for (double nu : {0.495, 0.2}) {
    const int steps = nu > 0.49 ? 40 : 15;
    GrainAssembly a = square_lattice(1, R, 6, nu);
    const double cell = R / 50;
    Box box;
    box.dim = 2;
    box.lo = Vec3::Zero();
    box.periodic = {true, true, false};
    VoidOptions o;
    o.cell = cell;
    box.hi = Vec3(a.Lx, a.Ly, 1.0);
    ASSERT_EQ(analyze_polygon_voids(a.polygons(), box, o).count(), 1u);
    double psi = a.packing_fraction(), psi_prev = psi, syy_prev = 0;
    int step = 0;
    for (step = 1; step <= steps && psi < 0.97; ++step) {
      a.compress_to(a.Ly * 0.99);
      const auto res = a.relax(1e-6 * E * R, 400000);
      ASSERT_TRUE(res.converged) << "nu " << nu << " step " << step << " max force " << res.max_force;
      ASSERT_GT(a.min_J(), 0.0);
      box.hi = Vec3(a.Lx, a.Ly, 1.0);
      const VoidStats st = analyze_polygon_voids(a.polygons(), box, o);
      psi = a.packing_fraction();
      const double A = a.Lx * a.Ly;
      const auto s = a.mean_stress();
      EXPECT_GT(psi, psi_prev) << "step " << step;
      EXPECT_LT(s[1], syy_prev) << "step " << step;  // the compression grows
      if (getenv("GRAIN_DEBUG"))
        std::printf("nu %.3f step %d psi %.4f sxx %.4f syy %.4f voids %zu it %d\n", nu, step, psi, s[0] / E, s[1] / E, st.count(), res.iterations);
      EXPECT_EQ(st.count(), 1u) << "step " << step;
      // The raster's void area against the grain's polygon: within a cell width of perimeter.
      EXPECT_NEAR(st.total, (1 - psi) * A, 2 * kPi * R * cell) << "step " << step;
      EXPECT_LT(a.max_overlap, 0.02 * R / 6);
      psi_prev = psi;
      syy_prev = s[1];
      if (psi >= 0.97 || step == steps)
        std::printf("nu %.3f: psi %.4f after %d steps (height %.4f of the initial), sigma_yy %.3f E, sigma_xx %.3f E, A_v/A %.4f\n", nu, psi,
                    step, a.Ly / (2 * R), s[1] / E, s[0] / E, st.total / A);
    }
    if (nu > 0.49) {
      EXPECT_GE(psi, 0.97);
    } else {
      EXPECT_GT(psi, 0.84);
    }
  }
}

TEST(GrainAssembly, AFrictionlessSquareLatticeShearsIntoStaggeredRows) {
  // Three by three frictionless grains (nu = 0.2): the rows slide half a spacing across each
  // other once the vertical contacts carry enough (seed 002's square packing needs its
  // friction): the row of grains 0-2 ends offset from the others by R.
  const double R = 5e-3, E = 0.45e6;
  GrainAssembly a = square_lattice(3, R, 4, 0.2);
  double psi_prev = a.packing_fraction();
  bool staggered = false;
  for (int step = 1; step <= 16 && !staggered; ++step) {
    a.compress_to(a.Ly * 0.99);
    ASSERT_TRUE(a.relax(1e-6 * E * R, 400000).converged);
    EXPECT_GT(a.packing_fraction(), psi_prev);
    psi_prev = a.packing_fraction();
    double c0 = 0, c1 = 0;  // mean x of the first and second rows' centre nodes
    for (int g = 0; g < 3; ++g) {
      c0 += a.x[a.grains[g].node0].x() / 3;
      c1 += a.x[a.grains[g + 3].node0].x() / 3;
    }
    const double shift = std::remainder(c0 - c1, 2 * R);
    staggered = std::abs(std::abs(shift) - R) < 0.2 * R;
  }
  EXPECT_TRUE(staggered);
}
