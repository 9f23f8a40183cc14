#pragma once
// Virial sums of a block of interactions, sum over pairs of r (x) f, held in scalars that the
// compiler keeps in registers. Each adds its terms in the order of the calls, so a block's sum is
// the same whichever kernel (scalar or vector) produced the forces.
#include <cstdint>

#include "core/types.hpp"
#include "model/particles.hpp"

namespace grainlab {

// The share of an interaction's virial that a decomposed part counts: half for each end it owns
// (a ghost is owned by another part, which counts the other half).
inline Real virial_share(std::uint8_t fix_i, std::uint8_t fix_j) {
  return 0.5 * (((fix_i & kGhostParticle) ? 0 : 1) + ((fix_j & kGhostParticle) ? 0 : 1));
}

// A block's virial sum r (x) f in nine scalars, which the compiler keeps in registers (a local
// Eigen Mat3 is summed through memory: a store-to-load chain per term).
struct VirialSum {
  Real xx = 0, xy = 0, xz = 0, yx = 0, yy = 0, yz = 0, zx = 0, zy = 0, zz = 0;
  void add(const Vec3& r, const Vec3& f) {
    xx += r.x() * f.x();
    xy += r.x() * f.y();
    xz += r.x() * f.z();
    yx += r.y() * f.x();
    yy += r.y() * f.y();
    yz += r.y() * f.z();
    zx += r.z() * f.x();
    zy += r.z() * f.y();
    zz += r.z() * f.z();
  }
  Mat3 matrix() const {
    Mat3 m;
    m << xx, xy, xz, yx, yy, yz, zx, zy, zz;
    return m;
  }
};

// The same for central forces (f parallel to r), whose virial is symmetric: six sums.
struct CentralVirialSum {
  Real xx = 0, yy = 0, zz = 0, xy = 0, xz = 0, yz = 0;
  void add(const Vec3& r, const Vec3& f) {
    xx += r.x() * f.x();
    yy += r.y() * f.y();
    zz += r.z() * f.z();
    xy += r.x() * f.y();
    xz += r.x() * f.z();
    yz += r.y() * f.z();
  }
  Mat3 matrix() const {
    Mat3 m;
    m << xx, xy, xz, xy, yy, yz, xz, yz, zz;
    return m;
  }
};

}  // namespace grainlab
