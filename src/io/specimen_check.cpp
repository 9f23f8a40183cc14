// The validation of a specimen file (check_specimen_json): every member that specimen_from_json
// and carving read is checked here first, so that neither ever meets a missing member, a wrong
// type, a non-finite number, an id that resolves to nothing or a value outside its range.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "io/json_check.hpp"
#include "io/schema.hpp"
#include "io/specimen.hpp"
#include "physics/interfaces.hpp"

namespace grainlab {

namespace {

using nlohmann::json;

constexpr double kMaxGid = 4294967294.0;  // Gid is 32 bits; the last value marks "none"

// The range of a law parameter: the scenario schema's row for the material key it comes from.
Range schema_range(const std::string& key) {
  const KeyDef* d = find_key(key);
  return d ? d->range : Range{};
}

struct ParamRow {
  const char* key;     // member of the specimen's "params"
  const char* schema;  // the scenario key it was made from ("" : a derived value, tan of an angle)
};

// The members of each law's "params" and where their ranges come from.
const std::vector<ParamRow>& param_rows(const std::string& law) {
  static const std::vector<ParamRow> cb = {};
  static const std::vector<ParamRow> pb = {{"rmul", "material.pbm_rmul"},   {"bemod", "material.pbm_bemod"},
                                           {"bkrat", "material.pbm_bkrat"}, {"mcf", "material.pbm_mcf"},
                                           {"tan_fa", ""}};
  static const std::vector<ParamRow> sb = {{"rmul", "material.sbm_rmul"}, {"emod", "material.sbm_emod"},
                                           {"krat", "material.sbm_krat"}, {"mcf", "material.sbm_mcf"},
                                           {"tan_fa", ""},                {"soft", "material.sbm_soft"},
                                           {"cut", "material.sbm_cut"},   {"fric", "material.sbm_fric"},
                                           {"bmul", "material.sbm_bmul"}, {"tmul", "material.sbm_tmul"}};
  static const std::vector<ParamRow> fj = {{"emod", "material.fjm_emod"}, {"krat", "material.fjm_krat"},
                                           {"fric", "material.fjm_fric"}, {"tan_fa", ""}};
  if (law == ContactBond::kName) return cb;
  if (law == ParallelBond::kName) return pb;
  if (law == SoftBond::kName) return sb;
  return fj;
}

// Numbers of each law's state array that are flags (integers 0..255): the rest must be finite.
std::size_t fixed_state_size(const std::string& law) {
  if (law == ContactBond::kName) return 7;
  if (law == ParallelBond::kName) return 15;
  if (law == SoftBond::kName) return 13;
  return 9;  // flat joint: before its elements
}

class SpecimenCheck {
 public:
  SpecimenCheck(const std::string& file, int version) : c_(file), version_(version) {}

  void run(const json& j) {
    if (!j.is_object()) {
      c_.error("", nullptr, "a specimen file is a JSON object");
      c_.throw_if_any();
    }
    std::int64_t dim = 0;
    if (const json* d = c_.member(j, "", "dimension")) c_.integer(*d, "dimension", 2, 3, &dim);
    if (const json* r = c_.member(j, "", "rotation")) {
      if (c_.boolean(*r, "rotation")) rotation_ = r->get<bool>();
    }
    if (const json* ld = c_.member(j, "", "local_damping")) c_.number(*ld, "local_damping", schema_range("integration.local_damping"));
    c_.throw_if_any();  // the rest reads the dimension
    dim_ = static_cast<int>(dim);
    box(j);
    particles(j);
    c_.throw_if_any();  // the references below resolve against the particles
    walls(j);
    pair_law(j);
    interfaces(j);
    c_.throw_if_any();
  }

 private:
  void box(const json& j) {
    const json* b = c_.member(j, "", "box");
    if (!b) return;
    const json* lo = c_.member(*b, "box", "lo");
    const json* hi = c_.member(*b, "box", "hi");
    const json* per = c_.member(*b, "box", "periodic");
    if (per && c_.array(*per, "box.periodic", 3))
      for (int a = 0; a < 3; ++a)
        if (c_.boolean((*per)[a], fmt::format("box.periodic[{}]", a))) periodic_[a] = (*per)[a].get<bool>();
    if (!lo || !hi || !c_.vector(*lo, "box.lo") || !c_.vector(*hi, "box.hi")) return;
    for (int a = 0; a < 3; ++a) {
      lo_[a] = (*lo)[a].get<double>();
      hi_[a] = (*hi)[a].get<double>();
      if (a < dim_ && !(hi_[a] > lo_[a]))
        c_.error(fmt::format("box.hi[{}]", a), &(*hi)[a], fmt::format("must exceed box.lo[{}] = {}", a, lo_[a]));
    }
    box_ok_ = true;
  }

  void particles(const json& j) {
    const json* p = c_.member(j, "", "particles");
    if (!p) return;
    const json* gid = c_.member(*p, "particles", "gid");
    if (!gid || !c_.array(*gid, "particles.gid")) return;
    n_ = gid->size();
    if (n_ == 0) {
      c_.error("particles.gid", nullptr, "a specimen holds at least one grain");
      return;
    }
    // Every per-particle array, n entries.
    const char* arrays[] = {"x", "v", "w", "q", "x0", "radius", "mass", "inertia", "fix", "type"};
    for (const char* a : arrays) {
      const json* m = c_.member(*p, "particles", a);
      if (!m || !c_.array(*m, std::string("particles.") + a, n_)) return;
    }
    // Global ids: integers, unique, and dense enough for the engine's gid -> index table.
    const double gid_cap = std::min(kMaxGid, 64.0 * static_cast<double>(n_) + 1048576.0);
    ids_.reserve(n_);
    for (std::size_t i = 0; i < n_; ++i) {
      std::int64_t g = 0;
      const std::string at = fmt::format("particles.gid[{}]", i);
      if (!c_.integer((*gid)[i], at, 0, gid_cap, &g)) continue;
      if (!ids_.insert(static_cast<Gid>(g)).second) c_.error(at, &(*gid)[i], "appears twice; a grain's id is unique");
    }
    const json& x = (*p)["x"];
    const json& radius = (*p)["radius"];
    const json& mass = (*p)["mass"];
    const json& inertia = (*p)["inertia"];
    // The common case is checked without building the members' paths; a failing check is run
    // again through JsonCheck, which records the problem with its path.
    auto finite = [](const json& v) { return v.is_number() && std::isfinite(v.get<double>()); };
    auto vec_ok = [&](const json& v, std::size_t n) {
      if (!v.is_array() || v.size() != n) return false;
      for (std::size_t k = 0; k < n; ++k)
        if (!finite(v[k])) return false;
      return true;
    };
    auto num_ok = [&](const json& v, const Range& r) { return finite(v) && r.contains(v.get<double>()); };
    auto int_ok = [](const json& v, std::int64_t hi) {
      return v.is_number_integer() && (v.is_number_unsigned() ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(hi)
                                                              : v.get<std::int64_t>() >= 0 && v.get<std::int64_t>() <= hi);
    };
    const Range positive = JsonCheck::positive(), inertia_range = rotation_ ? positive : JsonCheck::nonneg();
    for (std::size_t i = 0; i < n_; ++i) {
      auto at = [&](const char* a) { return fmt::format("particles.{}[{}]", a, i); };
      if (!vec_ok(x[i], 3)) {
        c_.vector(x[i], at("x"));
      } else if (box_ok_) {
        for (int a = 0; a < dim_; ++a) {
          const double xa = x[i][a].get<double>(), L = hi_[a] - lo_[a];
          const bool inside = periodic_[a] ? xa >= lo_[a] - L && xa <= hi_[a] + L : xa >= lo_[a] && xa <= hi_[a];
          if (!inside) {
            c_.error(at("x"), &x[i],
                     fmt::format("lies outside the box along {} ({} to {} m{})", "xyz"[a], lo_[a], hi_[a],
                                 periodic_[a] ? ", periodic: within one box length of it" : ""));
            break;
          }
        }
      }
      for (const char* a : {"v", "w", "x0"})
        if (!vec_ok((*p)[a][i], 3)) c_.vector((*p)[a][i], at(a));
      const json& q = (*p)["q"][i];
      if (!vec_ok(q, 4)) {
        c_.vector(q, at("q"), 4);
      } else {
        const double norm = std::sqrt(q[0].get<double>() * q[0].get<double>() + q[1].get<double>() * q[1].get<double>() +
                                      q[2].get<double>() * q[2].get<double>() + q[3].get<double>() * q[3].get<double>());
        if (std::abs(norm - 1.0) > 1e-6) c_.error(at("q"), &q, "must be a unit quaternion (w, x, y, z)");
      }
      if (!num_ok(radius[i], positive)) c_.number(radius[i], at("radius"), positive);
      if (!num_ok(mass[i], positive)) c_.number(mass[i], at("mass"), positive);
      if (!num_ok(inertia[i], inertia_range)) c_.number(inertia[i], at("inertia"), inertia_range);
      if (!int_ok((*p)["fix"][i], kFixVelocity | kFixSpin)) c_.integer((*p)["fix"][i], at("fix"), 0, kFixVelocity | kFixSpin);
      // One pair law for every grain of a specimen: a single particle type.
      if (!int_ok((*p)["type"][i], 0)) c_.integer((*p)["type"][i], at("type"), 0, 0);
    }
  }

  // A reference to a grain by global id: an integer naming one of the particles.
  bool grain(const json& v, const std::string& at, Gid* out) {
    std::int64_t g = 0;
    if (!c_.integer(v, at, 0, kMaxGid, &g)) return false;
    if (!ids_.count(static_cast<Gid>(g))) {
      c_.error(at, &v, "names no grain of the specimen (particles.gid)");
      return false;
    }
    *out = static_cast<Gid>(g);
    return true;
  }

  void walls(const json& j) {
    const json* w = c_.member(j, "", "walls");
    if (!w || !c_.array(*w, "walls")) return;
    std::unordered_set<std::int64_t> gids;
    for (std::size_t k = 0; k < w->size(); ++k) {
      const json& wl = (*w)[k];
      const std::string at = fmt::format("walls[{}]", k);
      if (!wl.is_object()) {
        c_.error(at, &wl, "must be an object");
        continue;
      }
      if (const json* m = c_.member(wl, at, "name")) c_.string(*m, at + ".name");
      if (const json* m = c_.member(wl, at, "gid")) {
        std::int64_t g = 0;
        if (c_.integer(*m, at + ".gid", 0, kMaxGid, &g) && !gids.insert(g).second)
          c_.error(at + ".gid", m, "appears twice; a wall's id is unique");
      }
      std::string type;
      if (const json* m = c_.member(wl, at, "type"); m && c_.string(*m, at + ".type", &type))
        if (type != "plane" && type != "segment" && type != "cylinder" && type != "sphere")
          c_.error(at + ".type", m, "must be one of \"plane\", \"segment\", \"cylinder\", \"sphere\"");
      for (const char* v : {"point", "normal", "p1", "p2", "axis"})
        if (const json* m = c_.member(wl, at, v)) c_.vector(*m, at + "." + v);
      if (const json* m = JsonCheck::optional(wl, "tangent")) c_.vector(*m, at + ".tangent");
      for (const char* v : {"radius", "height"})
        if (const json* m = c_.member(wl, at, v)) c_.number(*m, at + "." + v, JsonCheck::nonneg());
      for (const char* v : {"half_width", "half_depth"})
        if (const json* m = JsonCheck::optional(wl, v)) c_.number(*m, at + "." + v, JsonCheck::nonneg());
      if (const json* m = c_.member(wl, at, "emod")) c_.number(*m, at + ".emod", schema_range("walls[].emod"));
      if (const json* m = c_.member(wl, at, "krat")) c_.number(*m, at + ".krat", schema_range("walls[].krat"));
      if (const json* m = c_.member(wl, at, "fric")) c_.number(*m, at + ".fric", schema_range("walls[].fric"));
      auto unit = [&](const char* v) {
        const json* m = JsonCheck::optional(wl, v);
        if (!m || !m->is_array() || m->size() != 3 || !(*m)[0].is_number() || !(*m)[1].is_number() || !(*m)[2].is_number()) return;
        const double l = std::hypot((*m)[0].get<double>(), (*m)[1].get<double>(), (*m)[2].get<double>());
        if (std::abs(l - 1.0) > 1e-6) c_.error(at + "." + v, m, "must be a unit vector");
      };
      if (type == "plane") unit("normal");
      if (type == "cylinder") unit("axis");
      if (type == "cylinder" || type == "sphere")
        if (const json* m = JsonCheck::optional(wl, "radius"); m && m->is_number() && !(m->get<double>() > 0))
          c_.error(at + ".radius", m, fmt::format("a {} wall's radius must be positive", type));
    }
  }

  void pair_law(const json& j) {
    const json* pl = JsonCheck::optional(j, "pair_law");
    if (!pl) return;
    if (!pl->is_object()) return c_.error("pair_law", pl, "must be an object");
    std::string model;
    if (const json* m = c_.member(*pl, "pair_law", "model"); m && c_.string(*m, "pair_law.model", &model) && model != "linear")
      c_.error("pair_law.model", m, "must be \"linear\"");
    const std::pair<const char*, const char*> rows[] = {{"emod", "material.lnm_emod"}, {"krat", "material.lnm_krat"},
                                                        {"fric", "material.lnm_fric"}, {"dn", "contact.dn"},
                                                        {"ds", "contact.ds"}};
    for (const auto& [key, schema] : rows)
      if (const json* m = c_.member(*pl, "pair_law", key)) c_.number(*m, std::string("pair_law.") + key, schema_range(schema));
    const json* cs = JsonCheck::optional(*pl, "contacts");
    if (!cs || !c_.array(*cs, "pair_law.contacts")) return;
    std::unordered_set<std::uint64_t> pairs;
    for (std::size_t k = 0; k < cs->size(); ++k) {
      const json& ct = (*cs)[k];
      const std::string at = fmt::format("pair_law.contacts[{}]", k);
      if (!c_.array(ct, at, 5)) continue;
      Gid a = 0, b = 0;
      const bool ends = grain(ct[0], at + "[0]", &a) & grain(ct[1], at + "[1]", &b);
      for (int q = 2; q < 5; ++q) c_.number(ct[q], fmt::format("{}[{}]", at, q), JsonCheck::any());
      if (!ends) continue;
      if (a == b) c_.error(at, &ct, "joins a grain to itself");
      else if (!pairs.insert(key(a, b)).second) c_.error(at, &ct, "a second contact between the same two grains");
    }
  }

  static std::uint64_t key(Gid a, Gid b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
  }

  void interfaces(const json& j) {
    const json* it = JsonCheck::optional(j, "interfaces");
    if (!it) return;
    if (!it->is_object()) return c_.error("interfaces", it, "must be an object");
    std::string law;
    const json* lj = c_.member(*it, "interfaces", "law");
    if (!lj || !c_.string(*lj, "interfaces.law", &law)) return;
    if (law != ContactBond::kName && law != ParallelBond::kName && law != SoftBond::kName && law != FlatJoint::kName)
      return c_.error("interfaces.law", lj,
                      fmt::format("unknown interface law; one of \"{}\", \"{}\", \"{}\", \"{}\"", ContactBond::kName,
                                  ParallelBond::kName, SoftBond::kName, FlatJoint::kName));
    std::size_t elements = 0;
    if (const json* pr = c_.member(*it, "interfaces", "params"); pr && pr->is_object()) {
      if (law != SoftBond::kName && law != FlatJoint::kName) {
        const char* grp = law == ContactBond::kName ? "cbm" : "pbm";
        if (const json* lin = c_.member(*pr, "interfaces.params", "linear"))
          for (const char* k : {"emod", "krat", "fric"})
            if (const json* m = c_.member(*lin, "interfaces.params.linear", k))
              c_.number(*m, std::string("interfaces.params.linear.") + k, schema_range(fmt::format("material.{}_{}", grp, k)));
      }
      for (const ParamRow& r : param_rows(law))
        if (const json* m = c_.member(*pr, "interfaces.params", r.key))
          c_.number(*m, std::string("interfaces.params.") + r.key, *r.schema ? schema_range(r.schema) : JsonCheck::nonneg());
      if (law == FlatJoint::kName) {
        std::int64_t nr = 0, nal = 0, d = 0;
        const json* m1 = c_.member(*pr, "interfaces.params", "nr");
        const json* m2 = c_.member(*pr, "interfaces.params", "nal");
        const json* m3 = c_.member(*pr, "interfaces.params", "dim");
        const bool ok = m1 && m2 && m3 && c_.integer(*m1, "interfaces.params.nr", 1, 1000, &nr) &
                                          c_.integer(*m2, "interfaces.params.nal", 3, 1000, &nal) &
                                          c_.integer(*m3, "interfaces.params.dim", dim_, dim_, &d);
        if (ok) elements = static_cast<std::size_t>(dim_ == 2 ? nr : nr * nal);
      }
    } else if (pr) {
      c_.error("interfaces.params", pr, "must be an object");
    }
    const json* gi = c_.member(*it, "interfaces", "gi");
    const json* gj = c_.member(*it, "interfaces", "gj");
    const json* st = c_.member(*it, "interfaces", "state");
    if (!gi || !gj || !st || !c_.array(*gi, "interfaces.gi") || !c_.array(*gj, "interfaces.gj", gi->size()) ||
        !c_.array(*st, "interfaces.state", gi->size()))
      return;
    const std::size_t fixed = fixed_state_size(law);
    std::unordered_set<std::uint64_t> pairs;
    for (std::size_t k = 0; k < gi->size(); ++k) {
      Gid a = 0, b = 0;
      const std::string ks = fmt::format("[{}]", k);
      const bool ends = grain((*gi)[k], "interfaces.gi" + ks, &a) & grain((*gj)[k], "interfaces.gj" + ks, &b);
      if (ends) {
        if (a == b) c_.error("interfaces.gj" + ks, &(*gj)[k], "joins a grain to itself (interfaces.gi" + ks + " is the same grain)");
        else if (!pairs.insert(key(a, b)).second)
          c_.error("interfaces.gj" + ks, &(*gj)[k], fmt::format("a second interface between grains {} and {}", a, b));
      }
      state(law, (*st)[k], "interfaces.state" + ks, fixed, elements);
    }
  }

  // One interface's state: `fixed` numbers (the last of them the flags; the flat joint's type,
  // flags and element count at 6, 7, 8), then a flat joint's elements.
  void state(const std::string& law, const json& s, const std::string& at, std::size_t fixed, std::size_t elements) {
    const bool fj = law == FlatJoint::kName;
    const std::size_t per = version_ == 1 ? 7 : 5;  // an element's numbers before the flags
    const std::size_t want = fj ? fixed + (per + 1) * elements : fixed;
    if (!s.is_array() || s.size() != want) {
      c_.error(at, nullptr,
               fj ? fmt::format("must be an array of {} numbers (9, then {} for each of the law's {} elements)", want, per + 1, elements)
                  : fmt::format("must be an array of {} numbers", want));
      return;
    }
    for (std::size_t q = 0; q < want; ++q) {
      const std::string e = fmt::format("{}[{}]", at, q);
      const bool is_flags = fj ? (q == 6 || q == 7 || q >= fixed + per * elements) : q + 1 == fixed;
      if (fj && q == 6) c_.integer(s[q], e, 0, 2);  // bonded, gapped, slit
      else if (fj && q == 8) c_.integer(s[q], e, static_cast<double>(elements), static_cast<double>(elements));
      else if (is_flags) c_.integer(s[q], e, 0, 255);
      else if (!c_.number(s[q], e, JsonCheck::any())) return;
    }
  }


  JsonCheck c_;
  int version_;
  int dim_ = 3;
  bool rotation_ = true;
  std::size_t n_ = 0;
  Vec3 lo_ = Vec3::Zero(), hi_ = Vec3::Zero();
  bool periodic_[3] = {false, false, false};
  bool box_ok_ = false;
  std::unordered_set<Gid> ids_;
};

}  // namespace

void check_specimen_json(const json& j, const std::string& file) {
  if (!j.is_object() || j.value("format", "") != kSpecimenFormat)
    throw InputError(Diagnostic{file, 0, 0, "format", "",
                                fmt::format("not a grainlab specimen file (its \"format\" is not \"{}\")", kSpecimenFormat)});
  const json* v = JsonCheck::optional(j, "version");
  const int version = v && v->is_number_integer() ? v->get<int>() : 0;
  if (version != 1 && version != kSpecimenVersion)
    throw InputError(Diagnostic{file, 0, 0, "version", v ? v->dump() : "",
                                fmt::format("specimen file version not supported; this grainlab reads versions 1 and {}", kSpecimenVersion)});
  SpecimenCheck(file, version).run(j);
}

}  // namespace grainlab
