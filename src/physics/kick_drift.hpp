#pragma once
// The first half kick and the drift of System::kick_drift, 8 particles at a time with AVX-512
// where the CPU has it.
//
// Lane k holds particle i0 + k. Each lane does the IEEE operations of the scalar pass
// (System::KickPass::kick, then the drift and `turned`, small_angle.hpp) in the same order, its
// branches as mask selects; the quaternion product is Eigen's, in the order of its SSE2 kernel for
// doubles (Geometry_SIMD.h), which the scalar pass runs. A lane whose turn is not small (h^2 >=
// 1e-6) or whose turned orientation is not within 1e-6 of unit length takes the scalar `turned`.
// So positions, velocities, spins and orientations are the scalar pass's bit for bit.
#include <cstddef>
#include <cstdint>

#include "core/types.hpp"

namespace grainlab {

struct KickDriftArgs {
  Real h = 0.0;   // dt / 2
  Real dt = 0.0;
  bool damp = false;  // add the damping force (and moment) of the last force evaluation
  bool spin = false;  // rotational particles with rotation: kick the spins, turn the orientations
  const std::uint8_t* fix = nullptr;
  const Real* inv_mass = nullptr;
  const Real* inv_inertia = nullptr;
  const Real* radius = nullptr;
  const Vec3* f = nullptr;
  const Vec3* t = nullptr;
  const Vec3* fd = nullptr;
  const Vec3* td = nullptr;
  const Vec3* x_build = nullptr;
  Vec3* v = nullptr;
  Vec3* w = nullptr;
  Vec3* x = nullptr;
  Quat* q = nullptr;
};

// The drift's checks over the particles done: the largest squared displacement since the build,
// and whether a value was not finite or a particle moved more than half its radius.
struct DriftChecks {
  Real disp2 = 0.0;
  bool bad = false, fast = false;
};

// Whether kick_drift8 can run here (an AVX-512 build on a CPU that has it).
bool kick_drift_vector();

// Particles i0 .. i0 + 7; folds their checks into `c`.
void kick_drift8(const KickDriftArgs& a, std::size_t i0, DriftChecks& c);

}  // namespace grainlab
