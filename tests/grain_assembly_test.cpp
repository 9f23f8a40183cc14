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

TEST(GrainAssembly, AThreeByThreeSquareLatticeCompactsAlikeWithAndWithoutFriction) {
  // Nine equal grains (nu = 0.2) in a periodic cell, compacted 16 steps of 1% (psi 0.785 to
  // 0.85): every cell stays alike (the rows aligned, the grains' areas equal, one void per cell),
  // frictionless and with the seed's mu = 0.2. (Before contacts at corners were pushed along the
  // bisector, a vertex meeting a vertex got a sideways push of tan 7.5 degrees of its normal
  // force and the frictionless lattice sheared into staggered rows at psi 0.835.)
  const double R = 5e-3, E = 0.45e6;
  for (double mu : {0.0, 0.2}) {
    GrainAssembly a = square_lattice(3, R, 4, 0.2);
    a.mu = mu;
    Box box;
    box.dim = 2;
    box.lo = Vec3::Zero();
    box.periodic = {true, true, false};
    VoidOptions o;
    o.cell = R / 40;
    for (int step = 1; step <= 16; ++step) {
      a.compress_to(a.Ly * 0.99);
      const auto res = a.relax(1e-6 * E * R, 400000);
      ASSERT_TRUE(res.converged) << "mu " << mu << " step " << step << " max force " << res.max_force;
      double c0 = 0, c1 = 0;
      for (int g = 0; g < 3; ++g) {
        c0 += a.x[a.grains[g].node0].x() / 3;
        c1 += a.x[a.grains[g + 3].node0].x() / 3;
      }
      EXPECT_LT(std::abs(std::remainder(c0 - c1, 2 * R)), 1e-3 * R) << "mu " << mu << " step " << step;
      const auto polys = a.polygons();
      std::vector<double> areas;
      for (const auto& poly : polys) areas.push_back(polygon_area(poly));
      const auto [lo, hi] = std::minmax_element(areas.begin(), areas.end());
      EXPECT_LT(*hi - *lo, 1e-5 * *hi) << "mu " << mu << " step " << step;  // FIRE stops at forces of 1e-6 E R
      box.hi = Vec3(a.Lx, a.Ly, 1.0);
      EXPECT_EQ(analyze_polygon_voids(polys, box, o).count(), 9u) << "mu " << mu << " step " << step;
      if (mu > 0) {
        EXPECT_EQ(a.sliding, 0u) << "step " << step;  // alike cells: nothing to slide
      }
    }
    std::printf("3 x 3 lattice, mu %.1f: psi %.4f after 16 steps, sigma_yy %.4f E\n", mu, a.packing_fraction(), a.mean_stress()[1] / E);
  }
}

TEST(GrainAssembly, FrictionIsATangentialSpringCappedAtMuTimesTheNormalForce) {
  // Grain A rests on grain B overlapping by 0.1 mm; the first contact sets the anchor. Moving A
  // sideways by delta along B's flat top: a small delta is resisted in proportion (stick), a
  // large one by mu times the normal force (sliding).
  const double R = 5e-3, E = 0.45e6;
  GrainAssembly base;
  base.Lx = base.Ly = 100e-3;
  base.add(DeformableGrain::disk(Vec3(40e-3, 50e-3, 0), R, 4, E, 0.34));
  // B turned by half a facet (7.5 degrees of its 24-gon) so that its top is a flat facet: A's
  // lowest node presses on it and the contact normal is vertical (a rigid turn leaves B unstressed).
  DeformableGrain b = DeformableGrain::disk(Vec3(40e-3, 50e-3 - 2 * R + 0.1e-3, 0), R, 4, E, 0.34);
  const Vec3 c = b.x[0];
  const double turn = kPi / 24;
  for (Vec3& q : b.x) {
    const Vec3 r = q - c;
    q = c + Vec3(std::cos(turn) * r.x() - std::sin(turn) * r.y(), std::sin(turn) * r.x() + std::cos(turn) * r.y(), 0.0);
  }
  base.add(b);
  base.contact_k = 100 * E;
  base.capture = 0.5 * R / 4;
  base.mu = 0.2;
  base.compute_forces();
  ASSERT_GT(base.contacts, 0u);
  auto force_on_a = [](const GrainAssembly& g) {
    Vec3 F = Vec3::Zero();
    for (std::size_t i = 0; i < g.nodes(); ++i)
      if (g.grain_of[i] == 0) F += g.f[i];
    return F;
  };
  const Vec3 F0 = force_on_a(base);
  EXPECT_GT(F0.y(), 0.0);                      // pushed up, off B
  EXPECT_NEAR(F0.x(), 0.0, 1e-9 * F0.y());     // no tangential force before any slip
  auto shifted = [&](double delta) {
    GrainAssembly g = base;
    for (std::size_t i = 0; i < g.nodes(); ++i)
      if (g.grain_of[i] == 0) g.x[i].x() += delta;
    g.compute_forces();
    return g;
  };
  const GrainAssembly s1 = shifted(1e-8), s2 = shifted(2e-8), big = shifted(2e-4);
  const Vec3 F1 = force_on_a(s1), F2 = force_on_a(s2), Fb = force_on_a(big);
  EXPECT_LT(F1.x(), 0.0);  // opposes the motion
  EXPECT_EQ(s1.sliding, 0u);
  EXPECT_NEAR(F2.x() / F1.x(), 2.0, 1e-3);  // a spring
  EXPECT_EQ(big.sliding, big.contacts);
  EXPECT_LT(Fb.x(), 0.0);
  EXPECT_NEAR(-Fb.x() / Fb.y(), 0.2, 1e-9);  // the Coulomb cap
}
