#pragma once
// Reads back the VTK XML files grainlab writes (io/vtu.hpp): unstructured grids with raw appended
// data and UInt64 block headers, and .pvd collections. The report draws its specimen pictures
// from them, so `grainlab report DIR` needs nothing but the run folder.
#include <cstdint>
#include <string>
#include <vector>

namespace grainlab {

struct VtuArray {
  std::string name;
  int components = 1;
  std::vector<double> values;  // every type converted to double (ids up to 2^53 are exact)
};

struct VtuGrid {
  std::vector<double> points;  // 3 per point
  std::vector<std::int64_t> connectivity, offsets;
  std::vector<std::uint8_t> types;
  std::vector<VtuArray> point_data, cell_data;
  std::size_t num_points() const { return points.size() / 3; }
  std::size_t num_cells() const { return offsets.size(); }
  // The named array, or null.
  const VtuArray* point(const std::string& name) const;
  const VtuArray* cell(const std::string& name) const;
  // Point indices of cell c.
  std::pair<std::int64_t, std::int64_t> cell_range(std::size_t c) const {
    return {c == 0 ? 0 : offsets[c - 1], offsets[c]};
  }
};

// The file's bytes, or InputError naming it ("cannot read this <what>").
std::string read_or_refuse(const std::string& path, const char* what);

// InputError naming the file when it is missing, not a VTU of this layout, or truncated.
VtuGrid read_vtu(const std::string& path);
// The same for the file's bytes (`name` goes into the messages).
VtuGrid parse_vtu(const std::string& text, const std::string& name);

struct PvdDataSet {
  double time = 0;
  int part = 0;
  std::string file;  // relative to the .pvd's folder
};
std::vector<PvdDataSet> read_pvd(const std::string& path);
std::vector<PvdDataSet> parse_pvd(const std::string& text, const std::string& name);

}  // namespace grainlab
