#include "lab/triaxial.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <tuple>

#include "analysis/cracks.hpp"
#include "analysis/invariants.hpp"
#include "analysis/mesostructure.hpp"
#include "core/archive.hpp"
#include "core/error.hpp"
#include "core/memory.hpp"
#include "grainlab/version.hpp"
#include "io/atomic_file.hpp"
#include "io/lammps_data.hpp"
#include "lab/checkpointing.hpp"
#include "lab/outputs.hpp"
#include "lab/stepper.hpp"
#include "parallel/rank_decomposition.hpp"

namespace grainlab {

Vec3 triaxial_rates(const std::string& mode, Real e) {
  const Real s3 = std::sqrt(3.0);
  const Vec3 txc(e / s3, e / s3, -2.0 * e / s3);
  if (mode == "TXC") return txc;
  if (mode == "TXE") return -txc;
  if (mode == "hydrostatic") return Vec3::Constant(-e);
  return Vec3::Zero();
}

namespace {

SpringNetworkSpec spec_of(const SpringNetworkScenario& n) {
  SpringNetworkSpec s;
  s.particles = n.particles;
  s.volume_fraction = n.volume_fraction;
  s.mass = n.mass;
  s.diameter = n.diameter;
  s.bond_cutoff = n.bond_cutoff;
  s.pair_cutoff = n.pair_cutoff;
  s.grains = n.grains;
  s.grain_volume_fraction = n.grain_volume_fraction;
  s.plastic_stretch = n.plastic_stretch;
  s.packing_iterations = n.packing_iterations;
  s.packing_overlap = n.packing_overlap;
  s.data_file = n.data_file;
  s.replicate = n.replicate;
  for (int c = 0; c < 3; ++c) {
    s.bond[c] = {n.bond[c][0], n.bond[c][1], n.bond[c][2], n.damping};
    s.pair[c] = {n.pair_k[c], n.damping};
  }
  return s;
}

// Counts of bonds by class, broken, and plastically stretched (binder bonds: BB and BG).
struct BondCounts {
  std::array<std::size_t, 3> total{0, 0, 0}, broken{0, 0, 0};
  std::size_t binder = 0, stretched = 0, stretched_broken = 0;
};

void count_bond(BondCounts& c, std::uint8_t cls, std::uint8_t fl) {
  ++c.total[cls];
  if (fl & kBondBroken) ++c.broken[cls];
  if (cls != kGG) {
    ++c.binder;
    if (fl & kBondStretched) {
      ++c.stretched;
      if (fl & kBondBroken) ++c.stretched_broken;
    }
  }
}

BondCounts add(BondCounts a, const BondCounts& b) {
  for (int k = 0; k < 3; ++k) {
    a.total[k] += b.total[k];
    a.broken[k] += b.broken[k];
  }
  a.binder += b.binder;
  a.stretched += b.stretched;
  a.stretched_broken += b.stretched_broken;
  return a;
}

BondCounts count_bonds(const BondStore& b) {
  BondCounts c;
  for (std::size_t k = 0; k < b.size(); ++k) count_bond(c, b.cls[k], b.flags[k]);
  return c;
}

// The undeformed midpoint of a bond between initial positions a and b (minimum image in L0).
Vec3 undeformed_midpoint(const Vec3& a, const Vec3& b, const Vec3& L0) {
  Vec3 d = b - a;
  for (int k = 0; k < 3; ++k) d[k] -= L0[k] * std::round(d[k] / L0[k]);
  return a + 0.5 * d;
}

Real fraction(std::size_t a, std::size_t b) { return b ? static_cast<Real>(a) / b : 0.0; }

// Break positions in the undeformed solid: midpoint of the two particles' initial positions.
std::vector<Vec3> break_points(const System& s, const Vec3& L0) {
  std::vector<Vec3> pts;
  for (std::size_t b = 0; b < s.bonds.size(); ++b) {
    if (!s.bonds.broken(b)) continue;
    const System::BondEnds e = s.bond_ends(b);
    pts.push_back(undeformed_midpoint(s.particles.x0[e.lo], s.particles.x0[e.hi], L0));
  }
  return pts;
}

// One history sample of the loading curve.
struct Sample {
  Real strain, shear, lode, pressure, broken_bb, broken_bg, cracks, crack_length, crack_area;
  Real log_volume;  // ln(V / V0)
};

// What the test carries from step to step (a checkpoint stores it).
struct TriaxialLoop {
  int phase = 0;                // 0 preload, 1 hold, 2 loading
  std::int64_t hold_done = 0;   // hold steps done
  std::int64_t steps_start = 0;
  std::size_t particles = 0;
  std::string summary;          // summary.json's keys so far (as JSON text)
  BondCounts c0;
  Vec3 L_genesis = Vec3::Zero(), L0 = Vec3::Zero();
  Real t0 = 0.0, strain_rate = 0.0, peak = 0.0;
  bool loading = false;
  std::vector<Sample> samples;
  std::vector<int> last_labels;
  std::string stop_reason = "max_strain";
};

template <class Ar>
void archive(Ar& ar, TriaxialLoop& T) {
  ar(T.phase, T.hold_done, T.steps_start, T.particles, T.summary, T.c0, T.L_genesis, T.L0, T.t0, T.strain_rate, T.peak,
     T.loading, T.samples, T.last_labels, T.stop_reason);
}

// One row of breaks.csv for break `ev` of system `s`, keyed (step, lower gid, higher gid): rows
// are written in that order, whichever rank records them.
struct BreakRow {
  std::int64_t step;
  Gid gi, gj;
  std::string text;
  bool operator<(const BreakRow& o) const { return std::tie(step, gi, gj) < std::tie(o.step, o.gi, o.gj); }
};

BreakRow break_row(const System& s, const BreakEvent& ev, const Vec3& L_genesis, Real shear_strain) {
  const std::size_t b = ev.bond;
  const System::BondEnds e = s.bond_ends(b);
  const Vec3 xi = s.particles.x[e.lo];
  Vec3 xm = xi + 0.5 * (s.particles.x[e.hi] + e.shift - xi);
  // Into the box on its periodic axes: a particle is wrapped only at a neighbour build, and a
  // decomposed run's parts build at every distribution too, so the same midpoint may lie one
  // period apart in the two runs until it is wrapped.
  const Vec3 L = s.box.length();
  for (int a = 0; a < s.dim; ++a)
    if (s.box.periodic[a]) {
      xm[a] -= L[a] * std::floor((xm[a] - s.box.lo[a]) / L[a]);
      if (xm[a] >= s.box.hi[a]) xm[a] = s.box.lo[a];  // round-off at the upper edge
    }
  const Vec3 x0 = undeformed_midpoint(s.particles.x0[e.lo], s.particles.x0[e.hi], L_genesis);
  return {ev.step, s.bond_gi(b), s.bond_gj(b),
          fmt::format("{},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{},tensile,{:.8g},{:.8g}\n", ev.step, ev.time, xm.x(),
                      xm.y(), xm.z(), x0.x(), x0.y(), x0.z(), bond_class_name(s.bonds.cls[b]), s.bonds.r0[b],
                      shear_strain)};
}

// The system a spring-network test steps: the single System, or, with RunOptions::comm of more
// than one rank, this rank's part of the specimen decomposed over the ranks
// (parallel/rank_decomposition.hpp). Every rank runs the driver alike and takes the same
// decisions (the stress is combined from every rank in rank order); only rank 0 writes, and
// it gathers the whole system when a history row or a snapshot needs it.
class NetworkStepper : public Stepper {
 public:
  using Stepper::Stepper;
  Mat3 stress() { return dec_ ? dec_->stress() : sys_.stress(); }  // collective
  Real pressure() { return -stress().trace() / 3.0; }               // collective
  void set_strain_rate(const Vec3& rate) {
    if (dec_) dec_->set_strain_rate(rate);
    else sys_.box.strain_rate = rate;
  }
  void set_pressure_control(const PressureControl& pc) {
    if (dec_) dec_->set_pressure_control(pc);
    else sys_.pressure_control = pc;
  }
  // Collective: the bonds of the whole system counted (each by the rank of its lower-id end, and
  // those broken before the last distribution by rank 0, which keeps them).
  BondCounts bond_counts() {
    if (!dec_) return count_bonds(sys_.bonds);
    BondCounts c;
    const BondStore& B = dec_->part().bonds;
    for (std::size_t b = 0; b < B.size(); ++b)
      if (dec_->records(b)) count_bond(c, B.cls[b], B.flags[b]);
    if (const Decomposition* planner = dec_->planner()) c = add(c, count_bonds(planner->broken_aside()));
    const std::vector<double> mine = {double(c.total[0]), double(c.broken[0]), double(c.total[1]), double(c.broken[1]),
                                      double(c.total[2]), double(c.broken[2]), double(c.binder),   double(c.stretched),
                                      double(c.stretched_broken)};
    const std::vector<double> sum = Stepper::sum(mine);
    BondCounts t;
    for (int k = 0; k < 3; ++k) {
      t.total[k] = static_cast<std::size_t>(sum[2 * k]);
      t.broken[k] = static_cast<std::size_t>(sum[2 * k + 1]);
    }
    t.binder = static_cast<std::size_t>(sum[6]);
    t.stretched = static_cast<std::size_t>(sum[7]);
    t.stretched_broken = static_cast<std::size_t>(sum[8]);
    return t;
  }
  // Collective: the undeformed midpoints of the broken bonds (break_points), on rank 0; under MPI
  // in (lower gid, higher gid) order, gathered from the ranks that record them.
  std::vector<Vec3> broken_points(const Vec3& L0) {
    if (!dec_) return break_points(sys_, L0);
    std::vector<std::int64_t> keys;
    std::vector<Vec3> pts;
    const System& p = dec_->part();
    for (std::size_t b = 0; b < p.bonds.size(); ++b)
      if (p.bonds.broken(b) && dec_->records(b)) {
        keys.insert(keys.end(), {static_cast<std::int64_t>(p.bond_gi(b)), static_cast<std::int64_t>(p.bond_gj(b))});
        const System::BondEnds e = p.bond_ends(b);
        pts.push_back(undeformed_midpoint(p.particles.x0[e.lo], p.particles.x0[e.hi], L0));
      }
    if (const Decomposition* planner = dec_->planner()) {
      const BondStore& aside = planner->broken_aside();
      for (std::size_t b = 0; b < aside.size(); ++b) {
        keys.insert(keys.end(), {static_cast<std::int64_t>(std::min(aside.i[b], aside.j[b])),
                                 static_cast<std::int64_t>(std::max(aside.i[b], aside.j[b]))});
        const auto& [a, c] = planner->broken_aside_x0()[b];
        pts.push_back(undeformed_midpoint(a, c, L0));
      }
    }
    ByteWriter w;
    w(keys, pts);
    const std::vector<std::string> all = comm_->gather(w.take());
    std::vector<std::pair<std::pair<std::int64_t, std::int64_t>, Vec3>> merged;
    for (const std::string& bytes : all) {
      ByteReader r(bytes.data(), bytes.size(), "broken bonds");
      keys.clear();
      pts.clear();
      r(keys, pts);
      for (std::size_t k = 0; k < pts.size(); ++k) merged.push_back({{keys[2 * k], keys[2 * k + 1]}, pts[k]});
    }
    std::sort(merged.begin(), merged.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    std::vector<Vec3> out;
    for (const auto& m : merged) out.push_back(m.second);
    return out;
  }
  // Collective: the kinetic energy of the whole system (the ranks' sums over their own
  // particles, in rank order).
  Real kinetic_energy() {
    if (!dec_) return sys_.energies().kinetic;
    const ParticleStore& P = dec_->part().particles;
    Real e = 0.0;
    for (std::size_t k = 0; k < P.size(); ++k)
      if (!(P.fix[k] & kGhostParticle)) e += 0.5 * P.mass[k] * P.v[k].squaredNorm();
    return Stepper::sum({e})[0];
  }

  // The breaks of the last step, as rows (this rank's, when decomposed).
  void take_breaks(const Vec3& L_genesis, Real shear_strain) {
    const System& s = now();
    const std::vector<BreakEvent>& events = dec_ ? dec_->last_breaks() : sys_.breaks();
    const std::size_t first = rows_.size();
    for (const BreakEvent& ev : events) rows_.push_back(break_row(s, ev, L_genesis, shear_strain));
    std::sort(rows_.begin() + static_cast<std::ptrdiff_t>(first), rows_.end());
    if (!dec_) sys_.clear_breaks();
  }
  // Collective: the rows taken so far, from every rank, in (step, gid) order, for rank 0 to write.
  std::string flush_rows() {
    std::string text;
    if (!dec_) {
      for (const BreakRow& r : rows_) text += r.text;
      rows_.clear();
      return text;
    }
    ByteWriter w;
    std::vector<std::int64_t> keys;
    std::vector<std::string> texts;
    for (const BreakRow& r : rows_) {
      keys.insert(keys.end(), {r.step, static_cast<std::int64_t>(r.gi), static_cast<std::int64_t>(r.gj)});
      texts.push_back(r.text);
    }
    rows_.clear();
    w(keys, texts);
    const std::vector<std::string> all = comm_->gather(w.take());
    std::vector<BreakRow> merged;
    for (const std::string& bytes : all) {
      ByteReader r(bytes.data(), bytes.size(), "break rows");
      keys.clear();
      texts.clear();
      r(keys, texts);
      for (std::size_t k = 0; k < texts.size(); ++k)
        merged.push_back({keys[3 * k], static_cast<Gid>(keys[3 * k + 1]), static_cast<Gid>(keys[3 * k + 2]), std::move(texts[k])});
    }
    std::sort(merged.begin(), merged.end());
    for (const BreakRow& r : merged) text += r.text;
    return text;
  }
 private:
  std::vector<BreakRow> rows_;
};

}  // namespace

void check_spring_network_memory(const Scenario& sc) {
  const SpringNetworkScenario& n = *sc.spring_network;
  if (!n.data_file.empty()) return;  // its size is known once read
  refuse_beyond_memory(Diagnostic{sc.file, 0, 0, "spring_network.particles", std::to_string(n.particles), ""},
                       static_cast<double>(n.particles), 2.0e3, "the particles",
                       "the peak of genesis measured for 10^6 particles");
  const double copies = static_cast<double>(n.replicate[0]) * n.replicate[1] * n.replicate[2];
  if (copies > 1)
    refuse_beyond_memory(Diagnostic{sc.file, 0, 0, "spring_network.replicate",
                                    fmt::format("[{}, {}, {}]", n.replicate[0], n.replicate[1], n.replicate[2]), ""},
                         static_cast<double>(n.particles) * copies, 500.0, "the replicated particles",
                         "the peak measured replicating 10^6 particles to 1.2 x 10^7");
}

Prepared prepare_spring_network(const Scenario& sc, SpringNetworkInfo* info_out) {
  check_spring_network_memory(sc);
  SpringNetworkInfo info;
  Rng rng(sc.seed);
  Prepared p{make_spring_network(spec_of(*sc.spring_network), rng, info), 0.0};
  System& sys = p.system;
  try {
    sys.build_neighbors();
  } catch (const RunError& e) {
    throw InputError(Diagnostic{sc.file, 0, 0, "spring_network.particles", "", e.what()});
  }
  choose_time_step(p, sc);
  sys.integration.local_damping = sc.local_damping;
  sys.neighbor.sort_every = sc.sort_every;
  if (info_out) *info_out = info;
  return p;
}

// A new test: the specimen by genesis (or a data file), the summary's description of it, the
// mesostructure statistics, and the initial forces.
static void begin_spring_network(const Scenario& sc, const RunOptions& opt, const TriaxialScenario& tx, System& sys, TriaxialLoop& T,
                          nlohmann::json& s) {
  SpringNetworkInfo info;
  Prepared prep = prepare_spring_network(sc, &info);
  sys = std::move(prep.system);
  const Real B = tx.bulk_modulus;
  const Real dt = sys.integration.dt;
  const Vec3 L_genesis = sys.box.length();
  T.L_genesis = L_genesis;
  T.particles = info.particles;
  if (opt.write_outputs && sc.lammps_data)
    write_lammps_data(opt.out_dir + "/specimen.data", to_lammps_data(sys, "grainlab specimen " + sc.name));

  s = summary_header(sc, 3);
  s["model"] = "spring_network";
  s["material"] = sc.spring_network->material;
  s["test"] = tx.mode;
  s["stress_unit"] = "binder bulk modulus B";
  s["bulk_modulus_unit_k_per_d"] = B;
  s["particles"] = info.particles;
  s["binder_particles"] = info.binder_particles;
  s["grain_particles"] = info.grain_particles;
  s["grains"] = info.grains;
  s["filler_particle_fraction"] = info.filler_fraction;
  s["particles_per_grain"] = info.particles_per_grain;
  s["particles_per_grain_min"] = info.min_particles_per_grain;
  s["particles_per_grain_max"] = info.max_particles_per_grain;
  s["grain_radius_d"] = info.grain_radius;
  s["box_length_d"] = L_genesis.x();
  s["bonds"] = {{"BB", info.bonds[kBB]}, {"BG", info.bonds[kBG]}, {"GG", info.bonds[kGG]}};
  s["bonds_per_particle"] = info.bonds_per_particle;
  s["packing"] = {{"iterations", info.packing.iterations},
                  {"max_overlap_d", info.packing.max_overlap},
                  {"mean_overlap_d", info.packing.mean_overlap},
                  {"soft_pressure_k_per_d", info.packing.pressure}};
  s["time_step_tau"] = dt;
  s["critical_time_step_tau"] = prep.critical_dt;

  if (tx.mesostructure_voxels > 0 && !info.grain_centres.empty()) {
    Rng mrng(sc.seed + 1);
    const MesostructureStats m = mesostructure_stats(info.grain_centres, info.grain_radius, L_genesis.x(),
                                                     tx.mesostructure_voxels, {2, 4, 8, 16, 32}, 1000, mrng);
    nlohmann::json mj;
    mj["voxels"] = m.voxels;
    mj["filler_fraction"] = m.filler_fraction;
    for (const Coarseness& c : m.coarseness)
      mj["coarseness"].push_back({{"window_voxels", c.window}, {"window_fraction", c.fraction}, {"mean", c.mean}, {"sd", c.sd}});
    std::string csv = "lag_d,S2_x,S2_y,S2_z\n";
    for (std::size_t k = 0; k < m.lag.size(); ++k)
      csv += fmt::format("{:.6g},{:.8g},{:.8g},{:.8g}\n", m.lag[k], m.autocorrelation[0][k], m.autocorrelation[1][k],
                         m.autocorrelation[2][k]);
    if (opt.write_outputs) write_file_atomic(opt.out_dir + "/autocorrelation.csv", csv);
    // Anisotropy: largest difference between the three axes' S2, over all lags.
    Real aniso = 0;
    for (std::size_t k = 0; k < m.lag.size(); ++k)
      aniso = std::max({aniso, std::abs(m.autocorrelation[0][k] - m.autocorrelation[1][k]),
                        std::abs(m.autocorrelation[1][k] - m.autocorrelation[2][k]),
                        std::abs(m.autocorrelation[0][k] - m.autocorrelation[2][k])});
    mj["autocorrelation_max_axis_difference"] = aniso;
    s["mesostructure"] = mj;
  }

  sys.start();
  T.c0 = count_bonds(sys.bonds);
  T.steps_start = sys.step;
}

nlohmann::json run_spring_network(const Scenario& sc, const RunOptions& opt, System* final_state) {
  const auto t_begin = std::chrono::steady_clock::now();
  const TriaxialScenario tx = sc.triaxial.value_or(TriaxialScenario{});
  const Real B = tx.bulk_modulus;
  RunCheckpoints ck(sc, opt, "spring_network");
  System sys;
  NetworkStepper st(sys, opt.comm);
  RunOutputs out(opt.out_dir, opt.write_outputs && st.writer(), sc.snapshots, ck.outputs_state(), sc.snapshot_bonds);
  TriaxialLoop T;
  nlohmann::json s;
  if (ck.resuming()) {
    // The specimen, its genesis summary and the loop come from the checkpoint: no genesis again.
    ck.restore(sys, T);
    s = nlohmann::json::parse(T.summary);
  } else if (st.writer()) {
    begin_spring_network(sc, opt, tx, sys, T, s);
  }
  // Under MPI only rank 0 reads the checkpoint (the other ranks run as if new): it tells them.
  const bool resuming = st.decomposed() ? st.any(ck.resuming()) : ck.resuming();
  if (st.decomposed()) {
    // Rank 0 made the specimen or read it: the loop's state to every rank, then the parts.
    ByteWriter w;
    w(T);
    const std::string bytes = opt.comm->broadcast(w.take());
    ByteReader r(bytes.data(), bytes.size(), "the loop state");
    r(T);
    st.decompose();
    s["ranks"] = opt.comm->size();
  }
  const Real dt = st.now().integration.dt;
  const Vec3 L_genesis = T.L_genesis;
  ck.accept_stop_requests();
  const BondCounts& c0 = T.c0;
  std::string& stop_reason = T.stop_reason;

  // ------------------------------------------------------------------ history and breaks
  std::vector<std::string> cols = {"step", "time", "shear_strain", "strain_x", "strain_y", "strain_z",
                                   "volumetric_strain", "sigma_xx", "sigma_yy", "sigma_zz", "sigma_xy", "sigma_xz",
                                   "sigma_yz", "pressure", "shear_stress", "J3", "lode_angle", "broken_fraction_bb",
                                   "broken_fraction_bg", "broken_fraction_gg", "plastic_fraction",
                                   "plastic_broken_fraction", "cracks", "crack_length", "crack_area", "kinetic_energy"};
  out.history_header(cols);
  std::vector<Sample>& samples = T.samples;
  if (!resuming) T.L0 = st.now().box.length();
  Vec3& L0 = T.L0;
  Real& t0 = T.t0;
  Real& strain_rate = T.strain_rate;
  bool& loading = T.loading;
  std::vector<int>& last_labels = T.last_labels;
  // A checkpoint now. Under MPI the decision is every rank's (any rank's signal or rank 0's
  // schedule); rank 0 writes the whole system gathered, and the parts are cut again from it, as
  // a run resumed from this checkpoint cuts them: so the resumed run continues bit for bit.
  auto write_checkpoint = [&]() {
    T.summary = s.dump();
    st.write_checkpoint(ck, out, T);
  };
  auto checkpoint = [&]() {
    if (st.decomposed() ? st.any(ck.due(st.now())) : ck.due(sys)) write_checkpoint();
  };
  auto stress_row = [&]() {
    const Mat3 sig = st.stress();
    const StressInvariants inv = invariants(sig);
    const System& now = st.now();
    const Vec3 L = now.box.length();
    const Vec3 e(std::log(L.x() / L0.x()), std::log(L.y() / L0.y()), std::log(L.z() / L0.z()));
    const Real ev = L.prod() / L0.prod() - 1.0;
    const Real shear_strain = loading ? strain_rate * (now.time - t0) : 0.0;
    out.breaks_rows(st.flush_rows());  // the rows up to this step, from every rank
    const BondCounts c = st.bond_counts();
    // On rank 0 (the others cluster nothing and write nothing).
    const CrackStats cr = cluster_cracks(st.broken_points(L_genesis), Vec3::Zero(), L_genesis, tx.crack_cell * sc.spring_network->diameter);
    last_labels = cr.label;
    const Real diag = L_genesis.norm();
    const Sample smp{shear_strain, inv.shear / B, inv.lode, inv.pressure / B, fraction(c.broken[kBB], c0.total[kBB]),
                     fraction(c.broken[kBG], c0.total[kBG]), static_cast<Real>(cr.cracks.size()), cr.mean_length / diag,
                     cr.mean_area, e.sum()};
    out.history_row(fmt::format(
        "{},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},"
        "{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{},{:.8g},{:.8g},{:.8g}",
        now.step, now.time, shear_strain, e.x(), e.y(), e.z(), ev, sig(0, 0) / B, sig(1, 1) / B, sig(2, 2) / B, sig(0, 1) / B,
        sig(0, 2) / B, sig(1, 2) / B, inv.pressure / B, inv.shear / B, inv.J3 / (B * B * B), inv.lode, smp.broken_bb,
        smp.broken_bg, fraction(c.broken[kGG], c0.total[kGG]), fraction(c.stretched, c.binder),
        fraction(c.stretched_broken, c.stretched), cr.cracks.size(), smp.crack_length, smp.crack_area,
        st.kinetic_energy()));
    return smp;
  };
  auto step_once = [&]() {
    st.advance();
    st.take_breaks(L_genesis, loading ? strain_rate * (st.now().time - t0) : 0.0);
    if (!st.decomposed()) out.breaks_rows(st.flush_rows());  // one process: as they happen
    if (st.now().step >= sc.steps) {
      stop_reason = "step_limit";
      return false;
    }
    return true;
  };

  const auto t_loop = std::chrono::steady_clock::now();
  const std::int64_t steps_start = T.steps_start;
  const std::int64_t steps_resumed = st.now().step;
  // Under MPI the crack labels of the history rows follow the gathered (gid) order of the
  // breaks: a snapshot labels the gathered system's own.
  const Real crack_cell = tx.crack_cell * sc.spring_network->diameter;
  // Rank 0's choice, on every rank (the others write nothing, but gather with it).
  const bool snapshots = sc.snapshots && (st.decomposed() ? st.any(opt.write_outputs) : opt.write_outputs);
  auto snapshot = [&](const std::vector<int>* labels) {
    if (!snapshots) return;
    const System& whole = st.whole();
    std::vector<int> own;
    if (labels && st.decomposed() && st.writer()) {
      own = cluster_cracks(break_points(whole, L_genesis), Vec3::Zero(), L_genesis, crack_cell).label;
      labels = &own;
    }
    out.snapshot(whole, labels);
    st.release_whole();
  };
  if (!resuming) snapshot(nullptr);

  if (tx.mode == "moduli") {
    // Small hydrostatic, then (from the same reference state) uniaxial strain: ramp, hold, read
    // the stress averaged over the last quarter of the hold.
    // (Under MPI rank 0 keeps the reference state of the whole system and the parts are cut
    // from it again for the second probe.)
    System reference = st.decomposed() ? st.whole() : sys;
    st.release_whole();
    const Vec3 L_ref = st.now().box.length();
    const Mat3 sigma0 = st.stress();
    auto apply = [&](const Vec3& total_strain) {
      const std::int64_t ramp = std::max<std::int64_t>(1, std::llround(tx.modulus_ramp_time / dt));
      const std::int64_t hold = std::max<std::int64_t>(4, std::llround(tx.modulus_hold_time / dt));
      // A constant rate whose product over the ramp gives exp(total) exactly in length.
      Vec3 rate = Vec3::Zero();
      for (int a = 0; a < 3; ++a) rate[a] = (std::exp(total_strain[a] / ramp) - 1.0) / dt;
      st.set_strain_rate(rate);
      for (std::int64_t k = 0; k < ramp; ++k) st.advance();
      st.set_strain_rate(Vec3::Zero());
      Mat3 avg = Mat3::Zero();
      std::int64_t count = 0;
      for (std::int64_t k = 0; k < hold; ++k) {
        st.advance();
        if (k >= hold - hold / 4) {
          avg += st.stress();
          ++count;
        }
      }
      return Mat3(avg / static_cast<Real>(count));
    };
    const Real e = tx.modulus_strain;
    const Mat3 sh = apply(Vec3::Constant(-e / 3.0));
    const Real ev = std::log(st.now().box.length().prod() / L_ref.prod());
    const Real bulk = ((-sh.trace() / 3.0) - (-sigma0.trace() / 3.0)) / (-ev);
    if (snapshots) {
      out.snapshot(st.whole());
      st.release_whole();
    }
    const std::int64_t steps_hydro = st.now().step - steps_start;
    sys = std::move(reference);
    if (st.decomposed()) st.recut();
    const Mat3 su = apply(Vec3(0.0, 0.0, -e));
    const Mat3 ds = su - sigma0;
    const Real lateral = 0.5 * (ds(0, 0) + ds(1, 1));
    const Real nu = lateral / (lateral + ds(2, 2));
    const Real M = ds(2, 2) / (-e);  // P-wave (constrained) modulus, compression positive
    const Real G = 0.75 * (M - bulk);
    s["bulk_modulus"] = bulk;  // k/d
    s["poisson_ratio"] = nu;
    s["constrained_modulus"] = M;
    s["shear_modulus"] = G;
    s["young_modulus"] = 9.0 * bulk * G / (3.0 * bulk + G);
    s["poisson_ratio_from_B_and_G"] = (3.0 * bulk - 2.0 * G) / (2.0 * (3.0 * bulk + G));
    s["modulus_strain"] = e;
    s["modulus_units"] = "k/d";
    s["steps"] = steps_hydro + st.now().step;
    stop_reason = "done";
    out.history_row(fmt::format("{},{:.8g},0,0,0,{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},{:.8g},0,0,0,0,0,0,0,0,0,0,0,0",
                                st.now().step, st.now().time, -e, std::exp(-e) - 1.0, su(0, 0) / B, su(1, 1) / B, su(2, 2) / B,
                                su(0, 1) / B, su(0, 2) / B, su(1, 2) / B, -su.trace() / (3 * B)));
  } else {
    const Real PT = tx.pressure * B;
    const Real gain = tx.gain > 0 ? tx.gain : std::min(0.2, 1e-3 * std::max(1.0, tx.strain_rate / 1e-6));
    s["pressure_gain"] = gain;
    if (tx.mode != "hydrostatic" && T.phase == 0) {
      // Preload to P_T by the pressure control, then hold.
      st.set_pressure_control({true, PT, gain});
      const std::int64_t limit = steps_start + std::llround(tx.preload_time / dt);
      Real P = st.pressure();
      while (std::abs(P - PT) > tx.pressure_tolerance * B) {
        if (!step_once()) break;
        P = st.pressure();
        if (st.now().step >= limit)
          throw RunError(fmt::format("the pressure control did not bring the specimen to P_T = {:g} B within {:g} tau "
                                     "(P = {:.4g} B); raise triaxial.gain or triaxial.preload_time",
                                     tx.pressure, tx.preload_time, P / B));
        checkpoint();
      }
      T.phase = 1;
    }
    if (tx.mode != "hydrostatic" && T.phase == 1) {
      const std::int64_t hold = std::llround(tx.relax_time / dt);
      while (T.hold_done < hold && step_once()) {
        ++T.hold_done;
        checkpoint();
      }
    }
    if (T.phase < 2) {
      s["preload_steps"] = st.now().step - steps_start;
      // Loading: strains and time reset.
      L0 = st.now().box.length();
      t0 = st.now().time;
      strain_rate = tx.strain_rate;
      loading = true;
      st.set_strain_rate(triaxial_rates(tx.mode, tx.strain_rate));
      T.peak = 0;
      samples.push_back(stress_row());
      T.phase = 2;
    }
    Real& peak = T.peak;
    while (true) {
      if (!step_once()) break;
      if ((st.now().step - steps_start) % tx.sample_every == 0) {
        samples.push_back(stress_row());
        peak = std::max(peak, samples.back().shear);
        const Real reached = tx.mode == "hydrostatic" ? std::abs(std::log(st.now().box.length().prod() / L0.prod()))
                                                      : strain_rate * (st.now().time - t0);
        if (reached >= tx.max_strain) break;
        if (tx.stop_fraction > 0 && samples.back().shear < tx.stop_fraction * peak && samples.size() > 3) {
          stop_reason = "post_peak";
          break;
        }
        if (sc.snapshot_every > 0 && (st.now().step - steps_start) % sc.snapshot_every < tx.sample_every)
          snapshot(&last_labels);
        checkpoint();
      }
    }
    if (st.decomposed() ? st.any(ck.at_end()) : ck.at_end()) write_checkpoint();
    if (samples.size() < 2 || (st.now().step - steps_start) % tx.sample_every != 0) samples.push_back(stress_row());
    s["steps"] = st.now().step;

    // Analysis of the loading curve.
    std::vector<Real> strain, shear;
    for (const Sample& m : samples) {
      strain.push_back(m.strain);
      shear.push_back(m.shear);
    }
    if (tx.mode == "hydrostatic") {
      // B from the slope of P against -ln(V/V0).
      double sx = 0, sy = 0, sxx = 0, sxy = 0;
      const std::size_t n = samples.size();
      for (std::size_t k = 0; k < n; ++k) {
        const Real x = -samples[k].log_volume;
        const Real y = samples[k].pressure * B;
        sx += x, sy += y, sxx += x * x, sxy += x * y;
      }
      const double den = n * sxx - sx * sx;
      s["bulk_modulus"] = den != 0 ? (n * sxy - sx * sy) / den : 0.0;
      s["modulus_units"] = "k/d";
    } else {
      const YieldPeak yp = find_yield_and_peak(strain, shear);
      s["yield_shear_stress"] = yp.yield_stress;
      s["yield_strain"] = yp.yield_strain;
      s["peak_shear_stress"] = yp.peak_stress;
      s["peak_strain"] = yp.peak_strain;
      s["initial_shear_slope"] = yp.slope;  // d sqrt(J2) / d eps, in B
      const Sample& at_peak = samples[yp.peak_index];
      s["broken_fraction_bg_at_peak"] = at_peak.broken_bg;
      s["broken_fraction_bb_at_peak"] = at_peak.broken_bb;
      s["cracks_at_peak"] = at_peak.cracks;
      s["crack_length_at_peak"] = at_peak.crack_length;
      s["crack_area_at_peak"] = at_peak.crack_area;
      // Lode angle and pressure before failure: over the samples between a quarter of the peak
      // strain and the peak.
      Real lode = 0, pmax = 0;
      std::size_t nl = 0;
      for (std::size_t k = 0; k <= yp.peak_index; ++k) {
        pmax = std::max(pmax, std::abs(samples[k].pressure - tx.pressure));
        if (samples[k].strain < 0.25 * yp.peak_strain) continue;
        lode += samples[k].lode;
        ++nl;
      }
      s["lode_angle_before_failure"] = nl ? lode / nl : 0.0;
      s["lode_angle_expected"] = tx.mode == "TXC" ? -kPi / 6 : kPi / 6;
      s["pressure_deviation_before_peak"] = pmax;  // max |P - P_T| / B
      s["final_shear_stress"] = samples.back().shear;
      s["final_strain"] = samples.back().strain;
    }
  }
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_loop).count();
  out.breaks_rows(st.flush_rows());
  snapshot(&last_labels);
  const BondCounts cf = st.bond_counts();
  s["bonds_broken"] = {{"BB", cf.broken[kBB]}, {"BG", cf.broken[kBG]}, {"GG", cf.broken[kGG]}};
  s["target_pressure"] = tx.pressure;
  s["strain_rate_per_tau"] = tx.strain_rate;
  s["stop_reason"] = stop_reason;
  s["time_tau"] = st.now().time;
  s["neighbor_builds"] = st.now().neighbor_builds();
  s["snapshots"] = out.snapshots();
  if (ck.resuming()) s["resumed_from_step"] = ck.resume_point().header.step;
  add_timing(s, loop_s, s["steps"].get<std::int64_t>() - (resuming ? steps_resumed : 0), T.particles, t_begin);
  out.finish(s, sc);
  if (final_state) *final_state = st.decomposed() ? System(st.whole()) : std::move(sys);
  return s;
}

}  // namespace grainlab
