#include "model/bonds.hpp"

#include <algorithm>
#include <utility>

namespace grainlab {

void BondStore::add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r_0) {
  const bool held = !req.empty();
  add_ends(a, b, ia, ib);
  cls.push_back(c);
  r0.push_back(r_0);
  if (held) req.push_back(r_0);
  flags.push_back(0);
}

void BondStore::add_oriented(std::uint32_t ia, std::uint32_t ib, std::uint8_t c, Real r_0) {
  const bool held = !req.empty();
  i.push_back(ia);
  j.push_back(ib);
  image.push_back(13);  // pack_image(0, 0, 0)
  cls.push_back(c);
  r0.push_back(r_0);
  if (held) req.push_back(r_0);
  flags.push_back(0);
}

void BondStore::reverse(std::size_t b) {
  std::swap(i[b], j[b]);
  image[b] = static_cast<std::uint8_t>(26 - image[b]);  // negate_image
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

BondBalance bond_balance(const BondStore& bonds, const std::vector<Gid>& gid) {
  BondBalance out;
  out.particles = gid.size();
  std::vector<std::uint32_t> own(gid.size(), 0);
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    ++own[bonds.i[b]];
    out.reversed += gid[bonds.i[b]] > gid[bonds.j[b]] ? 1 : 0;
  }
  for (std::uint32_t c : own) {
    out.over += c > kBondLanes ? 1 : 0;
    out.groups += (c + kBondLanes - 1) / kBondLanes;
  }
  return out;
}

void lower_gid_ends(BondStore& bonds, const std::vector<Gid>& gid) {
  for (std::size_t b = 0; b < bonds.size(); ++b)
    if (gid[bonds.i[b]] > gid[bonds.j[b]]) bonds.reverse(b);
}

BondBalance balance_bond_ends(BondStore& bonds, const std::vector<Gid>& gid, std::uint32_t cap) {
  const std::size_t nb = bonds.size(), n = gid.size();
  lower_gid_ends(bonds, gid);
  const std::size_t groups_before = bond_balance(bonds, gid).groups;
  // Each particle's bonds (compressed rows, both ends) in order of their ends' gids, then of
  // their index; the bonds each evaluates.
  std::vector<std::uint32_t> start(n + 1, 0), inc(2 * nb), own(n, 0);
  for (std::size_t b = 0; b < nb; ++b) {
    ++start[bonds.i[b] + 1];
    ++start[bonds.j[b] + 1];
    ++own[bonds.i[b]];
  }
  for (std::size_t k = 0; k < n; ++k) start[k + 1] += start[k];
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t b = 0; b < nb; ++b) {
      inc[fill[bonds.i[b]]++] = static_cast<std::uint32_t>(b);
      inc[fill[bonds.j[b]]++] = static_cast<std::uint32_t>(b);
    }
  }
  const auto by_ends = [&](std::uint32_t a, std::uint32_t c) {
    const Gid ai = gid[bonds.i[a]], aj = gid[bonds.j[a]], ci = gid[bonds.i[c]], cj = gid[bonds.j[c]];
    return ai != ci ? ai < ci : aj != cj ? aj < cj : a < c;
  };
  for (std::size_t k = 0; k < n; ++k) std::sort(inc.begin() + start[k], inc.begin() + start[k + 1], by_ends);
  if (cap == 0) {  // whole groups of kBondLanes, as few as the mean allows
    const std::size_t groups = n ? std::max<std::size_t>(1, (nb + n * kBondLanes - 1) / (n * kBondLanes)) : 1;
    cap = static_cast<std::uint32_t>(groups * kBondLanes);
  }
  // Particles in gid order; each over the cap hands bonds on along the shortest chain of bonds
  // evaluated by their first particle (p evaluates p-q, q evaluates q-r, ...) to one under it:
  // every bond of the chain reversed, p evaluates one fewer, the chain's end one more, the
  // particles between as many as before. Breadth first, so the chain found is the same for any
  // local order. A search that finds no room marks every particle it reached: nothing reachable
  // from them has room, and no later chain changes that (a chain never passes through them, as its
  // end would then be reachable from them), so later searches skip them: the searches that find
  // no room visit each particle once in all, even where no particle has room.
  std::vector<std::uint32_t> by_gid(n), via(n), queue;
  std::vector<std::uint32_t> seen(n, 0);
  std::vector<std::uint8_t> no_room(n, 0);
  std::uint32_t search = 0;
  for (std::size_t k = 0; k < n; ++k) by_gid[k] = static_cast<std::uint32_t>(k);
  std::sort(by_gid.begin(), by_gid.end(), [&](std::uint32_t a, std::uint32_t c) { return gid[a] < gid[c]; });
  for (std::uint32_t p : by_gid) {
    while (own[p] > cap && !no_room[p]) {
      ++search;
      queue.assign(1, p);
      seen[p] = search;
      std::uint32_t end = p;
      for (std::size_t h = 0; h < queue.size() && end == p; ++h) {
        const std::uint32_t x = queue[h];
        for (std::uint32_t e = start[x]; e < start[x + 1]; ++e) {
          const std::uint32_t b = inc[e], y = bonds.j[b];
          if (bonds.i[b] != x || seen[y] == search || no_room[y]) continue;
          seen[y] = search;
          via[y] = b;
          if (own[y] < cap) {
            end = y;
            break;
          }
          queue.push_back(y);
        }
      }
      if (end == p) {  // no particle with room is reachable
        for (std::uint32_t x : queue) no_room[x] = 1;
        break;
      }
      ++own[end];
      --own[p];
      for (std::uint32_t y = end; y != p;) {
        const std::uint32_t b = via[y];
        const std::uint32_t x = bonds.i[b];
        bonds.reverse(b);
        y = x;
      }
    }
  }
  BondBalance out = bond_balance(bonds, gid);
  if (out.groups > groups_before) {  // a dense network's chains can fill particles that had no group
    lower_gid_ends(bonds, gid);
    out = bond_balance(bonds, gid);
  }
  return out;
}

}  // namespace grainlab
