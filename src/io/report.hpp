#pragma once
// report.html: one self-contained page per run (inline SVG and CSS, no network, no scripts) with
// the scenario, the summary with units and the history curves.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace grainlab {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  int column(const std::string& name) const;
  // The column's values (empty when there is no such column).
  std::vector<double> values(const std::string& name) const;
};
CsvTable read_csv(const std::string& path);

struct Axis {
  double lo = 0, hi = 1;
  std::vector<double> ticks;
};
// Axis range and "nice" ticks (1, 2, 5 x 10^k) covering the finite values of data. A constant
// series gets a range around its value; no finite data gives [0, 1].
Axis nice_axis(const std::vector<double>& data, int target_ticks = 6);

struct Series {
  std::string name;
  std::vector<double> y;
};
// A labelled point drawn on a chart (a peak, a fit's end); its coordinates extend the axes.
struct Marker {
  double x = 0, y = 0;
  std::string label;
};
std::string svg_line_chart(const std::string& title, const std::string& xlabel, const std::vector<double>& x,
                           const std::vector<Series>& series, const std::string& ylabel, const std::vector<Marker>& markers = {});

std::string render_report(const nlohmann::json& summary, const CsvTable& history, const std::string& scenario_text);
// Reads summary.json, history.csv and scenario.toml from dir and writes dir/report.html.
void write_report(const std::string& dir);

}  // namespace grainlab
