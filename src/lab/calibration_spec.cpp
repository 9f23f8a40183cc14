#include "lab/calibration_spec.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "io/scenario.hpp"
#include "io/schema.hpp"
#include "io/toml_text.hpp"

namespace grainlab {

namespace fs = std::filesystem;

const char* role_name(ParameterRole r) {
  switch (r) {
    case ParameterRole::Modulus: return "modulus";
    case ParameterRole::StiffnessRatio: return "stiffness_ratio";
    case ParameterRole::TensileStrength: return "tensile_strength";
    case ParameterRole::ShearStrength: return "shear_strength";
    case ParameterRole::Other: return "other";
  }
  return "other";
}

const std::vector<PropertyDef>& calibration_properties() {
  static const std::vector<PropertyDef> p = {
      {"E", "Pa", "unconfined compression", "Young's modulus: the slope of axial stress on axial strain between 25% and 50% of the peak"},
      {"nu", "", "unconfined compression", "Poisson's ratio over the same range"},
      {"UCS", "Pa", "unconfined compression", "unconfined compressive strength: the peak deviator stress"},
      {"crack_initiation", "Pa", "unconfined compression", "the deviator stress when the cracks reach 1% of their count at the peak"},
      {"crack_initiation_ratio", "", "unconfined compression", "crack_initiation / UCS"},
      {"resilient_modulus", "Pa", "compression with load-unload stages", "the secant modulus of the reloading stage"},
      {"BTS", "Pa", "diametral compression", "Brazilian tensile strength 2 F / (pi D t)"},
      {"tensile_strength", "Pa", "direct tension", "the peak axial stress between the grips"},
      {"ucs_bts_ratio", "", "unconfined and diametral compression", "UCS / BTS"},
      {"ucs_tension_ratio", "", "unconfined compression and direct tension", "UCS / tensile_strength"},
      {"cohesion", "Pa", "compression at two or more confining pressures", "Mohr-Coulomb c of the peak envelope"},
      {"friction_angle", "degrees", "compression at two or more confining pressures", "Mohr-Coulomb phi of the peak envelope"},
      {"m_i", "", "compression at two or more confining pressures", "Hoek-Brown m_i of the peak envelope"},
      {"bulk_modulus", "k/d", "spring-network triaxial test", "the binder's bulk modulus B (seed 001)"},
      {"poisson_ratio_sn", "", "spring-network triaxial test", "the spring network's Poisson's ratio (seed 001)"},
      {"yield_shear_stress", "B", "spring-network triaxial test", "the shear stress sqrt(J2) at yield (seed 001)"},
      {"peak_shear_stress", "B", "spring-network triaxial test", "the peak shear stress sqrt(J2) (seed 001)"},
  };
  return p;
}

const PropertyDef* find_property(const std::string& name) {
  for (const PropertyDef& d : calibration_properties())
    if (name == d.name) return &d;
  return nullptr;
}

namespace {

ParameterRole role_of_key(const std::string& key) {
  auto ends = [&](const char* s) {
    const std::string t(s);
    return key.size() >= t.size() && key.compare(key.size() - t.size(), t.size(), t) == 0;
  };
  if (ends("_emod") || ends("_bemod")) return ParameterRole::Modulus;
  if (ends("_krat") || ends("_bkrat")) return ParameterRole::StiffnessRatio;
  if (ends("_tens_m") || ends("_ten_m")) return ParameterRole::TensileStrength;
  if (ends("_shears_m") || ends("_coh_m")) return ParameterRole::ShearStrength;
  return ParameterRole::Other;
}

// The node at a dotted path of a table, or null.
const toml::node* at_path(const toml::table& t, const std::string& path) {
  const toml::table* cur = &t;
  std::size_t from = 0;
  while (true) {
    const auto dot = path.find('.', from);
    const std::string part = path.substr(from, dot == std::string::npos ? std::string::npos : dot - from);
    const toml::node* n = cur->get(part);
    if (!n || dot == std::string::npos) return n;
    cur = n->as_table();
    if (!cur) return nullptr;
    from = dot + 1;
  }
}

class Reader {
 public:
  Reader(std::string file, const std::string& text) : file_(std::move(file)) {
    std::istringstream in(text);
    for (std::string l; std::getline(in, l);) lines_.push_back(l);
  }
  std::vector<Diagnostic> diags;

  void error(const toml::node* n, const std::string& key, const std::string& msg, const std::string& value = "") {
    Diagnostic d;
    d.file = file_;
    if (n) {
      d.line = static_cast<int>(n->source().begin.line);
      d.column = static_cast<int>(n->source().begin.column);
    }
    d.key = key;
    d.value = value;
    if (d.value.empty() && n && !n->is_table()) d.value = as_written(*n);
    d.message = msg;
    diags.push_back(std::move(d));
  }
  // Unknown keys of a table.
  void only(const toml::table& t, const std::string& at, const std::set<std::string>& known) {
    for (auto&& [k, n] : t)
      if (!known.count(std::string(k.str()))) {
        std::string list;
        for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
        error(&n, at + "." + std::string(k.str()), "unknown key; known keys here: " + list);
      }
  }
  bool number(const toml::table& t, const std::string& at, const char* key, double lo, double hi, double& out, bool required) {
    const toml::node* n = t.get(key);
    const std::string path = at + "." + key;
    if (!n) {
      if (required) error(&t, path, "missing; required (a number)");
      return false;
    }
    double v = 0;
    if (n->is_integer()) v = static_cast<double>(n->as_integer()->get());
    else if (n->is_floating_point()) v = n->as_floating_point()->get();
    else {
      error(n, path, "must be a number");
      return false;
    }
    if (!std::isfinite(v) || v < lo || v > hi) {
      error(n, path, fmt::format("out of range; allowed [{:g}, {:g}]", lo, hi));
      return false;
    }
    out = v;
    return true;
  }
  bool integer(const toml::table& t, const std::string& at, const char* key, long long lo, long long hi, long long& out) {
    const toml::node* n = t.get(key);
    if (!n) return false;
    if (!n->is_integer()) {
      error(n, at + "." + key, fmt::format("must be an integer in [{}, {}]", lo, hi));
      return false;
    }
    const long long v = n->as_integer()->get();
    if (v < lo || v > hi) {
      error(n, at + "." + key, fmt::format("out of range; allowed [{}, {}]", lo, hi));
      return false;
    }
    out = v;
    return true;
  }
  bool string(const toml::table& t, const std::string& at, const char* key, std::string& out, bool required) {
    const toml::node* n = t.get(key);
    if (!n) {
      if (required) error(&t, at + "." + key, "missing; required (a string)");
      return false;
    }
    if (!n->is_string()) {
      error(n, at + "." + key, "must be a string");
      return false;
    }
    out = n->as_string()->get();
    return true;
  }
  std::vector<std::string> strings(const toml::table& t, const std::string& at, const char* key) {
    std::vector<std::string> out;
    const toml::node* n = t.get(key);
    if (!n) return out;
    const toml::array* a = n->as_array();
    if (!a) {
      error(n, at + "." + key, "must be a list of strings");
      return out;
    }
    for (const auto& e : *a) {
      if (!e.is_string()) {
        error(&e, at + "." + key, "must be a list of strings");
        return {};
      }
      out.push_back(e.as_string()->get());
    }
    return out;
  }
  const std::string& file() const { return file_; }

 private:
  // A value as the file writes it (one line), else as toml++ prints it.
  std::string as_written(const toml::node& n) const {
    const auto& src = n.source();
    if (src.begin.line == src.end.line && src.begin.line >= 1 && src.begin.line <= lines_.size()) {
      const std::string& l = lines_[src.begin.line - 1];
      const std::size_t a = src.begin.column - 1, b = src.end.column - 1;
      if (a < b && b <= l.size()) return l.substr(a, b - a);
    }
    std::ostringstream os;
    n.visit([&](auto&& v) { os << v; });
    return os.str();
  }
  std::string file_;
  std::vector<std::string> lines_;
};

// A --set style override "key=value" split in two; false for a malformed one.
bool split_override(const std::string& s, Override& o) {
  const auto eq = s.find('=');
  if (eq == std::string::npos || eq == 0) return false;
  o = {s.substr(0, eq), s.substr(eq + 1)};
  return true;
}

std::vector<Override> overrides_of(const std::vector<std::string>& set) {
  std::vector<Override> out;
  for (const std::string& s : set) {
    Override o;
    if (split_override(s, o)) out.push_back(o);
  }
  return out;
}

// The value of a numeric key in a scenario's TOML, or its schema default.
bool scenario_number(const toml::table& t, const std::string& key, double& out) {
  if (const toml::node* n = at_path(t, key)) {
    if (n->is_integer()) out = static_cast<double>(n->as_integer()->get());
    else if (n->is_floating_point()) out = n->as_floating_point()->get();
    else return false;
    return true;
  }
  const KeyDef* d = find_key(key);
  if (!d || d->default_toml.empty()) return false;
  const toml::table def = toml::parse("v = " + d->default_toml);
  return def["v"].is_number() && (out = def["v"].value<double>().value_or(0.0), true);
}

}  // namespace

CalibrationSpec parse_calibration(const std::string& text, const std::string& path) {
  const toml::table root = parse_toml_text(text, path);
  Reader rd(path, text);
  CalibrationSpec c;
  c.file = path;
  c.text = text;
  const fs::path folder = fs::path(path).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_relative() ? (folder / p).string() : p; };
  for (auto&& [k, n] : root)
    if (k.str() != "calibration") rd.error(&n, std::string(k.str()), "unknown table; a calibration file holds [calibration] only");
  const toml::table* cal = root["calibration"].as_table();
  if (!cal) {
    rd.error(&root, "calibration", "missing; a calibration file has a [calibration] table (docs/calibration.md)");
    throw InputError(rd.diags);
  }
  rd.only(*cal, "calibration",
          {"name", "description", "material", "set", "realizations", "seed", "max_evaluations", "algorithm", "scaling_passes",
           "parameter", "target", "test"});
  c.name = fs::path(path).stem().string();
  rd.string(*cal, "calibration", "name", c.name, false);
  rd.string(*cal, "calibration", "description", c.description, false);
  if (rd.string(*cal, "calibration", "material", c.material, false)) c.material = resolve(c.material);
  c.material_set = rd.strings(*cal, "calibration", "set");
  long long v = 0;
  if (rd.integer(*cal, "calibration", "realizations", 1, 100, v)) c.realizations = static_cast<int>(v);
  if (rd.integer(*cal, "calibration", "max_evaluations", 1, 100000, v)) c.max_evaluations = static_cast<int>(v);
  if (rd.integer(*cal, "calibration", "scaling_passes", 0, 20, v)) c.scaling_passes = static_cast<int>(v);
  bool seed_given = rd.integer(*cal, "calibration", "seed", 0, 1000000000000000LL, c.seed);
  if (rd.string(*cal, "calibration", "algorithm", c.algorithm, false) &&
      !(c.algorithm == "auto" || c.algorithm == "bobyqa" || c.algorithm == "cobyla" || c.algorithm == "neldermead" ||
        c.algorithm == "sbplx"))
    rd.error(cal->get("algorithm"), "calibration.algorithm", "not allowed; one of \"auto\", \"bobyqa\", \"cobyla\", \"neldermead\", \"sbplx\"");

  // The material: a genesis scenario, validated as `run` would (with the file's overrides).
  toml::table material;
  if (!c.material.empty()) {
    try {
      const Scenario m = load_scenario(c.material, overrides_of(c.material_set));
      if (!m.genesis)
        rd.error(cal->get("material"), "calibration.material", "is not a material-genesis scenario ([material], [vessel], [packing])",
                 c.material);
      else if (!seed_given)
        c.seed = m.genesis->packing.seed;
      material = parse_toml_text(read_toml_file(c.material, "scenario file"), c.material);
    } catch (const InputError& e) {
      for (const Diagnostic& d : e.diagnostics()) rd.diags.push_back(d);
    }
  }
  for (std::size_t k = 0; k < c.material_set.size(); ++k) {
    Override o;
    if (!split_override(c.material_set[k], o))
      rd.error(cal->get("set"), fmt::format("calibration.set[{}]", k + 1), "expected key=value, e.g. \"vessel.mv_W=0.05\"",
               c.material_set[k]);
  }

  // Parameters.
  if (const toml::array* arr = (*cal)["parameter"].as_array(); arr && arr->is_array_of_tables()) {
    for (std::size_t k = 0; k < arr->size(); ++k) {
      const toml::table& t = *arr->get(k)->as_table();
      const std::string at = fmt::format("calibration.parameter[{}]", k + 1);
      rd.only(t, at, {"key", "lo", "hi", "scale", "start", "with", "role"});
      CalibrationParameter p;
      rd.string(t, at, "key", p.key, true);
      const KeyDef* d = p.key.empty() ? nullptr : find_key(p.key);
      if (!p.key.empty() && (!d || d->kind != KeyKind::Float))
        rd.error(t.get("key"), at + ".key", "must name a number key of the scenarios (docs/scenario-reference.md)");
      const bool lo_ok = rd.number(t, at, "lo", -1e300, 1e300, p.lo, true);
      const bool hi_ok = rd.number(t, at, "hi", -1e300, 1e300, p.hi, true);
      if (lo_ok && hi_ok && !(p.hi > p.lo)) rd.error(t.get("hi"), at + ".hi", fmt::format("must exceed lo ({:g})", p.lo));
      if (lo_ok && hi_ok && d && (!d->range.contains(p.lo) || !d->range.contains(p.hi)))
        rd.error(t.get("lo"), at + ".lo", fmt::format("the bounds must lie in {}'s range {}", p.key, d->range.text()));
      std::string scale = p.lo > 0 ? "log" : "linear";
      if (rd.string(t, at, "scale", scale, false) && scale != "log" && scale != "linear")
        rd.error(t.get("scale"), at + ".scale", "not allowed; one of \"log\", \"linear\"");
      p.log = scale == "log";
      if (p.log && lo_ok && !(p.lo > 0)) rd.error(t.get("lo"), at + ".lo", "a log-scaled parameter needs lo > 0");
      double base = 0;
      const bool have_base = !c.material.empty() && scenario_number(material, p.key, base);
      if (!rd.number(t, at, "start", -1e300, 1e300, p.start, false)) {
        if (have_base) p.start = base;
        else if (lo_ok && hi_ok) p.start = p.log ? std::sqrt(p.lo * p.hi) : 0.5 * (p.lo + p.hi);
      }
      if (lo_ok && hi_ok && (p.start < p.lo || p.start > p.hi))
        rd.error(t.get("start") ? t.get("start") : &t, at + ".start",
                 fmt::format("the start {:g} (the material's value unless given) must lie in [lo, hi] = [{:g}, {:g}]", p.start, p.lo, p.hi));
      p.with = rd.strings(t, at, "with");
      for (const std::string& w : p.with) {
        const KeyDef* wd = find_key(w);
        double wb = 0;
        if (!wd || wd->kind != KeyKind::Float) {
          rd.error(t.get("with"), at + ".with", "must name number keys of the scenarios", w);
          p.with_ratio.push_back(1.0);
        } else if (!c.material.empty() && have_base && base != 0 && scenario_number(material, w, wb)) {
          p.with_ratio.push_back(wb / base);
        } else {
          p.with_ratio.push_back(1.0);
        }
      }
      p.role = role_of_key(p.key);
      std::string role;
      if (rd.string(t, at, "role", role, false)) {
        bool found = false;
        for (ParameterRole r : {ParameterRole::Modulus, ParameterRole::StiffnessRatio, ParameterRole::TensileStrength,
                                ParameterRole::ShearStrength, ParameterRole::Other})
          if (role == role_name(r)) p.role = r, found = true;
        if (!found)
          rd.error(t.get("role"), at + ".role",
                   "not allowed; one of \"modulus\", \"stiffness_ratio\", \"tensile_strength\", \"shear_strength\", \"other\"");
      }
      for (const CalibrationParameter& q : c.parameters)
        if (q.key == p.key) rd.error(t.get("key"), at + ".key", "is already a parameter");
      c.parameters.push_back(p);
    }
  } else if (cal->get("parameter")) {
    rd.error(cal->get("parameter"), "calibration.parameter", "must be an array of tables ([[calibration.parameter]])");
  }
  if (c.parameters.empty()) rd.error(cal, "calibration.parameter", "missing; at least one [[calibration.parameter]]");

  // Tests.
  std::set<std::string> names;
  if (const toml::array* arr = (*cal)["test"].as_array(); arr && arr->is_array_of_tables()) {
    for (std::size_t k = 0; k < arr->size(); ++k) {
      const toml::table& t = *arr->get(k)->as_table();
      const std::string at = fmt::format("calibration.test[{}]", k + 1);
      rd.only(t, at, {"scenario", "name", "set", "pressures"});
      CalibrationTest ct;
      if (!rd.string(t, at, "scenario", ct.scenario, true)) continue;
      ct.scenario = resolve(ct.scenario);
      ct.name = fs::path(ct.scenario).stem().string();
      rd.string(t, at, "name", ct.name, false);
      ct.set = rd.strings(t, at, "set");
      if (const toml::node* pn = t.get("pressures")) {
        const toml::array* pa = pn->as_array();
        if (!pa || pa->empty()) rd.error(pn, at + ".pressures", "must be a non-empty list of confining pressures (Pa)");
        else
          for (const auto& e : *pa) {
            const double pc = e.value<double>().value_or(-1.0);
            if (!(pc > 0) || !std::isfinite(pc)) rd.error(&e, at + ".pressures", "each must be a positive pressure (Pa)");
            else ct.pressures.push_back(pc);
          }
      }
      if (!names.insert(ct.name).second) rd.error(t.get("name") ? t.get("name") : &t, at + ".name", "two tests of one name", ct.name);
      for (const char ch : ct.name)
        if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.')) {
          rd.error(t.get("name") ? t.get("name") : &t, at + ".name", "must be a plain name (letters, digits, _ - .)", ct.name);
          break;
        }
      try {
        const Scenario s = load_scenario(ct.scenario, overrides_of(ct.set));
        if (s.compression) {
          ct.kind = s.compression->test_type == 0 ? TestKind::Confined : s.compression->test_type == 1 ? TestKind::Unconfined
                                                                                                        : TestKind::UniaxialStrain;
          ct.stages = !s.compression->stages.empty();
        } else if (s.diametral) {
          ct.kind = TestKind::Diametral;
        } else if (s.tension) {
          ct.kind = TestKind::Tension;
        } else if (s.spring_network) {
          ct.kind = TestKind::SpringNetwork;
        } else {
          rd.error(t.get("scenario"), at + ".scenario", "is not a lab test ([compression], [diametral], [tension] or [spring_network])",
                   ct.scenario);
        }
        if (!c.material.empty() && !s.specimen && ct.kind != TestKind::SpringNetwork)
          rd.error(t.get("scenario"), at + ".scenario", "a lab test of the calibrated material needs a [specimen] table", ct.scenario);
        if (!c.material.empty() && ct.kind == TestKind::SpringNetwork)
          rd.error(t.get("scenario"), at + ".scenario", "a spring-network test makes its own specimen: calibrate it without a material");
        if (!ct.pressures.empty() && ct.kind != TestKind::Confined)
          rd.error(t.get("pressures"), at + ".pressures", "applies to a confined compression test (compression.ct_testType = 0)");
        if (ct.kind == TestKind::Confined && ct.pressures.empty()) ct.pressures.push_back(s.compression->Pc);
      } catch (const InputError& e) {
        for (const Diagnostic& d : e.diagnostics()) rd.diags.push_back(d);
      }
      c.tests.push_back(ct);
    }
  }
  if (c.tests.empty()) rd.error(cal, "calibration.test", "missing; at least one [[calibration.test]] that measures the targets");

  // Targets: each measured by one of the tests.
  auto has = [&](TestKind k) { return std::any_of(c.tests.begin(), c.tests.end(), [&](const CalibrationTest& t) { return t.kind == k; }); };
  std::set<double> sigma3;
  for (const CalibrationTest& t : c.tests) {
    if (t.kind == TestKind::Unconfined) sigma3.insert(0.0);
    for (double p : t.pressures) sigma3.insert(p);
  }
  if (const toml::array* arr = (*cal)["target"].as_array(); arr && arr->is_array_of_tables()) {
    for (std::size_t k = 0; k < arr->size(); ++k) {
      const toml::table& t = *arr->get(k)->as_table();
      const std::string at = fmt::format("calibration.target[{}]", k + 1);
      rd.only(t, at, {"property", "value", "tolerance", "weight"});
      CalibrationTarget g;
      if (!rd.string(t, at, "property", g.property, true)) continue;
      const PropertyDef* d = find_property(g.property);
      if (!d) {
        std::string list;
        for (const PropertyDef& p : calibration_properties()) list += (list.empty() ? "" : ", ") + std::string(p.name);
        rd.error(t.get("property"), at + ".property", "unknown property; one of " + list);
        continue;
      }
      rd.number(t, at, "value", -1e300, 1e300, g.value, true);
      if (g.value == 0) rd.error(t.get("value"), at + ".value", "must not be zero (tolerances are relative)");
      rd.number(t, at, "tolerance", 1e-6, 10.0, g.tolerance, false);
      rd.number(t, at, "weight", 0.0, 1e6, g.weight, false);
      const std::string p = g.property;
      bool measured = true;
      if (p == "E" || p == "nu" || p == "UCS" || p == "crack_initiation" || p == "crack_initiation_ratio") measured = has(TestKind::Unconfined);
      else if (p == "resilient_modulus") measured = std::any_of(c.tests.begin(), c.tests.end(), [](const CalibrationTest& x) { return x.stages; });
      else if (p == "BTS") measured = has(TestKind::Diametral);
      else if (p == "tensile_strength") measured = has(TestKind::Tension);
      else if (p == "ucs_bts_ratio") measured = has(TestKind::Unconfined) && has(TestKind::Diametral);
      else if (p == "ucs_tension_ratio") measured = has(TestKind::Unconfined) && has(TestKind::Tension);
      else if (p == "cohesion" || p == "friction_angle" || p == "m_i") measured = sigma3.size() >= 2;
      else measured = has(TestKind::SpringNetwork);
      if (!measured)
        rd.error(t.get("property"), at + ".property", fmt::format("no test measures it: it needs {}", d->measured_by));
      for (const CalibrationTarget& q : c.targets)
        if (q.property == g.property) rd.error(t.get("property"), at + ".property", "is already a target");
      c.targets.push_back(g);
    }
  }
  if (c.targets.empty()) rd.error(cal, "calibration.target", "missing; at least one [[calibration.target]]");
  if (!rd.diags.empty()) throw InputError(rd.diags);

  // The fingerprint of the calibration as run: the search's path depends on everything but how
  // far it may go.
  toml::table canonical = root;
  if (toml::table* t = canonical["calibration"].as_table()) t->erase("max_evaluations");
  std::ostringstream os;
  os << toml::toml_formatter(canonical);
  c.fingerprint = checksum64(os.str().data(), os.str().size());
  return c;
}

CalibrationSpec load_calibration(const std::string& path) {
  return parse_calibration(read_toml_file(path, "calibration file"), path);
}

bool is_calibration_file(const std::string& path) {
  try {
    const std::string text = read_toml_file(path, "calibration file");
    if (text.find("calibration") == std::string::npos) return false;
    return parse_toml_text(text, path).contains("calibration");
  } catch (...) {
    return false;
  }
}

}  // namespace grainlab
