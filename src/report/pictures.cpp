#include "report/pictures.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <unordered_map>

#include "analysis/voids.hpp"
#include "report/plot.hpp"
#include "report/raster.hpp"

namespace grainlab {

namespace fs = std::filesystem;

std::vector<SnapshotFiles> snapshot_series(const std::string& dir) {
  const std::string pvd = dir + "/series.pvd";
  std::vector<SnapshotFiles> out;
  if (!fs::exists(pvd)) return out;
  std::map<double, SnapshotFiles> by_time;
  std::vector<double> order;
  for (const PvdDataSet& d : read_pvd(pvd)) {
    auto [it, fresh] = by_time.try_emplace(d.time);
    if (fresh) order.push_back(d.time);
    SnapshotFiles& f = it->second;
    f.time = d.time;
    auto starts = [&](const char* p) { return d.file.rfind(p, 0) == 0; };
    if (starts("particles_")) f.particles = d.file;
    else if (starts("interactions_")) f.interactions = d.file;
    else if (starts("walls_")) f.walls = d.file;
    else if (starts("bonds_")) f.bonds = d.file;
    else if (starts("breaks_")) f.breaks = d.file;
    else if (starts("cracks_")) f.cracks = d.file;
  }
  // In the order written (a resumed run's series may repeat a time: the last one is kept).
  std::sort(order.begin(), order.end());
  for (double t : order) out.push_back(by_time[t]);
  return out;
}

SpecimenState load_snapshot(const std::string& dir, const SnapshotFiles& f, int dim, bool bonds) {
  SpecimenState s;
  s.set_view(dim, 1);
  s.time = f.time;
  auto load = [&](const std::string& name, VtuGrid& g) {
    if (!name.empty()) g = read_vtu(dir + "/" + name);
  };
  load(f.particles, s.particles);
  load(f.interactions, s.interactions);
  if (bonds) load(f.bonds, s.bonds);
  load(f.walls, s.walls);
  load(f.breaks, s.breaks);
  load(f.cracks, s.cracks);
  return s;
}

namespace {

// The slab plane of a 3D state: the depth coordinate at the centre of the grains' extent.
double slab_plane(const SpecimenState& s) {
  const auto& x = s.particles.points;
  double lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i + 2 < x.size(); i += 3) lo = std::min(lo, x[i + s.n]), hi = std::max(hi, x[i + s.n]);
  return lo <= hi ? 0.5 * (lo + hi) : 0.0;
}

double mean_radius(const SpecimenState& s) {
  const VtuArray* r = s.particles.point("radius");
  if (!r || r->values.empty()) return 0;
  double sum = 0;
  for (double v : r->values) sum += v;
  return sum / r->values.size();
}

struct Canvas {
  Frame f;
  double scale = 1, W = 520, H = 520, top = 24;
  Canvas(const Frame& fr, double width) : f(fr) {
    const double du = std::max(f.u1 - f.u0, 1e-300), dv = std::max(f.v1 - f.v0, 1e-300);
    W = width;
    H = W * dv / du;
    if (H > 1.4 * width) {  // a tall specimen: fit its height
      H = 1.4 * width;
      W = H * du / dv;
    }
    scale = W / du;
  }
  double px(double u) const { return (u - f.u0) * scale; }
  double py(double v) const { return top + (f.v1 - v) * scale; }
  // The whole <svg>: title above, the drawing (clipped to the frame), and the legend's lines
  // (parts separated by "; ") below.
  std::string compose(const std::string& title, const std::string& id, const std::string& body, const std::string& legend) const {
    std::vector<std::string> lines;
    for (std::size_t b = 0;;) {
      const std::size_t e = legend.find("; ", b);
      lines.push_back(legend.substr(b, e == std::string::npos ? std::string::npos : e - b));
      if (e == std::string::npos) break;
      b = e + 2;
    }
    const double tw = std::max(W, 360.0), th = H + top + 8 + 14.0 * lines.size();
    std::string svg = fmt::format(
        "<svg class=\"picture\"{} viewBox=\"0 0 {:.0f} {:.0f}\" width=\"{:.0f}\" height=\"{:.0f}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\">",
        id.empty() ? "" : " id=\"" + esc(id) + "\"", tw, th, tw, th);
    svg += svg_style();
    svg += fmt::format("<title>{}</title><rect width=\"{:.0f}\" height=\"{:.0f}\" fill=\"#fff\"/>", esc(title), tw, th);
    svg += fmt::format("<text x=\"4\" y=\"16\" class=\"ct\">{}</text>", esc(title));
    svg += fmt::format("<clipPath id=\"{}-clip\"><rect x=\"0\" y=\"{}\" width=\"{:.1f}\" height=\"{:.1f}\"/></clipPath>", esc(id), top, W, H);
    svg += fmt::format("<g clip-path=\"url(#{}-clip)\">", esc(id)) + body + "</g>";
    for (std::size_t k = 0; k < lines.size(); ++k)
      svg += fmt::format("<text x=\"4\" y=\"{:.1f}\" class=\"lg\">{}</text>", H + top + 16 + 14.0 * k, esc(lines[k]));
    return svg + "</svg>";
  }
};

// An id or label read from a file as a double: itself when it is a whole number in range, else
// a value no particle or crack has.
std::uint32_t as_id(double v) { return v >= 0 && v < 4294967295.0 ? static_cast<std::uint32_t>(v) : 0xffffffffu; }

// Indices of the particles by global id.
std::unordered_map<std::uint32_t, std::size_t> index_by_id(const SpecimenState& s) {
  std::unordered_map<std::uint32_t, std::size_t> m;
  if (const VtuArray* id = s.particles.point("id"))
    for (std::size_t i = 0; i < id->values.size(); ++i) m[as_id(id->values[i])] = i;
  return m;
}

// The opening of crack c: its `gap` array, or the gap between the surfaces of the two grains it
// separates from the particles block (0 when the ids are unknown or the grains overlap).
double crack_gap(const SpecimenState& s, const std::unordered_map<std::uint32_t, std::size_t>& idx, std::size_t c) {
  if (const VtuArray* gap = s.cracks.cell("gap")) return gap->values[c];  // written with the snapshot
  const VtuArray *a = s.cracks.cell("id1"), *b = s.cracks.cell("id2"), *r = s.particles.point("radius");
  if (!a || !b || !r) return 0;
  auto ia = idx.find(as_id(a->values[c])), ib = idx.find(as_id(b->values[c]));
  if (ia == idx.end() || ib == idx.end()) return 0;
  const double* p = &s.particles.points[3 * ia->second];
  const double* q = &s.particles.points[3 * ib->second];
  const double d = std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]));
  return std::max(0.0, d - r->values[ia->second] - r->values[ib->second]);
}

const char* mode_color(double mode) { return mode == 1 ? "#d62728" : "#1f77b4"; }

// The "x,y x,y ..." of points connectivity[b, e) of a grid, in picture pixels.
std::string polygon_points(const VtuGrid& g, std::int64_t b, std::int64_t e, const SpecimenState& s, const Canvas& cv) {
  std::string pts;
  for (std::int64_t k = b; k < e; ++k) {
    const double* p = &g.points[3 * g.connectivity[k]];
    pts += fmt::format("{:.1f},{:.1f} ", cv.px(s.pu(p)), cv.py(s.pv(p)));
  }
  return pts;
}

std::string walls_svg(const SpecimenState& s, const Canvas& cv) {
  std::string out;
  const VtuGrid& w = s.walls;
  for (std::size_t c = 0; c < w.num_cells(); ++c) {
    const auto [b, e] = w.cell_range(c);
    const std::string pts = polygon_points(w, b, e, s, cv);
    out += fmt::format("<polygon points=\"{}\" fill=\"none\" stroke=\"#222\" stroke-width=\"{}\"/>", pts, s.dim == 2 ? 2.5 : 1.0);
  }
  return out;
}

constexpr std::size_t kMaxLines = 60000;

}  // namespace

Frame picture_frame(const std::vector<const SpecimenState*>& states) {
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  for (const SpecimenState* s : states) {
    const VtuArray* r = s->particles.point("radius");
    const auto& x = s->particles.points;
    for (std::size_t i = 0; 3 * i + 2 < x.size(); ++i) {
      const double rad = r ? r->values[i] : 0.0;
      const double* p = &x[3 * i];
      u0 = std::min(u0, s->pu(p) - rad), u1 = std::max(u1, s->pu(p) + rad);
      v0 = std::min(v0, s->pv(p) - rad), v1 = std::max(v1, s->pv(p) + rad);
    }
  }
  if (!(u0 < u1) || !(v0 < v1)) return {};
  const double m = 0.04 * std::max(u1 - u0, v1 - v0);
  return {u0 - m, u1 + m, v0 - m, v1 + m};
}

PictureCounts picture_counts(const SpecimenState& s) {
  PictureCounts c;
  c.grains = s.particles.num_points();
  if (const VtuArray* kind = s.interactions.cell("kind"))
    for (double k : kind->values) c.contacts += k == 0;
  if (const VtuArray* broken = s.bonds.cell("broken"))
    for (double b : broken->values) c.bonds += b == 0;
  c.cracks = s.cracks.num_cells();
  if (const VtuArray* mode = s.cracks.cell("failure_mode"))
    for (double m : mode->values) (m == 1 ? c.tensile : c.shear)++;
  const auto idx = index_by_id(s);
  for (std::size_t k = 0; k < c.cracks; ++k) c.max_gap = std::max(c.max_gap, crack_gap(s, idx, k));
  c.breaks = s.breaks.num_cells();
  std::set<std::uint32_t> labels;
  if (const VtuArray* crack = s.breaks.cell("crack"))
    for (double l : crack->values)
      if (l >= 0) labels.insert(as_id(l));
  c.clusters = labels.size();
  return c;
}

std::string specimen_svg(const SpecimenState& s, const Frame& f, const PictureOptions& opt, std::string* note) {
  const Canvas cv(f, opt.width_px);
  const int dim = s.dim;
  const double yc = dim == 3 ? slab_plane(s) : 0.0;
  const double rmean = mean_radius(s);
  const auto& X = s.particles.points;
  const std::size_t n = s.particles.num_points();
  const VtuArray* rad = s.particles.point("radius");
  const VtuArray* type = s.particles.point("type");
  const auto idx = index_by_id(s);
  // In the picture: a 2D grain always; a 3D grain when the plane cuts it (drawn as its section).
  auto section = [&](std::size_t i) {
    const double r = rad ? rad->values[i] : 0.0;
    if (dim == 2) return r;
    const double d = X[3 * i + s.n] - yc;
    return std::abs(d) < r ? std::sqrt(r * r - d * d) : -1.0;
  };
  // Per-grain value of the colour, and its largest.
  std::vector<double> value(n, 0.0);
  if (opt.color == GrainColor::CrackCount) {
    const VtuArray *a = s.cracks.cell("id1"), *b = s.cracks.cell("id2");
    if (a && b)
      for (std::size_t c = 0; c < a->values.size(); ++c)
        for (const VtuArray* ab : {a, b})
          if (auto it = idx.find(as_id(ab->values[c])); it != idx.end()) value[it->second] += 1;
  } else if (opt.color != GrainColor::Plain) {
    if (const VtuArray* v = s.particles.point(opt.color == GrainColor::BrokenBonds ? "broken_bonds" : "stretched_bonds"))
      value = v->values;
  }
  const double vmax = n ? *std::max_element(value.begin(), value.end()) : 0.0;
  // Binder (type 0) and grain particles (type 1) of a composite get two colours.
  bool two_types = false;
  if (type && !type->values.empty()) {
    const auto [lo, hi] = std::minmax_element(type->values.begin(), type->values.end());
    two_types = *lo == 0 && *hi >= 1;
  }
  std::string svg;
  std::string notes;
  std::size_t drawn = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = section(i);
    if (r < 0) continue;
    std::string fill;
    if (opt.color == GrainColor::Plain) fill = two_types && type->values[i] == 0 ? "#efe2c4" : "#c8c8c8";
    else fill = value[i] > 0 ? sequential_color(vmax > 1 ? (value[i] - 1) / (vmax - 1) : 1.0) : "#e4e4e4";
    const double rp = r * cv.scale;
    svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{:.2f}\" fill=\"{}\"{}/>", cv.px(s.pu(&X[3 * i])), cv.py(s.pv(&X[3 * i])),
                       std::max(rp, 0.4), fill, rp > 2.5 ? " stroke=\"#888\" stroke-width=\"0.3\"" : "");
    ++drawn;
  }
  // Bonds (intact ones, from the bonds block) or, without bonds, contact force chains (the
  // interactions block, width by normal force).
  auto in_slab = [&](const double* p) { return dim == 2 || std::abs(p[s.n] - yc) < rmean; };
  std::size_t lines = 0, skipped = 0;
  std::string group = "<g stroke-linecap=\"round\">";
  auto line = [&](const VtuGrid& G, std::size_t c, const char* color, double w) {
    const auto [b, e] = G.cell_range(c);
    if (e - b != 2) return;
    const double *p = &G.points[3 * G.connectivity[b]], *q = &G.points[3 * G.connectivity[b + 1]];
    if (!in_slab(p) || !in_slab(q)) return;
    if (lines >= kMaxLines) {
      ++skipped;
      return;
    }
    group += fmt::format("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"{:.2f}\"/>", cv.px(s.pu(p)),
                         cv.py(s.pv(p)), cv.px(s.pu(q)), cv.py(s.pv(q)), color, w);
    ++lines;
  };
  std::size_t intact = 0;
  if (const VtuArray* broken = s.bonds.cell("broken"))
    for (double b : broken->values) intact += b == 0;
  const char* what = "bond";
  double chain_fmax = 0;
  if (opt.bonds && intact) {
    const VtuArray* broken = s.bonds.cell("broken");
    for (std::size_t c = 0; c < s.bonds.num_cells(); ++c)
      if (broken->values[c] == 0) line(s.bonds, c, "#2e7d32", 0.7);
  } else if (opt.force_chains) {
    what = "contact";
    const VtuGrid& I = s.interactions;
    const VtuArray *kind = I.cell("kind"), *fn = I.cell("normal_force");
    double fmax = 0;
    if (kind && fn)
      for (std::size_t c = 0; c < I.num_cells(); ++c)
        if (kind->values[c] == 0) fmax = std::max(fmax, std::abs(fn->values[c]));
    chain_fmax = fmax;
    if (kind)
      for (std::size_t c = 0; c < I.num_cells(); ++c)
        if (kind->values[c] == 0) line(I, c, "#555", fmax > 0 && fn ? 0.3 + 2.7 * std::abs(fn->values[c]) / fmax : 0.5);
  }
  svg += group + "</g>";
  if (skipped) notes += fmt::format("{} of {} {} lines not drawn (limit {}). ", skipped, skipped + lines, what, kMaxLines);
  svg += walls_svg(s, cv);
  // Cracks by mode, thickness = gap (at least a hairline).
  std::size_t cracks_drawn = 0;
  if (opt.cracks && s.cracks.num_cells()) {
    const VtuGrid& C = s.cracks;
    const VtuArray* mode = C.cell("failure_mode");
    for (std::size_t c = 0; c < C.num_cells(); ++c) {
      const auto [b, e] = C.cell_range(c);
      const char* color = mode_color(mode ? mode->values[c] : 1);
      if (dim == 2 && e - b == 2) {
        const double *p = &C.points[3 * C.connectivity[b]], *q = &C.points[3 * C.connectivity[b + 1]];
        svg += fmt::format("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"{:.2f}\"/>", cv.px(s.pu(p)),
                           cv.py(s.pv(p)), cv.px(s.pu(q)), cv.py(s.pv(q)), color, std::max(1.0, crack_gap(s, idx, c) * cv.scale));
        ++cracks_drawn;
      } else if (dim == 3 && e - b >= 3) {
        double yc_c = 0;
        for (std::int64_t k = b; k < e; ++k) yc_c += C.points[3 * C.connectivity[k] + s.n];
        yc_c /= static_cast<double>(e - b);
        if (std::abs(yc_c - yc) > rmean) continue;
        const std::string pts = polygon_points(C, b, e, s, cv);
        svg += fmt::format("<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"0.7\" stroke=\"{}\" stroke-width=\"{:.2f}\"/>", pts, color, color,
                           std::max(0.6, crack_gap(s, idx, c) * cv.scale));
        ++cracks_drawn;
      }
    }
  }
  // Broken bonds coloured by the crack they belong to (isolated ones grey).
  std::size_t breaks_drawn = 0;
  if (opt.crack_clusters && s.breaks.num_points()) {
    const VtuArray* crack = s.breaks.cell("crack");
    for (std::size_t c = 0; c < s.breaks.num_cells(); ++c) {
      const auto [b, e] = s.breaks.cell_range(c);
      if (e <= b) continue;
      const double* p = &s.breaks.points[3 * s.breaks.connectivity[b]];
      if (dim == 3 && std::abs(p[s.n] - yc) > 2 * rmean) continue;  // a slab two diameters thick
      const double l = crack ? crack->values[c] : -1;
      svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{}\" fill=\"{}\"/>", cv.px(s.pu(p)), cv.py(s.pv(p)), l >= 0 ? 1.6 : 1.0,
                         l >= 0 ? category_color(as_id(l)) : "#aaa");
      ++breaks_drawn;
    }
  }
  std::string legend = dim == 3 ? fmt::format("slab {} = {:.4g}: {} grains cut", "xyz"[s.n], yc, drawn) : fmt::format("{} grains", drawn);
  if (opt.color != GrainColor::Plain)
    legend += fmt::format("; colour: {} (0 grey .. {:.0f} yellow)",
                          opt.color == GrainColor::CrackCount    ? "cracks at the grain"
                          : opt.color == GrainColor::BrokenBonds ? "broken bonds"
                                                                 : "plastic bonds",
                          vmax);
  if (lines && std::string(what) == "contact")
    legend += fmt::format("; lines: contact forces, width by normal force (largest {:.4g} N)", chain_fmax);
  else if (lines)
    legend += fmt::format("; green: {} intact bonds", lines);
  if (opt.cracks && s.cracks.num_cells())
    legend += fmt::format("; {} cracks{} (red tensile, blue shear, width = gap)", cracks_drawn, dim == 3 ? " in the slab" : "");
  if (breaks_drawn)
    legend += fmt::format("; {} broken bonds{} by crack (grey: isolated)", breaks_drawn, dim == 3 ? " within two mean diameters of the plane" : "");
  svg = cv.compose(opt.title, opt.id, svg, legend);
  if (note) *note = notes;
  return svg;
}

std::string crack_projection_svg(const SpecimenState& s, const Frame& f, const std::string& title, const std::string& id,
                                 double width_px) {
  const Canvas cv(f, width_px);
  std::string svg;
  // The specimen's outline: the grains' silhouette, faint.
  const auto& X = s.particles.points;
  const VtuArray* rad = s.particles.point("radius");
  std::string grains = "<g fill=\"#f1f1f1\">";
  for (std::size_t i = 0; i < s.particles.num_points(); ++i)
    grains += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{:.2f}\"/>", cv.px(s.pu(&X[3 * i])), cv.py(s.pv(&X[3 * i])),
                          std::max(0.4, (rad ? rad->values[i] : 0.0) * cv.scale));
  svg += grains + "</g>";
  svg += walls_svg(s, cv);
  const VtuGrid& C = s.cracks;
  const VtuArray* mode = C.cell("failure_mode");
  std::size_t t = 0, sh = 0;
  for (std::size_t c = 0; c < C.num_cells(); ++c) {
    const auto [b, e] = C.cell_range(c);
    const std::string pts = polygon_points(C, b, e, s, cv);
    const double m = mode ? mode->values[c] : 1;
    (m == 1 ? t : sh)++;
    svg += fmt::format("<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"0.45\" stroke=\"none\"/>", pts, mode_color(m));
  }
  svg = cv.compose(title, id, svg, fmt::format("all {} cracks projected on {}-{}: {} tensile (red), {} shear (blue)", C.num_cells(), "xyz"[s.u], "xyz"[s.v], t, sh));
  return svg;
}

std::string void_labels_svg(const VoidStats& st, int dim, const std::string& title, const std::string& id, int max_px) {
  const int nx = st.n[0], ny = st.n[1], layer = dim == 3 ? st.n[2] / 2 : 0;
  if (st.labels.size() != static_cast<std::size_t>(nx) * ny * st.n[2] || nx <= 0 || ny <= 0)
    return "<p class=\"note\">No label grid to draw.</p>";
  const double f = std::min(1.0, static_cast<double>(max_px) / std::max(nx, ny));
  const int w = std::max(1, static_cast<int>(std::lround(nx * f))), h = std::max(1, static_cast<int>(std::lround(ny * f)));
  Image img;
  img.resize(w, h);
  for (int py = 0; py < h; ++py)
    for (int px = 0; px < w; ++px) {
      // Row 0 of the image is the top: the largest y.
      const int i = std::min(nx - 1, static_cast<int>((px + 0.5) / f)), j = std::min(ny - 1, static_cast<int>((h - 1 - py + 0.5) / f));
      const std::int32_t l = st.labels[(static_cast<std::size_t>(layer) * ny + j) * nx + i];
      std::uint8_t* c = img.at(px, py);
      if (l == VoidStats::kSolidCell) {
        c[0] = c[1] = c[2] = 205;
      } else if (l == VoidStats::kScreenedCell) {
        c[0] = c[1] = c[2] = 0;
      } else if (st.voids[static_cast<std::size_t>(l)].percolating) {
        c[0] = c[1] = c[2] = 90;
      } else {
        // Golden-ratio hues: neighbouring labels get distant colours.
        const double hue = std::fmod(l * 0.618033988749895, 1.0) * 6.0;
        const int k = static_cast<int>(hue);
        const double t = hue - k, v = 0.92, sat = 0.75;
        const double p = v * (1 - sat), q = v * (1 - sat * t), r = v * (1 - sat * (1 - t));
        const double rgb[6][3] = {{v, r, p}, {q, v, p}, {p, v, r}, {p, q, v}, {r, p, v}, {v, p, q}};
        for (int a = 0; a < 3; ++a) c[a] = static_cast<std::uint8_t>(std::lround(255 * rgb[k % 6][a]));
      }
    }
  const double W = std::max(w, 360), top = 24, bottom = 22;
  std::string svg = fmt::format(
      "<svg class=\"picture\" id=\"{}\" viewBox=\"0 0 {:.0f} {:.0f}\" width=\"{:.0f}\" height=\"{:.0f}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\">",
      esc(id), W, h + top + bottom, W, h + top + bottom);
  svg += svg_style();
  svg += fmt::format("<title>{}</title><rect width=\"{:.0f}\" height=\"{:.0f}\" fill=\"#fff\"/><text x=\"4\" y=\"16\" class=\"ct\">{}</text>", esc(title), W,
                     h + top + bottom, esc(title));
  svg += fmt::format("<image x=\"0\" y=\"{}\" width=\"{}\" height=\"{}\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>", top, w, h,
                     base64(encode_png(img)));
  std::size_t percolating = 0;
  for (const VoidShape& v : st.voids) percolating += v.percolating;
  svg += fmt::format("<text x=\"4\" y=\"{:.0f}\" class=\"lg\">{}{} voids (one colour each), {} screened (black), {} percolating (dark grey); grains grey; {} x {} cells</text></svg>",
                     h + top + bottom - 6, dim == 3 ? fmt::format("layer z = {} of {}: ", layer, st.n[2]) : std::string(), st.voids.size(), st.screened,
                     percolating, nx, ny);
  return svg;
}

std::string grain_stress_svg(const VtuGrid& g, double Lx, double Ly, double s_max, const std::string& title, const std::string& id, int px) {
  const VtuArray* sy = g.cell("sigma_yy_over_E_star");
  if (!sy || !(Lx > 0) || !(Ly > 0)) return "<p class=\"note\">No grain stresses to draw.</p>";
  // Each grain in its area-weighted mean stress: single linear triangles of a nearly
  // incompressible grain scatter about it (docs/models/deformable_grain.md), the grain's mean is
  // what the seed's Figure 3 shows by colour.
  const VtuArray* grain = g.cell("grain");
  std::vector<double> value(g.num_cells(), 0.0);
  {
    std::unordered_map<long long, std::pair<double, double>> sums;  // grain -> (sum a s, sum a)
    std::vector<double> area(g.num_cells(), 0.0);
    for (std::size_t c = 0; c < g.num_cells() && c < sy->values.size(); ++c) {
      const auto [b, e] = g.cell_range(c);
      if (e - b != 3) continue;
      const std::int64_t i0 = g.connectivity[b], i1 = g.connectivity[b + 1], i2 = g.connectivity[b + 2];
      area[c] = 0.5 * std::abs((g.points[3 * i1] - g.points[3 * i0]) * (g.points[3 * i2 + 1] - g.points[3 * i0 + 1]) -
                               (g.points[3 * i2] - g.points[3 * i0]) * (g.points[3 * i1 + 1] - g.points[3 * i0 + 1]));
      const long long k = grain && c < grain->values.size() ? static_cast<long long>(grain->values[c]) : static_cast<long long>(c);
      sums[k].first += area[c] * sy->values[c];
      sums[k].second += area[c];
    }
    for (std::size_t c = 0; c < g.num_cells() && c < sy->values.size(); ++c) {
      const long long k = grain && c < grain->values.size() ? static_cast<long long>(grain->values[c]) : static_cast<long long>(c);
      const auto& q = sums[k];
      value[c] = q.second > 0 ? q.first / q.second : sy->values[c];
    }
  }
  const int w = px, h = std::max(1, static_cast<int>(std::lround(px * Ly / Lx)));
  const double sx = w / Lx, syc = h / Ly;
  Image img;
  img.resize(w, h);
  // s_max <= 0: the largest grain mean, at least 1e-3 (an unloaded state draws dark).
  double top_scale = s_max;
  if (!(top_scale > 0)) {
    top_scale = 1e-3;
    for (double v : value) top_scale = std::max(top_scale, std::abs(v));
  }
  for (std::size_t c = 0; c < g.num_cells(); ++c) {
    const auto [b, e] = g.cell_range(c);
    if (e - b != 3 || c >= sy->values.size()) continue;
    double X[3], Y[3];
    for (int k = 0; k < 3; ++k) {
      const std::int64_t q = g.connectivity[static_cast<std::size_t>(b + k)];
      X[k] = g.points[3 * q];
      Y[k] = g.points[3 * q + 1];
    }
    // The periodic image whose centroid lies in the cell, and its neighbours for the parts that
    // stick out.
    const double cx = (X[0] + X[1] + X[2]) / 3, cy = (Y[0] + Y[1] + Y[2]) / 3;
    const double ox = -Lx * std::floor(cx / Lx), oy = -Ly * std::floor(cy / Ly);
    unsigned char rgb[3];
    sequential_rgb(std::min(1.0, std::abs(value[c]) / top_scale), rgb);
    for (int iy = -1; iy <= 1; ++iy)
      for (int ix = -1; ix <= 1; ++ix) {
        double u[3], v[3];
        for (int k = 0; k < 3; ++k) {
          u[k] = (X[k] + ox + ix * Lx) * sx;
          v[k] = h - (Y[k] + oy + iy * Ly) * syc;  // row 0 is the top
        }
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min({u[0], u[1], u[2]})))),
                  x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({u[0], u[1], u[2]}))));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min({v[0], v[1], v[2]})))),
                  y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({v[0], v[1], v[2]}))));
        if (x0 > x1 || y0 > y1) continue;
        const double den = (v[1] - v[2]) * (u[0] - u[2]) + (u[2] - u[1]) * (v[0] - v[2]);
        if (den == 0) continue;
        for (int yy = y0; yy <= y1; ++yy)
          for (int xx = x0; xx <= x1; ++xx) {
            const double pxc = xx + 0.5, pyc = yy + 0.5;
            const double l0 = ((v[1] - v[2]) * (pxc - u[2]) + (u[2] - u[1]) * (pyc - v[2])) / den;
            const double l1 = ((v[2] - v[0]) * (pxc - u[2]) + (u[0] - u[2]) * (pyc - v[2])) / den;
            if (l0 < 0 || l1 < 0 || l0 + l1 > 1) continue;
            std::uint8_t* d = img.at(xx, yy);
            d[0] = rgb[0], d[1] = rgb[1], d[2] = rgb[2];
          }
      }
  }
  const double W = std::max(w, 360), top = 24, bottom = 22;
  std::string svg = fmt::format(
      "<svg class=\"picture\" id=\"{}\" viewBox=\"0 0 {:.0f} {:.0f}\" width=\"{:.0f}\" height=\"{:.0f}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\">",
      esc(id), W, h + top + bottom, W, h + top + bottom);
  svg += svg_style();
  svg += fmt::format("<title>{}</title><rect width=\"{:.0f}\" height=\"{:.0f}\" fill=\"#fff\"/><text x=\"4\" y=\"16\" class=\"ct\">{}</text>", esc(title),
                     W, h + top + bottom, esc(title));
  svg += fmt::format("<image x=\"0\" y=\"{}\" width=\"{}\" height=\"{}\" href=\"data:image/png;base64,{}\"/>", top, w, h, base64(encode_png(img)));
  svg += fmt::format("<rect x=\"0.5\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#333\"/>", top + 0.5, w - 1, h - 1);
  svg += fmt::format("<text x=\"4\" y=\"{:.0f}\" class=\"lg\">grain-mean |sigma_yy| / E* from 0 (dark) to {:.3g} (yellow); voids white</text></svg>",
                     h + top + bottom - 6, top_scale);
  return svg;
}

}  // namespace grainlab
