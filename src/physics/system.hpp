#pragma once
// The engine: particles, bonds, walls and a box, advanced in time by the distinct-element method.
//
// One step (kick-drift-kick form of the central-difference scheme, see docs/integration.md):
//   1. half kick      v <- v + dt/2 (F + F_d)/m,  w <- w + dt/2 (M + M_d)/I   (forces of last step)
//   2. drift          x <- x + dt v,  q <- exp(w dt) q
//   3. boundaries     box deformed (strain rates, mean-pressure control; positions remapped), walls moved
//   4. neighbours     lists rebuilt if some pair may have closed the skin
//   5. forces         pair law, bonds, walls (velocities of the half step, which is exactly the
//                     relative displacement of the step divided by dt), gravity; local damping
//   6. half kick      with the new forces; v is then synchronous with x again.
// Steps 1 and 2 are one pass over the particles (kick_drift), and so are the gather of step 5,
// its damping and step 6 where nothing else adds to a particle's force after the pair and bond
// gather (no interfaces, no walls); the operations and their order are those of separate passes.
//
// The pair law is chosen once per scenario (a std::variant visited once per step, never per pair).
// Every loop either writes only its own element or reduces in a fixed order, so any number of
// threads gives bitwise identical results.
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "core/types.hpp"
#include "model/bonds.hpp"
#include "model/box.hpp"
#include "model/particles.hpp"
#include "model/walls.hpp"
#include "neighbor/cell_grid.hpp"
#include "neighbor/pair_list.hpp"
#include "physics/bond_spring.hpp"
#include "physics/contact_linear.hpp"
#include "physics/interfaces.hpp"
#include "physics/pair_law.hpp"
#include "physics/pair_spring.hpp"

namespace grainlab {

class ByteWriter;
class ByteReader;

struct IntegrationSettings {
  Real dt = 0.0;             // time step (s)
  Real local_damping = 0.0;  // alpha, fistPkg cm_localDampFac, [0, 0.7]
  Vec3 gravity = Vec3::Zero();  // (m/s^2)
};

struct NeighborSettings {
  Real skin = 0.0;     // Verlet skin (m)
  int sort_every = 20; // re-sort particles in Morton order every this many list builds (0 = never)
};

// Mean-pressure control of a periodic box (seed 001, Eq. 4 and 5): every step each box length
// becomes L (D + dt eps_dot) with D = (1 + c_g [P - P_T] dt)^(1/3), P = -tr(sigma)/3.
struct PressureControl {
  bool enabled = false;
  Real target = 0.0;  // P_T (Pa, or k/d in reduced units)
  Real gain = 0.0;    // c_g (1/(Pa s))
};

// Per-pair state of an interaction law: its history and the results of the current step.
template <class Law>
struct PairArrays {
  std::vector<typename Law::History> history;
  std::vector<Vec3> f;   // force on i (N); the force on j is -f
  std::vector<Vec3> ti;  // moment on i (N m); empty for laws without moments
  std::vector<Vec3> tj;  // moment on j (N m)
  std::vector<Real> fn;  // normal force (N)
  std::vector<std::uint8_t> active;  // 0 apart, 1 interacting, 2 interacting and sliding

  void resize(std::size_t n) {
    history.assign(n, typename Law::History{});
    f.assign(n, Vec3::Zero());
    if constexpr (Law::kMoments) {
      ti.assign(n, Vec3::Zero());
      tj.assign(n, Vec3::Zero());
    }
    fn.assign(n, 0.0);
    active.assign(n, 0);
  }
};

// A pair law with its parameters per type pair and its per-pair state.
template <class Law>
struct PairInteraction {
  using LawType = Law;
  ParamTable<typename Law::Params> params;
  PairArrays<Law> state;
};
using PairModel = std::variant<PairInteraction<LinearContact>, PairInteraction<SpringPair>>;

// Candidate particle-wall contacts of one wall and their state (walls use the linear law).
struct WallContacts {
  std::vector<std::uint32_t> idx;  // particle index
  std::vector<LinearContact::History> history;
  std::vector<Vec3> f;   // force on the particle (N)
  std::vector<Vec3> t;   // moment on the particle (N m)
  std::vector<Vec3> c;   // contact point (m)
  std::vector<Real> fn;  // normal spring force (N)
  std::vector<std::uint8_t> active;  // 0 apart, 1 in contact, 2 in contact and sliding
};

struct BreakEvent {
  std::uint32_t bond;  // index in the bond store (the store is re-sorted with the particles; the
                       // events not yet cleared are renumbered with it)
  std::int64_t step;
  Real time;           // (s)
};

// One active particle-particle interaction, for output.
struct PairRecord {
  std::uint32_t i, j, pair;
  Vec3 force;  // on j (N)
  Real fn;     // normal force (N)
  bool sliding;
};

struct Energies {
  Real kinetic = 0.0;      // translational, sum 1/2 m v^2 (J)
  Real rotational = 0.0;   // sum 1/2 I w^2 (J)
  Real strain = 0.0;       // stored in contacts and bonds (J)
  Real gravitational = 0.0;  // -sum m g . x (J)
  Real total() const { return kinetic + rotational + strain + gravitational; }
};

struct ContactStats {
  std::size_t particle_contacts = 0;  // active particle-particle interactions (pair law)
  std::size_t wall_contacts = 0;      // active grain-wall contacts
  std::size_t sliding = 0;            // contacts at the Coulomb limit
  Real max_overlap_ratio = 0.0;       // max overlap / min radius of the pair
  Real mean_overlap_ratio = 0.0;
  Real mean_normal_force = 0.0;       // over active contacts (N)
  Real overlap_ratio_sum = 0.0;       // the sums of the means (over particle contacts; over all)
  Real normal_force_sum = 0.0;
};

// The sums of System::equilibrium_ratio.
struct EquilibriumSums {
  Real unbalanced = 0.0;   // sum of |f| over free particles (N)
  Real free = 0.0;         // free particles
  Real contact = 0.0;      // sum of |f| over contacts, intact bonds, live interfaces, wall contacts (N)
  Real contacts = 0.0;     // their number
  Real mean_unbalanced() const { return free > 0 ? unbalanced / free : 0.0; }
  Real mean_contact() const { return contacts > 0 ? contact / contacts : 0.0; }
  Real ratio() const;
};

class System {
 public:
  int dim = 3;
  ParticleStore particles;
  Box box;
  std::vector<Wall> walls;
  PairModel pair_model = PairInteraction<LinearContact>{};
  BondStore bonds;
  InterfaceModel interfaces;  // bonded interfaces of a rock material (std::monostate: none)
  ParamTable<SpringBond::Params> bond_params;  // indexed by (bond class, bond class) diagonal
  Real plastic_stretch = 0.05;  // eps_pd: r/r0 - 1 that marks a bond as plastically stretched
  bool rotation = true;         // false: point particles, no angular degrees of freedom
  bool track_stress = false;    // accumulate the virial every step (stress(), pressure control)
  // Evaluate elastic spring bonds 8 at a time where the CPU has AVX-512 (the same operations in
  // the same order as one at a time: identical results; false forces the scalar kernel).
  bool vector_bonds = true;
  // The same for the linear contact law, 8 pairs at a time (linear_pairs.hpp).
  bool vector_pairs = true;
  // The same for the first half kick and the drift, 8 particles at a time (kick_drift.hpp).
  bool vector_kicks = true;
  // The same for the flat joints' geometry and frames, 8 interfaces at a time with their elements
  // (FlatJoint::step_lanes; false: each interface's geometry and frame alone, its elements still
  // 8 interfaces at a time).
  bool interface_lanes = true;
  // Whether the pair kernel takes the linear law 8 pairs at a time: the law is linear with one
  // parameter set for every type pair, vector_pairs is on, and the CPU has AVX-512.
  bool pairs_in_lanes() const;
  PressureControl pressure_control;
  IntegrationSettings integration;
  NeighborSettings neighbor;

  std::int64_t step = 0;
  Real time = 0.0;  // (s)

  // The linear law for every pair (one particle type).
  // Replacing the parameters of an existing linear law keeps its contacts' history.
  void set_linear(const LinearContact::Params& p) {
    if (auto* pi = std::get_if<PairInteraction<LinearContact>>(&pair_model)) pi->params = ParamTable(p);
    else pair_model = PairInteraction<LinearContact>{ParamTable(p), {}};
  }

  // Builds neighbour lists for the current configuration (needed before critical_time_step()).
  void build_neighbors();
  // Computes the forces of the initial state (no history increment); call once before stepping,
  // after the time step is set.
  void start();
  // Advances one step. Throws RunError on a fault (NaN, a particle moving more than half its
  // radius in a step, a particle leaving the domain).
  void advance();
  // The step in two halves, for a decomposed run (parallel/decomposition.hpp): the kick,
  // drift, box and walls; then the caller sets its ghost particles; then the neighbour build if
  // `rebuild` (a decision taken for every part at once), the forces and the second kick.
  // advance() is the two with the system's own rebuild decision.
  void advance_begin();
  void advance_end(bool rebuild);
  // advance_begin() in its two halves, for a decomposed run under pressure control: the kick and
  // drift; then the box (Eq. 5) and the walls, the box driven by `control_pressure` (the
  // pressure of the whole system, which a part cannot compute alone; unused without pressure
  // control). advance_begin() is the two with pressure().
  void advance_drift();
  void advance_box(Real control_pressure);
  // Whether a particle has moved half the skin since the last build (or the box changed enough).
  bool needs_rebuild() const;
  // Starts the count of break records afresh (after the bond set is replaced wholesale).
  void reset_break_accounting() {
    break_records_ = 0;
    recorded_base_ = -1;
  }

  // Critical time step estimate: min over particles of sqrt(m / k_t) and sqrt(I / k_r), where
  // k_t sums kn and k_r sums ks r^2 over the particle's candidate contacts and bonds (never less
  // than one contact with an equal partner). See docs/integration.md.
  Real critical_time_step() const;
  // safety x critical_time_step(), refused (InputError) when the estimate is not a usable time
  // step (not finite, or zero: masses or stiffnesses that underflow or overflow, such as grains
  // of 1e-300 m, or no stiffness at all).
  Real safe_time_step(Real safety) const;

  // Of a decomposed part (particles flagged kGhostParticle), energies, contact_stats and
  // equilibrium_sums are its share of the whole system's: its own particles, the interactions
  // whose lower-id end it owns and its own particles' wall contacts, so that the parts' sums add
  // up to the whole's (docs/mpi.md).
  Energies energies() const;
  ContactStats contact_stats() const;
  // Number of active contacts (particle-particle and particle-wall) of each particle.
  std::vector<std::uint32_t> contacts_per_particle() const;
  // PFC's mechanical ratio: mean unbalanced force over free particles divided by the mean
  // interaction force over active contacts and intact bonds (0 when nothing moves or touches).
  Real equilibrium_ratio() const { return equilibrium_sums().ratio(); }
  // Its two parts: the mean unbalanced force of the free particles, and the mean force of the
  // contacts, bonds, interfaces and wall contacts (N; 2D: per unit thickness).
  Real mean_unbalanced_force() const { return equilibrium_sums().mean_unbalanced(); }
  Real mean_contact_force() const { return equilibrium_sums().mean_contact(); }
  EquilibriumSums equilibrium_sums() const;
  Vec3 linear_momentum() const;
  Vec3 angular_momentum() const;  // about the origin, orbital + spin

  // Cauchy stress of the box (tension positive): -(sum m v v + sum r_ij f_ij) / V, with the
  // virial of the last force evaluation (requires track_stress).
  Mat3 stress() const { return stress_of(stress_sum()); }
  Real pressure() const { return -stress().trace() / 3.0; }
  // The sum sum m v v + sum r_ij f_ij behind stress(), over this system's own particles and
  // interactions: a ghost (kGhostParticle) adds no kinetic term, and an interaction counts by
  // the share of its ends that are not ghosts. The parts of a decomposed system add theirs, in
  // part order, into the whole system's sum.
  Mat3 stress_sum() const { return kinetic_sum() + virial_; }
  // Its two terms: sum m v v over the particles now, and the virial of the last force
  // evaluation. (A part cut from a whole system holds the whole's virial until its first force
  // evaluation: a decomposition keeps the whole's sum for that step.)
  Mat3 kinetic_sum() const;
  const Mat3& virial() const { return virial_; }
  // Replaces the virial of the last force evaluation: a system gathered from the parts of a
  // decomposition takes the parts' sum (parallel/rank_decomposition.hpp), so that it holds its
  // own stress when it is checkpointed or cut again.
  void adopt_virial(const Mat3& v) { virial_ = v; }
  Mat3 stress_of(const Mat3& sum) const;
  Real pressure_of(const Mat3& sum) const { return -stress_of(sum).trace() / 3.0; }
  // Whether the system holds ghost particles (found at each neighbour build).
  bool has_ghosts() const { return has_ghosts_; }
  // Whether this system records the interaction of particles i and j: it owns the lower-id end
  // (always, without ghosts).
  bool records(std::uint32_t i, std::uint32_t j) const {
    return !has_ghosts_ || !(particles.fix[particles.gid[i] < particles.gid[j] ? i : j] & kGhostParticle);
  }
  bool owns(std::uint32_t i) const { return !has_ghosts_ || !(particles.fix[i] & kGhostParticle); }

  // Bonds that broke since the last clear, in the order they broke (bond index order within a step).
  const std::vector<BreakEvent>& breaks() const { return breaks_; }
  void clear_breaks() {
    breaks_.clear();
    interface_breaks_.clear();
  }
  // Interface bonds that broke since the last clear.
  const std::vector<InterfaceBreak>& interface_breaks() const { return interface_breaks_; }
  // Image shift of interface k's j end, for the current box.
  Vec3 interface_shift(std::size_t k) const;
  // Contact history of the linear pair law to restore at the next neighbour build (a loaded
  // specimen): (gid a, gid b, elastic shear force on b).
  struct SavedContact {
    Gid a, b;
    Vec3 shear;
  };
  std::vector<SavedContact> saved_contacts;
  std::vector<SavedContact> linear_contacts() const;
  // The same for the wall contacts: (wall index, particle gid, elastic shear force on the
  // particle), restored at the next neighbour build and then cleared. A decomposition carries
  // its parts' contact histories this way (parallel/decomposition.hpp); not checkpointed, since
  // every build consumes them.
  struct SavedWallContact {
    std::uint32_t wall;
    Gid gid;
    Vec3 shear;
  };
  std::vector<SavedWallContact> saved_wall_contacts;
  std::vector<SavedWallContact> wall_contact_history() const;
  // Forgets every list derived from the particles' order (the Verlet list and the pair law's
  // per-pair state, the wall contacts, the bond index, the local damping of the last force
  // evaluation), for a system whose particles are replaced wholesale: the next neighbour build
  // starts afresh, with the histories of saved_contacts and saved_wall_contacts.
  void forget_lists();
  // Local damping of the last force evaluation (empty without damping; the moments also for
  // point particles), and its replacement, in the particles' current order (a decomposition's
  // part or gathered system takes its particles' damping from where they were).
  const std::vector<Vec3>& damping_force() const { return f_damp_; }
  const std::vector<Vec3>& damping_moment() const { return t_damp_; }
  void adopt_damping(std::vector<Vec3> f, std::vector<Vec3> t);
  // Whether the system has an interface store.
  bool has_interfaces() const { return interfaces.index() != 0; }
  std::size_t interface_count() const;

  // Bytes the engine holds for this system (capacities of every particle, bond, interface, pair,
  // wall-contact and neighbour array): what a benchmark divides by N.
  std::size_t memory_bytes() const;

  // The complete state (every array a step reads, the Verlet list and the positions of its last
  // build included), for checkpoints: a system restored by load_state takes the same next steps,
  // bit for bit, as the one saved. load_state throws ArchiveError on a truncated or inconsistent
  // archive and leaves the system unchanged then. See docs/checkpoints.md.
  void save_state(ByteWriter& w) const;
  void load_state(ByteReader& r);

  std::int64_t neighbor_builds() const { return builds_; }
  const PairList& pair_list() const { return list_; }
  // Per-pair state of the linear law (valid when pair_model holds it).
  const PairArrays<LinearContact>& pair_state() const { return std::get<PairInteraction<LinearContact>>(pair_model).state; }
  // Every active particle-particle interaction, whatever the law.
  std::vector<PairRecord> active_pairs() const;
  const std::vector<WallContacts>& wall_contacts() const { return wall_contacts_; }
  // Image shift of pair p's partner, and of bond b's j end, for the current box.
  Vec3 pair_shift(std::size_t p) const;
  Vec3 bond_shift(std::size_t b) const;
  // Global ids of bond b's ends, the lower first (its i end, which evaluates it, may be either).
  Gid bond_gi(std::size_t b) const { return std::min(particles.gid[bonds.i[b]], particles.gid[bonds.j[b]]); }
  Gid bond_gj(std::size_t b) const { return std::max(particles.gid[bonds.i[b]], particles.gid[bonds.j[b]]); }
  // Bond b's ends as the outputs name them, the end of the lower gid first, and the image shift of
  // the second relative to the first: the same geometry whichever end evaluates the bond.
  struct BondEnds {
    std::uint32_t lo, hi;
    Vec3 shift;
  };
  BondEnds bond_ends(std::size_t b) const {
    const std::uint32_t i = bonds.i[b], j = bonds.j[b];
    const Vec3 s = bond_shift(b);
    return particles.gid[i] <= particles.gid[j] ? BondEnds{i, j, s} : BondEnds{j, i, Vec3(-s)};
  }
  // Blocks of the bond kernel (0 without bonds): their size is a function of the particle count,
  // 1024 particles doubled up to 8192 while there are at least 16 blocks.
  std::size_t bond_virial_blocks() const;
  // Force of bond b along i -> j (positive repulsive, drag included) at the current positions
  // and velocities; 0 for a broken bond.
  Real bond_force(std::size_t b) const;
  Real max_radius() const;
  // Indices of particles by global id (valid after a neighbour build).
  const std::vector<std::uint32_t>& index_of_gid() const { return index_of_gid_; }

 private:
  template <class Ar>
  void archive_fields(Ar& ar);
  void rebuild();
  template <class Law>
  void rebuild_with(PairInteraction<Law>& pi);
  struct KickPass;
  // The forces of the current state; with `kick`, also the step's second half kick.
  void compute_forces(Real dt_increment, bool kick);
  template <class Law>
  void pair_kernel(PairInteraction<Law>& pi, Real dt_increment);
  void bond_kernel();
  template <class Law>
  void interface_kernel(InterfaceSet<Law>& set);
  void link_images(LinkEnds& links);
  PairEntry linked_entry(const LinkEnds& L, std::size_t k) const;
  PairExclusions linked_pairs() const;
  void release_pairs();
  void sort_bonds();
  // Whether the bond index (own ranges, the slots between kernel blocks) is absent or laid out for
  // this particle count's kernel blocks (a checkpoint of a build with other blocks is not).
  bool bond_index_fits() const;
  void wall_kernel(Real dt_increment);
  // Sums each particle's force and moment; with `kick`, damps and kicks it (compute_forces).
  void gather(const KickPass* kick);
  KickPass kick_pass();
  void kick_drift();
  void deform_box(Real control_pressure);
  void check_escape() const;
  // Every recorded break marks its bond or element; a bond broken twice (its broken state lost
  // and recorded again) breaks the count: RunError. Checked at each neighbour build.
  void check_break_records();
  std::int64_t recorded_marks() const;

  PairList list_;
  CellGrid grid_;
  std::vector<PairEntry> released_;  // pairs of links broken in this force evaluation (release_pairs)
  std::vector<std::uint32_t> bond_own_start_;  // bonds with i end k: [own_start[k], own_start[k+1])
  std::vector<std::uint32_t> cross_start_;   // per bond-kernel block: first slot of its bonds to other blocks
  std::vector<std::uint32_t> cross_rstart_;  // per particle: its slots as a j end, cross_rslot_[rstart[k] .. rstart[k+1])
  std::vector<std::uint32_t> cross_rslot_;
  std::vector<Vec3> cross_f_;                // per slot: the force on j of the last evaluation (N)
  std::vector<WallContacts> wall_contacts_;
  std::vector<std::uint32_t> index_of_gid_;
  bool has_ghosts_ = false;  // derived from particles.fix at each build (and at a load)
  // The positions at the last build, carried since by the box's deformation (deform_box) where
  // build_follows_box_: x - x_build_ is then a particle's motion relative to the homogeneous
  // deformation, which does not grow with the box's size (needs_rebuild).
  std::vector<Vec3> x_build_;
  bool build_follows_box_ = false;  // no walls at the last build (a wall does not deform with the box)
  Real build_reach_ = 0.0;          // 2 r_max at the last build: the largest contact distance
  std::vector<Vec3> f_damp_;  // local-damping force of the last force evaluation (N); empty without damping
  std::vector<Vec3> t_damp_;  // and moment (N m); empty also for point particles
  Vec3 box_length_build_ = Vec3::Zero();
  std::vector<Vec3> wall_point_build_;
  std::vector<Real> wall_radius_build_;
  std::vector<Mat3> virial_blocks_;       // per block of particles (pairs) and of bonds
  Mat3 virial_ = Mat3::Zero();             // sum r_ij (x) f_j of the last force evaluation
  std::vector<std::uint32_t> bond_breaks_in_block_;
  std::vector<BreakEvent> breaks_;
  std::vector<InterfaceBreak> interface_breaks_;
  std::vector<std::uint32_t> interface_events_in_block_;
  Real dt_increment_ = 0.0;  // time increment of the current force evaluation (0 at start)
  Real max_disp2_ = 0.0;  // largest squared displacement from x_build_ since the last build
  std::int64_t builds_ = 0;
  std::int64_t break_records_ = 0;   // breaks recorded since the first check
  std::int64_t recorded_base_ = -1;  // bonds and elements marked recorded at the first check
  bool started_ = false;
};

}  // namespace grainlab
