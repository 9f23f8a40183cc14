#pragma once
// Topology shared by every store of persistent two-particle links (spring-network bonds, bonded
// rock interfaces): structure of arrays, one entry per link, each between two particles named by
// their global ids (gi < gj) and located by local indices that the system refreshes whenever
// particles are re-sorted (and, later, migrate between MPI ranks).
#include <cstdint>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct LinkTopology {
  std::vector<Gid> gi, gj;            // global ids, gi < gj
  std::vector<std::uint32_t> i, j;    // local indices of gi, gj
  std::vector<std::uint8_t> image;    // periodic image of j relative to i (pack_image), set at list builds

  // Per-particle incidence (compressed rows): links of particle k are pbond[pstart[k] .. pstart[k+1]),
  // each entry (link index << 1) | (1 if k is the j end).
  std::vector<std::uint32_t> pstart, pbond;

  std::size_t size() const { return gi.size(); }
  // Appends a link between a and b (local indices ia, ib) and returns its index; the ends are
  // ordered so that gi < gj.
  std::size_t add_link(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib);
  // Reorders the links so that new link k is old link order[k] (the incidence must be rebuilt).
  void permute_links(const std::vector<std::uint32_t>& order);
  // Rebuilds local indices from gid -> index and (unless incidence is false: a store with its own
  // per-particle index, such as the spring-network bonds) the per-particle incidence.
  void reindex(const std::vector<std::uint32_t>& index_of_gid, std::size_t particles, bool incidence = true);
};

}  // namespace grainlab
