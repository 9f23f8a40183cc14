#include "io/scenario.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

#include "core/error.hpp"
#include "core/memory.hpp"
#include "io/checkpoint.hpp"
#include "io/schema.hpp"
#include "io/toml_text.hpp"

namespace grainlab {

namespace {

// The text of every source a node can come from (the scenario file, each --set value), so that
// a message quotes a value as the user wrote it.
using SourceTexts = std::map<std::string, std::string>;

std::string node_text(const toml::node& n, const SourceTexts& texts) {
  const auto& src = n.source();
  if (src.path && src.begin.line == src.end.line && src.begin.line > 0) {
    if (auto it = texts.find(*src.path); it != texts.end()) {
      // Find the line, then the columns (1-based, end exclusive).
      std::size_t pos = 0;
      for (toml::source_index l = 1; l < src.begin.line && pos != std::string::npos; ++l) {
        pos = it->second.find('\n', pos);
        if (pos != std::string::npos) ++pos;
      }
      if (pos != std::string::npos) {
        const std::size_t a = pos + src.begin.column - 1, b = pos + src.end.column - 1;
        if (b > a && b <= it->second.size()) {
          std::string t = it->second.substr(a, b - a);
          if (t.size() > 80) t = t.substr(0, 77) + "...";
          return t;
        }
      }
    }
  }
  std::ostringstream os;
  n.visit([&](auto&& v) { os << v; });
  std::string t = os.str();
  if (t.size() > 80) t = t.substr(0, 77) + "...";
  return t;
}

// Where a node comes from: its own file, or "--set" for a command-line override.
std::string node_file(const toml::node* n, const std::string& fallback) {
  if (n && n->source().path) {
    const std::string& p = *n->source().path;
    return p.rfind("--set", 0) == 0 ? std::string("--set") : p;
  }
  return n ? std::string("--set") : fallback;
}

// ---------------------------------------------------------------------------------- overrides

void apply_override(toml::table& root, const Override& ov, std::size_t index, SourceTexts& texts) {
  auto fail = [&](const std::string& msg) {
    Diagnostic d;
    d.file = "--set";
    d.key = ov.key;
    d.value = ov.value;
    d.message = msg;
    throw InputError(d);
  };
  std::vector<std::string> parts;
  {
    std::string cur;
    for (char c : ov.key) {
      if (c == '.') {
        parts.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    parts.push_back(cur);
  }
  if (ov.key.empty() || std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); }))
    fail("expected key=value with a dotted key, e.g. contact.emod=1e8");
  if (parts.size() > static_cast<std::size_t>(kTomlMaxKeyParts))
    fail(fmt::format("a key of {} parts; grainlab reads keys of at most {} parts", parts.size(), kTomlMaxKeyParts));

  toml::table* t = &root;
  for (std::size_t k = 0; k + 1 < parts.size(); ++k) {
    std::string name = parts[k];
    int index = 0;
    if (auto lb = name.find('['); lb != std::string::npos) {
      if (name.back() != ']') fail("array element must be written name[k]");
      try {
        index = std::stoi(name.substr(lb + 1, name.size() - lb - 2));
      } catch (...) {
        fail("array element must be written name[k], k an integer from 1");
      }
      name = name.substr(0, lb);
      auto* arr = t->get_as<toml::array>(name);
      if (!arr || !arr->is_array_of_tables())
        fail(fmt::format("'{}' is not an array of tables in the scenario", name));
      if (index < 1 || static_cast<std::size_t>(index) > arr->size())
        fail(fmt::format("'{}' has {} element(s); k must be in [1, {}]", name, arr->size(), arr->size()));
      t = arr->get(static_cast<std::size_t>(index - 1))->as_table();
      continue;
    }
    auto* next = t->get(name);
    if (!next) {
      t->insert_or_assign(name, toml::table{});
      next = t->get(name);
    }
    if (!next->is_table()) fail(fmt::format("'{}' is not a table in the scenario", name));
    t = next->as_table();
  }
  toml::table parsed;
  try {
    const std::string src = fmt::format("--set#{}", index);
    texts[src] = "v = " + ov.value;
    check_toml_limits(texts[src], "--set");
    parsed = toml::parse(std::string_view(texts[src]), std::string_view(src));
  } catch (const toml::parse_error&) {
    parsed = toml::table{};
    parsed.insert_or_assign("v", ov.value);  // a bare word is taken as a string
  }
  t->insert_or_assign(parts.back(), *parsed.get("v"));
}

// ---------------------------------------------------------------------------------- validation

class Validator {
 public:
  Validator(std::string file, int dim, const SourceTexts& texts) : file_(std::move(file)), dim_(dim), texts_(texts) {}

  std::vector<Diagnostic> diags;

  void error(const toml::node* n, const std::string& key, const std::string& msg, bool with_value = true) {
    Diagnostic d;
    d.file = node_file(n, file_);
    if (n) {
      d.line = static_cast<int>(n->source().begin.line);
      d.column = static_cast<int>(n->source().begin.column);
      if (with_value && !n->is_table() && !n->is_array_of_tables()) d.value = node_text(*n, texts_);
    }
    d.key = key;
    d.message = msg;
    diags.push_back(std::move(d));
  }

  void table(const toml::table& t, const std::string& schema_prefix, const std::string& display_prefix) {
    for (auto&& [k, node] : t) {
      const std::string key(k.str());
      const std::string spath = schema_prefix.empty() ? key : schema_prefix + "." + key;
      const std::string dpath = display_prefix.empty() ? key : display_prefix + "." + key;
      const KeyDef* d = find_key(spath);
      if (!d) {
        unknown(&node, dpath, key, schema_prefix);
        continue;
      }
      value(node, *d, dpath);
    }
    for (const KeyDef* r : required_keys(schema_prefix)) {
      const KeyDef& d = *r;
      if (!t.contains(d.leaf())) {
        const std::string dpath = display_prefix.empty() ? d.leaf() : display_prefix + "." + d.leaf();
        error(&t, dpath, fmt::format("missing; required ({}{}{})", d.kind_text(),
                                     d.allowed_text().empty() ? "" : ", ", d.allowed_text()),
              false);
      }
    }
  }

 private:
  void unknown(const toml::node* n, const std::string& dpath, const std::string& key, const std::string& prefix) {
    std::string best;
    std::size_t best_d = 1000;
    std::vector<std::string> known;
    for (const KeyDef& d : scenario_schema()) {
      if (d.parent() != prefix) continue;
      known.push_back(d.leaf());
      const std::size_t ed = edit_distance(key, d.leaf());
      if (ed < best_d) {
        best_d = ed;
        best = d.leaf();
      }
    }
    std::string msg = "unknown key";
    if (!best.empty() && best_d <= std::max<std::size_t>(2, key.size() / 3)) {
      msg += fmt::format("; did you mean '{}'?", best);
    } else if (!known.empty()) {
      std::string list;
      for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
      msg += fmt::format("; known keys here: {}", list);
    }
    error(n, dpath, msg, false);
  }

  static bool finite_number(const toml::node& n, double& v) {
    if (n.is_integer()) {
      v = static_cast<double>(n.as_integer()->get());
      return true;
    }
    if (n.is_floating_point()) {
      v = n.as_floating_point()->get();
      return std::isfinite(v);
    }
    return false;
  }

  void value(const toml::node& n, const KeyDef& d, const std::string& dpath) {
    const std::string allowed = d.allowed_text();
    switch (d.kind) {
      case KeyKind::Table:
        if (!n.is_table()) return error(&n, dpath, "must be a table ([" + d.path + "])");
        return table(*n.as_table(), d.path, dpath);
      case KeyKind::TableArray: {
        if (!n.is_array_of_tables())
          return error(&n, dpath, "must be an array of tables ([[" + d.path + "]])", false);
        const toml::array& arr = *n.as_array();
        for (std::size_t k = 0; k < arr.size(); ++k)
          table(*arr.get(k)->as_table(), d.path + "[]", fmt::format("{}[{}]", dpath, k + 1));
        return;
      }
      case KeyKind::Int: {
        if (!n.is_integer()) return error(&n, dpath, "must be an integer" + (allowed.empty() ? "" : " in " + allowed));
        const double v = static_cast<double>(n.as_integer()->get());
        if (!d.range.contains(v)) return error(&n, dpath, "out of range; allowed " + allowed);
        return;
      }
      case KeyKind::Float: {
        double v;
        if (!finite_number(n, v)) return error(&n, dpath, "must be a finite number" + (allowed.empty() ? "" : " in " + allowed));
        if (!d.range.contains(v)) return error(&n, dpath, "out of range; allowed " + allowed);
        return;
      }
      case KeyKind::Bool:
        if (!n.is_boolean()) return error(&n, dpath, "must be true or false");
        return;
      case KeyKind::String:
        if (!n.is_string()) return error(&n, dpath, "must be a string");
        return;
      case KeyKind::Choice: {
        if (!n.is_string()) return error(&n, dpath, "must be a string, " + allowed);
        const std::string s(n.as_string()->get());
        if (std::find(d.choices.begin(), d.choices.end(), s) != d.choices.end()) return;
        std::string best;
        std::size_t bd = 1000;
        for (const auto& c : d.choices)
          if (edit_distance(s, c) < bd) bd = edit_distance(s, c), best = c;
        return error(&n, dpath, "not allowed; " + allowed + (bd <= 2 ? fmt::format(" (did you mean \"{}\"?)", best) : ""));
      }
      case KeyKind::FloatList:
      case KeyKind::IntList: {
        const bool ints = d.kind == KeyKind::IntList;
        const char* what = ints ? "integers" : "numbers";
        if (!n.is_array() || n.as_array()->empty())
          return error(&n, dpath, fmt::format("must be a non-empty list of {}{}", what, allowed.empty() ? "" : ", " + allowed));
        const toml::array& a = *n.as_array();
        for (std::size_t k = 0; k < a.size(); ++k) {
          const toml::node& e = *a.get(k);
          double v = 0;
          if (!(ints ? e.is_integer() && finite_number(e, v) : finite_number(e, v)))
            return error(&n, dpath, fmt::format("element {} is not {}; must be a list of {}", k + 1, ints ? "an integer" : "a finite number", what));
          if (!d.range.contains(v)) return error(&n, dpath, fmt::format("element {} out of range; allowed {}", k + 1, allowed));
        }
        return;
      }
      case KeyKind::Vector:
      case KeyKind::Vector3:
      case KeyKind::IntVector:
      case KeyKind::BoolVector: {
        const std::size_t want = d.kind == KeyKind::Vector3 ? 3 : static_cast<std::size_t>(dim_);
        const char* what = d.kind == KeyKind::BoolVector ? "booleans" : d.kind == KeyKind::IntVector ? "integers" : "numbers";
        if (!n.is_array() || n.as_array()->size() != want)
          return error(&n, dpath, fmt::format("must be an array of {} {}{}", want, what,
                                              d.kind == KeyKind::Vector3 ? "" : fmt::format(" (dimension = {})", dim_)));
        const toml::array& a = *n.as_array();
        for (std::size_t k = 0; k < a.size(); ++k) {
          const toml::node& e = *a.get(k);
          double v = 0;
          bool ok = d.kind == KeyKind::BoolVector ? e.is_boolean()
                    : d.kind == KeyKind::IntVector ? e.is_integer() && finite_number(e, v)
                                                   : finite_number(e, v);
          if (!ok) return error(&n, dpath, fmt::format("must be an array of {} {}", want, what));
          if (d.kind != KeyKind::BoolVector && !d.range.contains(v))
            return error(&n, dpath, fmt::format("component {} out of range; allowed {}", k + 1, allowed));
        }
        return;
      }
    }
  }

  std::string file_;
  int dim_;
  const SourceTexts& texts_;
};

// ---------------------------------------------------------------------------------- conversion

// An integer node's value, or none for any other node. toml++'s value<std::int64_t>() would also
// convert a floating-point node, by a cast that is undefined for a value beyond int64's range
// (a fuzzed `dimension = 1e300`); a float where an integer belongs is the validator's to report.
std::optional<std::int64_t> integer_of(const toml::node& n) {
  if (const auto* i = n.as_integer()) return i->get();
  return std::nullopt;
}

class Reader {
 public:
  Reader(Validator& v, int dim) : v_(v), dim_(dim) {}

  const toml::node* node(const toml::table& t, const std::string& schema_path) const {
    const KeyDef* d = find_key(schema_path);
    return t.get(d->leaf());
  }
  // The schema default of a key as a parsed value, parsed once per key (a scenario of 10^5
  // walls reads a wall's defaults 10^5 times).
  const toml::table& default_of(const std::string& schema_path) const {
    static const toml::table none;
    const KeyDef* d = find_key(schema_path);
    if (!d || d->default_toml.empty()) return none;
    static std::mutex guard;
    static std::map<const KeyDef*, toml::table> parsed;
    const std::lock_guard<std::mutex> lock(guard);
    auto it = parsed.find(d);
    if (it == parsed.end())
      it = parsed.emplace(d, toml::parse(std::string_view("v = " + d->default_toml), std::string_view("schema"))).first;
    return it->second;
  }
  // A value node: the given one or the schema default. Null if neither (a required key that was
  // missing: already reported by the validator).
  template <class F>
  auto with(const toml::table& t, const std::string& path, F&& f, decltype(f(std::declval<const toml::node&>())) fallback) const {
    if (const toml::node* n = node(t, path)) return f(*n);
    if (const toml::node* n = default_of(path).get("v")) return f(*n);
    return fallback;
  }
  Real num(const toml::table& t, const std::string& path) const {
    return with(t, path, [](const toml::node& n) { return n.value<double>().value_or(0.0); }, 0.0);
  }
  std::int64_t integer(const toml::table& t, const std::string& path) const {
    return with(t, path, [](const toml::node& n) { return integer_of(n).value_or(0); }, std::int64_t{0});
  }
  bool boolean(const toml::table& t, const std::string& path) const {
    return with(t, path, [](const toml::node& n) { return n.value<bool>().value_or(false); }, false);
  }
  std::string str(const toml::table& t, const std::string& path) const {
    return with(t, path, [](const toml::node& n) { return n.value<std::string>().value_or(std::string()); }, std::string());
  }
  Vec3 vec(const toml::table& t, const std::string& path) const {
    return with(t, path, [&](const toml::node& n) {
      Vec3 out = Vec3::Zero();
      if (const toml::array* a = n.as_array())
        for (std::size_t k = 0; k < std::min<std::size_t>(a->size(), 3); ++k) {
          if (find_key(path)->kind == KeyKind::Vector && static_cast<int>(k) >= dim_) break;
          out[static_cast<int>(k)] = a->get(k)->value<double>().value_or(0.0);
        }
      return out;
    }, Vec3(Vec3::Zero()));
  }
  std::array<bool, 3> bools(const toml::table& t, const std::string& path) const {
    return with(t, path, [&](const toml::node& n) {
      std::array<bool, 3> out{false, false, false};
      if (const toml::array* a = n.as_array())
        for (std::size_t k = 0; k < a->size() && static_cast<int>(k) < dim_; ++k) out[k] = a->get(k)->value<bool>().value_or(false);
      return out;
    }, std::array<bool, 3>{false, false, false});
  }
  std::array<int, 3> ints(const toml::table& t, const std::string& path) const {
    return with(t, path, [&](const toml::node& n) {
      std::array<int, 3> out{1, 1, 1};
      if (const toml::array* a = n.as_array())
        for (std::size_t k = 0; k < a->size() && static_cast<int>(k) < dim_; ++k)
          out[k] = static_cast<int>(integer_of(*a->get(k)).value_or(1));
      return out;
    }, std::array<int, 3>{1, 1, 1});
  }
  std::vector<double> list(const toml::table& t, const std::string& path) const {
    return with(t, path, [&](const toml::node& n) {
      std::vector<double> out;
      if (const toml::array* a = n.as_array())
        for (std::size_t k = 0; k < a->size(); ++k) out.push_back(a->get(k)->value<double>().value_or(0.0));
      return out;
    }, std::vector<double>{});
  }
  bool has(const toml::table& t, const std::string& path) const { return node(t, path) != nullptr; }
  void error(const toml::table& t, const std::string& path, const std::string& display, const std::string& msg) const {
    const toml::node* n = node(t, path);
    v_.error(n ? n : &t, display, msg, n != nullptr);
  }

 private:
  Validator& v_;
  int dim_;
};

const toml::table* subtable(const toml::table& root, const std::string& name) {
  const toml::node* n = root.get(name);
  return n ? n->as_table() : nullptr;
}

// [material], [vessel] and [packing] (seed 000, Tables 1-7).
GenesisSpec convert_genesis(const toml::table& root, const Reader& rd, Validator& val, int dim) {
  static const toml::table empty;
  const toml::table& mt = subtable(root, "material") ? *subtable(root, "material") : empty;
  const toml::table& vt = subtable(root, "vessel") ? *subtable(root, "vessel") : empty;
  const toml::table& pt = subtable(root, "packing") ? *subtable(root, "packing") : empty;
  GenesisSpec g;
  MaterialSpec& m = g.material;
  const std::string M = "material.";
  m.name = rd.str(mt, M + "cm_matName");
  m.name_sav = rd.str(mt, M + "cm_matNameSAV");
  const std::int64_t type = rd.integer(mt, M + "cm_matType");
  if (type >= 5)
    rd.error(mt, M + "cm_matType", M + "cm_matType",
             "5 (user-defined) is not available in this version; allowed 0 (linear), 1 (contact-bonded), 2 (parallel-bonded), "
             "3 (soft-bonded), 4 (flat-jointed)");
  m.type = static_cast<MaterialType>(std::clamp<std::int64_t>(type, 0, 4));
  m.local_damping = rd.num(mt, M + "cm_localDampFac");
  m.density_code = static_cast<int>(rd.integer(mt, M + "cm_densityCode"));
  m.density = rd.num(mt, M + "cm_densityVal");
  if (rd.integer(mt, M + "cm_shape") == 1)
    rd.error(mt, M + "cm_shape", M + "cm_shape", "1 (clumps) is not available in this version; allowed 0 (balls)");
  m.d_mult = rd.num(mt, M + "cm_Dmult");
  const std::vector<double> lo = rd.list(mt, M + "cm_Dlo"), up = rd.list(mt, M + "cm_Dup");
  std::vector<double> types = rd.list(mt, M + "cm_typeSD"), vf = rd.list(mt, M + "cm_Vfrac");
  const std::size_t nsd = lo.size();
  if (types.empty()) types.assign(nsd, 0.0);
  if (vf.empty() && nsd == 1) vf = {1.0};
  if (rd.has(mt, M + "cm_nSD") && static_cast<std::size_t>(rd.integer(mt, M + "cm_nSD")) != nsd)
    rd.error(mt, M + "cm_nSD", M + "cm_nSD", fmt::format("must equal the number of distributions in cm_Dlo ({})", nsd));
  auto same_length = [&](const std::vector<double>& v, const char* key) {
    if (v.size() != nsd && rd.has(mt, M + key))
      rd.error(mt, M + key, M + key, fmt::format("has {} element(s); cm_Dlo has {}: one per size distribution", v.size(), nsd));
  };
  same_length(up, "cm_Dup");
  same_length(types, "cm_typeSD");
  same_length(vf, "cm_Vfrac");
  if (vf.empty() && nsd > 1) rd.error(mt, M + "cm_Dlo", M + "cm_Vfrac", "missing; required with more than one size distribution");
  if (up.size() == nsd && types.size() == nsd && vf.size() == nsd) {
    double sum = 0.0;
    for (std::size_t k = 0; k < nsd; ++k) {
      if (up[k] < lo[k])
        rd.error(mt, M + "cm_Dup", M + "cm_Dup", fmt::format("element {} ({:g}) is below cm_Dlo's ({:g}); D_u >= D_l", k + 1, up[k], lo[k]));
      m.gsd.push_back({static_cast<int>(types[k]), lo[k], up[k], vf[k]});
      sum += vf[k];
    }
    if (std::abs(sum - 1.0) > 1e-9)
      rd.error(mt, M + "cm_Vfrac", M + "cm_Vfrac", fmt::format("the volume fractions sum to {:g}; they must sum to 1", sum));
  }
  m.lnm = {rd.num(mt, M + "lnm_emod"), rd.num(mt, M + "lnm_krat"), rd.num(mt, M + "lnm_fric")};
  // Keys of another material type are a mistake, not something to ignore.
  const char* prefix[5] = {"lnm_", "cbm_", "pbm_", "sbm_", "fjm_"};
  for (auto&& [k, node] : mt) {
    const std::string key(k.str());
    for (int t = 1; t <= 4; ++t)
      if (key.rfind(prefix[t], 0) == 0 && t != static_cast<int>(m.type))
        val.error(&node, M + key,
                  fmt::format("applies to cm_matType = {} ({}); this material is cm_matType = {} ({})", t,
                              material_type_name(static_cast<MaterialType>(t)), static_cast<int>(m.type),
                              material_type_name(m.type)),
                  false);
  }
  auto need_positive = [&](const std::string& key) {
    if (!(rd.num(mt, M + key) > 0))
      rd.error(mt, M + key, M + key, fmt::format("must be > 0 for a {} material (the default 0 gives no stiffness)", material_type_name(m.type)));
  };
  switch (m.type) {
    case MaterialType::Linear:
      need_positive("lnm_emod");
      break;
    case MaterialType::ContactBonded:
      m.linear = {rd.num(mt, M + "cbm_emod"), rd.num(mt, M + "cbm_krat"), rd.num(mt, M + "cbm_fric")};
      m.igap = rd.num(mt, M + "cbm_igap");
      m.cb_tens = {rd.num(mt, M + "cbm_tens_m"), rd.num(mt, M + "cbm_tens_sd")};
      m.cb_shear = {rd.num(mt, M + "cbm_shears_m"), rd.num(mt, M + "cbm_shears_sd")};
      need_positive("cbm_emod");
      need_positive("lnm_emod");
      break;
    case MaterialType::ParallelBonded:
      m.linear = {rd.num(mt, M + "pbm_emod"), rd.num(mt, M + "pbm_krat"), rd.num(mt, M + "pbm_fric")};
      m.igap = rd.num(mt, M + "pbm_igap");
      m.pb_rmul = rd.num(mt, M + "pbm_rmul");
      m.pb_bemod = rd.num(mt, M + "pbm_bemod");
      m.pb_bkrat = rd.num(mt, M + "pbm_bkrat");
      m.pb_mcf = rd.num(mt, M + "pbm_mcf");
      m.pb_fa = rd.num(mt, M + "pbm_fa");
      m.pb_ten = {rd.num(mt, M + "pbm_ten_m"), rd.num(mt, M + "pbm_ten_sd")};
      m.pb_coh = {rd.num(mt, M + "pbm_coh_m"), rd.num(mt, M + "pbm_coh_sd")};
      need_positive("pbm_emod");
      need_positive("pbm_bemod");
      need_positive("lnm_emod");
      break;
    case MaterialType::SoftBonded:
      m.igap = rd.num(mt, M + "sbm_igap");
      m.sb_rmul = rd.num(mt, M + "sbm_rmul");
      m.sb_emod = rd.num(mt, M + "sbm_emod");
      m.sb_krat = rd.num(mt, M + "sbm_krat");
      m.sb_mcf = rd.num(mt, M + "sbm_mcf");
      m.sb_fa = rd.num(mt, M + "sbm_fa");
      m.sb_soft = rd.num(mt, M + "sbm_soft");
      m.sb_cut = rd.num(mt, M + "sbm_cut");
      m.sb_fric = rd.num(mt, M + "sbm_fric");
      m.sb_bmul = rd.num(mt, M + "sbm_bmul");
      m.sb_tmul = rd.num(mt, M + "sbm_tmul");
      m.sb_ten = {rd.num(mt, M + "sbm_ten_m"), rd.num(mt, M + "sbm_ten_sd")};
      m.sb_coh = {rd.num(mt, M + "sbm_coh_m"), rd.num(mt, M + "sbm_coh_sd")};
      need_positive("sbm_emod");
      need_positive("lnm_emod");
      break;
    case MaterialType::FlatJointed: {
      m.igap = rd.num(mt, M + "fjm_igap");
      m.fj_B = rd.num(mt, M + "fjm_B_frac");
      m.fj_G = rd.num(mt, M + "fjm_G_frac");
      m.fj_gap = {rd.num(mt, M + "fjm_G_m"), rd.num(mt, M + "fjm_G_sd")};
      m.fj_nr = static_cast<int>(rd.integer(mt, M + "fjm_Nr"));
      m.fj_nal = static_cast<int>(rd.integer(mt, M + "fjm_Nal"));
      m.fj_rmul_code = static_cast<int>(rd.integer(mt, M + "fjm_rmulCode"));
      m.fj_rmul = rd.num(mt, M + "fjm_rmulVal");
      m.linear = {rd.num(mt, M + "fjm_emod"), rd.num(mt, M + "fjm_krat"), rd.num(mt, M + "fjm_fric")};
      m.fj_ten = {rd.num(mt, M + "fjm_ten_m"), rd.num(mt, M + "fjm_ten_sd")};
      m.fj_coh = {rd.num(mt, M + "fjm_coh_m"), rd.num(mt, M + "fjm_coh_sd")};
      m.fj_fa = rd.num(mt, M + "fjm_fa");
      for (const char* key : {"fjm_B_frac", "fjm_G_frac"})
        if (!rd.has(mt, M + key)) val.error(&mt, M + key, "missing; required for a flat-jointed material (a fraction in [0, 1])", false);
      if (m.fj_B + m.fj_G > 1.0 + 1e-12)
        rd.error(mt, M + "fjm_G_frac", M + "fjm_B_frac + fjm_G_frac",
                 fmt::format("the bonded and gapped fractions sum to {:g}; they must not exceed 1 (the slit fraction is "
                             "1 - phi_B - phi_G)",
                             m.fj_B + m.fj_G));
      if (dim == 2 && rd.has(mt, M + "fjm_Nal"))
        rd.error(mt, M + "fjm_Nal", M + "fjm_Nal", "3D only: in 2D fjm_Nr is the number of elements");
      need_positive("fjm_emod");
      need_positive("lnm_emod");
      break;
    }
    default:
      break;
  }

  const std::string V = "vessel.";
  VesselSpec& v = g.vessel;
  v.type = static_cast<int>(rd.integer(vt, V + "mv_type"));
  v.shape = static_cast<int>(rd.integer(vt, V + "mv_shape"));
  v.H = rd.num(vt, V + "mv_H");
  v.W = rd.num(vt, V + "mv_W");
  v.D = rd.num(vt, V + "mv_D");
  v.expand = rd.num(vt, V + "mv_expandFac");
  v.inset_l = rd.num(vt, V + "mv_insetLFac");
  v.inset_d = rd.num(vt, V + "mv_insetDFac");
  v.emod = rd.num(vt, V + "mv_emod");
  g.keep_vessel = rd.boolean(vt, V + "keep");
  if (v.shape != 0 && (dim == 2 || v.type == 1))
    rd.error(vt, V + "mv_shape", V + "mv_shape",
             dim == 2 ? "must be 0 in 2D (a rectangle)" : "must be 0 for a periodic vessel (a brick)");
  if (v.shape != 2 && !rd.has(vt, V + "mv_W")) rd.error(vt, V + "mv_H", V + "mv_W", "missing; required for this vessel shape");
  if (v.shape == 2 && rd.has(vt, V + "mv_W")) rd.error(vt, V + "mv_W", V + "mv_W", "not used for a sphere (its diameter is mv_H)");
  if (dim == 3 && v.shape == 0 && !rd.has(vt, V + "mv_D")) rd.error(vt, V + "mv_H", V + "mv_D", "missing; required for a 3D cuboid");
  if ((dim == 2 || v.shape != 0) && rd.has(vt, V + "mv_D"))
    rd.error(vt, V + "mv_D", V + "mv_D", dim == 2 ? "not used in 2D (D = 1, unit thickness)" : "used only by the cuboid");
  if (v.type == 0 && !rd.has(vt, V + "mv_emod")) rd.error(vt, V + "mv_type", V + "mv_emod", "missing; required for a physical vessel");
  if (rd.has(vt, V + "installed_stress")) {
    v.installed = true;
    v.installed_stress = rd.vec(vt, V + "installed_stress");
    if (v.type != 1) rd.error(vt, V + "installed_stress", V + "installed_stress", "applies to a periodic vessel (mv_type = 1)");
  }
  if (v.shape == 2) v.W = v.D = v.H;
  if (v.shape == 1) v.D = v.W;
  if (dim == 2) v.D = 1.0;

  const std::string P = "packing.";
  PackingSpec& p = g.packing;
  p.seed = static_cast<std::uint64_t>(rd.integer(pt, P + "pk_seed"));
  p.Pm = rd.num(pt, P + "pk_Pm");
  p.PTol = rd.num(pt, P + "pk_PTol");
  p.ratio_limit = rd.num(pt, P + "pk_ARatLimit");
  p.step_limit = rd.integer(pt, P + "pk_stepLimit");
  p.proc = static_cast<int>(rd.integer(pt, P + "pk_procCode"));
  p.nc = rd.has(pt, P + "pk_nc") ? rd.num(pt, P + "pk_nc") : (p.proc == 0 ? (dim == 3 ? 0.58 : 0.25) : (dim == 3 ? 0.35 : 0.08));
  p.fric_ca = rd.num(pt, P + "pk_fricCA");
  p.v_limit = rd.num(pt, P + "pk_vLimit");
  if (p.proc == 0 && !rd.has(pt, P + "pk_vLimit"))
    rd.error(pt, P + "pk_procCode", P + "pk_vLimit", "missing; required for boundary contraction (pk_procCode = 0)");
  if (v.installed) {
    Real mean = 0.0;
    for (int a = 0; a < dim; ++a) mean -= v.installed_stress[a] / dim;
    if (p.proc != 0)
      rd.error(pt, P + "pk_procCode", P + "pk_procCode", "must be 0 (boundary contraction) with vessel.installed_stress");
    else if (std::abs(p.Pm - mean) > 1e-6 * std::abs(mean))
      rd.error(pt, P + "pk_Pm", P + "pk_Pm",
               fmt::format("must be the mean pressure of vessel.installed_stress, {:.9g} Pa", mean));
  }
  if (p.proc == 1 && rd.has(pt, P + "pk_fricCA"))
    rd.error(pt, P + "pk_fricCA", P + "pk_fricCA", "applies to boundary contraction (pk_procCode = 0); grain scaling packs with mu = 0");
  return g;
}

Scenario convert(const toml::table& root, const std::string& file, Validator& val, int dim) {
  Scenario s;
  Reader rd(val, dim);
  static const toml::table empty;
  auto sect = [&](const toml::table& parent, const std::string& name) -> const toml::table& {
    const toml::table* t = subtable(parent, name);
    return t ? *t : empty;
  };
  s.file = file;
  s.dim = dim;
  const toml::table& sc = sect(root, "scenario");
  s.name = rd.str(sc, "scenario.name");
  // The name becomes the output folder runs/<name> and file names: a plain name, never a path.
  const bool plain = s.name != "." && s.name != ".." && s.name.size() <= 200 &&
                     std::all_of(s.name.begin(), s.name.end(), [](char c) {
                       return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == '+' || c == '=';
                     });
  if (!plain)
    rd.error(sc, "scenario.name", "scenario.name",
             "must be a plain name of at most 200 letters, digits and the characters _ - . + = (it names the output folder "
             "runs/<name>; give --out for a folder elsewhere)");
  if (s.name.empty()) s.name = std::filesystem::path(file).stem().string();
  s.description = rd.str(sc, "scenario.description");
  s.units = rd.str(sc, "scenario.units");
  s.seed = static_cast<std::uint64_t>(rd.integer(sc, "scenario.seed"));

  const bool spring = subtable(root, "spring_network") != nullptr;
  const bool genesis = subtable(root, "material") != nullptr;
  int lab_tests = 0;
  const char* lab_name = "compression";
  for (const char* t : {"compression", "diametral", "tension"})
    if (subtable(root, t)) {
      ++lab_tests;
      lab_name = t;
    }
  const bool lab = lab_tests > 0;
  const bool soft = subtable(root, "soft_grains") != nullptr || subtable(root, "compaction") != nullptr;
  if (soft) {
    for (const char* other : {"domain", "particles", "contact", "walls", "measure", "run", "neighbor", "integration", "spring_network",
                              "triaxial", "material", "vessel", "packing", "specimen", "compression", "diametral", "tension"})
      if (root.get(other))
        val.error(root.get(other), other,
                  "not used with [soft_grains] and [compaction], which make the deformable grains, their contacts and "
                  "the loading (docs/lab/compaction.md)",
                  false);
    for (const char* need : {"soft_grains", "compaction"})
      if (!subtable(root, need))
        val.error(&root, need, fmt::format("missing; [soft_grains] and [compaction] go together"), false);
    if (dim != 2) val.error(&root, "scenario.dimension", "must be 2 with [soft_grains] (the seed's grains are 2D, plane strain)", false);
  }
  if (lab_tests > 1)
    val.error(&root, lab_name, "one lab test per scenario: give one of [compression], [diametral] and [tension]", false);
  if (lab) {
    for (const char* other : {"domain", "particles", "contact", "walls", "measure", "run", "spring_network", "triaxial", "material",
                              "vessel", "packing"})
      if (root.get(other))
        val.error(root.get(other), other,
                  fmt::format("not used with [{}]: the test loads its specimen ([specimen]) and makes its platens", lab_name), false);
    if (!subtable(root, "specimen")) val.error(&root, "specimen", fmt::format("missing; required ([specimen]) with [{}]", lab_name), false);
  } else if (root.get("specimen")) {
    val.error(root.get("specimen"), "specimen", "used only with a lab test ([compression], [diametral] or [tension])", false);
  }
  if (lab || soft) {
    // nothing else is required
  } else if (!spring && !genesis) {
    for (const char* need : {"domain", "particles", "contact"})
      if (!subtable(root, need))
        val.error(&root, need, fmt::format("missing; required ([{}]) unless [spring_network] or [material] is given", need),
                  false);
  }
  if (genesis) {
    for (const char* other : {"domain", "particles", "contact", "walls", "measure", "run", "spring_network", "triaxial"})
      if (root.get(other))
        val.error(root.get(other), other,
                  "not used with [material]: material genesis makes its own vessel, grains and laws, and runs until "
                  "the material is packed and finalized",
                  false);
    for (const char* need : {"vessel", "packing"})
      if (!subtable(root, need)) val.error(&root, need, fmt::format("missing; required ([{}]) with [material]", need), false);
  } else {
    for (const char* only : {"vessel", "packing"})
      if (root.get(only)) val.error(root.get(only), only, "used only with [material] (material genesis)", false);
  }
  if (spring) {
    for (const char* other : {"domain", "particles", "contact", "walls", "measure"})
      if (root.get(other))
        val.error(root.get(other), other,
                  fmt::format("not used with [spring_network], which makes its own box, particles and laws"), false);
  }
  if (subtable(root, "triaxial") && !spring)
    val.error(root.get("triaxial"), "triaxial", "needs a periodic specimen: give [spring_network]", false);

  const toml::table& dom = sect(root, "domain");
  s.box.dim = dim;
  s.box.lo = rd.vec(dom, "domain.lo");
  s.box.hi = rd.vec(dom, "domain.hi");
  s.box.periodic = rd.bools(dom, "domain.periodic");
  s.box.strain_rate = rd.vec(dom, "domain.strain_rate");
  if (dim == 2) {
    s.box.lo.z() = -0.5;
    s.box.hi.z() = 0.5;  // unit thickness
  }
  if (rd.has(dom, "domain.lo") && rd.has(dom, "domain.hi")) {
    for (int a = 0; a < dim; ++a)
      if (!(s.box.hi[a] > s.box.lo[a]))
        rd.error(dom, "domain.hi", "domain.hi", fmt::format("must exceed domain.lo on every axis (axis {})", "xyz"[a]));
  }

  const toml::table& pt = sect(root, "particles");
  // Every way of making particles is refused before its allocation when the particles would not
  // fit in memory (a plain run's peak: 0.4 kB per particle measured in 2D, with room for 3D
  // contact lists).
  auto beyond_memory = [&](const toml::table& t, const char* key, double count) {
    const double cap = max_items_in_memory(1.0e3);
    if (cap > 0 && count > cap)
      rd.error(t, key, key,
               fmt::format("asks for {:.3g} particles, which need about {:.1f} GB of memory (1.0 kB per particle), and this "
                           "machine has {:.1f} GB; at most about {:.3g} particles fit",
                           count, count * 1e3 / 1e9, machine_memory_bytes() / 1e9, cap));
  };
  s.density = rd.num(pt, "particles.density");
  s.density_code = rd.str(pt, "particles.density_code");
  if (const toml::table* c = subtable(pt, "cloud")) {
    CloudSpec cs;
    cs.count = rd.integer(*c, "particles.cloud.count");
    cs.diameter_lo = rd.num(*c, "particles.cloud.diameter_lo");
    cs.diameter_up = rd.num(*c, "particles.cloud.diameter_up");
    cs.diameter_mult = rd.num(*c, "particles.cloud.diameter_mult");
    cs.distribution = rd.str(*c, "particles.cloud.distribution");
    cs.region_lo = rd.vec(*c, "particles.cloud.region_lo");
    cs.region_hi = rd.vec(*c, "particles.cloud.region_hi");
    cs.velocity_sd = rd.num(*c, "particles.cloud.velocity_sd");
    cs.attempts = rd.integer(*c, "particles.cloud.attempts");
    beyond_memory(*c, "particles.cloud.count", static_cast<double>(cs.count));
    if (cs.diameter_up < cs.diameter_lo)
      rd.error(*c, "particles.cloud.diameter_up", "particles.cloud.diameter_up",
               fmt::format("must be >= diameter_lo ({:g})", cs.diameter_lo));
    if (rd.has(*c, "particles.cloud.region_lo") && rd.has(*c, "particles.cloud.region_hi")) {
      for (int a = 0; a < dim; ++a) {
        if (!(cs.region_hi[a] - cs.region_lo[a] >= cs.diameter_up * cs.diameter_mult)) {
          rd.error(*c, "particles.cloud.region_hi", "particles.cloud.region_hi",
                   fmt::format("the region must be at least one largest diameter ({:g}) wide on every axis (axis {})",
                               cs.diameter_up * cs.diameter_mult, "xyz"[a]));
          break;
        }
        if (!s.box.periodic[a] && (cs.region_lo[a] < s.box.lo[a] || cs.region_hi[a] > s.box.hi[a])) {
          rd.error(*c, "particles.cloud.region_hi", "particles.cloud.region_lo/region_hi",
                   fmt::format("the region must lie inside the domain on bounded axis {}", "xyz"[a]));
          break;
        }
      }
    }
    s.cloud = cs;
  }
  if (const toml::table* l = subtable(pt, "lattice")) {
    LatticeSpec ls;
    ls.kind = rd.str(*l, "particles.lattice.kind");
    ls.counts = rd.ints(*l, "particles.lattice.counts");
    ls.spacing = rd.num(*l, "particles.lattice.spacing");
    ls.radius = rd.num(*l, "particles.lattice.radius");
    ls.origin = rd.vec(*l, "particles.lattice.origin");
    ls.jitter = rd.num(*l, "particles.lattice.jitter");
    ls.velocity_sd = rd.num(*l, "particles.lattice.velocity_sd");
    beyond_memory(*l, "particles.lattice.counts",
                  static_cast<double>(ls.counts[0]) * ls.counts[1] * (dim == 3 ? static_cast<double>(ls.counts[2]) : 1.0));
    const bool is2d = ls.kind == "square" || ls.kind == "hexagonal";
    if (!ls.kind.empty() && is2d != (dim == 2))
      rd.error(*l, "particles.lattice.kind", "particles.lattice.kind",
               fmt::format("\"{}\" is a {}D lattice but scenario.dimension = {}", ls.kind, is2d ? 2 : 3, dim));
    s.lattice = ls;
  }
  if (const toml::node* ln = pt.get("list"); ln && ln->is_array_of_tables()) {
    const toml::array& arr = *ln->as_array();
    for (std::size_t k = 0; k < arr.size(); ++k) {
      const toml::table& e = *arr.get(k)->as_table();
      ParticleSpec p;
      p.position = rd.vec(e, "particles.list[].position");
      p.radius = rd.num(e, "particles.list[].radius");
      p.velocity = rd.vec(e, "particles.list[].velocity");
      p.angular_velocity = rd.vec(e, "particles.list[].angular_velocity");
      p.fix_velocity = rd.boolean(e, "particles.list[].fix_velocity");
      p.fix_spin = rd.boolean(e, "particles.list[].fix_spin");
      if (dim == 2 && (p.angular_velocity.x() != 0 || p.angular_velocity.y() != 0))
        rd.error(e, "particles.list[].angular_velocity", fmt::format("particles.list[{}].angular_velocity", k + 1),
                 "in 2D only the z component may be non-zero");
      s.list.push_back(p);
    }
  }
  if (!spring && subtable(root, "particles") && !s.cloud && !s.lattice && s.list.empty())
    val.error(&pt, "particles", "no particles: give particles.cloud, particles.lattice or [[particles.list]]", false);

  const toml::table& ct = sect(root, "contact");
  s.contact_model = rd.str(ct, "contact.model");
  s.contact.emod = rd.num(ct, "contact.emod");
  s.contact.krat = rd.num(ct, "contact.krat");
  s.contact.fric = rd.num(ct, "contact.fric");
  s.contact.dn = rd.num(ct, "contact.dn");
  s.contact.ds = rd.num(ct, "contact.ds");

  if (const toml::node* wn = root.get("walls"); wn && wn->is_array_of_tables()) {
    const toml::array& arr = *wn->as_array();
    for (std::size_t k = 0; k < arr.size(); ++k) {
      const toml::table& e = *arr.get(k)->as_table();
      const std::string at = fmt::format("walls[{}]", k + 1);
      Wall w;
      w.gid = static_cast<Gid>(k);
      w.name = rd.str(e, "walls[].name");
      if (w.name.empty()) w.name = fmt::format("wall{}", k + 1);
      const std::string type = rd.str(e, "walls[].type");
      auto need = [&](const char* key) {
        if (!e.contains(key))
          val.error(&e, at + "." + key, fmt::format("missing; required for type = \"{}\"", type), false);
      };
      auto nonzero = [&](const std::string& path, const char* key) {
        const Vec3 v = rd.vec(e, path);
        if (e.contains(key) && v.norm() == 0.0) rd.error(e, path, at + "." + key, "must not be the zero vector");
        return v.norm() > 0 ? Vec3(v.normalized()) : Vec3(Vec3::UnitZ());
      };
      w.point = rd.vec(e, "walls[].point");
      w.p1 = rd.vec(e, "walls[].p1");
      w.p2 = rd.vec(e, "walls[].p2");
      w.velocity = rd.vec(e, "walls[].velocity");
      w.radius = rd.num(e, "walls[].radius");
      w.height = rd.num(e, "walls[].height");
      w.radial_velocity = rd.num(e, "walls[].radial_velocity");
      w.material.emod = rd.num(e, "walls[].emod");
      w.material.krat = rd.num(e, "walls[].krat");
      w.material.fric = rd.num(e, "walls[].fric");
      w.material.dn = rd.num(e, "walls[].dn");
      w.material.ds = rd.num(e, "walls[].ds");
      if (type == "plane") {
        w.type = WallType::Plane;
        need("point");
        need("normal");
        w.normal = nonzero("walls[].normal", "normal");
      } else if (type == "segment") {
        w.type = WallType::Segment;
        if (dim != 2) rd.error(e, "walls[].type", at + ".type", "segment walls are 2D only; use a plane in 3D");
        need("p1");
        need("p2");
        if (e.contains("p1") && e.contains("p2") && (w.p1 - w.p2).norm() == 0.0)
          rd.error(e, "walls[].p2", at + ".p2", "must differ from p1");
      } else if (type == "cylinder") {
        w.type = WallType::Cylinder;
        if (dim != 3) rd.error(e, "walls[].type", at + ".type", "cylinder walls are 3D only; use segments in 2D");
        need("point");
        need("axis");
        need("radius");
        w.axis = nonzero("walls[].axis", "axis");
      }
      if (type != "cylinder" && (e.contains("radius") || e.contains("radial_velocity") || e.contains("height")))
        val.error(&e, at, fmt::format("radius, height and radial_velocity apply only to cylinders (type = \"{}\")", type),
                  false);
      s.walls.push_back(w);
    }
  }

  const toml::table& it = sect(root, "integration");
  s.dt = rd.num(it, "integration.dt");
  s.safety = rd.num(it, "integration.safety");
  s.local_damping = rd.num(it, "integration.local_damping");
  s.gravity = rd.vec(it, "integration.gravity");
  if (spring && s.gravity.norm() > 0)
    rd.error(it, "integration.gravity", "integration.gravity",
             "not used with [spring_network]: a periodic specimen has no weight to carry; remove it");

  const toml::table& nb = sect(root, "neighbor");
  s.skin = rd.num(nb, "neighbor.skin");
  s.sort_every = static_cast<int>(rd.integer(nb, "neighbor.sort_every"));

  const toml::table& rn = sect(root, "run");
  s.steps = rd.integer(rn, "run.steps");
  if (!rn.contains("steps")) {
    if (spring || genesis || lab || soft) s.steps = 1000000000000000LL;
    else val.error(subtable(root, "run") ? &rn : &root, "run.steps", "missing; required (integer, [1, 1e+15])", false);
  }
  s.end_time = rd.num(rn, "run.end_time");
  s.ratio_limit = rd.num(rn, "run.ratio_limit");
  s.check_every = rd.integer(rn, "run.check_every");

  if (const toml::table* sn = subtable(root, "spring_network")) {
    SpringNetworkScenario n;
    const std::string P = "spring_network.";
    n.particles = static_cast<std::size_t>(rd.integer(*sn, P + "particles"));
    n.volume_fraction = rd.num(*sn, P + "volume_fraction");
    n.mass = rd.num(*sn, P + "mass");
    n.diameter = rd.num(*sn, P + "diameter");
    n.bond_cutoff = rd.num(*sn, P + "bond_cutoff");
    n.pair_cutoff = rd.num(*sn, P + "pair_cutoff");
    n.damping = rd.num(*sn, P + "damping");
    n.material = rd.str(*sn, P + "material");
    n.grains = static_cast<std::size_t>(rd.integer(*sn, P + "grains"));
    n.grain_volume_fraction = rd.num(*sn, P + "grain_volume_fraction");
    n.plastic_stretch = rd.num(*sn, P + "plastic_stretch");
    n.packing_iterations = static_cast<int>(rd.integer(*sn, P + "packing_iterations"));
    n.packing_overlap = rd.num(*sn, P + "packing_overlap");
    n.data_file = rd.str(*sn, P + "data_file");
    if (!n.data_file.empty() && std::filesystem::path(n.data_file).is_relative())
      n.data_file = (std::filesystem::path(file).parent_path() / n.data_file).string();
    n.replicate = rd.ints(*sn, P + "replicate");
    if (n.data_file.empty() && !sn->contains("particles"))
      val.error(sn, "spring_network.particles", "missing; required unless spring_network.data_file is given", false);
    // Table 1 presets (seed 001): k_b,BB = k_b,BG = k, k_b,GG = 10 k; eps_max,BB = 0.5;
    // eps_p,BG = eps_p,BB; GG bonds elastic and unbreakable; k_p = k for every class.
    const bool plastic = n.material == "elastic_plastic_strong" || n.material == "elastic_plastic_weak";
    const bool weak = n.material == "elastic_weak" || n.material == "elastic_plastic_weak";
    const Real eps_p_bb = plastic ? 0.05 : 0.5, eps_max_bg = weak ? 0.05 : 0.5;
    n.bond = {{{1.0, eps_p_bb, 0.5}, {1.0, eps_p_bb, eps_max_bg}, {10.0, 1e9, 1e9}}};
    const char* cls[3] = {"BB", "BG", "GG"};
    const toml::table* bt = subtable(*sn, "bonds");
    for (int c = 0; c < 3; ++c) {
      const toml::table* t = bt ? subtable(*bt, cls[c]) : nullptr;
      if (!t) continue;
      const std::string base = std::string("spring_network.bonds.") + cls[c] + ".";
      const char* keys[3] = {"k", "eps_p", "eps_max"};
      for (int q = 0; q < 3; ++q)
        if (t->contains(keys[q])) n.bond[c][q] = rd.num(*t, base + keys[q]);
    }
    if (const toml::table* pt2 = subtable(*sn, "pairs")) {
      const char* keys[3] = {"k_BB", "k_BG", "k_GG"};
      for (int c = 0; c < 3; ++c)
        if (pt2->contains(keys[c])) n.pair_k[c] = rd.num(*pt2, std::string("spring_network.pairs.") + keys[c]);
    }
    s.spring_network = n;
  }
  if (soft) {
    static const toml::table none;
    const toml::table& st = subtable(root, "soft_grains") ? *subtable(root, "soft_grains") : none;
    const toml::table& ct = subtable(root, "compaction") ? *subtable(root, "compaction") : none;
    SoftGrainsSpec g;
    const std::string P = "soft_grains.";
    g.distribution = rd.str(st, P + "distribution");
    // Table 1 / Appendix A presets.
    if (g.distribution == "narrow_gaussian") {
      g.r_min = 4e-3, g.r_max = 6e-3, g.beta_a = g.beta_b = 3.0, g.sve_size = 0.050;
    } else if (g.distribution == "wide_gaussian") {
      g.r_min = 2e-3, g.r_max = 8e-3, g.beta_a = 1.5, g.beta_b = 2.8, g.sve_size = 0.050;
    } else if (g.distribution == "square_lattice") {
      g.r_min = g.r_max = 6.25e-3;
    }
    if (g.distribution == "beta")
      for (const char* need : {"r_min", "r_max", "beta_a", "beta_b", "sve_size"})
        if (!rd.has(st, P + need)) rd.error(st, P + "distribution", P + need, "missing; required with distribution = \"beta\"");
    if (rd.has(st, P + "r_min")) g.r_min = rd.num(st, P + "r_min");
    if (rd.has(st, P + "r_max")) g.r_max = rd.num(st, P + "r_max");
    if (g.distribution == "square_lattice") g.r_min = g.r_max;
    if (rd.has(st, P + "beta_a")) g.beta_a = rd.num(st, P + "beta_a");
    if (rd.has(st, P + "beta_b")) g.beta_b = rd.num(st, P + "beta_b");
    if (rd.has(st, P + "sve_size")) g.sve_size = rd.num(st, P + "sve_size");
    if (g.r_max < g.r_min) rd.error(st, P + "r_max", P + "r_max", fmt::format("must be >= r_min ({:g} m)", g.r_min));
    if (g.distribution != "square_lattice" && g.r_max > 0 && g.sve_size < 4 * g.r_max)
      rd.error(st, P + "sve_size", P + "sve_size", fmt::format("must be at least 4 r_max ({:g} m): a grain must not meet its own image", 4 * g.r_max));
    g.packing_fraction = rd.num(st, P + "packing_fraction");
    g.realisation = static_cast<int>(rd.integer(st, P + "realisation"));
    g.parent_size = rd.num(st, P + "parent_size");
    g.sve_samples = static_cast<int>(rd.integer(st, P + "sve_samples"));
    g.gap = rd.num(st, P + "gap");
    // The parent is packed with radii (1 + gap) r: that packing must stay below 2D random jamming.
    if (g.distribution != "square_lattice" && g.packing_fraction * (1 + g.gap) * (1 + g.gap) > 0.86)
      rd.error(st, P + "gap", P + "gap",
               fmt::format("packing_fraction (1 + gap)^2 = {:.4g} must not exceed 0.86 (the disks would jam before they "
                           "stop overlapping); lower gap or packing_fraction",
                           g.packing_fraction * (1 + g.gap) * (1 + g.gap)));
    g.lattice_count = static_cast<int>(rd.integer(st, P + "lattice_count"));
    g.E = rd.num(st, P + "E");
    g.nu = rd.num(st, P + "nu");
    g.density = rd.num(st, P + "density");
    g.rings = static_cast<int>(rd.integer(st, P + "rings"));
    g.mu = rd.num(st, P + "mu");
    g.contact_stiffness = rd.num(st, P + "contact_stiffness");
    {
      // Refused before the assembly is made when it would not fit in memory: each deformable
      // grain of the SVE holds a mesh of about 6 rings^2 triangles (about 2 kB times rings^2 with
      // its nodes, FIRE state and contact boundary), the parent assembly 200 B a disk.
      const bool lattice = g.distribution == "square_lattice";
      const Real r_mean = g.r_min + (g.r_max - g.r_min) * g.beta_a / (g.beta_a + g.beta_b);
      const double sve = lattice ? static_cast<double>(g.lattice_count) * g.lattice_count
                                 : (r_mean > 0 ? g.packing_fraction * g.sve_size * g.sve_size / (kPi * r_mean * r_mean) : 0.0);
      const double parent = lattice ? 0.0 : sve * g.parent_size * g.parent_size;
      const double bytes = sve * 2.0e3 * g.rings * g.rings + parent * 200.0;
      const double have = machine_memory_bytes();
      if (have > 0 && bytes > 0.9 * have)
        rd.error(st, lattice ? P + "lattice_count" : P + "sve_size", lattice ? P + "lattice_count" : P + "sve_size",
                 fmt::format("makes about {:.3g} deformable grains (and a parent assembly of {:.3g} disks), which need about "
                             "{:.1f} GB of memory, and this machine has {:.1f} GB",
                             sve, parent, bytes / 1e9, have / 1e9));
    }
    s.soft_grains = g;
    CompactionSpec c;
    const std::string C = "compaction.";
    c.increment = rd.num(ct, C + "increment");
    c.max_delta = rd.num(ct, C + "max_delta");
    c.end_psi = rd.num(ct, C + "end_psi");
    c.force_tolerance = rd.num(ct, C + "force_tolerance");
    c.max_iterations = static_cast<int>(rd.integer(ct, C + "max_iterations"));
    c.analyse_every = static_cast<int>(rd.integer(ct, C + "analyse_every"));
    c.void_resolution = rd.num(ct, C + "void_resolution");
    c.connectivity = static_cast<int>(rd.integer(ct, C + "connectivity"));
    if (c.connectivity != 4 && c.connectivity != 8) rd.error(ct, C + "connectivity", C + "connectivity", "must be 4 or 8");
    c.screen_a_min = rd.num(ct, C + "screen_a_min");
    c.birth_death_a_min = rd.num(ct, C + "birth_death_a_min");
    c.permeability_classes = static_cast<int>(rd.integer(ct, C + "permeability_classes"));
    c.pdf_bins = static_cast<int>(rd.integer(ct, C + "pdf_bins"));
    c.fit_sigma_min = rd.num(ct, C + "fit_sigma_min");
    s.compaction = c;
  }
  if (genesis) s.genesis = convert_genesis(root, rd, val, dim);
  if (lab) {
    static const toml::table none;
    const toml::table& spt = subtable(root, "specimen") ? *subtable(root, "specimen") : none;
    SpecimenSource src;
    const auto folder = std::filesystem::path(file).parent_path();
    const bool has_file = rd.has(spt, "specimen.file"), has_gen = rd.has(spt, "specimen.genesis");
    if (has_file == has_gen && subtable(root, "specimen"))
      val.error(&spt, "specimen", "give exactly one of specimen.file and specimen.genesis", false);
    if (has_file) src.file = (folder / rd.str(spt, "specimen.file")).string();
    if (has_gen) src.genesis = (folder / rd.str(spt, "specimen.genesis")).string();
    for (const std::string& f : {src.file, src.genesis})
      if (!f.empty() && !std::filesystem::exists(f))
        rd.error(spt, has_file ? "specimen.file" : "specimen.genesis", has_file ? "specimen.file" : "specimen.genesis",
                 fmt::format("no such file: {}", f));
    const std::string S = "specimen.";
    CarveSpec& cv = src.carve;
    cv.shape = rd.str(spt, S + "carve");
    if (cv.shape == "none") cv.shape.clear();
    const bool shape_ok = cv.shape.empty() || (dim == 3 && (cv.shape == "cuboid" || cv.shape == "cylinder")) ||
                          (dim == 2 && (cv.shape == "rectangle" || cv.shape == "disk"));
    if (!shape_ok)
      rd.error(spt, S + "carve", S + "carve",
               dim == 3 ? "must be \"none\", \"cuboid\" or \"cylinder\" in 3D" : "must be \"none\", \"rectangle\" or \"disk\" in 2D");
    cv.H = rd.num(spt, S + "carve_H");
    cv.W = rd.num(spt, S + "carve_W");
    cv.D = rd.num(spt, S + "carve_D");
    if (rd.has(spt, S + "carve_center")) cv.center = rd.vec(spt, S + "carve_center");
    if (!cv.shape.empty()) {
      if (!rd.has(spt, S + "carve_W")) rd.error(spt, S + "carve", S + "carve_W", "missing; required to carve (the width, or diameter)");
      if (cv.shape != "disk" && !rd.has(spt, S + "carve_H"))
        rd.error(spt, S + "carve", S + "carve_H", "missing; required to carve a " + cv.shape);
      if (cv.shape == "cuboid" && !rd.has(spt, S + "carve_D")) rd.error(spt, S + "carve", S + "carve_D", "missing; required to carve a cuboid");
      if (cv.shape != "cuboid" && rd.has(spt, S + "carve_D"))
        rd.error(spt, S + "carve_D", S + "carve_D", "applies to a cuboid (the depth along y)");
      if (cv.shape == "disk" && rd.has(spt, S + "carve_H"))
        rd.error(spt, S + "carve_H", S + "carve_H", "does not apply to a disk (its diameter is carve_W)");
    } else {
      for (const char* k : {"carve_H", "carve_W", "carve_D", "carve_center"})
        if (rd.has(spt, S + k)) rd.error(spt, S + k, S + k, "applies only when specimen.carve names a shape");
    }
    s.specimen = src;
    auto stages_check = [&](const toml::table& t, const std::string& P, int load_code, const std::vector<Real>& stages) {
      if (load_code == 1 && stages.empty())
        rd.error(t, P + "loadCode", P + "stages", "missing; required for multi-stage loading (loadCode = 1)");
      if (load_code == 0 && !stages.empty()) rd.error(t, P + "stages", P + "stages", "applies to multi-stage loading (loadCode = 1)");
      for (Real st : stages)
        if (st == 0.0) rd.error(t, P + "stages", P + "stages", "an axial-strain increment of 0 never ends");
    };
    if (const toml::table* ctp = subtable(root, "compression")) {
      const toml::table& ctt = *ctp;
      CompressionSpec c;
      const std::string C = "compression.";
      c.test_type = static_cast<int>(rd.integer(ctt, C + "ct_testType"));
      c.Pc = rd.num(ctt, C + "ct_Pc");
      c.e_rate = rd.num(ctt, C + "ct_eRate");
      c.load_code = static_cast<int>(rd.integer(ctt, C + "ct_loadCode"));
      c.load_fac = rd.num(ctt, C + "ct_loadFac");
      c.PTol = rd.num(ctt, C + "ct_PTol");
      c.ratio_limit = rd.num(ctt, C + "ct_ARatLimit");
      c.step_limit = rd.integer(ctt, C + "ct_stepLimit");
      c.v_limit = rd.num(ctt, C + "ct_vLimit");
      c.stages = rd.list(ctt, C + "ct_stages");
      c.max_strain = rd.num(ctt, C + "max_strain");
      if (c.test_type == 0 && !rd.has(ctt, C + "ct_Pc"))
        rd.error(ctt, C + "ct_testType", C + "ct_Pc", "missing; required for a confined test (ct_testType = 0)");
      if (c.test_type != 0 && rd.has(ctt, C + "ct_Pc"))
        rd.error(ctt, C + "ct_Pc", C + "ct_Pc", "applies to the confined test (ct_testType = 0)");
      stages_check(ctt, C + "ct_", c.load_code, c.stages);
      s.compression = c;
    }
    if (const toml::table* dct = subtable(root, "diametral")) {
      DiametralSpec d;
      const std::string C = "diametral.";
      d.w = rd.num(*dct, C + "dc_w");
      d.d = rd.num(*dct, C + "dc_d");
      if (dim == 2 && rd.has(*dct, C + "dc_d")) rd.error(*dct, C + "dc_d", C + "dc_d", "does not apply in 2D (d = 1)");
      d.g0 = rd.num(*dct, C + "dc_g0");
      d.emod = rd.num(*dct, C + "dc_emod");
      d.e_rate = rd.num(*dct, C + "dc_eRate");
      d.load_code = static_cast<int>(rd.integer(*dct, C + "dc_loadCode"));
      d.load_fac = rd.num(*dct, C + "dc_loadFac");
      d.ratio_limit = rd.num(*dct, C + "dc_ARatLimit");
      d.step_limit = rd.integer(*dct, C + "dc_stepLimit");
      d.stages = rd.list(*dct, C + "dc_stages");
      d.max_strain = rd.num(*dct, C + "max_strain");
      stages_check(*dct, C + "dc_", d.load_code, d.stages);
      s.diametral = d;
    }
    if (const toml::table* ttt = subtable(root, "tension")) {
      TensionSpec t;
      const std::string C = "tension.";
      t.tg = rd.num(*ttt, C + "tt_tg");
      t.e_rate = rd.num(*ttt, C + "tt_eRate");
      t.load_code = static_cast<int>(rd.integer(*ttt, C + "tt_loadCode"));
      t.load_fac = rd.num(*ttt, C + "tt_loadFac");
      t.stages = rd.list(*ttt, C + "tt_stages");
      t.max_strain = rd.num(*ttt, C + "max_strain");
      stages_check(*ttt, C + "tt_", t.load_code, t.stages);
      s.tension = t;
    }
  }
  if (const toml::table* tx = subtable(root, "triaxial")) {
    TriaxialScenario t;
    const std::string P = "triaxial.";
    t.mode = rd.str(*tx, P + "mode");
    t.pressure = rd.num(*tx, P + "pressure");
    t.bulk_modulus = rd.num(*tx, P + "bulk_modulus");
    t.strain_rate = rd.num(*tx, P + "strain_rate");
    t.gain = rd.num(*tx, P + "gain");
    t.max_strain = rd.num(*tx, P + "max_strain");
    t.stop_fraction = rd.num(*tx, P + "stop_fraction");
    t.pressure_tolerance = rd.num(*tx, P + "pressure_tolerance");
    t.preload_time = rd.num(*tx, P + "preload_time");
    t.relax_time = rd.num(*tx, P + "relax_time");
    t.sample_every = rd.integer(*tx, P + "sample_every");
    t.crack_cell = rd.num(*tx, P + "crack_cell");
    t.modulus_strain = rd.num(*tx, P + "modulus_strain");
    t.modulus_ramp_time = rd.num(*tx, P + "modulus_ramp_time");
    t.modulus_hold_time = rd.num(*tx, P + "modulus_hold_time");
    t.mesostructure_voxels = static_cast<int>(rd.integer(*tx, P + "mesostructure_voxels"));
    s.triaxial = t;
  } else if (spring) {
    s.triaxial = TriaxialScenario{};  // a specimen alone is loaded in TXC at P = 0 by default
  }

  const toml::table& ck = sect(root, "checkpoint");
  s.checkpoint.every_steps = rd.integer(ck, "checkpoint.every_steps");
  s.checkpoint.every_seconds = rd.num(ck, "checkpoint.every_seconds");
  s.checkpoint.keep = static_cast<int>(rd.integer(ck, "checkpoint.keep"));
  s.checkpoint.at_end = rd.boolean(ck, "checkpoint.at_end");

  const toml::table& out = sect(root, "output");
  s.history_every = rd.integer(out, "output.history_every");
  s.snapshot_every = rd.integer(out, "output.snapshot_every");
  s.snapshots = rd.boolean(out, "output.snapshots");
  s.snapshot_bonds = rd.boolean(out, "output.snapshot_bonds");
  s.report = rd.boolean(out, "output.report");
  s.progress = rd.str(out, "output.progress");
  s.lammps_data = rd.boolean(out, "output.lammps_data");

  if (const toml::node* mn = root.get("measure"); mn && mn->is_array_of_tables()) {
    const toml::array& arr = *mn->as_array();
    for (std::size_t k = 0; k < arr.size(); ++k) {
      const toml::table& e = *arr.get(k)->as_table();
      const std::string at = fmt::format("measure[{}]", k + 1);
      MeasureSpec m;
      m.name = rd.str(e, "measure[].name");
      if (m.name.empty()) m.name = fmt::format("m{}", k + 1);
      m.shape = rd.str(e, "measure[].shape");
      m.lo = rd.vec(e, "measure[].lo");
      m.hi = rd.vec(e, "measure[].hi");
      m.center = rd.vec(e, "measure[].center");
      m.radius = rd.num(e, "measure[].radius");
      auto need = [&](const char* key) {
        if (!e.contains(key))
          val.error(&e, at + "." + key, fmt::format("missing; required for shape = \"{}\"", m.shape), false);
      };
      if (m.shape == "box") {
        need("lo");
        need("hi");
        for (int a = 0; a < dim; ++a)
          if (e.contains("lo") && e.contains("hi") && !(m.hi[a] > m.lo[a])) {
            rd.error(e, "measure[].hi", at + ".hi", "must exceed lo on every axis");
            break;
          }
        if (dim == 2) {
          m.lo.z() = -0.5;
          m.hi.z() = 0.5;
        }
      } else if (m.shape == "sphere") {
        need("center");
        need("radius");
      }
      s.measures.push_back(m);
    }
  }
  return s;
}

int read_dimension(const toml::table& root) {
  if (const toml::table* sc = subtable(root, "scenario"))
    if (const toml::node* d = sc->get("dimension"))
      if (auto v = integer_of(*d); v && (*v == 2 || *v == 3)) return static_cast<int>(*v);
  return 3;
}

Scenario build(toml::table root, const std::string& name, const std::string& text,
               const std::vector<Override>& overrides, std::vector<Diagnostic>* out_diags) {
  SourceTexts texts{{name, text}};
  for (std::size_t k = 0; k < overrides.size(); ++k) apply_override(root, overrides[k], k, texts);
  const int dim = read_dimension(root);
  Validator val(name, dim, texts);
  val.table(root, "", "");
  Scenario s;
  s = convert(root, name, val, dim);  // cross-field checks, robust to values already reported
  {
    toml::table canonical = root;
    canonical.erase("checkpoint");
    std::ostringstream os;
    os << toml::toml_formatter(canonical);
    const std::string text_run = os.str();
    s.fingerprint = checksum64(text_run.data(), text_run.size());
  }
  std::stable_sort(val.diags.begin(), val.diags.end(), [](const Diagnostic& a, const Diagnostic& b) {
    return a.file != b.file ? a.file < b.file : a.line < b.line;
  });
  if (out_diags) {
    *out_diags = val.diags;
    return s;
  }
  if (!val.diags.empty()) throw InputError(val.diags);
  return s;
}

}  // namespace

Scenario parse_scenario(const std::string& text, const std::string& name, const std::vector<Override>& overrides) {
  Scenario s = build(parse_toml_text(text, name), name, text, overrides, nullptr);
  s.source_text = text;
  return s;
}

Scenario load_scenario(const std::string& path, const std::vector<Override>& overrides) {
  return parse_scenario(read_toml_file(path, "scenario file"), path, overrides);
}

std::vector<Diagnostic> validate_scenario_text(const std::string& text, const std::string& name,
                                               const std::vector<Override>& overrides) {
  std::vector<Diagnostic> diags;
  try {
    build(parse_toml_text(text, name), name, text, overrides, &diags);
  } catch (const InputError& e) {
    return e.diagnostics();
  }
  return diags;
}

}  // namespace grainlab
