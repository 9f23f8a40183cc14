#include "lab/compression.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "io/vtu.hpp"
#include "lab/checkpointing.hpp"
#include "lab/labtest.hpp"
#include "lab/outputs.hpp"
#include "lab/stepper.hpp"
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

struct Setup {
  int shape = 0;          // specimen shape: 0 cuboid / rectangle, 1 cylinder
  Real emod = 0.0;        // platen and radial-wall E* (the vessel's)
  Real h0 = 0.0;          // initial specimen height (m)
  Real width0 = 0.0;      // initial width (cylinder: diameter) (m)
  Real depth0 = 0.0;      // initial depth (3D cuboid) (m)
  int axis = 2;           // axial direction: z in 3D, y in 2D
  std::vector<std::size_t> platen, radial;  // wall indices
};

struct Measure {
  Real h = 0.0, width = 0.0, depth = 0.0;  // current specimen dimensions from the walls (m)
  Real sigma_a = 0.0, sigma_r = 0.0;       // compression positive (Pa)
  Real area = 0.0;                         // axial loading area (m^2; 2D: width x 1)
};

template <class Ar>
void archive(Ar& ar, Setup& s) {
  ar(s.shape, s.emod, s.h0, s.width0, s.depth0, s.axis, s.platen, s.radial);
}

// The specimen's size from the walls and its wall stresses from the walls' contact sums
// (LabStepper::wall_sums: the whole system's, under MPI too).
Measure measure(const System& sys, const Setup& st, int dim, const std::vector<WallContactSum>& ws) {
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
  m.sigma_a = 0.5 * (ws[st.platen[0]].normal_force + ws[st.platen[1]].normal_force) / m.area;
  if (!st.radial.empty()) {
    if (st.shape == 1) {
      m.sigma_r = ws[st.radial[0]].normal_force / (kPi * m.width * m.h);
    } else {
      Real s = 0.0;
      for (std::size_t k = 0; k < st.radial.size(); ++k) {
        const Real a = k < 2 ? m.h * m.depth : m.h * m.width;  // x walls: h x depth; y walls: h x width
        s += ws[st.radial[k]].normal_force / a;
      }
      m.sigma_r = s / static_cast<Real>(st.radial.size());
    }
  }
  return m;
}

// Servo velocity (inward positive) of a wall with `contacts` active contacts holding `target`
// against `sigma`.
Real servo(std::int64_t contacts, Real dt, Real area, Real sigma, Real target, Real kn, Real vlim) {
  if (contacts == 0) return target > 0 ? vlim : 0.0;
  const Real gain = 0.5 * area / (kn * static_cast<Real>(contacts) * dt);  // PFC servo, relaxation factor 0.5
  return std::clamp(gain * (target - sigma), -vlim, vlim);
}

void set_wall_inward_velocity(LabStepper& run, std::size_t k, Real v) {
  const Wall& w = run.now().walls[k];
  if (w.type == WallType::Plane) run.set_wall_velocity(k, v * w.normal);
  else run.set_wall_radial_velocity(k, -v);
}

Setup make_walls(System& sys, const SpecimenGeometry& geom, const nlohmann::json& vessel, int test_type, const std::string& file) {
  Setup st;
  const int dim = sys.dim;
  st.axis = dim == 3 ? 2 : 1;
  if (geom.shape == "sphere" || geom.shape == "disk")
    throw InputError(Diagnostic{file, 0, 0, "specimen", geom.shape,
                                "a " + geom.shape + " cannot be tested in compression; make or carve a cylinder, a cuboid or a rectangle"});
  st.shape = geom.shape == "cylinder" ? 1 : 0;
  st.emod = vessel.value("mv_emod", 0.0);
  if (!(st.emod > 0))
    throw InputError(Diagnostic{file, 0, 0, "specimen", "", "the specimen file has no vessel modulus (mv_emod) for the platens"});
  const Vec3 lo = geom.lo, hi = geom.hi;
  Real rad = 0.0;
  const auto& P = sys.particles;
  for (std::size_t i = 0; i < P.size(); ++i)
    rad = std::max(rad, std::hypot(P.x[i].x() - geom.center.x(), P.x[i].y() - geom.center.y()) + P.radius[i]);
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
  // The loaded area: the nominal width and depth (a carved specimen's carving size; a vessel-made
  // one's faces, flush with the vessel walls).
  st.width0 = geom.W;
  st.depth0 = dim == 3 ? geom.D : 1.0;
  if (test_type != 1) {
    if (st.shape == 1) {
      Wall cw;
      cw.name = "radial";
      cw.gid = static_cast<Gid>(sys.walls.size());
      cw.type = WallType::Cylinder;
      cw.axis = Vec3::UnitZ();
      cw.point = Vec3(geom.center.x(), geom.center.y(), lo.z() - 0.5 * st.h0);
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

// What the loop of a compression test carries from step to step (a checkpoint stores it).
struct Row {
  Real ea, er, ev, sa, sr, sd, ratio;
  std::size_t cracks;
  Real ea_m, er_m;  // measurement-based axial and radial strain
  Real sd_m;        // measurement-based deviator stress (compression positive)
};

// Samples in a row with the radial stress off P_c by more than half before a confined test
// stops (its servo cannot follow the specimen).
constexpr std::size_t kServoLostSamples = 50;

struct LoopState {
  int phase = 0;                 // 0 seating, 1 loading
  std::int64_t seat_steps = 0;
  bool seated = false;
  std::int64_t k = 0;            // loading steps done
  // Fixed when the loading starts: the reference state of the strains.
  Measure m0;
  MeasurementRegion mreg;
  std::vector<Vec3> x_ref;
  GaugePair gauge_axial;
  std::vector<GaugePair> gauge_radial;
  Real grain_vol = 0.0, seated_m_axial = 0.0, seated_m_radial = 0.0;
  // The curve so far.
  std::vector<Row> rows;
  PeakTracker pk;  // of the (wall-based) deviator stress
  Real ratio_sum = 0.0;
  std::size_t ratio_n = 0;
  std::string stop = "max_strain";
  std::size_t stage = 0;
  Real stage_start = 0.0;
  int direction = 1;
  Real resilient = 0.0, unload_start_sd = 0.0, unload_start_ea = 0.0;
  Real resilient_nu = 0.0, unload_start_er = 0.0;
  bool unloading_seen = false;
  CrackLog cracks;
};

template <class Ar>
void archive(Ar& ar, LoopState& L) {
  ar(L.phase, L.seat_steps, L.seated, L.k, L.m0, L.mreg, L.x_ref, L.gauge_axial, L.gauge_radial, L.grain_vol,
     L.seated_m_axial, L.seated_m_radial, L.rows, L.pk, L.ratio_sum, L.ratio_n, L.stop, L.stage, L.stage_start,
     L.direction, L.resilient, L.unload_start_sd, L.unload_start_ea, L.resilient_nu, L.unload_start_er, L.unloading_seen,
     L.cracks);
}

}  // namespace

nlohmann::json run_compression(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  const CompressionSpec& ct = *sc.compression;
  RunCheckpoints ck(sc, opt, "compression");
  // Under MPI (opt.comm of several ranks) rank 0 reads or makes the specimen, starts it (or
  // reads the checkpoint) and shares the walls and the loop state; then every rank steps its part.
  const bool rank0 = !opt.comm || opt.comm->rank() == 0;
  LabSpecimen spec;
  if (rank0) spec = load_lab_specimen(sc, opt);
  if (opt.check_only && spec.made_when_run) return lab_check_summary(spec, spec.sys);
  System& sys = spec.sys;
  LabStepper run(sys, opt.comm);
  const int dim = sc.dim;
  Setup st;
  Real d_mean = 0.0;
  LoopState L;
  if (run.writer()) {
    st = make_walls(sys, spec.geom, spec.meta["vessel"], ct.test_type, sc.file);
    d_mean = 2.0 * mean_radius(sys);
    ck.start(sys, L, sc.safety);
  }
  if (opt.check_only) return lab_check_summary(spec, sys);
  run.share(st);
  run.share(d_mean);
  run.share(L);
  run.decompose();
  const int ax = st.axis;
  const Real kn_wall = LinearContact::stiffness(LinearContact::Params{st.emod, 1, 0, 0, 0}, 0.5 * d_mean, 0.0, dim).kn;
  const Real vlim = ct.v_limit > 0 ? ct.v_limit : 10.0 * st.h0 * ct.e_rate;

  RunOutputs out(opt.out_dir, opt.write_outputs, sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  out.history_header({"step", "time", "phase", "axial_strain", "radial_strain", "volumetric_strain", "axial_stress",
                      "radial_stress", "deviator_stress", "mean_stress", "ratio", "cracks_tensile", "cracks_shear",
                      "axial_strain_gauge", "radial_strain_gauge", "porosity_wall", "porosity_measured", "deviator_strain"});
  const bool progress = run.writer() && (sc.progress == "on" || (sc.progress == "auto" && ::isatty(2)));
  CrackLog& cracks = L.cracks;
  ck.accept_stop_requests();
  auto walls_now = [&]() { return measure(run.now(), st, dim, run.wall_sums()); };
  const bool snapshots = run.snapshots_on(sc, opt);
  auto snapshot = [&]() { run.snapshot(out, cracks, snapshots); };
  auto checkpoint = [&]() { run.checkpoint(ck, out, L, cracks); };

  // ---------------------------------------------------------------- seating
  if (ct.test_type == 0 && L.phase == 0) {
    while (L.seat_steps < ct.step_limit && !L.seated) {
      const std::vector<WallContactSum> ws = run.wall_sums();
      const Measure m = measure(run.now(), st, dim, ws);
      const Real dt = run.now().integration.dt;
      for (std::size_t k = 0; k < 2; ++k)
        set_wall_inward_velocity(run, st.platen[k], servo(ws[st.platen[k]].contacts, dt, m.area, m.sigma_a, ct.Pc, kn_wall, vlim));
      const Real ra = st.shape == 1 ? kPi * m.width * m.h : m.h * m.depth;
      for (std::size_t w : st.radial) set_wall_inward_velocity(run, w, servo(ws[w].contacts, dt, ra, m.sigma_r, ct.Pc, kn_wall, vlim));
      run.advance();
      run.take_cracks(cracks, 0.0);
      if (++L.seat_steps % 100 == 0) {
        const Measure m2 = walls_now();
        const Real ratio = run.equilibrium_ratio();
        L.seated = std::abs(m2.sigma_a - ct.Pc) <= ct.PTol * ct.Pc && std::abs(m2.sigma_r - ct.Pc) <= ct.PTol * ct.Pc &&
                   ratio <= ct.ratio_limit;
        if (!L.seated) checkpoint();
      }
    }
    run.stop_walls();
    if (!L.seated) {
      // The servo could not bring the specimen to P_c in equilibrium: loading an unseated
      // specimen would report a strength at the wrong confinement.
      const Measure m = walls_now();
      const Real ratio = run.equilibrium_ratio();
      throw RunError(fmt::format(
          "compression: seating did not reach the confining pressure within compression.ct_stepLimit = {} steps: "
          "axial stress {:.6g} Pa, radial stress {:.6g} Pa (target P_c = {:.6g} Pa within ct_PTol = {:g}), equilibrium ratio "
          "{:.3g} (ct_ARatLimit = {:g}); raise ct_stepLimit or ct_vLimit, or loosen ct_PTol or ct_ARatLimit (outputs so far "
          "are in {})",
          ct.step_limit, m.sigma_a, m.sigma_r, ct.Pc, ct.PTol, ratio, ct.ratio_limit, opt.out_dir));
    }
  }

  // ---------------------------------------------------------------- loading
  if (L.phase == 0) {
    // Strains reset: reference height, width and grain positions in the measurement region
    // (chosen by rank 0 from the whole system, then shared).
    run.flush_cracks(cracks);
    L.m0 = walls_now();
    {
      const System& whole = run.whole();
      if (run.writer()) {
        const Vec3 centre = 0.5 * (whole.walls[st.platen[0]].point + whole.walls[st.platen[1]].point);
        const Real inset_l = spec.meta["vessel"].value("mv_insetLFac", 0.8), inset_d = spec.meta["vessel"].value("mv_insetDFac", 0.8);
        L.mreg = make_measurement_region(whole, centre, st.shape == 1, inset_l * L.m0.h, inset_d * L.m0.width, inset_d * L.m0.depth);
        L.x_ref = L.mreg.grains.positions(whole);
        // Gauge grains along the axis and across (x, and y in 3D), and the grains' volume for the
        // wall-based porosity.
        L.gauge_axial = make_gauges(whole, centre, ax, 0.25 * L.m0.width);
        L.gauge_radial = {make_gauges(whole, centre, 0, 0.25 * L.m0.width)};
        if (dim == 3) L.gauge_radial.push_back(make_gauges(whole, centre, 1, 0.25 * L.m0.width));
        for (Real r : whole.particles.radius) L.grain_vol += grain_volume(r, dim);
      }
      run.release_whole();
    }
    run.share(L);
    // The seated state (confined test): wall-based and measurement-based stresses at rest.
    const Mat3 sm = run.group_stress(L.mreg.grains, L.mreg.porosity);
    L.seated_m_axial = -sm(ax, ax);
    for (int a = 0; a < dim; ++a)
      if (a != ax) L.seated_m_radial += -sm(a, a) / (dim - 1);
    L.phase = 1;
    snapshot();  // the start of loading
  }
  const Measure& m0 = L.m0;
  const Real h_ref = m0.h;
  const MeasurementRegion& mreg = L.mreg;
  const GrainGroup& members = mreg.grains;
  const Real region_porosity = mreg.porosity;
  // Measurement-based strains of the grains in the measurement region (compression positive,
  // from the small-strain tensor sym(G), tension positive), on rank 0.
  auto region_strain = [&](Real& axial, Real& volumetric) {
    const std::vector<Vec3> x_now = run.positions(members);
    const Mat3 G = run.writer() ? fit_displacement_gradient(L.x_ref, x_now, dim) : Mat3(Mat3::Zero());
    axial = -G(ax, ax);
    volumetric = -(G.trace());
    return dim == 3 ? -0.5 * (G(0, 0) + G(1, 1)) : -G(0, 0);
  };

  const Real v_platen = 0.5 * ct.e_rate * h_ref;
  std::vector<Row>& rows = L.rows;
  PeakTracker& pk = L.pk;
  const Real& peak = pk.value;
  const Real& peak_strain = pk.strain;
  const std::size_t& peak_row = pk.sample;
  const std::vector<Real> stages = ct.load_code == 1 ? ct.stages : std::vector<Real>{};
  const auto t_loop = std::chrono::steady_clock::now();
  const std::int64_t k_start = L.k;
  while (true) {
    if (!stages.empty()) L.direction = stages[L.stage] >= 0 ? 1 : -1;
    const Real ramp = load_ramp(L.k);
    for (std::size_t k = 0; k < 2; ++k)
      run.set_wall_velocity(st.platen[k], ramp * L.direction * v_platen * run.now().walls[st.platen[k]].normal);
    if (ct.test_type == 0) {
      const std::vector<WallContactSum> ws = run.wall_sums();
      const Measure m = measure(run.now(), st, dim, ws);
      const Real ra = st.shape == 1 ? kPi * m.width * m.h : m.h * m.depth;
      for (std::size_t w : st.radial)
        set_wall_inward_velocity(run, w, servo(ws[w].contacts, run.now().integration.dt, ra, m.sigma_r, ct.Pc, kn_wall, vlim));
    }
    run.advance();
    ++L.k;
    const System& now = run.now();
    const Real ea = (h_ref - (now.walls[st.platen[1]].point[ax] - now.walls[st.platen[0]].point[ax])) / h_ref;
    run.take_cracks(cracks, ea);
    if (sc.snapshot_every > 0 && L.k % sc.snapshot_every == 0) snapshot();
    const bool sample = L.k % std::max<std::int64_t>(1, sc.history_every) == 0;
    if (!sample) continue;
    run.flush_cracks(cracks);
    const Measure m = walls_now();
    Real ev = 0.0, ea_m = 0.0;
    Real er = region_strain(ea_m, ev);
    const Real er_m = er;
    if (!st.radial.empty() && ct.test_type != 1) {
      const Real w_now = m.width;
      er = (m0.width - w_now) / m0.width;  // wall-based radial strain
    }
    const Real sd = m.sigma_a - m.sigma_r;
    const Real ratio = run.equilibrium_ratio();
    L.ratio_sum += ratio;
    ++L.ratio_n;
    const Mat3 sm = run.group_stress(members, region_porosity);
    Real sr_m = 0.0;
    for (int a = 0; a < dim; ++a)
      if (a != ax) sr_m += -sm(a, a) / (dim - 1);
    const Real sd_m = -sm(ax, ax) - sr_m;
    rows.push_back({ea, er, ev, m.sigma_a, m.sigma_r, sd, ratio, cracks.total(), ea_m, er_m, sd_m});
    Real er_g = 0.0;
    for (const GaugePair& g : L.gauge_radial) er_g -= run.gauge_strain(g) / static_cast<Real>(L.gauge_radial.size());
    const Real ea_g = -run.gauge_strain(L.gauge_axial);
    const Real porosity_wall = 1.0 - L.grain_vol / (m.area * m.h);
    const Real porosity_measured = run.region_porosity(mreg.region);
    out.history_row(fmt::format("{},{:.9g},load,{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{},{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}", now.step,
                                now.time, ea, er, ev, m.sigma_a, m.sigma_r, sd,
                                (m.sigma_a + (dim == 3 ? 2.0 : 1.0) * m.sigma_r) / (dim == 3 ? 3.0 : 2.0), ratio, cracks.tensile(),
                                cracks.shear(), ea_g, er_g, porosity_wall, porosity_measured, ea - er));
    out.breaks_rows(cracks.take_rows());
    // A confinement lost: the radial stress off P_c by more than half for kServoLostSamples
    // samples in a row (the servo at its velocity limit cannot follow the specimen). The run stops
    // with a checkpoint of this state (when checkpoints are on) instead of reporting curves at a
    // confinement the test no longer has.
    if (ct.test_type == 0 && rows.size() >= kServoLostSamples) {
      bool lost = true;
      for (std::size_t r = rows.size() - kServoLostSamples; r < rows.size() && lost; ++r) lost = std::abs(rows[r].sr - ct.Pc) > 0.5 * ct.Pc;
      if (lost) {
        std::string saved;
        if (ck.enabled()) {
          run.write_checkpoint(ck, out, L);
          saved = "; the state is in the newest checkpoint";
        }
        throw RunError(fmt::format(
            "compression: the confining servo lost the specimen at axial strain {:.4g}: the radial stress has been off "
            "P_c = {:.6g} Pa by more than half for {} samples (now {:.6g} Pa){}; raise compression.ct_vLimit or lower "
            "ct_eRate (outputs so far are in {})",
            ea, ct.Pc, kServoLostSamples, m.sigma_r, saved, opt.out_dir));
      }
    }
    if (progress)
      std::fprintf(stderr, "\r[grainlab] compression  axial strain %.4g  deviator %.4g Pa (peak %.4g)  cracks %zu/%zu    ", ea, sd,
                   peak, cracks.tensile(), cracks.shear());
    pk.offer(sd, ea, rows.size() - 1, cracks);
    if (!stages.empty()) {
      if (std::abs(ea - L.stage_start) >= std::abs(stages[L.stage])) {
        if (stages[L.stage] < 0 && !L.unloading_seen) {
          L.unloading_seen = true;
          if (std::abs(L.unload_start_ea - ea) > 0) {
            L.resilient = (L.unload_start_sd - sd) / (L.unload_start_ea - ea);
            // The elastic Poisson ratio: on the first loading, a granular specimen's lateral strain
            // is mostly dilatancy (plastic), on the unloading branch it is the elastic recovery.
            L.resilient_nu = -(L.unload_start_er - er) / (L.unload_start_ea - ea);
          }
        }
        L.stage_start = ea;
        ++L.stage;
        if (L.stage == stages.size()) {
          L.stop = "stages_done";
          break;
        }
        if (stages[L.stage] < 0) {
          L.unload_start_sd = sd;
          L.unload_start_ea = ea;
          L.unload_start_er = er;
        }
      }
    } else if (peak > 0 && ea > peak_strain && sd <= ct.load_fac * peak) {
      L.stop = "post_peak";
      break;
    }
    if (ea >= ct.max_strain) break;
    if (now.step > 2000000000) break;
    checkpoint();
  }
  run.flush_cracks(cracks);
  if (ck.at_end()) run.write_checkpoint(ck, out, L);
  if (progress) std::fprintf(stderr, "\n");
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  run.whole();  // rank 0: the whole system into spec.sys, for the summary and the final snapshot
  if (!run.writer()) return nlohmann::json{{"steps", run.now().step}, {"stop_reason", L.stop}};  // rank 0 reports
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
    if (x.size() >= 2) {
      E = least_squares_slope(x, ys);
      nu = -least_squares_slope(x, yr);
    }
  }
  // Crack-initiation stress: the deviator stress when the crack count first reached 1% of its
  // count at the peak (at least one crack).
  std::vector<std::size_t> counts;
  for (const Row& r : rows) counts.push_back(r.cracks);
  const std::size_t init_row = pk.crack_initiation(counts);
  const Real crack_init = init_row < rows.size() ? rows[init_row].sd : 0.0;
  nlohmann::json s = lab_summary(sc, spec, "compression_test",
                                 ct.test_type == 0 ? "confined" : ct.test_type == 1 ? "unconfined" : "uniaxial strain");
  s["confining_pressure_Pa"] = ct.Pc;
  s["axial_strain_rate_per_s"] = ct.e_rate;
  s["platen_velocity_m_per_s"] = v_platen;
  s["specimen_height_m"] = h_ref;
  s["specimen_width_m"] = m0.width;
  s["seating_steps"] = L.seat_steps;
  if (ct.test_type == 0) {
    s["seated_wall_axial_stress_Pa"] = m0.sigma_a;
    s["seated_wall_radial_stress_Pa"] = m0.sigma_r;
    s["seated_measurement_axial_stress_Pa"] = L.seated_m_axial;
    s["seated_measurement_radial_stress_Pa"] = L.seated_m_radial;
  }
  s["peak_deviator_stress_Pa"] = peak;
  if (ct.test_type == 1) s["ucs_Pa"] = peak;
  s["axial_strain_at_peak"] = peak_strain;
  s["young_modulus_Pa"] = E;
  s["poisson_ratio"] = nu;
  s["modulus_range"] = "least-squares slope between 25% and 50% of the peak deviator stress; measurement-based stress and strains";
  s["measurement_region_grains"] = members.size();
  s["measurement_region_porosity"] = region_porosity;
  if (!stages.empty()) {
    s["resilient_modulus_Pa"] = L.resilient;
    s["resilient_poisson_ratio"] = L.resilient_nu;
  }
  s["crack_initiation_stress_Pa"] = crack_init;
  s["mean_equilibrium_ratio"] = L.ratio_n ? L.ratio_sum / static_cast<Real>(L.ratio_n) : 0.0;
  quasi_static_check(s, sys, ct.e_rate, h_ref, E, m0.area * h_ref, "compression.ct_eRate");
  if (ck.resuming()) s["resumed_from_step"] = ck.resume_point().header.step;
  return finish_lab_test(std::move(s), spec, out, cracks, pk, sc, opt, L.stop, loop_s, L.k - k_start, t_begin, final_state);
}

}  // namespace grainlab
