#include "lab/compaction_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "analysis/compaction.hpp"
#include "analysis/fit.hpp"
#include "analysis/voids.hpp"
#include "core/error.hpp"
#include "genesis/soft_assembly.hpp"
#include "io/atomic_file.hpp"
#include "io/vtu.hpp"
#include "io/vtu_read.hpp"
#include "lab/checkpointing.hpp"
#include "lab/outputs.hpp"
#include "report/report.hpp"

namespace grainlab {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Rings of a grain of radius r: the mean grain's `rings`, scaled with the radius so that the
// elements are about one size, at least 3.
int rings_for(Real r, Real r_mean, int rings) { return std::max(3, static_cast<int>(std::lround(rings * r / r_mean))); }

// The radius of a meshed disk whose boundary polygon (6 rings vertices on the circle) has the
// area of the circle of radius r.
Real area_preserving_radius(Real r, int rings) {
  const Real n = 6.0 * rings;
  return r * std::sqrt(kPi / (0.5 * n * std::sin(2.0 * kPi / n)));
}

}  // namespace

GrainAssembly make_soft_assembly(const SoftGrainsSpec& sg, std::uint64_t seed, json* info) {
  GrainAssembly a;
  json inf;
  std::vector<Vec3> centres;
  std::vector<Real> radii;
  Real r_mean = 0.0;
  if (sg.distribution == "square_lattice") {
    // Equal grains of radius r_max touching in a square lattice: psi0 = pi / 4.
    const Real R = sg.r_max;
    a.Lx = a.Ly = 2.0 * R * sg.lattice_count;
    for (int j = 0; j < sg.lattice_count; ++j)
      for (int i = 0; i < sg.lattice_count; ++i) {
        centres.emplace_back((2 * i + 1) * R, (2 * j + 1) * R, 0.0);
        radii.push_back(R);
      }
    r_mean = R;
    inf["parent_psi"] = kPi / 4;
  } else {
    Rng rng(seed);
    BetaSizeDistribution psd{sg.r_min, sg.r_max, sg.beta_a, sg.beta_b};
    // Disks are packed inflated by the gap, so that the grains meshed at their radius start apart.
    BetaSizeDistribution inflated{sg.r_min * (1 + sg.gap), sg.r_max * (1 + sg.gap), sg.beta_a, sg.beta_b};
    const Real psi_packed = sg.packing_fraction * (1 + sg.gap) * (1 + sg.gap);  // below 0.86: the scenario checks
    const Real tol = 1e-4;
    const int max_it = 400000;
    DiskPacking parent = pack_parent(inflated, sg.parent_size * sg.sve_size, psi_packed, rng, tol, max_it);
    if (!parent.converged)
      throw RunError(fmt::format("soft_grains: the parent assembly ({} disks at packing fraction {:.4f}) kept overlaps of {:.3g} "
                                 "radii after {} iterations; lower soft_grains.packing_fraction",
                                 parent.r.size(), psi_packed, parent.max_overlap, parent.iterations));
    const SveSelection sel = select_sves(parent, sg.sve_size, sg.sve_samples, rng);
    // The realisation-th kept window whose seams relax free of overlaps (a window that cuts a
    // jammed cluster across a seam is passed over).
    DiskPacking sve;
    std::size_t chosen = sel.kept.size();
    int usable = 0, passed_over = 0;
    for (std::size_t k = 0; k < sel.kept.size(); ++k) {
      DiskPacking cand = sve_from_window(parent, sel.kept[k], sg.sve_size, tol, 100000);
      if (!cand.converged) {
        ++passed_over;
        continue;
      }
      if (++usable == sg.realisation) {
        sve = std::move(cand);
        chosen = k;
        break;
      }
    }
    if (chosen == sel.kept.size())
      throw RunError(fmt::format("soft_grains.realisation = {}: only {} of the {} sampled sub-cells lie within one standard "
                                 "deviation of the parent's packing fraction and relax free of overlaps across their seams; "
                                 "raise soft_grains.sve_samples",
                                 sg.realisation, usable, sel.sampled));
    const SveWindow& w = sel.kept[chosen];
    a.Lx = a.Ly = sg.sve_size;
    for (std::size_t i = 0; i < sve.c.size(); ++i) {
      centres.push_back(sve.c[i]);
      radii.push_back(sve.r[i] / (1 + sg.gap));
    }
    for (Real r : radii) r_mean += r / radii.size();
    const Real scale = 1.0 / ((1 + sg.gap) * (1 + sg.gap));
    inf["parent_grains"] = parent.r.size();
    inf["parent_size"] = parent.Lx;
    inf["parent_psi"] = parent.packing_fraction() * scale;
    inf["sampled"] = sel.sampled;
    inf["kept"] = sel.kept.size();
    inf["window_psi_mean"] = sel.mean_psi * scale;
    inf["window_psi_sd"] = sel.sd_psi * scale;
    inf["window_psi"] = w.psi * scale;
    inf["window_rank"] = chosen + 1;
    inf["windows_passed_over"] = passed_over;
    inf["window_origin"] = {w.origin.x(), w.origin.y()};
    inf["psd_mean_radius"] = psd.mean();
  }
  const bool lattice = sg.distribution == "square_lattice";
  Real h_min = 1e300;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    const int rings = rings_for(radii[i], r_mean, sg.rings);
    // A lattice's grains touch at their vertices as the seed's square packing does; the others
    // keep the area of their disk.
    const Real R = lattice ? radii[i] : area_preserving_radius(radii[i], rings);
    a.add(DeformableGrain::disk(centres[i], R, rings, sg.E, sg.nu, sg.density));
    h_min = std::min(h_min, R / rings);
  }
  a.contact_k = sg.contact_stiffness * sg.E;
  a.capture = 1.5 * h_min;
  a.mu = sg.mu;
  inf["grains"] = centres.size();
  inf["nodes"] = a.nodes();
  inf["elements"] = a.tri.size();
  inf["r_mean"] = r_mean;
  inf["size"] = a.Lx;
  inf["element_size_min"] = h_min;
  if (info) *info = inf;
  return a;
}

Eq3Check check_eq3(const std::vector<Real>& psi, const std::vector<Real>& n_v, const std::vector<Real>& a_total,
                   const std::vector<Real>& a_mean) {
  Eq3Check c;
  for (std::size_t k = 0; k + 1 < psi.size(); ++k) {
    const Real dpsi = psi[k + 1] - psi[k];
    if (!(dpsi > 0) || n_v[k] <= 0 || n_v[k + 1] <= 0) continue;
    const Real nm = 0.5 * (n_v[k] + n_v[k + 1]), am = 0.5 * (a_total[k] + a_total[k + 1]), mm = 0.5 * (a_mean[k] + a_mean[k + 1]);
    const Real rn = (n_v[k + 1] - n_v[k]) / dpsi / nm, ra = (a_total[k + 1] - a_total[k]) / dpsi / am,
               rm = (a_mean[k + 1] - a_mean[k]) / dpsi / mm;
    c.psi.push_back(0.5 * (psi[k] + psi[k + 1]));
    c.dpsi.push_back(dpsi);
    c.rate_N.push_back(rn);
    c.rate_A.push_back(ra);
    c.rate_a.push_back(rm);
    c.residual.push_back(rn - (ra - rm));
    const Real scale = std::max({std::abs(rn), std::abs(ra), std::abs(rm)});
    if (scale > 0) c.max_relative = std::max(c.max_relative, std::abs(rn - (ra - rm)) / scale);
    if (a_mean[k + 1] > a_mean[k]) ++c.a_v_increasing;
  }
  return c;
}

Eq4Fit fit_eq4(const Eq3Check& rates, const std::vector<Real>& psi, const std::vector<Real>& n_v, const std::vector<Real>& a_total,
               Real a_min, Real psi_th) {
  Eq4Fit f;
  // Per interval: N~ = r u - m with u = 1 - N_v / K at the interval's midpoint.
  std::vector<Real> u_pre, y_pre, u_post, y_post;
  std::size_t j = 0;
  for (std::size_t k = 0; k + 1 < psi.size() && j < rates.psi.size(); ++k) {
    if (std::abs(0.5 * (psi[k] + psi[k + 1]) - rates.psi[j]) > 1e-12) continue;
    const Real nm = 0.5 * (n_v[k] + n_v[k + 1]), K = 0.5 * (a_total[k] + a_total[k + 1]) / a_min;
    const Real u = K > 0 ? 1.0 - nm / K : 0.0;
    (rates.psi[j] <= psi_th ? u_pre : u_post).push_back(u);
    (rates.psi[j] <= psi_th ? y_pre : y_post).push_back(rates.rate_N[j]);
    ++j;
  }
  auto fit = [](const std::vector<Real>& u, const std::vector<Real>& y, Real& r, Real& m, Real& r2) {
    if (u.size() < 3) return false;
    Real c0 = 0, c1 = 0;
    if (!least_squares_line(u, y, c0, c1)) return false;
    r = c1;
    m = -c0;
    Real mean = 0, ss = 0, sr = 0;
    for (Real v : y) mean += v / y.size();
    for (std::size_t k = 0; k < y.size(); ++k) {
      ss += (y[k] - mean) * (y[k] - mean);
      sr += (y[k] - c0 - c1 * u[k]) * (y[k] - c0 - c1 * u[k]);
    }
    r2 = ss > 0 ? 1.0 - sr / ss : 1.0;
    return true;
  };
  f.pre = fit(u_pre, y_pre, f.r_pre, f.m_pre, f.r2_pre);
  f.post = fit(u_post, y_post, f.r_post, f.m_post, f.r2_post);
  return f;
}

namespace {

void write_grains_vtu(const std::string& path, const GrainAssembly& a, Real e_star) {
  VtuDocument doc;
  std::vector<double> xyz;
  for (const Vec3& p : a.x) {
    xyz.push_back(p.x());
    xyz.push_back(p.y());
    xyz.push_back(0.0);
  }
  doc.set_points(xyz);
  std::vector<std::int64_t> conn, off;
  std::vector<std::uint8_t> types;
  std::vector<double> syy, J;
  std::vector<std::int32_t> grain;
  for (std::size_t e = 0; e < a.tri.size(); ++e) {
    for (int k = 0; k < 3; ++k) conn.push_back(a.tri[e][k]);
    off.push_back(static_cast<std::int64_t>(conn.size()));
    types.push_back(5);  // VTK_TRIANGLE
    const auto& t = a.tri[e];
    const TriangleResult r = neo_hookean_triangle(a.material, a.ref[e], a.x[t[0]], a.x[t[1]], a.x[t[2]]);
    syy.push_back(r.stress[1] / e_star);
    J.push_back(r.J);
    grain.push_back(static_cast<std::int32_t>(a.grain_of[t[0]]));
  }
  doc.set_cells(conn, off, types);
  doc.cell_array("sigma_yy_over_E_star", "Float64", 1, syy.data(), syy.size() * sizeof(double));
  doc.cell_array("J", "Float64", 1, J.data(), J.size() * sizeof(double));
  doc.cell_array("grain", "Int32", 1, grain.data(), grain.size() * sizeof(std::int32_t));
  write_file_atomic(path, doc.str());
}

json histogram_json(const std::vector<Real>& v, Real lo, Real hi, int bins) {
  return {{"lo", lo}, {"hi", hi}, {"bins", bins}, {"density", density_histogram(v, lo, hi, bins)}};
}

// The void analysis of one state.
struct VoidState {
  std::size_t count = 0, screened = 0;
  Real total = 0, mean = 0, K = 0;
  std::vector<Real> sizes, aspect, orient;
};

VoidState analyse_state_voids(const std::vector<std::vector<Vec3>>& polys, Real Lx, Real Ly, const VoidOptions& vo, Real psi, int classes) {
  Box box;
  box.dim = 2;
  box.lo = Vec3::Zero();
  box.hi = Vec3(Lx, Ly, 1.0);
  box.periodic = {true, true, false};
  const VoidStats st = analyze_polygon_voids(polys, box, vo);
  VoidState v;
  v.count = st.count();
  v.screened = st.screened;
  v.total = st.total;
  v.mean = st.mean;
  for (const VoidShape& sh : st.voids) {
    v.sizes.push_back(sh.size);
    if (!sh.percolating) {
      v.aspect.push_back(sh.aspect_ratio);
      v.orient.push_back(sh.orientation_deg);
    }
  }
  v.K = v.count > 0 ? marshall_permeability(v.sizes, 1.0 - psi, classes) : 0.0;
  return v;
}

// The mechanical record of one state: measured by the run, or read back from its history.csv.
struct MechState {
  std::int64_t step = 0;
  Real delta = 0, sigma = 0, sigma_xx = 0, psi = 0, eps_p = 0, variance = 0;
  std::string tail;  // contacts, sliding, max_overlap_ratio, min_J, fire_iterations, max_force_ratio, converged
};

template <class Ar>
void archive(Ar& ar, VoidState& v) {
  ar(v.count, v.screened, v.total, v.mean, v.K, v.sizes, v.aspect, v.orient);
}
template <class Ar>
void archive(Ar& ar, MechState& m) {
  ar(m.step, m.delta, m.sigma, m.sigma_xx, m.psi, m.eps_p, m.variance, m.tail);
}

// The compaction's loop state (docs/checkpoints.md): the next state to relax, the path so far,
// and what of the assembly changes (the cell height, the nodes, the friction anchors; the
// grains' meshes are made again from the scenario).
struct CompactionLoop {
  std::int64_t step = 0;
  std::vector<MechState> M;
  std::vector<VoidState> V;
  std::vector<std::vector<std::vector<Vec3>>> P;
  std::string stop = "max_delta";
  std::int32_t unconverged = 0;
  Real worst_force = 0.0;
  std::string pdfs;
  std::vector<PvdSeries::Entry> pvd;
  Real Lx = 0, Ly = 0;
  std::vector<Vec3> x, v;
  std::vector<std::uint64_t> anchor_keys;  // sorted
  std::vector<GrainAssembly::Anchor> anchors;
  bool finished = false;  // the final checkpoint ([checkpoint] at_end): the path is complete
};
template <class Ar>
void archive(Ar& ar, CompactionLoop& L) {
  ar(L.step, L.M, L.V, L.P, L.stop, L.unconverged, L.worst_force, L.pdfs, L.pvd, L.Lx, L.Ly, L.x, L.v, L.anchor_keys,
     L.anchors, L.finished);
  if constexpr (Ar::kLoading)
    if (L.anchor_keys.size() != L.anchors.size()) ar.fail("friction anchors without their keys");
}

const std::vector<std::string>& history_columns() {
  static const std::vector<std::string> c = {"step", "delta_bar", "sigma_bar", "sigma_xx_bar", "psi", "eps_p", "N_v", "N_v_ratio",
                                             "A_v_fraction", "A_v_polygon_fraction", "a_v", "grain_stress_variance", "K_ratio",
                                             "screened", "contacts", "sliding", "max_overlap_ratio", "min_J", "fire_iterations",
                                             "max_force_ratio", "converged"};
  return c;
}
constexpr std::size_t kTailColumn = 14;  // history_columns()[14...]: the MechState's tail

std::string history_row(const MechState& m, const VoidState& v, Real N0, Real K0, Real grain_area, Real A_cell) {
  return fmt::format("{},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{},{}", m.step, m.delta, m.sigma,
                     m.sigma_xx, m.psi, m.eps_p, v.count, N0 > 0 ? v.count / N0 : 0.0, v.total / A_cell, 1.0 - m.psi,
                     v.mean / grain_area, m.variance, K0 > 0 ? v.K / K0 : 0.0, v.screened, m.tail);
}

std::string pdf_rows(std::int64_t step, Real psi, const VoidState& v, Real grain_area, int bins) {
  std::vector<Real> norm;
  for (Real x : v.sizes) norm.push_back(x / grain_area);
  const Real smax = norm.empty() ? 1.0 : *std::max_element(norm.begin(), norm.end());
  const Real amax = v.aspect.empty() ? 2.0 : std::max(2.0, *std::max_element(v.aspect.begin(), v.aspect.end()));
  std::string rows;
  for (const auto& [q, vals, lo, hi] : {std::tuple<const char*, const std::vector<Real>*, Real, Real>{"void_area", &norm, 0.0, smax},
                                        {"aspect_ratio", &v.aspect, 1.0, amax},
                                        {"orientation_deg", &v.orient, 0.0, 90.0}}) {
    const std::vector<Real> d = density_histogram(*vals, lo, hi, bins);
    for (int b = 0; b < bins; ++b)
      rows += fmt::format("{},{:.6g},{},{:.6g},{:.6g},{:.6g}\n", step, psi, q, lo + (hi - lo) * b / bins, lo + (hi - lo) * (b + 1) / bins, d[b]);
  }
  return rows;
}

// The analysis of the whole path into the summary: the void peak and psi_th, the Eq. (13) and
// (14) fits, the Eq. (3) check and the Eq. (4) fit, the grid convergence at the peak.
void summarise_path(json& s, const std::vector<MechState>& M, const std::vector<VoidState>& V,
                    const std::vector<std::vector<std::vector<Vec3>>>& polys, Real L0, Real Lx, const VoidOptions& vo,
                    const CompactionSpec& cp, Real grain_area, const std::string& stop) {
  std::vector<Real> delta, psi, sigma, nv, av, mean;
  for (const MechState& m : M) {
    delta.push_back(m.delta);
    psi.push_back(m.psi);
    sigma.push_back(m.sigma);
  }
  for (const VoidState& v : V) {
    nv.push_back(static_cast<Real>(v.count));
    av.push_back(v.total);
    mean.push_back(v.mean);
  }
  s["N_v0"] = nv.front();
  s["a_v0"] = mean.front() / grain_area;
  const VoidPeak peak = void_peak(psi, nv);
  s["psi_th"] = peak.psi_th;
  s["void_peak_ratio"] = peak.ratio;
  s["N_v_peak"] = nv[peak.index];
  s["delta_th"] = delta[peak.index];
  s["grain_stress_variance_at_psi_th"] = M[peak.index].variance;
  s.erase("notes");
  if (peak.index + 1 == nv.size() && stop != "no_voids")
    s["notes"] = json::array({"the void count was still rising at the last state: psi_th is a lower bound"});
  s.erase("eq13");
  s.erase("eq14");
  const Eq13Fit e13 = fit_eq13(delta, psi, psi.front());
  if (e13.valid) s["eq13"] = {{"alpha", e13.alpha}, {"n", e13.n}, {"r2", e13.r2}};
  // Eq. (14) on the loaded states (|sigma_bar| >= fit_sigma_min: not the first contacts of a
  // loose assembly, whose stresses are the relaxation's noise), broken at Delta_th of the void peak.
  std::vector<Real> d14, s14;
  for (std::size_t k = 0; k < delta.size(); ++k)
    if (delta[k] > 0 && sigma[k] >= cp.fit_sigma_min) {
      d14.push_back(delta[k]);
      s14.push_back(sigma[k]);
    }
  const Eq14Fit e14 = fit_eq14(d14, s14, delta[peak.index]);
  if (e14.valid)
    s["eq14"] = {{"S0", e14.S0}, {"beta0", e14.beta0}, {"S1", e14.S1}, {"beta1", e14.beta1}, {"delta_th", e14.delta_th}, {"rms_log", e14.rms_log}};
  const Eq3Check e3 = check_eq3(psi, nv, av, mean);
  s["eq3"] = {{"intervals", e3.psi.size()}, {"max_relative_residual", e3.max_relative}, {"a_v_increasing_intervals", e3.a_v_increasing}};
  const Eq4Fit e4 = fit_eq4(e3, psi, nv, av, cp.birth_death_a_min * grain_area, peak.psi_th);
  json j4 = {{"a_min", cp.birth_death_a_min}};
  if (e4.pre) j4.update({{"r_pre", e4.r_pre}, {"m_pre", e4.m_pre}, {"r2_pre", e4.r2_pre}});
  if (e4.post) j4.update({{"r_post", e4.r_post}, {"m_post", e4.m_post}, {"r2_post", e4.r2_post}});
  s["eq4"] = j4;
  // The grid convergence at the void peak: the count and area on grids twice as coarse and twice
  // as fine.
  json g = {{"cell", vo.cell}, {"cells_per_mean_radius", cp.void_resolution}, {"a_min", vo.a_min}, {"screen_a_min", cp.screen_a_min},
            {"connectivity", vo.connectivity}, {"N_v", nv[peak.index]}, {"A_v", av[peak.index]}};
  for (const auto& [name, f] : {std::pair<const char*, Real>{"coarse", 2.0}, {"fine", 0.5}}) {
    VoidOptions o = vo;
    o.cell = vo.cell * f;
    const VoidState st = analyse_state_voids(polys[peak.index], Lx, L0 * (1.0 - delta[peak.index]), o, psi[peak.index], cp.permeability_classes);
    g[name] = {{"cell", o.cell}, {"N_v", st.count}, {"A_v", st.total}, {"A_v_change", av[peak.index] > 0 ? st.total / av[peak.index] - 1.0 : 0.0}};
  }
  s["void_grid"] = g;
  std::vector<Real> initial;
  for (Real x : V.front().sizes) initial.push_back(x / grain_area);
  s["pdf_initial_void_area"] = histogram_json(initial, 0.0, 1.0, cp.pdf_bins);
}

VoidOptions void_options(const CompactionSpec& cp, Real r_mean) {
  VoidOptions vo;
  vo.cell = r_mean / cp.void_resolution;
  vo.connectivity = cp.connectivity;
  vo.a_min = cp.screen_a_min * kPi * r_mean * r_mean;
  return vo;
}

}  // namespace

json run_soft_grain_compaction(const Scenario& sc, const RunOptions& opt) {
  const auto t_begin = std::chrono::steady_clock::now();
  const SoftGrainsSpec& sg = *sc.soft_grains;
  const CompactionSpec& cp = *sc.compaction;
  json sve;
  GrainAssembly a = make_soft_assembly(sg, sc.seed, &sve);
  const Real L0 = a.Ly;
  const Real e_star = sg.E / (1.0 - sg.nu * sg.nu);
  const Real r_mean = sve["r_mean"].get<Real>();
  const Real grain_area = kPi * r_mean * r_mean;  // the unit of the void areas
  Real grains_area0 = 0;
  for (const auto& poly : a.polygons()) grains_area0 += polygon_area(poly);
  const VoidOptions vo = void_options(cp, r_mean);

  const bool out = opt.write_outputs;
  RunCheckpoints ck(sc, opt, "compaction");
  RunOutputs outputs(opt.out_dir, out, false, ck.outputs_state());
  if (out) {
    if (sc.snapshots) fs::create_directories(opt.out_dir + "/snapshots");
    outputs.history_header(history_columns());
  }
  PvdSeries pvd(opt.out_dir + "/snapshots/grains.pvd");
  const Real tol = cp.force_tolerance * sg.E * r_mean;
  // A checkpoint holds no particle system: `clock` carries only the state count as its step.
  System clock;
  CompactionLoop L;
  L.pdfs = "step,psi,quantity,bin_lo,bin_hi,density\n";
  if (ck.resuming()) {
    ck.restore(clock, L);
    if (L.x.size() != a.x.size() || L.v.size() != a.v.size())
      throw InputError(Diagnostic{opt.restart_file.empty() ? opt.out_dir : opt.restart_file, 0, 0, "", "",
                                  fmt::format("the checkpoint's assembly has {} nodes, this scenario's {}", L.x.size(), a.x.size())});
    a.Lx = L.Lx;
    a.Ly = L.Ly;
    a.x = L.x;
    a.v = L.v;
    a.anchors.clear();
    for (std::size_t k = 0; k < L.anchors.size(); ++k) a.anchors.emplace(L.anchor_keys[k], L.anchors[k]);
    pvd.entries() = L.pvd;
  }
  ck.accept_stop_requests();
  auto save = [&](std::int64_t next_step) {
    L.step = next_step;
    L.Lx = a.Lx;
    L.Ly = a.Ly;
    L.x = a.x;
    L.v = a.v;
    L.anchor_keys.clear();
    for (const auto& kv : a.anchors) L.anchor_keys.push_back(kv.first);
    std::sort(L.anchor_keys.begin(), L.anchor_keys.end());
    L.anchors.clear();
    for (std::uint64_t key : L.anchor_keys) L.anchors.push_back(a.anchors.at(key));
    L.pvd = pvd.entries();
    clock.step = next_step;
  };
  std::vector<MechState>& M = L.M;
  std::vector<VoidState>& V = L.V;
  std::vector<std::vector<std::vector<Vec3>>>& P = L.P;
  std::string& stop = L.stop;
  std::string& pdfs = L.pdfs;
  std::int32_t& unconverged = L.unconverged;
  Real& worst_force = L.worst_force;

  for (std::int64_t step = L.step; !L.finished; ++step) {
    const Real delta = 1.0 - a.Ly / L0;
    FireResult res;
    res.converged = true;
    if (step > 0) {
      res = a.relax(tol, cp.max_iterations);
      if (!(a.min_J() > 0.0))
        throw RunError(fmt::format("compaction step {} (Delta_bar {:.4f}): a grain element inverted; lower compaction.increment "
                                   "or raise soft_grains.rings",
                                   step, delta));
      if (!res.converged) {
        ++unconverged;
        worst_force = std::max(worst_force, res.max_force / tol);
      }
    } else {
      a.compute_forces();
    }
    const Real psi = a.packing_fraction();
    if (step % cp.analyse_every == 0 || psi >= cp.end_psi) {
      const auto polys = a.polygons();
      const auto s = a.mean_stress();
      const std::vector<Real> gs = a.grain_stress_yy();
      Real gm = 0, gv = 0;
      for (Real v : gs) gm += v / e_star / gs.size();
      for (Real v : gs) gv += (v / e_star - gm) * (v / e_star - gm) / gs.size();
      Real grains_area = 0;
      for (const auto& poly : polys) grains_area += polygon_area(poly);
      MechState m;
      m.step = step;
      m.delta = delta;
      m.sigma = -s[1] / e_star;
      m.sigma_xx = -s[0] / e_star;
      m.psi = psi;
      m.eps_p = std::abs(grains_area / grains_area0 - 1.0);
      m.variance = gv;
      m.tail = fmt::format("{},{},{:.6g},{:.6g},{},{:.4g},{}", a.contacts, a.sliding, a.max_overlap / a.capture, a.min_J(), res.iterations,
                           res.max_force / tol, res.converged ? 1 : 0);
      const VoidState v = analyse_state_voids(polys, a.Lx, a.Ly, vo, psi, cp.permeability_classes);
      M.push_back(m);
      V.push_back(v);
      P.push_back(polys);
      if (out) {
        outputs.history_row(history_row(m, v, static_cast<Real>(V.front().count), V.front().K, grain_area, a.Lx * a.Ly));
        if (sc.snapshots) {
          const std::string name = fmt::format("grains_{}.vtu", step);
          write_grains_vtu(opt.out_dir + "/snapshots/" + name, a, e_star);
          pvd.add(delta, {name});
        }
        pdfs += pdf_rows(step, psi, v, grain_area, cp.pdf_bins);
      }
      if (sc.progress == "on")
        std::fprintf(stderr, "[grainlab] step %lld  Delta %.4f  psi %.4f  sigma %.4g  N_v %zu  iterations %d\n",
                     static_cast<long long>(step), delta, psi, m.sigma, v.count, res.iterations);
    }
    if (!V.empty() && V.back().count == 0 && step > 0) {  // every void closed (or below a_min)
      stop = "no_voids";
      break;
    }
    if (psi >= cp.end_psi) {
      stop = "end_psi";
      break;
    }
    const Real next = delta + cp.increment;
    if (next > cp.max_delta + 1e-12) break;
    a.compress_to(L0 * (1.0 - next));
    // Between two states: the next one's compression applied, not yet relaxed.
    clock.step = step + 1;
    if (ck.due(clock)) {
      save(step + 1);
      ck.write_loop(clock, outputs, L);
    }
  }

  json s = summary_header(sc, 2);
  s["model"] = "soft_grain_compaction";
  s["distribution"] = sg.distribution;
  s["realisation"] = sg.realisation;
  s["E"] = sg.E;
  s["nu"] = sg.nu;
  s["E_star"] = e_star;
  s["mu"] = sg.mu;
  s["sve"] = sve;
  s["grains"] = sve["grains"];
  s["particles"] = a.nodes();
  s["l_sve"] = L0;
  s["psi0"] = M.front().psi;
  s["psi_final"] = M.back().psi;
  s["delta_final"] = M.back().delta;
  s["sigma_bar_final"] = M.back().sigma;
  s["states"] = M.size();
  s["steps"] = static_cast<long long>(std::lround(M.back().delta / cp.increment));  // increments applied
  s["stop_reason"] = stop;
  s["unconverged_states"] = unconverged;
  if (unconverged) {
    s["worst_force_ratio"] = worst_force;
    std::fprintf(stderr, "grainlab: warning: %d states did not reach compaction.force_tolerance within compaction.max_iterations "
                         "(largest force %.3g times the tolerance)\n", unconverged, worst_force);
  }
  summarise_path(s, M, V, P, L0, a.Lx, vo, cp, grain_area, stop);
  add_timing(s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t_begin).count(), static_cast<std::int64_t>(M.size()),
             a.nodes(), t_begin);
  if (ck.resuming()) s["resumed_from_step"] = ck.resume_point().header.step;
  if (ck.at_end() && !L.finished) {
    L.finished = true;
    save(M.back().step + 1);
    ck.write_loop(clock, outputs, L);
  }
  if (out) write_file_atomic(opt.out_dir + "/void_pdfs.csv", pdfs);
  outputs.finish(s, sc);
  return s;
}

std::vector<std::vector<Vec3>> grain_polygons(const VtuGrid& g, const std::string& file) {
  const VtuArray* grain = g.cell("grain");
  if (!grain || grain->values.size() != g.num_cells())
    throw InputError(Diagnostic{file, 0, 0, "grain", "", "not a soft-grain snapshot (no cell array `grain`)"});
  std::map<std::pair<std::int64_t, std::int64_t>, int> uses;
  for (std::size_t c = 0; c < g.num_cells(); ++c) {
    const auto [b, e] = g.cell_range(c);
    if (e - b != 3) throw InputError(Diagnostic{file, 0, 0, "cells", "", "a soft-grain snapshot holds triangles only"});
    for (int k = 0; k < 3; ++k) {
      const std::int64_t p = g.connectivity[b + k], q = g.connectivity[b + (k + 1) % 3];
      ++uses[{std::min(p, q), std::max(p, q)}];
    }
  }
  std::map<int, std::map<std::int64_t, std::int64_t>> next;  // grain -> boundary edge p -> q
  for (std::size_t c = 0; c < g.num_cells(); ++c) {
    const auto [b, e] = g.cell_range(c);
    for (int k = 0; k < 3; ++k) {
      const std::int64_t p = g.connectivity[b + k], q = g.connectivity[b + (k + 1) % 3];
      if (uses[{std::min(p, q), std::max(p, q)}] == 1) next[static_cast<int>(grain->values[c])][p] = q;
    }
  }
  std::vector<std::vector<Vec3>> polys;
  for (const auto& [gr, edges] : next) {
    std::vector<Vec3> poly;
    std::int64_t p = edges.begin()->first;
    for (std::size_t k = 0; k <= edges.size(); ++k) {
      poly.emplace_back(g.points[3 * p], g.points[3 * p + 1], 0.0);
      const auto it = edges.find(p);
      if (it == edges.end())
        throw InputError(Diagnostic{file, 0, 0, "cells", "", fmt::format("grain {}'s boundary is not a closed loop", gr)});
      p = it->second;
      if (p == edges.begin()->first) break;
    }
    polys.push_back(std::move(poly));
  }
  return polys;
}

void wrap_polygons(std::vector<std::vector<Vec3>>& polys, Real Lx, Real Ly) {
  for (auto& poly : polys) {
    if (poly.empty()) continue;
    const Vec3 shift(Lx * std::floor(poly[0].x() / Lx), Ly * std::floor(poly[0].y() / Ly), 0.0);
    for (Vec3& p : poly) p -= shift;
  }
}

json reanalyse_compaction(const std::string& dir, const std::vector<Override>& overrides) {
  static const std::vector<std::string> allowed = {"compaction.void_resolution", "compaction.connectivity", "compaction.screen_a_min",
                                                   "compaction.birth_death_a_min", "compaction.permeability_classes", "compaction.pdf_bins",
                                                   "compaction.fit_sigma_min"};
  for (const Override& o : overrides)
    if (std::find(allowed.begin(), allowed.end(), o.key) == allowed.end())
      throw InputError(Diagnostic{"--set", 0, 0, o.key, o.value,
                                  "only the void analysis and fit keys can change after the run: compaction.void_resolution, "
                                  "connectivity, screen_a_min, birth_death_a_min, permeability_classes, pdf_bins, fit_sigma_min"});
  const std::string summary_file = dir + "/summary.json";
  json s;
  try {
    s = json::parse(read_or_refuse(summary_file, "summary.json"));
  } catch (const json::exception& e) {
    throw InputError(Diagnostic{summary_file, 0, 0, "", "", std::string("not JSON: ") + e.what()});
  }
  if (s.value("model", std::string()) != "soft_grain_compaction")
    throw InputError(Diagnostic{summary_file, 0, 0, "model", s.value("model", std::string()), "not a soft-grain compaction run"});
  if (!s.contains("l_sve") || !s["l_sve"].is_number() || !s.contains("sve") || !s["sve"].contains("r_mean") || !s["sve"]["r_mean"].is_number())
    throw InputError(Diagnostic{summary_file, 0, 0, "l_sve, sve.r_mean", "", "missing: the summary of an incomplete or older run"});
  // The run's own scenario (as it ran), with the new analysis settings.
  const Scenario sc = parse_scenario(read_or_refuse(dir + "/scenario.toml", "scenario.toml"), dir + "/scenario.toml", overrides);
  if (!sc.compaction) throw InputError(Diagnostic{dir + "/scenario.toml", 0, 0, "compaction", "", "missing"});
  const CompactionSpec& cp = *sc.compaction;
  const CsvTable h = read_csv(dir + "/history.csv");
  for (const std::string& c : history_columns())
    if (h.column(c) < 0) throw InputError(Diagnostic{dir + "/history.csv", 1, 0, c, "", "missing column: not a compaction history"});
  const Real L0 = s["l_sve"].get<Real>(), r_mean = s["sve"]["r_mean"].get<Real>(), grain_area = kPi * r_mean * r_mean;
  const VoidOptions vo = void_options(cp, r_mean);
  std::vector<MechState> M;
  std::vector<VoidState> V;
  std::vector<std::vector<std::vector<Vec3>>> P;
  std::string rows, pdfs = "step,psi,quantity,bin_lo,bin_hi,density\n";
  for (std::size_t r = 0; r < h.rows.size(); ++r) {
    auto at = [&](const char* c) { return h.rows[r][static_cast<std::size_t>(h.column(c))]; };
    MechState m;
    m.step = static_cast<std::int64_t>(at("step"));
    m.delta = at("delta_bar");
    m.sigma = at("sigma_bar");
    m.sigma_xx = at("sigma_xx_bar");
    m.psi = at("psi");
    m.eps_p = at("eps_p");
    m.variance = at("grain_stress_variance");
    for (std::size_t c = kTailColumn; c < history_columns().size(); ++c)
      m.tail += fmt::format("{}{:.10g}", c == kTailColumn ? "" : ",", at(history_columns()[c].c_str()));
    const std::string snap = fmt::format("{}/snapshots/grains_{}.vtu", dir, m.step);
    auto polys = grain_polygons(read_vtu(snap), snap);
    wrap_polygons(polys, L0, L0 * (1.0 - m.delta));
    const VoidState v = analyse_state_voids(polys, L0, L0 * (1.0 - m.delta), vo, m.psi, cp.permeability_classes);
    M.push_back(m);
    V.push_back(v);
    P.push_back(polys);
    rows += history_row(m, v, static_cast<Real>(V.front().count), V.front().K, grain_area, L0 * L0 * (1.0 - m.delta)) + "\n";
    pdfs += pdf_rows(m.step, m.psi, v, grain_area, cp.pdf_bins);
  }
  if (M.empty()) throw InputError(Diagnostic{dir + "/history.csv", 0, 0, "", "", "no states"});
  std::string header;
  for (const std::string& c : history_columns()) header += (header.empty() ? "" : ",") + c;
  summarise_path(s, M, V, P, L0, L0, vo, cp, grain_area, s.value("stop_reason", std::string()));
  json re = json::object();
  for (const Override& o : overrides) re[o.key] = o.value;
  s["reanalysed"] = re;
  write_file_atomic(dir + "/history.csv", header + "\n" + rows);
  write_file_atomic(dir + "/void_pdfs.csv", pdfs);
  write_file_atomic(dir + "/summary.json", s.dump(2) + "\n");
  try {
    write_report(dir);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainlab: warning: report.html not rewritten (%s)\n", e.what());
  }
  return s;
}

json aggregate_compaction_cases(const json& cases, const std::string& sweep_dir) {
  std::map<std::string, std::vector<std::string>> groups;  // parameters -> case folders
  std::map<std::string, json> group_parameters;
  for (const json& c : cases) {
    if (c.value("model", "") != "soft_grain_compaction") continue;
    std::string g;
    json params = json::object();
    for (auto it = c["parameters"].begin(); it != c["parameters"].end(); ++it)
      if (it.key() != "soft_grains.realisation" && it.key() != "scenario.seed") {
        g += it.key() + "=" + it.value().get<std::string>() + " ";
        params[it.key()] = it.value();
      }
    groups[g].push_back(c["folder"].get<std::string>());
    group_parameters[g] = params;
  }
  json out = json::array();
  int index = 0;
  for (const auto& [g, folders] : groups) {
    std::vector<json> sums;
    std::vector<CsvTable> hist;
    for (const std::string& f : folders) {
      std::ifstream in(sweep_dir + "/" + f + "/summary.json");
      json s;
      in >> s;
      sums.push_back(s);
      hist.push_back(read_csv(sweep_dir + "/" + f + "/history.csv"));
    }
    json j;
    j["parameters"] = group_parameters[g];
    j["realisations"] = folders.size();
    j["cases"] = folders;
    // Mean and (sample) standard deviation of a summary value over the realisations.
    auto stat = [&](const std::vector<std::string>& path) {
      std::vector<Real> v;
      for (const json& s : sums) {
        const json* p = &s;
        for (const std::string& k : path) {
          if (!p->contains(k)) {
            p = nullptr;
            break;
          }
          p = &(*p)[k];
        }
        if (p && p->is_number()) v.push_back(p->get<Real>());
      }
      Real m = 0, sd = 0;
      for (Real x : v) m += x / v.size();
      for (Real x : v) sd += v.size() > 1 ? (x - m) * (x - m) / (v.size() - 1) : 0.0;
      return json{{"mean", m}, {"sd", std::sqrt(sd)}, {"n", v.size()}};
    };
    for (const char* k : {"psi0", "psi_th", "void_peak_ratio", "N_v0", "N_v_peak", "delta_th", "psi_final", "grains"}) j[k] = stat({k});
    for (const char* k : {"alpha", "n"}) j["eq13"][k] = stat({"eq13", k});
    for (const char* k : {"S0", "beta0", "S1", "beta1", "delta_th"}) j["eq14"][k] = stat({"eq14", k});
    // Appendix A: each realisation's psi, |sigma_bar| and N_v / N_v^0 at common Delta_bar
    // (PCHIP), averaged; the common range is that of the shortest realisation.
    Real d_end = 1e300, d_step = 1e300;
    for (const CsvTable& h : hist) {
      const auto d = h.values("delta_bar");
      if (d.size() < 2) {
        d_end = 0;
        continue;
      }
      d_end = std::min(d_end, d.back());
      d_step = std::min(d_step, (d.back() - d.front()) / (d.size() - 1));
    }
    if (d_end > 0 && d_end < 1e300) {
      const int m = std::max(2, static_cast<int>(std::lround(4.0 * d_end / d_step)) + 1);  // 4 per increment
      std::vector<Real> grid(m);
      for (int k = 0; k < m; ++k) grid[k] = d_end * k / (m - 1);
      std::string csv = "delta_bar";
      const char* cols[] = {"psi", "sigma_bar", "N_v_ratio", "A_v_fraction", "K_ratio"};
      for (const char* c : cols) csv += fmt::format(",{0}_mean,{0}_sd", c);
      csv += "\n";
      std::vector<std::vector<std::vector<Real>>> at(std::size(cols));  // column, realisation, grid
      for (std::size_t c = 0; c < std::size(cols); ++c)
        for (const CsvTable& h : hist) at[c].push_back(pchip(h.values("delta_bar"), h.values(cols[c]), grid));
      for (int k = 0; k < m; ++k) {
        csv += fmt::format("{:.6g}", grid[k]);
        for (std::size_t c = 0; c < std::size(cols); ++c) {
          Real mean = 0, sd = 0;
          const std::size_t n = at[c].size();
          for (const auto& r : at[c]) mean += r[k] / n;
          for (const auto& r : at[c]) sd += n > 1 ? (r[k] - mean) * (r[k] - mean) / (n - 1) : 0.0;
          csv += fmt::format(",{:.8g},{:.4g}", mean, std::sqrt(sd));
        }
        csv += "\n";
      }
      const std::string name = fmt::format("compaction_group{}.csv", index);
      write_file_atomic(sweep_dir + "/" + name, csv);
      j["curves"] = name;
    }
    out.push_back(j);
    ++index;
  }
  return out;
}

}  // namespace grainlab
