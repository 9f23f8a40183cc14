#include "genesis/soft_assembly.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "physics/fire.hpp"

namespace grainlab {

namespace {

// The continued fraction of I_x(a, b) (modified Lentz), valid for x < (a + 1) / (a + b + 2).
Real beta_continued_fraction(Real x, Real a, Real b) {
  constexpr Real tiny = 1e-300, eps = 1e-15;
  Real c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  if (std::abs(d) < tiny) d = tiny;
  d = 1.0 / d;
  Real h = d;
  for (int m = 1; m <= 500; ++m) {
    const Real m2 = 2.0 * m;
    Real aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    for (int pass = 0; pass < 2; ++pass) {
      d = 1.0 + aa * d;
      if (std::abs(d) < tiny) d = tiny;
      c = 1.0 + aa / c;
      if (std::abs(c) < tiny) c = tiny;
      d = 1.0 / d;
      const Real del = d * c;
      h *= del;
      if (pass == 1 && std::abs(del - 1.0) < eps) return h;
      aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    }
  }
  return h;
}

}  // namespace

Real beta_cdf(Real x, Real a, Real b) {
  if (x <= 0) return 0.0;
  if (x >= 1) return 1.0;
  // x^a (1 - x)^b / B(a, b), then the continued fraction of I_x(a, b) or, past its region of
  // fast convergence, of I_{1-x}(b, a) = 1 - I_x(a, b).
  const Real front = std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x));
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(x, a, b) / a;
  return 1.0 - front * beta_continued_fraction(1.0 - x, b, a) / b;
}

Real beta_quantile(Real p, Real a, Real b) {
  if (p <= 0) return 0.0;
  if (p >= 1) return 1.0;
  Real lo = 0.0, hi = 1.0;
  for (int k = 0; k < 60; ++k) {  // bisection to 2^-60: exact enough, and monotone in p
    const Real mid = 0.5 * (lo + hi);
    (beta_cdf(mid, a, b) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Real DiskPacking::packing_fraction() const {
  Real a = 0.0;
  for (Real ri : r) a += kPi * ri * ri;
  return a / (Lx * Ly);
}

void relax_overlaps(DiskPacking& p, Real tol, int max_iterations) {
  const std::size_t n = p.c.size();
  p.iterations = 0;
  p.converged = true;
  p.max_overlap = 0.0;
  if (n == 0) return;
  const Real rmax = *std::max_element(p.r.begin(), p.r.end());
  Real rmin = *std::min_element(p.r.begin(), p.r.end());
  // Cells at least one largest diameter wide: a disk meets every disk it can overlap in its own
  // and the 8 neighbouring cells (all of them when the cell is narrower than three).
  const int nx = std::max(1, static_cast<int>(std::floor(p.Lx / (2 * rmax)))), ny = std::max(1, static_cast<int>(std::floor(p.Ly / (2 * rmax))));
  std::vector<std::vector<std::uint32_t>> bins(static_cast<std::size_t>(nx) * ny);
  auto wrap = [](Real u, Real L) { return u - L * std::floor(u / L); };
  std::vector<Vec3> v(n, Vec3::Zero()), f(n, Vec3::Zero());
  const std::vector<Real> mass(n, 1.0);
  Real deepest = 0.0;  // the deepest relative overlap of the last force evaluation
  auto forces = [&]() {
    for (auto& b : bins) b.clear();
    for (std::uint32_t i = 0; i < n; ++i) {
      p.c[i].x() = wrap(p.c[i].x(), p.Lx);
      p.c[i].y() = wrap(p.c[i].y(), p.Ly);
      const int cx = std::min(nx - 1, static_cast<int>(p.c[i].x() / p.Lx * nx)), cy = std::min(ny - 1, static_cast<int>(p.c[i].y() / p.Ly * ny));
      bins[static_cast<std::size_t>(cy) * nx + cx].push_back(i);
    }
    for (auto& fi : f) fi.setZero();
    deepest = 0.0;
    std::vector<int> cells;
    for (int cy = 0; cy < ny; ++cy)
      for (int cx = 0; cx < nx; ++cx) {
        cells.clear();
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int c = ((cy + dy + ny) % ny) * nx + (cx + dx + nx) % nx;
            if (std::find(cells.begin(), cells.end(), c) == cells.end()) cells.push_back(c);
          }
        for (std::uint32_t i : bins[static_cast<std::size_t>(cy) * nx + cx])
          for (int c : cells)
            for (std::uint32_t j : bins[static_cast<std::size_t>(c)]) {
              if (j <= i) continue;
              Vec3 d = p.c[j] - p.c[i];
              d.x() -= p.Lx * std::round(d.x() / p.Lx);
              d.y() -= p.Ly * std::round(d.y() / p.Ly);
              const Real dist = d.norm(), overlap = p.r[i] + p.r[j] - dist;
              if (overlap <= 0 || !(dist > 0)) continue;
              deepest = std::max(deepest, overlap / std::min(p.r[i], p.r[j]));
              const Vec3 push = (overlap / rmin) * d / dist;  // stiffness 1 per smallest radius of overlap
              f[i] -= push;
              f[j] += push;
            }
      }
  };
  // FIRE in units of the smallest radius: force tolerance a tenth of the overlap tolerance,
  // repeated until the deepest overlap is below it (a relaxed state can hold small overlaps in
  // balance only where the disks are jammed).
  const Real dt_max = 0.2 * std::sqrt(rmin);  // mass 1, stiffness 1 / rmin
  while (p.iterations < max_iterations) {
    const FireResult res = fire_relax(p.c, v, f, mass, dt_max, 0.1 * tol, std::min(max_iterations - p.iterations, 20000), forces, [] { return true; });
    p.iterations += std::max(1, res.iterations);
    forces();
    if (deepest < tol) break;
  }
  forces();
  p.max_overlap = deepest;
  p.converged = deepest < tol;
}

DiskPacking pack_parent(const BetaSizeDistribution& psd, Real side, Real psi0, Rng& rng, Real tol, int max_iterations) {
  DiskPacking p;
  const Real target = psi0 * side * side;
  Real area = 0.0;
  while (area < target) {
    const Real r = psd.draw(rng);
    p.r.push_back(r);
    area += kPi * r * r;
  }
  p.Lx = p.Ly = std::sqrt(area / psi0);
  for (std::size_t i = 0; i < p.r.size(); ++i) p.c.emplace_back(rng.uniform(0.0, p.Lx), rng.uniform(0.0, p.Ly), 0.0);
  relax_overlaps(p, tol, max_iterations);
  return p;
}

SveSelection select_sves(const DiskPacking& parent, Real l, int samples, Rng& rng) {
  SveSelection s;
  s.parent_psi = parent.packing_fraction();
  std::vector<SveWindow> all;
  for (int k = 0; k < samples; ++k) {
    SveWindow w;
    w.origin = Vec3(rng.uniform(0.0, parent.Lx), rng.uniform(0.0, parent.Ly), 0.0);
    Real a = 0.0;
    for (std::size_t i = 0; i < parent.c.size(); ++i) {
      const Real dx = parent.c[i].x() - w.origin.x() - parent.Lx * std::floor((parent.c[i].x() - w.origin.x()) / parent.Lx);
      const Real dy = parent.c[i].y() - w.origin.y() - parent.Ly * std::floor((parent.c[i].y() - w.origin.y()) / parent.Ly);
      if (dx < l && dy < l) {
        w.members.push_back(i);
        a += kPi * parent.r[i] * parent.r[i];
      }
    }
    w.psi = a / (l * l);
    all.push_back(std::move(w));
  }
  s.sampled = all.size();
  Real sum = 0, sum2 = 0;
  for (const SveWindow& w : all) sum += w.psi;
  s.mean_psi = all.empty() ? 0.0 : sum / all.size();
  for (const SveWindow& w : all) sum2 += (w.psi - s.mean_psi) * (w.psi - s.mean_psi);
  s.sd_psi = all.size() > 1 ? std::sqrt(sum2 / (all.size() - 1)) : 0.0;
  for (SveWindow& w : all)
    if (std::abs(w.psi - s.parent_psi) <= s.sd_psi && !w.members.empty()) s.kept.push_back(std::move(w));
  std::stable_sort(s.kept.begin(), s.kept.end(), [&](const SveWindow& a, const SveWindow& b) {
    return std::abs(a.psi - s.parent_psi) < std::abs(b.psi - s.parent_psi);
  });
  return s;
}

DiskPacking sve_from_window(const DiskPacking& parent, const SveWindow& w, Real l, Real tol, int max_iterations) {
  DiskPacking p;
  p.Lx = p.Ly = l;
  for (std::size_t i : w.members) {
    const Real dx = parent.c[i].x() - w.origin.x() - parent.Lx * std::floor((parent.c[i].x() - w.origin.x()) / parent.Lx);
    const Real dy = parent.c[i].y() - w.origin.y() - parent.Ly * std::floor((parent.c[i].y() - w.origin.y()) / parent.Ly);
    p.c.emplace_back(dx, dy, 0.0);
    p.r.push_back(parent.r[i]);
  }
  relax_overlaps(p, tol, max_iterations);
  return p;
}

}  // namespace grainlab
