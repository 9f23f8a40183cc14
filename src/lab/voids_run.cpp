#include "lab/voids_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/specimen.hpp"
#include "io/vtu_read.hpp"
#include "lab/compaction_run.hpp"
#include "physics/deformable_grain.hpp"
#include "report/pictures.hpp"
#include "report/report.hpp"

namespace grainlab {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The specimen file of a path: the file itself, or the one specimen file in a run folder.
std::string specimen_path(const std::string& path) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) return path;
  if (!fs::is_directory(path, ec))
    throw InputError(Diagnostic{path, 0, 0, "analyze voids PATH", path, "no such file or folder"});
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(path)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.size() > 14 && name.ends_with(".specimen.json")) found.push_back(e.path().string());
  }
  std::sort(found.begin(), found.end());
  if (found.size() != 1)
    throw InputError(Diagnostic{path, 0, 0, "analyze voids PATH", path,
                                found.empty() ? "the folder holds no *.specimen.json (a saved state: a genesis run's specimen)"
                                              : "the folder holds several *.specimen.json; name one"});
  return found[0];
}

// A state to analyse: its grains as disks or spheres (a specimen) or as polygons (a soft-grain
// compaction snapshot), the analysis window, and the smallest grain radius (for the default cell).
struct State {
  std::string file;
  int dim = 2;
  std::size_t grains = 0;
  Box window;
  Real rmin = 0.0;
  Real default_cell = 0.0, default_a_min = 0.0;  // a compaction run's own void grid and screening
  int default_connectivity = 0;
  std::string out_base;     // the default output folder's parent
  std::vector<Vec3> centres;
  std::vector<Real> radii;
  std::vector<std::vector<Vec3>> polygons;
  VoidStats analyse(const VoidOptions& o) const {
    return polygons.empty() ? analyze_voids(centres, radii, window, dim, o) : analyze_polygon_voids(polygons, window, o);
  }
};

// A soft-grain compaction snapshot: the file, or the last of a run folder's series. The cell is
// l_sve wide (the run's summary.json) and l_sve (1 - Delta_bar) high (the .pvd's time).
State soft_grain_state(const std::string& path) {
  fs::path run, snap;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    run = path;
  } else {
    snap = path;
    run = fs::path(path).parent_path().parent_path();
  }
  const std::vector<PvdDataSet> series = read_pvd((run / "snapshots" / "grains.pvd").string());
  if (series.empty()) throw InputError(Diagnostic{path, 0, 0, "analyze voids PATH", path, "the grain series is empty"});
  const PvdDataSet* pick = &series.back();
  if (!snap.empty()) {
    pick = nullptr;
    for (const PvdDataSet& d : series)
      if (d.file == snap.filename().string()) pick = &d;
    if (!pick) throw InputError(Diagnostic{path, 0, 0, "analyze voids PATH", path, "not in its folder's grains.pvd"});
  }
  const std::string summary_file = (run / "summary.json").string();
  json sum;
  try {
    sum = json::parse(read_or_refuse(summary_file, "summary.json"));
  } catch (const json::exception& e) {
    throw InputError(Diagnostic{summary_file, 0, 0, "", "", std::string("not JSON: ") + e.what()});
  }
  if (!sum.contains("l_sve") || !sum["l_sve"].is_number())
    throw InputError(Diagnostic{summary_file, 0, 0, "l_sve", "", "missing: not a soft-grain compaction run"});
  const Real L = sum["l_sve"].get<Real>();
  State st;
  st.out_base = run.string();
  if (sum.contains("void_grid") && sum["void_grid"].contains("cell") && sum["void_grid"]["cell"].is_number())
    st.default_cell = sum["void_grid"]["cell"].get<Real>();
  if (sum.contains("void_grid") && sum["void_grid"].contains("a_min") && sum["void_grid"]["a_min"].is_number())
    st.default_a_min = sum["void_grid"]["a_min"].get<Real>();
  if (sum.contains("void_grid") && sum["void_grid"].contains("connectivity") && sum["void_grid"]["connectivity"].is_number())
    st.default_connectivity = sum["void_grid"]["connectivity"].get<int>();
  st.file = (run / "snapshots" / pick->file).string();
  st.polygons = grain_polygons(read_vtu(st.file), st.file);
  st.grains = st.polygons.size();
  st.window.dim = 2;
  st.window.lo = Vec3(0, 0, -0.5);
  st.window.hi = Vec3(L, L * (1.0 - pick->time), 0.5);
  st.window.periodic = {true, true, false};
  wrap_polygons(st.polygons, st.window.hi.x(), st.window.hi.y());
  st.rmin = 1e300;
  for (const auto& poly : st.polygons) st.rmin = std::min(st.rmin, std::sqrt(std::abs(polygon_area(poly)) / kPi));
  return st;
}

bool is_soft_grain_path(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return fs::exists(fs::path(path) / "snapshots" / "grains.pvd", ec);
  const std::string name = fs::path(path).filename().string();
  return name.starts_with("grains_") && name.ends_with(".vtu");
}

}  // namespace

json run_void_analysis(const std::string& path, const VoidRunOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  if (opt.voids.cell < 0)
    throw InputError(Diagnostic{"", 0, 0, "--cell", fmt::format("{}", opt.voids.cell), "the grid spacing must be positive (m)"});
  if (!(opt.cell_fraction > 0 && opt.cell_fraction <= 1))
    throw InputError(Diagnostic{"", 0, 0, "--cell-fraction", fmt::format("{}", opt.cell_fraction), "must be in (0, 1]"});
  if (opt.voids.a_min < 0)
    throw InputError(Diagnostic{"", 0, 0, "--a-min", fmt::format("{}", opt.voids.a_min), "must be >= 0 (m^2 in 2D, m^3 in 3D)"});
  if (opt.bins < 1 || opt.bins > 10000)
    throw InputError(Diagnostic{"", 0, 0, "--bins", std::to_string(opt.bins), "must be in [1, 10000]"});
  State state;
  if (is_soft_grain_path(path)) {
    state = soft_grain_state(path);
  } else {
    state.file = specimen_path(path);
    const System sys = read_specimen(state.file);
    state.dim = sys.dim;
    const std::size_t n = sys.particles.size();
    if (n == 0) throw InputError(Diagnostic{state.file, 0, 0, "particles", "0", "the state holds no grains"});
    state.grains = n;
    // The window: the box on periodic axes; on bounded axes the grains' extent inset by the
    // largest diameter, so that the window lies inside the assembly (the space outside it is not
    // a void).
    Real rmin = sys.particles.radius[0], rmax = rmin;
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    for (std::size_t i = 0; i < n; ++i) {
      rmin = std::min(rmin, sys.particles.radius[i]);
      rmax = std::max(rmax, sys.particles.radius[i]);
      lo = lo.cwiseMin(sys.particles.x[i]);
      hi = hi.cwiseMax(sys.particles.x[i]);
    }
    state.rmin = rmin;
    state.window = sys.box;
    for (int a = 0; a < state.dim; ++a) {
      if (sys.box.periodic[a]) continue;
      state.window.lo[a] = lo[a] + 2.0 * rmax;
      state.window.hi[a] = hi[a] - 2.0 * rmax;
      if (!(state.window.hi[a] > state.window.lo[a]))
        throw InputError(Diagnostic{state.file, 0, 0, "box", "", fmt::format("the assembly is too thin along axis {} for a window inset by a grain diameter", a)});
    }
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 x = sys.particles.x[i];
      for (int a = 0; a < state.dim; ++a) {
        if (!sys.box.periodic[a]) continue;
        const Real L = sys.box.length()[a];
        x[a] -= L * std::floor((x[a] - sys.box.lo[a]) / L);
      }
      state.centres.push_back(x);
      state.radii.push_back(sys.particles.radius[i]);
    }
  }
  const int dim = state.dim;
  const std::string& file = state.file;
  const Box& window = state.window;
  if (opt.voids.connectivity != 0 && !(dim == 2 ? (opt.voids.connectivity == 4 || opt.voids.connectivity == 8)
                                                : (opt.voids.connectivity == 6 || opt.voids.connectivity == 26)))
    throw InputError(Diagnostic{"", 0, 0, "--connectivity", std::to_string(opt.voids.connectivity),
                                dim == 2 ? "a 2D state: 4 or 8" : "a 3D state: 6 or 26"});
  VoidOptions vo = opt.voids;
  if (!(vo.cell > 0)) vo.cell = state.default_cell > 0 ? state.default_cell : opt.cell_fraction * state.rmin;
  if (!state.polygons.empty() && vo.connectivity == 0) vo.connectivity = state.default_connectivity ? state.default_connectivity : 4;
  if (!(vo.a_min > 0)) vo.a_min = state.default_a_min;
  vo.keep_labels = true;  // for the picture
  const VoidStats st = state.analyse(vo);
  // Resolution check: the same analysis on a grid twice as coarse.
  VoidOptions coarse = vo;
  coarse.cell = 2.0 * vo.cell;
  coarse.keep_labels = false;
  const VoidStats sc = state.analyse(coarse);

  std::vector<Real> sizes, aspect, orient;
  Real smax = 0, amax = 1;
  std::size_t percolating = 0;
  for (const VoidShape& v : st.voids) {
    sizes.push_back(v.size);
    smax = std::max(smax, v.size);
    if (v.percolating) {
      ++percolating;
      continue;
    }
    aspect.push_back(v.aspect_ratio);
    orient.push_back(v.orientation_deg);
    amax = std::max(amax, v.aspect_ratio);
  }
  const Real amax_bin = std::max(2.0, std::ceil(amax));
  json s;
  s["state"] = file;
  s["dimension"] = dim;
  s["grains"] = state.grains;
  s["grain_shape"] = state.polygons.empty() ? (dim == 2 ? "disk" : "sphere") : "polygon";
  s["window_lo"] = {window.lo.x(), window.lo.y(), window.lo.z()};
  s["window_hi"] = {window.hi.x(), window.hi.y(), window.hi.z()};
  s["periodic"] = {window.periodic[0], window.periodic[1], window.periodic[2]};
  s["grid_cells"] = {st.n[0], st.n[1], st.n[2]};
  s["cell_m"] = st.cell.x();
  s["connectivity"] = st.connectivity;
  s["a_min"] = vo.a_min;
  s["size_unit"] = dim == 2 ? "m^2 (per unit thickness)" : "m^3";
  s["N_v"] = st.count();
  s["A_v"] = st.total;
  s["a_v"] = st.mean;
  s["screened_voids"] = st.screened;
  s["percolating_voids"] = percolating;
  s["void_fraction"] = st.void_fraction;
  s["packing_fraction"] = 1.0 - st.void_fraction;
  s["resolution_check"] = {{"cell_m", sc.cell.x()},
                           {"N_v", sc.count()},
                           {"A_v", sc.total},
                           // Relative change from the coarse grid to this one, (X(h) - X(2h)) / X(h).
                           {"N_v_change", st.count() ? (static_cast<Real>(st.count()) - sc.count()) / st.count() : 0.0},
                           {"A_v_change", st.total > 0 ? (st.total - sc.total) / st.total : 0.0}};
  auto pdf = [&](const std::vector<Real>& v, Real lo_, Real hi_) {
    json j;
    j["lo"] = lo_;
    j["hi"] = hi_;
    j["density"] = density_histogram(v, lo_, hi_, opt.bins);
    return j;
  };
  s["pdf_size"] = pdf(sizes, 0.0, smax > 0 ? smax : 1.0);
  s["pdf_aspect_ratio"] = pdf(aspect, 1.0, amax_bin);
  s["pdf_orientation_deg"] = pdf(orient, 0.0, 90.0);
  s["wall_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string out = !opt.out_dir.empty() ? opt.out_dir
                          : state.out_base.empty() ? (fs::path(file).parent_path() / "voids").string()
                                                   : (fs::path(state.out_base) / "voids").string();
  fs::create_directories(out);
  std::string csv = "void,size,equivalent_radius,aspect_ratio,orientation_deg,centroid_x,centroid_y,centroid_z,cells,percolating\n";
  for (std::size_t k = 0; k < st.voids.size(); ++k) {
    const VoidShape& v = st.voids[k];
    csv += fmt::format("{},{:.10g},{:.10g},{:.10g},{:.6g},{:.10g},{:.10g},{:.10g},{},{}\n", k, v.size, v.equivalent_radius,
                       v.aspect_ratio, v.orientation_deg, v.centroid.x(), v.centroid.y(), v.centroid.z(), v.cells,
                       v.percolating ? 1 : 0);
  }
  write_file_atomic(out + "/voids.csv", csv);
  write_file_atomic(out + "/voids.json", s.dump(2) + "\n");
  // The page: labelled voids and the distributions (figures/ beside it).
  std::vector<Figure> figures;
  const std::string html = render_voids_report(s, void_labels_svg(st, dim, "Labelled voids", "void_labels"), &figures);
  write_figures(out, figures);
  write_file_atomic(out + "/report.html", html);
  s["out_dir"] = out;
  return s;
}

}  // namespace grainlab
