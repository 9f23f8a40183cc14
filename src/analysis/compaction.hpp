#pragma once
// The analysis of a soft-grain compaction (seed 002, section 3 and Appendix A): the void peak and
// threshold packing fraction, the fits of Eq. (13) (packing fraction against displacement) and
// Eq. (14) (two-stage power law of the stress), Marshall's permeability from the void sizes
// (Eq. 15), and monotone (PCHIP) interpolation to average realisations at common displacements.
// docs/analysis/voids.md.
#include <cstddef>
#include <vector>

#include "core/types.hpp"

namespace grainlab {

// Piecewise cubic Hermite interpolation that keeps monotone data monotone (Fritsch and Carlson
// 1980, with the end slopes and weighted harmonic means of MATLAB's pchip). x strictly
// increasing; points outside [x_0, x_n] take the end values.
std::vector<Real> pchip(const std::vector<Real>& x, const std::vector<Real>& y, const std::vector<Real>& xq);

// The peak of the void population: the largest N_v (first, if tied), psi_th = psi there, and
// the peak ratio N_v^peak / N_v^0 (seed 002, Fig. 4).
struct VoidPeak {
  std::size_t index = 0;
  Real psi_th = 0.0, ratio = 0.0;
};
VoidPeak void_peak(const std::vector<Real>& psi, const std::vector<Real>& n_v);

// Eq. (13): psi = psi_0 (1 - alpha Delta^n) / (1 - Delta), Delta the normalised displacement.
// The log-linear fit of 1 - psi (1 - Delta) / psi_0 = alpha Delta^n, refined by Gauss-Newton on
// the psi residuals; r2 of psi.
struct Eq13Fit {
  Real alpha = 0.0, n = 0.0, r2 = 0.0;
  bool valid = false;
};
Eq13Fit fit_eq13(const std::vector<Real>& delta, const std::vector<Real>& psi, Real psi0);

// Eq. (14): |sigma| = S_0 Delta^beta_0 for Delta <= Delta_th, S_1 Delta^beta_1 beyond, each a
// least-squares line in log-log. delta_th > 0 fixes the break (the Delta of psi_th); otherwise
// the break minimising the total squared log residual over the sampled Deltas is chosen.
struct Eq14Fit {
  Real S0 = 0.0, beta0 = 0.0, S1 = 0.0, beta1 = 0.0, delta_th = 0.0;
  Real rms_log = 0.0;  // root-mean-square residual of ln |sigma|
  bool valid = false;
};
Eq14Fit fit_eq14(const std::vector<Real>& delta, const std::vector<Real>& sigma, Real delta_th = 0.0);

// Eq. (15) (Marshall 1958): K = phi^2 [r_1^2 + 3 r_2^2 + ... + (2n - 1) r_n^2] / (8 n^2), with
// the porosity phi = 1 - psi divided into n classes of equal void area and r_1 > ... > r_n the
// area-weighted mean equivalent radii of the voids in each class (voids sorted by size, a void
// split between classes counted in each by its share). Units of r^2.
Real marshall_permeability(const std::vector<Real>& void_areas, Real porosity, int classes);

}  // namespace grainlab
