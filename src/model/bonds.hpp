#pragma once
// Bond store of the spring-network model: the bonds' ends (model/links.hpp) plus each bond's
// class and state. Broken bonds stay in the store (flagged) so that analyses can count and place
// them. The ends are local indices into a system's particles, the lower global id first; a
// bond's global ids are its ends' (System::bond_gi, bond_gj). A store of no system (the broken bonds a
// decomposition keeps aside) holds global ids as its ends.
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
inline const char* bond_class_name(std::uint8_t c) { return c == kBB ? "BB" : c == kBG ? "BG" : c == kGG ? "GG" : "?"; }

struct BondStore : LinkEnds {
  std::vector<std::uint8_t> cls;    // bond class (index into the parameter table)
  std::vector<Real> r0;             // initial length
  std::vector<Real> req;            // equilibrium length (>= r_0); empty while every r_eq is its r_0
  std::vector<std::uint8_t> flags;  // BondFlags

  // Appends a bond between a and b (global ids, which order its ends; local indices ia, ib).
  void add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r0);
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

}  // namespace grainlab
