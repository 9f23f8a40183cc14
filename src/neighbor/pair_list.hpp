#pragma once
// Verlet half list of particle pairs, in compressed-row form.
//
// For each particle i, the pairs (i, j) with j > i whose surfaces are within `skin` of touching
// at build time: |x_j + shift - x_i| < r_i + r_j + skin. `image` records which periodic image of j
// is meant (each axis in {-1, 0, +1}), so the shift follows the box when it deforms. The list stays
// valid until some pair may have closed the skin: the owner rebuilds it when
// 2 * (largest particle displacement since the build) + (largest change of a box length) > skin.
//
// The reverse index (rstart/rpair) lists, for each particle, the pairs in which it is the j
// member. Force kernels write one result per pair; each particle then gathers its own pairs and
// its reverse pairs in a fixed order, so the sum is the same for any thread count.
#include <cstdint>
#include <vector>

#include "core/types.hpp"
#include "model/box.hpp"
#include "neighbor/cell_grid.hpp"

namespace grainlab {

// Packs a periodic image triple with components in {-1, 0, 1} into 0..26.
inline std::uint8_t pack_image(int ix, int iy, int iz) {
  return static_cast<std::uint8_t>((ix + 1) + 3 * (iy + 1) + 9 * (iz + 1));
}
inline void unpack_image(std::uint8_t code, int& ix, int& iy, int& iz) {
  ix = code % 3 - 1;
  iy = (code / 3) % 3 - 1;
  iz = code / 9 - 1;
}
// The image code of the same pair seen from its other end.
inline std::uint8_t negate_image(std::uint8_t code) { return static_cast<std::uint8_t>(26 - code); }
// Shift vectors of the 27 images for the current box.
void image_shifts(const Box& box, Vec3 (&shifts)[27]);

// Pairs a list build leaves out (linked by a bond or an interface, which replace the pair law):
// for each particle i, its partners j > i with their images, in rows [start[i], start[i+1]).
struct PairExclusions {
  std::vector<std::uint32_t> start, j;
  std::vector<std::uint8_t> image;
  bool has(std::uint32_t i, std::uint32_t jj, std::uint8_t img) const {
    for (std::uint32_t k = start[i]; k < start[i + 1]; ++k)
      if (j[k] == jj && image[k] == img) return true;
    return false;
  }
};

struct PairList {
  std::vector<std::uint32_t> start;   // size n+1: pairs of particle i are [start[i], start[i+1])
  std::vector<std::uint32_t> j;       // partner of each pair
  std::vector<std::uint8_t> image;    // periodic image of j, pack_image()
  std::vector<std::uint32_t> rstart;  // size n+1: reverse pairs of particle j
  std::vector<std::uint32_t> rpair;   // pair indices, by j, in increasing pair order

  std::size_t pairs() const { return j.size(); }
  std::size_t particles() const { return start.empty() ? 0 : start.size() - 1; }

  // Builds the list from binned particles. `grid` must have been built from the same positions
  // with min_cell >= 2 * max radius + skin. Pairs in `skip` are left out.
  void build(const std::vector<Vec3>& x, const std::vector<Real>& radius, const Box& box,
             const CellGrid& grid, Real skin, const PairExclusions* skip = nullptr);
  // Adds pairs (i < j, sorted by i, then j and image), each after the pairs of its particle i,
  // and rebuilds the reverse index. Returns the new index of every old pair. For pairs handed
  // back to the pair law between builds (a bond broke, an interface was removed).
  std::vector<std::uint32_t> insert(const std::vector<struct PairEntry>& entries);
  // Builds the list (and the reverse index) from explicit entries sorted by (i, j, image), e.g.
  // from brute_force_pairs for boxes too small for a cell grid.
  void assign(std::size_t particles, const std::vector<struct PairEntry>& entries);

 private:
  void build_reverse();
};

// Reference implementation for tests: all pairs by brute force, each as (i, j, image) with i < j.
struct PairEntry {
  std::uint32_t i, j;
  std::uint8_t image;
  bool operator<(const PairEntry& o) const {
    return i != o.i ? i < o.i : (j != o.j ? j < o.j : image < o.image);
  }
  bool operator==(const PairEntry& o) const { return i == o.i && j == o.j && image == o.image; }
};
std::vector<PairEntry> brute_force_pairs(const std::vector<Vec3>& x, const std::vector<Real>& radius,
                                         const Box& box, Real skin);

}  // namespace grainlab
