#include "neighbor/cell_grid.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/parallel.hpp"

namespace grainlab {

int CellGrid::coord(Real value, int axis) const {
  // Clamped before the conversion: a position far outside the grid (a wall's end, an escaping
  // particle) has a cell coordinate beyond int's range.
  const Real c = std::floor((value - origin[axis]) / cell[axis]);
  if (!(c > 0)) return 0;
  if (c >= static_cast<Real>(n[axis] - 1)) return n[axis] - 1;
  return static_cast<int>(c);
}

void CellGrid::build(const std::vector<Vec3>& x, const Box& box, Real min_cell) {
  const std::size_t np = x.size();
  Vec3 lo = box.lo, hi = box.hi;
  // Bounded axes: span the particles, which may sit anywhere inside (or, if escaping, outside)
  // the box.
  for (int a = 0; a < 3; ++a) {
    if (box.periodic[a]) continue;
    Real mn = np ? x[0][a] : 0.0, mx = mn;
    for (std::size_t i = 1; i < np; ++i) {
      mn = std::min(mn, x[i][a]);
      mx = std::max(mx, x[i][a]);
    }
    lo[a] = mn;
    hi[a] = mx;
  }
  const int axes = box.dim;
  // Cap the number of cells per axis so the grid stays proportional to the particle count (at
  // most 512 cells a particle) even when a few particles are far apart or tiny in a large
  // periodic box; cells only grow beyond min_cell, which every stencil allows. Counted in
  // floating point: a span of 1e300 cells has no int.
  const Real max_cells = std::max<Real>(3.0, std::cbrt(static_cast<Real>(np)) * 8.0);
  for (int a = 0; a < 3; ++a) {
    const Real span = hi[a] - lo[a];
    if (a >= axes) {
      n[a] = 1;
      origin[a] = lo[a] - 0.5;
      cell[a] = std::max<Real>(1.0, span + 1.0);
      continue;
    }
    if (box.periodic[a]) {
      const Real fit = std::floor(span / min_cell);
      if (!(fit >= 3.0)) {
        throw RunError(fmt::format(
            "periodic box length {:.6g} along axis {} is shorter than three neighbour cells of {:.6g} "
            "(largest diameter + skin); enlarge the box or use smaller particles",
            span, "xyz"[a], min_cell));
      }
      const int cells = static_cast<int>(std::min(fit, max_cells));
      n[a] = cells;
      origin[a] = lo[a];
      cell[a] = span / cells;
    } else {
      const Real fit = std::floor(span / min_cell) + 1.0;
      const int cells = fit >= 1.0 ? static_cast<int>(std::min(fit, max_cells)) : 1;
      n[a] = std::max(cells, 1);
      cell[a] = std::max(min_cell, span / n[a] * (1.0 + 1e-12) + 1e-300);
      origin[a] = lo[a];
    }
  }
  const std::size_t nc = cells();
  cell_of.resize(np);
#pragma omp parallel for schedule(static) if(np >= kParallelMin)
  for (std::size_t i = 0; i < np; ++i) {
    cell_of[i] = index(coord(x[i][0], 0), coord(x[i][1], 1), coord(x[i][2], 2));
  }
  cell_start.assign(nc + 1, 0);
  for (std::size_t i = 0; i < np; ++i) ++cell_start[cell_of[i] + 1];
  for (std::size_t c = 0; c < nc; ++c) cell_start[c + 1] += cell_start[c];
  items.resize(np);
  // cell_start[c] is the next free slot of cell c while the particles are placed, and ends as
  // cell c + 1's first; it is then moved back one place.
  for (std::size_t i = 0; i < np; ++i) items[cell_start[cell_of[i]]++] = static_cast<std::uint32_t>(i);
  for (std::size_t c = nc; c > 0; --c) cell_start[c] = cell_start[c - 1];
  cell_start[0] = 0;
}

static std::uint32_t spread3(std::uint32_t v) {
  v &= 0x3ffu;
  v = (v | (v << 16)) & 0x030000FFu;
  v = (v | (v << 8)) & 0x0300F00Fu;
  v = (v | (v << 4)) & 0x030C30C3u;
  v = (v | (v << 2)) & 0x09249249u;
  return v;
}

std::uint32_t morton3(std::uint32_t cx, std::uint32_t cy, std::uint32_t cz) {
  return spread3(cx) | (spread3(cy) << 1) | (spread3(cz) << 2);
}

}  // namespace grainlab
