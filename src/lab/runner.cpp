#include "lab/runner.hpp"
#include "lab/stepper.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "genesis/generate.hpp"
#include "grainlab/version.hpp"
#include "io/atomic_file.hpp"
#include "report/report.hpp"
#include "io/vtu.hpp"
#include "lab/checkpointing.hpp"
#include "lab/compaction_run.hpp"
#include "lab/compression.hpp"
#include "lab/diametral.hpp"
#include "lab/tension.hpp"
#include "lab/genesis_run.hpp"
#include "lab/outputs.hpp"
#include "lab/triaxial.hpp"
#include "measure/regions.hpp"

namespace grainlab {

namespace fs = std::filesystem;

namespace {

// The particles as made overlap? Two at one point have no contact normal: refused. Overlapping
// ones are allowed (a packing may start compressed) and reported, as their release can blow the
// specimen apart.
void warn_overlaps(const System& sys, const Scenario& sc) {
  const PairList& pl = sys.pair_list();
  const auto& P = sys.particles;
  std::size_t overlapping = 0;
  Real worst = 0.0;
  for (std::size_t i = 0; i + 1 < pl.start.size(); ++i)
    for (std::uint32_t p = pl.start[i]; p < pl.start[i + 1]; ++p) {
      const std::uint32_t j = pl.j[p];
      const Real d = (P.x[j] + sys.pair_shift(p) - P.x[i]).norm();
      const Real rmin = std::min(P.radius[i], P.radius[j]);
      if (d <= 1e-9 * rmin) {
        // A list alone numbers its particles in file order.
        const bool listed = !sc.cloud && !sc.lattice && !sc.list.empty();
        const Gid a = std::min(P.gid[i], P.gid[j]), b = std::max(P.gid[i], P.gid[j]);
        throw InputError(Diagnostic{sc.file, 0, 0, listed ? fmt::format("particles.list[{}]", b + 1) : "particles", "",
                                    fmt::format("particles {} and {} are at the same point ({:.9g}, {:.9g}, {:.9g}): a contact "
                                                "between them has no normal",
                                                listed ? fmt::format("particles.list[{}]", a + 1) : fmt::format("{}", a),
                                                listed ? fmt::format("particles.list[{}]", b + 1) : fmt::format("{}", b),
                                                P.x[i].x(), P.x[i].y(), P.x[i].z())});
      }
      const Real overlap = P.radius[i] + P.radius[j] - d;
      if (overlap > 0) {
        ++overlapping;
        worst = std::max(worst, overlap / rmin);
      }
    }
  if (overlapping > 0 && worst > 0.05)
    std::fprintf(stderr, "grainlab: warning: %s: %zu pairs of particles overlap as made, the deepest by %.3g of the smaller "
                         "radius; they push apart in the first steps\n",
                 sc.file.c_str(), overlapping, worst);
}

}  // namespace

Prepared prepare(const Scenario& sc) {
  try {
    if (sc.spring_network) return prepare_spring_network(sc, nullptr);
    Prepared p{make_system(sc), 0.0};
    System& sys = p.system;
    if (sys.particles.size() == 0) throw InputError(Diagnostic{sc.file, 0, 0, "particles", "", "the scenario makes no particles"});
    try {
      sys.build_neighbors();
    } catch (const RunError& e) {
      throw InputError(Diagnostic{sc.file, 0, 0, "domain", "", e.what()});
    }
    warn_overlaps(sys, sc);
    choose_time_step(p, sc);
    return p;
  } catch (const InputError& e) {
    // A refusal of the set-up names the scenario file like one found while reading it.
    std::vector<Diagnostic> ds = e.diagnostics();
    for (Diagnostic& d : ds)
      if (d.file.empty()) d.file = sc.file;
    throw InputError(std::move(ds));
  }
}

void choose_time_step(Prepared& p, const Scenario& sc) {
  p.critical_dt = p.system.safe_time_step(1.0);
  if (sc.dt > 0.0) {
    if (sc.dt > p.critical_dt) {
      throw InputError(Diagnostic{
          sc.file, 0, 0, "integration.dt", fmt::format("{:g}", sc.dt),
          fmt::format("larger than the critical time step estimate {:.4g} (from the masses and the contact and "
                      "bond stiffnesses); allowed (0, {:.4g}], or 0 for automatic",
                      p.critical_dt, p.critical_dt)});
    }
    p.system.integration.dt = sc.dt;
  } else {
    p.system.integration.dt = sc.safety * p.critical_dt;
  }
}

namespace {

struct Columns {
  std::vector<std::string> names;
  std::string header() const {
    std::string h;
    for (std::size_t k = 0; k < names.size(); ++k) h += (k ? "," : "") + names[k];
    return h + "\n";
  }
};

std::vector<Region> make_regions(const Scenario& sc) {
  std::vector<Region> rs;
  for (const MeasureSpec& m : sc.measures) {
    Region r;
    r.name = m.name;
    r.sphere = m.shape == "sphere";
    r.lo = m.lo;
    r.hi = m.hi;
    r.center = m.center;
    r.radius = m.radius;
    r.dim = sc.dim;
    rs.push_back(r);
  }
  return rs;
}

// The loop state of a plain run beyond its system: why it stopped (checkpoints store it).
struct PlainLoop {
  std::string stop_reason = "step_limit";
};
template <class Ar>
void archive(Ar& ar, PlainLoop& L) {
  ar(L.stop_reason);
}

class Progress {
 public:
  Progress(const std::string& mode, std::int64_t total) : total_(total) {
    enabled_ = mode == "on" || (mode == "auto" && ::isatty(2));
    start_ = last_ = std::chrono::steady_clock::now();
  }
  void update(std::int64_t step, double time) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_).count() < 0.5) return;
    last_ = now;
    const double el = std::chrono::duration<double>(now - start_).count();
    const double rate = el > 0 ? step / el : 0.0;
    const double eta = rate > 0 ? (total_ - step) / rate : 0.0;
    std::fprintf(stderr, "\r[grainlab] step %lld/%lld (%.0f%%)  t = %.4g s  %.3gk steps/s  ETA %d:%02d   ",
                 static_cast<long long>(step), static_cast<long long>(total_), 100.0 * step / total_, time, rate / 1e3,
                 static_cast<int>(eta) / 60, static_cast<int>(eta) % 60);
  }
  void done() {
    if (enabled_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_ = false;
  std::int64_t total_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace

namespace {

nlohmann::json run_scenario_here(const Scenario& sc, const RunOptions& opt, System* final_state) {
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  if (sc.soft_grains) return run_soft_grain_compaction(sc, opt);
  if (sc.spring_network) return run_spring_network(sc, opt, final_state);
  if (sc.genesis) return run_material_genesis(sc, opt, final_state);
  if (sc.compression) return run_compression(sc, opt, final_state);
  if (sc.diametral) return run_diametral(sc, opt, final_state);
  if (sc.tension) return run_tension(sc, opt, final_state);
  const auto t_begin = std::chrono::steady_clock::now();
  // A plain granular run: its whole state is the system's (docs/checkpoints.md). Under MPI
  // (opt.comm of several ranks) rank 0 builds and starts the system (or reads the checkpoint),
  // then every rank steps its part; the history rows and the summary are reductions over the
  // ranks, and snapshots gather the whole system to rank 0, which writes.
  RunCheckpoints ck(sc, opt, "granular");
  const bool rank0 = !opt.comm || opt.comm->rank() == 0;
  Prepared prep;
  PlainLoop L;
  std::size_t n = 0;
  if (rank0) {
    prep = prepare(sc);
    if (ck.resuming()) ck.restore(prep.system, L);
    else prep.system.start();
    n = prep.system.particles.size();
  }
  System& sys = prep.system;
  LabStepper run(sys, opt.comm);
  run.share(L);
  run.share(n);
  run.decompose();
  const std::vector<Region> regions = make_regions(sc);

  // Rank 0's choice, on every rank (the others write nothing, but measure with it).
  const bool out = run.any(opt.write_outputs);
  RunOutputs outputs(opt.out_dir, opt.write_outputs, sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  const bool snapshots = run.snapshots_on(sc, opt);

  // history.csv columns
  std::vector<std::string> cols = {"step", "time_s", "kinetic_energy_J", "rotational_energy_J", "strain_energy_J",
                                   "gravitational_energy_J", "total_energy_J", "contacts", "wall_contacts",
                                   "sliding_contacts", "coordination_number", "equilibrium_ratio",
                                   "max_overlap_ratio", "neighbor_builds"};
  if (run.now().box.deforming())
    for (int a = 0; a < sc.dim; ++a) cols.push_back(fmt::format("box_length_{}_m", "xyz"[a]));
  for (const Wall& w : run.now().walls)
    for (int a = 0; a < sc.dim; ++a) cols.push_back(fmt::format("wall_{}_force_{}_N", w.name, "xyz"[a]));
  for (const Region& r : regions) {
    cols.push_back(r.name + "_porosity");
    cols.push_back(r.name + "_coordination_number");
  }
  outputs.history_header(cols);

  auto sample = [&]() {
    const Energies e = run.energies();
    const ContactStats cs = run.contact_stats();
    const Real ratio = run.equilibrium_ratio();
    const System& s = run.now();
    std::string row = fmt::format("{},{:.10g},{:.10g},{:.10g},{:.10g},{:.10g},{:.10g},{},{},{},{:.6g},{:.6g},{:.6g},{}",
                                  s.step, s.time, e.kinetic, e.rotational, e.strain, e.gravitational, e.total(),
                                  cs.particle_contacts, cs.wall_contacts, cs.sliding,
                                  n ? (2.0 * cs.particle_contacts + cs.wall_contacts) / n : 0.0, ratio,
                                  cs.max_overlap_ratio, s.neighbor_builds());
    if (s.box.deforming())
      for (int a = 0; a < sc.dim; ++a) row += fmt::format(",{:.10g}", s.box.length()[a]);
    for (std::size_t k = 0; k < s.walls.size(); ++k)
      for (int a = 0; a < sc.dim; ++a) row += fmt::format(",{:.10g}", run.wall_force(k)[a]);
    for (const Region& r : regions) {
      const RegionMeasure m = run.measure(r);
      row += fmt::format(",{:.8g},{:.6g}", m.porosity, m.coordination_number);
    }
    outputs.history_row(row);
  };

  const bool resuming = run.any(ck.resuming());
  if (out && !resuming) {
    sample();
    run.snapshot(outputs, snapshots);
  }
  ck.accept_stop_requests();
  Progress progress(run.writer() ? sc.progress : "off", sc.steps);
  std::string& stop_reason = L.stop_reason;
  const auto t_loop = std::chrono::steady_clock::now();
  const std::int64_t step_start = run.now().step;
  while (run.now().step < sc.steps) {
    run.advance();
    const std::int64_t step = run.now().step;
    // The snapshot before the checkpoint: a checkpoint at a snapshot step records it, and a run
    // continued from there (at the next step) has it in its series.
    if (out && sc.snapshot_every > 0 && step % sc.snapshot_every == 0) run.snapshot(outputs, snapshots);
    if (out && step % sc.history_every == 0) {
      sample();
      run.checkpoint(ck, outputs, L);
    }
    if (step % sc.check_every == 0) {
      if (sc.end_time > 0 && run.now().time >= sc.end_time) {
        stop_reason = "end_time";
        break;
      }
      if (sc.ratio_limit > 0 && run.equilibrium_ratio() < sc.ratio_limit) {
        stop_reason = "equilibrium";
        break;
      }
      progress.update(step, run.now().time);
    }
  }
  progress.done();
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  if (out && run.now().step % sc.history_every != 0) sample();
  run.snapshot(outputs, out && snapshots);
  if (ck.at_end()) run.write_checkpoint(ck, outputs, L);

  // summary.json: the reductions first (on every rank), then the whole system on rank 0.
  const Energies e = run.energies();
  const ContactStats cs = run.contact_stats();
  const Real ratio = run.equilibrium_ratio();
  std::vector<RegionMeasure> measured;
  for (const Region& r : regions) measured.push_back(run.measure(r));
  Region domain;
  domain.name = "domain";
  domain.lo = run.now().box.lo;
  domain.hi = run.now().box.hi;
  domain.dim = sc.dim;
  const RegionMeasure whole_domain = run.measure(domain);
  std::vector<Vec3> wall_forces;
  for (std::size_t k = 0; k < run.now().walls.size(); ++k) wall_forces.push_back(run.wall_force(k));
  const std::int64_t neighbor_builds = run.now().neighbor_builds();
  run.whole();  // rank 0: the whole system into sys, for its step, time and the final state
  if (!run.writer()) return nlohmann::json{{"steps", run.now().step}, {"stop_reason", stop_reason}};  // rank 0 reports
  nlohmann::json s = summary_header(sc, sc.dim);
  s["particles"] = n;
  s["steps"] = sys.step;
  s["stop_reason"] = stop_reason;
  s["time_s"] = sys.time;
  s["time_step_s"] = sys.integration.dt;
  s["critical_time_step_s"] = prep.critical_dt;
  s["contacts"] = cs.particle_contacts;
  s["wall_contacts"] = cs.wall_contacts;
  s["sliding_contacts"] = cs.sliding;
  s["coordination_number_global"] = n ? (2.0 * cs.particle_contacts + cs.wall_contacts) / n : 0.0;
  s["equilibrium_ratio"] = ratio;
  s["max_overlap_ratio"] = cs.max_overlap_ratio;
  s["mean_overlap_ratio"] = cs.mean_overlap_ratio;
  s["kinetic_energy_J"] = e.kinetic;
  s["rotational_energy_J"] = e.rotational;
  s["strain_energy_J"] = e.strain;
  s["neighbor_builds"] = neighbor_builds;
  nlohmann::json meas = nlohmann::json::object();
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const Region& r = regions[k];
    const RegionMeasure& m = measured[k];
    meas[r.name] = {{"porosity", m.porosity},
                    {"coordination_number", m.coordination_number},
                    {"grains", m.grains},
                    {"solid_volume_m3", m.solid_volume},
                    {"volume_m3", r.volume()}};
  }
  s["measurements"] = meas;
  // Headline porosity and coordination number: the first measurement region's, else the whole
  // domain's (docs/outputs.md).
  if (!regions.empty()) {
    s["porosity"] = meas[regions.front().name]["porosity"];
    s["coordination_number"] = meas[regions.front().name]["coordination_number"];
    s["porosity_region"] = regions.front().name;
  } else {
    s["porosity"] = whole_domain.porosity;
    s["coordination_number"] = s["coordination_number_global"];
    s["porosity_region"] = "domain";
  }
  nlohmann::json walls = nlohmann::json::object();
  for (std::size_t k = 0; k < sys.walls.size(); ++k)
    walls[sys.walls[k].name] = {{"force_N", {wall_forces[k].x(), wall_forces[k].y(), wall_forces[k].z()}}};
  s["walls"] = walls;
  s["snapshots"] = outputs.snapshots();
  if (opt.comm && opt.comm->size() > 1) s["ranks"] = opt.comm->size();
  if (resuming) s["resumed_from_step"] = step_start;
  add_timing(s, loop_s, sys.step - step_start, n, t_begin);
  outputs.finish(s, sc);
  if (final_state) *final_state = std::move(sys);
  return s;
}

}  // namespace

nlohmann::json run_scenario(const Scenario& sc, const RunOptions& opt, System* final_state) {
  try {
    return run_scenario_here(sc, opt, final_state);
  } catch (const InputError& e) {
    // A refusal found while running (a cloud that does not fit the vessel or the memory, ...)
    // names the scenario file like one found while reading it.
    std::vector<Diagnostic> ds = e.diagnostics();
    for (Diagnostic& d : ds)
      if (d.file.empty()) d.file = sc.file;
    throw InputError(std::move(ds));
  }
}

}  // namespace grainlab