#include "lab/voids_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/specimen.hpp"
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
  const std::string file = specimen_path(path);
  const System sys = read_specimen(file);
  const int dim = sys.dim;
  const std::size_t n = sys.particles.size();
  if (n == 0) throw InputError(Diagnostic{file, 0, 0, "particles", "0", "the state holds no grains"});
  if (opt.voids.connectivity != 0 && !(dim == 2 ? (opt.voids.connectivity == 4 || opt.voids.connectivity == 8)
                                                : (opt.voids.connectivity == 6 || opt.voids.connectivity == 26)))
    throw InputError(Diagnostic{"", 0, 0, "--connectivity", std::to_string(opt.voids.connectivity),
                                dim == 2 ? "a 2D state: 4 or 8" : "a 3D state: 6 or 26"});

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
  Box window = sys.box;
  for (int a = 0; a < dim; ++a) {
    if (sys.box.periodic[a]) continue;
    window.lo[a] = lo[a] + 2.0 * rmax;
    window.hi[a] = hi[a] - 2.0 * rmax;
    if (!(window.hi[a] > window.lo[a]))
      throw InputError(Diagnostic{file, 0, 0, "box", "", fmt::format("the assembly is too thin along axis {} for a window inset by a grain diameter", a)});
  }
  std::vector<Vec3> centres;
  std::vector<Real> radii;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 x = sys.particles.x[i];
    for (int a = 0; a < dim; ++a) {
      if (!sys.box.periodic[a]) continue;
      const Real L = sys.box.length()[a];
      x[a] -= L * std::floor((x[a] - sys.box.lo[a]) / L);
    }
    centres.push_back(x);
    radii.push_back(sys.particles.radius[i]);
  }
  VoidOptions vo = opt.voids;
  if (!(vo.cell > 0)) vo.cell = opt.cell_fraction * rmin;
  vo.keep_labels = true;  // for the picture
  const VoidStats st = analyze_voids(centres, radii, window, dim, vo);
  // Resolution check: the same analysis on a grid twice as coarse.
  VoidOptions coarse = vo;
  coarse.cell = 2.0 * vo.cell;
  coarse.keep_labels = false;
  const VoidStats sc = analyze_voids(centres, radii, window, dim, coarse);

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
  s["grains"] = n;
  s["window_lo"] = {window.lo.x(), window.lo.y(), window.lo.z()};
  s["window_hi"] = {window.hi.x(), window.hi.y(), window.hi.z()};
  s["periodic"] = {sys.box.periodic[0], sys.box.periodic[1], sys.box.periodic[2]};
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

  const std::string out = opt.out_dir.empty() ? (fs::path(file).parent_path() / "voids").string() : opt.out_dir;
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
