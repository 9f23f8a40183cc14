// The evaluations of a calibration file as runs of grainlab, and the calibration's outputs
// (lab/calibration.hpp, docs/calibration.md).
#include <fmt/format.h>
#include <omp.h>
#include <toml++/toml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>

#include "analysis/strength.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/run_folder.hpp"
#include "io/toml_text.hpp"
#include "lab/calibration.hpp"
#include "lab/process_pool.hpp"
#include "report/report.hpp"

namespace grainlab {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Sets a dotted key of a TOML table (tables made on the way) to a TOML literal (a bare word is a
// string, as for --set).
void set_literal(toml::table& root, const std::string& key, const std::string& literal) {
  toml::table* t = &root;
  std::size_t from = 0;
  for (auto dot = key.find('.'); dot != std::string::npos; from = dot + 1, dot = key.find('.', from)) {
    const std::string part = key.substr(from, dot - from);
    if (!t->get(part) || !t->get(part)->is_table()) t->insert_or_assign(part, toml::table{});
    t = t->get(part)->as_table();
  }
  toml::table v;
  try {
    v = toml::parse("v = " + literal);
  } catch (const toml::parse_error&) {
    v.insert_or_assign("v", literal);
  }
  t->insert_or_assign(key.substr(from), *v.get("v"));
}

// The shortest literal that reads back as v, always a TOML float ("3000000000.0", "1e+20").
std::string float_literal(double v) {
  std::string t = fmt::format("{}", v);
  if (t.find_first_of(".eEn") == std::string::npos) t += ".0";
  return t;
}

void set_number(toml::table& root, const std::string& key, double value) { set_literal(root, key, float_literal(value)); }

void apply_sets(toml::table& root, const std::vector<std::string>& sets) {
  for (const std::string& s : sets) {
    const auto eq = s.find('=');
    if (eq != std::string::npos) set_literal(root, s.substr(0, eq), s.substr(eq + 1));
  }
}

// The parameters (and the keys set along with them) into a scenario table.
void apply_parameters(toml::table& root, const CalibrationSpec& spec, const std::vector<double>& params) {
  for (std::size_t j = 0; j < params.size(); ++j) {
    const CalibrationParameter& p = spec.parameters[j];
    set_number(root, p.key, params[j]);
    for (std::size_t k = 0; k < p.with.size(); ++k) set_number(root, p.with[k], p.with_ratio[k] * params[j]);
  }
}

// A run's scenario as quick as its results allow: no snapshots, no report, no progress line.
void quiet_outputs(toml::table& root) {
  set_literal(root, "output.snapshots", "false");
  set_literal(root, "output.report", "false");
  set_literal(root, "output.progress", "\"off\"");
}

std::string toml_text(const toml::table& t) {
  std::ostringstream os;
  os << toml::toml_formatter(t);
  return os.str() + "\n";
}

std::string hex_of(const std::vector<double>& x) {
  std::string s;
  for (double v : x) {
    std::uint64_t b = 0;
    std::memcpy(&b, &v, sizeof b);
    s += fmt::format("{}{:016x}", s.empty() ? "" : ",", b);
  }
  return s;
}

json read_json_file(const std::string& path) {
  std::ifstream in(path);
  json j = json::parse(in, nullptr, false);
  return j.is_discarded() ? json() : j;
}

double number_at(const json& s, const char* key) {
  const auto it = s.find(key);
  return it != s.end() && it->is_number() ? it->get<double>() : kNaN;
}

// One run of an evaluation: its folder, scenario file and process arguments.
struct Run {
  std::string name, dir, scenario;
  std::size_t realization = 0, test = 0;
  double pressure = 0.0;
};

class RunEvaluator {
 public:
  RunEvaluator(const CalibrationSpec& spec, const CalibrationOptions& opt, std::string out)
      : spec_(spec), opt_(opt), out_(std::move(out)) {
    const int procs = std::max(1, omp_get_num_procs());
    threads_ = opt.threads > 0 ? opt.threads : std::max(1, procs / std::max(1, opt.jobs));
    if (!spec.material.empty()) material_ = parse_toml_text(read_toml_file(spec.material, "scenario file"), spec.material);
    for (const CalibrationTest& t : spec.tests) tests_.push_back(parse_toml_text(read_toml_file(t.scenario, "scenario file"), t.scenario));
    // Evaluations recorded by an earlier run of this calibration.
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(out_ + "/evaluations", ec)) {
      const json r = read_json_file((e.path() / "result.json").string());
      if (r.is_object() && r.contains("params_hex")) cache_[r["params_hex"].get<std::string>()] = measured_from(r);
    }
  }

  std::size_t cached() const { return cache_.size(); }

  Measured operator()(const std::vector<double>& params, int index) {
    const std::string key = hex_of(params);
    if (const auto it = cache_.find(key); it != cache_.end()) return it->second;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string dir = fmt::format("{}/evaluations/e{:04d}", out_, index);
    fs::create_directories(dir);
    Measured m;
    try {
      m = evaluate(params, index, dir);
    } catch (const InputError& e) {
      m.ok = false;
      m.failure = e.what();
    }
    m.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (opt_.rank == 0) {
      json r = {{"index", index}, {"params", params}, {"params_hex", key}, {"ok", m.ok}, {"failure", m.failure}, {"wall_time_s", m.wall_s}};
      json values = json::object();
      for (const auto& [p, v] : m.values) {
        json a = json::array();
        for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json());
        values[p] = a;
      }
      r["values"] = values;
      write_file_atomic(dir + "/result.json", r.dump(1) + "\n");
    }
    cache_[key] = m;
    return m;
  }

 private:
  static Measured measured_from(const json& r) {
    Measured m;
    m.ok = r.value("ok", false);
    m.failure = r.value("failure", std::string());
    m.wall_s = r.value("wall_time_s", 0.0);
    if (r.contains("values"))
      for (auto it = r["values"].begin(); it != r["values"].end(); ++it) {
        std::vector<double> v;
        for (const json& x : it.value()) v.push_back(x.is_number() ? x.get<double>() : kNaN);
        m.values[it.key()] = v;
      }
    return m;
  }

  long long seed_of(std::size_t r) const { return spec_.seed + static_cast<long long>(r); }

  // Runs the jobs of one phase: this rank's share, then every rank waits for the others.
  void run_phase(const std::vector<Run>& runs, const std::string& what) {
    std::vector<ProcessJob> jobs;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      if (static_cast<int>(k % static_cast<std::size_t>(opt_.ranks)) != opt_.rank) continue;
      const Run& r = runs[k];
      if (fs::exists(r.dir + "/summary.json")) continue;  // done before (a resumed calibration)
      ProcessJob j;
      j.name = r.name;
      j.args = {"run", r.scenario, "--threads", std::to_string(threads_)};
      if (!list_checkpoints(r.dir).empty()) {
        j.args.insert(j.args.end(), {"--resume", r.dir});
      } else {
        std::error_code ec;
        fs::remove_all(r.dir, ec);  // a run stopped before its first checkpoint starts anew
        j.args.insert(j.args.end(), {"--out", r.dir});
      }
      j.log = r.dir + ".log";
      jobs.push_back(std::move(j));
    }
    run_processes(opt_.executable, jobs, opt_.jobs, "calibrate " + what);
    if (opt_.barrier) opt_.barrier();
  }

  // Why a run has no summary: the last lines of its log.
  static std::string failure_of(const Run& r) {
    std::ifstream in(r.dir + ".log");
    std::string line, last;
    while (std::getline(in, line))
      if (line.rfind("error", 0) == 0 || line.find("error:") != std::string::npos) last = line;
    return fmt::format("{} failed{}{} (log {}.log)", r.name, last.empty() ? "" : ": ", last, r.dir);
  }

  Measured evaluate(const std::vector<double>& params, int index, const std::string& dir) {
    const std::size_t R = static_cast<std::size_t>(spec_.realizations);
    Measured m;
    // The specimens: one genesis per realization.
    std::vector<std::string> specimen(R);
    if (!spec_.material.empty()) {
      std::vector<Run> gen;
      for (std::size_t r = 0; r < R; ++r) {
        toml::table t = material_;
        apply_sets(t, spec_.material_set);
        apply_parameters(t, spec_, params);
        set_literal(t, "packing.pk_seed", std::to_string(seed_of(r)));
        set_literal(t, "scenario.name", fmt::format("\"e{:04d}_r{}_genesis\"", index, r + 1));
        quiet_outputs(t);
        Run run;
        run.name = fmt::format("e{:04d} r{} genesis", index, r + 1);
        run.dir = fmt::format("{}/r{}/genesis", dir, r + 1);
        run.scenario = fmt::format("{}/r{}/material.toml", dir, r + 1);
        run.realization = r;
        fs::create_directories(fs::path(run.scenario).parent_path());
        if (opt_.rank == 0) write_file_atomic(run.scenario, toml_text(t));
        gen.push_back(run);
      }
      if (opt_.barrier) opt_.barrier();
      run_phase(gen, fmt::format("e{:04d}", index));
      for (std::size_t r = 0; r < R; ++r) {
        const json s = read_json_file(gen[r].dir + "/summary.json");
        if (!s.is_object() || !s.contains("specimen_file")) {
          m.ok = false;
          m.failure = failure_of(gen[r]);
          return m;
        }
        specimen[r] = fs::absolute(gen[r].dir + "/" + s["specimen_file"].get<std::string>()).string();
      }
    }
    // The tests of every realization.
    std::vector<Run> runs;
    for (std::size_t r = 0; r < R; ++r)
      for (std::size_t k = 0; k < spec_.tests.size(); ++k) {
        const CalibrationTest& ct = spec_.tests[k];
        const std::vector<double> pressures = ct.pressures.empty() ? std::vector<double>{0.0} : ct.pressures;
        for (std::size_t q = 0; q < pressures.size(); ++q) {
          toml::table t = tests_[k];
          apply_sets(t, ct.set);
          if (spec_.material.empty()) {
            apply_parameters(t, spec_, params);
            set_literal(t, "scenario.seed", std::to_string(seed_of(r)));
          } else {
            toml::table* sp = t["specimen"].as_table();
            sp->erase("genesis");
            sp->insert_or_assign("file", specimen[r]);
          }
          if (ct.kind == TestKind::Confined) set_number(t, "compression.ct_Pc", pressures[q]);
          const std::string leaf = pressures.size() > 1 ? fmt::format("{}_{}", ct.name, q + 1) : ct.name;
          set_literal(t, "scenario.name", fmt::format("\"e{:04d}_r{}_{}\"", index, r + 1, leaf));
          quiet_outputs(t);
          Run run;
          run.name = fmt::format("e{:04d} r{} {}", index, r + 1, leaf);
          run.dir = fmt::format("{}/r{}/{}", dir, r + 1, leaf);
          run.scenario = fmt::format("{}/r{}/{}.toml", dir, r + 1, leaf);
          run.realization = r;
          run.test = k;
          run.pressure = pressures[q];
          fs::create_directories(fs::path(run.scenario).parent_path());
          if (opt_.rank == 0) write_file_atomic(run.scenario, toml_text(t));
          runs.push_back(run);
        }
      }
    if (opt_.barrier) opt_.barrier();
    run_phase(runs, fmt::format("e{:04d}", index));
    std::vector<TestRunSummary> done;
    for (const Run& run : runs) {
      json s = read_json_file(run.dir + "/summary.json");
      if (!s.is_object()) {
        m.ok = false;
        m.failure = failure_of(run);
        return m;
      }
      done.push_back({run.test, run.realization, run.pressure, std::move(s)});
    }
    gather_properties(spec_, R, done, m);
    return m;
  }

  const CalibrationSpec& spec_;
  const CalibrationOptions& opt_;
  std::string out_;
  int threads_ = 1;
  toml::table material_;
  std::vector<toml::table> tests_;
  std::map<std::string, Measured> cache_;
};

}  // namespace

void gather_properties(const CalibrationSpec& spec, std::size_t R, const std::vector<TestRunSummary>& runs, Measured& m) {
  auto put = [&](const char* p, std::size_t r, double v) {
    auto& a = m.values[p];
    if (a.empty()) a.assign(R, kNaN);
    a[r] = v;
  };
  auto missing = [&](const char* p, std::size_t r) {
    const auto it = m.values.find(p);
    return it == m.values.end() || std::isnan(it->second[r]);
  };
  std::vector<std::vector<PeakPoint>> envelope(R);
  for (const TestRunSummary& run : runs) {
    const json& s = run.summary;
    const CalibrationTest& ct = spec.tests[run.test];
    const std::size_t r = run.realization;
    switch (ct.kind) {
      case TestKind::Unconfined: {
        const double ucs = number_at(s, "ucs_Pa"), ci = number_at(s, "crack_initiation_stress_Pa");
        put("E", r, number_at(s, "young_modulus_Pa"));
        put("nu", r, number_at(s, "poisson_ratio"));
        put("UCS", r, ucs);
        put("crack_initiation", r, ci);
        put("crack_initiation_ratio", r, ucs > 0 ? ci / ucs : kNaN);
        if (ct.stages) put("resilient_modulus", r, number_at(s, "resilient_modulus_Pa"));
        envelope[r].push_back({0.0, ucs});
        break;
      }
      case TestKind::Confined:
        envelope[r].push_back({run.pressure, run.pressure + number_at(s, "peak_deviator_stress_Pa")});
        if (ct.stages && missing("resilient_modulus", r)) put("resilient_modulus", r, number_at(s, "resilient_modulus_Pa"));
        break;
      case TestKind::UniaxialStrain:
        if (ct.stages) put("resilient_modulus", r, number_at(s, "resilient_modulus_Pa"));
        break;
      case TestKind::Diametral: put("BTS", r, number_at(s, "bts_Pa")); break;
      case TestKind::Tension: put("tensile_strength", r, number_at(s, "tensile_strength_Pa")); break;
      case TestKind::SpringNetwork:
        put("bulk_modulus", r, number_at(s, "bulk_modulus"));
        put("poisson_ratio_sn", r, number_at(s, "poisson_ratio"));
        put("yield_shear_stress", r, number_at(s, "yield_shear_stress"));
        put("peak_shear_stress", r, number_at(s, "peak_shear_stress"));
        break;
    }
  }
  for (std::size_t r = 0; r < R; ++r) {
    if (m.values.count("UCS") && m.values.count("BTS")) put("ucs_bts_ratio", r, m.values["UCS"][r] / m.values["BTS"][r]);
    if (m.values.count("UCS") && m.values.count("tensile_strength"))
      put("ucs_tension_ratio", r, m.values["UCS"][r] / m.values["tensile_strength"][r]);
    if (envelope[r].size() >= 2) {
      const StrengthEnvelope e = fit_strength_envelope(envelope[r]);
      put("cohesion", r, e.mc_valid ? e.cohesion : kNaN);
      put("friction_angle", r, e.mc_valid ? e.friction_angle : kNaN);
      put("m_i", r, e.hb_valid ? e.hb_mi : kNaN);
    }
  }
}

namespace {

std::string csv_header(const CalibrationSpec& spec) {
  std::string h = "evaluation,stage";
  for (const CalibrationParameter& p : spec.parameters) h += "," + p.key;
  for (const CalibrationTarget& t : spec.targets) h += fmt::format(",{0}_mean,{0}_sd,{0}_target", t.property);
  return h + ",objective,met,ok,wall_time_s\n";
}

std::string csv_row(const CalibrationSpec& spec, const EvaluationRecord& r) {
  std::string row = fmt::format("{},{}", r.index, r.stage);
  for (double v : r.params) row += fmt::format(",{:.10g}", v);
  for (std::size_t t = 0; t < spec.targets.size(); ++t)
    row += fmt::format(",{:.8g},{:.8g},{:.8g}", r.mean[t], r.sd[t], spec.targets[t].value);
  return row + fmt::format(",{:.8g},{},{},{:.3f}\n", r.objective, r.met ? 1 : 0, r.measured.ok ? 1 : 0, r.measured.wall_s);
}

// A line per evaluation as it lands: each target's mean against its value.
void print_record(const CalibrationSpec& spec, const EvaluationRecord& r) {
  std::string line = fmt::format("[grainlab calibrate] e{:04d} ({}):", r.index, r.stage);
  if (!r.measured.ok) {
    std::fprintf(stderr, "%s failed: %s\n", line.c_str(), r.measured.failure.c_str());
    return;
  }
  for (std::size_t t = 0; t < spec.targets.size(); ++t) {
    const CalibrationTarget& g = spec.targets[t];
    line += fmt::format(" {} {:.4g} ({:+.1f}%)", g.property, r.mean[t], 100.0 * (r.mean[t] - g.value) / std::abs(g.value));
  }
  std::fprintf(stderr, "%s; objective %.4g%s\n", line.c_str(), r.objective, r.met ? "; every target met" : "");
}

}  // namespace

namespace {

// The text of a TOML file with the values of some keys replaced where they are written (their
// comments and the rest of the file kept), and the keys it lacks added under their table's
// header (or a new table at the end).
std::string edit_toml_text(const std::string& text, const std::string& name, const std::vector<std::pair<std::string, std::string>>& sets) {
  const toml::table root = parse_toml_text(text, name);
  std::vector<std::string> lines;
  {
    std::istringstream in(text);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  std::vector<std::pair<std::string, std::vector<std::string>>> added;  // table -> lines to add
  for (const auto& [key, literal] : sets) {
    const auto dot = key.rfind('.');
    const std::string table = dot == std::string::npos ? "" : key.substr(0, dot), leaf = key.substr(dot + 1);
    const toml::node* n = root.at_path(key).node();
    const auto& src = n ? n->source() : toml::source_region{};
    if (n && src.begin.line == src.end.line && src.begin.line >= 1 && src.begin.line <= lines.size() && !n->is_table()) {
      std::string& l = lines[src.begin.line - 1];
      const std::size_t a = src.begin.column - 1, b = src.end.column - 1;
      if (b <= l.size() && a < b) {
        l = l.substr(0, a) + literal + l.substr(b);
        continue;
      }
    }
    auto it = std::find_if(added.begin(), added.end(), [&](const auto& e) { return e.first == table; });
    if (it == added.end()) it = added.insert(added.end(), {table, {}});
    it->second.push_back(leaf + " = " + literal);
  }
  for (const auto& [table, adds] : added) {
    std::size_t at = lines.size();
    for (std::size_t k = 0; k < lines.size(); ++k) {
      std::string l = lines[k];
      l.erase(0, l.find_first_not_of(" \t"));
      if (l.rfind("[" + table + "]", 0) == 0) at = k + 1;
    }
    if (at == lines.size() && !table.empty()) lines.push_back("[" + table + "]"), at = lines.size();
    lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(at), adds.begin(), adds.end());
  }
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

}  // namespace

std::string calibrated_scenario_text(const CalibrationSpec& spec, const std::vector<double>& params, long long seed,
                                     const std::string& header) {
  const bool material = !spec.material.empty();
  const std::string src = material ? spec.material : spec.tests.front().scenario;
  std::vector<std::pair<std::string, std::string>> sets;
  if (material)
    for (const std::string& s : spec.material_set) {
      const auto eq = s.find('=');
      if (eq != std::string::npos) sets.push_back({s.substr(0, eq), s.substr(eq + 1)});
    }
  for (std::size_t j = 0; j < params.size(); ++j) {
    const CalibrationParameter& p = spec.parameters[j];
    sets.push_back({p.key, float_literal(params[j])});
    for (std::size_t k = 0; k < p.with.size(); ++k) sets.push_back({p.with[k], float_literal(p.with_ratio[k] * params[j])});
  }
  sets.push_back({material ? "packing.pk_seed" : "scenario.seed", std::to_string(seed)});
  return header + edit_toml_text(read_toml_file(src, "scenario file"), src, sets);
}

nlohmann::json run_calibration(const std::string& path, const CalibrationOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationSpec spec = load_calibration(path);
  const std::string out = opt.out_dir.empty() ? "runs/" + spec.name : opt.out_dir;
  const bool rank0 = opt.rank == 0;
  std::unique_ptr<RunFolder> folder;
  if (rank0) {
    const bool has_state = fs::exists(out + "/calibration_state.json");
    if (has_state && !opt.resume)
      throw InputError(Diagnostic{"", 0, 0, "--out", out,
                                  "holds a calibration; continue it with --resume " + out + ", or give another --out"});
    if (!has_state && opt.resume && fs::exists(out + "/evaluations"))
      throw InputError(Diagnostic{"", 0, 0, "--resume", out, "holds no calibration state (calibration_state.json)"});
    folder = std::make_unique<RunFolder>(out);
    if (has_state) {
      const json st = read_json_file(out + "/calibration_state.json");
      if (st.value("fingerprint", std::string()) != fmt::format("{:016x}", spec.fingerprint))
        throw InputError(Diagnostic{path, 0, 0, "", "",
                                    fmt::format("differs from the calibration in {} in a key other than max_evaluations: its "
                                                "evaluations would not continue this search (give another --out)",
                                                out)});
    }
    write_file_atomic(out + "/calibration.toml", spec.text);
    write_file_atomic(out + "/calibration_state.json",
                      json{{"fingerprint", fmt::format("{:016x}", spec.fingerprint)}, {"file", path}}.dump(1) + "\n");
  }
  if (opt.barrier) opt.barrier();
  fs::create_directories(out + "/evaluations");
  RunEvaluator runner(spec, opt, out);
  if (rank0 && runner.cached() > 0)
    std::fprintf(stderr, "[grainlab calibrate] %s: %zu evaluation(s) recorded before; the search replays them and goes on\n",
                 out.c_str(), runner.cached());
  std::string csv = csv_header(spec);
  const Evaluator evaluate = [&](const std::vector<double>& x, int index) { return runner(x, index); };
  const CalibrationOutcome res = search_calibration(spec, evaluate, [&](const EvaluationRecord& r) {
    if (!rank0) return;
    print_record(spec, r);
    csv += csv_row(spec, r);
    write_file_atomic(out + "/calibration.csv", csv);
  });
  if (!rank0) return json{{"evaluations", res.evaluations.size()}, {"rank", opt.rank}};
  if (res.evaluations.empty() || !res.evaluations[res.best].measured.ok)
    throw RunError("calibrate: " + (res.stop_reason.empty() ? std::string("no evaluation succeeded") : res.stop_reason));

  const EvaluationRecord& best = res.evaluations[res.best];
  const auto sens = calibration_sensitivities(spec, res);
  json s;
  s["calibration"] = spec.name;
  s["file"] = path;
  s["material"] = spec.material;
  s["realizations"] = spec.realizations;
  s["seed"] = spec.seed;
  s["evaluations"] = res.evaluations.size();
  s["best_evaluation"] = best.index;
  s["met"] = res.met;
  s["stop_reason"] = res.stop_reason;
  s["algorithm"] = res.algorithm;
  s["wall_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double eval_s = 0;
  for (const EvaluationRecord& r : res.evaluations) eval_s += r.measured.wall_s;
  s["evaluation_time_s"] = eval_s;
  json params = json::array();
  for (std::size_t j = 0; j < spec.parameters.size(); ++j) {
    const CalibrationParameter& p = spec.parameters[j];
    const bool at_bound = best.params[j] <= p.lo * (1 + 1e-9) || best.params[j] >= p.hi * (1 - 1e-9);
    params.push_back({{"key", p.key}, {"value", best.params[j]}, {"start", p.start}, {"lo", p.lo}, {"hi", p.hi},
                      {"role", role_name(p.role)}, {"at_bound", at_bound}, {"with", p.with}});
  }
  s["parameters"] = params;
  json targets = json::array();
  for (std::size_t t = 0; t < spec.targets.size(); ++t) {
    const CalibrationTarget& g = spec.targets[t];
    const double err = (best.mean[t] - g.value) / std::abs(g.value);
    json sj = json::object();
    for (std::size_t j = 0; j < spec.parameters.size(); ++j)
      if (std::isfinite(sens[t][j])) sj[spec.parameters[j].key] = sens[t][j];
    targets.push_back({{"property", g.property}, {"unit", find_property(g.property)->unit}, {"target", g.value},
                       {"tolerance", g.tolerance}, {"mean", best.mean[t]}, {"sd", best.sd[t]}, {"relative_error", err},
                       {"met", std::abs(err) <= g.tolerance}, {"shortfall", std::max(0.0, std::abs(err) - g.tolerance)},
                       {"sensitivities", sj}});
  }
  s["targets"] = targets;
  // The calibrated material: the material file at the best parameters, a comment naming what
  // it was calibrated for.
  std::string header = fmt::format("# Calibrated by grainlab calibrate {} ({} evaluations of {} realization(s); {}).\n", path,
                                   res.evaluations.size(), spec.realizations, res.met ? "every target met" : "not every target met");
  for (std::size_t t = 0; t < spec.targets.size(); ++t)
    header += fmt::format("#   {} = {:.4g} +- {:.2g} (target {:.4g}, tolerance {:.0f}%)\n", spec.targets[t].property, best.mean[t],
                          best.sd[t], spec.targets[t].value, 100 * spec.targets[t].tolerance);
  const std::string file = spec.material.empty() ? "calibrated_scenario.toml" : "calibrated_material.toml";
  write_file_atomic(out + "/" + file, calibrated_scenario_text(spec, best.params, spec.seed, header));
  s["calibrated_file"] = file;
  write_file_atomic(out + "/calibration_summary.json", s.dump(2) + "\n");
  try {
    write_calibration_report(out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainlab: warning: calibration_report.html not written (%s)\n", e.what());
  }
  (void)folder;
  return s;
}

}  // namespace grainlab
