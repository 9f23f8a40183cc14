#pragma once
// A bonded system split into sub-domains by recursive coordinate bisection (RCB), each
// part a System of the particles it owns and the ghosts within `halo` of its sub-domain,
// stepped in lockstep in one process
// (docs/mpi.md, "One specimen over several ranks"). It is the decomposition's rules, checked
// without a network: what a rank holds, who owns each particle, bond and break, how ghosts
// follow their owners, when parts are rebuilt; an MPI transport moves the same data between
// processes instead of between these parts.
//
// Rules: a particle belongs to the part whose sub-domain (a box in fractional coordinates, so it
// deforms with the box) holds its wrapped position (clamped into the box on a bounded axis); the sub-domains are cut again at
// every distribution, at the particles' medians, so the parts stay balanced; a part holds
// every bond with one of its particles as an end (both ends are there: the halo covers the
// longest bond); ghosts take their owners' positions and velocities (and spins and orientations)
// after each drift; every part
// builds its neighbour lists at the same steps (the largest displacement over all parts decides)
// so that all wrap coordinates and choose bond images from the same bits. A cut bond is then
// held by two parts whose copies evaluate the same expression on the same bits, so they agree
// bit for bit; its break is recorded by the owner of its lower-id end only. Forces on a part's
// own particles are complete (no force is sent back); sums run in the part's order, so the
// trajectory equals one process's to round-off (bitwise with one part).
//
// Pressure control (Eq. 4-5) drives every part's box with the whole system's pressure: the
// parts' sums (System::stress_sum, in which an interaction with a ghost end counts half and one
// between ghosts not at all) added in part order.
//
// Contacts with history (the linear law's shear force, between particles and with walls) follow
// the same ownership: a part holds every contact of its own particles and evaluates it from the
// same bits as the part of the other end; at a distribution each contact's history goes with it
// (from the owner of its lower-id end; a wall contact's from its particle's owner), as does the
// local damping of the last force evaluation. Every part holds every wall and moves it alike; a
// wall's load is the sum of the parts' loads from their own particles, in part order
// (wall_loads), which a servo reads.
//
// Limits of this version: the parts are remade through the whole system when a particle has
// moved `margin` since the last distribution (a particle changing part, a ghost set going
// stale). Bonded interfaces (contact, parallel and soft bonds, flat joints) follow the rules of
// bonds, a dead interface being kept aside as a broken bond is. The same rules run
// over MPI ranks in parallel/rank_decomposition.hpp, which uses this class on rank 0 to cut the
// parts at the start, and later to place the sub-domains (replan) while the ranks move the
// particles among themselves.
#include <algorithm>
#include <cstdint>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "physics/system.hpp"

namespace grainlab {

// A break of a bonded interface (a flat joint's element, or the whole bond of another law), as
// one process and a decomposition both record it: by step, the interface's ends (lower gid
// first), the element (-1 but for flat joints) and the mode (kInterfaceBrokeTension or Shear).
struct InterfaceBreakRecord {
  std::int64_t step = 0;
  Gid gi = 0, gj = 0;
  int element = -1;
  int mode = 0;
  auto key() const { return std::tie(step, gi, gj, element, mode); }
  bool operator<(const InterfaceBreakRecord& o) const { return key() < o.key(); }
  bool operator==(const InterfaceBreakRecord& o) const { return key() == o.key(); }
};

// An interface store of the same law and parameters as m, with no interfaces.
inline InterfaceModel empty_like(const InterfaceModel& m) {
  return std::visit(
      [](const auto& set) -> InterfaceModel {
        using Set = std::decay_t<decltype(set)>;
        if constexpr (std::is_same_v<Set, std::monostate>) {
          return std::monostate{};
        } else {
          Set out;
          out.params = set.params;
          return out;
        }
      },
      m);
}

// Appends interface k of `from` (its state, force and moments) to `to`, of the same law, with
// local ends ia, ib.
template <class Set>
void copy_interface(const Set& from, std::size_t k, std::uint32_t ia, std::uint32_t ib, Set& to) {
  to.links.add_link(from.links.gi[k], from.links.gj[k], ia, ib);  // gi < gj: the ends stay
  to.state.push_back(from.state[k]);
  to.f.push_back(from.f[k]);
  to.ti.push_back(from.ti[k]);
  to.tj.push_back(from.tj[k]);
  to.fn.push_back(from.fn[k]);
}

// A sub-domain: the fractional box [lo, hi) of the periodic box.
struct FracBox {
  Vec3 lo = Vec3::Zero(), hi = Vec3::Ones();
};

// A particle's fractional position in the box: in [0, 1) on every axis, wrapped on a periodic
// axis, clamped on a bounded one (where the particles stay inside the box). A distribution
// places particles by it.
Vec3 fractional_position(const System& s, const Vec3& x);

// The sub-domains of a distribution and its halo: who owns a particle and which parts hold it.
struct Cut {
  std::vector<FracBox> boxes;
  Real halo = 0;
  // The part whose sub-domain holds fractional position f (the last one at a cut's round-off).
  int owner(const Vec3& f, int dim) const;
  // Whether part r holds a particle at f owned by part `owner`: its own, or a ghost within the
  // halo of its sub-domain.
  bool holds(int r, int owner, const Vec3& f, const Box& box, int dim) const;
};

// Recursive coordinate bisection of fractional positions (each in [0, 1)^3) into `parts` boxes
// covering [0, 1)^3: the box is cut across its longest side (in lengths L) at the position that
// leaves parts_left / parts of its points on the left, recursively. dim 2 cuts x and y only.
std::vector<FracBox> rcb_partition(const std::vector<Vec3>& frac, int parts, const Vec3& L, int dim);

// A part as distribute() cuts it, made ready to step: its neighbour build (which restores the
// contact histories it holds in saved_contacts and saved_wall_contacts), its local damping
// following its particles into their built order. The same bits wherever it runs.
void build_part(System& part);

// The system a distribution's parts start from, as Decomposition cuts them from a gathered
// whole: `part`'s settings, box, walls and counters without its particles, links, contact
// histories or lists, with the whole system's virial and walls' loads (each part's copy holds
// them until it steps).
System part_shell(const System& part, const Mat3& virial, const std::vector<std::pair<Vec3, Vec3>>& wall_loads);

// How far a system's interactions reach: its longest intact bond or live interface (by the
// minimum image) and its largest radius; and the halo of a distribution from it, the longest
// interaction (a pair at contact plus the skin, at least) plus twice the margin, since both ends
// may move by the margin before the next distribution.
struct Reach {
  Real range = 0, r_max = 0;
};
Reach reach_of(const System& s);
inline Real halo_from(const Reach& r, Real skin, Real margin) { return std::max(r.range, 2.0 * r.r_max + skin) + 2.0 * margin; }

// The whole system's stress sum from the parts' (System::stress_sum), added in part order.
Mat3 sum_in_part_order(const std::vector<Mat3>& partial);
// The walls' loads (force, moment) of the whole system from the parts' (each part's from its
// own particles), added in part order.
std::vector<std::pair<Vec3, Vec3>> sum_wall_loads(const std::vector<std::vector<std::pair<Vec3, Vec3>>>& partial);
// A wall's active contacts with particles of one system (a part: its own particles only) and
// the sum of their normal forces: what a servo reads (the count sets its gain) and a lab test's
// wall stress divides by an area (a cylinder wall's net force does not give it).
struct WallContactSum {
  Real normal_force = 0.0;  // (N)
  std::int64_t contacts = 0;
};
std::vector<WallContactSum> wall_contact_sums(const System& s);
// How far position x has moved from x_dist, by the minimum image on the periodic axes.
Real displacement_since(const System& s, const Vec3& x, const Vec3& x_dist);

class Decomposition {
 public:
  // `whole` must be started (forces computed); it may hold bonds, bonded interfaces, walls and
  // contacts with history, and its box may be periodic or bounded on any axes.
  // `margin`: how far a particle may move before the parts are remade; the halo of each
  // distribution is the longest interaction then (an intact bond's length, a pair at contact plus
  // the skin) plus twice the margin. `build_parts`: as for redistribute().
  Decomposition(const System& whole, int parts, Real margin, bool build_parts = true);

  void advance();
  int parts() const { return static_cast<int>(parts_.size()); }
  const System& part(int r) const { return parts_[static_cast<std::size_t>(r)].sys; }
  // Particles a part owns (the rest of its particles are ghosts).
  std::size_t owned(int r) const;
  const FracBox& domain(int r) const { return parts_[static_cast<std::size_t>(r)].box; }
  Real halo() const { return halo_; }
  std::int64_t distributions() const { return distributions_; }
  // Particles that changed part at a distribution, and of those the ones that also crossed a
  // periodic boundary since the previous one.
  std::int64_t migrations() const { return migrations_; }
  std::int64_t periodic_migrations() const { return periodic_migrations_; }

  // The system as the owners hold it: particles by gid, bonds with the lower-id end's owner's
  // state, time and step. `steppable`: with its lists built, as a system to step, checkpoint or
  // write; without (a whole to cut again, which needs none), its contact histories stay in
  // saved_contacts and saved_wall_contacts and its particles in gid order, and a distribution
  // saves the whole system's neighbour build (3.1 of 16 s at 10^6 particles).
  System gather(bool steppable = true) const;
  // The whole system's stress sum (System::stress_sum): the parts' kinetic sums now and their
  // virials of the last force evaluation, each added in part order; and its stress.
  Mat3 stress_sum() const;
  Mat3 stress() const { return parts_[0].sys.stress_of(stress_sum()); }
  // Each wall's load (force, moment about the origin) of the last force evaluation: the parts'
  // loads from their own particles, added in part order (sum_wall_loads); the whole system's
  // before the first step.
  const std::vector<std::pair<Vec3, Vec3>>& wall_loads() const { return wall_loads_; }
  // Every part's wall k moves at this velocity (and radial velocity): a servo's command.
  void set_wall_velocity(std::size_t k, const Vec3& v, Real radial = 0.0) {
    for (Part& p : parts_) {
      p.sys.walls[k].velocity = v;
      p.sys.walls[k].radial_velocity = radial;
    }
  }
  // Breaks since the last call, once each: (step, lower gid, higher gid), in step then id order.
  std::vector<std::tuple<std::int64_t, Gid, Gid>> take_breaks();
  // The interface breaks since the last call, once each (by the owner of the lower-id end), in
  // record order.
  std::vector<InterfaceBreakRecord> take_interface_breaks();

  // For a transport that steps the parts elsewhere (parallel/rank_decomposition.hpp): the
  // ghosts of part r in their order in it, the owner of a particle, part r handed out (its
  // system left empty) and handed back, and the parts cut again from `whole`.
  const std::vector<Gid>& ghosts(int r) const { return parts_[static_cast<std::size_t>(r)].ghosts; }
  int owner(Gid g) const { return owner_[g]; }
  System release_part(int r) { return std::exchange(parts_[static_cast<std::size_t>(r)].sys, System{}); }
  void restore_part(int r, System s) { parts_[static_cast<std::size_t>(r)].sys = std::move(s); }
  // `build_parts` false: the parts are left for the ranks that step them to build
  // (build_part), each on its own rank at once instead of all here in turn.
  void redistribute(const System& whole, bool build_parts = true) { distribute(whole, build_parts); }
  // For a transport whose parts move their particles among themselves instead (each rank sends
  // what it holds straight to the ranks that hold it next): the sub-domains and owners of a
  // distribution from every particle's position (gid and x, in gid order, as the whole a
  // distribution cuts holds them) and the halo, with the counts of particles that changed part;
  // then the bonds broken and the interfaces dead since the last distribution (ends by gid, in
  // part order), put aside before those already there, as a distribution of the whole would.
  // After replan, owned(r) counts part r's particles and ghosts(r) is empty (the transport's).
  void replan(const System& shape, const std::vector<Gid>& gid, const std::vector<Vec3>& x, Real halo);
  void put_aside(const BondStore& broken, const std::vector<std::pair<Vec3, Vec3>>& broken_x0, const InterfaceModel& dead);
  Cut cut() const;
  // The bonds broken before the last distribution, which no part holds (their ends i, j are
  // global ids, as they belong to no system, i the end that evaluated it), and the initial
  // positions (ParticleStore::x0) of their two ends, the lower gid's first.
  const BondStore& broken_aside() const { return broken_; }
  const std::vector<std::pair<Vec3, Vec3>>& broken_aside_x0() const { return broken_x0_; }

 private:
  struct Part {
    System sys;
    FracBox box;                         // the sub-domain
    std::size_t owned = 0;               // its own particles (the rest are ghosts)
    std::vector<Gid> ghosts;             // gids of the ghosts
  };
  // The sub-domains and owners from positions (gid and x, as a whole holds them), and the
  // migration counts; returns the fractional positions.
  std::vector<Vec3> place(const System& shape, const std::vector<Gid>& gid, const std::vector<Vec3>& x);
  Real halo_of(const System& whole) const;
  void distribute(const System& whole, bool build_parts = true);
  Real max_displacement() const;

  std::vector<Part> parts_;
  BondStore broken_;                  // bonds broken before the last distribution (ends by gid)
  InterfaceModel dead_;               // interfaces dead before the last distribution
  std::vector<std::pair<Vec3, Vec3>> broken_x0_;  // their ends' initial positions
  std::vector<int> owner_;            // by gid
  std::vector<Vec3> x_dist_;          // by gid: position at the last distribution
  Box box_dist_;                      // the box then
  Real margin_ = 0, halo_ = 0;
  Mat3 virial_sum_ = Mat3::Zero();    // the parts' virials of the last force evaluation
  std::vector<std::pair<Vec3, Vec3>> wall_loads_;  // and their walls' loads, summed
  std::int64_t distributions_ = 0, migrations_ = 0, periodic_migrations_ = 0;
  std::vector<std::tuple<std::int64_t, Gid, Gid>> breaks_;
  std::vector<InterfaceBreakRecord> interface_breaks_;
};

}  // namespace grainlab
