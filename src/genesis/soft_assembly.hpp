#pragma once
// The grain assemblies of seed 002 (Appendix A): radii drawn from a beta-distributed particle
// size distribution (Eq. 16), a large periodic parent assembly of disks packed without overlap
// to the target packing fraction, many square sub-cells sampled from it, and the statistical
// volume elements (SVEs): the sub-cells whose packing fraction lies within one standard
// deviation of the parent's, closest first, each made periodic by relaxing the overlaps across
// its seams. docs/models/deformable_grain.md ("Assemblies").
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/rng.hpp"
#include "core/types.hpp"

namespace grainlab {

// The regularised incomplete beta function I_x(a, b) (continued fraction, Lentz's method),
// and its inverse in x by bisection refined with Newton steps.
Real beta_cdf(Real x, Real a, Real b);
Real beta_quantile(Real p, Real a, Real b);

// Eq. (16): the fraction of grains (by number) with radius <= r is I_x(a, b), x = (r - r_min) /
// (r_max - r_min). a = b = 1 is the uniform distribution.
struct BetaSizeDistribution {
  Real r_min = 0.0, r_max = 0.0, a = 1.0, b = 1.0;
  Real draw(Rng& rng) const { return r_min + (r_max - r_min) * beta_quantile(rng.uniform(), a, b); }
  Real mean() const { return r_min + (r_max - r_min) * a / (a + b); }
};

// Disks in the periodic rectangle [0, Lx) x [0, Ly).
struct DiskPacking {
  Real Lx = 0.0, Ly = 0.0;
  std::vector<Vec3> c;
  std::vector<Real> r;
  Real max_overlap = 0.0;  // deepest overlap at the end, as a fraction of the smaller radius
  int iterations = 0;
  bool converged = false;
  Real packing_fraction() const;
};

// Removes the overlaps of the disks (fixed radii) by FIRE on a harmonic repulsion between
// overlapping pairs, minimum image, until every overlap is below tol times the smaller radius.
void relax_overlaps(DiskPacking& p, Real tol, int max_iterations);

// The parent assembly: radii drawn until their area reaches psi0 of a square of side about
// `side`, the square's side then set so that the packing fraction is exactly psi0, centres
// placed uniformly at random and the overlaps relaxed.
DiskPacking pack_parent(const BetaSizeDistribution& psd, Real side, Real psi0, Rng& rng, Real tol, int max_iterations);

// Appendix A's sampling: `samples` square windows of side l at random positions of the
// periodic parent; a window's packing fraction counts the disks whose centres lie inside.
struct SveWindow {
  Vec3 origin = Vec3::Zero();
  Real psi = 0.0;
  std::vector<std::size_t> members;
};
struct SveSelection {
  Real parent_psi = 0.0, mean_psi = 0.0, sd_psi = 0.0;  // over the sampled windows
  std::size_t sampled = 0;
  std::vector<SveWindow> kept;  // within one SD of the parent's psi, closest first
};
SveSelection select_sves(const DiskPacking& parent, Real l, int samples, Rng& rng);

// A kept window as a periodic SVE of side l: its disks, the centres relative to the window's
// corner, with the overlaps across the seams relaxed.
DiskPacking sve_from_window(const DiskPacking& parent, const SveWindow& w, Real l, Real tol, int max_iterations);

}  // namespace grainlab
