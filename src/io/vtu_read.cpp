#include "io/vtu_read.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <type_traits>

#include "core/error.hpp"
#include "io/atomic_file.hpp"

namespace grainlab {

const VtuArray* VtuGrid::point(const std::string& name) const {
  for (const VtuArray& a : point_data)
    if (a.name == name) return &a;
  return nullptr;
}
const VtuArray* VtuGrid::cell(const std::string& name) const {
  for (const VtuArray& a : cell_data)
    if (a.name == name) return &a;
  return nullptr;
}

namespace {

// The value of attribute `key` in the tag text (empty when absent).
std::string attribute(const std::string& tag, const std::string& key) {
  const std::string k = " " + key + "=\"";
  const std::size_t p = tag.find(k);
  if (p == std::string::npos) return {};
  const std::size_t b = p + k.size(), e = tag.find('"', b);
  return e == std::string::npos ? std::string() : tag.substr(b, e - b);
}

template <class T>
void convert(const char* data, std::size_t bytes, std::vector<double>& out) {
  const std::size_t n = bytes / sizeof(T);
  out.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    T v;
    std::memcpy(&v, data + k * sizeof(T), sizeof(T));
    out[k] = static_cast<double>(v);
  }
}

std::size_t type_size(const std::string& t) {
  if (t == "Float64" || t == "Int64" || t == "UInt64") return 8;
  if (t == "Float32" || t == "Int32" || t == "UInt32") return 4;
  if (t == "Int16" || t == "UInt16") return 2;
  if (t == "Int8" || t == "UInt8") return 1;
  return 0;
}

}  // namespace

std::string read_or_refuse(const std::string& path, const char* what) {
  try {
    return read_file(path);
  } catch (const RunError&) {
    throw InputError(Diagnostic{path, 0, 0, "", "", std::string("cannot read this ") + what});
  }
}

VtuGrid read_vtu(const std::string& path) { return parse_vtu(read_or_refuse(path, "snapshot file"), path); }

VtuGrid parse_vtu(const std::string& text, const std::string& path) {
  auto fail = [&](const std::string& why) { return InputError(Diagnostic{path, 0, 0, "", "", "not a grainlab VTU file: " + why}); };
  const std::string mark = "<AppendedData encoding=\"raw\">";
  const std::size_t am = text.find(mark);
  if (am == std::string::npos || text.find("header_type=\"UInt64\"") == std::string::npos ||
      text.find("byte_order=\"LittleEndian\"") == std::string::npos)
    throw fail("no raw appended data with UInt64 headers, little-endian");
  const std::size_t us = text.find('_', am + mark.size());
  if (us == std::string::npos) throw fail("no '_' opening the appended data");
  const std::size_t base = us + 1;
  VtuGrid g;
  enum class Section { None, PointData, CellData, Points, Cells } sec = Section::None;
  std::size_t pos = 0;
  while (pos < am) {
    const std::size_t lt = text.find('<', pos);
    if (lt == std::string::npos || lt >= am) break;
    const std::size_t gt = text.find('>', lt);
    if (gt == std::string::npos || gt > am) throw fail("an unterminated tag");
    const std::string tag = text.substr(lt, gt - lt + 1);
    pos = gt + 1;
    if (tag.starts_with("<PointData")) sec = Section::PointData;
    else if (tag.starts_with("<CellData")) sec = Section::CellData;
    else if (tag.starts_with("<Points")) sec = Section::Points;
    else if (tag.starts_with("<Cells")) sec = Section::Cells;
    else if (tag.starts_with("</")) sec = Section::None;
    else if (tag.starts_with("<DataArray")) {
      const std::string type = attribute(tag, "type"), name = attribute(tag, "Name"), off = attribute(tag, "offset");
      const std::string comps = attribute(tag, "NumberOfComponents");
      const std::size_t ts = type_size(type);
      if (!ts || off.empty()) throw fail(fmt::format("DataArray '{}' has type '{}' or no offset", name, type));
      std::uint64_t offset = 0, bytes = 0;
      try {
        offset = std::stoull(off);
      } catch (...) {
        throw fail(fmt::format("DataArray '{}' offset '{}'", name, off));
      }
      if (offset > text.size() || base + offset + 8 > text.size()) throw fail(fmt::format("DataArray '{}' lies past the end (truncated?)", name));
      std::memcpy(&bytes, text.data() + base + offset, 8);
      if (bytes > text.size() - (base + offset + 8) || bytes % ts) throw fail(fmt::format("DataArray '{}' lies past the end (truncated?)", name));
      const char* data = text.data() + base + offset + 8;
      VtuArray a;
      a.name = name;
      a.components = comps.empty() ? 1 : std::max(1, std::atoi(comps.c_str()));
      if (type == "Float64") convert<double>(data, bytes, a.values);
      else if (type == "Float32") convert<float>(data, bytes, a.values);
      else if (type == "Int64") convert<std::int64_t>(data, bytes, a.values);
      else if (type == "UInt64") convert<std::uint64_t>(data, bytes, a.values);
      else if (type == "Int32") convert<std::int32_t>(data, bytes, a.values);
      else if (type == "UInt32") convert<std::uint32_t>(data, bytes, a.values);
      else if (type == "Int16") convert<std::int16_t>(data, bytes, a.values);
      else if (type == "UInt16") convert<std::uint16_t>(data, bytes, a.values);
      else if (type == "Int8") convert<std::int8_t>(data, bytes, a.values);
      else convert<std::uint8_t>(data, bytes, a.values);
      switch (sec) {
        case Section::PointData: g.point_data.push_back(std::move(a)); break;
        case Section::CellData: g.cell_data.push_back(std::move(a)); break;
        case Section::Points: g.points = std::move(a.values); break;
        case Section::Cells: {
          // Integers of any declared type, range-checked before conversion.
          auto integers = [&](auto& out, double lo, double hi) {
            out.clear();
            out.reserve(a.values.size());
            for (double v : a.values) {
              if (!(v >= lo && v <= hi) || v != std::floor(v)) throw fail(fmt::format("'{}' holds {} (not a valid index)", name, v));
              out.push_back(static_cast<typename std::decay_t<decltype(out)>::value_type>(v));
            }
          };
          if (name == "connectivity") integers(g.connectivity, 0.0, 9.0e15);
          else if (name == "offsets") integers(g.offsets, 0.0, 9.0e15);
          else if (name == "types") integers(g.types, 0.0, 255.0);
          break;
        }
        case Section::None: throw fail(fmt::format("DataArray '{}' outside a section", name));
      }
    }
  }
  if (g.points.size() % 3) throw fail("the point coordinates are not triples");
  std::int64_t prev = 0;
  for (std::int64_t o : g.offsets) {
    if (o < prev || o > static_cast<std::int64_t>(g.connectivity.size())) throw fail("cell offsets out of order or range");
    prev = o;
  }
  for (std::int64_t c : g.connectivity)
    if (c < 0 || c >= static_cast<std::int64_t>(g.num_points())) throw fail("a cell refers to a point that does not exist");
  for (const auto* set : {&g.point_data, &g.cell_data})
    for (const VtuArray& a : *set) {
      const std::size_t n = set == &g.point_data ? g.num_points() : g.num_cells();
      if (a.values.size() != n * a.components) throw fail(fmt::format("array '{}' has {} values for {} entries", a.name, a.values.size(), n));
    }
  return g;
}

std::vector<PvdDataSet> read_pvd(const std::string& path) { return parse_pvd(read_or_refuse(path, "series file"), path); }

std::vector<PvdDataSet> parse_pvd(const std::string& text, const std::string& path) {
  std::vector<PvdDataSet> out;
  for (std::size_t p = 0; (p = text.find("<DataSet", p)) != std::string::npos;) {
    const std::size_t e = text.find('>', p);
    if (e == std::string::npos) break;
    const std::string tag = text.substr(p, e - p + 1);
    PvdDataSet d;
    d.file = attribute(tag, "file");
    try {
      d.time = std::stod(attribute(tag, "timestep"));
      d.part = std::stoi(attribute(tag, "part"));
    } catch (...) {
      throw InputError(Diagnostic{path, 0, 0, "", "", "a DataSet without a numeric timestep and part"});
    }
    if (d.file.empty() || d.file.find('/') != std::string::npos || d.file.find("..") != std::string::npos)
      throw InputError(Diagnostic{path, 0, 0, "", d.file, "a DataSet file must be a plain name in the series' folder"});
    out.push_back(std::move(d));
    p = e;
  }
  return out;
}

}  // namespace grainlab
