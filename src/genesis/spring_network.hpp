#pragma once
// Specimens of the spring-network bonded-particle model (seed 001, sections 2.1-2.2):
//  1. random packing of N point particles of diameter d at volume fraction phi (64%) in a periodic
//     cube, overlaps removed (genesis/packing.hpp);
//  2. optional composite mesostructure: a separate packing of N_g monodisperse spheres at phi_g is
//     scaled to the box and overlaid; particles inside a sphere are filler ("grain", type 1, body =
//     grain index), the others binder (type 0);
//  3. a bond between every pair closer than the bond cutoff (1.5 d), r_eq = r_0 = initial distance,
//     except between particles of two different grains; classes BB, BG, GG.
// Or the particles and bonds come from a LAMMPS data file (atom type 1 binder, 2 grain; bond type
// 1 BB, 2 BG, 3 GG; molecule id = grain index + 1, 0 for binder).
#include <array>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "genesis/packing.hpp"
#include "io/lammps_data.hpp"
#include "physics/system.hpp"

namespace grainlab {

struct SpringNetworkSpec {
  std::size_t particles = 0;       // N
  Real volume_fraction = 0.64;     // phi
  Real mass = 1.0;                 // m
  Real diameter = 1.0;             // d
  Real bond_cutoff = 1.5;          // bonds between pairs closer than this (d)
  Real pair_cutoff = 0.95;         // r_c (d)
  std::size_t grains = 0;          // N_g; 0: bulk binder
  Real grain_volume_fraction = 0.64;
  std::array<SpringBond::Params, 3> bond{};  // BB, BG, GG
  std::array<SpringPair::Params, 3> pair{};  // BB, BG, GG
  Real plastic_stretch = 0.05;     // eps_pd (analysis)
  int packing_iterations = 20000;
  Real packing_overlap = 1e-2;     // stop when overlaps are below this fraction of d
  std::string data_file;           // read the specimen from this LAMMPS data file instead
  std::array<int, 3> replicate{1, 1, 1};  // copies of the periodic specimen along x, y, z
};

// Tiles a periodic network nx x ny x nz times (LAMMPS's replicate): copy c = (cx, cy, cz) of
// particle k is at x_k + (cx Lx, cy Ly, cz Lz) with gid k + N (cx + nx (cy + ny cz)); a bond
// joins its ends in the copies that keep its nearest-image vector, so every copy has the bonds,
// lengths r_0, classes and states of the original, and bonds across the original's faces join
// neighbouring copies. Grain bodies are numbered per copy. Every bond must be shorter than half
// the replicated box (RunError otherwise).
void replicate_network(System& sys, const std::array<int, 3>& counts);

struct SpringNetworkInfo {
  std::size_t particles = 0, binder_particles = 0, grain_particles = 0, grains = 0;
  std::array<std::size_t, 3> bonds{0, 0, 0};  // BB, BG, GG
  Real bonds_per_particle = 0.0;   // 2 (bonds) / N
  Real box_length = 0.0;           // (d)
  Real filler_fraction = 0.0;      // fraction of particles that are filler
  Real grain_radius = 0.0;         // R_g after scaling (d)
  Real particles_per_grain = 0.0;  // mean
  std::size_t min_particles_per_grain = 0, max_particles_per_grain = 0;
  std::vector<Vec3> grain_centres; // (d)
  Packing packing;                 // the particle packing (iterations, overlaps, pressure)
  Packing grain_packing;
  BondBalance bond_ends;           // which end evaluates each bond (balance_bond_ends)
};

// Builds the system (point particles, SpringPair law over types {binder, grain}, bonds with their
// class parameters, periodic box) and reports what it made.
System make_spring_network(const SpringNetworkSpec& spec, Rng& rng, SpringNetworkInfo& info);

// The system as a LAMMPS data file (atom style bond), and back.
LammpsData to_lammps_data(const System& sys, const std::string& title);

// Index of the grain containing x (nearest centre within radius R, periodic), or -1.
int grain_of(const Vec3& x, const std::vector<Vec3>& centres, Real radius, Real box_length);

}  // namespace grainlab
