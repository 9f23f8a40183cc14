#include "lab/compression.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "io/specimen.hpp"
#include "io/vtu.hpp"
#include "lab/genesis_run.hpp"
#include "lab/outputs.hpp"
#include "measure/regions.hpp"

namespace grainlab {

namespace fs = std::filesystem;

Mat3 fit_displacement_gradient(const std::vector<Vec3>& x_ref, const std::vector<Vec3>& x_now, int dim) {
  Mat3 G = Mat3::Zero();
  const std::size_t n = x_ref.size();
  if (n < static_cast<std::size_t>(dim) + 1) return G;
  Vec3 mr = Vec3::Zero(), mu = Vec3::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    mr += x_ref[k];
    mu += x_now[k] - x_ref[k];
  }
  mr /= static_cast<Real>(n);
  mu /= static_cast<Real>(n);
  Mat3 xx = Mat3::Zero(), ux = Mat3::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 dx = x_ref[k] - mr, du = x_now[k] - x_ref[k] - mu;
    xx += dx * dx.transpose();
    ux += du * dx.transpose();
  }
  if (dim == 2) {
    const Eigen::Matrix2d a = xx.topLeftCorner<2, 2>(), b = ux.topLeftCorner<2, 2>();
    G.topLeftCorner<2, 2>() = b * a.inverse();
  } else {
    G = ux * xx.inverse();
  }
  return G;
}

namespace {

// Measurement-based stress (tension positive) of the grains whose centres are in the region:
// sigma = (1 - n) / (sum of their volumes) x sum over them and their contacts of
// (x_c - x_p) (x) F_c, F_c the contact force on the grain, n the region's porosity (seed 000,
// Table 8: PFC's measurement stress).
Mat3 region_stress(const System& sys, const std::vector<char>& member, Real porosity) {
  const auto& P = sys.particles;
  Mat3 sum = Mat3::Zero();
  Real vol = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i)
    if (member[i]) vol += grain_volume(P.radius[i], sys.dim);
  auto add = [&](std::uint32_t p, const Vec3& xc, const Vec3& f) {
    if (member[p]) sum += (xc - P.x[p]) * f.transpose();
  };
  for (const PairRecord& c : sys.active_pairs()) {
    const Vec3 xj = P.x[c.j] + sys.pair_shift(c.pair);
    const Vec3 d = xj - P.x[c.i];
    const Real dist = d.norm();
    const Vec3 n = d / dist;
    const Real overlap = P.radius[c.i] + P.radius[c.j] - dist;
    const Vec3 xc = P.x[c.i] + (P.radius[c.i] - 0.5 * overlap) * n;
    add(c.j, xc - sys.pair_shift(c.pair), c.force);
    add(c.i, xc, -c.force);
  }
  visit_interfaces(sys.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k) {
      if (set.state[k].flags & kInterfaceDead) continue;
      const std::uint32_t i = set.links.i[k], j = set.links.j[k];
      const Vec3 shift = sys.interface_shift(k);
      const Vec3 d = P.x[j] + shift - P.x[i];
      const Real dist = d.norm();
      const Vec3 n = d / dist;
      const Real gap = dist - P.radius[i] - P.radius[j];
      const Vec3 xc = P.x[i] + (P.radius[i] + 0.5 * gap) * n;
      add(i, xc, set.f[k]);
      add(j, xc - shift, -set.f[k]);
    }
  });
  for (const WallContacts& wc : sys.wall_contacts())
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e]) add(wc.idx[e], wc.c[e], wc.f[e]);
  return vol > 0 ? Mat3((1.0 - porosity) / vol * sum) : Mat3(Mat3::Zero());
}

struct Setup {
  int shape = 0;          // specimen shape: 0 cuboid / rectangle, 1 cylinder
  Real emod = 0.0;        // platen and radial-wall E* (the vessel's)
  Real h0 = 0.0;          // initial specimen height (m)
  Real width0 = 0.0;      // initial width (cylinder: diameter) (m)
  Real depth0 = 0.0;      // initial depth (3D cuboid) (m)
  int axis = 2;           // axial direction: z in 3D, y in 2D
  std::vector<std::size_t> platen, radial;  // wall indices
};

// Sum of normal contact forces on a wall.
Real wall_normal_force(const System& sys, std::size_t w) {
  Real f = 0.0;
  const auto& wc = sys.wall_contacts();
  if (w >= wc.size()) return 0.0;
  for (std::size_t e = 0; e < wc[w].idx.size(); ++e)
    if (wc[w].active[e]) f += wc[w].fn[e];
  return f;
}
int wall_contacts_of(const System& sys, std::size_t w) {
  int n = 0;
  const auto& wc = sys.wall_contacts();
  if (w >= wc.size()) return 0;
  for (std::size_t e = 0; e < wc[w].idx.size(); ++e) n += wc[w].active[e] ? 1 : 0;
  return n;
}

struct Measure {
  Real h = 0.0, width = 0.0, depth = 0.0;  // current specimen dimensions from the walls (m)
  Real sigma_a = 0.0, sigma_r = 0.0;       // compression positive (Pa)
  Real area = 0.0;                         // axial loading area (m^2; 2D: width x 1)
};

Measure measure(const System& sys, const Setup& st, int dim) {
  Measure m;
  const auto& W = sys.walls;
  const int ax = st.axis;
  m.h = W[st.platen[1]].point[ax] - W[st.platen[0]].point[ax];
  if (st.radial.empty()) {
    m.width = st.width0;
    m.depth = st.depth0;
  } else if (st.shape == 1) {
    m.width = m.depth = 2.0 * W[st.radial[0]].radius;
  } else {
    m.width = W[st.radial[1]].point.x() - W[st.radial[0]].point.x();
    m.depth = dim == 3 ? W[st.radial[3]].point.y() - W[st.radial[2]].point.y() : 1.0;
  }
  m.area = dim == 2 ? m.width : st.shape == 1 ? 0.25 * kPi * m.width * m.width : m.width * m.depth;
  m.sigma_a = 0.5 * (wall_normal_force(sys, st.platen[0]) + wall_normal_force(sys, st.platen[1])) / m.area;
  if (!st.radial.empty()) {
    if (st.shape == 1) {
      m.sigma_r = wall_normal_force(sys, st.radial[0]) / (kPi * m.width * m.h);
    } else {
      Real s = 0.0;
      for (std::size_t k = 0; k < st.radial.size(); ++k) {
        const Real a = k < 2 ? m.h * m.depth : m.h * m.width;  // x walls: h x depth; y walls: h x width
        s += wall_normal_force(sys, st.radial[k]) / a;
      }
      m.sigma_r = s / static_cast<Real>(st.radial.size());
    }
  }
  return m;
}

// Servo velocity (inward positive) of a wall holding `target` against `sigma`.
Real servo(const System& sys, std::size_t w, Real area, Real sigma, Real target, Real kn, Real vlim) {
  const int nc = wall_contacts_of(sys, w);
  if (nc == 0) return target > 0 ? vlim : 0.0;
  const Real gain = 0.5 * area / (kn * nc * sys.integration.dt);  // PFC servo, relaxation factor 0.5
  return std::clamp(gain * (target - sigma), -vlim, vlim);
}

void set_wall_inward_velocity(Wall& w, Real v) {
  if (w.type == WallType::Plane) w.velocity = v * w.normal;
  else w.radial_velocity = -v;
}

Setup make_walls(System& sys, const nlohmann::json& vessel, int test_type, const std::string& file) {
  Setup st;
  const int dim = sys.dim;
  st.axis = dim == 3 ? 2 : 1;
  st.shape = dim == 3 ? vessel.value("mv_shape", 0) : 0;
  if (st.shape == 2)
    throw InputError(Diagnostic{file, 0, 0, "specimen", "", "a spherical specimen cannot be tested in compression; make a cylinder or a cuboid"});
  st.emod = vessel.value("mv_emod", 0.0);
  if (!(st.emod > 0))
    throw InputError(Diagnostic{file, 0, 0, "specimen", "", "the specimen file has no vessel modulus (mv_emod) for the platens"});
  const auto& P = sys.particles;
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  Real rad = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    lo = lo.cwiseMin(P.x[i] - Vec3::Constant(P.radius[i]));
    hi = hi.cwiseMax(P.x[i] + Vec3::Constant(P.radius[i]));
    rad = std::max(rad, std::hypot(P.x[i].x(), P.x[i].y()) + P.radius[i]);
  }
  const WallMaterial wm{st.emod, 1.0, 0.0, 0.0, 0.0};
  auto plane = [&](const Vec3& p, const Vec3& n, const char* name) {
    sys.walls.push_back(Wall::plane(name, static_cast<Gid>(sys.walls.size()), p, n, wm));
    return sys.walls.size() - 1;
  };
  sys.walls.clear();
  Vec3 e = Vec3::Zero();
  e[st.axis] = 1.0;
  Vec3 c = 0.5 * (lo + hi);
  st.platen.push_back(plane(c - (c[st.axis] - lo[st.axis]) * e, e, "platen-"));
  st.platen.push_back(plane(c + (hi[st.axis] - c[st.axis]) * e, -e, "platen+"));
  st.h0 = hi[st.axis] - lo[st.axis];
  st.width0 = st.shape == 1 ? 2.0 * rad : hi.x() - lo.x();
  st.depth0 = dim == 3 ? (st.shape == 1 ? 2.0 * rad : hi.y() - lo.y()) : 1.0;
  if (test_type != 1) {
    if (st.shape == 1) {
      Wall cw;
      cw.name = "radial";
      cw.gid = static_cast<Gid>(sys.walls.size());
      cw.type = WallType::Cylinder;
      cw.axis = Vec3::UnitZ();
      cw.point = Vec3(0, 0, lo.z() - 0.5 * st.h0);
      cw.height = 2.0 * st.h0;
      cw.radius = rad;
      cw.material = wm;
      sys.walls.push_back(cw);
      st.radial.push_back(sys.walls.size() - 1);
    } else {
      st.radial.push_back(plane(Vec3(lo.x(), c.y(), c.z()), Vec3::UnitX(), "x-"));
      st.radial.push_back(plane(Vec3(hi.x(), c.y(), c.z()), -Vec3::UnitX(), "x+"));
      if (dim == 3) {
        st.radial.push_back(plane(Vec3(c.x(), lo.y(), c.z()), Vec3::UnitY(), "y-"));
        st.radial.push_back(plane(Vec3(c.x(), hi.y(), c.z()), -Vec3::UnitY(), "y+"));
      }
    }
  }
  return st;
}

}  // namespace

nlohmann::json run_compression(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  const CompressionSpec& ct = *sc.compression;
  // The specimen: made now by its genesis scenario (outputs in <out>/genesis), or loaded.
  std::string specimen_path = ct.specimen_file;
  nlohmann::json genesis_summary;
  if (!ct.genesis_file.empty()) {
    const Scenario g = load_scenario(ct.genesis_file);
    if (!g.genesis)
      throw InputError(Diagnostic{sc.file, 0, 0, "specimen.genesis", ct.genesis_file, "is not a material-genesis scenario ([material])"});
    RunOptions gopt = opt;
    gopt.out_dir = opt.out_dir + "/genesis";
    gopt.write_outputs = true;
    genesis_summary = run_material_genesis(g, gopt, nullptr);
    specimen_path = gopt.out_dir + "/" + genesis_summary["specimen_file"].get<std::string>();
  }
  nlohmann::json meta;
  System sys = read_specimen(specimen_path, &meta);
  const int dim = sys.dim;
  if (dim != sc.dim)
    throw InputError(Diagnostic{sc.file, 0, 0, "scenario.dimension", std::to_string(sc.dim),
                                fmt::format("the specimen is {}D", dim)});
  if (!meta.contains("vessel"))
    throw InputError(Diagnostic{specimen_path, 0, 0, "", "", "the specimen file does not say which vessel made it"});
  Setup st = make_walls(sys, meta["vessel"], ct.test_type, sc.file);
  Real d_mean = 0.0;
  for (Real r : sys.particles.radius) d_mean += 2.0 * r;
  d_mean /= static_cast<Real>(sys.particles.size());
  sys.neighbor.skin = 0.2 * d_mean;
  sys.build_neighbors();
  sys.integration.dt = sc.safety * sys.critical_time_step();
  sys.start();
  const Real dt = sys.integration.dt;
  const int ax = st.axis;
  const Real kn_wall = LinearContact::stiffness(LinearContact::Params{st.emod, 1, 0, 0, 0}, 0.5 * d_mean, 0.0, dim).kn;
  const Real vlim = ct.v_limit > 0 ? ct.v_limit : 10.0 * st.h0 * ct.e_rate;

  RunOutputs out(opt.out_dir, opt.write_outputs, sc.snapshots);
  out.history_header({"step", "time", "phase", "axial_strain", "radial_strain", "volumetric_strain", "axial_stress",
                      "radial_stress", "deviator_stress", "mean_stress", "ratio", "cracks_tensile", "cracks_shear"});
  const bool progress = sc.progress == "on" || (sc.progress == "auto" && ::isatty(2));
  std::size_t cracks_t = 0, cracks_s = 0;
  std::string break_rows;
  std::vector<CrackShape> crack_shapes;
  auto collect_breaks = [&](Real axial_strain) {
    for (const InterfaceBreak& b : sys.interface_breaks()) {
      (b.mode == kInterfaceBrokeTension ? cracks_t : cracks_s)++;
      visit_interfaces(sys.interfaces, [&](const auto& set) {
        using Law = typename std::decay_t<decltype(set)>::LawType;
        const std::uint32_t i = set.links.i[b.entry], j = set.links.j[b.entry];
        const Vec3 xi = sys.particles.x[i], xj = sys.particles.x[j] + sys.interface_shift(b.entry);
        const Vec3 n = (xj - xi).normalized();
        const Real gap = (xj - xi).norm() - sys.particles.radius[i] - sys.particles.radius[j];
        const Vec3 xc = xi + (sys.particles.radius[i] + 0.5 * gap) * n;
        const Vec3 x0 = 0.5 * (sys.particles.x0[i] + sys.particles.x0[j]);
        Real size = std::min(sys.particles.radius[i], sys.particles.radius[j]);
        if constexpr (std::is_same_v<Law, FlatJoint>) size = set.state[b.entry].rbar;
        std::uint8_t law = 0;
        if constexpr (std::is_same_v<Law, ParallelBond>) law = 1;
        if constexpr (std::is_same_v<Law, SoftBond>) law = 2;
        if constexpr (std::is_same_v<Law, FlatJoint>) law = 3;
        crack_shapes.push_back({xc, n, size, static_cast<std::uint8_t>(b.mode == kInterfaceBrokeTension ? 1 : 2), law, b.time});
        break_rows += fmt::format("{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{},{},{:.6g},{:.6g}\n", b.step, b.time,
                                  xc.x(), xc.y(), xc.z(), x0.x(), x0.y(), x0.z(), Law::kName,
                                  b.mode == kInterfaceBrokeTension ? "tensile" : "shear", size, axial_strain);
      });
    }
    sys.clear_breaks();
  };

  // ---------------------------------------------------------------- seating
  std::int64_t seat_steps = 0;
  if (ct.test_type == 0) {
    bool seated = false;
    for (; seat_steps < ct.step_limit && !seated; ++seat_steps) {
      const Measure m = measure(sys, st, dim);
      for (std::size_t k = 0; k < 2; ++k)
        set_wall_inward_velocity(sys.walls[st.platen[k]], servo(sys, st.platen[k], m.area, m.sigma_a, ct.Pc, kn_wall, vlim));
      const Real ra = st.shape == 1 ? kPi * m.width * m.h : m.h * m.depth;
      for (std::size_t w : st.radial)
        set_wall_inward_velocity(sys.walls[w], servo(sys, w, ra, m.sigma_r, ct.Pc, kn_wall, vlim));
      sys.advance();
      collect_breaks(0.0);
      if (seat_steps % 100 == 99) {
        const Measure m2 = measure(sys, st, dim);
        seated = std::abs(m2.sigma_a - ct.Pc) <= ct.PTol * ct.Pc && std::abs(m2.sigma_r - ct.Pc) <= ct.PTol * ct.Pc &&
                 sys.equilibrium_ratio() <= ct.ratio_limit;
      }
    }
    for (Wall& w : sys.walls) {
      w.velocity.setZero();
      w.radial_velocity = 0.0;
    }
  }

  // ---------------------------------------------------------------- loading
  // Strains reset: reference height, width and grain positions in the measurement region.
  const Measure m0 = measure(sys, st, dim);
  const Real h_ref = m0.h;
  std::vector<std::size_t> members;
  {
    const Vec3 c = 0.5 * (sys.walls[st.platen[0]].point + sys.walls[st.platen[1]].point);
    const Real inset_l = meta["vessel"].value("mv_insetLFac", 0.8), inset_d = meta["vessel"].value("mv_insetDFac", 0.8);
    for (std::size_t i = 0; i < sys.particles.size(); ++i) {
      const Vec3 d = sys.particles.x[i] - c;
      const Real radial = dim == 3 ? (st.shape == 1 ? std::hypot(d.x(), d.y()) : std::max(std::abs(d.x()) / m0.width, std::abs(d.y()) / m0.depth) * m0.width)
                                   : std::abs(d.x());
      if (std::abs(d[ax]) <= 0.5 * inset_l * m0.h && radial <= 0.5 * inset_d * m0.width) members.push_back(i);
    }
  }
  std::vector<Vec3> x_ref;
  for (std::size_t i : members) x_ref.push_back(sys.particles.x[i]);
  std::vector<char> member(sys.particles.size(), 0);
  for (std::size_t i : members) member[i] = 1;
  // The measurement region's porosity (for the measurement stress), at the start of loading.
  Real region_porosity = 0.0;
  {
    const Vec3 c = 0.5 * (sys.walls[st.platen[0]].point + sys.walls[st.platen[1]].point);
    const Real inset_l = meta["vessel"].value("mv_insetLFac", 0.8), inset_d = meta["vessel"].value("mv_insetDFac", 0.8);
    Region reg;
    reg.dim = dim;
    if (dim == 3 && st.shape == 1) {
      reg.cylinder = true;
      reg.center = c;
      reg.radius = 0.5 * inset_d * m0.width;
      reg.lo.z() = c.z() - 0.5 * inset_l * m0.h;
      reg.hi.z() = c.z() + 0.5 * inset_l * m0.h;
    } else {
      for (int a = 0; a < dim; ++a) {
        const Real ext = a == ax ? inset_l * m0.h : inset_d * (a == 0 ? m0.width : m0.depth);
        reg.lo[a] = c[a] - 0.5 * ext;
        reg.hi[a] = c[a] + 0.5 * ext;
      }
      if (dim == 2) {
        reg.lo.z() = -0.5;
        reg.hi.z() = 0.5;
      }
    }
    region_porosity = measure_region(reg, sys, sys.contacts_per_particle()).porosity;
  }
  std::vector<Vec3> x_now(members.size());
  // Measurement-based strains of the grains in the measurement region (compression positive,
  // from the small-strain tensor sym(G), tension positive).
  auto region_strain = [&](Real& axial, Real& volumetric) {
    for (std::size_t k = 0; k < members.size(); ++k) x_now[k] = sys.particles.x[members[k]];
    const Mat3 G = fit_displacement_gradient(x_ref, x_now, dim);
    axial = -G(ax, ax);
    volumetric = -(G.trace());
    return dim == 3 ? -0.5 * (G(0, 0) + G(1, 1)) : -G(0, 0);
  };

  const Real v_platen = 0.5 * ct.e_rate * h_ref;
  constexpr std::int64_t kRamp = 2000;
  struct Row {
    Real ea, er, ev, sa, sr, sd, ratio;
    std::size_t cracks;
    Real ea_m, er_m;  // measurement-based axial and radial strain
    Real sd_m;        // measurement-based deviator stress (compression positive)
  };
  std::vector<Row> rows;
  Real peak = 0.0, peak_strain = 0.0;
  std::size_t peak_row = 0, cracks_t_peak = 0, cracks_s_peak = 0;
  Real ratio_sum = 0.0;
  std::size_t ratio_n = 0;
  std::string stop = "max_strain";
  const std::vector<Real> stages = ct.load_code == 1 ? ct.stages : std::vector<Real>{};
  std::size_t stage = 0;
  Real stage_start = 0.0;
  int direction = 1;
  Real resilient = 0.0;
  Real unload_start_sd = 0.0, unload_start_ea = 0.0;
  bool unloading_seen = false;
  const auto t_loop = std::chrono::steady_clock::now();
  std::int64_t k = 0;
  for (;; ++k) {
    if (!stages.empty()) direction = stages[stage] >= 0 ? 1 : -1;
    // The platens start smoothly (a half-cosine ramp over the first kRamp steps), so that the
    // start sends no stress wave that a first peak could be mistaken for.
    const Real ramp = k < kRamp ? 0.5 * (1.0 - std::cos(kPi * static_cast<Real>(k) / kRamp)) : 1.0;
    sys.walls[st.platen[0]].velocity = ramp * direction * v_platen * sys.walls[st.platen[0]].normal;
    sys.walls[st.platen[1]].velocity = ramp * direction * v_platen * sys.walls[st.platen[1]].normal;
    if (ct.test_type == 0) {
      const Measure m = measure(sys, st, dim);
      const Real ra = st.shape == 1 ? kPi * m.width * m.h : m.h * m.depth;
      for (std::size_t w : st.radial) set_wall_inward_velocity(sys.walls[w], servo(sys, w, ra, m.sigma_r, ct.Pc, kn_wall, vlim));
    }
    sys.advance();
    const Real ea = (h_ref - (sys.walls[st.platen[1]].point[ax] - sys.walls[st.platen[0]].point[ax])) / h_ref;
    collect_breaks(ea);
    const bool sample = (k + 1) % std::max<std::int64_t>(1, sc.history_every) == 0;
    if (!sample) continue;
    const Measure m = measure(sys, st, dim);
    Real ev = 0.0, ea_m = 0.0;
    Real er = region_strain(ea_m, ev);
    const Real er_m = er;
    if (!st.radial.empty() && ct.test_type != 1) {
      const Real w_now = m.width;
      er = (m0.width - w_now) / m0.width;  // wall-based radial strain
    }
    const Real sd = m.sigma_a - m.sigma_r;
    const Real ratio = sys.equilibrium_ratio();
    ratio_sum += ratio;
    ++ratio_n;
    const Mat3 sm = region_stress(sys, member, region_porosity);
    Real sr_m = 0.0;
    for (int a = 0; a < dim; ++a)
      if (a != ax) sr_m += -sm(a, a) / (dim - 1);
    const Real sd_m = -sm(ax, ax) - sr_m;
    rows.push_back({ea, er, ev, m.sigma_a, m.sigma_r, sd, ratio, cracks_t + cracks_s, ea_m, er_m, sd_m});
    out.history_row(fmt::format("{},{:.9g},load,{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{},{}", sys.step, sys.time, ea, er,
                                ev, m.sigma_a, m.sigma_r, sd, (m.sigma_a + (dim == 3 ? 2.0 : 1.0) * m.sigma_r) / (dim == 3 ? 3.0 : 2.0),
                                ratio, cracks_t, cracks_s));
    out.breaks_rows(break_rows);
    break_rows.clear();
    if (progress)
      std::fprintf(stderr, "\r[grainlab] compression  axial strain %.4g  deviator %.4g Pa (peak %.4g)  cracks %zu/%zu    ", ea, sd,
                   peak, cracks_t, cracks_s);
    if (sd > peak) {
      peak = sd;
      peak_strain = ea;
      peak_row = rows.size() - 1;
      cracks_t_peak = cracks_t;
      cracks_s_peak = cracks_s;
    }
    if (!stages.empty()) {
      if (std::abs(ea - stage_start) >= std::abs(stages[stage])) {
        if (stages[stage] < 0 && !unloading_seen) {
          unloading_seen = true;
          if (std::abs(unload_start_ea - ea) > 0) resilient = (unload_start_sd - sd) / (unload_start_ea - ea);
        }
        stage_start = ea;
        ++stage;
        if (stage == stages.size()) {
          stop = "stages_done";
          break;
        }
        if (stages[stage] < 0) {
          unload_start_sd = sd;
          unload_start_ea = ea;
        }
      }
    } else if (peak > 0 && ea > peak_strain && sd <= ct.load_fac * peak) {
      stop = "post_peak";
      break;
    }
    if (ea >= ct.max_strain) break;
    if (sys.step > 2000000000) break;
  }
  if (progress) std::fprintf(stderr, "\n");
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();

  // Young's modulus and Poisson's ratio: least-squares slopes of the deviator stress and of the
  // radial strain against the axial strain, all measurement-based (the grains of the measurement
  // region, away from the platens and the free faces), over the loading curve between 25% and 50%
  // of the peak (wall-based) deviator stress, before the peak.
  Real E = 0.0, nu = 0.0;
  {
    std::vector<Real> x, ys, yr;
    for (std::size_t r = 0; r <= peak_row && r < rows.size(); ++r)
      if (rows[r].sd >= 0.25 * peak && rows[r].sd <= 0.5 * peak) {
        x.push_back(rows[r].ea_m);
        ys.push_back(rows[r].sd_m);
        yr.push_back(rows[r].er_m);
      }
    auto slope = [](const std::vector<Real>& a, const std::vector<Real>& b) {
      const Real n = static_cast<Real>(a.size());
      Real sa = 0, sb = 0, saa = 0, sab = 0;
      for (std::size_t q = 0; q < a.size(); ++q) {
        sa += a[q];
        sb += b[q];
        saa += a[q] * a[q];
        sab += a[q] * b[q];
      }
      const Real den = n * saa - sa * sa;
      return den != 0 ? (n * sab - sa * sb) / den : 0.0;
    };
    if (x.size() >= 2) {
      E = slope(x, ys);
      nu = -slope(x, yr);
    }
  }
  // Crack-initiation stress: the deviator stress when the crack count first reached 1% of its
  // count at the peak (at least one crack).
  Real crack_init = 0.0;
  {
    const std::size_t threshold = std::max<std::size_t>(1, (cracks_t_peak + cracks_s_peak + 99) / 100);
    for (std::size_t r = 0; r <= peak_row && r < rows.size(); ++r)
      if (rows[r].cracks >= threshold) {
        crack_init = rows[r].sd;
        break;
      }
  }
  nlohmann::json s = summary_header(sc, dim);
  s["model"] = "compression_test";
  s["material"] = meta.value("material", "");
  s["material_type"] = meta.value("material_type", "");
  s["test"] = ct.test_type == 0 ? "confined" : ct.test_type == 1 ? "unconfined" : "uniaxial strain";
  s["particles"] = sys.particles.size();
  s["confining_pressure_Pa"] = ct.Pc;
  s["axial_strain_rate_per_s"] = ct.e_rate;
  s["platen_velocity_m_per_s"] = v_platen;
  s["specimen_height_m"] = h_ref;
  s["specimen_width_m"] = m0.width;
  s["seating_steps"] = seat_steps;
  s["peak_deviator_stress_Pa"] = peak;
  if (ct.test_type == 1) s["ucs_Pa"] = peak;
  s["axial_strain_at_peak"] = peak_strain;
  s["young_modulus_Pa"] = E;
  s["poisson_ratio"] = nu;
  s["modulus_range"] = "least-squares slope between 25% and 50% of the peak deviator stress; measurement-based stress and strains";
  s["measurement_region_grains"] = members.size();
  s["measurement_region_porosity"] = region_porosity;
  if (!stages.empty()) s["resilient_modulus_Pa"] = resilient;
  s["crack_initiation_stress_Pa"] = crack_init;
  s["cracks_tensile"] = cracks_t;
  s["cracks_shear"] = cracks_s;
  s["cracks_tensile_at_peak"] = cracks_t_peak;
  s["cracks_shear_at_peak"] = cracks_s_peak;
  s["mean_equilibrium_ratio"] = ratio_n ? ratio_sum / static_cast<Real>(ratio_n) : 0.0;
  // Quasi-static check: the axial strain applied while a compression wave crosses the specimen.
  {
    Real mass = 0.0;
    for (Real mm : sys.particles.mass) mass += mm;
    const Real rho = mass / (m0.area * h_ref);
    const Real wave = h_ref / std::sqrt(std::max(E, 1e-30) / rho);
    s["strain_per_wave_transit"] = ct.e_rate * wave;
    if (E > 0 && ct.e_rate * wave > 1e-4)
      std::fprintf(stderr, "grainlab: warning: the axial strain rate %.3g/s applies %.2g of strain per wave transit (> 1e-4): "
                           "the test may not be quasi-static; lower compression.ct_eRate\n",
                   ct.e_rate, ct.e_rate * wave);
  }
  s["stop_reason"] = stop;
  s["steps"] = sys.step;
  s["time_step"] = dt;
  if (!genesis_summary.is_null()) s["genesis"] = {{"grains", genesis_summary["grains"]}, {"porosity", genesis_summary["porosity"]},
                                                  {"bond_coordination_number", genesis_summary["bond_coordination_number"]},
                                                  {"genesis_time_s", genesis_summary["genesis_time_s"]}};
  add_timing(s, loop_s, k + 1, sys.particles.size(), t_begin);
  if (opt.write_outputs) {
    out.snapshot(sys);
    write_cracks_vtu(opt.out_dir + "/snapshots/cracks.vtu", dim, crack_shapes);
    s["crack_file"] = "snapshots/cracks.vtu";
  }
  out.finish(s, sc);
  if (final_state) *final_state = std::move(sys);
  return s;
}

}  // namespace grainlab
