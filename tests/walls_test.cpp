// Walls: geometry of plane, segment and cylinder contacts, moving walls, and the wall force as the
// reaction of the particles (Newton's third law; a settled bed weighs on its floor).
#include <gtest/gtest.h>

#include <cmath>

#include "helpers.hpp"
#include "io/scenario.hpp"
#include "lab/runner.hpp"

using namespace grainlab;

namespace {

Wall wall_of(WallType type, Real emod = 1e8) {
  Wall w;
  w.type = type;
  w.material = {emod, 1.0, 0.0, 0.0, 0.0};
  return w;
}

}  // namespace

TEST(Walls, MovingPlaneKicksABallAtRestToTwiceItsSpeed) {
  // A massive wall at speed V hits a ball at rest; elastic and frictionless, the ball leaves at 2V.
  System s = test::open_system(3, {1e8, 1.0, 0.0, 0.0, 0.0});
  Wall w = wall_of(WallType::Plane);
  w.point = Vec3(-2e-3, 0, 0);
  w.normal = Vec3(1, 0, 0);
  w.velocity = Vec3(0.1, 0, 0);
  s.walls.push_back(w);
  s.particles.add(0, Vec3(0, 0, 0), 1e-3, 2650, 3);
  s.neighbor.skin = 0.5e-3;
  s.build_neighbors();
  s.integration.dt = 0.1 * s.critical_time_step();
  s.start();
  for (int n = 0; n < 200000 && s.time < 0.02; ++n) s.advance();
  EXPECT_NEAR(s.particles.v[0].x(), 0.2, 0.2 * 1e-3);
  EXPECT_NEAR(s.particles.v[0].y(), 0.0, 1e-12);
}

TEST(Walls, CylinderContactIsRadialAndForcesBalance) {
  System s = test::open_system(3, {1e8, 1.0, 0.0, 0.0, 0.0});
  Wall w = wall_of(WallType::Cylinder);
  w.point = Vec3(0, 0, -0.01);
  w.axis = Vec3(0, 0, 1);
  w.radius = 5e-3;
  w.height = 0.02;
  s.walls.push_back(w);
  // A ball moving outward along a diagonal, with an axial velocity that the frictionless wall
  // must not change; it bounces back along the same radial line.
  const Vec3 dir = Vec3(1, 1, 0).normalized();
  s.particles.add(0, 3e-3 * dir, 1e-3, 2650, 3);
  s.particles.v[0] = 0.1 * dir + Vec3(0, 0, 0.01);
  s.neighbor.skin = 0.5e-3;
  s.build_neighbors();
  s.integration.dt = 0.1 * s.critical_time_step();
  s.start();
  bool touched = false;
  for (int n = 0; n < 200000 && s.time < 0.03; ++n) {
    s.advance();
    const ContactStats cs = s.contact_stats();
    if (cs.wall_contacts) {
      touched = true;
      // The force on the wall is opposite to the contact force on the ball and radial.
      const Vec3 fw = s.walls[0].force;
      const Vec3 fb = s.particles.f[0];
      EXPECT_LT((fw + fb).norm(), 1e-12 * fw.norm());
      EXPECT_LT(std::abs(fw.normalized().dot(dir) - 1.0), 1e-9);
    }
  }
  EXPECT_TRUE(touched);
  EXPECT_NEAR(s.particles.v[0].dot(dir), -0.1, 1e-4);
  EXPECT_NEAR(s.particles.v[0].z(), 0.01, 1e-12);
}

TEST(Walls, ShrinkingCylinderSqueezesInward) {
  System s = test::open_system(3, {1e8, 1.0, 0.0, 0.0, 0.0});
  Wall w = wall_of(WallType::Cylinder);
  w.point = Vec3(0, 0, -0.01);
  w.axis = Vec3(0, 0, 1);
  w.radius = 4e-3;
  w.radial_velocity = -0.05;
  s.walls.push_back(w);
  s.particles.add(0, Vec3(2.9e-3, 0, 0), 1e-3, 2650, 3);
  s.neighbor.skin = 0.5e-3;
  s.build_neighbors();
  s.integration.dt = 0.1 * s.critical_time_step();
  s.start();
  for (int n = 0; n < 100000 && s.time < 0.01; ++n) s.advance();
  // Hit by a wall moving inward at 0.05 m/s, the ball leaves at 0.1 m/s towards the axis.
  EXPECT_NEAR(s.particles.v[0].x(), -0.1, 1e-4);
}

TEST(Walls, SegmentEndPointContactIsAlongTheLineFromTheEnd) {
  System s = test::open_system(2, {1e8, 1.0, 0.0, 0.0, 0.0});
  Wall w = wall_of(WallType::Segment);
  w.p1 = Vec3(-0.01, 0, 0);
  w.p2 = Vec3(0, 0, 0);
  s.walls.push_back(w);
  // A disk heading straight at the end point p2 along a 45-degree line.
  const Vec3 dir = Vec3(1, 1, 0).normalized();
  s.particles.add(0, 3e-3 * dir, 1e-3, 2650, 2);
  s.particles.v[0] = -0.1 * dir;
  s.neighbor.skin = 0.5e-3;
  s.build_neighbors();
  s.integration.dt = 0.1 * s.critical_time_step();
  s.start();
  for (int n = 0; n < 200000 && s.time < 0.045; ++n) s.advance();
  EXPECT_NEAR(s.particles.v[0].dot(dir), 0.1, 1e-4);       // reflected along the same line
  EXPECT_NEAR(s.particles.v[0].dot(Vec3(-dir.y(), dir.x(), 0)), 0.0, 1e-10);
}

TEST(Walls, SettledBedWeighsOnItsFloor) {
  // 2D bed in a bin with frictionless sides: at equilibrium the floor carries the whole weight.
  const Scenario sc = parse_scenario(R"(
[scenario]
dimension = 2
[domain]
lo = [-0.001, -0.002]
hi = [0.021, 0.05]
[particles]
density = 2650.0
[particles.cloud]
count = 120
diameter_lo = 1.0e-3
diameter_up = 1.5e-3
region_lo = [0.0, 0.0]
region_hi = [0.02, 0.04]
[contact]
emod = 1.0e7
krat = 1.5
fric = 0.3
dn = 0.5
[[walls]]
name = "floor"
type = "segment"
p1 = [0.0, 0.0]
p2 = [0.02, 0.0]
emod = 1.0e7
dn = 0.5
[[walls]]
type = "segment"
p1 = [0.0, 0.0]
p2 = [0.0, 0.045]
emod = 1.0e7
[[walls]]
type = "segment"
p1 = [0.02, 0.0]
p2 = [0.02, 0.045]
emod = 1.0e7
[integration]
gravity = [0.0, -9.81]
local_damping = 0.5
safety = 0.5
[run]
steps = 400000
ratio_limit = 1.0e-3
)",
                                     "bed.toml");
  RunOptions opt;
  opt.write_outputs = false;
  System s;
  const auto summary = run_scenario(sc, opt, &s);
  EXPECT_EQ(summary["stop_reason"], "equilibrium");
  double weight = 0;
  for (Real m : s.particles.mass) weight += m * 9.81;
  const Vec3 floor = s.walls[0].force;
  EXPECT_NEAR(-floor.y() / weight, 1.0, 0.01) << "floor " << floor.transpose() << " weight " << weight;
  // Side walls are frictionless: they carry only horizontal forces.
  EXPECT_NEAR(s.walls[1].force.y(), 0.0, 1e-12 * weight);
  EXPECT_NEAR(s.walls[1].force.x() + s.walls[2].force.x(), 0.0, 0.01 * weight);
}

namespace grainlab {
namespace {

TEST(Walls, AFinitePlatenTouchesOnlyGrainsWhoseCentresProjectInsideIt) {
  Wall w = Wall::plane("platen", 0, Vec3(0, 0, 0), Vec3::UnitY(), WallMaterial{1e9, 1, 0, 0, 0});
  w.tangent = Vec3::UnitX();
  w.half_width = 1.0;
  w.half_depth = 0.5;
  Real d;
  Vec3 n, vs;
  EXPECT_TRUE(w.nearest(Vec3(0.9, 0.1, 0.4), d, n, vs));
  EXPECT_DOUBLE_EQ(d, 0.1);
  EXPECT_FALSE(w.nearest(Vec3(1.1, 0.1, 0.0), d, n, vs));   // beyond the width (x)
  EXPECT_FALSE(w.nearest(Vec3(0.0, 0.1, -0.6), d, n, vs));  // beyond the depth (z = normal x tangent, sign aside)
  EXPECT_TRUE(w.nearest(Vec3(1.1, 0.1, 0.0), d, n, vs, false));  // the neighbour search still sees it
  w.half_width = 0.0;
  w.half_depth = 0.0;
  EXPECT_TRUE(w.nearest(Vec3(100.0, 0.1, 100.0), d, n, vs));  // unbounded
}

}  // namespace
}  // namespace grainlab
