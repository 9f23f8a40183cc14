#include "lab/sweep.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <omp.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include "analysis/strength.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/run_folder.hpp"
#include "io/scenario.hpp"
#include "io/toml_text.hpp"
#include "lab/checkpointing.hpp"
#include "lab/compaction_run.hpp"
#include "lab/process_pool.hpp"
#include "lab/runner.hpp"
#include "report/report.hpp"

namespace grainlab {

namespace fs = std::filesystem;

namespace {

struct Parameter {
  std::string key;
  std::vector<std::string> values;  // TOML literals
};

// A value as TOML text, numbers in their shortest exact form (0.4, not 0.40000000000000002).
std::string literal(const toml::node& n) {
  if (const auto* f = n.as_floating_point()) return fmt::format("{}", f->get());
  if (const auto* t = n.as_string()) {  // a TOML basic string, as --set takes it
    std::string q = "\"";
    for (char c : t->get()) {
      if (c == '"' || c == '\\') q += '\\';
      q += c;
    }
    return q + "\"";
  }
  std::ostringstream os;
  n.visit([&](auto&& v) { os << v; });
  return os.str();
}

std::string slug(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-') ? c : '_';
  return o;
}

}  // namespace

namespace {

struct SweepPlan {
  std::string name, base_path;
  std::vector<Parameter> params;
  std::vector<std::vector<Override>> cases;  // the parameters' values of each case
  std::vector<std::string> case_names;       // case<k>_<key>=<value>...: also its folder
  std::vector<Scenario> scenarios;           // the base scenario with the case's values and name
};

// What a case runs: its parameters' values and its name (scenario.name), as --set would give them.
std::vector<Override> case_overrides(const SweepPlan& plan, std::size_t k) {
  std::vector<Override> o = plan.cases[k];
  o.push_back({"scenario.name", "\"" + plan.case_names[k] + "\""});
  return o;
}

SweepPlan plan_sweep(const std::string& path);

}  // namespace

bool is_sweep_file(const std::string& path) {
  try {
    // A sweep file names its table (a header [sweep], a key sweep.scenario or sweep = {...}): a
    // file without the word is not parsed here.
    const std::string text = read_toml_file(path, "sweep file");
    if (text.find("sweep") == std::string::npos) return false;
    const toml::table t = parse_toml_text(text, path);
    return t.contains("sweep");
  } catch (...) {
    return false;
  }
}

std::size_t check_sweep(const std::string& path) { return plan_sweep(path).cases.size(); }

namespace {

SweepPlan plan_sweep(const std::string& path) {
  const toml::table root = parse_toml_text(read_toml_file(path, "sweep file"), path);
  auto fail = [&](const toml::node* n, const std::string& key, const std::string& msg) {
    throw InputError(Diagnostic{path, n ? static_cast<int>(n->source().begin.line) : 0, 0, key, "", msg});
  };
  const toml::table* sw = root["sweep"].as_table();
  if (!sw) fail(&root, "sweep", "missing; a sweep file has a [sweep] table with scenario and [[sweep.parameter]]");
  for (auto&& [k, v] : *sw)
    if (k.str() != "scenario" && k.str() != "name" && k.str() != "parameter")
      fail(&v, "sweep." + std::string(k.str()), "unknown key; known keys: scenario, name, parameter");
  const auto base = (*sw)["scenario"].value<std::string>();
  if (!base) fail(sw, "sweep.scenario", "missing; the base scenario file (relative to the sweep file)");
  const std::string base_path = (fs::path(path).parent_path() / *base).string();
  const std::string name = (*sw)["name"].value_or(fs::path(path).stem().string());
  std::vector<Parameter> params;
  if (const toml::array* arr = (*sw)["parameter"].as_array()) {
    for (std::size_t k = 0; k < arr->size(); ++k) {
      const toml::table* t = arr->get(k)->as_table();
      const std::string at = fmt::format("sweep.parameter[{}]", k + 1);
      if (!t) fail(arr->get(k), at, "must be a table with key and values");
      Parameter p;
      p.key = (*t)["key"].value_or(std::string());
      if (p.key.empty()) fail(t, at + ".key", "missing; a scenario key, e.g. triaxial.pressure");
      const toml::array* vals = (*t)["values"].as_array();
      if (!vals || vals->empty()) fail(t, at + ".values", "missing or empty; a non-empty array of values");
      for (const auto& v : *vals) p.values.push_back(literal(v));
      params.push_back(p);
    }
  }
  // Every case is validated before the first one runs: a typo fails the sweep at once.
  std::vector<std::vector<Override>> cases(1);
  for (const Parameter& p : params) {
    std::vector<std::vector<Override>> next;
    for (const auto& c : cases)
      for (const std::string& v : p.values) {
        auto d = c;
        d.push_back({p.key, v});
        next.push_back(d);
      }
    cases = next;
  }
  SweepPlan plan{name, base_path, params, cases, {}, {}};
  for (std::size_t k = 0; k < cases.size(); ++k) {
    std::string case_name = fmt::format("case{:03d}", k);
    for (const Override& o : cases[k]) {
      case_name += '_';
      case_name += slug(o.key.substr(o.key.rfind('.') + 1) + "=" + o.value);
    }
    plan.case_names.push_back(case_name);
  }
  for (std::size_t k = 0; k < cases.size(); ++k) plan.scenarios.push_back(load_scenario(base_path, case_overrides(plan, k)));
  return plan;
}

struct CaseFailure {
  std::string name;
  int status = 0;  // exit status of the case's process (1: it failed, 2: refused)
  std::string message;
};

// The cases `todo` of the plan, each as its own `grainlab run` process (opt.executable), at most
// opt.jobs at once, each writing its log to <case>/run.log (lab/process_pool.hpp: signals, the
// parent-death signal). Returns the cases that failed.
std::vector<CaseFailure> run_cases_in_processes(const SweepPlan& plan, const std::vector<std::size_t>& todo,
                                                const std::string& out, const SweepOptions& opt) {
  const int procs = std::max(1, omp_get_num_procs());
  const int threads = opt.threads > 0 ? opt.threads : std::max(1, procs / opt.jobs);
  std::vector<ProcessJob> jobs;
  for (std::size_t k : todo) {
    const std::string dir = out + "/" + plan.case_names[k];
    fs::create_directories(dir);
    const bool resume = !list_checkpoints(dir).empty();
    ProcessJob j;
    j.name = fmt::format("{} ({} of {}){}, {} thread(s)", plan.case_names[k], k + 1, plan.cases.size(), resume ? ", resumed" : "",
                         threads);
    j.args = {"run", plan.base_path, "--threads", std::to_string(threads)};
    if (resume) j.args.insert(j.args.end(), {"--resume", dir});
    else j.args.insert(j.args.end(), {"--out", dir});
    for (const Override& o : case_overrides(plan, k)) j.args.insert(j.args.end(), {"--set", o.key + "=" + o.value});
    j.log = dir + "/run.log";
    jobs.push_back(std::move(j));
  }
  std::vector<ProcessResult> results;
  try {
    results = run_processes(opt.executable, jobs, opt.jobs, "sweep");
  } catch (const Interrupted& e) {
    throw Interrupted(fmt::format("sweep {}: {}", plan.name, e.what()), e.signal(), "");
  }
  std::vector<CaseFailure> failures;
  for (std::size_t q = 0; q < todo.size(); ++q) {
    const int code = results[q].status;
    if (code == 0) continue;
    const std::string& name = plan.case_names[todo[q]];
    failures.push_back({name, code, fmt::format("exit status {}; its log: {}/{}/run.log", code, out, name)});
    std::fprintf(stderr, "[grainlab sweep] %s: %s\n", name.c_str(), failures.back().message.c_str());
  }
  return failures;
}

}  // namespace

nlohmann::json run_sweep(const std::string& path, const SweepOptions& opt) {
  const SweepPlan plan = plan_sweep(path);
  const std::string& name = plan.name;
  const std::string& base_path = plan.base_path;
  const auto& params = plan.params;
  const auto& cases = plan.cases;
  const auto& scenarios = plan.scenarios;
  const std::string out = opt.out_dir.empty() ? "runs/" + name : opt.out_dir;
  // Rank 0 holds the sweep's folder for the sweep's life; each case's folder is held by the run
  // that writes it (a process of --jobs, or this one below).
  std::unique_ptr<RunFolder> folder;
  if (opt.rank == 0) folder = std::make_unique<RunFolder>(out);
  else fs::create_directories(out);
  nlohmann::json summary;
  summary["sweep"] = name;
  summary["scenario"] = base_path;
  std::string csv = "case";
  for (const Parameter& p : params) csv += "," + p.key;
  const std::vector<std::string> keys = {"yield_shear_stress", "yield_strain", "peak_shear_stress", "peak_strain",
                                         "broken_fraction_bg_at_peak", "broken_fraction_bb_at_peak", "cracks_at_peak",
                                         "bulk_modulus", "poisson_ratio", "porosity", "coordination_number",
                                         // lab tests of seed 000
                                         "confining_pressure_Pa", "peak_deviator_stress_Pa", "ucs_Pa", "young_modulus_Pa",
                                         "bts_Pa", "tensile_strength_Pa", "resilient_modulus_Pa", "cracks_tensile_at_peak",
                                         "cracks_shear_at_peak",
                                         // soft-grain compaction of seed 002
                                         "psi0", "psi_th", "void_peak_ratio", "delta_th", "psi_final"};
  for (const auto& k : keys) csv += "," + k;
  csv += "\n";
  // Which cases run here: those without a summary (an interrupted sweep resumes), of this rank's
  // share under MPI (case k on rank k mod ranks).
  std::vector<std::size_t> todo;
  int skipped = 0;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    if (fs::exists(out + "/" + plan.case_names[k] + "/summary.json")) ++skipped;  // finished before: not run again
    else if (static_cast<int>(k % static_cast<std::size_t>(opt.ranks)) == opt.rank) todo.push_back(k);
  }
  std::vector<CaseFailure> failures;
  if (opt.jobs > 1) {
    failures = run_cases_in_processes(plan, todo, out, opt);
  } else {
    for (std::size_t k : todo) {
      const std::string dir = out + "/" + plan.case_names[k];
      RunOptions ro;
      ro.out_dir = dir;
      ro.threads = opt.threads;
      ro.resume = !list_checkpoints(dir).empty();  // an interrupted case continues from its checkpoint
      std::fprintf(stderr, "[grainlab sweep] %s (%zu of %zu)%s\n", plan.case_names[k].c_str(), k + 1, cases.size(),
                   ro.resume ? ", resumed" : "");
      try {
        const RunFolder case_folder(dir);
        run_scenario(scenarios[k], ro);
      } catch (const Interrupted&) {
        throw;
      } catch (const RunError& e) {
        std::fprintf(stderr, "[grainlab sweep] %s failed: %s\n", plan.case_names[k].c_str(), e.what());
        failures.push_back({plan.case_names[k], 1, e.what()});
      }
    }
  }
  if (opt.barrier) opt.barrier();  // every rank's cases are done before rank 0 gathers them
  if (opt.rank != 0) return nlohmann::json{{"ran", static_cast<int>(todo.size() - failures.size())}, {"rank", opt.rank}};
  int ran = -skipped;  // the cases finished now, on every rank

  std::vector<std::string> unfinished;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const std::string& case_name = plan.case_names[k];
    const std::string dir = out + "/" + case_name;
    nlohmann::json s;
    if (fs::exists(dir + "/summary.json")) {
      std::ifstream in(dir + "/summary.json");
      in >> s;
      ++ran;
    } else {
      s["failed"] = true;
    }
    nlohmann::json c;
    c["case"] = case_name;
    c["folder"] = case_name;
    for (const Override& o : cases[k]) c["parameters"][o.key] = o.value;
    for (const auto& key : keys)
      if (s.contains(key)) c[key] = s[key];
    if (s.contains("model")) c["model"] = s["model"];
    if (s.contains("failed")) {
      c["failed"] = true;
      unfinished.push_back(case_name);
    }
    csv += case_name;
    for (const Override& o : cases[k]) csv += "," + o.value;
    for (const auto& key : keys) {
      csv += ',';  // appended apart: GCC 12 reports a false -Wrestrict for "," + a temporary string
      if (s.contains(key)) csv += s[key].dump();
    }
    csv += "\n";
    summary["cases"].push_back(c);
  }
  // TXE / TXC ratios at equal values of every other parameter.
  std::map<std::string, std::map<std::string, nlohmann::json>> groups;
  for (const auto& c : summary["cases"]) {
    std::string group, mode;
    for (auto it = c["parameters"].begin(); it != c["parameters"].end(); ++it) {
      if (it.key() == "triaxial.mode") mode = it.value().get<std::string>();
      else group += it.key() + "=" + it.value().get<std::string>() + " ";
    }
    if (!mode.empty()) groups[group][mode] = c;
  }
  for (const auto& [group, modes] : groups) {
    auto txc = modes.find("\"TXC\""), txe = modes.find("\"TXE\"");
    if (txc == modes.end() || txe == modes.end()) continue;
    nlohmann::json r;
    r["parameters"] = group;
    for (const char* key : {"yield_shear_stress", "peak_shear_stress"}) {
      if (txc->second.contains(key) && txe->second.contains(key) && txc->second[key].get<double>() != 0)
        r[std::string(key) + "_TXE_over_TXC"] = txe->second[key].get<double>() / txc->second[key].get<double>();
    }
    summary["ratios"].push_back(r);
  }
  // Strength envelopes of compression tests at several confining pressures, at equal values of
  // every other parameter: Mohr-Coulomb c and phi and Hoek-Brown m_i from the peak strengths.
  std::map<std::string, std::vector<PeakPoint>> envelopes;
  for (const auto& c : summary["cases"]) {
    if (c.value("model", "") != "compression_test" || !c.contains("peak_deviator_stress_Pa")) continue;
    std::string group;
    for (auto it = c["parameters"].begin(); it != c["parameters"].end(); ++it)
      if (it.key() != "compression.ct_Pc" && it.key() != "compression.ct_testType") group += it.key() + "=" + it.value().get<std::string>() + " ";
    const Real s3 = c.value("confining_pressure_Pa", 0.0);
    envelopes[group].push_back({s3, s3 + c["peak_deviator_stress_Pa"].get<double>()});
  }
  for (const auto& [group, pts] : envelopes) {
    if (pts.size() < 2) continue;
    const StrengthEnvelope e = fit_strength_envelope(pts);
    nlohmann::json j;
    j["parameters"] = group;
    j["tests"] = e.points;
    for (const PeakPoint& q : pts) j["sigma3_sigma1_Pa"].push_back({q.sigma3, q.sigma1});
    j["mohr_coulomb"] = {{"cohesion_Pa", e.cohesion}, {"friction_angle_deg", e.friction_angle}, {"ucs_Pa", e.mc_ucs},
                         {"slope_k", e.mc_slope}, {"r2", e.mc_r2}, {"valid", e.mc_valid}};
    j["hoek_brown"] = {{"m_i", e.hb_mi}, {"sigma_ci_Pa", e.hb_sigma_ci}, {"r2", e.hb_r2}, {"valid", e.hb_valid}};
    summary["strength_envelopes"].push_back(j);
  }
  // Soft-grain compaction: statistics over the realisations (seed 002, Tables 3, B1, B2).
  const nlohmann::json compaction = aggregate_compaction_cases(summary["cases"], out);
  if (!compaction.empty()) summary["compaction_groups"] = compaction;
  summary["ran"] = ran;
  summary["skipped_finished"] = skipped;
  if (opt.ranks > 1) summary["ranks"] = opt.ranks;
  if (opt.jobs > 1) summary["jobs"] = opt.jobs;
  for (const CaseFailure& f : failures) summary["failed"].push_back({{"case", f.name}, {"status", f.status}, {"message", f.message}});
  write_file_atomic(out + "/sweep_summary.json", summary.dump(2) + "\n");
  write_file_atomic(out + "/sweep.csv", csv);
  write_sweep_report(out);
  if (!unfinished.empty())
    throw RunError(fmt::format("{} of {} cases of sweep {} did not finish ({}{}); the others' results are in {}/sweep_summary.json, "
                               "and running the sweep again runs only the unfinished cases",
                               unfinished.size(), cases.size(), name, unfinished[0],
                               failures.empty() ? "" : ": " + failures[0].message, out));
  return summary;
}

}  // namespace grainlab
