#pragma once
// How much a run may allocate: the machine's physical memory, and the refusal of a request that
// would not fit in it, made before the allocation (with the estimate in the message).
#include <unistd.h>

#include <cstddef>
#include <string>

#include <fmt/format.h>

#include "core/error.hpp"

namespace grainlab {

// Physical memory of this machine in bytes (0 when unknown).
inline double machine_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0.0;
}

// The most items of `bytes_per_item` that fit in 90% of the machine's memory (0: no limit known).
inline double max_items_in_memory(double bytes_per_item) {
  const double have = machine_memory_bytes();
  return have > 0 ? 0.9 * have / bytes_per_item : 0.0;
}

// InputError naming `key` when `items` of `bytes_per_item` (a measured peak, `basis` says which)
// would not fit: the estimate, the machine's memory and the largest count that fits.
inline void refuse_beyond_memory(const Diagnostic& where, double items, double bytes_per_item, const std::string& what,
                                 const std::string& basis) {
  const double cap = max_items_in_memory(bytes_per_item);
  if (cap <= 0 || items <= cap) return;
  Diagnostic d = where;
  d.message = fmt::format("{} need about {:.1f} GB of memory ({:.3g} at {:.1f} kB each, {}), and this machine has {:.1f} GB; "
                          "at most about {:.3g} fit",
                          what, items * bytes_per_item / 1e9, items, bytes_per_item / 1e3, basis,
                          machine_memory_bytes() / 1e9, cap);
  throw InputError(d);
}

}  // namespace grainlab
