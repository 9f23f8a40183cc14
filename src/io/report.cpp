#include "io/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/error.hpp"
#include "io/atomic_file.hpp"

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

Axis nice_axis(const std::vector<double>& data, int target) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : data)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  Axis a;
  if (!std::isfinite(lo)) {
    lo = 0;
    hi = 1;
  }
  if (hi - lo <= 1e-12 * std::max(std::abs(lo), std::abs(hi))) {
    const double pad = lo == 0 ? 1.0 : 0.1 * std::abs(lo);
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(1, target - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  const double step = (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
  a.lo = std::floor(lo / step) * step;
  a.hi = std::ceil(hi / step) * step;
  for (double v = a.lo; v <= a.hi + 0.5 * step; v += step) a.ticks.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);
  return a;
}

static std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string svg_line_chart(const std::string& title, const std::string& xlabel, const std::vector<double>& x,
                           const std::vector<Series>& series, const std::string& ylabel, const std::vector<Marker>& markers) {
  const double W = 560, H = 320, L = 78, R = 16, T = 28, B = 46;
  std::vector<double> xs = x, ys;
  for (const auto& s : series) ys.insert(ys.end(), s.y.begin(), s.y.end());
  for (const Marker& m : markers) {
    xs.push_back(m.x);
    ys.push_back(m.y);
  }
  const Axis ax = nice_axis(xs), ay = nice_axis(ys);
  auto px = [&](double v) { return L + (v - ax.lo) / (ax.hi - ax.lo) * (W - L - R); };
  auto py = [&](double v) { return H - B - (v - ay.lo) / (ay.hi - ay.lo) * (H - T - B); };
  static const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};
  std::string svg = fmt::format("<svg class=\"chart\" viewBox=\"0 0 {} {}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\">", W, H);
  svg += fmt::format("<title>{}</title><text x=\"{}\" y=\"18\" class=\"ct\">{}</text>", esc(title), L, esc(title));
  for (double t : ax.ticks)
    svg += fmt::format("<line x1=\"{0:.1f}\" x2=\"{0:.1f}\" y1=\"{1}\" y2=\"{2}\" class=\"grid\"/><text x=\"{0:.1f}\" y=\"{3}\" class=\"tk\" text-anchor=\"middle\">{4:.4g}</text>",
                       px(t), T, H - B, H - B + 16, t);
  for (double t : ay.ticks)
    svg += fmt::format("<line x1=\"{0}\" x2=\"{1}\" y1=\"{2:.1f}\" y2=\"{2:.1f}\" class=\"grid\"/><text x=\"{3}\" y=\"{4:.1f}\" class=\"tk\" text-anchor=\"end\">{5:.4g}</text>",
                       L, W - R, py(t), L - 6, py(t) + 4, t);
  svg += fmt::format("<text x=\"{}\" y=\"{}\" class=\"al\" text-anchor=\"middle\">{}</text>", (L + W - R) / 2, H - 8, esc(xlabel));
  svg += fmt::format("<text x=\"14\" y=\"{}\" class=\"al\" text-anchor=\"middle\" transform=\"rotate(-90 14 {})\">{}</text>",
                     (T + H - B) / 2, (T + H - B) / 2, esc(ylabel));
  for (std::size_t k = 0; k < series.size(); ++k) {
    std::string d;
    bool pen = false;
    for (std::size_t i = 0; i < x.size() && i < series[k].y.size(); ++i) {
      const double yv = series[k].y[i];
      if (!std::isfinite(yv) || !std::isfinite(x[i])) {
        pen = false;
        continue;
      }
      d += fmt::format("{}{:.1f},{:.1f} ", pen ? "L" : "M", px(x[i]), py(yv));
      pen = true;
    }
    svg += fmt::format("<path d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.6\"/>", d, colors[k % 6]);
    if (series.size() > 1)
      svg += fmt::format("<text x=\"{}\" y=\"{}\" class=\"lg\" fill=\"{}\">{}</text>", W - R - 150, T + 14 + 14 * k,
                         colors[k % 6], esc(series[k].name));
  }
  for (const Marker& m : markers) {
    if (!std::isfinite(m.x) || !std::isfinite(m.y)) continue;
    svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4\" class=\"mk\"/><text x=\"{:.1f}\" y=\"{:.1f}\" class=\"lg\">{}</text>",
                       px(m.x), py(m.y), px(m.x) + 6, py(m.y) - 6, esc(m.label));
  }
  svg += "</svg>";
  return svg;
}

// The lab tests of seed 000: the curves of Figures 2, 13, 14 (compression), 16 (Brazilian) and
// 18 (direct tension), with the peak marked, and the cracks by failure mode.
static std::string lab_test_charts(const nlohmann::json& s, const CsvTable& h) {
  auto col = [&](const std::string& name) { return h.values(name); };
  auto at_peak = [&](const std::vector<double>& x, const std::vector<double>& y, double peak, const std::string& label) {
    std::vector<Marker> m;
    for (std::size_t i = 0; i < y.size() && i < x.size(); ++i)
      if (y[i] == peak || (peak != 0 && std::abs(y[i] - peak) <= 1e-8 * std::abs(peak))) {
        m.push_back({x[i], y[i], label});
        break;
      }
    return m;
  };
  const std::string model = s.value("model", std::string());
  std::string html = "<div class=\"charts\">";
  std::vector<double> e;
  if (model == "compression_test") {
    e = col("axial_strain");
    const std::vector<double> sd = col("deviator_stress");
    const double peak = s.value("peak_deviator_stress_Pa", 0.0);
    html += svg_line_chart("Deviator stress (Figures 2, 13)", "axial strain (compression positive)", e, {{"sigma_a - sigma_r", sd}},
                           "deviator stress (Pa)", at_peak(e, sd, peak, fmt::format("peak {:.4g} Pa", peak)));
    html += svg_line_chart("Radial and volumetric strain (Figure 14)", "axial strain", e,
                           {{"radial strain", col("radial_strain")}, {"volumetric strain", col("volumetric_strain")},
                            {"radial (gauges)", col("radial_strain_gauge")}},
                           "strain (compression positive)");
    html += svg_line_chart("Confinement", "axial strain", e, {{"radial stress", col("radial_stress")}, {"mean stress", col("mean_stress")}},
                           "stress (Pa)");
    html += svg_line_chart("Porosity", "axial strain", e, {{"wall-based", col("porosity_wall")}, {"measurement region", col("porosity_measured")}},
                           "porosity");
  } else if (model == "diametral_compression_test") {
    e = col("axial_strain");
    const std::vector<double> d = col("axial_displacement"), f = col("axial_force");
    const double peak = s.value("peak_force_N", 0.0);
    html += svg_line_chart("Axial force (Figure 16)", "axial displacement (m)", d, {{"F_a", f}}, "force (N; 2D: N/m)",
                           at_peak(d, f, peak, fmt::format("F_max {:.4g}: sigma_t {:.4g} Pa", peak, s.value("bts_Pa", 0.0))));
  } else {
    e = col("axial_strain");
    const std::vector<double> sm = col("axial_stress_measured");
    const double peak = s.value("tensile_strength_Pa", 0.0);
    html += svg_line_chart("Axial stress (Figure 18)", "axial strain (tension positive)", e,
                           {{"measurement region", sm}, {"grips", col("axial_stress_grips")}}, "axial stress (Pa)",
                           at_peak(e, sm, peak, fmt::format("tensile strength {:.4g} Pa", peak)));
  }
  html += svg_line_chart("Cracks by failure mode", "axial strain", e, {{"tensile", col("cracks_tensile")}, {"shear", col("cracks_shear")}},
                         "cracks");
  html += svg_line_chart("Equilibrium ratio (quasi-static check)", "axial strain", e, {{"log10 ratio", log10_positive(col("ratio"))}},
                         "log10 ratio");
  html += "</div>";
  return html;
}

std::string render_report(const nlohmann::json& s, const CsvTable& h, const std::string& scenario_text) {
  std::string html = "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">";
  html += fmt::format("<title>grainlab: {}</title>", esc(s.value("scenario", std::string("run"))));
  html += "<style>body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1180px;color:#222}"
          "h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ddd}"
          "table{border-collapse:collapse}td,th{padding:2px 10px;border-bottom:1px solid #eee;text-align:left}"
          ".charts{display:flex;flex-wrap:wrap;gap:12px}.chart{width:560px;max-width:100%;background:#fff;border:1px solid #e5e5e5}"
          ".grid{stroke:#eee}.tk{font-size:10px;fill:#555}.al{font-size:11px;fill:#333}.ct{font-size:12px;font-weight:600}"
          ".lg{font-size:11px}.mk{fill:none;stroke:#000;stroke-width:1.5}pre{background:#f7f7f7;padding:10px;overflow:auto;font-size:12px}"
          "@media print{.chart{width:48%}}</style></head><body>";
  html += fmt::format("<h1>{}</h1><p>{}</p>", esc(s.value("scenario", std::string())), esc(s.value("description", std::string())));
  html += fmt::format("<p>grainlab {} ({}), {}D, units {}, seed {}, {} thread(s). Stopped: {}.</p>",
                      esc(s.value("grainlab_version", std::string())), esc(s.value("git_revision", std::string())),
                      s.value("dimension", 0), esc(s.value("units", std::string())), s.value("seed", 0ull),
                      s.value("threads", 0), esc(s.value("stop_reason", std::string("unknown"))));
  html += "<h2>Summary</h2><table>";
  for (auto it = s.begin(); it != s.end(); ++it) {
    if (it.value().is_object() || it.key() == "description") continue;
    html += fmt::format("<tr><th>{}</th><td>{}</td></tr>", esc(it.key()), esc(it.value().dump()));
  }
  html += "</table>";
  if (s.contains("measurements") && !s["measurements"].empty()) {
    html += "<h2>Measurement regions</h2><table><tr><th>region</th><th>porosity</th><th>coordination number</th><th>grains</th></tr>";
    for (auto it = s["measurements"].begin(); it != s["measurements"].end(); ++it)
      html += fmt::format("<tr><td>{}</td><td>{:.4f}</td><td>{:.3f}</td><td>{}</td></tr>", esc(it.key()),
                          it.value().value("porosity", 0.0), it.value().value("coordination_number", 0.0),
                          it.value().value("grains", 0));
    html += "</table>";
  }
  html += "<h2>History</h2>";
  auto col = [&](const std::string& name) { return h.values(name); };
  const int tc = h.column("time_s") >= 0 ? h.column("time_s") : h.column("time");
  if (tc < 0 || h.rows.size() < 2) {
    html += "<p>The run recorded fewer than two history rows: nothing to plot.</p>";
  } else if (s.value("model", std::string()) == "compression_test" || s.value("model", std::string()) == "diametral_compression_test" ||
             s.value("model", std::string()) == "direct_tension_test") {
    html += lab_test_charts(s, h);
  } else if (h.column("shear_strain") >= 0) {
    // Triaxial test of a periodic specimen (seed 001, Figures 3, 4, 7, 9, 12-14).
    const std::vector<double> e = col("shear_strain");
    html += "<div class=\"charts\">";
    html += svg_line_chart("Shear stress sqrt(J2)", "shear strain", e, {{"sqrt(J2) / B", col("shear_stress")}}, "stress / B");
    html += svg_line_chart("Volumetric strain", "shear strain", e, {{"V/V0 - 1", col("volumetric_strain")}}, "V/V0 - 1");
    html += svg_line_chart("Mean pressure", "shear strain", e, {{"P / B", col("pressure")}}, "P / B");
    html += svg_line_chart("Broken bonds", "shear strain", e,
                           {{"binder-grain", col("broken_fraction_bg")}, {"binder-binder", col("broken_fraction_bb")}},
                           "fraction broken");
    html += svg_line_chart("Plastic binder bonds", "shear strain", e,
                           {{"activated", col("plastic_fraction")}, {"of those, broken", col("plastic_broken_fraction")}},
                           "fraction");
    html += svg_line_chart("Cracks", "shear strain", e, {{"count", col("cracks")}}, "cracks");
    html += svg_line_chart("Crack length", "shear strain", e, {{"mean length / box diagonal", col("crack_length")}}, "length");
    html += svg_line_chart("Lode angle", "shear strain", e, {{"theta", col("lode_angle")}}, "rad");
    html += "</div>";
  } else {
    std::vector<double> t;
    for (const auto& r : h.rows) t.push_back(r[tc]);
    html += "<div class=\"charts\">";
    html += svg_line_chart("Energy", "time (s)", t,
                           {{"kinetic", col("kinetic_energy_J")}, {"rotational", col("rotational_energy_J")},
                            {"strain", col("strain_energy_J")}},
                           "energy (J)");
    html += svg_line_chart("Coordination number", "time (s)", t, {{"global", col("coordination_number")}}, "contacts per grain");
    html += svg_line_chart("Equilibrium ratio", "time (s)", t, {{"log10 ratio", log10_positive(col("equilibrium_ratio"))}},
                           "log10(mean unbalanced / mean contact force)");
    std::vector<Series> por, walls;
    for (const std::string& name : h.header) {
      if (name.size() > 9 && name.rfind("_porosity") == name.size() - 9) por.push_back({name.substr(0, name.size() - 9), col(name)});
      if (name.rfind("wall_", 0) == 0) walls.push_back({name, col(name)});
    }
    if (!por.empty()) html += svg_line_chart("Porosity", "time (s)", t, por, "porosity");
    if (!walls.empty()) html += svg_line_chart("Wall forces", "time (s)", t, walls, "force (N)");
    html += "</div>";
  }
  if (!scenario_text.empty()) html += "<h2>Scenario</h2><pre>" + esc(scenario_text) + "</pre>";
  html += "</body></html>\n";
  return html;
}

void write_report(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string sp = dir + "/summary.json";
  std::ifstream in(sp);
  if (!in) throw InputError(Diagnostic{sp, 0, 0, "", "", "no summary.json here: not a finished grainlab run folder"});
  nlohmann::json s;
  try {
    in >> s;
  } catch (const std::exception& e) {
    throw InputError(Diagnostic{sp, 0, 0, "", "", fmt::format("not valid JSON: {}", e.what())});
  }
  std::string scenario_text;
  if (std::ifstream st(dir + "/scenario.toml"); st) {
    std::stringstream ss;
    ss << st.rdbuf();
    scenario_text = ss.str();
  }
  write_file_atomic(dir + "/report.html", render_report(s, read_csv(dir + "/history.csv"), scenario_text));
}

}  // namespace grainlab
