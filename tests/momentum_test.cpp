// Oblique frictional collision of two spinning balls, no walls, no damping: linear and angular
// momentum (orbital + spin, about the origin) are conserved to round-off.
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.hpp"
#include "core/small_angle.hpp"
#include "helpers.hpp"

using namespace grainlab;

TEST(Momentum, ObliqueFrictionalCollisionConservesAngularMomentum) {
  for (int dim : {3, 2}) {
    const double R1 = 1e-3, R2 = 1.4e-3, rho = 2650;
    System s = test::open_system(dim, {1e8, 1.5, 0.4, 0.0, 0.0});
    s.particles.add(0, Vec3(-2e-3, 0.3e-3, dim == 3 ? 0.2e-3 : 0.0), R1, rho, dim);
    s.particles.add(1, Vec3(1.5e-3, -0.5e-3, 0.0), R2, rho, dim);
    s.particles.v[0] = Vec3(0.3, 0.02, dim == 3 ? -0.01 : 0.0);
    s.particles.v[1] = Vec3(-0.2, 0.0, 0.0);
    s.particles.w[0] = dim == 3 ? Vec3(10, -40, 80) : Vec3(0, 0, 80);
    s.particles.w[1] = dim == 3 ? Vec3(-30, 5, -20) : Vec3(0, 0, -20);
    s.neighbor.skin = 0.5e-3;
    s.build_neighbors();
    s.integration.dt = 0.05 * s.critical_time_step();
    s.start();
    const Vec3 L0 = s.angular_momentum(), P0 = s.linear_momentum();
    const Vec3 w0 = s.particles.w[0];
    bool touched = false, slid = false;
    for (int n = 0; n < 20000; ++n) {
      s.advance();
      const ContactStats cs = s.contact_stats();
      touched |= cs.particle_contacts > 0;
      slid |= cs.sliding > 0;
    }
    ASSERT_TRUE(touched) << "the balls must collide";
    EXPECT_TRUE(slid) << "the collision should exercise the Coulomb limit";
    EXPECT_GT((s.particles.w[0] - w0).norm(), 1.0) << "friction must change the spin";
    const Vec3 L1 = s.angular_momentum(), P1 = s.linear_momentum();
    std::printf("dim %d: relative change of angular momentum %.2e, linear momentum %.2e\n", dim,
                (L1 - L0).norm() / L0.norm(), (P1 - P0).norm() / P0.norm());
    EXPECT_LT((L1 - L0).norm() / L0.norm(), 1e-10) << "dim " << dim;
    EXPECT_LT((P1 - P0).norm() / P0.norm(), 1e-12) << "dim " << dim;
  }
}

TEST(Rotation, TheStepTurnEqualsTheExactQuaternionOfTheAngle) {
  // turned() (core/small_angle.hpp: series below h = 1e-3, library above, Newton renormalisation)
  // against Eigen's AngleAxis quaternion of angle |w| dt about w, for random spins from 1e-3 to
  // 1e5 rad/s and turns per step from 1e-12 to 0.2 rad (both branches): within 4e-16 per step,
  // and of unit length.
  Rng rng(3);
  for (int k = 0; k < 20000; ++k) {
    const Vec3 axis = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)).normalized();
    const double wn = std::pow(10.0, rng.uniform(-3, 5)), dt = std::pow(10.0, rng.uniform(-12, std::log10(0.2))) / wn;
    const Vec3 w = wn * axis;
    const Quat q = Quat(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)).normalized();
    const Quat exact = (Quat(Eigen::AngleAxis<double>(wn * dt, axis)) * q).normalized();
    const Quat got = turned(q, w, w.squaredNorm(), dt);
    ASSERT_LT((got.coeffs() - exact.coeffs()).cwiseAbs().maxCoeff(), 4e-16) << "|w| " << wn << " dt " << dt;
    ASSERT_NEAR(got.squaredNorm(), 1.0, 5e-16);  // 2 ulps
  }
  // A non-unit orientation (as a specimen file may hold) is brought to unit length exactly.
  const Quat big(2.0, 0.0, 0.0, 0.0);
  EXPECT_NEAR(turned(big, Vec3(0, 0, 1), 1.0, 1e-6).norm(), 1.0, 1e-15);
}

TEST(Rotation, AFreeSpinningSphereTurnsByItsSpinTimesTheElapsedTime) {
  // 2 x 10^5 steps of a free sphere spinning at 1500 rad/s about a tilted axis: the orientation is
  // the exact rotation by |w| t (about 2.4 turns) to 1e-11, and still of unit length to 1e-15 (the
  // renormalisation does not let round-off drift the length).
  System s = test::open_system(3, {1e8, 1.5, 0.4, 0.0, 0.0});
  s.particles.add(0, Vec3::Zero(), 1e-3, 2650.0, 3);
  const Vec3 axis = Vec3(1.0, -2.0, 0.5).normalized();
  s.particles.w[0] = 1500.0 * axis;
  s.build_neighbors();
  s.integration.dt = 5e-8;
  s.start();
  const int steps = 200000;
  for (int n = 0; n < steps; ++n) s.advance();
  const Quat exact(Eigen::AngleAxis<double>(1500.0 * steps * 5e-8, axis));
  const Quat got = s.particles.q[0];
  const double sign = got.dot(exact) < 0 ? -1.0 : 1.0;
  EXPECT_LT((sign * got.coeffs() - exact.coeffs()).cwiseAbs().maxCoeff(), 1e-11);
  EXPECT_NEAR(got.squaredNorm(), 1.0, 1e-15);
  EXPECT_EQ(s.particles.w[0], 1500.0 * axis);  // no torque: the spin is unchanged
}
