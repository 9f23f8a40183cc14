// The deformable grain of seed 002 (physics/neo_hookean.hpp, physics/deformable_grain.hpp):
// forces are the energy's gradient, the mesh passes the patch test, a grain under a small
// uniaxial stress gives back E and nu (plane strain), and a grain squeezed between plates to
// half its diameter neither inverts an element nor tangles its boundary.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "physics/deformable_grain.hpp"

using namespace grainlab;

TEST(NeoHookean, ForcesAreMinusTheEnergyGradientAndInversionIsRefused) {
  const NeoHookean m = NeoHookean::from_e_nu(0.45e6, 0.34);
  const Vec3 X0(0, 0, 0), X1(1e-3, 0.1e-3, 0), X2(0.2e-3, 0.9e-3, 0);
  const TriangleRef ref = TriangleRef::of(X0, X1, X2);
  ASSERT_GT(ref.area, 0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> d(-0.2e-3, 0.2e-3);
  for (int trial = 0; trial < 20; ++trial) {
    Vec3 x[3] = {X0 + Vec3(d(rng), d(rng), 0), X1 + Vec3(d(rng), d(rng), 0), X2 + Vec3(d(rng), d(rng), 0)};
    const TriangleResult r = neo_hookean_triangle(m, ref, x[0], x[1], x[2]);
    if (!(r.J > 0)) continue;
    for (int q = 0; q < 3; ++q)
      for (int a = 0; a < 2; ++a) {
        const double h = 1e-9;
        Vec3 xp[3] = {x[0], x[1], x[2]}, xm[3] = {x[0], x[1], x[2]};
        xp[q][a] += h;
        xm[q][a] -= h;
        const double ep = neo_hookean_triangle(m, ref, xp[0], xp[1], xp[2]).energy;
        const double em = neo_hookean_triangle(m, ref, xm[0], xm[1], xm[2]).energy;
        const double scale = m.mu * 1e-3;  // a force of the order mu x length
        EXPECT_NEAR(r.f[q][a], -(ep - em) / (2 * h), 1e-6 * scale) << trial << " node " << q << " axis " << a;
      }
    // Equilibrium of the element: the forces sum to zero.
    EXPECT_NEAR((r.f[0] + r.f[1] + r.f[2]).norm(), 0.0, 1e-12 * m.mu * 1e-3);
  }
  // The reference state carries nothing; an inverted triangle has infinite energy and no force.
  const TriangleResult rest = neo_hookean_triangle(m, ref, X0, X1, X2);
  EXPECT_NEAR(rest.energy, 0.0, 1e-20);
  EXPECT_NEAR(rest.f[1].norm(), 0.0, 1e-12);
  const TriangleResult inv = neo_hookean_triangle(m, ref, X0, X2, X1);
  EXPECT_TRUE(std::isinf(inv.energy));
  EXPECT_LT(inv.J, 0);
  // Small strain: uniaxial plane-strain stretch eps gives sigma_xx = (lambda + 2 mu) eps.
  const double eps = 1e-6;
  const TriangleResult s = neo_hookean_triangle(m, ref, X0, X1 + Vec3(eps * X1.x(), 0, 0), X2 + Vec3(eps * X2.x(), 0, 0));
  EXPECT_NEAR(s.stress[0] / ((m.lambda + 2 * m.mu) * eps), 1.0, 1e-5);
  EXPECT_NEAR(s.stress[1] / (m.lambda * eps), 1.0, 1e-5);
}

TEST(DeformableGrain, TheDiskMeshFillsItsPolygonAndPassesThePatchTest) {
  const DeformableGrain g = DeformableGrain::disk(Vec3(1e-3, 2e-3, 0), 5e-3, 6, 0.45e6, 0.34);
  EXPECT_EQ(g.nodes(), 1u + 3u * 6u * 7u);  // 1 + sum of 6k
  EXPECT_EQ(g.tri.size(), 6u * 36u);
  EXPECT_EQ(g.boundary.size(), 36u);
  for (const TriangleRef& r : g.ref) EXPECT_GT(r.area, 0);
  EXPECT_NEAR(g.reference_area(), g.area(), 1e-15);
  // The 36-gon's area: (n / 2) R^2 sin(2 pi / n).
  EXPECT_NEAR(g.area(), 18 * 25e-6 * std::sin(2 * kPi / 36), 1e-15);
  EXPECT_FALSE(g.boundary_self_intersects());
  // Patch test: under an affine map every interior node is in equilibrium.
  DeformableGrain h = g;
  const double F[2][2] = {{1.03, 0.02}, {-0.01, 0.96}};
  for (std::size_t i = 0; i < h.nodes(); ++i) {
    const Vec3 X = h.X[i];
    h.x[i] = Vec3(F[0][0] * X.x() + F[0][1] * X.y(), F[1][0] * X.x() + F[1][1] * X.y(), 0.0);
  }
  h.compute_forces();
  std::vector<bool> on_boundary(h.nodes(), false);
  for (auto b : h.boundary) on_boundary[b] = true;
  double fmax_interior = 0, fmax_boundary = 0;
  for (std::size_t i = 0; i < h.nodes(); ++i) {
    double& fmax = on_boundary[i] ? fmax_boundary : fmax_interior;
    fmax = std::max(fmax, h.f[i].norm());
  }
  EXPECT_LT(fmax_interior, 1e-10 * fmax_boundary) << fmax_interior << " vs " << fmax_boundary;
  const Mat3 G = h.displacement_gradient();
  EXPECT_NEAR(G(0, 0), 0.03, 1e-12);
  EXPECT_NEAR(G(0, 1), 0.02, 1e-12);
  EXPECT_NEAR(G(1, 1), -0.04, 1e-12);
}

class GrainCalibration : public ::testing::TestWithParam<double> {};

TEST_P(GrainCalibration, ASmallUniaxialStressGivesBackEAndNu) {
  const double E = 0.45e6, nu = GetParam(), R = 5e-3;
  DeformableGrain g = DeformableGrain::disk(Vec3::Zero(), R, 6, E, nu);
  const double Ep = NeoHookean::plane_strain_modulus(E, nu), p = 1e-4 * Ep;
  g.set_boundary_stress(0.0, -p, 0.0);  // compression along y
  const auto res = g.relax(1e-9 * p * R, 400000);
  ASSERT_TRUE(res.converged) << res.iterations << " iterations, max force " << res.max_force;
  const Mat3 G = g.displacement_gradient();
  const double eyy = G(1, 1), exx = G(0, 0);
  // Plane strain: E' = p / |eps_yy|, nu' = -eps_xx / eps_yy; then nu = nu' / (1 + nu'),
  // E = E' (1 - nu^2).
  const double nup = -exx / eyy, nu_m = nup / (1 + nup), E_m = p / -eyy * (1 - nu_m * nu_m);
  EXPECT_NEAR(E_m / E, 1.0, 0.10);
  EXPECT_NEAR(nu_m / nu, 1.0, 0.10);
  // The homogeneous solution is exact on the mesh: the recovered constants are far closer.
  EXPECT_NEAR(E_m / E, 1.0, 2e-3);
  EXPECT_NEAR(nu_m / nu, 1.0, 2e-3);
  const auto s = g.mean_stress();
  EXPECT_NEAR(s[1] / -p, 1.0, 2e-3);
  EXPECT_NEAR(s[0] / p, 0.0, 2e-3);
  std::printf("nu %.3f: E %.5g Pa (%.3f%%), nu %.5f (%.3f%%), %d FIRE iterations\n", nu, E_m, 100 * (E_m / E - 1), nu_m,
              100 * (nu_m / nu - 1), res.iterations);
}

INSTANTIATE_TEST_SUITE_P(Seed002, GrainCalibration, ::testing::Values(0.495, 0.34, 0.20));

class GrainSqueeze : public ::testing::TestWithParam<double> {};

TEST_P(GrainSqueeze, SqueezedToHalfItsDiameterItNeitherInvertsNorTangles) {
  const double E = 0.45e6, nu = GetParam(), R = 5e-3;
  DeformableGrain g = DeformableGrain::disk(Vec3::Zero(), R, 4, E, nu);
  g.plates = true;
  g.plate_k = 200.0 * E;
  const double A0 = g.reference_area();
  const int increments = 25;
  double force = 0;
  for (int k = 1; k <= increments; ++k) {
    const double half = R * (1.0 - 0.5 * k / increments);  // to half the diameter
    g.plate_lo = -half;
    g.plate_hi = half;
    const auto res = g.relax(1e-7 * E * R, 200000);
    ASSERT_TRUE(res.converged) << "increment " << k << ": " << res.iterations << " iterations, max force " << res.max_force;
    ASSERT_GT(g.min_J(), 0.0) << "increment " << k;
    ASSERT_FALSE(g.boundary_self_intersects()) << "increment " << k;
    // The plates push equally (the grain is in equilibrium) and harder as it is squeezed.
    EXPECT_NEAR(g.plate_force_lo, g.plate_force_hi, 1e-6 * g.plate_force_hi + 1e-12);
    EXPECT_GE(g.plate_force_hi, force);
    force = g.plate_force_hi;
  }
  const double J = g.area() / A0;
  std::printf("nu %.3f squeezed to 50%%: min J %.3f, area ratio %.4f, plate force %.4g N/m (= %.3g E R)\n", nu, g.min_J(), J, force,
              force / (E * R));
  EXPECT_GT(g.min_J(), 0.05);
  if (nu > 0.49) {
    EXPECT_NEAR(J, 1.0, 0.05);  // nearly incompressible: the area is kept
  } else {
    EXPECT_LT(J, 0.97);  // compressible: it loses area
  }
}

INSTANTIATE_TEST_SUITE_P(Seed002, GrainSqueeze, ::testing::Values(0.495, 0.20));
