// The report page of a sweep (sweep_report.html): its cases, the strength envelope and the
// soft-grain compaction groups (docs/lab/sweep.md).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>

#include "io/atomic_file.hpp"
#include "report/plot.hpp"
#include "report/report_parts.hpp"

namespace grainlab {

using nlohmann::json;

namespace {

// A sweep parameter's value as a number (NaN for a string such as "TXC").
double number_of(const json& v) {
  const std::string t = v.is_string() ? v.get<std::string>() : v.dump();
  char* end = nullptr;
  const double x = std::strtod(t.c_str(), &end);
  return end && end != t.c_str() && *end == '\0' ? x : std::numeric_limits<double>::quiet_NaN();
}

std::string unquote(std::string v) {
  if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
  return v;
}

bool is_realisation_key(const std::string& k) {
  return k.ends_with("seed") || k.find("realisation") != std::string::npos || k.find("realization") != std::string::npos;
}

}  // namespace

// The soft-grain compaction groups of a sweep: mean +- SD over the realisations (Tables 3, B1,
// B2) and the PCHIP-averaged curves (Figure 4 and 5 with their one-SD bands).
std::string compaction_groups_html(const json& groups, const std::string& dir, std::vector<Figure>* figures) {
  std::string html = "<h2>Compaction: statistics over the realisations</h2><table><tr><th>group</th><th>realisations</th>";
  const std::vector<std::pair<std::string, std::string>> cols = {{"psi0", ""}, {"psi_th", ""}, {"void_peak_ratio", ""}, {"alpha", "eq13"},
                                                                 {"n", "eq13"}, {"delta_th", ""}, {"S0", "eq14"}, {"beta0", "eq14"},
                                                                 {"S1", "eq14"}, {"beta1", "eq14"}};
  for (const auto& [k, g] : cols) html += "<th>" + esc(k) + "</th>";
  html += "</tr>";
  Charts ch{figures, "<div class=\"charts\">"};
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const json& g = groups[i];
    std::string name;
    const json params = g.value("parameters", json::object());
    for (auto it = params.begin(); it != params.end(); ++it)
      name += (name.empty() ? "" : ", ") + it.key().substr(it.key().rfind('.') + 1) + " " + unquote(it.value().get<std::string>());
    if (name.empty()) name = "all";
    html += fmt::format("<tr><td>{}</td><td class=\"v\">{}</td>", esc(name), g.value("realisations", 0));
    for (const auto& [k, sub] : cols) {
      const json v = sub.empty() ? g.value(k, json::object()) : g.value(sub, json::object()).value(k, json::object());
      html += v.contains("mean") ? fmt::format("<td class=\"v\">{:.4g} &plusmn; {:.2g}</td>", number(v, "mean", NAN), number(v, "sd", NAN))
                                 : std::string("<td></td>");
    }
    html += "</tr>";
    if (dir.empty() || !g.contains("curves")) continue;
    CsvTable t;
    try {
      t = read_csv(dir + "/" + g["curves"].get<std::string>());
    } catch (const std::exception&) {
      continue;
    }
    auto band = [&](const std::string& col, const std::string& label) {
      const auto m = t.values(col + "_mean"), sd = t.values(col + "_sd");
      std::vector<double> lo, hi;
      for (std::size_t k = 0; k < m.size() && k < sd.size(); ++k) {
        lo.push_back(m[k] - sd[k]);
        hi.push_back(m[k] + sd[k]);
      }
      return std::vector<Series>{{label + " (mean)", m}, {"- 1 SD", lo}, {"+ 1 SD", hi}};
    };
    const std::string id = fmt::format("compaction_group{}_voids", i), id2 = fmt::format("compaction_group{}_stress", i);
    ch.add(id, svg_line_chart(fmt::format("N_v / N_v^0 against psi, {} (Figure 4)", name), "packing fraction psi (mean)", t.values("psi_mean"),
                              band("N_v_ratio", "N_v / N_v^0"), "N_v / N_v^0", {}, id));
    ch.add(id2, svg_line_chart(fmt::format("|sigma_bar| against Delta_bar, {} (Figure 5b)", name), "normalised displacement Delta_bar",
                               t.values("delta_bar"), band("sigma_bar", "|sigma_bar|"), "|sigma_bar|", {}, id2));
  }
  html += "</table>";
  if (ch.html != "<div class=\"charts\">") html += ch.html + "</div>";
  return html;
}

std::string render_sweep_report(const json& sw, std::vector<Figure>* figures, const std::string& dir) {
  std::string html = page_open("grainlab sweep: " + sw.value("sweep", std::string()));
  html += fmt::format("<h1>Sweep {}</h1><p class=\"meta\">base scenario {}; {} cases ({} run now, {} finished before).</p>",
                      esc(sw.value("sweep", std::string())), esc(sw.value("scenario", std::string())),
                      sw.contains("cases") ? sw["cases"].size() : 0, sw.value("ran", 0), sw.value("skipped_finished", 0));
  const json cases = sw.value("cases", json::array());
  // The parameters, the abscissa (a pressure if one is swept, else the first numeric parameter
  // with several values) and the realisation parameter (averaged over).
  std::vector<std::string> keys;
  for (const auto& c : cases) {
    const json params = c.value("parameters", json::object());
    for (auto it = params.begin(); it != params.end(); ++it)
      if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) keys.push_back(it.key());
  }
  auto distinct_numbers = [&](const std::string& k) {
    std::vector<double> v;
    for (const auto& c : cases) {
      const double x = c["parameters"].contains(k) ? number_of(c["parameters"][k]) : NAN;
      if (!std::isfinite(x)) return std::size_t{0};
      if (std::find(v.begin(), v.end(), x) == v.end()) v.push_back(x);
    }
    return v.size();
  };
  std::string xkey, rkey;
  for (const std::string& k : keys)
    if (is_realisation_key(k)) rkey = k;
  for (const std::string& k : keys)
    if (k != rkey && (k.find("pressure") != std::string::npos || k.ends_with("ct_Pc")) && distinct_numbers(k) > 1) xkey = k;
  if (xkey.empty())
    for (const std::string& k : keys)
      if (k != rkey && distinct_numbers(k) > 1) {
        xkey = k;
        break;
      }
  const std::string model = cases.empty() ? std::string() : cases[0].value("model", std::string());
  std::vector<std::pair<std::string, std::string>> quantities;
  if (model == "spring_network") quantities = {{"yield_shear_stress", "yield shear stress sqrt(J2)"}, {"peak_shear_stress", "peak shear stress sqrt(J2)"}};
  else if (model == "compression_test") quantities = {{"peak_deviator_stress_Pa", "peak deviator stress (Pa)"}, {"young_modulus_Pa", "Young's modulus (Pa)"}};
  else if (model == "diametral_compression_test") quantities = {{"bts_Pa", "Brazilian tensile strength (Pa)"}};
  else if (model == "direct_tension_test") quantities = {{"tensile_strength_Pa", "direct tensile strength (Pa)"}};
  else if (model == "soft_grain_compaction") quantities = {{"psi_th", "threshold packing fraction psi_th"}, {"void_peak_ratio", "peak N_v / N_v^0"}};
  Charts ch{figures, "<div class=\"charts\">"};
  if (!xkey.empty()) {
    // Groups: equal values of every parameter but the abscissa and the realisation.
    auto group_of = [&](const json& c) {
      std::string g;
      for (const std::string& k : keys)
        if (k != xkey && k != rkey && c["parameters"].contains(k)) g += (g.empty() ? "" : ", ") + k.substr(k.rfind('.') + 1) + " " + unquote(c["parameters"][k].get<std::string>());
      return g.empty() ? std::string("all") : g;
    };
    for (const auto& [qkey, qlabel] : quantities) {
      std::map<std::string, std::map<double, std::vector<double>>> data;
      for (const auto& c : cases)
        if (c.contains(qkey) && c[qkey].is_number()) data[group_of(c)][number_of(c["parameters"][xkey])].push_back(c[qkey].get<double>());
      if (data.empty()) continue;
      std::vector<double> xs;
      for (const auto& [g, by_x] : data)
        for (const auto& [x, v] : by_x)
          if (std::find(xs.begin(), xs.end(), x) == xs.end()) xs.push_back(x);
      std::sort(xs.begin(), xs.end());
      std::vector<Series> series;
      bool spread = false;
      for (const auto& [g, by_x] : data) {
        Series mean{g + (rkey.empty() ? "" : " (mean)"), {}}, lo{g + " - 1 sd", {}}, hi{g + " + 1 sd", {}};
        for (double x : xs) {
          auto it = by_x.find(x);
          if (it == by_x.end()) {
            for (Series* q : {&mean, &lo, &hi}) q->y.push_back(NAN);
            continue;
          }
          double m = 0, v = 0;
          for (double y : it->second) m += y;
          m /= it->second.size();
          for (double y : it->second) v += (y - m) * (y - m);
          const double sd = it->second.size() > 1 ? std::sqrt(v / (it->second.size() - 1)) : 0.0;
          spread = spread || it->second.size() > 1;
          mean.y.push_back(m);
          lo.y.push_back(m - sd);
          hi.y.push_back(m + sd);
        }
        series.push_back(mean);
        if (!rkey.empty()) {
          series.push_back(lo);
          series.push_back(hi);
        }
      }
      if (!spread && !rkey.empty()) {  // one realisation each: no spread to draw
        std::vector<Series> means;
        for (std::size_t k = 0; k < series.size(); k += 3) means.push_back(series[k]);
        series = means;
      }
      const std::string id = "sweep_" + qkey;
      ch.add(id, svg_line_chart(qlabel + " against " + xkey, xkey, xs, series, qlabel, {}, id));
    }
    // TXE / TXC ratios (Figure 16) against the abscissa.
    if (sw.contains("ratios") && !sw["ratios"].empty()) {
      std::vector<double> xs, ry, rp;
      for (const auto& r : sw["ratios"]) {
        const std::string g = r.value("parameters", std::string());
        const std::size_t p = g.find(xkey + "=");
        if (p == std::string::npos) continue;
        xs.push_back(std::strtod(g.c_str() + p + xkey.size() + 1, nullptr));
        ry.push_back(number(r, "yield_shear_stress_TXE_over_TXC", NAN));
        rp.push_back(number(r, "peak_shear_stress_TXE_over_TXC", NAN));
      }
      if (!xs.empty())
        ch.add("sweep_txe_txc", svg_line_chart("TXE / TXC strength ratio (Figure 16)", xkey, xs, {{"yield", ry}, {"peak", rp}}, "TXE / TXC", {},
                                               "sweep_txe_txc"));
    }
  }
  // Strength envelopes: peak sigma_1 against sigma_3 with the Mohr-Coulomb line.
  if (sw.contains("strength_envelopes"))
    for (std::size_t k = 0; k < sw["strength_envelopes"].size(); ++k) {
      const json& e = sw["strength_envelopes"][k];
      std::vector<double> s3, s1, line;
      for (const auto& t : e.value("sigma3_sigma1_Pa", json::array()))
        if (t.is_array() && t.size() == 2 && t[0].is_number() && t[1].is_number()) {
          s3.push_back(t[0].get<double>());
          s1.push_back(t[1].get<double>());
        }
      const json mc = e.value("mohr_coulomb", json::object());
      for (double x : s3) line.push_back(number(mc, "ucs_Pa", NAN) + number(mc, "slope_k", NAN) * x);
      std::vector<Marker> pts;
      for (std::size_t i = 0; i < s3.size(); ++i) pts.push_back({s3[i], s1[i], ""});
      const std::string id = fmt::format("sweep_envelope_{}", k);
      ch.add(id, svg_line_chart(fmt::format("Strength envelope: c = {}, phi = {:.3g} deg", with_unit(number(mc, "cohesion_Pa", NAN), "Pa"),
                                            number(mc, "friction_angle_deg", NAN)),
                                "sigma_3 (Pa)", s3, {{"Mohr-Coulomb fit", line}}, "peak sigma_1 (Pa)", pts, id));
    }
  html += "<h2>Aggregated results</h2>";
  html += ch.html == "<div class=\"charts\">" ? std::string("<p>No swept numeric parameter to plot against.</p>") : ch.html + "</div>";
  if (sw.contains("compaction_groups") && sw["compaction_groups"].is_array()) html += compaction_groups_html(sw["compaction_groups"], dir, figures);
  html += "<h2>Cases</h2><table><tr><th>case</th>";
  for (const std::string& k : keys) html += "<th>" + esc(k) + "</th>";
  for (const auto& [qkey, qlabel] : quantities) html += "<th>" + esc(qkey) + "</th>";
  html += "</tr>";
  for (const auto& c : cases) {
    const std::string folder = c.value("folder", c.value("case", std::string()));
    html += fmt::format("<tr><td><a href=\"{}/report.html\">{}</a></td>", esc(folder), esc(c.value("case", std::string())));
    for (const std::string& k : keys)
      html += "<td>" + esc(c["parameters"].contains(k) ? unquote(c["parameters"][k].get<std::string>()) : std::string()) + "</td>";
    for (const auto& [qkey, qlabel] : quantities)
      html += "<td class=\"v\">" + (c.contains(qkey) && c[qkey].is_number() ? fmt::format("{:.4g}", c[qkey].get<double>()) : std::string()) + "</td>";
    html += "</tr>";
  }
  html += "</table>";
  html += page_close();
  return html;
}

void write_sweep_report(const std::string& dir) {
  const json sw = read_json(dir + "/sweep_summary.json", "not a grainlab sweep folder (no sweep_summary.json)");
  std::vector<Figure> figures;
  const std::string html = render_sweep_report(sw, &figures, dir);
  write_figures(dir, figures);
  write_file_atomic(dir + "/sweep_report.html", html);
}

}  // namespace grainlab
