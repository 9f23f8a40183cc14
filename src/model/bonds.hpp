#pragma once
// Bond store of the spring-network model: the link topology (model/links.hpp) plus each bond's
// class, state and force. Broken bonds stay in the store (flagged) so that analyses can count and
// place them.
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

struct BondStore : LinkTopology {
  std::vector<std::uint8_t> cls;      // bond class (index into the parameter table)
  std::vector<SpringBond::State> state;

  void add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r0);
  std::size_t intact() const;
  // Reorders every per-bond array: new bond k is old bond order[k].
  void permute(const std::vector<std::uint32_t>& order);
  // Releases the spare capacity of every array (a store grown bond by bond holds up to twice).
  void shrink_to_fit();
};

}  // namespace grainlab
