#include "genesis/spring_network.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.hpp"
#include "neighbor/cell_grid.hpp"
#include "neighbor/pair_list.hpp"

namespace grainlab {

int grain_of(const Vec3& x, const std::vector<Vec3>& centres, Real radius, Real L) {
  int best = -1;
  Real best_d2 = radius * radius;
  for (std::size_t k = 0; k < centres.size(); ++k) {
    Vec3 d = x - centres[k];
    for (int a = 0; a < 3; ++a) d[a] -= L * std::round(d[a] / L);
    const Real d2 = d.squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = static_cast<int>(k);
    }
  }
  return best;
}

namespace {

void configure(System& sys, const SpringNetworkSpec& spec) {
  sys.dim = 3;
  sys.rotation = false;
  sys.track_stress = true;
  PairInteraction<SpringPair> pi;
  pi.params = ParamTable<SpringPair::Params>(2, spec.pair[kBB]);
  pi.params.set(0, 1, spec.pair[kBG]);
  pi.params.set(1, 1, spec.pair[kGG]);
  sys.pair_model = std::move(pi);
  sys.bond_params = ParamTable<SpringBond::Params>(3, spec.bond[kBB]);
  sys.bond_params.set(kBG, kBG, spec.bond[kBG]);
  sys.bond_params.set(kGG, kGG, spec.bond[kGG]);
  sys.plastic_stretch = spec.plastic_stretch;
  sys.neighbor.skin = 0.2 * spec.diameter;
}

std::uint8_t bond_class(int body_a, int body_b) {
  if (body_a < 0 && body_b < 0) return kBB;
  if (body_a < 0 || body_b < 0) return kBG;
  return kGG;
}

}  // namespace

System make_spring_network(const SpringNetworkSpec& spec, Rng& rng, SpringNetworkInfo& info) {
  System sys;
  configure(sys, spec);
  const Real d = spec.diameter;
  const Real rc = spec.pair_cutoff * d;

  if (!spec.data_file.empty()) {
    const LammpsData data = read_lammps_data(spec.data_file);
    sys.box.dim = 3;
    sys.box.lo = data.lo;
    sys.box.hi = data.hi;
    sys.box.periodic = {true, true, true};
    std::map<std::int64_t, std::uint32_t> index;
    for (const LammpsAtom& a : data.atoms) {
      if (a.id < 1 || a.id > 0xfffffffeLL)
        throw InputError(Diagnostic{spec.data_file, 0, 0, "", std::to_string(a.id), "atom ids must be in [1, 4294967294]"});
      const Real m = a.type - 1 < static_cast<int>(data.masses.size()) ? data.masses[a.type - 1] : spec.mass;
      // The global id is the LAMMPS atom id minus one, so a round trip keeps the ids.
      const std::size_t k = sys.particles.add_point(static_cast<Gid>(a.id - 1), a.x, 0.5 * rc, m);
      sys.particles.type[k] = a.type >= 2 ? 1 : 0;
      sys.particles.body[k] = a.type >= 2 ? static_cast<std::int32_t>(std::max<std::int64_t>(a.molecule - 1, 0)) : -1;
      index[a.id] = static_cast<std::uint32_t>(k);
    }
    const Vec3 L = sys.box.length();
    for (const LammpsBond& b : data.bonds) {
      std::uint32_t ia = index.at(b.a), ib = index.at(b.b);
      if (sys.particles.gid[ia] > sys.particles.gid[ib]) std::swap(ia, ib);
      // Nearest image, computed as the genesis does (x_j + shift - x_i) so r_0 is the same bits.
      const Vec3 raw = sys.particles.x[ib] - sys.particles.x[ia];
      Vec3 shift = Vec3::Zero();
      for (int a = 0; a < 3; ++a) shift[a] = -std::round(raw[a] / L[a]) * L[a];
      const Vec3 dv = sys.particles.x[ib] + shift - sys.particles.x[ia];
      const std::uint8_t c = static_cast<std::uint8_t>(std::clamp(b.type - 1, 0, 2));
      sys.bonds.add(sys.particles.gid[ia], sys.particles.gid[ib], ia, ib, c, dv.norm());
    }
    info.box_length = L.x();
  } else {
    if (spec.particles < 2) throw InputError(Diagnostic{"", 0, 0, "spring_network.particles", "", "needs at least 2 particles"});
    PackingOptions po;
    po.count = spec.particles;
    po.diameter = d;
    po.volume_fraction = spec.volume_fraction;
    po.max_iterations = spec.packing_iterations;
    po.overlap_tolerance = spec.packing_overlap;
    info.packing = pack_spheres(po, rng);
    const Real L = info.packing.box_length;
    info.box_length = L;
    sys.box.dim = 3;
    sys.box.lo = Vec3::Zero();
    sys.box.hi = Vec3::Constant(L);
    sys.box.periodic = {true, true, true};

    // Composite mesostructure: a packing of N_g unit spheres scaled to the box.
    if (spec.grains > 0) {
      PackingOptions g;
      g.count = spec.grains;
      g.diameter = 1.0;
      g.volume_fraction = spec.grain_volume_fraction;
      g.max_iterations = spec.packing_iterations;
      g.overlap_tolerance = spec.packing_overlap;
      info.grain_packing = pack_spheres(g, rng);
      const Real scale = L / info.grain_packing.box_length;
      info.grain_radius = 0.5 * scale;
      for (const Vec3& c : info.grain_packing.x) info.grain_centres.push_back(c * scale);
    }
    for (std::size_t k = 0; k < info.packing.x.size(); ++k) {
      const Vec3& x = info.packing.x[k];
      const std::size_t i = sys.particles.add_point(static_cast<Gid>(k), x, 0.5 * rc, spec.mass);
      const int body = spec.grains ? grain_of(x, info.grain_centres, info.grain_radius, L) : -1;
      sys.particles.body[i] = body;
      sys.particles.type[i] = body >= 0 ? 1 : 0;
    }
    // Bonds: every pair closer than the bond cutoff, except across two grains.
    const std::size_t n = sys.particles.size();
    const std::vector<Real> half(n, 0.5 * spec.bond_cutoff * d);
    PairList pl;
    if (L >= 3.0 * spec.bond_cutoff * d) {
      CellGrid grid;
      grid.build(sys.particles.x, sys.box, spec.bond_cutoff * d);
      pl.build(sys.particles.x, half, sys.box, grid, 0.0);
    } else {
      pl.assign(n, brute_force_pairs(sys.particles.x, half, sys.box, 0.0));
    }
    Vec3 shifts[27];
    image_shifts(sys.box, shifts);
    for (std::uint32_t i = 0; i < n; ++i) {
      for (std::uint32_t p = pl.start[i]; p < pl.start[i + 1]; ++p) {
        const std::uint32_t j = pl.j[p];
        const int bi = sys.particles.body[i], bj = sys.particles.body[j];
        if (bi >= 0 && bj >= 0 && bi != bj) continue;  // two separate grains: no cohesion
        const Real r0 = (sys.particles.x[j] + shifts[pl.image[p]] - sys.particles.x[i]).norm();
        sys.bonds.add(sys.particles.gid[i], sys.particles.gid[j], i, j, bond_class(bi, bj), r0);
      }
    }
  }

  if (spec.replicate != std::array<int, 3>{1, 1, 1}) {
    replicate_network(sys, spec.replicate);
    info.box_length = sys.box.length().x();
  }
  // Each bond evaluated by an end that evaluates at most kBondLanes, where the network allows.
  info.bond_ends = balance_bond_ends(sys.bonds, sys.particles.gid);

  // What was made.
  info.particles = sys.particles.size();
  for (std::size_t i = 0; i < info.particles; ++i) (sys.particles.type[i] ? info.grain_particles : info.binder_particles)++;
  for (std::uint8_t c : sys.bonds.cls) ++info.bonds[c];
  info.bonds_per_particle = info.particles ? 2.0 * static_cast<Real>(sys.bonds.size()) / info.particles : 0.0;
  info.filler_fraction = info.particles ? static_cast<Real>(info.grain_particles) / info.particles : 0.0;
  std::map<int, std::size_t> per_grain;
  for (std::int32_t b : sys.particles.body)
    if (b >= 0) ++per_grain[b];
  const std::size_t copies = static_cast<std::size_t>(spec.replicate[0]) * spec.replicate[1] * spec.replicate[2];
  info.grains = spec.data_file.empty() ? spec.grains * copies : per_grain.size();
  if (!per_grain.empty()) {
    info.min_particles_per_grain = per_grain.begin()->second;
    for (const auto& [g, c] : per_grain) {
      info.min_particles_per_grain = std::min(info.min_particles_per_grain, c);
      info.max_particles_per_grain = std::max(info.max_particles_per_grain, c);
    }
    info.particles_per_grain = static_cast<Real>(info.grain_particles) / per_grain.size();
  }
  return sys;
}

void replicate_network(System& sys, const std::array<int, 3>& counts) {
  const std::size_t n = sys.particles.size();
  const std::size_t copies = static_cast<std::size_t>(counts[0]) * counts[1] * counts[2];
  const Vec3 L = sys.box.length();
  Gid max_gid = 0;
  std::int32_t bodies = 0;
  for (std::size_t k = 0; k < n; ++k) {
    max_gid = std::max(max_gid, sys.particles.gid[k]);
    bodies = std::max(bodies, sys.particles.body[k] + 1);
  }
  const std::uint64_t gids = static_cast<std::uint64_t>(max_gid) + 1;
  if (copies * gids > 0xfffffffeULL)
    throw InputError(Diagnostic{"", 0, 0, "spring_network.replicate", fmt::format("{} copies", copies),
                                fmt::format("{} copies of global ids up to {} pass the largest id, 4294967294", copies, max_gid)});
  // The nearest image of every bond's j end, as the reader and the genesis take it.
  std::vector<std::array<int, 3>> image(sys.bonds.size());
  for (std::size_t b = 0; b < sys.bonds.size(); ++b) {
    const Vec3 raw = sys.particles.x[sys.bonds.j[b]] - sys.particles.x[sys.bonds.i[b]];
    for (int a = 0; a < 3; ++a) {
      const Real m = -std::round(raw[a] / L[a]);
      if (std::abs(raw[a] + m * L[a]) >= 0.5 * L[a] * counts[a])
        throw RunError(fmt::format("replicate: bond {} is longer than half the replicated box", b));
      image[b][a] = static_cast<int>(m);
    }
  }
  ParticleStore& P = sys.particles;
  const ParticleStore orig = P;
  const BondStore ob = sys.bonds;
  P.resize(0);
  sys.bonds = BondStore{};
  const auto copy_index = [&](int cx, int cy, int cz) {
    return static_cast<std::size_t>(cx) + counts[0] * (static_cast<std::size_t>(cy) + counts[1] * static_cast<std::size_t>(cz));
  };
  for (int cz = 0; cz < counts[2]; ++cz)
    for (int cy = 0; cy < counts[1]; ++cy)
      for (int cx = 0; cx < counts[0]; ++cx) {
        const std::size_t c = copy_index(cx, cy, cz);
        const Vec3 off(cx * L.x(), cy * L.y(), cz * L.z());
        for (std::size_t k = 0; k < n; ++k) {
          const std::size_t q = P.add_point(static_cast<Gid>(orig.gid[k] + c * gids), orig.x[k] + off, orig.radius[k], orig.mass[k]);
          P.type[q] = orig.type[k];
          P.body[q] = orig.body[k] >= 0 ? static_cast<std::int32_t>(orig.body[k] + c * bodies) : -1;
          P.fix[q] = orig.fix[k];
          P.v[q] = orig.v[k];
          P.x0[q] = orig.x0[k] + off;
        }
      }
  sys.box.hi = sys.box.lo + Vec3(L.x() * counts[0], L.y() * counts[1], L.z() * counts[2]);
  const auto wrap = [](int c, int m) { return ((c % m) + m) % m; };
  for (int cz = 0; cz < counts[2]; ++cz)
    for (int cy = 0; cy < counts[1]; ++cy)
      for (int cx = 0; cx < counts[0]; ++cx) {
        const std::size_t c = copy_index(cx, cy, cz);
        for (std::size_t b = 0; b < ob.size(); ++b) {
          const auto& m = image[b];
          const std::size_t cj = copy_index(wrap(cx + m[0], counts[0]), wrap(cy + m[1], counts[1]), wrap(cz + m[2], counts[2]));
          std::uint32_t ia = static_cast<std::uint32_t>(c * n + ob.i[b]), ib = static_cast<std::uint32_t>(cj * n + ob.j[b]);
          if (P.gid[ia] > P.gid[ib]) std::swap(ia, ib);
          const std::size_t nb = sys.bonds.size();
          sys.bonds.add(P.gid[ia], P.gid[ib], ia, ib, ob.cls[b], ob.r0[b]);
          sys.bonds.set_state(nb, ob.state(b));
        }
      }
}

LammpsData to_lammps_data(const System& sys, const std::string& title) {
  LammpsData d;
  d.title = title;
  d.lo = sys.box.lo;
  d.hi = sys.box.hi;
  d.atom_types = 2;
  d.bond_types = 3;
  d.masses = {1.0, 1.0};
  std::vector<std::uint32_t> order(sys.particles.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return sys.particles.gid[a] < sys.particles.gid[b]; });
  for (std::uint32_t i : order) {
    d.masses[sys.particles.type[i] ? 1 : 0] = sys.particles.mass[i];
    LammpsAtom a;
    a.id = static_cast<std::int64_t>(sys.particles.gid[i]) + 1;
    a.type = sys.particles.type[i] ? 2 : 1;
    a.molecule = sys.particles.body[i] + 1;
    a.x = sys.particles.x[i];
    d.atoms.push_back(a);
  }
  std::int64_t id = 0;
  for (std::size_t b = 0; b < sys.bonds.size(); ++b) {
    if (sys.bonds.broken(b)) continue;
    d.bonds.push_back({++id, sys.bonds.cls[b] + 1, static_cast<std::int64_t>(sys.bond_gi(b)) + 1,
                       static_cast<std::int64_t>(sys.bond_gj(b)) + 1});
  }
  return d;
}

}  // namespace grainlab
