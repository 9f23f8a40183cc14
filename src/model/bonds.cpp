#include "model/bonds.hpp"

#include <algorithm>

namespace grainlab {

void BondStore::add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r0) {
  add_link(a, b, ia, ib);
  cls.push_back(c);
  state.push_back({r0, r0, 0});
}

void BondStore::permute(const std::vector<std::uint32_t>& order) {
  permute_links(order);
  std::vector<std::uint8_t> c(order.size());
  std::vector<SpringBond::State> st(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    c[k] = cls[order[k]];
    st[k] = state[order[k]];
  }
  cls = std::move(c);
  state = std::move(st);
}

void BondStore::shrink_to_fit() {
  gi.shrink_to_fit();
  gj.shrink_to_fit();
  i.shrink_to_fit();
  j.shrink_to_fit();
  image.shrink_to_fit();
  pstart.shrink_to_fit();
  pbond.shrink_to_fit();
  cls.shrink_to_fit();
  state.shrink_to_fit();
}

std::size_t BondStore::intact() const {
  return static_cast<std::size_t>(
      std::count_if(state.begin(), state.end(), [](const SpringBond::State& s) { return !(s.flags & kBondBroken); }));
}

}  // namespace grainlab
