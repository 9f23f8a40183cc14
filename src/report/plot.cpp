#include "report/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace grainlab {

std::string esc(const std::string& s) {
  std::string o;
  o.reserve(s.size());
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

bool any_finite(const std::vector<double>& v) {
  return std::any_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

std::string tick_label(double v, double step) {
  if (v == 0) return "0";
  const double mag_v = std::floor(std::log10(std::abs(v))), mag_s = std::floor(std::log10(std::abs(step)));
  const double big = std::max(std::abs(v), std::abs(step));
  if (big >= 1e-4 && big < 1e6 && mag_s >= -10) {
    // The step's decimals (a nice step is 1, 2 or 5 x 10^k: -k decimals, or one more for 2.5).
    int decimals = std::max(0, -static_cast<int>(mag_s));
    const double lead = step / std::pow(10.0, mag_s);
    if (std::abs(lead - std::round(lead)) > 1e-6) ++decimals;
    return fmt::format("{:.{}f}", v, std::min(decimals, 17));
  }
  // Significant digits down to the step's leading digit, at least 2.
  const int digits = std::clamp(static_cast<int>(mag_v - mag_s) + 1, 2, 17);
  return fmt::format("{:.{}g}", v, digits);
}

Axis nice_axis(const std::vector<double>& data, int target) {
  constexpr double kClamp = 1e307;
  target = std::clamp(target, 2, 50);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : data)
    if (std::isfinite(v)) lo = std::min(lo, std::clamp(v, -kClamp, kClamp)), hi = std::max(hi, std::clamp(v, -kClamp, kClamp));
  if (!std::isfinite(lo)) {
    lo = 0;
    hi = 1;
  }
  // A (nearly) constant series: a range around its value (10% of it, or +-1 about zero).
  if (hi - lo <= 1e-12 * std::max(std::abs(lo), std::abs(hi)) || hi - lo < std::numeric_limits<double>::min()) {
    const double pad = std::abs(lo) < std::numeric_limits<double>::min() * 1e10 ? 1.0 : 0.1 * std::abs(lo);
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / (target - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  const double step = (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
  Axis a;
  a.step = step;
  double k0 = std::floor(lo / step), k1 = std::ceil(hi / step);
  if (k0 * step > lo) k0 -= 1;  // k step may round past the data (1000000.1 / 0.05 * 0.05)
  if (k1 * step < hi) k1 += 1;
  a.lo = k0 * step;
  a.hi = k1 * step;
  if (!std::isfinite(a.hi)) a.hi = std::numeric_limits<double>::max();
  if (!std::isfinite(a.lo)) a.lo = -std::numeric_limits<double>::max();
  for (double k = k0; k <= k1 + 0.5 && a.ticks.size() < static_cast<std::size_t>(2 * target + 3); k += 1) {
    const double v = k * step;
    if (!std::isfinite(v)) continue;
    a.ticks.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);
    a.labels.push_back(tick_label(a.ticks.back(), step));
  }
  return a;
}

const char* svg_style() {
  return "<style>.grid{stroke:#eee}.tk{font:10px sans-serif;fill:#555}.al{font:11px sans-serif;fill:#333}"
         ".ct{font:600 12px sans-serif}.lg{font:11px sans-serif}.mk{fill:none;stroke:#000;stroke-width:1.5}"
         ".frame{fill:#fff;stroke:#ccc}</style>";
}

const char* category_color(std::size_t k) {
  static const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e",
                                 "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  return colors[k % 10];
}

void sequential_rgb(double t, unsigned char rgb[3]) {
  // Viridis at 9 stops, linearly interpolated.
  static const unsigned char stops[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},  {44, 113, 142}, {33, 144, 141},
                                            {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  if (!std::isfinite(t)) t = 0;
  t = std::clamp(t, 0.0, 1.0) * 8.0;
  const int k = std::min(7, static_cast<int>(t));
  const double f = t - k;
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<unsigned char>(std::lround(stops[k][c] + f * (stops[k + 1][c] - stops[k][c])));
}

std::string sequential_color(double t) {
  unsigned char c[3];
  sequential_rgb(t, c);
  return fmt::format("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
}

namespace {

struct Plot {
  Axis ax, ay;
  double px(double v) const {
    using F = ChartFrame;
    return F::L + (v / 2 - ax.lo / 2) / (ax.hi / 2 - ax.lo / 2) * (F::W - F::L - F::R);
  }
  double py(double v) const {
    using F = ChartFrame;
    return F::H - F::B - (v / 2 - ay.lo / 2) / (ay.hi / 2 - ay.lo / 2) * (F::H - F::T - F::B);
  }
};

std::string open_chart(const std::string& title, const std::string& xlabel, const std::string& ylabel, const Plot& p,
                       const std::string& id) {
  using F = ChartFrame;
  // data-ax, data-ay: the axis ranges, for the page's hover read-out.
  std::string svg = fmt::format(
      "<svg class=\"chart\"{} viewBox=\"0 0 {} {}\" width=\"{}\" height=\"{}\" data-ax=\"{:.17g} {:.17g}\" data-ay=\"{:.17g} {:.17g}\" "
      "xmlns=\"http://www.w3.org/2000/svg\" role=\"img\">",
      id.empty() ? "" : " id=\"" + esc(id) + "\"", F::W, F::H, F::W, F::H, p.ax.lo, p.ax.hi, p.ay.lo, p.ay.hi);
  svg += svg_style();
  svg += fmt::format("<title>{}</title><rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#fff\"/>", esc(title), F::W, F::H);
  svg += fmt::format("<text x=\"{}\" y=\"18\" class=\"ct\">{}</text>", F::L, esc(title));
  for (std::size_t k = 0; k < p.ax.ticks.size(); ++k)  // the last label ends at its tick, inside the chart
    svg += fmt::format("<line x1=\"{0:.1f}\" x2=\"{0:.1f}\" y1=\"{1}\" y2=\"{2}\" class=\"grid\"/><text x=\"{0:.1f}\" y=\"{3}\" class=\"tk\" text-anchor=\"{5}\">{4}</text>",
                       p.px(p.ax.ticks[k]), F::T, F::H - F::B, F::H - F::B + 16, esc(p.ax.labels[k]),
                       k + 1 == p.ax.ticks.size() && k > 0 ? "end" : "middle");
  for (std::size_t k = 0; k < p.ay.ticks.size(); ++k)
    svg += fmt::format("<line x1=\"{0}\" x2=\"{1}\" y1=\"{2:.1f}\" y2=\"{2:.1f}\" class=\"grid\"/><text x=\"{3}\" y=\"{4:.1f}\" class=\"tk\" text-anchor=\"end\">{5}</text>",
                       F::L, F::W - F::R, p.py(p.ay.ticks[k]), F::L - 6, p.py(p.ay.ticks[k]) + 4, esc(p.ay.labels[k]));
  svg += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#bbb\"/>", F::L, F::T, F::W - F::L - F::R,
                     F::H - F::T - F::B);
  svg += fmt::format("<text x=\"{}\" y=\"{}\" class=\"al\" text-anchor=\"middle\">{}</text>", (F::L + F::W - F::R) / 2, F::H - 8, esc(xlabel));
  svg += fmt::format("<text x=\"14\" y=\"{0}\" class=\"al\" text-anchor=\"middle\" transform=\"rotate(-90 14 {0})\">{1}</text>",
                     (F::T + F::H - F::B) / 2, esc(ylabel));
  return svg;
}

}  // namespace

std::string svg_line_chart(const std::string& title, const std::string& xlabel, const std::vector<double>& x,
                           const std::vector<Series>& series, const std::string& ylabel, const std::vector<Marker>& markers,
                           const std::string& id) {
  using F = ChartFrame;
  std::vector<double> xs, ys;
  for (const auto& s : series)
    for (std::size_t i = 0; i < x.size() && i < s.y.size(); ++i)
      if (std::isfinite(x[i]) && std::isfinite(s.y[i])) {
        xs.push_back(x[i]);
        ys.push_back(s.y[i]);
      }
  for (const Marker& m : markers) {
    xs.push_back(m.x);
    ys.push_back(m.y);
  }
  Plot p{nice_axis(xs), nice_axis(ys)};
  std::string svg = open_chart(title, xlabel, ylabel, p, id);
  int legend = 0;
  for (std::size_t k = 0; k < series.size(); ++k) {
    std::string d;
    bool pen = false;
    std::size_t points = 0;
    for (std::size_t i = 0; i < x.size() && i < series[k].y.size(); ++i) {
      const double yv = series[k].y[i];
      if (!std::isfinite(yv) || !std::isfinite(x[i])) {
        pen = false;
        continue;
      }
      d += fmt::format("{}{:.1f},{:.1f} ", pen ? "L" : "M", p.px(x[i]), p.py(yv));
      pen = true;
      ++points;
    }
    if (points == 0) continue;
    if (points == 1) d += "l0.01,0 ";  // a single point still shows (as a round cap)
    const std::string color = series[k].color.empty() ? category_color(k) : series[k].color;
    svg += fmt::format("<path class=\"series\" d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.6\" stroke-linecap=\"round\"><title>{}</title></path>",
                       d, color, esc(series[k].name));
    if (series.size() > 1)
      svg += fmt::format("<text x=\"{}\" y=\"{}\" class=\"lg\" fill=\"{}\">{}</text>", F::W - F::R - 160, F::T + 14 + 14 * legend++,
                         color, esc(series[k].name));
  }
  std::vector<std::pair<double, double>> placed;  // markers drawn so far (px)
  for (const Marker& m : markers) {
    if (!std::isfinite(m.x) || !std::isfinite(m.y)) continue;
    const double cx = p.px(m.x), cy0 = p.py(m.y);
    // Labels of markers at (nearly) the same place stack downwards instead of overprinting.
    int near = 0;
    for (const auto& [x0, y0] : placed) near += std::abs(x0 - cx) < 40 && std::abs(y0 - cy0) < 12;
    placed.emplace_back(cx, cy0);
    const double cy = cy0 + 14.0 * near;
    // The label goes left of the point when the point is in the right third of the plot, and
    // below it when the point is near the top.
    const bool left = cx > F::L + 0.66 * (F::W - F::L - F::R), below = cy < F::T + 18;
    svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4\" class=\"mk\"><title>{}</title></circle><text x=\"{:.1f}\" y=\"{:.1f}\" class=\"lg\"{}>{}</text>",
                       cx, cy0, esc(m.label), left ? cx - 6 : cx + 6, below ? cy + 16 : cy - 6, left ? " text-anchor=\"end\"" : "", esc(m.label));
  }
  svg += "</svg>";
  return svg;
}

std::string svg_histogram(const std::string& title, const std::string& xlabel, double lo, double hi,
                          const std::vector<double>& density, const std::string& ylabel, const std::string& id) {
  std::vector<double> ys = density;
  ys.push_back(0.0);
  Plot p{nice_axis({lo, hi}), nice_axis(ys)};
  std::string svg = open_chart(title, xlabel, ylabel, p, id);
  const std::size_t n = density.size();
  std::string d;
  for (std::size_t b = 0; b < n; ++b) {
    const double y = std::isfinite(density[b]) ? density[b] : 0.0;
    const double x0 = p.px(lo + (hi - lo) * b / n), x1 = p.px(lo + (hi - lo) * (b + 1) / n);
    d += fmt::format("M{:.1f},{:.1f}H{:.1f}V{:.1f}H{:.1f}Z", x0, p.py(0.0), x1, p.py(y), x0);
  }
  if (n) svg += fmt::format("<path class=\"series\" d=\"{}\" fill=\"#9ecae1\" stroke=\"#3182bd\" stroke-width=\"0.6\"/>", d);
  svg += "</svg>";
  return svg;
}

}  // namespace grainlab
