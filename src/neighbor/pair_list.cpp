#include "neighbor/pair_list.hpp"

#include <algorithm>

#include "core/parallel.hpp"

namespace grainlab {

void image_shifts(const Box& box, Vec3 (&shifts)[27]) {
  for (int code = 0; code < 27; ++code) {
    int ix, iy, iz;
    unpack_image(static_cast<std::uint8_t>(code), ix, iy, iz);
    shifts[code] = box.image_shift(ix, iy, iz);
  }
}

namespace {

// Visits the candidate partners j > i of particle i in the stencil of adjacent cells, calling
// visit(j, image) for those within r_i + r_j + skin. The visiting order is fixed by the grid.
template <class Visit>
void scan_partners(std::uint32_t i, const std::vector<Vec3>& x, const std::vector<Real>& radius,
                   const Box& box, const CellGrid& g, Real skin, const Vec3 (&shifts)[27], Visit&& visit) {
  const Vec3& xi = x[i];
  const int c0 = g.coord(xi[0], 0), c1 = g.coord(xi[1], 1), c2 = g.coord(xi[2], 2);
  const int r0 = g.n[0] > 1 ? 1 : 0, r1 = g.n[1] > 1 ? 1 : 0, r2 = g.n[2] > 1 ? 1 : 0;
  for (int dz = -r2; dz <= r2; ++dz) {
    int cz = c2 + dz, iz = 0;
    if (cz < 0 || cz >= g.n[2]) {
      if (!box.periodic[2]) continue;
      iz = cz < 0 ? -1 : 1;
      cz -= iz * g.n[2];
    }
    for (int dy = -r1; dy <= r1; ++dy) {
      int cy = c1 + dy, iy = 0;
      if (cy < 0 || cy >= g.n[1]) {
        if (!box.periodic[1]) continue;
        iy = cy < 0 ? -1 : 1;
        cy -= iy * g.n[1];
      }
      for (int dx = -r0; dx <= r0; ++dx) {
        int cx = c0 + dx, ix = 0;
        if (cx < 0 || cx >= g.n[0]) {
          if (!box.periodic[0]) continue;
          ix = cx < 0 ? -1 : 1;
          cx -= ix * g.n[0];
        }
        const std::uint8_t img = pack_image(ix, iy, iz);
        const Vec3 xi_rel = xi - shifts[img];  // compare x_j against x_i - shift
        const std::uint32_t cell = g.index(cx, cy, cz);
        for (std::uint32_t k = g.cell_start[cell]; k < g.cell_start[cell + 1]; ++k) {
          const std::uint32_t jj = g.items[k];
          if (jj <= i) continue;
          const Real cut = radius[i] + radius[jj] + skin;
          if ((x[jj] - xi_rel).squaredNorm() < cut * cut) visit(jj, img);
        }
      }
    }
  }
}

}  // namespace

void PairList::build(const std::vector<Vec3>& x, const std::vector<Real>& radius, const Box& box,
                     const CellGrid& grid, Real skin, const PairExclusions* skip) {
  const std::size_t n = x.size();
  Vec3 shifts[27];
  image_shifts(box, shifts);
  std::vector<std::uint32_t> count(n, 0);
  auto kept = [&](std::uint32_t i, std::uint32_t jj, std::uint8_t img) { return !skip || !skip->has(i, jj, img); };
#pragma omp parallel for schedule(dynamic, 256) if(n >= kParallelMin)
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t c = 0;
    const auto ii = static_cast<std::uint32_t>(i);
    scan_partners(ii, x, radius, box, grid, skin, shifts, [&](std::uint32_t jj, std::uint8_t img) { c += kept(ii, jj, img); });
    count[i] = c;
  }
  start.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) start[i + 1] = start[i] + count[i];
  j.resize(start[n]);
  image.resize(start[n]);
#pragma omp parallel for schedule(dynamic, 256) if(n >= kParallelMin)
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t p = start[i];
    const auto ii = static_cast<std::uint32_t>(i);
    scan_partners(ii, x, radius, box, grid, skin, shifts, [&](std::uint32_t jj, std::uint8_t img) {
      if (!kept(ii, jj, img)) return;
      j[p] = jj;
      image[p] = img;
      ++p;
    });
  }
  j.shrink_to_fit();
  image.shrink_to_fit();
  build_reverse();
}

std::vector<std::uint32_t> PairList::insert(const std::vector<PairEntry>& entries) {
  const std::size_t n = particles(), old = j.size();
  std::vector<std::uint32_t> added(n, 0);
  for (const PairEntry& e : entries) ++added[e.i];
  std::vector<std::uint32_t> new_start(n + 1, 0), moved(old);
  std::vector<std::uint32_t> nj(old + entries.size());
  std::vector<std::uint8_t> nimg(old + entries.size());
  std::size_t e = 0, q = 0;
  for (std::size_t i = 0; i < n; ++i) {
    new_start[i] = static_cast<std::uint32_t>(q);
    for (std::uint32_t p = start[i]; p < start[i + 1]; ++p, ++q) {
      moved[p] = static_cast<std::uint32_t>(q);
      nj[q] = j[p];
      nimg[q] = image[p];
    }
    for (; e < entries.size() && entries[e].i == i; ++e, ++q) {
      nj[q] = entries[e].j;
      nimg[q] = entries[e].image;
    }
  }
  new_start[n] = static_cast<std::uint32_t>(q);
  start.swap(new_start);
  j.swap(nj);
  image.swap(nimg);
  build_reverse();
  return moved;
}

void PairList::assign(std::size_t n, const std::vector<PairEntry>& entries) {
  start.assign(n + 1, 0);
  for (const PairEntry& e : entries) ++start[e.i + 1];
  for (std::size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  j.resize(entries.size());
  image.resize(entries.size());
  for (std::size_t k = 0; k < entries.size(); ++k) {
    j[k] = entries[k].j;
    image[k] = entries[k].image;
  }
  build_reverse();
}

void PairList::build_reverse() {
  const std::size_t n = particles();
  rstart.assign(n + 1, 0);
  for (std::uint32_t jj : j) ++rstart[jj + 1];
  for (std::size_t i = 0; i < n; ++i) rstart[i + 1] += rstart[i];
  rpair.resize(j.size());
  std::vector<std::uint32_t> fill(rstart.begin(), rstart.end() - 1);
  for (std::uint32_t p = 0; p < j.size(); ++p) rpair[fill[j[p]]++] = p;
}

std::vector<PairEntry> brute_force_pairs(const std::vector<Vec3>& x, const std::vector<Real>& radius,
                                         const Box& box, Real skin) {
  std::vector<PairEntry> out;
  const Vec3 L = box.length();
  const int span[3] = {box.periodic[0] ? 1 : 0, box.periodic[1] ? 1 : 0,
                       (box.dim == 3 && box.periodic[2]) ? 1 : 0};
  for (std::uint32_t i = 0; i < x.size(); ++i) {
    for (std::uint32_t jj = i + 1; jj < x.size(); ++jj) {
      const Real cut = radius[i] + radius[jj] + skin;
      for (int iz = -span[2]; iz <= span[2]; ++iz)
        for (int iy = -span[1]; iy <= span[1]; ++iy)
          for (int ix = -span[0]; ix <= span[0]; ++ix) {
            const Vec3 s(ix * L.x(), iy * L.y(), iz * L.z());
            if ((x[jj] + s - x[i]).squaredNorm() < cut * cut) out.push_back({i, jj, pack_image(ix, iy, iz)});
          }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace grainlab
