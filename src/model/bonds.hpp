#pragma once
// Bond store of the spring-network model: the bonds' ends (model/links.hpp) plus each bond's
// class and state. Broken bonds stay in the store (flagged) so that analyses can count and place
// them. The ends are local indices into a system's particles. Unlike the other links, a bond's i
// end is not always the end of the lower global id: it is the end that evaluates the bond (the
// bond kernel takes each particle's bonds as i end in groups of kBondLanes), chosen when the
// network is made (balance_bond_ends) and kept by every copy, decomposition and checkpoint. A
// bond's global ids, lower first, are System::bond_gi and bond_gj. A store of no system (the
// broken bonds a decomposition keeps aside) holds global ids as its ends.
//
// The state is held as three arrays rather than an array of SpringBond::State: r_0, the flags,
// and r_eq only while some bond class is plastic (eps_p < eps_max). An elastic bond's r_eq is its
// r_0 for ever (bond_spring.hpp), so a network of elastic classes stores 9 bytes of state a bond
// instead of 24 (a struct of two doubles and a byte pads to 24).
#include <cstdint>
#include <vector>

#include "core/types.hpp"
#include "model/links.hpp"
#include "physics/bond_spring.hpp"

namespace grainlab {

// Bond classes of the composite model (seed 001, section 2.2): binder-binder, binder-grain,
// grain-grain (same grain).
enum BondClass : std::uint8_t { kBB = 0, kBG = 1, kGG = 2 };

// The bond kernel's lanes: it evaluates a particle's bonds this many at a time.
constexpr unsigned kBondLanes = 8;
inline const char* bond_class_name(std::uint8_t c) { return c == kBB ? "BB" : c == kBG ? "BG" : c == kGG ? "GG" : "?"; }

struct BondStore : LinkEnds {
  std::vector<std::uint8_t> cls;    // bond class (index into the parameter table)
  std::vector<Real> r0;             // initial length
  std::vector<Real> req;            // equilibrium length (>= r_0); empty while every r_eq is its r_0
  std::vector<std::uint8_t> flags;  // BondFlags

  // Appends a bond between a and b (global ids, which order its ends; local indices ia, ib).
  void add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r0);
  // Appends a bond whose i end is ia, whatever the ends' global ids (a copy of a bond keeps the
  // end that evaluates it).
  void add_oriented(std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r0);
  // Bond b evaluated from its other end: the ends swap and the image turns to its opposite. A
  // built system's bond index (System::sort_bonds) holds until its next neighbour build.
  void reverse(std::size_t b);
  std::size_t intact() const;
  bool broken(std::size_t b) const { return flags[b] & kBondBroken; }
  Real req_of(std::size_t b) const { return req.empty() ? r0[b] : req[b]; }
  // Bond b's state as the law's value type, and back (r_eq is stored only when held).
  SpringBond::State state(std::size_t b) const { return {r0[b], req_of(b), flags[b]}; }
  void set_state(std::size_t b, const SpringBond::State& s);
  // Whether r_eq is stored; hold_req() starts storing it (every r_eq = r_0 until then).
  bool holds_req() const { return !req.empty(); }
  void hold_req();
  // Reorders every per-bond array: new bond k is old bond order[k].
  void permute(const std::vector<std::uint32_t>& order);
  // Releases the spare capacity of every array (a store grown bond by bond holds up to twice).
  void shrink_to_fit();
};

// How evenly the particles share the evaluation of their bonds.
struct BondBalance {
  std::size_t particles = 0;      // particles of the store's system
  std::size_t over = 0;           // particles that evaluate more than kBondLanes bonds
  std::size_t groups = 0;         // groups of kBondLanes the bond kernel runs: the sum of ceil(owned / kBondLanes)
  std::size_t reversed = 0;       // bonds whose i end is the higher global id
  Real groups_per_particle() const { return particles ? static_cast<Real>(groups) / particles : 0.0; }
};
BondBalance bond_balance(const BondStore& bonds, const std::vector<Gid>& gid);
// Every bond evaluated by its end of the lower global id (gid: the global id of each local index).
void lower_gid_ends(BondStore& bonds, const std::vector<Gid>& gid);

// Chooses the end that evaluates each bond so that as few particles as possible evaluate more than
// a cap of whole groups of kBondLanes (by default kBondLanes ceil(mean / kBondLanes), the mean being
// the bonds per particle over 2: 8 for a network of up to 16 bonds a particle, the seed's has 15),
// and the bond kernel fills its groups of lanes. Every bond starts at its end of the lower global id. Then each
// particle over the cap, in global id order, hands bonds on until it is at the cap or no particle
// with room can be reached: along the shortest chain p-q-r-...-z of bonds, each evaluated by its
// first particle, to a z under the cap, every bond of the chain reversed (p evaluates one fewer,
// z one more, those between as many as before). The result is a function of the network (the ends'
// global ids, bonds between the same two particles in store order), whatever the particles' local
// order. A search that finds no room marks what it reached, which later searches skip, so the
// searches that find none visit each particle once in all, even where no particle has room. Where the result would
// run more groups than the lower-gid ends (possible in a network denser than 16 bonds a particle,
// as a chain may give a particle its first bond), the lower-gid ends are kept. gid: the global id
// of each local index; cap: 0 for the default. A built system re-sorts its bonds by their new i
// ends at its next neighbour build, so call it before the first (or rebuild after).
BondBalance balance_bond_ends(BondStore& bonds, const std::vector<Gid>& gid, std::uint32_t cap = 0);

}  // namespace grainlab
