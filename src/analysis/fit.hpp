#pragma once
// Least-squares straight line, shared by the lab tests' moduli and the compaction fits.
#include <vector>

#include "core/types.hpp"

namespace grainlab {

// b = c0 + c1 a in the least-squares sense; false (c0, c1 untouched) for fewer than two points
// or no spread in a.
inline bool least_squares_line(const std::vector<Real>& a, const std::vector<Real>& b, Real& c0, Real& c1) {
  if (a.size() < 2 || b.size() != a.size()) return false;
  const Real n = static_cast<Real>(a.size());
  Real sa = 0, sb = 0, saa = 0, sab = 0;
  for (std::size_t q = 0; q < a.size(); ++q) {
    sa += a[q];
    sb += b[q];
    saa += a[q] * a[q];
    sab += a[q] * b[q];
  }
  const Real den = n * saa - sa * sa;
  if (den == 0) return false;
  c1 = (n * sab - sa * sb) / den;
  c0 = (sb - c1 * sa) / n;
  return true;
}

}  // namespace grainlab
