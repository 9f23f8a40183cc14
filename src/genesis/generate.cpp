#include "genesis/generate.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "core/error.hpp"

namespace grainlab {

namespace {

Real draw_diameter(const CloudSpec& s, Rng& rng) {
  Real d;
  if (s.distribution == "gaussian") {
    const Real mean = 0.5 * (s.diameter_lo + s.diameter_up);
    const Real sd = (s.diameter_up - s.diameter_lo) / 6.0;
    do {
      d = mean + sd * rng.normal();
    } while (sd > 0 && (d < s.diameter_lo || d > s.diameter_up));
    if (sd == 0) d = mean;
  } else {
    d = rng.uniform(s.diameter_lo, s.diameter_up);
  }
  return d * s.diameter_mult;
}

}  // namespace

std::vector<Grain> random_cloud(const CloudSpec& spec, int dim, const Box& box, Rng& rng) {
  const std::size_t n = static_cast<std::size_t>(spec.count);
  std::vector<Real> radius(n);
  for (auto& r : radius) r = 0.5 * draw_diameter(spec, rng);
  std::stable_sort(radius.begin(), radius.end(), std::greater<Real>());
  const Real rmax = radius.empty() ? 0.0 : radius.front();

  // Hash grid of placed grains, cell = largest diameter: overlaps can only be with the 3^dim
  // surrounding cells. Periodic axes of the domain wrap when the region spans them.
  const Vec3 lo = spec.region_lo, hi = spec.region_hi;
  const Real cell = 2.0 * rmax;
  std::array<long, 3> nc{1, 1, 1};
  for (int a = 0; a < dim; ++a) nc[a] = std::max<long>(1, static_cast<long>(std::floor((hi[a] - lo[a]) / cell)));
  std::array<bool, 3> wrap{false, false, false};
  for (int a = 0; a < dim; ++a)
    wrap[a] = box.periodic[a] && std::abs(lo[a] - box.lo[a]) < 1e-12 * (1 + std::abs(box.lo[a])) &&
              std::abs(hi[a] - box.hi[a]) < 1e-12 * (1 + std::abs(box.hi[a])) && nc[a] >= 3;
  const Vec3 span = hi - lo;
  auto cell_of = [&](const Vec3& x, int a) {
    return std::clamp<long>(static_cast<long>(std::floor((x[a] - lo[a]) / (span[a] / nc[a]))), 0, nc[a] - 1);
  };
  std::unordered_map<long, std::vector<std::uint32_t>> grid;
  auto key = [&](long cx, long cy, long cz) { return (cz * nc[1] + cy) * nc[0] + cx; };

  std::vector<Grain> out;
  out.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Real r = radius[k];
    bool placed = false;
    for (std::int64_t attempt = 0; attempt < spec.attempts && !placed; ++attempt) {
      Vec3 x = Vec3::Zero();
      for (int a = 0; a < dim; ++a) {
        // Whole grains inside the region, unless the axis wraps.
        x[a] = wrap[a] ? rng.uniform(lo[a], hi[a]) : rng.uniform(lo[a] + r, hi[a] - r);
      }
      const long c0 = cell_of(x, 0), c1 = cell_of(x, 1), c2 = dim == 3 ? cell_of(x, 2) : 0;
      bool ok = true;
      for (long dz = (dim == 3 ? -1 : 0); dz <= (dim == 3 ? 1 : 0) && ok; ++dz)
        for (long dy = -1; dy <= 1 && ok; ++dy)
          for (long dx = -1; dx <= 1 && ok; ++dx) {
            long c[3] = {c0 + dx, c1 + dy, c2 + dz};
            Vec3 shift = Vec3::Zero();
            bool skip = false;
            for (int a = 0; a < dim; ++a) {
              if (c[a] < 0 || c[a] >= nc[a]) {
                if (!wrap[a]) {
                  skip = true;
                  break;
                }
                const long s = c[a] < 0 ? -1 : 1;
                c[a] -= s * nc[a];
                shift[a] = s * span[a];
              }
            }
            if (skip) continue;
            auto it = grid.find(key(c[0], c[1], c[2]));
            if (it == grid.end()) continue;
            for (std::uint32_t q : it->second) {
              const Real rr = r + out[q].r;
              if ((out[q].x + shift - x).squaredNorm() < rr * rr) {
                ok = false;
                break;
              }
            }
          }
      if (ok) {
        grid[key(c0, c1, c2)].push_back(static_cast<std::uint32_t>(out.size()));
        out.push_back({x, r});
        placed = true;
      }
    }
    if (!placed) {
      Real vol = 0.0;
      for (const Grain& g : out) vol += grain_volume(g.r, dim);
      Real region = 1.0;
      for (int a = 0; a < dim; ++a) region *= span[a];
      Diagnostic d;
      d.key = "particles.cloud.count";
      d.value = std::to_string(spec.count);
      d.message = fmt::format(
          "only {} of {} grains fit in the region after {} attempts each (solid fraction reached {:.3f}); random "
          "placement jams near 0.38 in 3D and 0.55 in 2D: enlarge region_lo/region_hi or lower the count",
          out.size(), n, spec.attempts, vol / region);
      throw InputError(d);
    }
  }
  return out;
}

std::vector<Grain> lattice_grains(const LatticeSpec& s, int dim, Rng& rng) {
  std::vector<Grain> out;
  const Real h = s.spacing;
  auto jitter = [&](Vec3 x) {
    if (s.jitter > 0)
      for (int a = 0; a < dim; ++a) x[a] += rng.uniform(-s.jitter, s.jitter) * h;
    return x;
  };
  if (s.kind == "square" || s.kind == "hexagonal") {
    const bool hex = s.kind == "hexagonal";
    const Real dy = hex ? h * std::sqrt(3.0) / 2.0 : h;
    for (int j = 0; j < s.counts[1]; ++j)
      for (int i = 0; i < s.counts[0]; ++i) {
        const Real off = hex && (j % 2) ? 0.5 * h : 0.0;
        out.push_back({jitter(s.origin + Vec3(i * h + off, j * dy, 0.0)), s.radius});
      }
  } else if (s.kind == "cubic") {
    for (int k = 0; k < s.counts[2]; ++k)
      for (int j = 0; j < s.counts[1]; ++j)
        for (int i = 0; i < s.counts[0]; ++i) out.push_back({jitter(s.origin + Vec3(i, j, k) * h), s.radius});
  } else if (s.kind == "fcc") {
    const Real a = h * std::sqrt(2.0);
    const Vec3 basis[4] = {Vec3(0, 0, 0), Vec3(0.5, 0.5, 0), Vec3(0.5, 0, 0.5), Vec3(0, 0.5, 0.5)};
    for (int k = 0; k < s.counts[2]; ++k)
      for (int j = 0; j < s.counts[1]; ++j)
        for (int i = 0; i < s.counts[0]; ++i)
          for (const Vec3& b : basis) out.push_back({jitter(s.origin + (Vec3(i, j, k) + b) * a), s.radius});
  }
  return out;
}

System dense_cubic_packing(int side, Real d, std::uint64_t seed) {
  System sys;
  sys.dim = 3;
  const Real h = 0.99 * d;
  sys.box.lo = Vec3::Zero();
  sys.box.hi = Vec3::Constant(side * h);
  sys.box.periodic = {true, true, true};
  Rng rng(seed);
  Gid id = 0;
  for (int k = 0; k < side; ++k)
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        Vec3 x = (Vec3(i, j, k) + Vec3::Constant(0.5)) * h;
        for (int a = 0; a < 3; ++a) x[a] += rng.uniform(-0.05, 0.05) * h;
        sys.particles.add(id++, x, 0.5 * d, 2650.0, 3);
      }
  sys.set_linear({1e8, 1.5, 0.5, 0.0, 0.0});
  sys.integration.local_damping = 0.7;
  sys.neighbor.skin = 0.1 * d;
  sys.neighbor.sort_every = 20;
  sys.build_neighbors();
  sys.integration.dt = sys.safe_time_step(0.2);
  return sys;
}

System make_system(const Scenario& sc) {
  System sys;
  sys.dim = sc.dim;
  sys.box = sc.box;
  sys.walls = sc.walls;
  sys.set_linear(sc.contact);
  sys.integration.dt = sc.dt;
  sys.integration.local_damping = sc.local_damping;
  sys.integration.gravity = sc.gravity;

  Rng rng(sc.seed);
  struct Source {
    Vec3 x, v, w;
    Real r;
    std::uint8_t fix;
  };
  std::vector<Source> all;
  for (const ParticleSpec& p : sc.list) {
    std::uint8_t fix = (p.fix_velocity ? kFixVelocity : kFixNone) | (p.fix_spin ? kFixSpin : kFixNone);
    all.push_back({p.position, p.velocity, p.angular_velocity, p.radius, fix});
  }
  auto add_random = [&](const std::vector<Grain>& grains, Real vsd) {
    for (const Grain& g : grains) {
      Vec3 v = Vec3::Zero();
      if (vsd > 0)
        for (int a = 0; a < sc.dim; ++a) v[a] = vsd * rng.normal();
      all.push_back({g.x, v, Vec3::Zero(), g.r, kFixNone});
    }
  };
  if (sc.lattice) add_random(lattice_grains(*sc.lattice, sc.dim, rng), sc.lattice->velocity_sd);
  if (sc.cloud) add_random(random_cloud(*sc.cloud, sc.dim, sc.box, rng), sc.cloud->velocity_sd);

  // Density: grain density, or bulk density over the domain (cm_densityCode, seed 000 Table 1).
  Real rho = sc.density;
  if (sc.density_code == "bulk") {
    Real vg = 0.0;
    for (const Source& s : all) vg += grain_volume(s.r, sc.dim);
    rho = sc.density * sc.box.volume() / vg;
  }
  Gid id = 0;
  for (const Source& s : all) {
    const std::size_t i = sys.particles.add(id++, s.x, s.r, rho, sc.dim);
    sys.particles.v[i] = s.v;
    sys.particles.w[i] = s.w;
    sys.particles.fix[i] = s.fix;
  }
  Real dsum = 0.0;
  for (Real r : sys.particles.radius) dsum += 2.0 * r;
  const Real dmean = all.empty() ? 1.0 : dsum / static_cast<Real>(all.size());
  sys.neighbor.skin = sc.skin * dmean;
  sys.neighbor.sort_every = sc.sort_every;
  return sys;
}

}  // namespace grainlab
