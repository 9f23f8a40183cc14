#include "io/specimen.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include "core/error.hpp"
#include "core/memory.hpp"
#include "io/atomic_file.hpp"

namespace grainlab {

namespace {

using nlohmann::json;

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
Vec3 vec(const json& j) { return Vec3(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()); }

json linear_json(const LinearGroup& g) { return {{"emod", g.emod}, {"krat", g.krat}, {"fric", g.fric}}; }
LinearGroup linear_from(const json& j) { return {j.at("emod").get<double>(), j.at("krat").get<double>(), j.at("fric").get<double>()}; }

// Per-law parameters and states, field by field.
json params_json(const ContactBond::Params& p) { return {{"linear", linear_json(p.linear)}}; }
json params_json(const ParallelBond::Params& p) {
  return {{"linear", linear_json(p.linear)}, {"rmul", p.rmul}, {"bemod", p.bemod}, {"bkrat", p.bkrat},
          {"mcf", p.mcf}, {"tan_fa", p.tan_fa}};
}
json params_json(const SoftBond::Params& p) {
  return {{"rmul", p.rmul}, {"emod", p.emod}, {"krat", p.krat}, {"mcf", p.mcf}, {"tan_fa", p.tan_fa}, {"soft", p.soft},
          {"cut", p.cut}, {"fric", p.fric}, {"bmul", p.bmul}, {"tmul", p.tmul}};
}
json params_json(const FlatJoint::Params& p) {
  return {{"emod", p.emod}, {"krat", p.krat}, {"fric", p.fric}, {"tan_fa", p.tan_fa}, {"nr", p.nr}, {"nal", p.nal}, {"dim", p.dim}};
}
void params_from(const json& j, FlatJoint::Params& p) {
  p.emod = j.at("emod");
  p.krat = j.at("krat");
  p.fric = j.at("fric");
  p.tan_fa = j.at("tan_fa");
  p.nr = j.at("nr");
  p.nal = j.at("nal");
  p.dim = j.at("dim");
  FlatJoint::make_shapes(p);
}
void params_from(const json& j, ContactBond::Params& p) { p.linear = linear_from(j.at("linear")); }
void params_from(const json& j, ParallelBond::Params& p) {
  p.linear = linear_from(j.at("linear"));
  p.rmul = j.at("rmul");
  p.bemod = j.at("bemod");
  p.bkrat = j.at("bkrat");
  p.mcf = j.at("mcf");
  p.tan_fa = j.at("tan_fa");
}
void params_from(const json& j, SoftBond::Params& p) {
  p.rmul = j.at("rmul");
  p.emod = j.at("emod");
  p.krat = j.at("krat");
  p.mcf = j.at("mcf");
  p.tan_fa = j.at("tan_fa");
  p.soft = j.at("soft");
  p.cut = j.at("cut");
  p.fric = j.at("fric");
  p.bmul = j.at("bmul");
  p.tmul = j.at("tmul");
}

// A state as a flat array of numbers.
json state_json(const ContactBond::State& s) {
  return json::array({s.lin.gr, s.lin.fs.x(), s.lin.fs.y(), s.lin.fs.z(), s.tens_force, s.shear_force, s.flags});
}
json state_json(const ParallelBond::State& s) {
  return json::array({s.lin.gr, s.lin.fs.x(), s.lin.fs.y(), s.lin.fs.z(), s.fn, s.fs.x(), s.fs.y(), s.fs.z(), s.mt,
                      s.mb.x(), s.mb.y(), s.mb.z(), s.ten, s.coh, s.flags});
}
json state_json(const SoftBond::State& s) {
  return json::array({s.fn, s.fs.x(), s.fs.y(), s.fs.z(), s.mt, s.mb.x(), s.mb.y(), s.mb.z(), s.kappa, s.gr, s.ten,
                      s.coh, s.flags});
}
// Flat joint: 9 interface numbers, then 5 per element (the gap, then the shear force and the
// bending moment along the frame's t1 and t2), then the elements' flags.
constexpr std::size_t kFlatJointElementNumbers = 5;
json state_json(const FlatJoint::State& s) {
  json a = json::array({s.rbar, s.t1.x(), s.t1.y(), s.t1.z(), s.ten, s.coh, s.type, s.flags, s.el.size()});
  for (const auto& e : s.el)
    for (double v : {e.gap, e.fs[0], e.fs[1], e.m[0], e.m[1]}) a.push_back(v);
  for (const auto& e : s.el) a.push_back(e.flags);
  return a;
}
// A version-1 file held each element's shear force and moment as global vectors (7 numbers an
// element); they are taken along the frame (t1, t2) of the interface's normal n.
void state_from(const json& a, FlatJoint::State& s, int version, const Vec3& n, int dim) {
  s.rbar = a[0];
  s.t1 = Vec3(a[1], a[2], a[3]);
  s.ten = a[4];
  s.coh = a[5];
  s.type = a[6];
  s.flags = a[7];
  const std::size_t ne = a[8];
  const std::size_t per = version == 1 ? 7 : kFlatJointElementNumbers;
  Vec3 t1 = Vec3::Zero(), t2 = Vec3::Zero();
  if (version == 1) FlatJoint::frame(s, n, dim, t1, t2);
  s.el.assign(ne, FlatJoint::Element{});
  for (std::size_t k = 0; k < ne; ++k) {
    const std::size_t o = 9 + per * k;
    s.el[k].gap = a[o];
    if (version == 1) {
      const Vec3 fs(a[o + 1], a[o + 2], a[o + 3]), m(a[o + 4], a[o + 5], a[o + 6]);
      s.el[k].fs = FlatJoint::Vec2(fs.dot(t1), fs.dot(t2));
      s.el[k].m = FlatJoint::Vec2(m.dot(t1), m.dot(t2));
    } else {
      s.el[k].fs = FlatJoint::Vec2(a[o + 1], a[o + 2]);
      s.el[k].m = FlatJoint::Vec2(a[o + 3], a[o + 4]);
    }
    s.el[k].flags = a[9 + per * ne + k];
  }
}
std::size_t state_size(const ContactBond::State&) { return 7; }
std::size_t state_size(const ParallelBond::State&) { return 15; }
std::size_t state_size(const SoftBond::State&) { return 13; }
void state_from(const json& a, ContactBond::State& s) {
  s.lin.gr = a[0];
  s.lin.fs = Vec3(a[1], a[2], a[3]);
  s.tens_force = a[4];
  s.shear_force = a[5];
  s.flags = a[6];
}
void state_from(const json& a, ParallelBond::State& s) {
  s.lin.gr = a[0];
  s.lin.fs = Vec3(a[1], a[2], a[3]);
  s.fn = a[4];
  s.fs = Vec3(a[5], a[6], a[7]);
  s.mt = a[8];
  s.mb = Vec3(a[9], a[10], a[11]);
  s.ten = a[12];
  s.coh = a[13];
  s.flags = a[14];
}
void state_from(const json& a, SoftBond::State& s) {
  s.fn = a[0];
  s.fs = Vec3(a[1], a[2], a[3]);
  s.mt = a[4];
  s.mb = Vec3(a[5], a[6], a[7]);
  s.kappa = a[8];
  s.gr = a[9];
  s.ten = a[10];
  s.coh = a[11];
  s.flags = a[12];
}

const char* wall_type_name(WallType t) {
  switch (t) {
    case WallType::Plane: return "plane";
    case WallType::Segment: return "segment";
    case WallType::Cylinder: return "cylinder";
    case WallType::Sphere: return "sphere";
  }
  return "?";
}

// The unit normal from grain a to grain b (by gid) at their positions, the nearest periodic image.
Vec3 normal_between(const System& sys, const std::unordered_map<Gid, std::size_t>& index, Gid a, Gid b) {
  const auto ia = index.find(a), ib = index.find(b);
  if (ia == index.end() || ib == index.end()) throw std::runtime_error(fmt::format("an interface names a missing particle {} or {}", a, b));
  Vec3 d = sys.particles.x[ib->second] - sys.particles.x[ia->second];
  const Vec3 L = sys.box.length();
  for (int k = 0; k < sys.dim; ++k)
    if (sys.box.periodic[k]) d[k] -= L[k] * std::round(d[k] / L[k]);
  const Real l = d.norm();
  return l > 0 ? Vec3(d / l) : Vec3::UnitX();
}

template <class Law>
void read_interfaces(System& sys, const json& j, int version) {
  InterfaceSet<Law> set;
  params_from(j.at("params"), set.params);
  const auto& gi = j.at("gi");
  const auto& gj = j.at("gj");
  const auto& st = j.at("state");
  if (gi.size() != gj.size() || gi.size() != st.size()) throw std::runtime_error("interface arrays differ in length");
  std::unordered_map<Gid, std::size_t> index;
  if constexpr (std::is_same_v<Law, FlatJoint>)
    if (version == 1)
      for (std::size_t i = 0; i < sys.particles.size(); ++i) index.emplace(sys.particles.gid[i], i);
  for (std::size_t k = 0; k < gi.size(); ++k) {
    typename Law::State s;
    if constexpr (std::is_same_v<Law, FlatJoint>) {
      const std::size_t per = version == 1 ? 8 : kFlatJointElementNumbers + 1;
      if (st[k].size() < 9 || st[k].size() != 9 + per * st[k][8].get<std::size_t>())
        throw std::runtime_error(fmt::format("interface {} has a state of the wrong size", k));
      const Vec3 n = version == 1 ? normal_between(sys, index, gi[k], gj[k]) : Vec3::UnitX();
      state_from(st[k], s, version, n, sys.dim);
      if (s.el.size() != FlatJoint::elements(set.params))
        throw std::runtime_error(fmt::format("interface {} has {} elements; the law has {}", k, s.el.size(), FlatJoint::elements(set.params)));
    } else {
      if (st[k].size() != state_size(s)) throw std::runtime_error(fmt::format("interface {} has a state of the wrong size", k));
      state_from(st[k], s);
    }
    const Gid a = gi[k], b = gj[k];
    set.links.add_link(a, b, 0, 0);  // local indices are set at the first neighbour build
    set.state.push_back(s);
    set.f.push_back(Vec3::Zero());
    set.ti.push_back(Vec3::Zero());
    set.tj.push_back(Vec3::Zero());
    set.fn.push_back(0.0);
  }
  sys.interfaces = std::move(set);
}

}  // namespace

json specimen_json(const System& sys, const json& meta) {
  json j;
  j["format"] = kSpecimenFormat;
  j["version"] = kSpecimenVersion;
  j["meta"] = meta;
  j["dimension"] = sys.dim;
  j["rotation"] = sys.rotation;
  j["local_damping"] = sys.integration.local_damping;
  j["box"] = {{"lo", vec(sys.box.lo)},
              {"hi", vec(sys.box.hi)},
              {"periodic", {sys.box.periodic[0], sys.box.periodic[1], sys.box.periodic[2]}}};
  const ParticleStore& P = sys.particles;
  json p;
  std::vector<Gid> gid(P.gid);
  json x = json::array(), v = json::array(), w = json::array(), q = json::array(), x0 = json::array();
  for (std::size_t i = 0; i < P.size(); ++i) {
    x.push_back(vec(P.x[i]));
    v.push_back(vec(P.v[i]));
    const Quat qi = P.orientation(i);
    w.push_back(vec(P.spin(i)));
    q.push_back(json::array({qi.w(), qi.x(), qi.y(), qi.z()}));
    x0.push_back(vec(P.x0[i]));
  }
  p["gid"] = gid;
  p["x"] = x;
  p["v"] = v;
  p["w"] = w;
  p["q"] = q;
  p["x0"] = x0;
  p["radius"] = P.radius;
  p["mass"] = P.mass;
  std::vector<Real> inertia(P.size());
  for (std::size_t i = 0; i < P.size(); ++i) inertia[i] = P.moment_of_inertia(i);
  p["inertia"] = inertia;
  p["fix"] = P.fix;
  p["type"] = P.type;
  j["particles"] = p;
  json walls = json::array();
  for (const Wall& wl : sys.walls) {
    walls.push_back({{"name", wl.name}, {"gid", wl.gid}, {"type", wall_type_name(wl.type)}, {"point", vec(wl.point)},
                     {"normal", vec(wl.normal)}, {"p1", vec(wl.p1)}, {"p2", vec(wl.p2)}, {"axis", vec(wl.axis)},
                     {"radius", wl.radius}, {"height", wl.height}, {"tangent", vec(wl.tangent)},
                     {"half_width", wl.half_width}, {"half_depth", wl.half_depth}, {"emod", wl.material.emod},
                     {"krat", wl.material.krat}, {"fric", wl.material.fric}});
  }
  j["walls"] = walls;
  if (const auto* lin = std::get_if<PairInteraction<LinearContact>>(&sys.pair_model)) {
    const auto& pr = lin->params.at(0, 0);
    j["pair_law"] = {{"model", "linear"}, {"emod", pr.emod}, {"krat", pr.krat}, {"fric", pr.fric}, {"dn", pr.dn}, {"ds", pr.ds}};
    json contacts = json::array();
    for (const System::SavedContact& c : sys.linear_contacts())
      contacts.push_back(json::array({c.a, c.b, c.shear.x(), c.shear.y(), c.shear.z()}));
    j["pair_law"]["contacts"] = contacts;
  }
  visit_interfaces(sys.interfaces, [&](const auto& set) {
    using Law = typename std::decay_t<decltype(set)>::LawType;
    json st = json::array();
    for (const auto& s : set.state) st.push_back(state_json(s));
    j["interfaces"] = {{"law", Law::kName}, {"params", params_json(set.params)}, {"gi", set.links.gi},
                       {"gj", set.links.gj}, {"state", st}};
  });
  return j;
}

void write_specimen(const std::string& path, const System& sys, const json& meta) {
  write_file_atomic(path, specimen_json(sys, meta).dump() + "\n");
}

System specimen_from_json(const json& j, const std::string& name) {
  auto bad = [&](const std::string& msg) { return InputError(Diagnostic{name, 0, 0, "", "", msg}); };
  check_specimen_json(j, name);
  const int version = j.value("version", 0);
  try {
    System sys;
    sys.dim = j.at("dimension");
    sys.box.dim = sys.dim;
    sys.rotation = j.at("rotation");
    sys.integration.local_damping = j.at("local_damping");
    sys.box.lo = vec(j.at("box").at("lo"));
    sys.box.hi = vec(j.at("box").at("hi"));
    for (int a = 0; a < 3; ++a) sys.box.periodic[a] = j.at("box").at("periodic").at(a);
    const json& p = j.at("particles");
    const std::size_t n = p.at("gid").size();
    ParticleStore& P = sys.particles;
    P.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      P.gid[i] = p["gid"][i];
      P.x[i] = vec(p["x"][i]);
      P.v[i] = vec(p["v"][i]);
      P.w[i] = vec(p["w"][i]);
      const json& q = p["q"][i];
      P.q[i] = Quat(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
      P.x0[i] = vec(p["x0"][i]);
      P.radius[i] = p["radius"][i];
      P.mass[i] = p["mass"][i];
      P.inertia[i] = p["inertia"][i];
      P.inv_mass[i] = P.mass[i] > 0 ? 1.0 / P.mass[i] : 0.0;
      P.inv_inertia[i] = P.inertia[i] > 0 ? 1.0 / P.inertia[i] : 0.0;
      const unsigned fix = p["fix"][i];
      if (fix > (kFixVelocity | kFixSpin))
        throw bad(fmt::format("particle {} has fix {}: a sum of the fixity flags 1, 2, 4 (velocity x, y, z) and 8 (spin), "
                              "0 to 15",
                              i, fix));
      P.fix[i] = static_cast<std::uint8_t>(fix);
      P.type[i] = p["type"][i];
      P.body[i] = -1;
    }
    for (const json& wj : j.at("walls")) {
      Wall w;
      w.name = wj.at("name");
      w.gid = wj.at("gid");
      const std::string t = wj.at("type");
      w.type = t == "plane" ? WallType::Plane : t == "segment" ? WallType::Segment : t == "cylinder" ? WallType::Cylinder : WallType::Sphere;
      w.point = vec(wj.at("point"));
      w.normal = vec(wj.at("normal"));
      w.p1 = vec(wj.at("p1"));
      w.p2 = vec(wj.at("p2"));
      w.axis = vec(wj.at("axis"));
      w.radius = wj.at("radius");
      w.height = wj.at("height");
      if (wj.contains("tangent")) w.tangent = vec(wj["tangent"]);
      w.half_width = wj.value("half_width", 0.0);
      w.half_depth = wj.value("half_depth", 0.0);
      w.material.emod = wj.at("emod");
      w.material.krat = wj.at("krat");
      w.material.fric = wj.at("fric");
      sys.walls.push_back(w);
    }
    if (j.contains("pair_law")) {
      const json& pl = j["pair_law"];
      sys.set_linear(LinearContact::Params{pl.at("emod"), pl.at("krat"), pl.at("fric"), pl.at("dn"), pl.at("ds")});
      if (pl.contains("contacts"))
        for (const json& c : pl["contacts"])
          sys.saved_contacts.push_back({c.at(0).get<Gid>(), c.at(1).get<Gid>(), Vec3(c.at(2).get<double>(), c.at(3).get<double>(), c.at(4).get<double>())});
    }
    if (j.contains("interfaces")) {
      const std::string law = j["interfaces"].at("law");
      if (law == ContactBond::kName) read_interfaces<ContactBond>(sys, j["interfaces"], version);
      else if (law == ParallelBond::kName) read_interfaces<ParallelBond>(sys, j["interfaces"], version);
      else if (law == SoftBond::kName) read_interfaces<SoftBond>(sys, j["interfaces"], version);
      else if (law == FlatJoint::kName) read_interfaces<FlatJoint>(sys, j["interfaces"], version);
      else throw bad(fmt::format("unknown interface law \"{}\"", law));
    }
    return sys;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw bad(fmt::format("malformed specimen file: {}", e.what()));
  }
}

json read_specimen_json(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(Diagnostic{path, 0, 0, "", "", "is a directory; expected a specimen file (*.specimen.json)"});
  std::ifstream in(path);
  if (!in) throw InputError(Diagnostic{path, 0, 0, "", "", "cannot open the specimen file (missing or unreadable)"});
  // Its text, its parsed JSON and the system made from it hold about five times the file's
  // size at once (a grain is about 400 bytes of text, 1 kB of system, and its JSON about the
  // size of its text).
  if (const auto bytes = std::filesystem::file_size(path, ec); !ec)
    refuse_beyond_memory(Diagnostic{path, 0, 0, "", "", ""}, static_cast<double>(bytes), 5.0, "the specimen file's bytes",
                         "its text, JSON and system");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_specimen_text(ss.str(), path);
}

json parse_specimen_text(const std::string& text, const std::string& name) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(Diagnostic{name, 0, 0, "", "", fmt::format("not valid JSON: {}", e.what())});
  }
  check_specimen_json(j, name);
  return j;
}

System read_specimen(const std::string& path, json* meta) {
  const json j = read_specimen_json(path);
  if (meta && j.contains("meta")) *meta = j["meta"];
  return specimen_from_json(j, path);
}

}  // namespace grainlab
