#pragma once
// LAMMPS data files (read_data / write_data format) for bonded point-particle specimens:
// header counts and box, Masses, Atoms (atom style "bond": atom-ID molecule-ID atom-type x y z,
// or "bpm/sphere": atom-ID molecule-ID atom-type diameter density x y z, optional image flags),
// and Bonds (bond-ID bond-type atom-1 atom-2). grainlab writes style "bond" with full precision.
#include <cstdint>
#include <istream>
#include <string>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct LammpsAtom {
  std::int64_t id = 0, molecule = 0;
  int type = 1;
  Vec3 x = Vec3::Zero();
  Real diameter = 1.0, density = 1.0;  // bpm/sphere only
};

struct LammpsBond {
  std::int64_t id = 0;
  int type = 1;
  std::int64_t a = 0, b = 0;  // atom ids
};

struct LammpsData {
  std::string title;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Ones();
  std::string atom_style = "bond";
  int atom_types = 1, bond_types = 1;
  std::vector<Real> masses;  // per atom type (index type-1)
  std::vector<LammpsAtom> atoms;
  std::vector<LammpsBond> bonds;
};

// Throws InputError naming the file and line on malformed input.
LammpsData read_lammps_data(const std::string& path);
// The same from a stream; `path` names it in messages (InputError for anything malformed).
LammpsData parse_lammps_data(std::istream& in, const std::string& path);
std::string lammps_data_text(const LammpsData& d);
void write_lammps_data(const std::string& path, const LammpsData& d);

}  // namespace grainlab
