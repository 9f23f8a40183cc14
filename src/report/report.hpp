#pragma once
// report.html: one self-contained page per run (inline SVG and CSS, no network; a few lines of
// plain JavaScript for hover read-outs) with the scenario, the headline results and the summary
// with units, the curves of the test with its peak, yield and fit ranges marked, and the specimen
// pictures (initial and final state); every chart and picture is also written as
// figures/<id>.svg. A sweep gets sweep_report.html with the aggregated plots. docs/report.md.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace grainlab {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;  // text fields read as NaN
  int column(const std::string& name) const;
  // The column's values (empty when there is no such column).
  std::vector<double> values(const std::string& name) const;
};
CsvTable read_csv(const std::string& path);

// A chart or picture of a report: its element id (the figure file's name) and its <svg>.
struct Figure {
  std::string id, svg;
};

// The page of a run from its summary, history and scenario text; `pictures` is the specimen
// section's HTML (specimen_pictures). The charts are appended to `figures` if not null.
std::string render_report(const nlohmann::json& summary, const CsvTable& history, const std::string& scenario_text,
                          const std::string& pictures = "", std::vector<Figure>* figures = nullptr);

// The specimen section of a run folder: pictures of the first and last snapshot of
// snapshots/series.pvd (or a sentence saying why there are none); the pictures are appended to
// `figures`.
std::string specimen_pictures(const std::string& dir, const nlohmann::json& summary, std::vector<Figure>& figures);

// Reads summary.json, history.csv, scenario.toml and the snapshots from dir and writes
// dir/report.html and dir/figures/*.svg. InputError (exit 2) when dir holds no summary.json.
void write_report(const std::string& dir);

// The page of a sweep (sweep_summary.json in dir): aggregated plots and a table linking to each
// case's report. Writes dir/sweep_report.html and dir/figures/*.svg.
void write_sweep_report(const std::string& dir);
// `dir`: the sweep folder, where the soft-grain compaction groups' averaged curves are read.
std::string render_sweep_report(const nlohmann::json& sweep_summary, std::vector<Figure>* figures = nullptr, const std::string& dir = "");

// The page of a void analysis (`grainlab analyze voids`): its voids.json `s`, the labelled-void
// picture (void_labels_svg) and the PDFs of void size, aspect ratio and orientation (seed 002,
// Figures 6, B3, B4).
std::string render_voids_report(const nlohmann::json& s, const std::string& picture, std::vector<Figure>* figures = nullptr);

// The page of a calibration folder (calibration_summary.json, calibration.csv): the targets
// against what was reached, the calibrated parameters, convergence charts (the objective and each
// target's relative error by evaluation), the sensitivities, and what was not reachable. Writes
// dir/calibration_report.html and dir/figures/*.svg. InputError when dir holds no calibration.
void write_calibration_report(const std::string& dir);
std::string render_calibration_report(const nlohmann::json& summary, const CsvTable& evaluations, std::vector<Figure>* figures = nullptr);

// The opening and the closing of every page (its style, the charts' hover read-out, the
// self-check the browser test reads).
std::string page_open(const std::string& title);
std::string page_close();

// Writes each figure as dir/figures/<id>.svg (a standalone SVG file).
void write_figures(const std::string& dir, const std::vector<Figure>& figures);

}  // namespace grainlab
