#pragma once
// Charts for report.html and figures/*.svg: self-contained SVG (each chart carries its own
// style, so a figure file opens alone), axes with "nice" ticks for any finite data, line charts
// with labelled markers and density histograms. docs/report.md.
#include <string>
#include <vector>

namespace grainlab {

// Text for HTML and SVG (<, >, &, ").
std::string esc(const std::string& s);

struct Axis {
  double lo = 0, hi = 1;
  double step = 0.2;
  std::vector<double> ticks;
  // Tick labels: as many significant digits as tell neighbouring ticks apart.
  std::vector<std::string> labels;
};
// Axis range and ticks (1, 2, 5 x 10^k) covering the finite values of data: a constant series
// gets a range around its value, no finite data gives [0, 1], and a range that spans all of the
// doubles is clamped to +-1e307 (so that its length is a finite number). At most 2 target + 3
// ticks.
Axis nice_axis(const std::vector<double>& data, int target_ticks = 6);
// "1500", "0.25", "2.5e+06", ... for a tick at v on an axis whose ticks are `step` apart: fixed
// notation with the step's decimals for magnitudes in [1e-4, 1e6), else scientific with the
// digits that tell neighbouring ticks apart.
std::string tick_label(double v, double step);

struct Series {
  std::string name;
  std::vector<double> y;
  std::string color = {};  // empty: the category colour of its place
};
// A labelled point drawn on a chart (a peak, a yield point, a threshold); its coordinates extend
// the axes.
struct Marker {
  double x = 0, y = 0;
  std::string label;
};

// Geometry of every chart (px): width, height and the margins around the plot area.
struct ChartFrame {
  static constexpr double W = 560, H = 320, L = 78, R = 16, T = 28, B = 46;
};

// A line chart of one or more series against x (non-finite points leave a gap); `id` becomes the
// svg element's id (figures/<id>.svg). Series with no finite point are left out of the legend.
std::string svg_line_chart(const std::string& title, const std::string& xlabel, const std::vector<double>& x,
                           const std::vector<Series>& series, const std::string& ylabel, const std::vector<Marker>& markers = {},
                           const std::string& id = "");

// A probability density as bars: `density` over equal bins of [lo, hi].
std::string svg_histogram(const std::string& title, const std::string& xlabel, double lo, double hi,
                          const std::vector<double>& density, const std::string& ylabel, const std::string& id = "");

// Whether any value is finite (a chart with none is not drawn).
bool any_finite(const std::vector<double>& v);

// The style every chart and picture carries inside its <svg>.
const char* svg_style();

// Colours: a category colour (tab10), and a sequential map of t in [0, 1] (viridis, as #rrggbb).
const char* category_color(std::size_t k);
std::string sequential_color(double t);
void sequential_rgb(double t, unsigned char rgb[3]);

}  // namespace grainlab
