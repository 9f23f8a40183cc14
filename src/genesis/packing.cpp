#include "genesis/packing.hpp"

#include <algorithm>
#include <cmath>

#include "core/parallel.hpp"
#include "model/box.hpp"
#include "neighbor/cell_grid.hpp"
#include "neighbor/pair_list.hpp"

namespace grainlab {

namespace {
// Particles per chunk of the relaxation's passes, shared out by ChunkSchedule (core/parallel.hpp)
// as the engine's are: a thread's own range first, then the back of the others'.
constexpr std::size_t kPassChunk = 2048;
}  // namespace

Packing pack_spheres(const PackingOptions& opt, Rng& rng) {
  Packing out;
  const std::size_t n = opt.count;
  const Real d = opt.diameter;
  const Real L = std::cbrt(static_cast<Real>(n) * kPi * d * d * d / (6.0 * opt.volume_fraction));
  out.box_length = L;
  Box box;
  box.dim = 3;
  box.lo = Vec3::Zero();
  box.hi = Vec3::Constant(L);
  box.periodic = {true, true, true};
  std::vector<Vec3> x(n), v(n, Vec3::Zero()), f(n, Vec3::Zero());
  for (auto& xi : x) xi = Vec3(rng.uniform(0, L), rng.uniform(0, L), rng.uniform(0, L));
  // Morton order of cells of about one diameter: partners near in space are near in memory, so
  // the relaxation (and the specimen made from it) walks memory in order. Particles move less
  // than a diameter while packing, so the order holds.
  {
    const int cells = std::max(1, std::min(1023, static_cast<int>(L / d)));
    const Real h = L / cells;
    std::vector<std::pair<std::uint64_t, Vec3>> keyed(n);
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t c[3];
      for (int a = 0; a < 3; ++a) c[a] = static_cast<std::uint32_t>(std::min(cells - 1, static_cast<int>(x[i][a] / h)));
      keyed[i] = {(static_cast<std::uint64_t>(morton3(c[0], c[1], c[2])) << 32) | i, x[i]};
    }
    std::sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t i = 0; i < n; ++i) x[i] = keyed[i].second;
  }
  if (n < 2) {
    out.x = x;
    out.converged = true;
    return out;
  }
  const std::vector<Real> radius(n, 0.5 * d);
  const Real skin = 0.3 * d;
  CellGrid grid;
  PairList list;
  std::vector<Vec3> x_build;
  Vec3 shifts[27];
  image_shifts(box, shifts);

  const bool small = L < 3.0 * (d + skin);  // too few cells: search all pairs and images
  auto wrap_and_build = [&] {
    for (auto& xi : x)
      for (int a = 0; a < 3; ++a) xi[a] -= L * std::floor(xi[a] / L);
    if (small) {
      list.assign(n, brute_force_pairs(x, radius, box, skin));
    } else {
      grid.build(x, box, d + skin);
      list.build(x, radius, box, grid, skin);
    }
    x_build = x;
  };
  // The force on the owner i of a pair at dv = x_j + shift - x_i, and its overlap (d - r, 0 apart).
  auto repulsion = [d](const Vec3& dv, Real& o) -> Vec3 {
    const Real r2 = dv.squaredNorm();
    const bool touching = r2 < d * d;
    const Real r = std::sqrt(r2);
    o = touching ? d - r : 0.0;
    return -(touching ? o / r : 0.0) * dv;
  };
  // Harmonic repulsion: one force per pair, every pair written (zero apart), then each
  // particle's sum over its own and its reverse pairs in a fixed order. Returns the largest net
  // force and the largest overlap, all the relaxation tests; the mean overlap and the pressure
  // are summed once, at the end.
  std::vector<Vec3> fp;
  auto forces = [&](Real& fmax, Real& omax) {
    fp.resize(list.pairs());
    omax = 0;
    ChunkSchedule pairs(n, kPassChunk);
#pragma omp parallel reduction(max : omax) if (n >= kParallelMin)
    for (std::size_t i : pairs.items()) {
      Real o;
      for (std::uint32_t p = list.start[i]; p < list.start[i + 1]; ++p) {
        fp[p] = repulsion(x[list.j[p]] + shifts[list.image[p]] - x[i], o);
        omax = std::max(omax, o / d);
      }
    }
    fmax = 0;
    ChunkSchedule sums(n, kPassChunk);
#pragma omp parallel reduction(max : fmax) if (n >= kParallelMin)
    for (std::size_t i : sums.items()) {
      Vec3 fi = Vec3::Zero();
      for (std::uint32_t p = list.start[i]; p < list.start[i + 1]; ++p) fi += fp[p];
      for (std::uint32_t k = list.rstart[i]; k < list.rstart[i + 1]; ++k) fi -= fp[list.rpair[k]];
      f[i] = fi;
      fmax = std::max(fmax, fi.norm());
    }
  };
  // The mean overlap of the overlapping pairs and the virial sum (o r) of the repulsion.
  auto overlap_stats = [&](Real& omean, Real& virial) {
    Real osum = 0;
    std::size_t on = 0;
    virial = 0;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::uint32_t p = list.start[i]; p < list.start[i + 1]; ++p) {
        const Real r2 = (x[list.j[p]] + shifts[list.image[p]] - x[i]).squaredNorm();
        if (r2 >= d * d) continue;  // the force loop's test
        const Real r = std::sqrt(r2);
        if (r >= d) continue;
        osum += (d - r) / d;
        virial += (d - r) * r;
        ++on;
      }
    }
    omean = on ? osum / on : 0.0;
  };

  // FIRE parameters (Bitzek et al., PRL 97, 170201): unit masses and stiffness.
  const Real dt_max = 0.1, f_inc = 1.1, f_dec = 0.5, alpha0 = 0.1, f_alpha = 0.99;
  const int n_min = 5;
  Real dt = 0.02, alpha = alpha0;
  int since_negative = 0;
  wrap_and_build();
  Real fmax, omax;
  forces(fmax, omax);
  int it = 0;
  for (; it < opt.max_iterations; ++it) {
    if (omax < opt.overlap_tolerance || fmax < opt.force_tolerance) {
      out.converged = true;
      break;
    }
    // FIRE mixing with the synchronous velocities, then a velocity Verlet step. Sums in fixed
    // blocks (deterministic_sum) so the packing is the same for any number of threads.
    const Real power = deterministic_sum(n, 0.0, [&](std::size_t i) { return f[i].dot(v[i]); });
    const Real vnorm2 = deterministic_sum(n, 0.0, [&](std::size_t i) { return v[i].squaredNorm(); });
    const Real fnorm2 = deterministic_sum(n, 0.0, [&](std::size_t i) { return f[i].squaredNorm(); });
    const Real scale = fnorm2 > 0 ? std::sqrt(vnorm2 / fnorm2) : 0.0;
    if (power > 0) {
      ChunkSchedule mix(n, kPassChunk);
#pragma omp parallel if (n >= kParallelMin)
      for (std::size_t i : mix.items()) v[i] = (1 - alpha) * v[i] + alpha * scale * f[i];
      if (++since_negative > n_min) {
        dt = std::min(dt * f_inc, dt_max);
        alpha *= f_alpha;
      }
    } else {
      for (auto& vi : v) vi.setZero();
      dt *= f_dec;
      alpha = alpha0;
      since_negative = 0;
    }
    Real disp2 = 0;
    const Real cap = 0.1 * d;
    ChunkSchedule drift(n, kPassChunk);
#pragma omp parallel reduction(max : disp2) if (n >= kParallelMin)
    for (std::size_t i : drift.items()) {
      v[i] += 0.5 * dt * f[i];
      const Vec3 step = dt * v[i];
      // Cap the displacement of a step (the first steps start from heavy overlaps).
      const Real sn = step.norm();
      x[i] += sn > cap ? Vec3(step * (cap / sn)) : step;
      disp2 = std::max(disp2, (x[i] - x_build[i]).squaredNorm());
    }
    if (2.0 * std::sqrt(disp2) > skin) wrap_and_build();
    forces(fmax, omax);
    ChunkSchedule kick(n, kPassChunk);
#pragma omp parallel if (n >= kParallelMin)
    for (std::size_t i : kick.items()) v[i] += 0.5 * dt * f[i];
  }
  Real omean, virial;
  overlap_stats(omean, virial);
  for (auto& xi : x)
    for (int a = 0; a < 3; ++a) xi[a] -= L * std::floor(xi[a] / L);
  out.x = std::move(x);
  out.max_overlap = omax;
  out.mean_overlap = omean;
  out.pressure = virial / (3.0 * L * L * L);
  out.iterations = it;
  out.max_force = fmax;
  return out;
}

}  // namespace grainlab
