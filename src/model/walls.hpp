#pragma once
// Walls: rigid boundaries that do not obey the laws of motion. They move with a prescribed
// velocity (which a servo-controller may change every step) and interact only with particles,
// through the linear contact model with the wall's own effective modulus (fistPkg mv_emod),
// stiffness ratio and friction (frictionless by default).
//
//  - Plane: an infinite plane through `point` with unit `normal`; particles live on the side the
//    normal points to (a half-space boundary). In 2D it is an infinite line. A plane may be made
//    finite (a platen of width w and depth d): half_width > 0 bounds it along the unit `tangent`,
//    half_depth > 0 along normal x tangent; a grain touches it only while its centre projects
//    inside that rectangle (strip in 2D).
//  - Segment (2D): the segment p1-p2, two-sided; contact with the nearest point of the segment,
//    end points included.
//  - Cylinder (3D): the inner surface of a circular cylinder of `radius` about the axis through
//    `point` along unit `axis`, spanning [0, height] along the axis from `point`; particles live
//    inside. Its radius may change at `radial_velocity` (a servo-controlled confining wall).
//  - Sphere (3D): the inner surface of a sphere of `radius` about `point`; particles live inside.
//    Its radius may change at `radial_velocity` (the spherical material vessel).
#include <string>
#include <utility>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

enum class WallType { Plane, Segment, Cylinder, Sphere };

struct WallMaterial {
  Real emod = 0.0;  // effective modulus E* (Pa), fistPkg mv_emod
  Real krat = 1.0;  // stiffness ratio kappa* = kn / ks
  Real fric = 0.0;  // friction coefficient mu
  Real dn = 0.0;    // normal critical-damping ratio of the contact dashpot
  Real ds = 0.0;    // shear critical-damping ratio of the contact dashpot
};

struct Wall {
  std::string name;
  Gid gid = 0;
  WallType type = WallType::Plane;
  Vec3 point = Vec3::Zero();   // plane point / cylinder base point
  Vec3 normal = Vec3::UnitZ(); // plane normal
  Vec3 p1 = Vec3::Zero();      // segment end points
  Vec3 p2 = Vec3::Zero();
  Vec3 axis = Vec3::UnitZ();   // cylinder axis (unit)
  Real radius = 0.0;           // cylinder or sphere radius (m)
  Real height = 0.0;           // cylinder length along the axis (m); 0 = infinite
  Vec3 tangent = Vec3::UnitX();  // plane: in-plane direction of the width
  Real half_width = 0.0;       // plane: half extent along tangent (m); 0 = unbounded
  Real half_depth = 0.0;       // plane: half extent along normal x tangent (m); 0 = unbounded
  Vec3 velocity = Vec3::Zero();      // translation velocity (m/s)
  Real radial_velocity = 0.0;        // cylinder, sphere: d(radius)/dt (m/s)
  WallMaterial material;

  // Force and moment (about the origin) exerted on the wall by the particles during the current
  // step (N, N m). A servo reads it; the wall itself does not move in response.
  Vec3 force = Vec3::Zero();
  Vec3 moment = Vec3::Zero();

  void advance(Real dt);

  // A plane wall through `point` with unit `normal` (towards the particles).
  static Wall plane(std::string name, Gid gid, const Vec3& point, const Vec3& normal, const WallMaterial& m) {
    Wall w;
    w.name = std::move(name);
    w.gid = gid;
    w.type = WallType::Plane;
    w.point = point;
    w.normal = normal;
    w.material = m;
    return w;
  }

  // Nearest contact geometry of a sphere centred at x: returns the signed distance from the wall
  // surface to x along `n` (n points from the wall towards the particle) and the velocity of the
  // wall surface at the nearest point. Returns false when x is outside the wall's extent (beyond
  // a cylinder's ends) and clip_extent is set.
  bool nearest(const Vec3& x, Real& distance, Vec3& n, Vec3& surface_velocity, bool clip_extent = true) const;
};

}  // namespace grainlab
