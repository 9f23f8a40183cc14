#include "io/vtu.hpp"

#include <fmt/format.h>

#include <cstring>

#include "io/atomic_file.hpp"

namespace grainlab {

namespace {
std::string raw(const void* data, std::size_t bytes) { return std::string(static_cast<const char*>(data), bytes); }

template <class T>
std::string raw(const std::vector<T>& v) {
  return raw(v.data(), v.size() * sizeof(T));
}
}  // namespace

void VtuDocument::set_points(const std::vector<double>& xyz) {
  points_ = xyz.size() / 3;
  pts_ = {"Points", "Float64", 3, raw(xyz)};
}

void VtuDocument::set_cells(const std::vector<std::int64_t>& connectivity, const std::vector<std::int64_t>& offsets,
                            const std::vector<std::uint8_t>& types) {
  cells_ = types.size();
  cell_topology_ = {{"connectivity", "Int64", 1, raw(connectivity)},
                    {"offsets", "Int64", 1, raw(offsets)},
                    {"types", "UInt8", 1, raw(types)}};
}

void VtuDocument::point_array(const std::string& name, const std::string& type, int components, const void* data,
                              std::size_t bytes) {
  point_arrays_.push_back({name, type, components, raw(data, bytes)});
}

void VtuDocument::cell_array(const std::string& name, const std::string& type, int components, const void* data,
                             std::size_t bytes) {
  cell_arrays_.push_back({name, type, components, raw(data, bytes)});
}

std::string VtuDocument::str() const {
  std::string xml, blob;
  std::uint64_t offset = 0;
  auto declare = [&](const Array& a) {
    xml += fmt::format("        <DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{}\"/>\n",
                       a.type, a.name, a.components, offset);
    const std::uint64_t n = a.bytes.size();
    blob.append(reinterpret_cast<const char*>(&n), sizeof n);  // x86-64 and aarch64 are little-endian
    blob += a.bytes;
    offset += sizeof n + n;
  };
  xml += "<?xml version=\"1.0\"?>\n";
  xml += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
  xml += "  <UnstructuredGrid>\n";
  xml += fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", points_, cells_);
  xml += "      <PointData>\n";
  for (const auto& a : point_arrays_) declare(a);
  xml += "      </PointData>\n      <CellData>\n";
  for (const auto& a : cell_arrays_) declare(a);
  xml += "      </CellData>\n      <Points>\n";
  declare(pts_);
  xml += "      </Points>\n      <Cells>\n";
  for (const auto& a : cell_topology_) declare(a);
  xml += "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n  <AppendedData encoding=\"raw\">\n   _";
  xml += blob;
  xml += "\n  </AppendedData>\n</VTKFile>\n";
  return xml;
}

// m line cells over points 2c, 2c + 1 (VTK_LINE).
static void set_line_cells(VtuDocument& doc, std::size_t m) {
  std::vector<std::int64_t> conn(2 * m), offs(m);
  for (std::size_t c = 0; c < m; ++c) {
    conn[2 * c] = static_cast<std::int64_t>(2 * c);
    conn[2 * c + 1] = static_cast<std::int64_t>(2 * c + 1);
    offs[c] = static_cast<std::int64_t>(2 * c + 2);
  }
  doc.set_cells(conn, offs, std::vector<std::uint8_t>(m, 3));
}

static void put3(std::vector<double>& out, const Vec3& v) {
  out.push_back(v.x());
  out.push_back(v.y());
  out.push_back(v.z());
}

std::vector<std::string> write_snapshot(const System& sys, const std::string& folder, std::int64_t index,
                                        const std::vector<int>* crack_label, bool bonds_block) {
  const auto& P = sys.particles;
  const std::size_t n = P.size();
  std::vector<std::string> files;

  {  // particles
    VtuDocument doc;
    std::vector<double> xyz, vel, omega, force, torque;
    std::vector<std::int64_t> conn(n), offs(n);
    std::vector<std::uint8_t> types(n, 1);  // VTK_VERTEX
    for (std::size_t i = 0; i < n; ++i) {
      put3(xyz, P.x[i]);
      put3(vel, P.v[i]);
      put3(omega, P.spin(i));
      put3(force, P.f[i]);
      put3(torque, P.moment(i));
      conn[i] = static_cast<std::int64_t>(i);
      offs[i] = static_cast<std::int64_t>(i + 1);
    }
    const std::vector<std::uint32_t> contacts = sys.contacts_per_particle();
    std::vector<double> quat;
    for (std::size_t i = 0; i < n; ++i) {
      const Quat q = P.orientation(i);
      quat.push_back(q.w());
      quat.push_back(q.x());
      quat.push_back(q.y());
      quat.push_back(q.z());
    }
    doc.set_points(xyz);
    doc.set_cells(conn, offs, types);
    doc.point_array("id", "UInt32", 1, P.gid.data(), n * sizeof(Gid));
    doc.point_array("radius", "Float64", 1, P.radius.data(), n * sizeof(double));
    doc.point_array("velocity", "Float64", 3, vel.data(), vel.size() * sizeof(double));
    doc.point_array("angular_velocity", "Float64", 3, omega.data(), omega.size() * sizeof(double));
    doc.point_array("force", "Float64", 3, force.data(), force.size() * sizeof(double));
    doc.point_array("moment", "Float64", 3, torque.data(), torque.size() * sizeof(double));
    doc.point_array("orientation", "Float64", 4, quat.data(), quat.size() * sizeof(double));
    doc.point_array("contacts", "UInt32", 1, contacts.data(), contacts.size() * sizeof(std::uint32_t));
    doc.point_array("type", "UInt8", 1, P.type.data(), n);
    doc.point_array("body", "Int32", 1, P.body.data(), n * sizeof(std::int32_t));
    if (sys.bonds.size()) {
      // Per particle: bonds broken, and bonds plastically stretched (seed 001, Figures 8 and 10).
      std::vector<std::uint32_t> broken(n, 0), stretched(n, 0), intact(n, 0);
      for (std::size_t b = 0; b < sys.bonds.size(); ++b) {
        const auto fl = sys.bonds.flags[b];
        for (std::uint32_t k : {sys.bonds.i[b], sys.bonds.j[b]}) {
          if (fl & kBondBroken) ++broken[k];
          else ++intact[k];
          if (fl & kBondStretched) ++stretched[k];
        }
      }
      doc.point_array("broken_bonds", "UInt32", 1, broken.data(), n * sizeof(std::uint32_t));
      doc.point_array("stretched_bonds", "UInt32", 1, stretched.data(), n * sizeof(std::uint32_t));
      doc.point_array("intact_bonds", "UInt32", 1, intact.data(), n * sizeof(std::uint32_t));
    }
    const std::string name = fmt::format("particles_{:09d}.vtu", index);
    write_file_atomic(folder + "/" + name, doc.str());
    files.push_back(name);
  }

  {  // interactions: grain-grain and grain-wall contacts as lines
    VtuDocument doc;
    std::vector<double> xyz, force, fn;
    std::vector<std::uint8_t> kind, sliding;
    std::vector<std::uint32_t> gi, gj;
    for (const PairRecord& c : sys.active_pairs()) {
      put3(xyz, P.x[c.i]);
      put3(xyz, P.x[c.j] + sys.pair_shift(c.pair));
      put3(force, c.force);  // on j, as every law reports it
      fn.push_back(c.fn);
      kind.push_back(0);
      sliding.push_back(c.sliding);
      gi.push_back(P.gid[c.i]);
      gj.push_back(P.gid[c.j]);
    }
    for (std::size_t w = 0; w < sys.walls.size(); ++w) {
      const WallContacts& wc = sys.wall_contacts()[w];
      for (std::size_t e = 0; e < wc.idx.size(); ++e) {
        if (!wc.active[e]) continue;
        put3(xyz, wc.c[e]);
        put3(xyz, P.x[wc.idx[e]]);
        put3(force, wc.f[e]);
        fn.push_back(wc.fn[e]);
        kind.push_back(1);
        sliding.push_back(wc.active[e] == 2);
        gi.push_back(sys.walls[w].gid);
        gj.push_back(P.gid[wc.idx[e]]);
      }
    }
    doc.set_points(xyz);
    set_line_cells(doc, kind.size());
    doc.cell_array("force", "Float64", 3, force.data(), force.size() * sizeof(double));
    doc.cell_array("normal_force", "Float64", 1, fn.data(), fn.size() * sizeof(double));
    doc.cell_array("kind", "UInt8", 1, kind.data(), kind.size());
    doc.cell_array("sliding", "UInt8", 1, sliding.data(), sliding.size());
    doc.cell_array("id1", "UInt32", 1, gi.data(), gi.size() * sizeof(std::uint32_t));
    doc.cell_array("id2", "UInt32", 1, gj.data(), gj.size() * sizeof(std::uint32_t));
    const std::string name = fmt::format("interactions_{:09d}.vtu", index);
    write_file_atomic(folder + "/" + name, doc.str());
    files.push_back(name);
  }

  // bonds: a rock material's interfaces (contact, parallel and soft bonds, flat joints) or the
  // spring network's bonds, as lines between the centres; broken ones flagged.
  if (bonds_block && (sys.bonds.size() || !std::holds_alternative<std::monostate>(sys.interfaces))) {
    VtuDocument doc;
    std::vector<double> xyz, force, fn, strain;
    std::vector<std::uint8_t> law, broken, cls, plastic, stretched;
    std::vector<std::uint32_t> gi, gj;
    visit_interfaces(sys.interfaces, [&](const auto& set) {
      using Law = typename std::decay_t<decltype(set)>::LawType;
      std::uint8_t code = 0;
      if constexpr (std::is_same_v<Law, ParallelBond>) code = 1;
      if constexpr (std::is_same_v<Law, SoftBond>) code = 2;
      if constexpr (std::is_same_v<Law, FlatJoint>) code = 3;
      for (std::size_t k = 0; k < set.size(); ++k) {
        if (set.state[k].flags & kInterfaceDead) continue;
        const std::uint32_t i = set.links.i[k], j = set.links.j[k];
        put3(xyz, P.x[i]);
        put3(xyz, P.x[j] + sys.interface_shift(k));
        put3(force, Vec3(-set.f[k]));
        fn.push_back(set.fn[k]);
        law.push_back(code);
        broken.push_back(Law::bonded(set.state[k]) ? 0 : 1);  // 1: broken, the grains still in contact
        gi.push_back(set.links.gi[k]);
        gj.push_back(set.links.gj[k]);
      }
    });
    const BondStore& B = sys.bonds;
    for (std::size_t b = 0; b < B.size(); ++b) {
      const System::BondEnds e = sys.bond_ends(b);
      const Vec3 xi = P.x[e.lo], xj = P.x[e.hi] + e.shift;
      put3(xyz, xi);
      put3(xyz, xj);
      const auto fl = B.flags[b];
      broken.push_back(fl & kBondBroken ? 1 : 0);
      plastic.push_back(fl & kBondPlastic ? 1 : 0);
      stretched.push_back(fl & kBondStretched ? 1 : 0);
      cls.push_back(B.cls[b]);
      strain.push_back(B.r0[b] > 0 ? (xj - xi).norm() / B.r0[b] - 1.0 : 0.0);
      gi.push_back(sys.bond_gi(b));
      gj.push_back(sys.bond_gj(b));
    }
    doc.set_points(xyz);
    set_line_cells(doc, broken.size());
    doc.cell_array("broken", "UInt8", 1, broken.data(), broken.size());
    if (!law.empty()) {
      doc.cell_array("law", "UInt8", 1, law.data(), law.size());
      doc.cell_array("force", "Float64", 3, force.data(), force.size() * sizeof(double));
      doc.cell_array("normal_force", "Float64", 1, fn.data(), fn.size() * sizeof(double));
    } else {
      doc.cell_array("bond_class", "UInt8", 1, cls.data(), cls.size());
      doc.cell_array("plastic", "UInt8", 1, plastic.data(), plastic.size());
      doc.cell_array("stretched", "UInt8", 1, stretched.data(), stretched.size());
      doc.cell_array("strain", "Float64", 1, strain.data(), strain.size() * sizeof(double));
    }
    doc.cell_array("id1", "UInt32", 1, gi.data(), gi.size() * sizeof(std::uint32_t));
    doc.cell_array("id2", "UInt32", 1, gj.data(), gj.size() * sizeof(std::uint32_t));
    const std::string name = fmt::format("bonds_{:09d}.vtu", index);
    write_file_atomic(folder + "/" + name, doc.str());
    files.push_back(name);
  }

  {  // walls as polygons: planes as a square patch the size of the domain, segments as lines,
     // cylinders as a ring of quads
    VtuDocument doc;
    std::vector<double> xyz;
    std::vector<std::int64_t> conn, offs;
    std::vector<std::uint8_t> types;
    std::vector<std::uint32_t> ids;
    std::vector<double> wforce;
    const Real size = (sys.box.hi - sys.box.lo).head(sys.dim).norm();
    auto point = [&](const Vec3& p) {
      put3(xyz, p);
      return static_cast<std::int64_t>(xyz.size() / 3 - 1);
    };
    auto cell = [&](std::initializer_list<std::int64_t> pts, std::uint8_t type, const Wall& w) {
      for (auto p : pts) conn.push_back(p);
      offs.push_back(static_cast<std::int64_t>(conn.size()));
      types.push_back(type);
      ids.push_back(w.gid);
      put3(wforce, w.force);
    };
    for (const Wall& w : sys.walls) {
      if (w.type == WallType::Segment) {
        cell({point(w.p1), point(w.p2)}, 3, w);
      } else if (w.type == WallType::Plane) {
        // The patch is centred on the projection of the domain centre onto the plane (on the
        // wall's point for a finite platen, drawn at its width and depth).
        const bool finite = w.half_width > 0;
        const Vec3 base = finite ? w.point : Vec3(sys.box.center() - (sys.box.center() - w.point).dot(w.normal) * w.normal);
        if (sys.dim == 2) {
          const Vec3 t(-w.normal.y(), w.normal.x(), 0.0);
          const Real h = finite ? w.half_width : 0.5 * size;
          cell({point(base - h * t), point(base + h * t)}, 3, w);
        } else {
          const Vec3 t1 = finite ? w.tangent : w.normal.unitOrthogonal(), t2 = w.normal.cross(t1);
          const Real h1 = finite ? w.half_width : 0.5 * size, h2 = w.half_depth > 0 ? w.half_depth : 0.5 * size;
          cell({point(base - h1 * t1 - h2 * t2), point(base + h1 * t1 - h2 * t2), point(base + h1 * t1 + h2 * t2),
                point(base - h1 * t1 + h2 * t2)},
               9, w);  // VTK_QUAD
        }
      } else if (w.type == WallType::Sphere) {
        // Latitude-longitude quads.
        const int nlat = 12, nlon = 24;
        auto at = [&](int a, int b) {
          const Real th = kPi * a / nlat, ph = 2 * kPi * b / nlon;
          return point(w.point + w.radius * Vec3(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)));
        };
        for (int a = 0; a < nlat; ++a)
          for (int b = 0; b < nlon; ++b) cell({at(a, b), at(a + 1, b), at(a + 1, b + 1), at(a, b + 1)}, 9, w);
      } else {
        const Vec3 t1 = w.axis.unitOrthogonal(), t2 = w.axis.cross(t1);
        const Real len = w.height > 0 ? w.height : size;
        const Vec3 base = w.height > 0 ? w.point : Vec3(w.point + ((sys.box.center() - w.point).dot(w.axis) - 0.5 * len) * w.axis);
        const int seg = 48;
        for (int k = 0; k < seg; ++k) {
          const Real a0 = 2 * kPi * k / seg, a1 = 2 * kPi * (k + 1) / seg;
          const Vec3 r0 = w.radius * (std::cos(a0) * t1 + std::sin(a0) * t2);
          const Vec3 r1 = w.radius * (std::cos(a1) * t1 + std::sin(a1) * t2);
          cell({point(base + r0), point(base + r1), point(base + r1 + len * w.axis), point(base + r0 + len * w.axis)}, 9, w);
        }
      }
    }
    doc.set_points(xyz);
    doc.set_cells(conn, offs, types);
    doc.cell_array("id", "UInt32", 1, ids.data(), ids.size() * sizeof(std::uint32_t));
    doc.cell_array("wall_force", "Float64", 3, wforce.data(), wforce.size() * sizeof(double));
    const std::string name = fmt::format("walls_{:09d}.vtu", index);
    write_file_atomic(folder + "/" + name, doc.str());
    files.push_back(name);
  }

  if (sys.bonds.size()) {  // broken bonds as points at their current midpoints
    VtuDocument doc;
    std::vector<double> xyz;
    std::vector<std::uint8_t> cls;
    std::vector<std::int32_t> crack;
    std::vector<std::uint32_t> gi, gj;
    std::size_t k = 0;
    for (std::size_t b = 0; b < sys.bonds.size(); ++b) {
      if (!sys.bonds.broken(b)) continue;
      const System::BondEnds e = sys.bond_ends(b);
      const Vec3 xi = P.x[e.lo];
      put3(xyz, xi + 0.5 * (P.x[e.hi] + e.shift - xi));
      cls.push_back(sys.bonds.cls[b]);
      crack.push_back(crack_label && k < crack_label->size() ? (*crack_label)[k] : -1);
      gi.push_back(sys.bond_gi(b));
      gj.push_back(sys.bond_gj(b));
      ++k;
    }
    std::vector<std::int64_t> conn(k), offs(k);
    std::vector<std::uint8_t> types(k, 1);
    for (std::size_t c = 0; c < k; ++c) {
      conn[c] = static_cast<std::int64_t>(c);
      offs[c] = static_cast<std::int64_t>(c + 1);
    }
    doc.set_points(xyz);
    doc.set_cells(conn, offs, types);
    doc.cell_array("bond_class", "UInt8", 1, cls.data(), cls.size());
    doc.cell_array("crack", "Int32", 1, crack.data(), crack.size() * sizeof(std::int32_t));
    doc.cell_array("id1", "UInt32", 1, gi.data(), gi.size() * sizeof(std::uint32_t));
    doc.cell_array("id2", "UInt32", 1, gj.data(), gj.size() * sizeof(std::uint32_t));
    const std::string name = fmt::format("breaks_{:09d}.vtu", index);
    write_file_atomic(folder + "/" + name, doc.str());
    files.push_back(name);
  }
  return files;
}

void PvdSeries::add(double time, const std::vector<std::string>& files) {
  for (std::size_t k = 0; k < files.size(); ++k) entries_.push_back({time, static_cast<int>(k), files[k]});
  write();
}

void PvdSeries::write() const {
  std::string xml = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n";
  for (const Entry& e : entries_)
    xml += fmt::format("    <DataSet timestep=\"{:.17g}\" group=\"\" part=\"{}\" file=\"{}\"/>\n", e.time, e.part, e.file);
  xml += "  </Collection>\n</VTKFile>\n";
  write_file_atomic(path_, xml);
}

void write_cracks_vtu(const std::string& path, int dim, const std::vector<CrackShape>& cracks, const System* sys) {
  VtuDocument doc;
  std::vector<double> xyz, time;
  std::vector<std::int64_t> conn, offs;
  std::vector<std::uint8_t> types, mode, law;
  std::vector<std::uint32_t> gi, gj;
  const int sides = 12;
  for (const CrackShape& c : cracks) {
    const std::int64_t first = static_cast<std::int64_t>(xyz.size() / 3);
    if (dim == 2) {
      const Vec3 t(-c.n.y(), c.n.x(), 0.0);
      put3(xyz, c.x - c.size * t);
      put3(xyz, c.x + c.size * t);
      conn.push_back(first);
      conn.push_back(first + 1);
      types.push_back(3);  // VTK_LINE
    } else {
      const Vec3 t1 = c.n.unitOrthogonal(), t2 = c.n.cross(t1);
      for (int k = 0; k < sides; ++k) {
        const Real a = 2.0 * kPi * k / sides;
        put3(xyz, c.x + c.size * (std::cos(a) * t1 + std::sin(a) * t2));
        conn.push_back(first + k);
      }
      types.push_back(7);  // VTK_POLYGON
    }
    offs.push_back(static_cast<std::int64_t>(conn.size()));
    mode.push_back(c.mode);
    law.push_back(c.law);
    time.push_back(c.time);
    gi.push_back(c.gi);
    gj.push_back(c.gj);
  }
  doc.set_points(xyz);
  doc.set_cells(conn, offs, types);
  doc.cell_array("failure_mode", "UInt8", 1, mode.data(), mode.size());
  doc.cell_array("law", "UInt8", 1, law.data(), law.size());
  doc.cell_array("time", "Float64", 1, time.data(), time.size() * sizeof(double));
  doc.cell_array("id1", "UInt32", 1, gi.data(), gi.size() * sizeof(std::uint32_t));
  doc.cell_array("id2", "UInt32", 1, gj.data(), gj.size() * sizeof(std::uint32_t));
  if (sys) {
    const auto& index = sys->index_of_gid();
    const auto& P = sys->particles;
    std::vector<double> gap(cracks.size(), 0.0);
    for (std::size_t c = 0; c < cracks.size(); ++c) {
      if (cracks[c].gi >= index.size() || cracks[c].gj >= index.size()) continue;
      const std::uint32_t i = index[cracks[c].gi], j = index[cracks[c].gj];
      if (i >= P.size() || j >= P.size()) continue;
      gap[c] = std::max(0.0, (P.x[j] - P.x[i]).norm() - P.radius[i] - P.radius[j]);
    }
    doc.cell_array("gap", "Float64", 1, gap.data(), gap.size() * sizeof(double));
  }
  write_file_atomic(path, doc.str());
}

}  // namespace grainlab
