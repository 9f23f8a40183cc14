#pragma once
// Microstructural properties of a material (seed 000, mpListMicroStrucProps): grain size and
// packing, contacts, bonds. See docs/genesis/material_genesis.md.
#include <cstdint>
#include <vector>

#include "measure/regions.hpp"
#include "physics/system.hpp"

namespace grainlab {

struct GsdBin {
  Real diameter;        // upper edge of the bin (m)
  Real percent_passing; // percent of grain volume with diameter <= this
};

struct MicroStructure {
  std::size_t grains = 0;                 // mp_nGN
  Real d_avg = 0.0, d_50 = 0.0;           // average (by number) and median (by volume) diameter (m)
  Real phi_v_avg = 0.0, phi_v_50 = 0.0;   // vessel resolution: smallest vessel dimension / diameter
  Real porosity = 0.0;                    // measurement-based (the measurement region)
  Real wall_porosity = 0.0;               // 1 - grain volume / vessel volume
  Real overlap_max = 0.0, overlap_min = 0.0, overlap_avg = 0.0;  // overlap / min(R_i, R_j) over overlapping pairs
  std::size_t overlapping_pairs = 0;
  std::size_t linear_contacts = 0, linear_grain_grain = 0, linear_grain_wall = 0;  // active pair-law and wall contacts
  std::size_t contact_bonds = 0, parallel_bonds = 0, soft_bonds = 0;  // intact bonds by law
  std::size_t flat_joint_contacts = 0, flat_joint_elements = 0, flat_joint_bonds = 0;  // interfaces, elements, bonded elements
  std::size_t flat_joint_types[3] = {0, 0, 0};  // interfaces installed bonded, gapped, slit
  std::size_t flat_joint_face_overlaps = 0;     // pairs of overlapping faces (0: a valid microstructure)
  Real flat_joint_rbar_min = 0.0, flat_joint_rbar_max = 0.0;  // interface radii (m)
  std::size_t interfaces = 0;             // interfaces in the store (any state)
  Real bond_coordination_number = 0.0;    // c_b = 2 (bonds) / grains
  std::vector<GsdBin> gsd;
};

// vessel_min_dimension: smallest vessel dimension (m); vessel_volume: its volume (m^3, 2D: area
// x unit thickness).
MicroStructure measure_microstructure(const System& sys, const Region& region, Real vessel_min_dimension,
                                      Real vessel_volume, int gsd_bins = 20);

}  // namespace grainlab
