#pragma once
// One part of a decomposed spring network per rank (docs/mpi.md, "One specimen over several
// ranks"): the rules of parallel/decomposition.hpp, with each part on its own rank and the data
// the parts share moved by a Communicator (MPI in the executable):
//
// - each step, every rank sends the positions and velocities (and spins and orientations) of its
//   particles that another rank holds as ghosts, in the order fixed at the distribution (one
//   message per neighbouring rank);
// - the neighbour-build decision and, under pressure control, the whole system's kinetic sum
//   are gathered from every rank, and at the end of a step one message from every rank carries
//   the virial, the walls' loads and contact sums and the largest displacement; each is combined
//   in rank order, so every rank takes the same decision and drives its box and walls with the
//   same bits;
// - the first distribution cuts the whole system on rank 0 and sends each rank its part as cut
//   (System::save_state and the contact histories to restore), which the rank builds
//   (build_part); each later one (before the step after a particle has moved `margin` since the
//   last) moves the particles between the ranks that hold them (redistribute()), rank 0 only
//   cutting the sub-domains from every particle's position.
//
// With R ranks every rank's part evolves bit for bit as part r of an in-process Decomposition
// into R parts, and so as the single system to round-off (the tests check both). Rank 0 holds
// the whole system at the first distribution and when it gathers it (snapshots, checkpoints,
// the end); otherwise each rank holds its part only (and rank 0 a gid, a position and an owner
// per particle while it cuts).
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "parallel/communicator.hpp"
#include "parallel/decomposition.hpp"

namespace grainlab {

// The margin grainlab run and bench decompose with: a quarter of the mean particle diameter, how
// far a particle may move before the parts are cut again.
Real decomposition_margin(const System& s);

class RankDecomposition {
 public:
  // Collective. `whole`: on rank 0 the started system to decompose (as for Decomposition); the
  // other ranks pass nullptr. `log_breaks`: keep every break for gather_breaks() (a run's driver
  // takes them step by step from last_breaks() instead).
  RankDecomposition(Communicator& comm, const System* whole, Real margin, bool log_breaks = false);

  // Collective: one step of the whole system.
  void advance();
  // This rank's part: its own particles and its ghosts (kGhostParticle).
  const System& part() const { return sys_; }
  std::size_t owned() const { return owned_; }
  std::size_t ghosts() const { return sys_.particles.size() - owned_; }
  std::int64_t distributions() const { return distributions_; }
  // The halo of the last distribution (rank 0; 0 elsewhere).
  Real halo() const { return planner_ ? planner_->halo() : 0.0; }
  // Particles that changed rank at the distributions (counted on rank 0; 0 elsewhere).
  std::int64_t migrations() const { return planner_ ? planner_->migrations() : 0; }
  std::int64_t periodic_migrations() const { return planner_ ? planner_->periodic_migrations() : 0; }

  // The breaks of the last step that this rank records (the lower-id end is its own), with
  // their bonds' indices in part(); valid until the next advance.
  const std::vector<BreakEvent>& last_breaks() const { return last_breaks_; }
  // The same for the interface breaks (entries of part().interfaces).
  const std::vector<InterfaceBreak>& last_interface_breaks() const { return last_interface_breaks_; }
  // The loading every rank applies to its part (call on every rank alike).
  void set_strain_rate(const Vec3& rate) { sys_.box.strain_rate = rate; }
  void set_pressure_control(const PressureControl& pc) { sys_.pressure_control = pc; }
  // Wall k moves at this velocity (and radial velocity) on every rank: a servo's command, which
  // every rank computes alike from wall_loads().
  void set_wall_velocity(std::size_t k, const Vec3& v, Real radial = 0.0) {
    sys_.walls[k].velocity = v;
    sys_.walls[k].radial_velocity = radial;
  }
  // Velocity component `axis` of the particles with these gids that this rank holds is v (a
  // driver's prescribed velocity, as of gripped grains, on every rank alike: a ghost's is its
  // owner's at the next exchange anyway).
  void set_velocity_component(const std::vector<Gid>& gids, int axis, Real v) {
    const auto& ix = sys_.index_of_gid();
    for (Gid g : gids)
      if (g < ix.size() && ix[g] != 0xffffffffu) sys_.particles.v[ix[g]][axis] = v;
  }
  // Each wall's load (force, moment about the origin) of the last force evaluation: every
  // rank's load from its own particles, gathered each step and added in rank order
  // (Decomposition::wall_loads), the same bits on every rank.
  const std::vector<std::pair<Vec3, Vec3>>& wall_loads() const { return wall_loads_; }
  // Each wall's active contacts and their normal forces (wall_contact_sums) of the last force
  // evaluation, every rank's own added in rank order, gathered with the loads: the same bits on
  // every rank (before the first step: the whole system's).
  const std::vector<WallContactSum>& wall_contact_sums() const { return wall_sums_; }
  Communicator& communicator() const { return comm_; }
  // Rank 0's planner (the sub-domains, owners and the bonds broken before the last
  // distribution); null on the other ranks.
  const Decomposition* planner() const { return planner_.get(); }
  // Whether this rank records bond b of part(): its lower-id end is its own.
  bool records(std::size_t b) const { return sys_.records(sys_.bonds.i[b], sys_.bonds.j[b]); }

  // Collective: the whole system as the owners hold it (Decomposition::gather), with the whole
  // virial of the last force evaluation, on rank 0; an empty system elsewhere.
  System gather();
  // Collective: the breaks of every rank since the last call (with log_breaks), once each
  // (recorded by the owner of the lower-id end), (step, lower gid, higher gid) in step then id
  // order, on rank 0.
  std::vector<std::tuple<std::int64_t, Gid, Gid>> gather_breaks();
  // Collective: the same for the interface breaks, sorted (Decomposition::take_interface_breaks).
  std::vector<InterfaceBreakRecord> gather_interface_breaks();
  // Collective: the whole system's stress (Eq. 4's sum over every rank, in rank order).
  Mat3 stress();
  // Collective: a distribution now, as advance() does one once a particle has moved `margin`.
  // Rank 0 gets every particle's position (its gid and x: 32 bytes) and every rank's longest
  // interaction, cuts the sub-domains anew (Decomposition::replan) and sends them to every
  // rank; then each rank sends what it holds straight to the ranks that hold it next (its own
  // particles to their new owners and to the ranks that hold them as ghosts, the bonds,
  // interfaces and contact histories whose lower-id end it owns, to the owners of their ends),
  // and each rank puts its new part together from what it received, in the order the
  // in-process Decomposition cuts it from the gathered whole (so, bit for bit, the same part).
  // The bonds broken and interfaces dead since the last distribution go to rank 0, which keeps
  // them aside. No rank holds more than its parts old and new.
  void redistribute();

 private:
  std::size_t motion_doubles() const;  // per ghost per step: x, v (and w, q when rotating)
  Real allgather_max(Real mine);
  // Collective: every rank's numbers, in rank order, on rank 0 (empty elsewhere).
  std::vector<std::int64_t> gather_int64s(const std::vector<std::int64_t>& mine);
  // Collective: the walls' loads and contact sums of `mine` (this rank's part, or on rank 0 the
  // whole system), every rank's added in rank order (or rank 0's alone), into wall_loads_ and
  // wall_sums_.
  void sum_walls_over_ranks(const System& mine, bool rank0_only);
  // The doubles of `from`'s walls that sum_walls_over_ranks gathers (kPerWall a wall), appended.
  static void append_wall_doubles(const System& from, std::vector<double>& mine);
  // wall_loads_ and wall_sums_ from the first `ranks` ranks' doubles in `all`, each rank's
  // `per_rank` doubles holding its walls' from `offset`.
  void take_wall_sums(const std::vector<double>& all, std::size_t per_rank, std::size_t offset, std::size_t ranks);
  Mat3 sum_over_ranks(const Mat3& mine);
  Mat3 stress_sum_all();
  void send_parts();     // rank 0: each part with its ghost lists; every rank: receive its own
  // Every rank: a distribution by messages between the ranks (see redistribute()).
  void migrate();
  // The part now in sys_ (not built), with its ghost lists in recv_ and send_, made ready to
  // step: built, its own particles counted and their positions kept.
  void start_part();
  // Rank 0: the whole system from every rank's part (their save_state bytes, in rank order);
  // `steppable` as for Decomposition::gather.
  System assemble(std::vector<std::string> parts, bool steppable = true);

  Communicator& comm_;
  Real margin_ = 0;
  System sys_;
  std::size_t owned_ = 0;
  std::vector<std::vector<Gid>> send_, recv_;  // by rank: the gids sent to it, received from it
  std::vector<std::vector<double>> send_buf_, recv_buf_;
  std::vector<std::pair<Gid, Vec3>> x_dist_;  // own particles at the distribution
  std::unique_ptr<Decomposition> planner_;     // rank 0: sub-domains, owners, broken bonds
  Mat3 virial_sum_ = Mat3::Zero();  // every rank's virial of the last force evaluation, in rank order
  std::int64_t distributions_ = 0;
  std::vector<std::tuple<std::int64_t, Gid, Gid>> breaks_;
  std::vector<BreakEvent> last_breaks_;
  std::vector<InterfaceBreakRecord> interface_breaks_;
  std::vector<InterfaceBreak> last_interface_breaks_;
  bool log_breaks_ = false;
  bool redistribute_pending_ = false;  // a particle has moved `margin`: cut again before the next step
  std::vector<std::pair<Vec3, Vec3>> wall_loads_;  // every rank's of the last force evaluation, summed
  std::vector<WallContactSum> wall_sums_;          // and their contacts
};

}  // namespace grainlab
