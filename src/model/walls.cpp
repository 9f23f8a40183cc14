#include "model/walls.hpp"

#include <algorithm>
#include <cmath>

namespace grainlab {

void Wall::advance(Real dt) {
  point += velocity * dt;
  p1 += velocity * dt;
  p2 += velocity * dt;
  if (type == WallType::Cylinder || type == WallType::Sphere) radius += radial_velocity * dt;
}

bool Wall::nearest(const Vec3& x, Real& distance, Vec3& n, Vec3& surface_velocity, bool clip_extent) const {
  switch (type) {
    case WallType::Plane: {
      n = normal;
      const Vec3 rel = x - point;
      distance = rel.dot(normal);
      surface_velocity = velocity;
      if (clip_extent && half_width > 0 && std::abs(rel.dot(tangent)) > half_width) return false;
      if (clip_extent && half_depth > 0 && std::abs(rel.dot(normal.cross(tangent))) > half_depth) return false;
      return true;
    }
    case WallType::Segment: {
      const Vec3 e = p2 - p1;
      const Real len2 = e.squaredNorm();
      Real s = len2 > 0 ? (x - p1).dot(e) / len2 : 0.0;
      s = std::clamp(s, 0.0, 1.0);
      const Vec3 c = p1 + s * e;
      const Vec3 d = x - c;
      distance = d.norm();
      if (distance > 0) {
        n = d / distance;
      } else {
        n = Vec3(-e.y(), e.x(), 0.0).normalized();
      }
      surface_velocity = velocity;
      return true;
    }
    case WallType::Cylinder: {
      const Vec3 rel = x - point;
      const Real along = rel.dot(axis);
      if (clip_extent && height > 0 && (along < 0 || along > height)) return false;
      const Vec3 radial = rel - along * axis;
      const Real rr = radial.norm();
      // Particles live inside: n points inward, from the wall surface towards the axis.
      n = rr > 0 ? Vec3(-radial / rr) : Vec3(axis.unitOrthogonal());
      distance = radius - rr;
      // The surface moves outward (against n) at radial_velocity.
      surface_velocity = velocity - radial_velocity * n;
      return true;
    }
    case WallType::Sphere: {
      const Vec3 rel = x - point;
      const Real rr = rel.norm();
      n = rr > 0 ? Vec3(-rel / rr) : Vec3(Vec3::UnitZ());
      distance = radius - rr;
      surface_velocity = velocity - radial_velocity * n;
      return true;
    }
  }
  return false;
}

}  // namespace grainlab
