#pragma once
// Strength envelopes from the peak strengths of compression tests at several confining pressures
// (docs/lab/compression.md, "Strength envelopes"): principal stresses at the peak, compression
// positive, sigma_3 = P_c and sigma_1 = P_c + peak deviator stress.
//  - Mohr-Coulomb: sigma_1 = sigma_c + k sigma_3 by least squares, k = (1 + sin phi)/(1 - sin phi),
//    sigma_c = 2 c sqrt(k): phi = asin((k - 1)/(k + 1)), c = sigma_c / (2 sqrt(k)).
//  - Hoek-Brown, intact rock (Hoek & Brown 1980; Hoek, Carranza-Torres & Corkum 2002):
//    sigma_1 = sigma_3 + sigma_ci sqrt(m_i sigma_3 / sigma_ci + 1), fitted by least squares on
//    sigma_1 (nested golden-section searches over log sigma_ci and m_i >= 0), because the
//    textbook straight line (sigma_1 - sigma_3)^2 = m_i sigma_ci sigma_3 + sigma_ci^2 gives a
//    negative intercept for peaks that rise nearly linearly with sigma_3.
#include <vector>

#include "core/types.hpp"

namespace grainlab {

struct PeakPoint {
  Real sigma3 = 0.0, sigma1 = 0.0;  // (Pa), compression positive
};

struct StrengthEnvelope {
  std::size_t points = 0;
  // Mohr-Coulomb
  Real cohesion = 0.0;        // c (Pa)
  Real friction_angle = 0.0;  // phi (degrees)
  Real mc_ucs = 0.0;          // sigma_c, the envelope's unconfined strength (Pa)
  Real mc_slope = 0.0;        // k
  Real mc_r2 = 0.0;           // coefficient of determination of the sigma_1(sigma_3) line
  // Hoek-Brown
  Real hb_mi = 0.0;           // m_i
  Real hb_sigma_ci = 0.0;     // sigma_ci (Pa)
  Real hb_r2 = 0.0;
  // At least two distinct sigma_3 and a physical fit: k >= 1 and sigma_c > 0 (Mohr-Coulomb);
  // sigma_ci inside its search range and every sigma_3 within Hoek's fitting range
  // 0 <= sigma_3 <= 0.5 sigma_ci (Hoek-Brown).
  bool mc_valid = false, hb_valid = false;
};

StrengthEnvelope fit_strength_envelope(const std::vector<PeakPoint>& points);

}  // namespace grainlab
