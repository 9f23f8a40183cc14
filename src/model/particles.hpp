#pragma once
// Particle store: structure of arrays, indexed densely by local index 0..size()-1.
//
// Hot arrays (touched every step by the integrator and the force kernels) are kept apart from
// cold bookkeeping. Every particle has a stable global id (gid); spatial re-sorting permutes all
// arrays together and keeps the gid with its particle, so interactions that carry history are keyed
// by gid pairs and survive re-ordering (and, later, migration between MPI ranks).
#include <cstdint>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

// Fixity flags (PFC: "ball fix velocity/spin"): a fixed degree of freedom keeps the velocity it
// has and ignores forces.
enum FixFlags : std::uint8_t {
  kFixNone = 0,
  kFixVelocityX = 1u << 0,
  kFixVelocityY = 1u << 1,
  kFixVelocityZ = 1u << 2,
  kFixVelocity = kFixVelocityX | kFixVelocityY | kFixVelocityZ,
  kFixSpin = 1u << 3,
  // Not a fixity: the particle is a ghost, a copy a decomposed part holds of a particle another
  // part owns (parallel/decomposition.hpp). Its interactions count in the part's virial by half
  // (with an owned partner) or not at all (with a ghost), and it adds no kinetic term.
  kGhostParticle = 1u << 4,
};

struct ParticleStore {
  // Whether the rotational arrays (w, t, q, inertia, inv_inertia) are held. A store of point
  // particles (the spring-network model, System::rotation false) leaves them empty: 120 bytes a
  // particle. Readers that may meet either use spin(), moment(), orientation() and
  // moment_of_inertia(), which give zero (identity) for a point particle.
  bool rotational = true;

  // --- hot: integrator and force kernels
  std::vector<Vec3> x;       // position (m)
  std::vector<Vec3> v;       // velocity (m/s)
  std::vector<Vec3> w;       // angular velocity (rad/s), world frame [rotational]
  std::vector<Vec3> f;       // force of the current step, contacts + body forces (N)
  std::vector<Vec3> t;       // torque of the current step (N m) [rotational]
  std::vector<Real> radius;  // (m)
  std::vector<Real> inv_mass;     // (1/kg); 0 for infinite mass
  std::vector<Real> inv_inertia;  // (1/(kg m^2)); spheres and disks are isotropic [rotational]
  std::vector<std::uint8_t> fix;  // FixFlags
  std::vector<std::uint8_t> type; // particle type: index into the interaction laws' parameter tables

  // --- cold
  std::vector<Quat> q;       // orientation (integrated from w; used by output and by bonds) [rotational]
  std::vector<Real> mass;    // (kg)
  std::vector<Real> inertia; // (kg m^2) [rotational]
  std::vector<Gid> gid;
  std::vector<Vec3> x0;      // position when the specimen was made (the undeformed state)
  std::vector<std::int32_t> body;  // body the particle belongs to (a filler grain), -1 for none

  std::size_t size() const { return x.size(); }

  Vec3 spin(std::size_t i) const { return rotational ? w[i] : Vec3::Zero(); }
  Vec3 moment(std::size_t i) const { return rotational ? t[i] : Vec3::Zero(); }
  Quat orientation(std::size_t i) const { return rotational ? q[i] : Quat::Identity(); }
  Real moment_of_inertia(std::size_t i) const { return rotational ? inertia[i] : 0.0; }

  // Releases the rotational arrays (false) or gives every particle zero spin, identity
  // orientation and zero inertia (true, from a store without them).
  void set_rotational(bool on);

  // Appends one particle at rest. Mass and inertia come from the density and the dimension:
  // 3D sphere m = rho 4/3 pi r^3, I = 2/5 m r^2; 2D disk of unit thickness m = rho pi r^2,
  // I = 1/2 m r^2.
  std::size_t add(Gid id, const Vec3& pos, Real r, Real density, int dim);
  // Appends a point particle of the given mass: no rotational inertia (the spring-network model).
  std::size_t add_point(Gid id, const Vec3& pos, Real r, Real mass);

  // Reorders every array so that new index k holds old particle order[k].
  void permute(const std::vector<std::uint32_t>& order);

  // Resizes every per-particle array consistently (used by readers that fill arrays directly).
  void resize(std::size_t n);
  // Appends particle k of `from` (every array this store holds; zero spin if `from` has none).
  void append_from(const ParticleStore& from, std::size_t k);
};

// Mass and moment of inertia of one grain of radius r and density rho in dimension dim.
Real grain_mass(Real r, Real rho, int dim);
Real grain_inertia(Real mass, Real r, int dim);
Real grain_volume(Real r, int dim);

}  // namespace grainlab
