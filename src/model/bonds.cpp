#include "model/bonds.hpp"

#include <algorithm>

namespace grainlab {

void BondStore::add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r_0) {
  const bool held = !req.empty();
  add_ends(a, b, ia, ib);
  cls.push_back(c);
  r0.push_back(r_0);
  if (held) req.push_back(r_0);
  flags.push_back(0);
}

void BondStore::set_state(std::size_t b, const SpringBond::State& s) {
  r0[b] = s.r0;
  flags[b] = s.flags;
  if (s.req != req_of(b)) {
    hold_req();
    req[b] = s.req;
  }
}

void BondStore::hold_req() {
  if (req.size() != r0.size()) req = r0;
}

namespace {
template <class T>
void apply(std::vector<T>& v, const std::vector<std::uint32_t>& order) {
  if (v.empty()) return;
  std::vector<T> out(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
  v = std::move(out);
}
}  // namespace

void BondStore::permute(const std::vector<std::uint32_t>& order) {
  permute_ends(order);
  apply(cls, order);
  apply(r0, order);
  apply(req, order);
  apply(flags, order);
}

void BondStore::shrink_to_fit() {
  i.shrink_to_fit();
  j.shrink_to_fit();
  image.shrink_to_fit();
  cls.shrink_to_fit();
  r0.shrink_to_fit();
  req.shrink_to_fit();
  flags.shrink_to_fit();
}

std::size_t BondStore::intact() const {
  return static_cast<std::size_t>(std::count_if(flags.begin(), flags.end(), [](std::uint8_t f) { return !(f & kBondBroken); }));
}

}  // namespace grainlab
