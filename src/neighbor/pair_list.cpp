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

// A particle's position and radius, in the grid's cell order: the candidates of a row of cells
// are read in sequence.
struct alignas(32) Candidate {
  Real x, y, z, r;
};

// A chunk's pairs as they are found: partners and images in [0, size), capacity held as the
// vectors' size so that a candidate is written before it is tested (no branch on the test).
struct ChunkPairs {
  std::vector<std::uint32_t> j;
  std::vector<std::uint8_t> image;
  std::size_t size = 0;
  void make_room(std::size_t more) {
    if (size + more <= j.size()) return;
    const std::size_t cap = std::max(2 * j.size(), size + more);
    j.resize(cap);
    image.resize(cap);
  }
};

// A cell coordinate c of an axis of n cells that may lie one cell outside it: false if it does
// on a bounded axis; on a periodic axis it is wrapped and `image` set to -1 or +1.
inline bool wrap_cell(int& c, int n, bool periodic, int& image) {
  if (c >= 0 && c < n) return true;
  if (!periodic) return false;
  image = c < 0 ? -1 : 1;
  c -= image * n;
  return true;
}

// Appends to `out` the partners j > i of particle i (in cell c0, c1, c2) in the stencil of
// adjacent cells within r_i + r_j + skin, with their images, leaving out those in `skip`. The
// stencil's rows along x are read as runs of consecutive cells of one image (usually the whole
// row of three); the order is that of the cells (z, then y, then x, each -1, 0, +1), then of the
// particles in each cell, fixed by the grid.
void scan_partners(std::uint32_t i, const Candidate& ci, int c0, int c1, int c2, const Candidate* cand,
                   const Box& box, const CellGrid& g, Real skin, const Vec3 (&shifts)[27],
                   const PairExclusions* skip, ChunkPairs& out) {
  const int r0 = g.n[0] > 1 ? 1 : 0, r1 = g.n[1] > 1 ? 1 : 0, r2 = g.n[2] > 1 ? 1 : 0;
  // The row's runs: cell ranges [from, to] along x with their x image, in the order of dx.
  int run_from[3], run_to[3], run_ix[3], runs = 0;
  for (int dx = -r0; dx <= r0; ++dx) {
    int cx = c0 + dx, ix = 0;
    if (!wrap_cell(cx, g.n[0], box.periodic[0], ix)) continue;
    if (runs > 0 && run_ix[runs - 1] == ix && run_to[runs - 1] + 1 == cx) {
      run_to[runs - 1] = cx;
    } else {
      run_from[runs] = run_to[runs] = cx;
      run_ix[runs++] = ix;
    }
  }
  const Real ri_skin = ci.r + skin;
  for (int dz = -r2; dz <= r2; ++dz) {
    int cz = c2 + dz, iz = 0;
    if (!wrap_cell(cz, g.n[2], box.periodic[2], iz)) continue;
    for (int dy = -r1; dy <= r1; ++dy) {
      int cy = c1 + dy, iy = 0;
      if (!wrap_cell(cy, g.n[1], box.periodic[1], iy)) continue;
      for (int q = 0; q < runs; ++q) {
        const std::uint8_t img = pack_image(run_ix[q], iy, iz);
        // Compare x_j against x_i - shift.
        const Real px = ci.x - shifts[img].x(), py = ci.y - shifts[img].y(), pz = ci.z - shifts[img].z();
        const std::uint32_t k0 = g.cell_start[g.index(run_from[q], cy, cz)];
        const std::uint32_t k1 = g.cell_start[g.index(run_to[q], cy, cz) + 1];
        out.make_room(k1 - k0);
        std::size_t m = out.size;
        std::uint32_t* oj = out.j.data();
        std::uint8_t* oimg = out.image.data();
        for (std::uint32_t k = k0; k < k1; ++k) {
          const std::uint32_t jj = g.items[k];
          const Candidate& c = cand[k];
          const Real dx = c.x - px, dy = c.y - py, dz = c.z - pz, cut = ri_skin + c.r;
          oj[m] = jj;
          oimg[m] = img;
          m += static_cast<std::size_t>((jj > i) & (dx * dx + dy * dy + dz * dz < cut * cut));
        }
        if (skip) {  // linked pairs: drop those found in this run (all of one image)
          std::size_t kept = out.size;
          for (std::size_t e = out.size; e < m; ++e)
            if (!skip->has(i, oj[e], img)) oj[kept++] = oj[e];
          m = kept;
        }
        out.size = m;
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
  std::vector<Candidate> cand(n);
#pragma omp parallel for schedule(static) if(n >= kParallelMin)
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = grid.items[k];
    cand[k] = {x[i][0], x[i][1], x[i][2], radius[i]};
  }
  // One scan: each chunk of particles writes its pairs to its own buffers, which are then
  // joined in particle order (the same list for any thread count).
  constexpr std::size_t kChunk = 2048;
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<ChunkPairs> found(chunks);
  start.assign(n + 1, 0);
  const int n0 = grid.n[0], n01 = grid.n[0] * grid.n[1];
#pragma omp parallel for schedule(dynamic, 1) if(n >= kParallelMin)
  for (std::size_t c = 0; c < chunks; ++c) {
    ChunkPairs& out = found[c];
    out.make_room(8 * kChunk);
    for (std::size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
      const int cell = static_cast<int>(grid.cell_of[i]);
      const std::size_t before = out.size;
      scan_partners(static_cast<std::uint32_t>(i), Candidate{x[i][0], x[i][1], x[i][2], radius[i]}, cell % n0,
                    (cell % n01) / n0, cell / n01, cand.data(), box, grid, skin, shifts, skip, out);
      start[i + 1] = static_cast<std::uint32_t>(out.size - before);
    }
  }
  for (std::size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  j.resize(start[n]);
  image.resize(start[n]);
#pragma omp parallel for schedule(static) if(n >= kParallelMin)
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::uint32_t at = start[c * kChunk];
    std::copy_n(found[c].j.begin(), found[c].size, j.begin() + at);
    std::copy_n(found[c].image.begin(), found[c].size, image.begin() + at);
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
  // rstart[jj] is the next free slot of jj while the pairs are placed, and ends as jj + 1's
  // first; it is then moved back one place (no copy of the row starts to fill).
  for (std::uint32_t p = 0; p < j.size(); ++p) rpair[rstart[j[p]]++] = p;
  for (std::size_t i = n; i > 0; --i) rstart[i] = rstart[i - 1];
  rstart[0] = 0;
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
