#pragma once
// What the report pages (report.cpp, sweep_report.cpp, calibration_report.cpp) share beyond
// report.hpp: reading numbers of a summary, formatting values with their units, and collecting a
// page's charts.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "report/report.hpp"

namespace grainlab {

// A number of the summary, or `otherwise` when the key is absent or not a number.
inline double number(const nlohmann::json& s, const char* key, double otherwise = 0.0) {
  const auto it = s.find(key);
  return it != s.end() && it->is_number() ? it->get<double>() : otherwise;
}

// "3.02 MPa": a value with an SI prefix for the units that take one ("not finite" otherwise).
std::string with_unit(double v, const std::string& unit);

// A JSON file, or an InputError naming it (`what`: what the folder lacks without it).
nlohmann::json read_json(const std::string& path, const char* what);

// Collects a page's charts: each goes into the HTML and into the figure list.
struct Charts {
  std::vector<Figure>* figures;
  std::string html;
  void add(const std::string& id, const std::string& svg) {
    html += "<figure class=\"fig\">" + svg + "</figure>";
    if (figures) figures->push_back({id, svg});
  }
};

}  // namespace grainlab
