#include "lab/diametral.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>

#include "core/error.hpp"
#include "io/vtu.hpp"
#include "lab/checkpointing.hpp"
#include "lab/labtest.hpp"
#include "lab/outputs.hpp"
#include "lab/stepper.hpp"

namespace grainlab {

namespace {

// What the loading loop carries from step to step (a checkpoint stores it; the platens are made
// again from the specimen, the seating comes from the checkpoint's state).
struct DiametralLoop {
  std::int64_t seat_steps = 0;
  Real gap_ref = 0.0;  // platen gap at the start of loading (m)
  std::int64_t k = 0;  // loading steps done
  LoadStages stages;
  PeakTracker pk;  // of the axial force
  Real peak_disp = 0.0;
  std::vector<Real> f_hist;
  std::vector<std::size_t> crack_hist;
  Real ratio_sum = 0.0;
  std::size_t ratio_n = 0;
  std::string stop = "max_strain";
  CrackLog cracks;
};

template <class Ar>
void archive(Ar& ar, DiametralLoop& L) {
  ar(L.seat_steps, L.gap_ref, L.k, L.stages, L.pk, L.peak_disp, L.f_hist, L.crack_hist, L.ratio_sum, L.ratio_n, L.stop,
     L.cracks);
}

// What rank 0 makes from the specimen and shares.
struct DiametralSetup {
  Real emod = 0.0, diameter = 0.0, thickness = 0.0, g0 = 0.0, d_mean = 0.0;
  Vec3 c = Vec3::Zero();  // the platens' centre
  bool bonded = false;
  bool resuming = false;
};

}  // namespace

nlohmann::json run_diametral(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  const DiametralSpec& dc = *sc.diametral;
  RunCheckpoints ck(sc, opt, "diametral");
  // Under MPI (opt.comm of several ranks) rank 0 reads or makes the specimen, sets the platens
  // and starts it (or reads the checkpoint) and shares what it made; then every rank steps its part.
  const bool rank0 = !opt.comm || opt.comm->rank() == 0;
  LabSpecimen spec;
  if (rank0) spec = load_lab_specimen(sc, opt);
  if (opt.check_only && spec.made_when_run) return lab_check_summary(spec, spec.sys);
  System& sys = spec.sys;
  LabStepper run(sys, opt.comm);
  const int dim = sc.dim;
  DiametralSetup D;
  DiametralLoop L;
  L.stages = LoadStages{dc.load_code == 1 ? dc.stages : std::vector<Real>{}};
  if (run.writer()) {
    const SpecimenGeometry& g = spec.geom;
    if (!(g.shape == "disk" || g.shape == "cylinder"))
      throw InputError(Diagnostic{sc.file, 0, 0, "specimen", g.shape,
                                  fmt::format("the diametral-compression test needs a {} specimen; this one is a {} (carve one: specimen.carve = \"{}\")",
                                              dim == 3 ? "cylindrical (disk)" : "disk", g.shape, dim == 3 ? "cylinder" : "disk")});
    D.emod = dc.emod > 0 ? dc.emod : spec.meta["vessel"].value("mv_emod", 0.0);
    if (!(D.emod > 0))
      throw InputError(Diagnostic{sc.file, 0, 0, "diametral.dc_emod", "", "missing, and the specimen file has no vessel modulus (mv_emod) to default to"});
    D.diameter = g.W;
    D.thickness = dim == 3 ? g.H : 1.0;
    const Real extent_y = g.hi.y() - g.lo.y();
    D.g0 = dc.g0 > 0 ? dc.g0 : extent_y;
    if (D.g0 < extent_y * (1.0 - 1e-12))
      throw InputError(Diagnostic{sc.file, 0, 0, "diametral.dc_g0", fmt::format("{:.9g}", dc.g0),
                                  fmt::format("must be at least the specimen's extent along y, {:.9g} m: the platens would start inside it", extent_y)});
    // The platens: planes normal to y, centred on the specimen, finite when w (and d) are given.
    const WallMaterial wm{D.emod, 1.0, 0.0, 0.0, 0.0};
    const Real yc = 0.5 * (g.lo.y() + g.hi.y());
    D.c = Vec3(g.center.x(), yc, g.center.z());
    sys.walls.clear();
    for (int k = 0; k < 2; ++k) {
      const Vec3 n = k == 0 ? Vec3::UnitY() : Vec3(-Vec3::UnitY());
      Wall w = Wall::plane(k == 0 ? "platen-" : "platen+", static_cast<Gid>(k), D.c - 0.5 * D.g0 * n, n, wm);
      w.tangent = Vec3::UnitX();
      w.half_width = 0.5 * dc.w;
      w.half_depth = dim == 3 ? 0.5 * dc.d : 0.0;
      sys.walls.push_back(w);
    }
    D.d_mean = 2.0 * mean_radius(sys);
    // A bonded disk has failed only once it has cracked: a drop of the force with every bond
    // intact is the disk turning on the frictionless platens (a coarse disk touches each at one
    // or two grains, rarely on one line), and the loading goes on until it seats again.
    visit_interfaces(sys.interfaces, [&](const auto& set) { D.bonded = set.size() > 0; });
    D.resuming = ck.resuming();
    ck.start(sys, L, sc.safety);
  }
  if (opt.check_only) return lab_check_summary(spec, sys);
  run.share(D);
  run.share(L);
  run.decompose();
  const Real emod = D.emod, diameter = D.diameter, thickness = D.thickness, g0 = D.g0;
  const Vec3 c = D.c;
  const bool bonded = D.bonded;

  RunOutputs out(opt.out_dir, opt.write_outputs, sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  out.history_header({"step", "time", "phase", "axial_strain", "axial_displacement", "axial_force", "tensile_stress", "ratio",
                      "cracks_tensile", "cracks_shear"});
  const bool progress = run.writer() && (sc.progress == "on" || (sc.progress == "auto" && ::isatty(2)));
  const bool snapshots = run.snapshots_on(sc, opt);
  CrackLog& cracks = L.cracks;
  auto gap = [&]() { return run.now().walls[1].point.y() - run.now().walls[0].point.y(); };
  auto force = [&]() {
    const std::vector<WallContactSum> ws = run.wall_sums();
    return 0.5 * (ws[0].normal_force + ws[1].normal_force);
  };

  // Seating: the specimen comes to rest between the platens (the carving may have released it):
  // until the equilibrium ratio is below eps_lim, or the specimen carries no force to speak of
  // (mean contact force below 1e-9 E* d^2, or E* d per unit thickness in 2D: a stress-free
  // bonded specimen, whose ratio is one of round-off noise over round-off noise).
  std::int64_t& seat_steps = L.seat_steps;
  const Real d_mean = D.d_mean;
  const Real f_floor = 1e-9 * emod * d_mean * (dim == 3 ? d_mean : 1.0);
  if (!D.resuming) {  // (a checkpoint is written only while loading)
    for (; seat_steps < dc.step_limit; ++seat_steps) {
      if (seat_steps % 100 == 0) {
        const Real ratio = run.equilibrium_ratio();
        if (!(ratio > dc.ratio_limit) || run.mean_contact_force() < f_floor) break;
      }
      run.advance();
      run.take_cracks(cracks, 0.0);
    }
    run.flush_cracks(cracks);
    L.gap_ref = gap();
    run.snapshot(out, cracks, snapshots);  // the start of loading
  }
  const Real gap_ref = L.gap_ref;
  ck.accept_stop_requests();
  const Real v_platen = 0.5 * dc.e_rate * g0;
  LoadStages& stages = L.stages;
  PeakTracker& pk = L.pk;
  const Real& peak = pk.value;
  Real& peak_disp = L.peak_disp;
  std::vector<Real>& f_hist = L.f_hist;
  std::vector<std::size_t>& crack_hist = L.crack_hist;
  Real& ratio_sum = L.ratio_sum;
  std::size_t& ratio_n = L.ratio_n;
  std::string& stop = L.stop;
  const auto t_loop = std::chrono::steady_clock::now();
  const std::int64_t k_start = L.k;
  std::int64_t& k = L.k;  // loading steps done
  // A bonded disk has split once a crack lies in its centre: the middle half of the loaded
  // diameter, within a quarter of the radius of it. Cracks under a platen alone are a crushing
  // of the grains the platen loads (a point load on a disk of strong bonds, parallel-bonded
  // granite), not the tensile failure the test measures: the loading goes on, the crushed grains
  // spread the platen's load, and the disk splits later, usually at a higher force. A decomposed
  // run's crack shapes are on rank 0: every rank takes its answer (LabStepper::any).
  const Real radius = 0.5 * diameter;
  auto split = [&]() {
    for (const auto& sh : cracks.shapes())
      if (std::abs(sh.x.y() - c.y()) <= 0.5 * radius && std::abs(sh.x.x() - c.x()) <= 0.25 * radius) return true;
    return false;
  };
  while (true) {
    const Real v = load_ramp(k) * stages.direction() * v_platen;
    for (std::size_t w = 0; w < 2; ++w) run.set_wall_velocity(w, v * run.now().walls[w].normal);
    run.advance();
    ++k;
    const Real disp = gap_ref - gap();
    const Real ea = disp / g0;
    run.take_cracks(cracks, ea);
    if (sc.snapshot_every > 0 && k % sc.snapshot_every == 0) run.snapshot(out, cracks, snapshots);
    if (k % std::max<std::int64_t>(1, sc.history_every) != 0) continue;
    run.flush_cracks(cracks);
    const Real F = force();
    const Real ratio = run.equilibrium_ratio();
    ratio_sum += ratio;
    ++ratio_n;
    f_hist.push_back(F);
    crack_hist.push_back(cracks.total());
    out.history_row(fmt::format("{},{:.9g},load,{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{},{}", run.now().step, run.now().time, ea, disp, F,
                                brazilian_tensile_strength(F, diameter, thickness), ratio, cracks.tensile(), cracks.shear()));
    out.breaks_rows(cracks.take_rows());
    if (progress)
      std::fprintf(stderr, "\r[grainlab] diametral  strain %.4g  force %.4g N (peak %.4g)  cracks %zu/%zu    ", ea, F, peak,
                   cracks.tensile(), cracks.shear());
    if (pk.offer(F, ea, f_hist.size() - 1, cracks)) peak_disp = disp;
    if (stages.active()) {
      if (stages.done_at(ea)) {
        stop = "stages_done";
        break;
      }
    } else if (peak > 0 && disp > peak_disp && F <= dc.load_fac * peak && (!bonded || (cracks.total() > 0 && run.any(split())))) {
      stop = "post_peak";
      break;
    }
    if (ea >= dc.max_strain) break;
    run.checkpoint(ck, out, L, cracks);
  }
  run.flush_cracks(cracks);
  if (ck.at_end()) run.write_checkpoint(ck, out, L);
  if (progress) std::fprintf(stderr, "\n");
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  run.whole();  // rank 0: the whole system into spec.sys, for the summary and the final snapshot
  if (!run.writer()) return nlohmann::json{{"steps", run.now().step}, {"stop_reason", stop}};  // rank 0 reports

  // Where the first cracks are: the first 10% of the cracks at the peak (at least 5), their
  // tensile fraction and their mean distance from the loaded diameter (x = x_c), over the radius.
  // A uniform spread over the disk gives 4 / (3 pi) = 0.42; cracks along the loaded diameter, ~0.
  Real early_tensile = 0.0, early_offset = 0.0;
  std::size_t early_n = 0;
  {
    const std::size_t want = std::max<std::size_t>(5, (pk.tensile + pk.shear) / 10);
    const auto& shapes = cracks.shapes();
    for (std::size_t q = 0; q < shapes.size() && q < want; ++q) {
      early_tensile += shapes[q].mode == 1 ? 1.0 : 0.0;
      early_offset += std::abs(shapes[q].x.x() - c.x()) / (0.5 * diameter);
      ++early_n;
    }
    if (early_n) {
      early_tensile /= static_cast<Real>(early_n);
      early_offset /= static_cast<Real>(early_n);
    }
  }
  // Crack-initiation force: the force when the crack count first reached 1% of its count at the peak.
  const std::size_t init_sample = pk.crack_initiation(crack_hist);
  const Real crack_init = init_sample < f_hist.size() ? f_hist[init_sample] : 0.0;
  nlohmann::json s = lab_summary(sc, spec, "diametral_compression_test", "diametral compression (Brazilian)");
  s["diameter_m"] = diameter;
  s["thickness_m"] = thickness;
  s["platen_gap_m"] = g0;
  s["platen_width_m"] = dc.w;
  s["platen_depth_m"] = dim == 3 ? dc.d : 1.0;
  s["platen_modulus_Pa"] = emod;
  s["axial_strain_rate_per_s"] = dc.e_rate;
  s["platen_velocity_m_per_s"] = v_platen;
  s["seating_steps"] = seat_steps;
  s["peak_force_N"] = peak;
  s["axial_displacement_at_peak_m"] = peak_disp;
  s["axial_strain_at_peak"] = pk.strain;
  s["bts_Pa"] = brazilian_tensile_strength(peak, diameter, thickness);
  s["bts_formula"] = dim == 3 ? "2 F_max / (pi D t)" : "2 F_max / (pi D), per unit thickness";
  s["crack_initiation_force_N"] = crack_init;
  // Whether the disk split (a crack in its centre, above) or only crushed under the platens by
  // the end of the test.
  s["split"] = !bonded || split();
  s["early_cracks"] = early_n;
  s["early_cracks_tensile_fraction"] = early_tensile;
  s["early_cracks_mean_offset_over_radius"] = early_offset;
  s["mean_equilibrium_ratio"] = ratio_n ? ratio_sum / static_cast<Real>(ratio_n) : 0.0;
  const Real volume = dim == 3 ? 0.25 * kPi * diameter * diameter * thickness : 0.25 * kPi * diameter * diameter;
  quasi_static_check(s, sys, dc.e_rate, diameter, pair_law_modulus(sys), volume, "diametral.dc_eRate");
  if (ck.resuming()) s["resumed_from_step"] = ck.resume_point().header.step;
  return finish_lab_test(std::move(s), spec, out, cracks, pk, sc, opt, stop, loop_s, k - k_start, t_begin, final_state);
}

}  // namespace grainlab
