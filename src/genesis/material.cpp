#include "genesis/material.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_map>

#include "core/error.hpp"
#include "core/memory.hpp"
#include "core/rng.hpp"

namespace grainlab {

const char* material_type_name(MaterialType t) {
  switch (t) {
    case MaterialType::Linear: return "linear";
    case MaterialType::ContactBonded: return "contact-bonded";
    case MaterialType::ParallelBonded: return "parallel-bonded";
    case MaterialType::SoftBonded: return "soft-bonded";
    case MaterialType::FlatJointed: return "flat-jointed";
  }
  return "?";
}

namespace {

// ------------------------------------------------------------------------------------ vessel

// The vessel's walls and how they group for the servo: cuboid x, y, z pairs (2D: x, y); cylinder
// radial and z; sphere radial.
struct Vessel {
  const VesselSpec& spec;
  int dim;
  bool periodic() const { return spec.type == 1; }
  int shape() const { return dim == 2 ? 0 : spec.shape; }
  std::vector<int> group;  // per wall
  int groups = 0;
};

Vec3 nominal_size(const VesselSpec& v, int dim) {
  if (dim == 2) return Vec3(v.W, v.H, 1.0);
  if (v.shape == 1) return Vec3(v.W, v.W, v.H);
  if (v.shape == 2) return Vec3(v.H, v.H, v.H);
  return Vec3(v.W, v.D, v.H);
}

Real vessel_volume(int shape, const Vec3& s, int dim) {
  if (dim == 2) return s.x() * s.y();
  if (shape == 1) return 0.25 * kPi * s.x() * s.x() * s.z();
  if (shape == 2) return kPi / 6.0 * s.x() * s.x() * s.x();
  return s.x() * s.y() * s.z();
}

void make_walls(System& sys, Vessel& ves, const WallMaterial& wm) {
  const Vec3 s = nominal_size(ves.spec, ves.dim);
  auto plane = [&](const Vec3& p, const Vec3& n, int g, const char* name) {
    sys.walls.push_back(Wall::plane(name, static_cast<Gid>(sys.walls.size()), p, n, wm));
    ves.group.push_back(g);
  };
  const int shape = ves.shape();
  if (shape == 0) {
    const char* names[3][2] = {{"x-", "x+"}, {"y-", "y+"}, {"z-", "z+"}};
    for (int a = 0; a < ves.dim; ++a) {
      Vec3 e = Vec3::Zero();
      e[a] = 1.0;
      plane(-0.5 * s[a] * e, e, a, names[a][0]);
      plane(0.5 * s[a] * e, -e, a, names[a][1]);
    }
    ves.groups = ves.dim;
  } else if (shape == 1) {
    Wall c;
    c.name = "cylinder";
    c.gid = 0;
    c.type = WallType::Cylinder;
    c.axis = Vec3::UnitZ();
    c.point = Vec3(0, 0, -0.5 * ves.spec.expand * s.z());
    c.height = ves.spec.expand * s.z();
    c.radius = 0.5 * s.x();
    c.material = wm;
    sys.walls.push_back(c);
    ves.group.push_back(0);
    plane(Vec3(0, 0, -0.5 * s.z()), Vec3::UnitZ(), 1, "z-");
    plane(Vec3(0, 0, 0.5 * s.z()), -Vec3::UnitZ(), 1, "z+");
    ves.groups = 2;
  } else {
    Wall sp;
    sp.name = "sphere";
    sp.gid = 0;
    sp.type = WallType::Sphere;
    sp.point = Vec3::Zero();
    sp.radius = 0.5 * s.x();
    sp.material = wm;
    sys.walls.push_back(sp);
    ves.group.push_back(0);
    ves.groups = 1;
  }
}

// Current vessel size from the walls (or the periodic box).
Vec3 current_size(const System& sys, const Vessel& ves) {
  if (ves.periodic()) {
    Vec3 s = sys.box.length();
    if (ves.dim == 2) s.z() = 1.0;
    return s;
  }
  const auto& W = sys.walls;
  const int shape = ves.shape();
  if (shape == 0) {
    Vec3 s(1, 1, 1);
    for (int a = 0; a < ves.dim; ++a) s[a] = W[2 * a + 1].point[a] - W[2 * a].point[a];
    return s;
  }
  if (shape == 1) return Vec3(2 * W[0].radius, 2 * W[0].radius, W[2].point.z() - W[1].point.z());
  return Vec3(2 * W[0].radius, 2 * W[0].radius, 2 * W[0].radius);
}

// Area over which the walls of group g carry the material's stress, for the current size.
Real group_area(const Vessel& ves, int g, const Vec3& s) {
  if (ves.dim == 2) return g == 0 ? s.y() : s.x();  // unit thickness
  const int shape = ves.shape();
  if (shape == 0) return g == 0 ? s.y() * s.z() : g == 1 ? s.x() * s.z() : s.x() * s.y();
  if (shape == 1) return g == 0 ? kPi * s.x() * s.z() : 0.25 * kPi * s.x() * s.x();
  return kPi * s.x() * s.x();
}

// Compressive stress on each wall group: sum of normal contact forces over area (per wall).
std::vector<Real> group_stress(const System& sys, const Vessel& ves, std::vector<int>* contacts = nullptr) {
  std::vector<Real> fsum(ves.groups, 0.0);
  std::vector<int> walls_in(ves.groups, 0), nc(ves.groups, 0);
  const auto& wc = sys.wall_contacts();
  for (std::size_t w = 0; w < sys.walls.size(); ++w) {
    const int g = ves.group[w];
    ++walls_in[g];
    if (w >= wc.size()) continue;
    for (std::size_t e = 0; e < wc[w].idx.size(); ++e)
      if (wc[w].active[e]) {
        fsum[g] += wc[w].fn[e];
        ++nc[g];
      }
  }
  const Vec3 s = current_size(sys, ves);
  std::vector<Real> out(ves.groups);
  for (int g = 0; g < ves.groups; ++g) out[g] = fsum[g] / (group_area(ves, g, s) * walls_in[g]);
  if (contacts) *contacts = nc;
  return out;
}

// Mean of the axis stresses (compression positive).
Real mean_of_groups(const Vessel& ves, const std::vector<Real>& g) {
  if (ves.dim == 2) return 0.5 * (g[0] + g[1]);
  const int shape = ves.shape();
  if (shape == 0) return (g[0] + g[1] + g[2]) / 3.0;
  if (shape == 1) return (2.0 * g[0] + g[1]) / 3.0;
  return g[0];
}

// Per-axis compressive stresses of the material (periodic: from the box virial).
std::vector<Real> axis_stress(const System& sys, const Vessel& ves) {
  if (ves.periodic()) {
    const Mat3 st = sys.stress();
    std::vector<Real> out(ves.dim);
    for (int a = 0; a < ves.dim; ++a) out[a] = -st(a, a);
    return out;
  }
  return group_stress(sys, ves);
}

Real pressure_of(const System& sys, const Vessel& ves) {
  const std::vector<Real> s = axis_stress(sys, ves);
  if (ves.periodic()) {
    Real sum = 0.0;
    for (Real v : s) sum += v;
    return sum / ves.dim;
  }
  return mean_of_groups(ves, s);
}

Vec3 stress_vector(const System& sys, const Vessel& ves) {
  const std::vector<Real> s = axis_stress(sys, ves);
  Vec3 out = Vec3::Zero();
  for (std::size_t k = 0; k < s.size() && k < 3; ++k) out[static_cast<int>(k)] = s[k];
  return out;
}

// ------------------------------------------------------------------------------------ cloud

Real draw_diameter(const SizeDistribution& d, Rng& rng) {
  if (d.type == 1) {
    const Real mean = 0.5 * (d.d_lo + d.d_up), sd = (d.d_up - d.d_lo) / 6.0;
    if (sd <= 0) return mean;
    Real x;
    do {
      x = mean + sd * rng.normal();
    } while (x < d.d_lo || x > d.d_up);
    return x;
  }
  return rng.uniform(d.d_lo, d.d_up);
}

struct CloudGrain {
  Vec3 x;
  Real r;  // final radius
};

// Radii filling (1 - n_c) of the vessel volume, distribution by distribution (volume fractions),
// largest first. Refused (InputError) as soon as the count passes what this machine's memory
// holds at the genesis peak per grain, before the grains are made.
std::vector<Real> cloud_radii(const MaterialSpec& m, Real solid_volume, int dim, Rng& rng) {
  std::vector<Real> radii;
  const double per_grain = genesis_bytes_per_grain(m.type);
  const double cap = max_items_in_memory(per_grain);
  Real drawn = 0.0;
  for (const SizeDistribution& d : m.gsd) {
    const Real target = d.vfrac * solid_volume;
    Real vol = 0.0;
    while (true) {
      const Real r = 0.5 * draw_diameter(d, rng) * m.d_mult;
      const Real v = grain_volume(r, dim);
      if (vol + v > target && (vol + v - target) > (target - vol)) break;  // the closer total
      radii.push_back(r);
      vol += v;
      drawn += v;
      if (cap > 0 && static_cast<double>(radii.size()) > cap) {
        // The whole cloud, at the mean grain volume drawn so far.
        const double estimate = static_cast<double>(radii.size()) * solid_volume / drawn;
        refuse_beyond_memory(Diagnostic{"", 0, 0, "vessel.mv_W", "", ""}, estimate, per_grain,
                             "the vessel and grain sizes give a cloud whose grains",
                             "the peak of a genesis measured here; enlarge cm_Dlo/cm_Dup or cm_Dmult, or shrink the vessel");
      }
      if (vol >= target) break;
    }
  }
  std::stable_sort(radii.begin(), radii.end(), std::greater<Real>());
  return radii;
}

}  // namespace

double genesis_bytes_per_grain(MaterialType t) { return t == MaterialType::FlatJointed ? 8.0e3 : 6.0e3; }

std::size_t genesis_grain_count(const GenesisSpec& spec, int dim) {
  Rng rng(spec.packing.seed);
  const Real v_vessel = vessel_volume(dim == 2 ? 0 : spec.vessel.shape, nominal_size(spec.vessel, dim), dim);
  return cloud_radii(spec.material, (1.0 - spec.packing.nc) * v_vessel, dim, rng).size();
}

namespace {

bool inside_vessel(const Vec3& x, Real rho, int shape, const Vec3& s, int dim, bool periodic) {
  if (periodic) return true;
  if (dim == 2 || shape == 0) {
    for (int a = 0; a < dim; ++a)
      if (std::abs(x[a]) > 0.5 * s[a] - rho) return false;
    return true;
  }
  if (shape == 1) return std::hypot(x.x(), x.y()) <= 0.5 * s.x() - rho && std::abs(x.z()) <= 0.5 * s.z() - rho;
  return x.norm() <= 0.5 * s.x() - rho;
}

// Random non-overlapping placement of the grains at radius `scale` x r (random sequential
// addition with a hash grid).
std::vector<CloudGrain> place_cloud(const std::vector<Real>& radii, Real scale, const Vessel& ves, Rng& rng,
                                    const std::string& file) {
  const int dim = ves.dim;
  const Vec3 s = nominal_size(ves.spec, dim);
  const bool per = ves.periodic();
  const Real rmax = radii.empty() ? 0.0 : scale * radii.front();
  const Real cell = std::max<Real>(2.0 * rmax, 1e-300);
  std::array<long, 3> nc{1, 1, 1};
  for (int a = 0; a < dim; ++a) nc[a] = std::max<long>(1, static_cast<long>(std::floor(s[a] / cell)));
  auto coord = [&](Real x, int a) {
    return std::clamp<long>(static_cast<long>(std::floor((x + 0.5 * s[a]) / s[a] * nc[a])), 0, nc[a] - 1);
  };
  auto key = [&](long cx, long cy, long cz) { return (cz * nc[1] + cy) * nc[0] + cx; };
  std::unordered_map<long, std::vector<std::uint32_t>> grid;
  std::vector<CloudGrain> out;
  out.reserve(radii.size());
  for (Real r : radii) {
    const Real rho = scale * r;
    bool placed = false;
    for (int attempt = 0; attempt < 20000 && !placed; ++attempt) {
      Vec3 x = Vec3::Zero();
      for (int a = 0; a < dim; ++a) x[a] = rng.uniform(-0.5 * s[a], 0.5 * s[a]);
      if (!inside_vessel(x, rho, ves.shape(), s, dim, per)) continue;
      const long c[3] = {coord(x[0], 0), dim > 1 ? coord(x[1], 1) : 0, dim > 2 ? coord(x[2], 2) : 0};
      bool ok = true;
      for (int dz = (dim == 3 ? -1 : 0); dz <= (dim == 3 ? 1 : 0) && ok; ++dz)
        for (int dy = -1; dy <= 1 && ok; ++dy)
          for (int dx = -1; dx <= 1 && ok; ++dx) {
            long q[3] = {c[0] + dx, c[1] + dy, c[2] + dz};
            bool skip = false;
            for (int a = 0; a < dim; ++a) {
              if (q[a] < 0 || q[a] >= nc[a]) {
                if (per) q[a] = (q[a] + nc[a]) % nc[a];
                else skip = true;
              }
            }
            if (skip) continue;
            auto it = grid.find(key(q[0], q[1], q[2]));
            if (it == grid.end()) continue;
            for (std::uint32_t k : it->second) {
              Vec3 d = out[k].x - x;
              if (per)
                for (int a = 0; a < dim; ++a) d[a] -= s[a] * std::round(d[a] / s[a]);
              const Real sum = scale * out[k].r + rho;
              if (d.squaredNorm() < sum * sum) {
                ok = false;
                break;
              }
            }
          }
      if (!ok) continue;
      grid[key(c[0], c[1], c[2])].push_back(static_cast<std::uint32_t>(out.size()));
      out.push_back({x, r});
      placed = true;
    }
    if (!placed)
      throw InputError(Diagnostic{file, 0, 0, "packing.pk_nc", "",
                                  fmt::format("the grain cloud does not fit in the vessel ({} of {} grains placed); "
                                              "raise pk_nc or enlarge the vessel",
                                              out.size(), radii.size())});
  }
  return out;
}

// ------------------------------------------------------------------------------------ stepping

struct Stepper {
  System& sys;
  const GenesisSpec& spec;
  std::int64_t sample_every;
  const std::function<void(const GenesisSample&, const System&)>& sample;
  const Vessel& ves;
  GenesisLoop& L;
  GenesisControl* control = nullptr;
  bool sampled = false;  // a history sample since the last safe point

  void retime() {
    const Real dt = sys.safe_time_step(spec.safety);
    if (std::isfinite(dt) && dt > 0) sys.integration.dt = dt;
  }
  void report(const std::string& phase) {
    GenesisSample g;
    g.phase = phase;
    g.pressure = pressure_of(sys, ves);
    g.ratio = sys.equilibrium_ratio();
    g.size = current_size(sys, ves);
    g.scale = L.scale;
    if (sample) sample(g, sys);
  }
  void advance(const std::string& phase) {
    sys.advance();
    ++L.steps;
    if (L.steps % 500 == 0) retime();
    if (sample_every > 0 && L.steps % sample_every == 0) {
      report(phase);
      sampled = true;
    }
  }
  // The top of a stepping loop: every effect of the steps before it is in the system and L, so a
  // checkpoint here continues exactly; the control writes one when it is due.
  void safe_point() {
    if (sampled && control) control->sampled(sys, L);
    sampled = false;
  }
  // Cycles until the equilibrium ratio is below the limit (checked every 100 steps of L.k) or
  // L.k reaches `limit`; returns whether equilibrium was reached.
  // `give_up`, if given, is asked at the same checks and ends the cycling (returning false).
  bool equilibrate(const std::string& phase, std::int64_t limit, const std::function<bool()>& give_up = {}) {
    while (true) {
      safe_point();
      if (L.k >= limit) break;
      ++L.k;
      advance(phase);
      if (L.k % 100 == 0) {
        if (sys.equilibrium_ratio() <= spec.packing.ratio_limit) return true;
        if (give_up && give_up()) return false;
      }
    }
    return sys.equilibrium_ratio() <= spec.packing.ratio_limit;
  }
  void scale_radii(Real f) {
    for (Real& r : sys.particles.radius) r *= f;
    L.scale *= f;
    sys.build_neighbors();
  }
};

void set_pair_law(System& sys, const LinearGroup& g, Real fric) {
  sys.set_linear(LinearContact::Params{g.emod, g.krat, fric, 0.0, 0.0});
}

}  // namespace

Region vessel_measure_region(const VesselSpec& v, const Vec3& size, int dim) {
  Region r;
  r.dim = dim;
  r.name = "vessel";
  const int shape = dim == 2 ? 0 : v.shape;
  if (shape == 0) {
    // Height (the last axis) by the spanning-length factor, the others by the diameter factor.
    const int h = dim - 1;
    for (int a = 0; a < dim; ++a) {
      const Real f = a == h ? v.inset_l : v.inset_d;
      r.lo[a] = -0.5 * f * size[a];
      r.hi[a] = 0.5 * f * size[a];
    }
    if (dim == 2) {
      r.lo.z() = -0.5;
      r.hi.z() = 0.5;
    }
  } else if (shape == 1) {
    r.cylinder = true;
    r.center = Vec3::Zero();
    r.radius = 0.5 * v.inset_d * size.x();
    r.lo.z() = -0.5 * v.inset_l * size.z();
    r.hi.z() = 0.5 * v.inset_l * size.z();
  } else {
    r.sphere = true;
    r.center = Vec3::Zero();
    r.radius = 0.5 * v.inset_d * size.x();
  }
  return r;
}

GenesisResult make_material(const GenesisSpec& spec, int dim, std::int64_t sample_every,
                            const std::function<void(const GenesisSample&, const System&)>& sample,
                            GenesisControl* control) {
  const MaterialSpec& m = spec.material;
  const PackingSpec& pk = spec.packing;
  Vessel ves{spec.vessel, dim, {}, 0};
  GenesisResult out;
  System& sys = out.system;
  sys.dim = dim;
  sys.box.dim = dim;
  const Vec3 s0 = nominal_size(spec.vessel, dim);
  const Real margin = ves.periodic() ? 0.5 : 0.5 * spec.vessel.expand + 0.05;
  for (int a = 0; a < 3; ++a) {
    const Real half = a < dim ? margin * s0[a] * (ves.periodic() ? 1.0 : 1.2) : 0.5;
    sys.box.lo[a] = -half;
    sys.box.hi[a] = half;
    sys.box.periodic[a] = ves.periodic() && a < dim;
  }
  sys.integration.local_damping = m.local_damping;
  sys.rotation = true;

  // Grain cloud: (1 - n_c) of the vessel volume, placed at a reduced size that random sequential
  // addition can always place, then grown to full size with zero friction ("rearrange").
  Rng rng(pk.seed);
  const Real v_vessel = vessel_volume(ves.shape(), s0, dim);
  std::vector<Real> radii = cloud_radii(m, (1.0 - pk.nc) * v_vessel, dim, rng);
  if (radii.empty())
    throw InputError(Diagnostic{"", 0, 0, "material.cm_Dlo", "", "the size distributions give no grains in this vessel"});
  Real v_grains = 0.0;
  for (Real r : radii) v_grains += grain_volume(r, dim);
  const Real place_fraction = dim == 3 ? 0.25 : 0.40;
  const Real solid = v_grains / v_vessel;
  const Real start_scale = std::min<Real>(1.0, std::pow(place_fraction / solid, 1.0 / dim));
  const std::vector<CloudGrain> cloud = place_cloud(radii, start_scale, ves, rng, "");
  out.grain_density = m.density_code == 1 ? m.density * v_vessel / v_grains : m.density;
  for (std::size_t k = 0; k < cloud.size(); ++k) {
    sys.particles.add(static_cast<Gid>(k), cloud[k].x, cloud[k].r, out.grain_density, dim);
    sys.particles.radius.back() = start_scale * cloud[k].r;
  }
  for (std::size_t k = 0; k < sys.particles.size(); ++k) sys.particles.x0[k] = sys.particles.x[k];

  // Walls (physical vessel): frictionless linear contacts at E_v*.
  const LinearGroup& packing_group = m.type == MaterialType::SoftBonded || m.type == MaterialType::Linear ? m.lnm : m.linear;
  if (!ves.periodic()) make_walls(sys, ves, WallMaterial{spec.vessel.emod, packing_group.krat, 0.0, 0.0, 0.0});
  set_pair_law(sys, packing_group, 0.0);
  Real d_mean = 0.0;
  for (Real r : radii) d_mean += 2.0 * r;
  d_mean /= static_cast<Real>(radii.size());
  sys.neighbor.skin = 0.2 * d_mean;

  GenesisLoop L;
  L.scale = start_scale;
  Stepper st{sys, spec, sample_every, sample, ves, L, control};
  if (!(control && control->restore(sys, L))) {
    sys.build_neighbors();
    // The time step of the full-size grains in a dense packing: the estimate counts the contacts
    // of the current list, never fewer than one with an equal partner, so start from 12 (3D) or 6.
    Real dt = std::numeric_limits<Real>::infinity();
    const LinearContact::Params lp{packing_group.emod, packing_group.krat, 0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < sys.particles.size(); ++i) {
      const Real r = sys.particles.radius[i] / start_scale;
      const Stiffness k = LinearContact::stiffness(lp, r, r, dim);
      const Stiffness kw = LinearContact::stiffness(LinearContact::Params{spec.vessel.emod, 1, 0, 0, 0}, r, 0, dim);
      const Real kt = (dim == 3 ? 12 : 6) * k.kn + kw.kn;
      dt = std::min(dt, std::sqrt(sys.particles.mass[i] / kt));
    }
    sys.integration.dt = spec.safety * dt;
    sys.start();
  }

  // Each phase below runs from its start, or from the checkpoint's L.k when it is the phase a
  // resumed genesis stopped in; the work between two phases is done once, at the transition.
  if (L.phase == GenesisLoop::kGrow) {
    // Rearrange: grow to full size over 4000 steps.
    if (start_scale < 1.0) {
      const int grow_steps = 4000;
      const Real f = std::pow(1.0 / start_scale, 1.0 / grow_steps);
      while (true) {
        st.safe_point();
        if (L.k >= grow_steps) break;
        for (Real& r : sys.particles.radius) r *= f;
        L.scale *= f;
        L.grown += (f - 1.0) * sys.max_radius();
        if (2.0 * L.grown > 0.25 * sys.neighbor.skin) {
          sys.build_neighbors();
          L.grown = 0.0;
        }
        ++L.k;
        st.advance("rearrange");
      }
      for (std::size_t i = 0; i < sys.particles.size(); ++i) sys.particles.radius[i] = cloud[i].r;
      L.scale = 1.0;
      sys.build_neighbors();
    }
    st.retime();
    L.phase = GenesisLoop::kSettle;
    L.k = 0;
  }
  if (L.phase == GenesisLoop::kSettle) {
    // ... then cycle to equilibrium.
    st.equilibrate("rearrange", pk.step_limit);
    st.report("rearrange");
    L.k = 0;
    if (pk.proc == 0) {
      // Boundary contraction: servo-controlled walls (or box axes), friction mu_CA.
      set_pair_law(sys, packing_group, pk.fric_ca);
      sys.build_neighbors();
      L.phase = GenesisLoop::kContract;
    } else {
      // Grain scaling: radii multiplied until P = P_m, equilibrium after each change (mu = 0).
      if (ves.periodic()) sys.track_stress = true;
      L.phase = GenesisLoop::kScale;
    }
  }

  const Real Pm = pk.Pm;
  auto within = [&](Real P) { return std::abs(P - Pm) <= pk.PTol * Pm; };
  // Per-axis targets (compression positive): P_m, or the installed stress of a periodic vessel.
  Vec3 target = Vec3::Constant(Pm);
  if (ves.periodic() && spec.vessel.installed) target = -spec.vessel.installed_stress;
  if (L.phase == GenesisLoop::kContract) {
    const Real alpha = 0.2;  // servo relaxation per step
    while (true) {
      st.safe_point();
      if (L.done || L.k >= pk.step_limit) break;
      if (ves.periodic()) {
        // Each axis strains at the rate that would remove a fraction of its stress error per step
        // under an affine deformation: d sigma_aa / d eps_aa = sum over contacts kn l_a^2 / V (an
        // upper bound of the packing's stiffness, so the servo never overshoots from it).
        if (L.k % 50 == 0) {
          L.affine.setZero();
          const LinearContact::Params lp{packing_group.emod, packing_group.krat, 0.0, 0.0, 0.0};
          for (const PairRecord& c : sys.active_pairs()) {
            const Vec3 l = sys.particles.x[c.j] + sys.pair_shift(c.pair) - sys.particles.x[c.i];
            const Real kn = LinearContact::stiffness(lp, sys.particles.radius[c.i], sys.particles.radius[c.j], dim).kn;
            L.affine += kn * l.cwiseProduct(l);
          }
          L.affine /= sys.box.volume();
        }
        const std::vector<Real> sig = axis_stress(sys, ves);
        const Vec3 len = sys.box.length();
        for (int a = 0; a < dim; ++a) {
          const Real K = std::max<Real>(L.affine[a], 1e-3 * packing_group.emod);
          const Real rate = 0.05 * (sig[a] - target[a]) / (K * sys.integration.dt);
          const Real cap = pk.v_limit / len[a];
          sys.box.strain_rate[a] = std::clamp(rate, -cap, cap);
        }
        sys.track_stress = true;
      } else {
        std::vector<int> nc;
        const std::vector<Real> sig = group_stress(sys, ves, &nc);
        const Vec3 size = current_size(sys, ves);
        for (std::size_t w = 0; w < sys.walls.size(); ++w) {
          const int g = ves.group[w];
          Real v = pk.v_limit;
          if (nc[g] > 0) {
            const Real kn = LinearContact::stiffness(LinearContact::Params{spec.vessel.emod, 1, 0, 0, 0},
                                                     0.5 * d_mean, 0.0, dim).kn;
            const Real walls_in_group = static_cast<Real>(std::count(ves.group.begin(), ves.group.end(), g));
            const Real gain = alpha * group_area(ves, g, size) / (kn * nc[g] / walls_in_group * sys.integration.dt);
            v = std::clamp(gain * (Pm - sig[g]), -pk.v_limit, pk.v_limit);  // inward positive
          }
          Wall& wall = sys.walls[w];
          if (wall.type == WallType::Plane) wall.velocity = v * wall.normal;
          else wall.radial_velocity = -v;
        }
      }
      st.advance("contract");
      ++L.k;
      if (L.k % 100 == 0) {
        const std::vector<Real> sig = axis_stress(sys, ves);
        bool done = sys.equilibrium_ratio() <= pk.ratio_limit;
        for (std::size_t a = 0; a < sig.size(); ++a)
          done = done && std::abs(sig[a] - target[static_cast<int>(a)]) <= pk.PTol * target[static_cast<int>(a)];
        L.done = done;
      }
    }
    for (Wall& w : sys.walls) {
      w.velocity.setZero();
      w.radial_velocity = 0.0;
    }
    sys.box.strain_rate.setZero();
    L.packed = L.done;
    L.phase = GenesisLoop::kPacked;
  }
  if (L.phase == GenesisLoop::kScale) {
    const Real E = packing_group.emod;
    for (; L.it < 60; ++L.it) {
      // A packing whose pressure falls below 5% of P_m has come unjammed (a frictionless packing
      // just past jamming relaxes and loses its pressure over millions of steps): it needs to grow,
      // not to equilibrate, and waiting pk_stepLimit steps for the ratio of its few contacts, which
      // may never fall below pk_ARatLimit, took a 2D flat-jointed genesis over 10 million steps.
      st.equilibrate("scale", pk.step_limit, [&]() { return pressure_of(sys, ves) < 0.05 * Pm; });
      const Real P = pressure_of(sys, ves);
      st.report("scale");
      if (within(P) && sys.equilibrium_ratio() <= pk.ratio_limit) {
        L.packed = true;
        break;
      }
      // dP/d(ln r): a secant through the last change, else the dense-packing estimate E*.
      Real K = E;
      if (L.have_prev && std::abs(L.prev_eps) > 0) K = std::max<Real>(0.05 * E, (P - L.prev_P) / L.prev_eps);
      Real eps = (Pm - P) / K;
      eps = std::clamp<Real>(eps, -0.01, 0.01);
      // Not jammed yet: grow 0.2% a time towards contact ((P_m - P) / E* would be a growth of a
      // few 1e-5 at a stiff material's E*, and a loose packing would creep).
      if (P < 0.05 * Pm) eps = 0.002;
      L.prev_eps = std::log1p(eps);
      L.prev_P = P;
      L.have_prev = P > 0.05 * Pm;
      st.scale_radii(1.0 + eps);
      ++L.scaling_iterations;
      L.k = 0;
    }
    L.phase = GenesisLoop::kPacked;
  }
  if (control) control->packed(sys, L);
  out.packed = L.packed;
  out.scaling_iterations = L.scaling_iterations;
  out.packing_steps = L.steps;
  out.packing_pressure = pressure_of(sys, ves);
  out.packing_stress = stress_vector(sys, ves);
  out.vessel_size = current_size(sys, ves);
  st.report("packed");

  // Mean grain-grain contact force at the end of packing.
  {
    const std::vector<PairRecord> pairs = sys.active_pairs();
    Real sum = 0.0;
    for (const PairRecord& p : pairs) sum += p.force.norm();
    out.mean_contact_force = pairs.empty() ? 0.0 : sum / static_cast<Real>(pairs.size());
  }

  // ---------------------------------------------------------------- finalization
  // Grain density from the final grain volume (bulk density code), masses from the final radii.
  {
    Real vg = 0.0;
    for (Real r : sys.particles.radius) vg += grain_volume(r, dim);
    const Real vv = vessel_volume(ves.shape(), out.vessel_size, dim);
    out.grain_density = m.density_code == 1 ? m.density * vv / vg : m.density;
    auto& P = sys.particles;
    for (std::size_t i = 0; i < P.size(); ++i) {
      P.mass[i] = grain_mass(P.radius[i], out.grain_density, dim);
      P.inv_mass[i] = 1.0 / P.mass[i];
      P.inertia[i] = grain_inertia(P.mass[i], P.radius[i], dim);
      P.inv_inertia[i] = 1.0 / P.inertia[i];
      P.v[i].setZero();
      P.w[i].setZero();
      P.x0[i] = P.x[i];
    }
  }
  out.measure = vessel_measure_region(spec.vessel, out.vessel_size, dim);

  if (m.type == MaterialType::Linear) {
    // The granular material stays in its vessel, holding P_m.
    set_pair_law(sys, m.lnm, m.lnm.fric);
  } else {
    // Smooth the grain-vessel interface: every grain pressed into a wall is moved out along the
    // wall's normal until it just touches it, so the specimen's faces are flat and the walls
    // carry no force; the bonds installed next take the grains where they are.
    for (const Wall& w : sys.walls) {
      for (std::size_t i = 0; i < sys.particles.size(); ++i) {
        Real d;
        Vec3 n, vs;
        if (w.nearest(sys.particles.x[i], d, n, vs, false) && d < sys.particles.radius[i])
          sys.particles.x[i] += (sys.particles.radius[i] - d) * n;
      }
    }
    for (std::size_t i = 0; i < sys.particles.size(); ++i) sys.particles.x0[i] = sys.particles.x[i];
    sys.neighbor.skin = std::max(sys.neighbor.skin, 1.05 * m.igap + 1e-12);
    sys.build_neighbors();
    install_interfaces(sys, m, pk.seed + 1);
    set_pair_law(sys, m.lnm, m.lnm.fric);
    // A kept vessel stands off by 1 nm, so that round-off leaves no force on it; otherwise the
    // specimen is taken out of the vessel.
    for (Wall& w : sys.walls) {
      if (w.type == WallType::Plane) w.point -= 1e-9 * w.normal;
      else w.radius += 1e-9;
    }
    if (!spec.keep_vessel) sys.walls.clear();
  }
  sys.box.strain_rate.setZero();
  sys.build_neighbors();
  st.retime();
  sys.start();

  // Largest force left in the material: pair contacts, interfaces, walls.
  Real fmax = 0.0;
  for (const PairRecord& p : sys.active_pairs()) fmax = std::max(fmax, p.force.norm());
  visit_interfaces(sys.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k) fmax = std::max({fmax, set.f[k].norm(), set.ti[k].norm() / sys.max_radius()});
  });
  out.max_force_after = fmax;
  out.residual_force_ratio = out.mean_contact_force > 0 ? fmax / out.mean_contact_force : 0.0;
  st.report("finalized");
  return out;
}

}  // namespace grainlab
