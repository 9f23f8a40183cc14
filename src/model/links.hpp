#pragma once
// Topology shared by every store of persistent two-particle links (spring-network bonds, bonded
// rock interfaces): structure of arrays, one entry per link.
//
// LinkEnds holds what a link's evaluation reads: its two ends by local index, the end of the
// lower global id first (a spring bond's i end is instead the end that evaluates it, bonds.hpp),
// and its periodic image. The spring-network bonds (BondStore) hold no more: a bond's global ids
// are its ends' (System::bond_gi, bond_gj, the lower first), and the system renumbers the ends
// whenever it re-sorts its particles. LinkTopology (the rock interfaces) adds the global ids and a
// per-particle incidence.
#include <cstdint>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct LinkEnds {
  std::vector<std::uint32_t> i, j;  // local indices; i is the end of the lower global id (bonds: see bonds.hpp)
  std::vector<std::uint8_t> image;  // periodic image of j relative to i (pack_image), set at list builds

  std::size_t size() const { return i.size(); }
  // Appends a link between a and b (global ids; local indices ia, ib) and returns its index; the
  // ends are ordered so that the lower global id is i.
  std::size_t add_ends(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib);
  // Reorders the links so that new link k is old link order[k].
  void permute_ends(const std::vector<std::uint32_t>& order);
  // The particles were reordered: old local index k is now new_index[k].
  void renumber(const std::vector<std::uint32_t>& new_index);
};

struct LinkTopology : LinkEnds {
  std::vector<Gid> gi, gj;  // global ids, gi < gj

  // Per-particle incidence (compressed rows): links of particle k are pbond[pstart[k] .. pstart[k+1]),
  // each entry (link index << 1) | (1 if k is the j end).
  std::vector<std::uint32_t> pstart, pbond;

  // Appends a link between a and b (local indices ia, ib) and returns its index; the ends are
  // ordered so that gi < gj.
  std::size_t add_link(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib);
  // Reorders the links so that new link k is old link order[k] (the incidence must be rebuilt).
  void permute_links(const std::vector<std::uint32_t>& order);
  // Rebuilds local indices from gid -> index and the per-particle incidence.
  void reindex(const std::vector<std::uint32_t>& index_of_gid, std::size_t particles);
};

}  // namespace grainlab
