#include "model/links.hpp"

#include <algorithm>
#include <utility>

namespace grainlab {

std::size_t LinkEnds::add_ends(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib) {
  if (a > b) std::swap(ia, ib);
  i.push_back(ia);
  j.push_back(ib);
  image.push_back(13);  // pack_image(0, 0, 0)
  return i.size() - 1;
}

std::size_t LinkTopology::add_link(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib) {
  add_ends(a, b, ia, ib);
  gi.push_back(std::min(a, b));
  gj.push_back(std::max(a, b));
  return gi.size() - 1;
}

namespace {
template <class T>
void apply(std::vector<T>& v, const std::vector<std::uint32_t>& order) {
  std::vector<T> out(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
  v = std::move(out);
}
}  // namespace

void LinkEnds::permute_ends(const std::vector<std::uint32_t>& order) {
  apply(i, order);
  apply(j, order);
  apply(image, order);
}

void LinkEnds::renumber(const std::vector<std::uint32_t>& new_index) {
  for (std::uint32_t& k : i) k = new_index[k];
  for (std::uint32_t& k : j) k = new_index[k];
}

void LinkTopology::permute_links(const std::vector<std::uint32_t>& order) {
  permute_ends(order);
  apply(gi, order);
  apply(gj, order);
}

void LinkTopology::reindex(const std::vector<std::uint32_t>& index_of_gid, std::size_t particles) {
  const std::size_t n = size();
  for (std::size_t b = 0; b < n; ++b) {
    i[b] = index_of_gid[gi[b]];
    j[b] = index_of_gid[gj[b]];
  }
  pstart.assign(particles + 1, 0);
  for (std::size_t b = 0; b < n; ++b) {
    ++pstart[i[b] + 1];
    ++pstart[j[b] + 1];
  }
  for (std::size_t k = 0; k < particles; ++k) pstart[k + 1] += pstart[k];
  pbond.resize(pstart[particles]);
  std::vector<std::uint32_t> fill(pstart.begin(), pstart.end() - 1);
  for (std::size_t b = 0; b < n; ++b) {
    pbond[fill[i[b]]++] = static_cast<std::uint32_t>(b << 1);
    pbond[fill[j[b]]++] = static_cast<std::uint32_t>((b << 1) | 1u);
  }
}

}  // namespace grainlab
