#include "report/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "report/pictures.hpp"
#include "report/plot.hpp"
#include "report/report_parts.hpp"

namespace grainlab {

int CsvTable::column(const std::string& name) const {
  for (std::size_t k = 0; k < header.size(); ++k)
    if (header[k] == name) return static_cast<int>(k);
  return -1;
}

std::vector<double> CsvTable::values(const std::string& name) const {
  std::vector<double> v;
  const int c = column(name);
  if (c >= 0)
    for (const auto& r : rows) v.push_back(r[c]);
  return v;
}

using nlohmann::json;

std::string with_unit(double v, const std::string& unit) {
  if (!std::isfinite(v)) return "not finite";
  if (unit == "Pa" || unit == "N" || unit == "J" || unit == "N/m") {
    static const std::pair<double, const char*> prefixes[] = {{1e9, "G"}, {1e6, "M"}, {1e3, "k"}, {1, ""}, {1e-3, "m"}, {1e-6, "u"}};
    for (const auto& [f, p] : prefixes)
      if (std::abs(v) >= f || f == 1e-6) return v == 0 ? "0 " + unit : fmt::format("{:.4g} {}{}", v / f, p, unit);
  }
  if (unit == "m") {
    if (v != 0 && std::abs(v) < 1) return fmt::format("{:.4g} mm", v * 1e3);
    return fmt::format("{:.4g} m", v);
  }
  return unit.empty() ? fmt::format("{:.4g}", v) : fmt::format("{:.4g} {}", v, unit);
}

json read_json(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw InputError(Diagnostic{path, 0, 0, "", "", std::string("no such file here: ") + what});
  try {
    json j;
    in >> j;
    return j;
  } catch (const std::exception& e) {
    throw InputError(Diagnostic{path, 0, 0, "", "", fmt::format("not valid JSON: {}", e.what())});
  }
}


// log10 of the positive finite values, NaN (a gap in the curve) elsewhere.
static std::vector<double> log10_positive(std::vector<double> v) {
  for (double& x : v) x = x > 0 && std::isfinite(x) ? std::log10(x) : std::numeric_limits<double>::quiet_NaN();
  return v;
}

CsvTable read_csv(const std::string& path) {
  CsvTable t;
  std::ifstream in(path);
  if (!in) return t;
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : l) {
      if (c == ',') {
        out.push_back(cur);
        cur.clear();
      } else if (c != '\r') {
        cur += c;
      }
    }
    out.push_back(cur);
    return out;
  };
  if (!std::getline(in, line)) return t;
  t.header = split(line);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> row;
    for (const std::string& f : split(line)) {
      char* end = nullptr;
      const double v = std::strtod(f.c_str(), &end);
      row.push_back(end != f.c_str() ? v : std::numeric_limits<double>::quiet_NaN());
    }
    if (row.size() == t.header.size()) t.rows.push_back(std::move(row));
  }
  return t;
}


namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The first row (before the peak row, if given) where y reaches `level`, as a marker.
std::vector<Marker> first_reaching(const std::vector<double>& x, const std::vector<double>& y, double level,
                                   const std::string& label, std::size_t before = std::string::npos) {
  for (std::size_t i = 0; i < y.size() && i < x.size() && i < before; ++i)
    if (std::isfinite(y[i]) && y[i] >= level) return {{x[i], y[i], label}};
  return {};
}

// The row holding the recorded value (the peak), as a marker.
std::vector<Marker> at_value(const std::vector<double>& x, const std::vector<double>& y, double value, const std::string& label,
                             std::size_t* row = nullptr) {
  for (std::size_t i = 0; i < y.size() && i < x.size(); ++i)
    if (y[i] == value || (value != 0 && std::abs(y[i] - value) <= 1e-8 * std::abs(value))) {
      if (row) *row = i;
      return {{x[i], y[i], label}};
    }
  return {};
}

std::vector<Marker> join(std::vector<Marker> a, const std::vector<Marker>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The unit of a summary key from its suffix (docs/outputs.md), or of the run's reduced units.
std::string unit_of(const std::string& key, const json& s) {
  static const std::pair<const char*, const char*> suffixes[] = {
      {"_m_per_s", "m/s"}, {"_per_s", "1/s"}, {"_Pa", "Pa"}, {"_N", "N"}, {"_J", "J"},   {"_m3", "m^3"},
      {"_m2", "m^2"},      {"_m", "m"},       {"_s", "s"},   {"_deg", "deg"}, {"_tau", "tau"}, {"_k_per_d", "k/d"}, {"_d", "d"}};
  for (const auto& [suf, unit] : suffixes)
    if (key.size() > std::strlen(suf) && key.ends_with(suf)) return unit;
  if (s.contains("stress_unit") && s["stress_unit"].is_string() &&
      (key.find("stress") != std::string::npos || key.find("modulus") != std::string::npos || key == "target_pressure"))
    return s["stress_unit"].get<std::string>();
  return "";
}

std::string value_text(const json& v, const std::string& unit) {
  if (v.is_number_float()) return with_unit(v.get<double>(), unit);
  if (v.is_number()) return v.dump() + (unit.empty() ? "" : " " + unit);
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// The headline results of each kind of run, in the order a lab sheet lists them.
std::vector<std::pair<std::string, std::string>> headline_keys(const std::string& model) {
  if (model == "compression_test")
    return {{"ucs_Pa", "unconfined compressive strength"}, {"peak_deviator_stress_Pa", "peak deviator stress"},
            {"confining_pressure_Pa", "confining pressure"}, {"axial_strain_at_peak", "axial strain at the peak"},
            {"young_modulus_Pa", "Young's modulus E"}, {"poisson_ratio", "Poisson's ratio nu"},
            {"resilient_modulus_Pa", "resilient modulus"}, {"crack_initiation_stress_Pa", "crack-initiation stress"},
            {"cracks_tensile_at_peak", "tensile cracks at the peak"}, {"cracks_shear_at_peak", "shear cracks at the peak"},
            {"cracks_tensile", "tensile cracks (end)"}, {"cracks_shear", "shear cracks (end)"}};
  if (model == "diametral_compression_test")
    return {{"bts_Pa", "Brazilian tensile strength"}, {"peak_force_N", "peak axial force"},
            {"axial_displacement_at_peak_m", "displacement at the peak"}, {"crack_initiation_force_N", "crack-initiation force"},
            {"early_cracks_tensile_fraction", "tensile fraction of the first cracks"},
            {"cracks_tensile", "tensile cracks"}, {"cracks_shear", "shear cracks"}};
  if (model == "direct_tension_test")
    return {{"tensile_strength_Pa", "direct tensile strength"}, {"axial_strain_at_peak", "axial strain at the peak"},
            {"tensile_young_modulus_Pa", "Young's modulus (tension)"}, {"tensile_poisson_ratio", "Poisson's ratio (tension)"},
            {"cracks_tensile", "tensile cracks"}, {"cracks_shear", "shear cracks"}};
  if (model == "soft_grain_compaction")
    return {{"psi_th", "threshold packing fraction psi_th"}, {"void_peak_ratio", "peak N_v / N_v^0"}, {"psi_final", "final packing fraction"},
            {"realisations", "realisations"}};
  if (model == "spring_network")
    return {{"yield_shear_stress", "yield shear stress sqrt(J2)"}, {"yield_strain", "yield shear strain"},
            {"peak_shear_stress", "peak shear stress sqrt(J2)"}, {"peak_strain", "shear strain at the peak"},
            {"bulk_modulus", "bulk modulus B"}, {"shear_modulus", "shear modulus G"}, {"young_modulus", "Young's modulus E"},
            {"poisson_ratio", "Poisson's ratio nu"}, {"broken_fraction_bg_at_peak", "broken binder-grain bonds at the peak"},
            {"broken_fraction_bb_at_peak", "broken binder-binder bonds at the peak"}, {"cracks_at_peak", "cracks at the peak"}};
  return {{"porosity", "porosity"}, {"coordination_number", "coordination number"}, {"bond_coordination_number", "bond coordination number"},
          {"grains", "grains"}, {"particles", "particles"}, {"equilibrium_ratio", "equilibrium ratio"}};
}

// This compaction's fits next to seed 002's Table 3 (u-PSD, mean +- SD over 6 SVEs) when the
// run is of that distribution and one of its three Poisson's ratios.
std::string compaction_reference(const json& s) {
  struct Row {
    double nu, alpha, n, delta_th, S0, beta0, S1, beta1;
  };
  static const Row table3[] = {{0.495, 0.035, 1.020, 0.173, 7.86, 2.21, 405.74, 4.45},
                               {0.34, 1.35, 1.80, 0.28, 1.93, 1.76, 4.49, 2.42},
                               {0.20, 1.14, 1.58, 0.339, 1.34, 1.65, 2.69, 2.29}};
  if (s.value("distribution", std::string()) != "uniform") return "";
  const double nu = number(s, "nu", NAN);
  const Row* r = nullptr;
  for (const Row& row : table3)
    if (std::abs(row.nu - nu) < 1e-9) r = &row;
  if (!r) return "";
  auto get = [&](const char* group, const char* key) {
    return s.contains(group) && s[group].contains(key) ? fmt::format("{:.4g}", s[group][key].get<double>()) : std::string("-");
  };
  std::string h = "<table class=\"kv\"><tr><th></th><th>psi_th</th><th>alpha</th><th>n</th><th>Delta_th</th><th>S_0</th><th>beta_0</th>"
                  "<th>S_1</th><th>beta_1</th></tr>";
  h += fmt::format("<tr><th>this run</th><td>{:.4g}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                   number(s, "psi_th", NAN), get("eq13", "alpha"), get("eq13", "n"), get("eq14", "delta_th"), get("eq14", "S0"),
                   get("eq14", "beta0"), get("eq14", "S1"), get("eq14", "beta1"));
  h += fmt::format("<tr><th>seed 002, Table 3 (nu = {:g})</th><td>0.95-0.98</td><td>{:g}</td><td>{:g}</td><td>{:g}</td><td>{:g}</td><td>{:g}</td>"
                   "<td>{:g}</td><td>{:g}</td></tr></table>",
                   r->nu, r->alpha, r->n, r->delta_th, r->S0, r->beta0, r->S1, r->beta1);
  return h;
}

// What the run's end means for its results: a test that ran out of strain or steps before its
// peak was confirmed reports the largest values it saw.
std::string status_notes(const json& s) {
  std::string out;
  const std::string model = s.value("model", std::string()), stop = s.value("stop_reason", std::string());
  const bool lab = model == "compression_test" || model == "diametral_compression_test" || model == "direct_tension_test";
  if (lab && stop == "max_strain")
    out += "<p class=\"note\">The test stopped at its strain limit before a post-peak drop confirmed the peak: the strength "
           "reported is the largest stress reached, a lower bound.</p>";
  if (model == "spring_network" && stop == "step_limit")
    out += "<p class=\"note\">The run stopped early, at its step limit, before the strain target: the curves end there and the "
           "peak may not have been reached.</p>";
  if (model == "soft_grain_compaction") out += compaction_reference(s);
  if (s.contains("resolution_note"))
    out += "<p class=\"note\">" + esc(s["resolution_note"].get<std::string>()) + ".</p>";
  if (s.contains("split") && !s["split"].get<bool>())
    out += "<p class=\"note\">No crack reached the centre of the disk: it crushed under a platen and did not split, so the force "
           "is not a tensile strength (docs/lab/diametral.md).</p>";
  if (s.contains("resumed_from_step"))
    out += fmt::format("<p class=\"note\">Continued from the checkpoint at step {} (the timings describe the continued part).</p>",
                       s["resumed_from_step"].dump());
  const bool cracking = lab || model == "spring_network";
  double cracks = number(s, "cracks_tensile") + number(s, "cracks_shear") + number(s, "bonds_broken");
  if (s.contains("bonds_broken") && s["bonds_broken"].is_object())
    for (const auto& v : s["bonds_broken"]) cracks += v.is_number() ? v.get<double>() : 0.0;
  if (cracking && cracks == 0) out += "<p class=\"note\">No bond broke during this run: there are no cracks to show.</p>";
  return out;
}

std::string lab_test_charts(const json& s, const CsvTable& h, Charts& c) {
  auto col = [&](const std::string& name) { return h.values(name); };
  const std::string model = s.value("model", std::string());
  const std::vector<double> e = col("axial_strain");
  if (model == "compression_test") {
    const std::vector<double> sd = col("deviator_stress");
    const double peak = number(s, "peak_deviator_stress_Pa", 0.0);
    std::size_t peak_row = std::string::npos;
    std::vector<Marker> m = at_value(e, sd, peak, fmt::format("peak {}", with_unit(peak, "Pa")), &peak_row);
    // The modulus fit range: 25% to 50% of the peak on the way up (Figure 13).
    if (s.contains("young_modulus_Pa") && peak > 0) {
      m = join(m, first_reaching(e, sd, 0.25 * peak, "E fit from 25%", peak_row));
      m = join(m, first_reaching(e, sd, 0.50 * peak, fmt::format("to 50% of peak: E = {}", with_unit(number(s, "young_modulus_Pa", 0.0), "Pa")),
                                 peak_row));
    }
    if (s.contains("crack_initiation_stress_Pa") && number(s, "crack_initiation_stress_Pa", 0.0) > 0)
      m = join(m, first_reaching(e, sd, number(s, "crack_initiation_stress_Pa", 0.0), "crack initiation", peak_row));
    c.add("deviator_stress", svg_line_chart("Deviator stress (Figures 2, 13)", "axial strain (compression positive)", e,
                                            {{"sigma_a - sigma_r", sd}}, "deviator stress (Pa)", m, "deviator_stress"));
    // Radial against axial strain with the Poisson fit range (Figure 14).
    const std::vector<double> er = col("radial_strain");
    std::vector<Marker> mn;
    if (s.contains("poisson_ratio") && peak > 0) {
      const auto a = first_reaching(e, sd, 0.25 * peak, "", peak_row), b = first_reaching(e, sd, 0.5 * peak, "", peak_row);
      for (std::size_t i = 0; i < e.size(); ++i) {
        if (!a.empty() && e[i] == a[0].x && mn.empty()) mn.push_back({e[i], er[i], "nu fit from 25%"});
        if (!b.empty() && e[i] == b[0].x) {
          mn.push_back({e[i], er[i], fmt::format("to 50% of peak: nu = {:.3g}", number(s, "poisson_ratio", 0.0))});
          break;
        }
      }
    }
    c.add("strains", svg_line_chart("Radial and volumetric strain (Figure 14)", "axial strain", e,
                                    {{"radial strain", er}, {"volumetric strain", col("volumetric_strain")},
                                     {"radial (gauges)", col("radial_strain_gauge")}},
                                    "strain (compression positive)", mn, "strains"));
    c.add("confinement", svg_line_chart("Confinement", "axial strain", e, {{"radial stress", col("radial_stress")}, {"mean stress", col("mean_stress")}},
                                        "stress (Pa)", {}, "confinement"));
    c.add("porosity", svg_line_chart("Porosity", "axial strain", e,
                                     {{"wall-based", col("porosity_wall")}, {"measurement region", col("porosity_measured")}}, "porosity", {},
                                     "porosity"));
  } else if (model == "diametral_compression_test") {
    const std::vector<double> d = col("axial_displacement"), f = col("axial_force");
    const double peak = number(s, "peak_force_N", 0.0);
    const bool plane = static_cast<int>(number(s, "dimension", 3)) == 2;
    std::vector<Marker> m = at_value(d, f, peak, fmt::format("F_max {}: sigma_t {}", with_unit(peak, plane ? "N/m" : "N"),
                                                             with_unit(number(s, "bts_Pa", 0.0), "Pa")));
    if (number(s, "crack_initiation_force_N", 0.0) > 0) m = join(m, first_reaching(d, f, number(s, "crack_initiation_force_N", 0.0), "first cracks"));
    c.add("axial_force", svg_line_chart("Axial force (Figure 16)", "axial displacement (m)", d, {{"F_a", f}},
                                        plane ? "force per unit thickness (N/m)" : "force (N)", m, "axial_force"));
  } else {
    const std::vector<double> sm = col("axial_stress_measured");
    const double peak = number(s, "tensile_strength_Pa", 0.0);
    c.add("axial_stress", svg_line_chart("Axial stress (Figure 18)", "axial strain (tension positive)", e,
                                         {{"measurement region", sm}, {"grips", col("axial_stress_grips")}}, "axial stress (Pa)",
                                         at_value(e, sm, peak, fmt::format("tensile strength {}", with_unit(peak, "Pa"))), "axial_stress"));
  }
  c.add("cracks", svg_line_chart("Cracks by failure mode", "axial strain", e, {{"tensile", col("cracks_tensile"), "#d62728"}, {"shear", col("cracks_shear"), "#1f77b4"}},
                                 "cracks", {}, "cracks"));
  const std::vector<double> ratio = log10_positive(col("ratio"));
  c.add("equilibrium", svg_line_chart("Equilibrium ratio (quasi-static check)", "axial strain", e, {{"log10 ratio", ratio}}, "log10 ratio", {},
                                      "equilibrium"));
  return c.html;
}

void triaxial_charts(const json& s, const CsvTable& h, Charts& c) {
  auto col = [&](const std::string& name) { return h.values(name); };
  const std::vector<double> e = col("shear_strain"), tau = col("shear_stress");
  const std::string u = s.value("stress_unit", std::string("B"));
  std::vector<Marker> m;
  if (s.contains("yield_strain") && s.contains("yield_shear_stress"))
    m.push_back({number(s, "yield_strain", 0.0), number(s, "yield_shear_stress", 0.0), "yield"});
  if (s.contains("peak_strain") && s.contains("peak_shear_stress"))
    m.push_back({number(s, "peak_strain", 0.0), number(s, "peak_shear_stress", 0.0), "peak"});
  // The yield and peak strains marked on every curve against shear strain (Figures 4, 7, 9).
  auto at_strains = [&](const std::vector<double>& y) {
    std::vector<Marker> out;
    for (const Marker& k : m) {
      std::size_t best = std::string::npos;
      for (std::size_t i = 0; i < e.size() && i < y.size(); ++i)
        if (std::isfinite(y[i]) && (best == std::string::npos || std::abs(e[i] - k.x) < std::abs(e[best] - k.x))) best = i;
      if (best != std::string::npos) out.push_back({e[best], y[best], k.label});
    }
    return out;
  };
  c.add("shear_stress", svg_line_chart("Shear stress sqrt(J2) (Figure 3)", "shear strain", e, {{"sqrt(J2)", tau}}, "shear stress (" + u + ")", m,
                                       "shear_stress"));
  c.add("volumetric_strain", svg_line_chart("Volumetric strain (Figure 4)", "shear strain", e, {{"V/V0 - 1", col("volumetric_strain")}}, "V/V0 - 1",
                                            at_strains(col("volumetric_strain")), "volumetric_strain"));
  c.add("pressure", svg_line_chart("Mean pressure", "shear strain", e, {{"P", col("pressure")}}, "pressure (" + u + ")", {}, "pressure"));
  c.add("broken_bonds", svg_line_chart("Broken bonds (Figure 7)", "shear strain", e,
                                       {{"binder-grain", col("broken_fraction_bg")}, {"binder-binder", col("broken_fraction_bb")},
                                        {"grain-grain", col("broken_fraction_gg")}},
                                       "fraction broken", at_strains(col("broken_fraction_bg")), "broken_bonds"));
  c.add("plastic_bonds", svg_line_chart("Plastic binder bonds (Figure 9)", "shear strain", e,
                                        {{"activated", col("plastic_fraction")}, {"of those, broken", col("plastic_broken_fraction")}},
                                        "fraction", at_strains(col("plastic_fraction")), "plastic_bonds"));
  c.add("crack_count", svg_line_chart("Cracks (Figure 12)", "shear strain", e, {{"count", col("cracks")}}, "cracks", at_strains(col("cracks")),
                                      "crack_count"));
  c.add("crack_length", svg_line_chart("Crack length (Figures 13, 14)", "shear strain", e, {{"mean length / box diagonal", col("crack_length")}},
                                       "length", at_strains(col("crack_length")), "crack_length"));
  c.add("lode_angle", svg_line_chart("Lode angle", "shear strain", e, {{"theta", col("lode_angle")}}, "rad", {}, "lode_angle"));
}

// Soft-grain compaction (seed 002): the history the compaction driver writes, one row per
// analysed state: delta_bar, sigma_bar, psi, N_v, N_v_ratio, A_v_fraction (A_v / A_cell), a_v,
// grain_stress_variance (and K_ratio when the permeability is computed); summary psi_th and
// void_peak_ratio.
void compaction_charts(const json& s, const CsvTable& h, Charts& c) {
  auto col = [&](const std::string& name) { return h.values(name); };
  const std::vector<double> psi = col("psi"), ratio = col("N_v_ratio"), delta = col("delta_bar"), sigma = col("sigma_bar");
  std::vector<Marker> m;
  std::size_t peak = 0;
  for (std::size_t i = 0; i < ratio.size(); ++i)
    if (std::isfinite(ratio[i]) && (!std::isfinite(ratio[peak]) || ratio[i] > ratio[peak])) peak = i;
  if (!ratio.empty() && peak < psi.size()) m.push_back({psi[peak], ratio[peak], fmt::format("peak N_v/N_v^0 = {:.3g}", ratio[peak])});
  const double psi_th = number(s, "psi_th", NAN);
  // psi_th and the first state at or beyond it.
  std::size_t th = psi.size();
  for (std::size_t i = 0; i < psi.size(); ++i)
    if (std::isfinite(psi_th) && psi[i] >= psi_th) {
      th = i;
      break;
    }
  if (th < psi.size() && th < ratio.size()) m.push_back({psi[th], ratio[th], fmt::format("psi_th = {:.4g}", psi_th)});
  c.add("void_count", svg_line_chart("Voids against packing fraction (Figure 4)", "packing fraction psi", psi, {{"N_v / N_v^0", ratio}}, "N_v / N_v^0",
                                     m, "void_count"));
  std::vector<double> abs_sigma = sigma;
  for (double& v : abs_sigma) v = std::abs(v);
  std::vector<Marker> ms;
  if (th < delta.size() && th < abs_sigma.size()) ms.push_back({delta[th], abs_sigma[th], "Delta_th"});
  // The fits of Eq. (14) and (13) over the data, as Figure 5's solid lines.
  std::vector<Series> stress = {{"|sigma_bar|", abs_sigma}}, packing = {{"psi", psi}};
  if (s.contains("eq14") && s["eq14"].is_object()) {
    const json& f = s["eq14"];
    std::vector<double> y;
    for (double d : delta)
      y.push_back(d <= 0 ? 0.0 : d <= f.value("delta_th", 0.0) ? f.value("S0", 0.0) * std::pow(d, f.value("beta0", 0.0))
                                                              : f.value("S1", 0.0) * std::pow(d, f.value("beta1", 0.0)));
    stress.push_back({"Eq. (14) fit", y});
  }
  if (s.contains("eq13") && s["eq13"].is_object() && !psi.empty()) {
    const json& f = s["eq13"];
    std::vector<double> y;
    for (double d : delta) y.push_back(psi.front() * (1.0 - f.value("alpha", 0.0) * std::pow(d, f.value("n", 1.0))) / (1.0 - d));
    packing.push_back({"Eq. (13) fit", y});
  }
  c.add("compaction_stress", svg_line_chart("Normalised stress (Figure 5b)", "normalised displacement Delta_bar", delta, stress,
                                            "|sigma_bar| = |<sigma_yy>| / E*", ms, "compaction_stress"));
  std::vector<Marker> mp;
  if (th < delta.size() && th < psi.size()) mp.push_back({delta[th], psi[th], "psi_th"});
  c.add("compaction_psi", svg_line_chart("Packing fraction (Figure 5a)", "normalised displacement Delta_bar", delta, packing, "psi", mp,
                                         "compaction_psi"));
  c.add("void_area", svg_line_chart("Void area", "packing fraction psi", psi, {{"A_v / A_cell", col("A_v_fraction")}}, "void area fraction", {},
                                    "void_area"));
  if (h.column("K_ratio") >= 0)
    c.add("permeability", svg_line_chart("Permeability (Figure 6d, Eq. 15)", "packing fraction psi", psi, {{"K / K_0", col("K_ratio")}}, "K / K_0",
                                         {}, "permeability"));
  c.add("grain_stress_variance", svg_line_chart("Variance of the grain stresses", "normalised displacement Delta_bar", delta,
                                                {{"var(sigma_yy) / E*^2", col("grain_stress_variance")}}, "variance", {}, "grain_stress_variance"));
}

void granular_charts(const CsvTable& h, Charts& c) {
  auto col = [&](const std::string& name) { return h.values(name); };
  const std::string tname = h.column("time_s") >= 0 ? "time_s" : "time";
  const std::vector<double> t = col(tname);
  if (h.column("phase") >= 0 && h.column("pressure") >= 0) {  // material genesis
    const std::vector<double> steps = col("step");
    c.add("genesis_pressure", svg_line_chart("Material pressure during genesis", "step", steps, {{"pressure", col("pressure")}}, "pressure (Pa)", {},
                                             "genesis_pressure"));
    c.add("genesis_ratio", svg_line_chart("Equilibrium ratio during genesis", "step", steps, {{"log10 ratio", log10_positive(col("ratio"))}}, "log10 ratio", {}, "genesis_ratio"));
    return;
  }
  c.add("energy", svg_line_chart("Energy", "time (s)", t,
                                 {{"kinetic", col("kinetic_energy_J")}, {"rotational", col("rotational_energy_J")}, {"strain", col("strain_energy_J")}},
                                 "energy (J)", {}, "energy"));
  c.add("coordination", svg_line_chart("Coordination number", "time (s)", t, {{"global", col("coordination_number")}}, "contacts per grain", {},
                                       "coordination"));
  c.add("equilibrium", svg_line_chart("Equilibrium ratio", "time (s)", t, {{"log10 ratio", log10_positive(col("equilibrium_ratio"))}}, "log10(mean unbalanced / mean contact force)", {},
                                      "equilibrium"));
  std::vector<Series> por, walls;
  for (const std::string& name : h.header) {
    if (name.size() > 9 && name.ends_with("_porosity")) por.push_back({name.substr(0, name.size() - 9), col(name)});
    if (name.rfind("wall_", 0) == 0 && name.find("_force_") != std::string::npos) walls.push_back({name, col(name)});
  }
  if (!por.empty()) c.add("porosity", svg_line_chart("Porosity", "time (s)", t, por, "porosity", {}, "porosity"));
  if (!walls.empty()) c.add("wall_forces", svg_line_chart("Wall forces", "time (s)", t, walls, "force (N)", {}, "wall_forces"));
}

const char* kPageStyle =
    "body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1200px;padding:0 12px;color:#222}"
    "h1{font-size:22px;margin-bottom:4px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ddd}"
    "table{border-collapse:collapse}td,th{padding:2px 10px;border-bottom:1px solid #eee;text-align:left;vertical-align:top}"
    "td.v{font-variant-numeric:tabular-nums}.charts{display:flex;flex-wrap:wrap;gap:12px}"
    ".fig{margin:0}.chart,.picture{max-width:100%;height:auto;background:#fff;border:1px solid #e5e5e5}"
    ".note{background:#fff6e0;border-left:4px solid #f0b000;padding:6px 10px}.meta{color:#555}"
    "td code{word-break:break-all;font-size:12px}pre{background:#f7f7f7;padding:10px;overflow:auto;font-size:12px}details{margin:8px 0}"
    "#readout{position:fixed;display:none;background:#222;color:#fff;font:12px monospace;padding:3px 6px;border-radius:3px;pointer-events:none}"
    "@media print{.charts{display:block}.fig{display:inline-block;width:48%;page-break-inside:avoid}#readout{display:none}}";

// Hover read-out of chart coordinates, and a self-check the browser test reads (every chart has
// a drawn, non-empty path; script errors are listed).
const char* kPageScript = R"JS(<script>
(function(){
var errors=[];window.addEventListener('error',function(e){errors.push(String(e.message));});
var ro=document.getElementById('readout');
document.querySelectorAll('svg.chart').forEach(function(svg){
  var ax=(svg.dataset.ax||'').split(' ').map(Number),ay=(svg.dataset.ay||'').split(' ').map(Number);
  if(ax.length!==2||ay.length!==2)return;
  svg.addEventListener('mousemove',function(ev){
    var r=svg.getBoundingClientRect(),vb=svg.viewBox.baseVal,sx=vb.width/r.width,sy=vb.height/r.height;
    var x=(ev.clientX-r.left)*sx,y=(ev.clientY-r.top)*sy;
    if(x<78||x>544||y<28||y>274){ro.style.display='none';return;}
    var vx=ax[0]+(x-78)/(544-78)*(ax[1]-ax[0]),vy=ay[0]+(274-y)/(274-28)*(ay[1]-ay[0]);
    ro.textContent='x '+vx.toPrecision(4)+'  y '+vy.toPrecision(4);
    ro.style.left=(ev.clientX+12)+'px';ro.style.top=(ev.clientY+12)+'px';ro.style.display='block';
  });
  svg.addEventListener('mouseleave',function(){ro.style.display='none';});
});
window.addEventListener('load',function(){
  var charts=document.querySelectorAll('svg.chart'),pictures=document.querySelectorAll('svg.picture'),empty=[];
  charts.forEach(function(svg){
    var drawn=false;svg.querySelectorAll('path.series').forEach(function(p){
      var b=p.getBBox();if(p.getAttribute('d').length>0&&(b.width>0||b.height>0))drawn=true;});
    if(!drawn)empty.push(svg.id);
  });
  var out=document.getElementById('selfcheck');
  out.textContent=JSON.stringify({charts:charts.length,pictures:pictures.length,empty:empty,errors:errors,
    ids:Array.prototype.map.call(charts,function(s){return s.id;}).concat(Array.prototype.map.call(pictures,function(s){return s.id;}))});
});
})();
</script>)JS";

}  // namespace

std::string page_open(const std::string& title) {
  return "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\">"
         "<title>" + esc(title) + "</title><style>" + kPageStyle + "</style></head><body><div id=\"readout\"></div>";
}
std::string page_close() { return std::string("<pre id=\"selfcheck\" hidden></pre>") + kPageScript + "</body></html>\n"; }

std::string render_report(const json& s, const CsvTable& h, const std::string& scenario_text, const std::string& pictures,
                          std::vector<Figure>* figures) {
  const std::string model = s.value("model", std::string());
  std::string html = page_open("grainlab: " + s.value("scenario", std::string("run")));
  html += fmt::format("<h1>{}</h1><p>{}</p>", esc(s.value("scenario", std::string())), esc(s.value("description", std::string())));
  std::string what;
  if (!s.value("material", std::string()).empty()) {
    const std::string type = s.value("material_type", std::string());
    what += "material " + s.value("material", std::string()) + (type.empty() ? "" : " (" + type + ")") + ", ";
  }
  if (!s.value("test", std::string()).empty()) what += "test " + s.value("test", std::string()) + ", ";
  html += fmt::format("<p class=\"meta\">{}{} particles, {}D, units {}, seed {}; grainlab {} (revision {}), {} thread(s); stopped: {}.</p>",
                      esc(what), static_cast<long long>(number(s, "particles", number(s, "grains", 0))), static_cast<int>(number(s, "dimension", 0)), esc(s.value("units", std::string())),
                      s.contains("seed") ? s["seed"].dump() : "?", esc(s.value("grainlab_version", std::string())),
                      esc(s.value("git_revision", std::string())), static_cast<int>(number(s, "threads", 0)), esc(s.value("stop_reason", std::string("unknown"))));
  html += status_notes(s);
  html += "<h2>Results</h2><table>";
  for (const auto& [key, label] : headline_keys(model))
    if (s.contains(key)) html += fmt::format("<tr><th>{}</th><td class=\"v\">{}</td><td>{}</td></tr>", esc(label), esc(value_text(s[key], unit_of(key, s))), esc(key));
  html += "</table>";
  if (s.contains("measurements") && s["measurements"].is_object() && !s["measurements"].empty()) {
    html += "<h2>Measurement regions</h2><table><tr><th>region</th><th>porosity</th><th>coordination number</th><th>grains</th></tr>";
    for (auto it = s["measurements"].begin(); it != s["measurements"].end(); ++it)
      html += fmt::format("<tr><td>{}</td><td>{:.4f}</td><td>{:.3f}</td><td>{}</td></tr>", esc(it.key()), number(it.value(), "porosity", 0.0),
                          number(it.value(), "coordination_number", 0.0), static_cast<int>(number(it.value(), "grains", 0)));
    html += "</table>";
  }
  html += "<h2>Curves</h2>";
  Charts c{figures, "<div class=\"charts\">"};
  if (h.rows.size() < 2) {
    html += "<p class=\"note\">The run recorded fewer than two history rows: there are no curves to draw.</p>";
  } else {
    if (model == "compression_test" || model == "diametral_compression_test" || model == "direct_tension_test") lab_test_charts(s, h, c);
    else if (h.column("shear_strain") >= 0) triaxial_charts(s, h, c);
    else if (model == "soft_grain_compaction" || h.column("N_v_ratio") >= 0) compaction_charts(s, h, c);
    else granular_charts(h, c);
    html += c.html + "</div>";
  }
  html += "<h2>Specimen</h2>" + (pictures.empty() ? std::string("<p>No specimen pictures.</p>") : pictures);
  html += "<h2>Summary</h2><details open><summary>every key of summary.json</summary><table><tr><th>key</th><th>value</th><th>unit</th></tr>";
  for (auto it = s.begin(); it != s.end(); ++it) {
    if (it.key() == "description") continue;
    if (it.value().is_object() || it.value().is_array()) {
      html += fmt::format("<tr><th>{}</th><td colspan=\"2\"><code>{}</code></td></tr>", esc(it.key()), esc(it.value().dump()));
      continue;
    }
    const std::string unit = unit_of(it.key(), s);
    html += fmt::format("<tr><th>{}</th><td class=\"v\">{}</td><td>{}</td></tr>", esc(it.key()),
                        esc(it.value().is_number_float() ? fmt::format("{:.6g}", it.value().get<double>()) : value_text(it.value(), "")), esc(unit));
  }
  html += "</table></details>";
  if (!scenario_text.empty()) html += "<h2>Scenario</h2><details><summary>scenario.toml as run</summary><pre>" + esc(scenario_text) + "</pre></details>";
  html += page_close();
  return html;
}

// A soft-grain compaction's pictures: the first state, the void peak and the last (seed 002,
// Figure 3), each on its own scale.
std::string grain_pictures(const std::string& snaps, const json& s, std::vector<Figure>& figures) {
  const std::vector<PvdDataSet> series = read_pvd(snaps + "/grains.pvd");
  if (series.empty()) return "<p>No grain snapshots.</p>";
  const double L = s.contains("l_sve") ? s["l_sve"].get<double>() : 0.0, d_th = number(s, "delta_th", NAN);
  std::size_t th = 0;
  for (std::size_t k = 0; k < series.size(); ++k)
    if (std::abs(series[k].time - d_th) < std::abs(series[th].time - d_th)) th = k;
  std::vector<std::pair<std::size_t, std::string>> picks = {{0, "initial"}};
  if (std::isfinite(d_th) && th != 0 && th + 1 != series.size()) picks.push_back({th, "void peak (psi_th)"});
  if (series.size() > 1) picks.push_back({series.size() - 1, "final"});
  std::string html;
  for (const auto& [k, label] : picks) {
    const VtuGrid g = read_vtu(snaps + "/" + series[k].file);
    const std::string id = fmt::format("grains_{}", k);
    const std::string svg = grain_stress_svg(g, L, L * (1.0 - series[k].time), 0.0,
                                             fmt::format("{}: Delta_bar = {:.3f}", label, series[k].time), id);
    figures.push_back({id, svg});
    html += "<figure class=\"fig\">" + svg + "</figure>";
  }
  return html;
}

std::string specimen_pictures(const std::string& dir, const json& s, std::vector<Figure>& figures) {
  const std::string snaps = dir + "/snapshots";
  if (s.value("model", std::string()) == "soft_grain_compaction" && fs::exists(snaps + "/grains.pvd")) try {
      return grain_pictures(snaps, s, figures);
    } catch (const InputError& e) {
      return "<p class=\"note\">The grain snapshots cannot be read: " + esc(e.what()) + "</p>";
    }
  std::vector<SnapshotFiles> series;
  try {
    series = snapshot_series(snaps);
  } catch (const InputError& e) {
    return "<p class=\"note\">The snapshot series cannot be read: " + esc(e.what()) + "</p>";
  }
  if (series.empty()) return "<p>This run wrote no snapshots (output.snapshots off): no specimen pictures.</p>";
  const int dim = static_cast<int>(number(s, "dimension", 3));
  const std::string model = s.value("model", std::string());
  std::string html;
  try {
    const bool network = !series.back().breaks.empty() || model == "spring_network";
    SpecimenState first = load_snapshot(snaps, series.front(), dim, !network);
    SpecimenState last = series.size() > 1 ? load_snapshot(snaps, series.back(), dim, !network) : first;
    // A Brazilian disk's axis is z: draw its face (the slab normal to z, the loading axis y up).
    if (model == "diametral_compression_test") {
      first.set_view(dim, 2);
      last.set_view(dim, 2);
    }
    const Frame frame = picture_frame({&first, &last});
    const bool cracks = !last.cracks.points.empty() || !series.back().cracks.empty();
    std::string note;
    auto add = [&](const std::string& svg) {
      // The id is the svg's id attribute.
      const std::size_t p = svg.find(" id=\"");
      const std::string id = p == std::string::npos ? "picture" : svg.substr(p + 5, svg.find('"', p + 5) - p - 5);
      figures.push_back({id, svg});
      html += "<figure class=\"fig\">" + svg + "</figure>";
    };
    const std::string at0 = fmt::format("t = {:.4g}", first.time), at1 = fmt::format("t = {:.4g}", last.time);
    html += "<div class=\"charts\">";
    PictureOptions o;
    o.force_chains = !network;
    o.bonds = !network;  // the spring network's bonds are too many to draw: colours show their state
    o.cracks = false;
    o.title = series.size() == 1 ? "State at " + at0 : (cracks ? "Initial state (start of loading), " : "Initial state, ") + at0;
    o.id = "specimen_initial";
    add(specimen_svg(first, frame, o, &note));
    if (series.size() > 1) {
      o.title = "Final state, " + at1;
      o.id = "specimen_final";
      o.cracks = cracks;
      if (cracks) o.color = GrainColor::CrackCount;
      if (network) {
        o.color = GrainColor::BrokenBonds;
        o.title = "Final state: broken bonds per particle (Figure 8), " + at1;
      }
      std::string note2;
      add(specimen_svg(last, frame, o, &note2));
      note += note2;
      if (network) {
        PictureOptions p = o;
        p.color = GrainColor::StretchedBonds;
        p.id = "specimen_plastic";
        p.title = "Final state: plastically activated bonds per particle (Figure 10), " + at1;
        add(specimen_svg(last, frame, p));
        p.color = GrainColor::Plain;
        p.crack_clusters = true;
        p.id = "crack_clusters";
        p.title = "Broken bonds coloured by crack (Figure 11), " + at1;
        add(specimen_svg(last, frame, p));
      }
      if (cracks && dim == 3)
        add(crack_projection_svg(last, frame, fmt::format("All cracks projected on the {}-{} plane (Figure 18), {}", "xyz"[last.u], "xyz"[last.v], at1),
                                 "crack_projection"));
    }
    html += "</div>";
    const PictureCounts n = picture_counts(last);
    if (cracks)
      html += fmt::format("<p>{} cracks at the end: {} tensile, {} shear; the widest opened {}.</p>", n.cracks, n.tensile, n.shear,
                          with_unit(n.max_gap, "m"));
    if (network) html += fmt::format("<p>{} broken bonds at the end, in {} cracks (clusters).</p>", n.breaks, n.clusters);
    if (!note.empty()) html += "<p class=\"note\">" + esc(note) + "</p>";
    if (dim == 3)
      html += fmt::format("<p class=\"meta\">3D pictures show the slab cut by the plane through the centre normal to {}: each sphere the plane "
                          "cuts is drawn as its section; bonds and cracks within a mean radius of the plane.</p>",
                          "xyz"[last.n]);
  } catch (const InputError& e) {
    html += "<p class=\"note\">A snapshot cannot be read: " + esc(e.what()) + "</p>";
  }
  return html;
}

void write_figures(const std::string& dir, const std::vector<Figure>& figures) {
  if (figures.empty()) return;
  fs::create_directories(dir + "/figures");
  for (const Figure& f : figures)
    write_file_atomic(dir + "/figures/" + f.id + ".svg", "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n" + f.svg + "\n");
}

void write_report(const std::string& dir) {
  const json s = read_json(dir + "/summary.json", "not a finished grainlab run folder (no summary.json)");
  std::string scenario_text;
  if (std::ifstream st(dir + "/scenario.toml"); st) {
    std::stringstream ss;
    ss << st.rdbuf();
    scenario_text = ss.str();
  }
  std::vector<Figure> figures;
  const std::string pictures = specimen_pictures(dir, s, figures);
  std::vector<Figure> charts;
  const std::string html = render_report(s, read_csv(dir + "/history.csv"), scenario_text, pictures, &charts);
  charts.insert(charts.end(), figures.begin(), figures.end());
  write_figures(dir, charts);
  write_file_atomic(dir + "/report.html", html);
}

std::string render_voids_report(const json& s, const std::string& picture, std::vector<Figure>* figures) {
  std::string html = page_open("grainlab voids: " + s.value("state", std::string()));
  html += fmt::format("<h1>Void population</h1><p class=\"meta\">{}: {} grains, {}D; grid {} cells of {} m, {}-connectivity, a_min {}.</p>",
                      esc(s.value("state", std::string())), static_cast<int>(number(s, "grains", 0)), static_cast<int>(number(s, "dimension", 0)),
                      esc(s.value("grid_cells", json::array()).dump()), number(s, "cell_m", 0.0), static_cast<int>(number(s, "connectivity", 0)), number(s, "a_min", 0.0));
  const std::string unit = s.value("size_unit", std::string());
  html += "<h2>Results</h2><table>";
  html += fmt::format("<tr><th>voids N_v</th><td class=\"v\">{}</td></tr>", static_cast<int>(number(s, "N_v", 0)));
  html += fmt::format("<tr><th>total void size A_v</th><td class=\"v\">{:.5g} {}</td></tr>", number(s, "A_v", 0.0), esc(unit));
  html += fmt::format("<tr><th>mean void size a_v</th><td class=\"v\">{:.5g} {}</td></tr>", number(s, "a_v", 0.0), esc(unit));
  html += fmt::format("<tr><th>void fraction</th><td class=\"v\">{:.5g}</td></tr>", number(s, "void_fraction", 0.0));
  html += fmt::format("<tr><th>packing fraction psi</th><td class=\"v\">{:.5g}</td></tr>", number(s, "packing_fraction", 0.0));
  html += fmt::format("<tr><th>screened (smaller than a_min)</th><td class=\"v\">{}</td></tr>", static_cast<int>(number(s, "screened_voids", 0)));
  html += fmt::format("<tr><th>percolating (wrap the box)</th><td class=\"v\">{}</td></tr>", static_cast<int>(number(s, "percolating_voids", 0)));
  if (s.contains("resolution_check")) {
    const json& r = s["resolution_check"];
    html += fmt::format("<tr><th>grid twice as coarse</th><td class=\"v\">N_v {} ({:+.2f}% from it to this grid), A_v {:.5g} ({:+.2f}%)</td></tr>",
                        static_cast<int>(number(r, "N_v", 0)), 100 * number(r, "N_v_change", 0.0), number(r, "A_v", 0.0), 100 * number(r, "A_v_change", 0.0));
  }
  html += "</table>";
  html += "<h2>Labelled voids</h2><div class=\"charts\"><figure class=\"fig\">" + picture + "</figure></div>";
  if (figures && picture.starts_with("<svg")) figures->push_back({"void_labels", picture});
  Charts c{figures, "<div class=\"charts\">"};
  auto pdf = [&](const char* key, const std::string& title, const std::string& xlabel, const std::string& id) {
    if (!s.contains(key)) return;
    const json& p = s[key];
    c.add(id, svg_histogram(title, xlabel, number(p, "lo", 0.0), p.value("hi", 1.0), p.value("density", std::vector<double>{}), "probability density", id));
  };
  pdf("pdf_size", "Void size (Figure 6)", "void size (" + unit + ")", "void_size_pdf");
  pdf("pdf_aspect_ratio", "Void aspect ratio (Figure B3)", "aspect ratio", "void_aspect_pdf");
  pdf("pdf_orientation_deg", "Void orientation from the loading axis (Figure B4)", "angle (deg)", "void_orientation_pdf");
  html += "<h2>Distributions</h2>" + c.html + "</div>";
  html += page_close();
  return html;
}

}  // namespace grainlab
