#pragma once
// ParaView output: VTK XML unstructured grids (.vtu, raw binary appended data, little-endian,
// UInt64 headers) and the .pvd collection that lists them by time. Every snapshot has the blocks
// particles (points with vertex cells), interactions (contacts: line cells between the
// contacting centres, with their forces), walls (polygons), and with bonds, bonds (line cells,
// broken ones flagged) and breaks (the spring network's broken bonds as points); lab tests add
// cracks. docs/paraview.md.
#include <string>
#include <vector>

#include "physics/system.hpp"

namespace grainlab {

// Writes snapshots/<kind>_<step>.vtu for the blocks (particles, interactions, bonds when the
// system has bonds or interfaces, walls, and breaks for the spring network) and returns their
// file names (relative to the snapshot folder).
// crack_label: per broken bond in bond order, its crack index (-1 isolated), if known.
// bonds = false leaves the bonds block out.
std::vector<std::string> write_snapshot(const System& sys, const std::string& folder, std::int64_t index,
                                        const std::vector<int>* crack_label = nullptr, bool bonds = true);

// A crack for display: a disk (3D) or a segment (2D) centred at the contact point x, normal n,
// radius (half-length) `size`; mode 1 tensile, 2 shear (seed 000, crack-monitoring package).
struct CrackShape {
  Vec3 x, n;
  Real size;
  std::uint8_t mode;
  std::uint8_t law;  // 0 contact bond, 1 parallel bond, 2 soft bond, 3 flat joint
  Real time;
  Gid gi, gj;  // the grains it separates (their gap is the crack's opening)
};
// Writes the cracks as one .vtu: 3D disks as 12-sided polygons, 2D segments as lines, with cell
// arrays failure_mode, law, time, id1 and id2 (color by failure_mode to see tensile and shear
// cracks).
// With the system, also `gap`: the current surface gap of the two grains of each crack (m, 0 when
// they overlap), the crack's opening (thickness by gap: seed 000, Figures 17-18).
void write_cracks_vtu(const std::string& path, int dim, const std::vector<CrackShape>& cracks, const System* sys = nullptr);

// Keeps the .pvd series of a run; every add() rewrites the .pvd atomically.
class PvdSeries {
 public:
  explicit PvdSeries(std::string path) : path_(std::move(path)) {}
  void add(double time, const std::vector<std::string>& files);

  struct Entry {
    double time;
    int part;
    std::string file;
  };
  // Checkpoints store the series (core/archive.hpp).
  template <class Ar>
  friend void archive(Ar& ar, Entry& e) {
    ar(e.time, e.part, e.file);
  }
  // The series so far (a checkpoint stores it); write() rewrites the .pvd from it.
  std::vector<Entry>& entries() { return entries_; }
  void write() const;

 private:
  std::string path_;
  std::vector<Entry> entries_;
};

// Builds one .vtu document; arrays are added as raw bytes.
class VtuDocument {
 public:
  void set_points(const std::vector<double>& xyz);  // 3 per point
  void set_cells(const std::vector<std::int64_t>& connectivity, const std::vector<std::int64_t>& offsets,
                 const std::vector<std::uint8_t>& types);
  void point_array(const std::string& name, const std::string& type, int components, const void* data, std::size_t bytes);
  void cell_array(const std::string& name, const std::string& type, int components, const void* data, std::size_t bytes);
  std::string str() const;

 private:
  struct Array {
    std::string name, type;
    int components;
    std::string bytes;
  };
  std::size_t points_ = 0, cells_ = 0;
  Array pts_;
  std::vector<Array> cell_arrays_, point_arrays_, cell_topology_;
};

}  // namespace grainlab
