#pragma once
// The system a run's driver steps (docs/mpi.md, "One specimen over several ranks"): the single
// System, or, with RunOptions::comm of more than one rank, this rank's part of the specimen
// decomposed over the ranks (parallel/rank_decomposition.hpp).
//
// Every rank runs the driver alike and takes the same decisions: what decides (a stress, a wall
// load, an equilibrium ratio) is combined from every rank in rank order, the same bits on every
// rank. Only rank 0 writes; it gathers the whole system when a snapshot or a checkpoint needs it,
// and the ranks' measurements of a history row (grain positions, sums over their own grains).
//
// Stepper is what every driver shares; LabStepper adds what the rock lab tests of seed 000 and
// the granular runner read (walls, grips, measurement regions, gauges, energies, contact
// statistics, the crack log).
#include <memory>
#include <vector>

#include "core/archive.hpp"
#include "lab/checkpointing.hpp"
#include "lab/labtest.hpp"
#include "lab/outputs.hpp"
#include "parallel/communicator.hpp"
#include "parallel/rank_decomposition.hpp"
#include "physics/system.hpp"

namespace grainlab {

class Stepper {
 public:
  Stepper(System& sys, Communicator* comm) : sys_(sys), comm_(comm && comm->size() > 1 ? comm : nullptr) {}
  bool decomposed() const { return comm_ != nullptr; }
  bool writer() const { return !comm_ || comm_->rank() == 0; }
  Communicator* communicator() const { return comm_; }
  // After the start: the specimen (rank 0's sys) cut into the ranks' parts.
  void decompose();
  // Collective: the parts cut again from the whole system that whole() gathered last (as a run
  // resumed from a checkpoint of it cuts them).
  void recut();
  // Collective: whether `mine` holds on any rank.
  bool any(bool mine);
  // Collective: every rank's numbers (the same count on each) added in rank order.
  std::vector<double> sum(const std::vector<double>& mine);
  // Collective: rank 0's value of `v` (anything with an archive function) on every rank.
  template <class T>
  void share(T& v) {
    if (!comm_) return;
    ByteWriter w;
    if (comm_->rank() == 0) w(v);
    const std::string bytes = comm_->broadcast(w.take());
    ByteReader r(bytes.data(), bytes.size(), "the state rank 0 shares");
    r(v);
  }
  // This rank's system: its step, time, box, walls and settings are the whole system's.
  const System& now() const { return dec_ ? dec_->part() : sys_; }
  void advance() {
    if (dec_) dec_->advance();
    else sys_.advance();
  }
  // Collective: the whole system (on rank 0; an empty one elsewhere), until release_whole().
  const System& whole() {
    if (dec_) sys_ = dec_->gather();
    return sys_;
  }
  void release_whole() {
    if (dec_) sys_ = System{};
  }
  RankDecomposition* decomposition() const { return dec_.get(); }

  // Collective: a checkpoint of the run's loop state now. Under MPI the stop decision is every
  // rank's (any rank's signal); rank 0 writes the whole system gathered, and the parts are cut
  // again from it, as a run resumed from this checkpoint cuts them: so the resumed run goes on
  // bit for bit. Throws Interrupted on every rank after a stop request.
  template <class Loop>
  void write_checkpoint(RunCheckpoints& ck, RunOutputs& out, Loop& loop) {
    if (!comm_) {
      ck.write_loop(sys_, out, loop);
      return;
    }
    const int signal = stop_signal();
    const System& w = whole();
    if (writer()) {
      if (signal) RunCheckpoints::request_stop(signal);  // another rank's signal stops rank 0 too
      ck.write_loop(w, out, loop);                       // throws Interrupted after a stop request
    } else {
      ck.written_elsewhere(now().step);
      if (signal) throw_interrupted(signal);
    }
    recut();
  }
  // Collective: a checkpoint if one is due (on any rank: a signal, or rank 0's schedule).
  template <class Loop>
  void checkpoint(RunCheckpoints& ck, RunOutputs& out, Loop& loop) {
    if (comm_ ? any(ck.due(now())) : ck.due(sys_)) write_checkpoint(ck, out, loop);
  }

 protected:
  int stop_signal();  // collective: the largest stop signal any rank has received
  [[noreturn]] void throw_interrupted(int signal) const;

  System& sys_;
  Communicator* comm_;
  Real margin_ = 0.0;
  std::unique_ptr<RankDecomposition> dec_;
};

class LabStepper : public Stepper {
 public:
  using Stepper::Stepper;
  using Stepper::checkpoint;

 private:
  // Collective: the whole system's System::equilibrium_sums (every rank's share, added in rank
  // order).
  EquilibriumSums equilibrium_sums();
  // Collective: for each group, the sum of value(grain index) over the grains this rank owns,
  // added over the ranks (with `mean`, over the group's size).
  template <class F>
  std::vector<Real> group_sums(const std::vector<const GrainGroup*>& groups, F&& value, bool mean);

 public:
  // Each wall's active contacts and the sum of their normal forces, of the last force evaluation
  // (every rank's own, added in rank order; the same on every rank).
  std::vector<WallContactSum> wall_sums() const;
  // Every rank's wall k moves at velocity v (a plane's translation) or radial velocity (a
  // cylinder's), the other left as it is.
  void set_wall_velocity(std::size_t k, const Vec3& v);
  void set_wall_radial_velocity(std::size_t k, Real radial);
  void stop_walls();

  // Collective: System::equilibrium_ratio and mean_contact_force of the whole system (the ranks'
  // sums over their own particles and the interactions they record, added in rank order).
  Real equilibrium_ratio();
  Real mean_contact_force();
  // Velocity component `axis` of the group's grains is v, on every rank alike.
  void set_group_velocity(const GrainGroup& g, int axis, Real v);
  // Collective: the mean coordinate `axis` of each group's grains, on every rank.
  std::vector<Real> mean_coordinates(const std::vector<const GrainGroup*>& groups, int axis);
  // Collective: the sum of force component `axis` over each group's grains, on every rank.
  std::vector<Real> force_sums(const std::vector<const GrainGroup*>& groups, int axis);
  // Collective: the group's positions in its order, on rank 0 (empty elsewhere).
  std::vector<Vec3> positions(const GrainGroup& g);
  // Collective: grain_group_stress of the group over the whole system, on every rank.
  Mat3 group_stress(const GrainGroup& g, Real porosity);
  // Collective: the porosity of a region (measure_region's), on every rank.
  Real region_porosity(const Region& r) { return measure(r).porosity; }
  // Collective: measure_region of the whole system, on every rank.
  RegionMeasure measure(const Region& r);
  // Collective: the whole system's energies and contact statistics (every rank's share, added in
  // rank order; the largest overlap over the ranks), on every rank.
  Energies energies();
  ContactStats contact_stats();
  // Wall k's load (force) of the last force evaluation, the whole system's.
  Vec3 wall_force(std::size_t k) const { return dec_ ? dec_->wall_loads()[k].first : sys_.walls[k].force; }
  // Collective: the gauge strain (GaugePair::strain), on rank 0 (0 elsewhere).
  Real gauge_strain(const GaugePair& g);

  // The interface breaks of the last step into the crack log: at once in one process; under MPI
  // this rank's (those it records), kept until flush_cracks.
  void take_cracks(CrackLog& log, Real strain);
  // Collective: under MPI, the breaks every rank has taken since the last flush, into rank 0's
  // crack log in (step, lower gid, higher gid, element) order, as one process records them; the
  // counts then on every rank.
  void flush_cracks(CrackLog& log);
  // Whether a run writes snapshots: rank 0's choice, on every rank (the others write nothing, but
  // gather with it). Collective.
  bool snapshots_on(const Scenario& sc, const RunOptions& opt) { return sc.snapshots && any(opt.write_outputs); }
  // Collective: a snapshot of the whole system with the cracks so far (rank 0 writes it), if `on`.
  void snapshot(RunOutputs& out, CrackLog& log, bool on);
  // Collective: a snapshot of the whole system (rank 0 writes it), if `on`.
  void snapshot(RunOutputs& out, bool on);
  // Collective: the cracks flushed (the loop state holds them), then a checkpoint if one is due.
  template <class Loop>
  void checkpoint(RunCheckpoints& ck, RunOutputs& out, Loop& loop, CrackLog& log) {
    flush_cracks(log);
    Stepper::checkpoint(ck, out, loop);
  }
};

}  // namespace grainlab
