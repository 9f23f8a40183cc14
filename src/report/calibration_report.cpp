// calibration_report.html (report/report.hpp): what a calibration reached, how it got there,
// and what it could not reach.
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "report/plot.hpp"
#include "report/report_parts.hpp"

namespace grainlab {

using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// "2.9 GPa", "0.33", "45.1 degrees"; a property the runs did not give is "not measured".
std::string measured(double v, const std::string& unit) { return std::isfinite(v) ? with_unit(v, unit) : "not measured"; }

}  // namespace

std::string render_calibration_report(const json& s, const CsvTable& ev, std::vector<Figure>* figures) {
  const std::string name = s.value("calibration", std::string());
  std::string html = page_open("grainlab calibration: " + name);
  const bool met = s.value("met", false);
  html += fmt::format("<h1>Calibration {}</h1><p class=\"meta\">{} ({} realization(s) an evaluation, first seed {}); {} evaluations "
                      "in {:.0f} s, the best is evaluation {}; the search: physics-led rescaling{}; it stopped: {}.</p>",
                      esc(name), esc(s.value("file", std::string())), static_cast<int>(number(s, "realizations", 0)),
                      static_cast<long long>(number(s, "seed", 0)), static_cast<int>(number(s, "evaluations", 0)),
                      number(s, "wall_time_s", 0.0), static_cast<int>(number(s, "best_evaluation", 0)),
                      s.value("algorithm", std::string()).empty() ? "" : ", then NLopt " + esc(s.value("algorithm", std::string())),
                      esc(s.value("stop_reason", std::string())));
  // What was reached.
  html += "<h2>Targets</h2><table><tr><th>property</th><th>target</th><th>reached (mean +- SD)</th><th>standard error</th>"
          "<th>error</th><th>tolerance</th><th>met</th></tr>";
  std::vector<std::string> short_of, noisy;
  const double realizations = std::max(1.0, number(s, "realizations", 1.0));
  for (const json& t : s.value("targets", json::array())) {
    const std::string unit = t.value("unit", std::string());
    const double err = number(t, "relative_error", kNaN);
    const bool ok = t.value("met", false);
    const double se = number(t, "sd", kNaN) / std::sqrt(realizations) / std::abs(number(t, "target", kNaN));
    if (se > 0.5 * number(t, "tolerance", 0.0)) noisy.push_back(t.value("property", std::string()));
    html += fmt::format("<tr><th>{}</th><td class=\"v\">{}</td><td class=\"v\">{} +- {}</td><td class=\"v\">{:.1f}%</td>"
                        "<td class=\"v\">{:+.1f}%</td><td class=\"v\">{:.0f}%</td><td>{}</td></tr>",
                        esc(t.value("property", std::string())), measured(number(t, "target", kNaN), unit),
                        measured(number(t, "mean", kNaN), unit), measured(number(t, "sd", kNaN), unit), 100 * se, 100 * err,
                        100 * number(t, "tolerance", 0.0), ok ? "yes" : "<b>no</b>");
    if (!ok)
      short_of.push_back(fmt::format("{} falls short by {:.1f}% beyond its {:.0f}% tolerance ({} against {})",
                                     t.value("property", std::string()), 100 * number(t, "shortfall", 0.0), 100 * number(t, "tolerance", 0.0),
                                     measured(number(t, "mean", kNaN), unit), measured(number(t, "target", kNaN), unit)));
  }
  html += "</table>";
  if (!noisy.empty()) {
    std::string list;
    for (const std::string& p : noisy) list += (list.empty() ? "" : ", ") + p;
    html += "<p class=\"note\">The realizations of " + esc(list) +
            " scatter so much that the mean's standard error (SD / sqrt(realizations)) exceeds half its tolerance: more realizations "
            "or a larger specimen resolve it (docs/calibration.md, Resolution).</p>";
  }
  if (!met) {
    html += "<h2>Not reached</h2><p>The closest point found is evaluation " + std::to_string(static_cast<int>(number(s, "best_evaluation", 0))) +
            ": ";
    for (std::size_t k = 0; k < short_of.size(); ++k) html += (k ? "; " : "") + esc(short_of[k]);
    html += ".";
    std::string bounds;
    for (const json& p : s.value("parameters", json::array()))
      if (p.value("at_bound", false)) bounds += (bounds.empty() ? "" : ", ") + p.value("key", std::string());
    if (!bounds.empty())
      html += " At a bound of its range: " + esc(bounds) + " (the box of calibration.parameter leaves the combination of targets "
              "outside it).";
    for (const json& t : s.value("targets", json::array())) {
      if (t.value("met", false)) continue;
      double largest = 0;
      for (auto it = t["sensitivities"].begin(); it != t["sensitivities"].end(); ++it) largest = std::max(largest, std::abs(it->get<double>()));
      if (!t["sensitivities"].empty() && largest < 0.05)
        html += fmt::format(" {} hardly moves with any parameter (largest |d ln / d ln| {:.2g}): this material type does not reach it.",
                            esc(t.value("property", std::string())), largest);
    }
    html += "</p>";
  }
  html += "<h2>Calibrated parameters</h2><p>Written as <code>" + esc(s.value("calibrated_file", std::string())) +
          "</code>, a material file to use as it is (<code>specimen.genesis</code> of any lab test).</p>"
          "<table><tr><th>key</th><th>start</th><th>calibrated</th><th>range</th><th>role</th></tr>";
  for (const json& p : s.value("parameters", json::array()))
    html += fmt::format("<tr><th>{}</th><td class=\"v\">{:.5g}</td><td class=\"v\">{:.5g}{}</td><td class=\"v\">[{:.4g}, {:.4g}]</td>"
                        "<td>{}</td></tr>",
                        esc(p.value("key", std::string())), number(p, "start", kNaN), number(p, "value", kNaN), p.value("at_bound", false) ? " (bound)" : "",
                        number(p, "lo", kNaN), number(p, "hi", kNaN), esc(p.value("role", std::string())));
  html += "</table>";
  // Sensitivities: elasticities by least squares over the evaluations.
  html += "<h2>Sensitivities</h2><p>d ln(property) / d ln(parameter), a least-squares plane through every successful evaluation "
          "(a linear-scaled parameter: per unit times its calibrated value); blank where the evaluations do not determine it.</p>"
          "<table><tr><th></th>";
  for (const json& p : s.value("parameters", json::array())) html += "<th>" + esc(p.value("key", std::string())) + "</th>";
  html += "</tr>";
  for (const json& t : s.value("targets", json::array())) {
    html += "<tr><th>" + esc(t.value("property", std::string())) + "</th>";
    for (const json& p : s.value("parameters", json::array())) {
      const std::string k = p.value("key", std::string());
      html += t["sensitivities"].contains(k) ? fmt::format("<td class=\"v\">{:+.3f}</td>", t["sensitivities"][k].get<double>()) : "<td></td>";
    }
    html += "</tr>";
  }
  html += "</table>";
  // Convergence.
  html += "<h2>Convergence</h2><div class=\"charts\">";
  const std::vector<double> x = ev.values("evaluation");
  auto add = [&](const std::string& id, const std::string& svg) {
    html += "<figure class=\"fig\">" + svg + "</figure>";
    if (figures) figures->push_back({id, svg});
  };
  std::vector<double> lf;
  for (double f : ev.values("objective")) lf.push_back(f > 0 ? std::log10(f) : std::nan(""));
  if (any_finite(lf))
    add("calibration_objective", svg_line_chart("Objective by evaluation", "evaluation", x, {{"log10 objective", lf, ""}},
                                                "log10 sum w (error / tolerance)^2", {}, "calibration_objective"));
  std::vector<Series> errs;
  for (const json& t : s.value("targets", json::array())) {
    const std::string p = t.value("property", std::string());
    const std::vector<double> m = ev.values(p + "_mean"), g = ev.values(p + "_target");
    std::vector<double> e;
    for (std::size_t k = 0; k < m.size() && k < g.size(); ++k) e.push_back(100.0 * (m[k] - g[k]) / std::abs(g[k]));
    errs.push_back({p, e, ""});
  }
  if (!errs.empty())
    add("calibration_errors", svg_line_chart("Each target's error by evaluation", "evaluation", x, errs, "error (%)", {}, "calibration_errors"));
  std::vector<Series> ps;
  for (const json& p : s.value("parameters", json::array())) {
    const std::string k = p.value("key", std::string());
    const double best = number(p, "value", kNaN);
    std::vector<double> r;
    for (double v : ev.values(k)) r.push_back(best != 0 && v / best > 0 ? std::log10(v / best) : std::nan(""));
    ps.push_back({k, r, ""});
  }
  if (!ps.empty())
    add("calibration_parameters", svg_line_chart("Parameters by evaluation", "evaluation", x, ps, "log10 (value / calibrated)", {},
                                                 "calibration_parameters"));
  html += "</div>";
  html += "<h2>Every evaluation</h2><p><code>calibration.csv</code> holds each evaluation's parameters and each target's mean and SD "
          "over the realizations; <code>evaluations/e&lt;k&gt;/</code> its runs.</p>";
  return html + page_close();
}

void write_calibration_report(const std::string& dir) {
  const json s = read_json(dir + "/calibration_summary.json", "not a grainlab calibration folder (no calibration_summary.json)");
  const CsvTable ev = read_csv(dir + "/calibration.csv");
  std::vector<Figure> figures;
  const std::string html = render_calibration_report(s, ev, &figures);
  write_figures(dir, figures);
  write_file_atomic(dir + "/calibration_report.html", html);
}

}  // namespace grainlab
