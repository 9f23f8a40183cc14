#pragma once
// ParaView output: VTK XML unstructured grids (.vtu, raw binary appended data, little-endian,
// UInt64 headers) and the .pvd collection that lists them by time. Every snapshot is three
// blocks: particles (points with vertex cells), interactions (line cells between the contacting
// centres, with their forces) and walls (polygons).
#include <string>
#include <vector>

#include "physics/system.hpp"

namespace grainlab {

// Writes snapshots/<kind>_<step>.vtu for the blocks (particles, interactions, walls, and breaks
// when the system has bonds) and returns their file names (relative to the snapshot folder).
// crack_label: per broken bond in bond order, its crack index (-1 isolated), if known.
std::vector<std::string> write_snapshot(const System& sys, const std::string& folder, std::int64_t index,
                                        const std::vector<int>* crack_label = nullptr);

// A crack for display: a disk (3D) or a segment (2D) centred at the contact point x, normal n,
// radius (half-length) `size`; mode 1 tensile, 2 shear (seed 000, crack-monitoring package).
struct CrackShape {
  Vec3 x, n;
  Real size;
  std::uint8_t mode;
  std::uint8_t law;  // 0 contact bond, 1 parallel bond, 2 soft bond, 3 flat joint
  Real time;
};
// Writes the cracks as one .vtu: 3D disks as 12-sided polygons, 2D segments as lines, with cell
// arrays failure_mode, law and time (color by failure_mode to see tensile and shear cracks).
void write_cracks_vtu(const std::string& path, int dim, const std::vector<CrackShape>& cracks);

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
