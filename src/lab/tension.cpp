#include "lab/tension.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>

#include "core/error.hpp"
#include "lab/compression.hpp"
#include "lab/checkpointing.hpp"
#include "lab/labtest.hpp"
#include "lab/outputs.hpp"
#include "lab/stepper.hpp"

namespace grainlab {

namespace {

struct TensionRow {
  Real ea, ea_m, el_m, s_m, s_g, ratio;
};

// What the loading loop carries from step to step (a checkpoint stores it; the grips, the
// measurement region and the reference separation are made again from the specimen).
struct TensionLoop {
  std::int64_t k = 0;  // loading steps done
  std::vector<TensionRow> rows;
  PeakTracker pk;  // of the measurement-based axial stress
  Real ratio_sum = 0.0;
  std::size_t ratio_n = 0;
  std::string stop = "max_strain";
  LoadStages stages;
  CrackLog cracks;
};

template <class Ar>
void archive(Ar& ar, TensionLoop& L) {
  ar(L.k, L.rows, L.pk, L.ratio_sum, L.ratio_n, L.stop, L.stages, L.cracks);
}

// What rank 0 makes from the specimen before the loading (and a resumed run makes again).
struct TensionSetup {
  Real h0 = 0.0, tg = 0.0, area = 0.0;  // specimen height, grip thickness (m), nominal section (m^2)
  GrainGroup grip_lo, grip_hi;
  MeasurementRegion mreg;
  std::vector<Vec3> x_ref;  // the measurement region's grains at the start
  Real sep_ref = 0.0;       // the grips' mean separation at the start (m)
};

template <class Ar>
void archive(Ar& ar, TensionSetup& T) {
  ar(T.h0, T.tg, T.area, T.grip_lo, T.grip_hi, T.mreg, T.x_ref, T.sep_ref);
}

}  // namespace

nlohmann::json run_tension(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  RunCheckpoints ck(sc, opt, "tension");
  const TensionSpec& tt = *sc.tension;
  // Under MPI (opt.comm of several ranks) rank 0 reads or makes the specimen, grips and starts it
  // (or reads the checkpoint) and shares what it made; then every rank steps its part.
  const bool rank0 = !opt.comm || opt.comm->rank() == 0;
  LabSpecimen spec;
  if (rank0) spec = load_lab_specimen(sc, opt);
  if (opt.check_only && spec.made_when_run) return lab_check_summary(spec, spec.sys);
  System& sys = spec.sys;
  LabStepper run(sys, opt.comm);
  const int dim = sc.dim;
  const int ax = dim == 3 ? 2 : 1;
  RunOutputs out(opt.out_dir, opt.write_outputs, sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  out.history_header({"step", "time", "phase", "axial_strain", "axial_strain_measured", "lateral_strain_measured", "axial_stress_measured",
                      "axial_stress_grips", "ratio", "cracks_tensile", "cracks_shear"});
  const bool progress = run.writer() && (sc.progress == "on" || (sc.progress == "auto" && ::isatty(2)));
  TensionSetup T;
  TensionLoop L;
  L.stages = LoadStages{tt.load_code == 1 ? tt.stages : std::vector<Real>{}};
  CrackLog& cracks = L.cracks;
  if (run.writer()) {
    const SpecimenGeometry& g = spec.geom;
    if (g.shape == "sphere" || g.shape == "disk")
      throw InputError(Diagnostic{sc.file, 0, 0, "specimen", g.shape,
                                  "the direct-tension test needs a cylinder, a cuboid or a rectangle; carve one (specimen.carve)"});
    auto& P = sys.particles;
    sys.walls.clear();  // gripped, not walled
    T.h0 = g.hi[ax] - g.lo[ax];
    T.tg = tt.tg > 0 ? tt.tg : 0.1 * T.h0;
    if (2.0 * T.tg >= T.h0)
      throw InputError(Diagnostic{sc.file, 0, 0, "tension.tt_tg", fmt::format("{:.9g}", tt.tg),
                                  fmt::format("the two grips ({:.6g} m each) would cover the specimen's height {:.6g} m", T.tg, T.h0)});
    // Grip grains: centre within t_g of an end.
    for (std::size_t i = 0; i < P.size(); ++i) {
      if (P.x[i][ax] <= g.lo[ax] + T.tg) T.grip_lo.gid.push_back(P.gid[i]);
      else if (P.x[i][ax] >= g.hi[ax] - T.tg) T.grip_hi.gid.push_back(P.gid[i]);
    }
    if (T.grip_lo.empty() || T.grip_hi.empty())
      throw InputError(Diagnostic{sc.file, 0, 0, "tension.tt_tg", fmt::format("{:.9g}", T.tg), "grips no grain at one end: make t_g larger"});
    sys.build_neighbors();  // indexes the grains by gid
    for (const GrainGroup* grip : {&T.grip_lo, &T.grip_hi})
      grip->each(sys, [&](std::size_t, std::size_t i) { P.fix[i] = static_cast<std::uint8_t>((1u << ax) | kFixSpin); });
    // Nominal cross-section.
    T.area = dim == 2 ? g.W : g.shape == "cylinder" ? 0.25 * kPi * g.W * g.W : g.W * g.D;

    sys.integration.dt = sys.safe_time_step(sc.safety);
    sys.start();
    // The measurement region: inset by the vessel's factors about the centre, grips excluded.
    const nlohmann::json& vessel = spec.meta["vessel"];
    const Real inset_l = vessel.value("mv_insetLFac", 0.8), inset_d = vessel.value("mv_insetDFac", 0.8);
    const Real hm = std::min(inset_l * T.h0, T.h0 - 2.0 * T.tg);
    T.mreg = make_measurement_region(sys, g.center, g.shape == "cylinder", hm, inset_d * g.W, inset_d * g.D);
    T.x_ref = T.mreg.grains.positions(sys);
    if (!ck.resuming()) out.snapshot(sys, cracks.shapes());
    const std::vector<Real> mp = run.mean_coordinates({&T.grip_hi, &T.grip_lo}, ax);
    T.sep_ref = mp[0] - mp[1];
    // Everything above is made again from the specimen as the first run made it; the state and
    // the loop come from the checkpoint.
    if (ck.resuming()) ck.restore(sys, L);
  }
  if (opt.check_only) return lab_check_summary(spec, sys);
  run.share(T);
  run.share(L);
  run.decompose();
  const GrainGroup& members = T.mreg.grains;
  const Real region_porosity = T.mreg.porosity;
  const Real h0 = T.h0, area = T.area;
  const Real v_grip = 0.5 * tt.e_rate * h0;
  ck.accept_stop_requests();
  const bool snapshots = run.snapshots_on(sc, opt);
  LoadStages& stages = L.stages;
  std::vector<TensionRow>& rows = L.rows;
  PeakTracker& pk = L.pk;
  const Real& peak = pk.value;
  const Real& peak_strain = pk.strain;
  const std::size_t& peak_row = pk.sample;
  Real& ratio_sum = L.ratio_sum;
  std::size_t& ratio_n = L.ratio_n;
  std::string& stop = L.stop;
  const auto t_loop = std::chrono::steady_clock::now();
  const std::int64_t k_start = L.k;
  std::int64_t& k = L.k;  // loading steps done
  while (true) {
    const Real v = load_ramp(k) * stages.direction() * v_grip;
    run.set_group_velocity(T.grip_lo, ax, -v);
    run.set_group_velocity(T.grip_hi, ax, v);
    run.advance();
    ++k;
    const std::vector<Real> mp = run.mean_coordinates({&T.grip_hi, &T.grip_lo}, ax);
    const Real ea = (mp[0] - mp[1] - T.sep_ref) / h0;  // grip-based, tension positive
    run.take_cracks(cracks, ea);
    if (sc.snapshot_every > 0 && k % sc.snapshot_every == 0) run.snapshot(out, cracks, snapshots);
    if (k % std::max<std::int64_t>(1, sc.history_every) != 0) continue;
    run.flush_cracks(cracks);
    const std::vector<Vec3> x_now = run.positions(members);
    const Mat3 G = run.writer() ? fit_displacement_gradient(T.x_ref, x_now, dim) : Mat3(Mat3::Zero());
    const Real ea_m = G(ax, ax);
    const Real el_m = dim == 3 ? 0.5 * (G(0, 0) + G(1, 1)) : G(0, 0);
    const Real s_m = run.group_stress(members, region_porosity)(ax, ax);
    // The grips' stress: what the specimen pulls on each grip with, over the nominal section.
    const std::vector<Real> f = run.force_sums({&T.grip_hi, &T.grip_lo}, ax);
    const Real s_g = 0.5 * (f[1] - f[0]) / area;
    const Real ratio = run.equilibrium_ratio();
    ratio_sum += ratio;
    ++ratio_n;
    rows.push_back({ea, ea_m, el_m, s_m, s_g, ratio});
    out.history_row(fmt::format("{},{:.9g},load,{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{},{}", run.now().step, run.now().time, ea, ea_m,
                                el_m, s_m, s_g, ratio, cracks.tensile(), cracks.shear()));
    out.breaks_rows(cracks.take_rows());
    if (progress)
      std::fprintf(stderr, "\r[grainlab] tension  axial strain %.4g  stress %.4g Pa (peak %.4g)  cracks %zu/%zu    ", ea, s_m, peak,
                   cracks.tensile(), cracks.shear());
    pk.offer(s_m, ea, rows.size() - 1, cracks);
    if (stages.active()) {
      if (stages.done_at(ea)) {
        stop = "stages_done";
        break;
      }
    } else if (peak > 0 && ea > peak_strain && s_m <= tt.load_fac * peak) {
      stop = "post_peak";
      break;
    }
    if (ea >= tt.max_strain) break;
    run.checkpoint(ck, out, L, cracks);
  }
  run.flush_cracks(cracks);
  if (ck.at_end()) run.write_checkpoint(ck, out, L);
  if (progress) std::fprintf(stderr, "\n");
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  run.whole();  // rank 0: the whole system into spec.sys, for the summary and the final snapshot
  if (!run.writer()) return nlohmann::json{{"steps", run.now().step}, {"stop_reason", stop}};  // rank 0 reports
  const SpecimenGeometry& g = spec.geom;
  const Real tg = T.tg;
  const GrainGroup &grip_lo = T.grip_lo, &grip_hi = T.grip_hi;

  // Tensile Young's modulus and Poisson's ratio: least-squares slopes, measurement-based, between
  // 25% and 50% of the peak stress before the peak.
  Real E = 0.0, nu = 0.0, grip_peak = 0.0;
  {
    std::vector<Real> x, ys, yl;
    for (std::size_t r = 0; r <= peak_row && r < rows.size(); ++r)
      if (rows[r].s_m >= 0.25 * peak && rows[r].s_m <= 0.5 * peak) {
        x.push_back(rows[r].ea_m);
        ys.push_back(rows[r].s_m);
        yl.push_back(rows[r].el_m);
      }
    E = least_squares_slope(x, ys);
    nu = -least_squares_slope(x, yl);
    for (const TensionRow& r : rows) grip_peak = std::max(grip_peak, r.s_g);
  }
  nlohmann::json s = lab_summary(sc, spec, "direct_tension_test", "direct tension");
  s["specimen_height_m"] = h0;
  s["specimen_width_m"] = g.W;
  s["cross_section_m2"] = area;
  s["grip_thickness_m"] = tg;
  s["grip_grains"] = grip_lo.size() + grip_hi.size();
  s["axial_strain_rate_per_s"] = tt.e_rate;
  s["grip_velocity_m_per_s"] = v_grip;
  s["tensile_strength_Pa"] = peak;
  s["peak_grip_stress_Pa"] = grip_peak;
  s["axial_strain_at_peak"] = peak_strain;
  s["tensile_young_modulus_Pa"] = E;
  s["tensile_poisson_ratio"] = nu;
  s["measurement_region_grains"] = members.size();
  s["measurement_region_porosity"] = region_porosity;
  s["mean_equilibrium_ratio"] = ratio_n ? ratio_sum / static_cast<Real>(ratio_n) : 0.0;
  quasi_static_check(s, sys, tt.e_rate, h0, E > 0 ? E : pair_law_modulus(sys), area * h0, "tension.tt_eRate");
  if (ck.resuming()) s["resumed_from_step"] = ck.resume_point().header.step;
  return finish_lab_test(std::move(s), spec, out, cracks, pk, sc, opt, stop, loop_s, k - k_start, t_begin, final_state);
}

}  // namespace grainlab
