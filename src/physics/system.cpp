#include "physics/system.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

#include "core/avx512.hpp"
#include "core/cpu.hpp"
#include "core/error.hpp"
#include "core/parallel.hpp"
#include "core/small_angle.hpp"
#include "physics/kick_drift.hpp"
#include "physics/linear_pairs.hpp"
#include "physics/virial_sum.hpp"

namespace grainlab {

namespace {

constexpr std::uint8_t kBondRecorded = 1u << 7;  // the break has been reported (internal flag)

inline std::uint64_t pair_key(Gid a, Gid b) {
  return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
}

inline LinearContact::Params wall_params(const WallMaterial& m) { return {m.emod, m.krat, m.fric, m.dn, m.ds}; }

inline Real sign(Real v) { return (v > 0) - (v < 0); }

}  // namespace

// The local damping of one force evaluation (PFC: F_d = -alpha |F| sign(v) per degree of freedom,
// with the velocities of the half step) and the half kick v <- v + dt/2 (F + F_d)/m,
// w <- w + dt/2 (M + M_d)/I, for one particle. One definition for every pass that applies them,
// alone or fused into the gather or the drift, so that each path gives the same bits.
struct System::KickPass {
  Real h = 0.0;             // dt / 2
  Real alpha = 0.0;         // damping() computes F_d only where alpha > 0
  bool damp = false;        // kick() adds F_d (and M_d) from fd (td)
  bool spin = false;        // the spins are kicked (rotation with rotational particles)
  bool damp_spin = false;   // damping moments are held (rotational particles)
  const std::uint8_t* fix = nullptr;
  const Real* inv_mass = nullptr;
  const Real* inv_inertia = nullptr;
  Vec3* v = nullptr;
  Vec3* w = nullptr;
  Vec3* fd = nullptr;
  Vec3* td = nullptr;

  // F_d and M_d of particle i from its force f and moment t (t unused without damp_spin).
  // Each stored whole, since kick() reads it back at once (see kick()).
  void damping(std::size_t i, const Vec3& f, const Vec3& t) const {
    const Vec3 vi = v[i];
    fd[i] = Vec3(-alpha * std::abs(f[0]) * sign(vi[0]), -alpha * std::abs(f[1]) * sign(vi[1]),
                 -alpha * std::abs(f[2]) * sign(vi[2]));
    if (damp_spin) {
      const Vec3 wi = w[i];
      td[i] = Vec3(-alpha * std::abs(t[0]) * sign(wi[0]), -alpha * std::abs(t[1]) * sign(wi[1]),
                   -alpha * std::abs(t[2]) * sign(wi[2]));
    }
  }
  // The half kick of particle i with force f and moment t (t unused without spin); vi and wi
  // receive its new velocity and spin (wi only with spin). The new values are kept in registers
  // and stored whole: a pass that reads them back after stores by component would wait for
  // those stores to retire (a wider load cannot take them from the store buffer).
  void kick(std::size_t i, Vec3 f, Vec3 t, Vec3& vi, Vec3& wi) const {
    const std::uint8_t fx = fix[i];
    if (damp) f += fd[i];
    const Vec3 dv = (h * inv_mass[i]) * f;
    Real vx = v[i].x(), vy = v[i].y(), vz = v[i].z();  // scalars: a Vec3 changed by component goes through the stack
    if (!(fx & kFixVelocityX)) vx += dv.x();
    if (!(fx & kFixVelocityY)) vy += dv.y();
    if (!(fx & kFixVelocityZ)) vz += dv.z();
    vi = Vec3(vx, vy, vz);
    v[i] = vi;
    if (spin) {
      wi = w[i];
      if (!(fx & kFixSpin)) {
        if (damp) t += td[i];
        wi += (h * inv_inertia[i]) * t;
        w[i] = wi;
      }
    }
  }
};

namespace {

// Work blocks of a fixed size (independent of the thread count): each block sums its own virial,
// and the block sums are added in order, so the stress is the same for any number of threads.
constexpr std::size_t kPairBlock = 256;   // particles per block of the pair kernel
// Particles per chunk of the per-step passes over particles (kicks, drift, box remap, gather),
// shared out by ChunkSchedule (core/parallel.hpp) like the kernels' blocks.
constexpr std::size_t kStreamChunk = 2048;
// Particles per block of the bond kernel: a bond whose ends are in one block adds its force to
// both ends there; only the bonds between blocks keep their force for the gather. A bigger block
// keeps more of its bonds inside (its accumulators, 24 B a particle, still fit in L2), so the
// block grows with the system: 1024 particles, doubled up to 8192 while there are at least 16
// blocks. A function of the particle count alone, the same for any thread count.
constexpr std::size_t kBondBlockMin = 1024, kBondBlockMax = 8192;
inline std::size_t bond_particle_block(std::size_t n) {
  std::size_t block = kBondBlockMin;
  while (block < kBondBlockMax && 2 * block * 16 <= n) block *= 2;
  return block;
}
constexpr std::size_t kBondBlock = 1024;  // interfaces per block of the interface kernel
inline std::size_t blocks_of(std::size_t n, std::size_t block) { return (n + block - 1) / block; }

}  // namespace

Real System::max_radius() const {
  Real r = 0.0;
  for (Real ri : particles.radius) r = std::max(r, ri);
  return r;
}

Vec3 System::pair_shift(std::size_t p) const {
  int ix, iy, iz;
  unpack_image(list_.image[p], ix, iy, iz);
  return box.image_shift(ix, iy, iz);
}

Vec3 System::bond_shift(std::size_t b) const {
  int ix, iy, iz;
  unpack_image(bonds.image[b], ix, iy, iz);
  return box.image_shift(ix, iy, iz);
}

void System::check_escape() const {
  const std::size_t n = particles.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& xi = particles.x[i];
    for (int a = 0; a < dim; ++a) {
      if (!std::isfinite(xi[a])) {
        throw RunError(fmt::format(
            "step {}: particle {} has a non-finite position; the run went unstable (time step {:.4g} s "
            "too large for the contact stiffness, or particles created with large overlaps)",
            step, particles.gid[i], integration.dt));
      }
      if (box.periodic[a]) continue;
      if (xi[a] < box.lo[a] || xi[a] > box.hi[a]) {
        throw RunError(fmt::format(
            "step {}: particle {} at ({:.6g}, {:.6g}, {:.6g}) left the domain through the {} {} face "
            "(domain.lo = {:.6g}, domain.hi = {:.6g} on that axis); a wall is missing or was overrun, "
            "or the run is unstable",
            step, particles.gid[i], xi.x(), xi.y(), xi.z(), xi[a] < box.lo[a] ? "lower" : "upper", "xyz"[a],
            box.lo[a], box.hi[a]));
      }
    }
  }
}

std::int64_t System::recorded_marks() const {
  std::int64_t n = 0;
  for (std::uint8_t f : bonds.flags) n += (f & kBondRecorded) != 0;
  visit_interfaces(interfaces, [&](const auto& set) {
    using Law = typename std::decay_t<decltype(set)>::LawType;
    for (const auto& st : set.state) {
      if constexpr (std::is_same_v<Law, FlatJoint>) {
        for (const auto& el : st.el) n += (el.flags & kInterfaceBreakRecorded) != 0;
      } else {
        n += (st.flags & kInterfaceBreakRecorded) != 0;
      }
    }
  });
  return n;
}

void System::check_break_records() {
  const std::int64_t marks = recorded_marks();
  if (recorded_base_ < 0) {
    recorded_base_ = marks - break_records_;
    return;
  }
  const std::int64_t expected = recorded_base_ + break_records_;
  if (marks != expected)
    throw RunError(fmt::format(
        "step {}: {} bonds or flat-joint elements are marked broken, but {} breaks were recorded: {}; the break "
        "records can no longer be trusted, so the run stops (a grainlab bug: please report it with the scenario)",
        step, marks, expected,
        marks < expected ? "a bond lost its broken state (intact again, or broken and recorded a second time)"
                         : "bonds are marked broken without a record of their break"));
}

void System::build_neighbors() { rebuild(); }

void System::rebuild() {
  particles.set_rotational(rotation);
  check_escape();
  check_break_records();
  std::visit([&](auto& pi) { rebuild_with(pi); }, pair_model);
}

template <class Law>
void System::rebuild_with(PairInteraction<Law>& pi) {
  const std::size_t n = particles.size();
  using History = typename Law::History;
  constexpr bool kHistory = !std::is_empty_v<History>;

  // The contacts' histories are found again after the build in one of two ways:
  // - by the old list itself, when every particle still has the index of the last build (the
  //   list's own indices) and no saved contacts wait: each new pair looks up its ends' old indices
  //   in the old list (a few entries a particle). The old list, histories and states are moved
  //   aside for it.
  // - otherwise by global ids: the active contacts (and the saved ones) as (gid pair, history),
  //   sorted, and each new pair found by binary search.
  // Both find the same history for each pair, with the same orientation.
  const bool by_index = kHistory && saved_contacts.empty() && list_.particles() == n &&
                        pi.state.history.size() == list_.pairs() && pi.state.active.size() == list_.pairs();
  PairList old_list;
  std::vector<History> old_history;
  std::vector<std::uint8_t> old_active;
  if (by_index) {
    old_list.start.swap(list_.start);
    old_list.j.swap(list_.j);
    old_history.swap(pi.state.history);
    old_active.swap(pi.state.active);
  }
  struct Kept {
    std::uint64_t key;
    History h;  // oriented lower gid -> higher gid
  };
  std::vector<Kept> kept;
  if constexpr (kHistory) {
    if (!by_index) {
      auto& st = pi.state;
      for (std::size_t i = 0; i < list_.particles() && i < n; ++i) {
        for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1] && p < st.active.size(); ++p) {
          if (!st.active[p] || !Law::has_history(st.history[p])) continue;
          History h = st.history[p];
          const Gid gi = particles.gid[i], gj = particles.gid[list_.j[p]];
          if (gi > gj) Law::swap_history(h);
          kept.push_back({pair_key(gi, gj), h});
        }
      }
      if constexpr (std::is_same_v<Law, LinearContact>) {
        for (const SavedContact& c : saved_contacts) {
          History h;
          h.shear = c.shear;
          if (c.a > c.b) Law::swap_history(h);
          kept.push_back({pair_key(c.a, c.b), h});
        }
        saved_contacts.clear();
      }
      std::sort(kept.begin(), kept.end(), [](const Kept& x, const Kept& y) { return x.key < y.key; });
    }
  }

  struct KeptWall {
    Gid gid;
    LinearContact::History h;
  };
  std::vector<std::vector<KeptWall>> kept_wall(walls.size());
  for (std::size_t w = 0; w < wall_contacts_.size() && w < walls.size(); ++w) {
    const WallContacts& wc = wall_contacts_[w];
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e] && LinearContact::has_history(wc.history[e]))
        kept_wall[w].push_back({particles.gid[wc.idx[e]], wc.history[e]});
  }
  for (const SavedWallContact& c : saved_wall_contacts)
    if (c.wall < walls.size()) kept_wall[c.wall].push_back({c.gid, LinearContact::History{c.shear}});
  saved_wall_contacts.clear();
  for (auto& kw : kept_wall)
    std::sort(kw.begin(), kw.end(), [](const KeptWall& a, const KeptWall& b) { return a.gid < b.gid; });

  // Wrap periodic axes into [lo, hi).
  for (int a = 0; a < dim; ++a) {
    if (!box.periodic[a]) continue;
    const Real lo = box.lo[a], L = box.length()[a];
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (std::size_t i = 0; i < n; ++i) {
      Real& c = particles.x[i][a];
      if (c < lo || c >= lo + L) {
        c -= L * std::floor((c - lo) / L);
        if (c >= lo + L) c = lo;  // round-off at the upper edge
      }
    }
  }

  const Real reach = 2.0 * max_radius();  // the largest contact distance
  const Real min_cell = reach + neighbor.skin;
  grid_.build(particles.x, box, min_cell);
  const bool sorting = neighbor.sort_every > 0 && builds_ % neighbor.sort_every == 0;
  std::vector<std::uint32_t> order;  // order[k]: the index before the sort of the particle now at k
  if (sorting) {
    // Morton order of the cells, ties by current index: neighbours in space become neighbours
    // in memory.
    std::vector<std::uint64_t> code(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& xi = particles.x[i];
      const std::uint32_t m = morton3(grid_.coord(xi[0], 0), grid_.coord(xi[1], 1), grid_.coord(xi[2], 2));
      code[i] = (static_cast<std::uint64_t>(m) << 32) | i;
    }
    order.resize(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
    std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return code[a] < code[b]; });
    particles.permute(order);
    grid_.build(particles.x, box, min_cell);
    // The bonds' ends follow (the interfaces find theirs by global id below).
    if (bonds.size()) {
      std::vector<std::uint32_t> new_index(n);
      for (std::size_t k = 0; k < n; ++k) new_index[order[k]] = static_cast<std::uint32_t>(k);
      bonds.renumber(new_index);
    }
  }
  Gid max_gid = 0;
  for (Gid g : particles.gid) max_gid = std::max(max_gid, g);
  has_ghosts_ = std::any_of(particles.fix.begin(), particles.fix.end(), [](std::uint8_t f) { return (f & kGhostParticle) != 0; });
  index_of_gid_.assign(n ? static_cast<std::size_t>(max_gid) + 1 : 0, 0xffffffffu);
  for (std::size_t i = 0; i < n; ++i) index_of_gid_[particles.gid[i]] = static_cast<std::uint32_t>(i);

  // Bonds and interfaces follow their particles. Bonds are kept sorted by their ends' local
  // indices (re-sorted whenever the particles are), so the bond kernel walks memory in order and
  // each particle owns a contiguous range (reported break events are renumbered with them).
  if (bonds.size()) {
    link_images(bonds);
    sort_bonds();
  }
  visit_interfaces(interfaces, [&](auto& set) {
    set.links.reindex(index_of_gid_, particles.size());
    link_images(set.links);
  });

  // Linked pairs (an intact bond, a live interface) are left out of the list: the link replaces
  // the pair law, and a bulk spring network then holds no pairs at all. A link that breaks hands
  // its pair back (release_pairs).
  {
    const PairExclusions linked = linked_pairs();
    list_.build(particles.x, particles.radius, box, grid_, neighbor.skin, linked.j.empty() ? nullptr : &linked);
  }
  const std::size_t np = list_.pairs();

  pi.state.resize(np);
  if constexpr (kHistory) {
    if (by_index) {
      auto& st = pi.state;
      const std::uint32_t* old_of = order.empty() ? nullptr : order.data();
      // The old list's entry of the pair (a, b), a < b or not: its owner is one of the two ends.
      auto find_old = [&](std::uint32_t a, std::uint32_t b) -> std::uint32_t {
        for (std::uint32_t q = old_list.start[a]; q < old_list.start[a + 1]; ++q)
          if (old_list.j[q] == b) return q;
        return 0xffffffffu;
      };
#pragma omp parallel for schedule(dynamic, 256) if (n >= kParallelMin)
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t a = old_of ? old_of[i] : static_cast<std::uint32_t>(i);
        for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
          const std::uint32_t b = old_of ? old_of[list_.j[p]] : list_.j[p];
          bool flip = false;
          std::uint32_t q = find_old(a, b);
          if (q == 0xffffffffu) {
            q = find_old(b, a);
            flip = true;
          }
          if (q == 0xffffffffu || !old_active[q] || !Law::has_history(old_history[q])) continue;
          History h = old_history[q];
          if (flip) Law::swap_history(h);
          st.history[p] = h;
          st.active[p] = 1;
        }
      }
    } else if (!kept.empty()) {
      auto& st = pi.state;
#pragma omp parallel for schedule(dynamic, 256) if (n >= kParallelMin)
      for (std::size_t i = 0; i < n; ++i) {
        for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
          const Gid gi = particles.gid[i], gj = particles.gid[list_.j[p]];
          const std::uint64_t key = pair_key(gi, gj);
          auto it = std::lower_bound(kept.begin(), kept.end(), key, [](const Kept& k, std::uint64_t v) { return k.key < v; });
          if (it != kept.end() && it->key == key) {
            History h = it->h;
            if (gi > gj) Law::swap_history(h);
            st.history[p] = h;
            st.active[p] = 1;
          }
        }
      }
    }
  }

  // Wall candidates: particles whose surface is within the skin of the wall, in increasing
  // index order. A segment looks only at the grid's cells that its box, grown by the largest
  // radius and the skin, overlaps; the other walls (half-spaces, and the insides of cylinders and
  // spheres: every particle beyond their surface is a candidate) at every particle.
  wall_contacts_.assign(walls.size(), WallContacts{});
  auto near = [&](const Wall& wall, std::size_t i) {
    Real d;
    Vec3 nn, vs;
    return wall.nearest(particles.x[i], d, nn, vs, false) && d < particles.radius[i] + neighbor.skin;
  };
  const Real grow = 0.5 * reach + neighbor.skin;
  auto segment_candidates = [&](const Wall& wall, std::vector<std::uint32_t>& idx) {
    const Vec3 lo = wall.p1.cwiseMin(wall.p2) - Vec3::Constant(grow), hi = wall.p1.cwiseMax(wall.p2) + Vec3::Constant(grow);
    int c0[3], c1[3];
    for (int a = 0; a < 3; ++a) {
      c0[a] = a < dim ? grid_.coord(lo[a], a) : 0;
      c1[a] = a < dim ? grid_.coord(hi[a], a) : grid_.n[a] - 1;
    }
    for (int cz = c0[2]; cz <= c1[2]; ++cz)
      for (int cy = c0[1]; cy <= c1[1]; ++cy)
        for (int cx = c0[0]; cx <= c1[0]; ++cx) {
          const std::uint32_t c = grid_.index(cx, cy, cz);
          for (std::uint32_t k = grid_.cell_start[c]; k < grid_.cell_start[c + 1]; ++k)
            if (near(wall, grid_.items[k])) idx.push_back(grid_.items[k]);
        }
    std::sort(idx.begin(), idx.end());
  };
  // Many walls: one wall a thread, each scanned in order; few: each wall's scan shared out.
  const bool by_wall = walls.size() >= 8;
#pragma omp parallel for schedule(dynamic, 4) if (by_wall)
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Wall& wall = walls[w];
    std::vector<std::uint32_t>& idx = wall_contacts_[w].idx;
    if (wall.type == WallType::Segment) {
      segment_candidates(wall, idx);
    } else if (by_wall) {
      for (std::size_t i = 0; i < n; ++i)
        if (near(wall, i)) idx.push_back(static_cast<std::uint32_t>(i));
    } else {
      std::vector<std::uint8_t> is_near(n);
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
      for (std::size_t i = 0; i < n; ++i) is_near[i] = near(wall, i);
      for (std::size_t i = 0; i < n; ++i)
        if (is_near[i]) idx.push_back(static_cast<std::uint32_t>(i));
    }
  }
  grid_ = CellGrid{};  // scratch of the build: 9-10 B a particle held until the next one for nothing
  for (std::size_t w = 0; w < walls.size(); ++w) {
    WallContacts& wc = wall_contacts_[w];
    const std::size_t m = wc.idx.size();
    wc.history.assign(m, {});
    wc.f.assign(m, Vec3::Zero());
    wc.t.assign(m, Vec3::Zero());
    wc.c.assign(m, Vec3::Zero());
    wc.fn.assign(m, 0.0);
    wc.active.assign(m, 0);
    const auto& kw = kept_wall[w];
    if (!kw.empty()) {
      for (std::size_t e = 0; e < m; ++e) {
        const Gid g = particles.gid[wc.idx[e]];
        auto it = std::lower_bound(kw.begin(), kw.end(), g, [](const KeptWall& k, Gid v) { return k.gid < v; });
        if (it != kw.end() && it->gid == g) {
          wc.history[e] = it->h;
          wc.active[e] = 1;
        }
      }
    }
  }

  x_build_ = particles.x;
  build_follows_box_ = walls.empty();
  build_reach_ = reach;
  box_length_build_ = box.length();
  wall_point_build_.resize(walls.size());
  wall_radius_build_.resize(walls.size());
  for (std::size_t w = 0; w < walls.size(); ++w) {
    wall_point_build_[w] = walls[w].point;
    wall_radius_build_[w] = walls[w].radius;
  }
  max_disp2_ = 0.0;
  ++builds_;
}

PairEntry System::linked_entry(const LinkEnds& L, std::size_t k) const {
  const std::uint32_t a = L.i[k], b = L.j[k];
  return a < b ? PairEntry{a, b, L.image[k]} : PairEntry{b, a, negate_image(L.image[k])};
}

PairExclusions System::linked_pairs() const {
  std::vector<PairEntry> e;
  e.reserve(bonds.size());
  for (std::size_t b = 0; b < bonds.size(); ++b)
    if (!bonds.broken(b)) e.push_back(linked_entry(bonds, b));
  visit_interfaces(interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k)
      if (!(set.state[k].flags & kInterfaceDead)) e.push_back(linked_entry(set.links, k));
  });
  PairExclusions x;
  if (e.empty()) return x;
  const std::size_t n = particles.size();
  x.start.assign(n + 1, 0);
  for (const PairEntry& p : e) ++x.start[p.i + 1];
  for (std::size_t i = 0; i < n; ++i) x.start[i + 1] += x.start[i];
  x.j.resize(e.size());
  x.image.resize(e.size());
  std::vector<std::uint32_t> fill(x.start.begin(), x.start.end() - 1);
  for (const PairEntry& p : e) {
    const std::uint32_t k = fill[p.i]++;
    x.j[k] = p.j;
    x.image[k] = p.image;
  }
  return x;
}

// The pairs of links that broke in this force evaluation join the list, each after its first
// particle's pairs, with an empty history: the pair law acts across them from the next step.
void System::release_pairs() {
  std::sort(released_.begin(), released_.end());
  released_.erase(std::unique(released_.begin(), released_.end()), released_.end());
  const std::vector<std::uint32_t> moved = list_.insert(released_);
  const std::size_t np = list_.pairs();
  std::visit(
      [&](auto& pi) {
        using Law = typename std::decay_t<decltype(pi)>::LawType;
        auto& st = pi.state;
        auto remap = [&](auto& v, auto empty) {
          std::decay_t<decltype(v)> out(np, empty);
          for (std::size_t p = 0; p < moved.size(); ++p) out[moved[p]] = v[p];
          v.swap(out);
        };
        remap(st.history, typename Law::History{});
        remap(st.f, Vec3::Zero().eval());
        if constexpr (Law::kMoments) {
          remap(st.ti, Vec3::Zero().eval());
          remap(st.tj, Vec3::Zero().eval());
        }
        remap(st.fn, Real{0});
        remap(st.active, std::uint8_t{0});
      },
      pair_model);
  released_.clear();
}

void System::sort_bonds() {
  const std::size_t nb = bonds.size(), n = particles.size();
  auto before = [&](std::uint32_t a, std::uint32_t b) {
    if (bonds.i[a] != bonds.i[b]) return bonds.i[a] < bonds.i[b];
    return bonds.j[a] != bonds.j[b] ? bonds.j[a] < bonds.j[b] : a < b;
  };
  bool sorted = true;
  for (std::size_t b = 1; b < nb && sorted; ++b) sorted = !before(static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(b - 1));
  if (!sorted) {
    std::vector<std::uint32_t> order(nb);
    for (std::size_t b = 0; b < nb; ++b) order[b] = static_cast<std::uint32_t>(b);
    std::sort(order.begin(), order.end(), before);
    bonds.permute(order);
    std::vector<std::uint32_t> new_index(nb);
    for (std::size_t k = 0; k < nb; ++k) new_index[order[k]] = static_cast<std::uint32_t>(k);
    for (BreakEvent& e : breaks_) e.bond = new_index[e.bond];
  } else {
    bonds.shrink_to_fit();  // permute() makes exact-size arrays; a store read in order has slack
  }
  // Owned ranges (by i); the bonds between blocks of the bond kernel, each with a slot for its
  // force (consecutive in bond order within the block of its i end), and, per particle, the
  // slots of the bonds between blocks of which it is the j end, in slot order.
  bond_own_start_.assign(n + 1, 0);
  for (std::size_t b = 0; b < nb; ++b) ++bond_own_start_[bonds.i[b] + 1];
  for (std::size_t k = 0; k < n; ++k) bond_own_start_[k + 1] += bond_own_start_[k];
  const std::size_t block = bond_particle_block(n);
  const std::size_t blocks = blocks_of(n, block);
  cross_start_.assign(blocks + 1, 0);
  cross_rstart_.assign(n + 1, 0);
  for (std::size_t b = 0; b < nb; ++b) {
    if (bonds.i[b] / block == bonds.j[b] / block) continue;
    ++cross_start_[bonds.i[b] / block + 1];
    ++cross_rstart_[bonds.j[b] + 1];
  }
  for (std::size_t k = 0; k < blocks; ++k) cross_start_[k + 1] += cross_start_[k];
  for (std::size_t k = 0; k < n; ++k) cross_rstart_[k + 1] += cross_rstart_[k];
  const std::uint32_t cross = blocks ? cross_start_[blocks] : 0;
  cross_f_.assign(cross, Vec3::Zero());
  cross_f_.shrink_to_fit();
  cross_rslot_.resize(cross);
  cross_rslot_.shrink_to_fit();
  std::vector<std::uint32_t> fill(cross_rstart_.begin(), cross_rstart_.end() - 1);
  std::uint32_t slot = 0;
  for (std::size_t b = 0; b < nb; ++b)
    if (bonds.i[b] / block != bonds.j[b] / block) cross_rslot_[fill[bonds.j[b]]++] = slot++;
}

std::size_t System::bond_virial_blocks() const {
  return bonds.size() ? blocks_of(particles.size(), bond_particle_block(particles.size())) : 0;
}

bool System::bond_index_fits() const {
  const std::size_t n = particles.size();
  return bond_own_start_.empty() ||
         (bond_own_start_.size() == n + 1 && cross_start_.size() == blocks_of(n, bond_particle_block(n)) + 1);
}

// A link's periodic image is the nearest one (links are much shorter than half the box).
void System::link_images(LinkEnds& links) {
  const Vec3 L = box.length();
  for (std::size_t b = 0; b < links.size(); ++b) {
    const Vec3 d = particles.x[links.j[b]] - particles.x[links.i[b]];
    int img[3] = {0, 0, 0};
    for (int a = 0; a < dim; ++a)
      if (box.periodic[a]) img[a] = std::clamp(static_cast<int>(-std::lround(d[a] / L[a])), -1, 1);
    links.image[b] = pack_image(img[0], img[1], img[2]);
  }
}

Vec3 System::interface_shift(std::size_t k) const {
  return std::visit(
      [&](const auto& set) -> Vec3 {
        if constexpr (std::is_same_v<std::decay_t<decltype(set)>, std::monostate>) {
          return Vec3::Zero();
        } else {
          int ix, iy, iz;
          unpack_image(set.links.image[k], ix, iy, iz);
          return box.image_shift(ix, iy, iz);
        }
      },
      interfaces);
}

template <class Law>
void System::interface_kernel(InterfaceSet<Law>& set) {
  const std::size_t ne = set.size();
  const auto& X = particles.x;
  const auto& V = particles.v;
  const auto& W = particles.w;
  const auto& R = particles.radius;
  const LinkTopology& L = set.links;
  Vec3 shifts[27];
  image_shifts(box, shifts);
  const bool vir = track_stress;
  const bool weigh = has_ghosts_;  // a decomposed part: interfaces with ghosts count by share
  const std::uint8_t* FX = particles.fix.data();
  const bool rot = rotation;
  const int d = dim;
  const Real dt_inc = dt_increment_;
  const std::size_t vblock0 = blocks_of(particles.size(), kPairBlock) + bond_virial_blocks();
  const std::size_t blocks = blocks_of(ne, kBondBlock);
  interface_events_in_block_.assign(blocks, 0);
  // geometry() fills the law's view of interface k at this step and its Place (the vectors from
  // the grains' centres to the contact point and between the centres); record() writes its result.
  struct Place {
    Vec3 ai, aj, dvec;
  };
  auto geometry = [&](std::size_t k, InterfaceGeom& g, Place& c) __attribute__((always_inline)) {
    const std::uint32_t i = L.i[k], j = L.j[k];
    c.dvec = X[j] + shifts[L.image[k]] - X[i];
    const Real dist = c.dvec.norm();
    g.n = dist > 0 ? Vec3(c.dvec / dist) : Vec3::UnitX();
    g.gap = dist - R[i] - R[j];
    g.r_i = R[i];
    g.r_j = R[j];
    g.dt = dt_inc;
    g.dim = d;
    c.ai = (R[i] + 0.5 * g.gap) * g.n;   // centre of i -> contact point
    c.aj = -(R[j] + 0.5 * g.gap) * g.n;  // centre of j -> contact point
    g.v_rel = V[j] - V[i];
    g.w_rel = Vec3::Zero();
    if (rot) {
      g.v_rel += W[j].cross(c.aj) - W[i].cross(c.ai);
      g.w_rel = W[j] - W[i];
      g.spin_n = 0.5 * (W[i] + W[j]).dot(g.n);
    }
  };
  auto record = [&](std::size_t k, const InterfaceResult& res, const Place& c, VirialSum& virial, std::uint32_t& events)
                    __attribute__((always_inline)) {
    if (res.broke || (set.state[k].flags & kInterfaceDead)) ++events;
    set.f[k] = -res.force;
    set.ti[k] = c.ai.cross(-res.force) - res.moment;
    set.tj[k] = c.aj.cross(res.force) + res.moment;
    set.fn[k] = res.fn;
    if (vir) virial.add(c.dvec, weigh ? virial_share(FX[L.i[k]], FX[L.j[k]]) * res.force : res.force);
  };
  // The partner of the interface 16 on: its order is spatial, not sequential (flat_joint_rock
  // at 97 336, 1 thread: +2.5%).
  auto ahead = [&](std::size_t k) __attribute__((always_inline)) {
    if (k + 16 >= ne) return;
    const std::uint32_t j = L.j[k + 16];
    __builtin_prefetch(&X[j]);
    __builtin_prefetch(&V[j]);
    __builtin_prefetch(&R[j]);
    if (rot) __builtin_prefetch(&W[j]);
  };
  // Flat joints go eight at a time, one per lane, where the CPU has AVX-512: their whole step
  // (FlatJoint::step_lanes), or with interface_lanes off each one's geometry and frame alone and
  // the elements in lanes (FlatJoint::step_elements8); the same bits as one at a time, recorded in
  // entry order.
  bool in_lanes = false;
  bool whole = false;  // the geometry and frames in lanes too
  FlatJoint::Grains grains;
  if constexpr (std::is_same_v<Law, FlatJoint>) {
    in_lanes = FlatJoint::batches();
    whole = in_lanes && interface_lanes;
    grains = {reinterpret_cast<const Real*>(X.data()), reinterpret_cast<const Real*>(V.data()),
              rot ? reinterpret_cast<const Real*>(W.data()) : nullptr, R.data(), shifts[0].data(), dt_inc, d};
  }
  ChunkSchedule sched(blocks, 1);
#pragma omp parallel if (ne >= kParallelMin)
  for (std::size_t blk : sched.items()) {
    VirialSum virial;
    std::uint32_t events = 0;
    const std::size_t end = std::min(ne, (blk + 1) * kBondBlock);
    if constexpr (std::is_same_v<Law, FlatJoint>) {
      if (in_lanes) {
        constexpr std::size_t kL = FlatJoint::kLanes;
        constexpr std::size_t kElementsAhead = 16;
        std::size_t idx[kL];
        Place place[kL];
        Real gap[kL];
        FlatJoint::StepFrame frame[kL];
        FlatJoint::Element* el[kL];
        FlatJoint::ElementSums sums[kL];
        std::uint32_t li[kL], lj[kL], limg[kL];
        FlatJoint::State* ls[kL];
        FlatJoint::LaneResult lres[kL];
        std::size_t count = 0;
        // The whole step in lanes (FlatJoint::step_lanes), an interface it leaves out alone; or,
        // without interface_lanes, each interface's geometry and frame alone and the elements in
        // lanes.
        auto flush = [&] {
          if (whole) {
            for (std::size_t q = count; q < kL; ++q) {
              li[q] = li[0];
              lj[q] = lj[0];
              limg[q] = limg[0];
              ls[q] = ls[0];
            }
            const unsigned taken = FlatJoint::step_lanes(set.params, grains, li, lj, limg, ls, count, lres);
            for (std::size_t q = 0; q < count; ++q) {
              const std::size_t k = idx[q];
              if ((taken >> q) & 1) {
                const FlatJoint::LaneResult& r = lres[q];
                if (FlatJoint::finish(set.state[k], r.sums, r.gap).broke || (set.state[k].flags & kInterfaceDead)) ++events;
                set.f[k] = r.f;
                set.ti[k] = r.ti;
                set.tj[k] = r.tj;
                set.fn[k] = r.fn;
                if (vir) {
                  const Vec3 force = -r.f;  // on j, as record() adds it
                  virial.add(r.dvec, weigh ? Vec3(virial_share(FX[L.i[k]], FX[L.j[k]]) * force) : force);
                }
              } else {
                InterfaceGeom g;
                Place c;
                geometry(k, g, c);
                record(k, Law::evaluate(set.params, set.state[k], g), c, virial, events);
              }
            }
            count = 0;
            return;
          }
          FlatJoint::step_elements8(frame, set.params, el, count, sums);
          for (std::size_t q = 0; q < count; ++q)
            record(idx[q], FlatJoint::finish(set.state[idx[q]], sums[q], gap[q]), place[q], virial, events);
          count = 0;
        };
        for (std::size_t k = blk * kBondBlock; k < end; ++k) {
          ahead(k);
          auto& s = set.state[k];
          if (s.flags & kInterfaceDead) continue;
          idx[count] = k;
          if (whole) {
            li[count] = L.i[k];
            lj[count] = L.j[k];
            limg[count] = L.image[k];
            ls[count] = &s;
          } else {
            InterfaceGeom g;
            geometry(k, g, place[count]);
            gap[count] = g.gap;
            FlatJoint::step_frame(set.params, s, g, frame[count]);
            el[count] = s.el.data();
          }
          // The kernel reads element e of every lane together, from eight allocations, which the
          // hardware prefetcher cannot follow: the elements are fetched kElementsAhead interfaces
          // before they join a batch.
          if (k + kElementsAhead < ne) {
            const auto& ahead_el = set.state[k + kElementsAhead].el;
            const char* const e0 = reinterpret_cast<const char*>(ahead_el.data());
            const std::size_t bytes = ahead_el.size() * sizeof(FlatJoint::Element);
            for (std::size_t b = 0; b < bytes; b += 64) __builtin_prefetch(e0 + b, 1);
            if (bytes) __builtin_prefetch(e0 + bytes - 1, 1);
          }
          if (++count == kL) flush();
        }
        if (count) flush();
        interface_events_in_block_[blk] = events;
        if (vir) virial_blocks_[vblock0 + blk] = virial.matrix();
        continue;
      }
    }
    for (std::size_t k = blk * kBondBlock; k < end; ++k) {
      ahead(k);
      auto& s = set.state[k];
      if (s.flags & kInterfaceDead) continue;
      InterfaceGeom g;
      Place c;
      geometry(k, g, c);
      record(k, Law::evaluate(set.params, s, g), c, virial, events);
    }
    interface_events_in_block_[blk] = events;
    if (vir) virial_blocks_[vblock0 + blk] = virial.matrix();
  }
  // Report breaks in entry order; a removed interface hands its pair back to the pair law.
  for (std::size_t blk = 0; blk < blocks; ++blk) {
    if (!interface_events_in_block_[blk]) continue;
    const std::size_t end = std::min(ne, (blk + 1) * kBondBlock);
    for (std::size_t k = blk * kBondBlock; k < end; ++k) {
      auto& s = set.state[k];
      if constexpr (std::is_same_v<Law, FlatJoint>) {
        for (std::size_t e = 0; e < s.el.size(); ++e) {
          auto& el = s.el[e];
          const std::uint8_t mode = el.flags & (kInterfaceBrokeTension | kInterfaceBrokeShear);
          if (mode && !(el.flags & kInterfaceBreakRecorded)) {
            el.flags |= kInterfaceBreakRecorded;
            interface_breaks_.push_back({static_cast<std::uint32_t>(k), step, time, mode, static_cast<std::int16_t>(e)});
            ++break_records_;
          }
        }
      } else {
        const std::uint8_t mode = s.flags & (kInterfaceBrokeTension | kInterfaceBrokeShear);
        if (mode && !(s.flags & kInterfaceBreakRecorded)) {
          s.flags |= kInterfaceBreakRecorded;
          interface_breaks_.push_back({static_cast<std::uint32_t>(k), step, time, mode});
          ++break_records_;
        }
      }
      if ((s.flags & kInterfaceDead) && !(s.flags & kInterfaceDeadRecorded)) {
        s.flags |= kInterfaceDeadRecorded;
        released_.push_back(linked_entry(L, k));
        set.f[k].setZero();
        set.ti[k].setZero();
        set.tj[k].setZero();
        set.fn[k] = 0.0;
      }
    }
  }
}

std::vector<System::SavedContact> System::linear_contacts() const {
  std::vector<SavedContact> out;
  if (const auto* pi = std::get_if<PairInteraction<LinearContact>>(&pair_model))
    for (std::size_t i = 0; i < list_.particles(); ++i)
      for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p)
        if (pi->state.active[p] && LinearContact::has_history(pi->state.history[p]))
          out.push_back({particles.gid[i], particles.gid[list_.j[p]], pi->state.history[p].shear});
  return out;
}

std::vector<System::SavedWallContact> System::wall_contact_history() const {
  std::vector<SavedWallContact> out;
  for (std::size_t w = 0; w < wall_contacts_.size(); ++w) {
    const WallContacts& wc = wall_contacts_[w];
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e] && LinearContact::has_history(wc.history[e]))
        out.push_back({static_cast<std::uint32_t>(w), particles.gid[wc.idx[e]], wc.history[e].shear});
  }
  return out;
}

void System::forget_lists() {
  list_ = PairList{};
  std::visit([](auto& pi) { pi.state.resize(0); }, pair_model);
  released_.clear();
  bond_own_start_.clear();
  cross_start_.clear();
  cross_rstart_.clear();
  cross_rslot_.clear();
  cross_f_.clear();
  wall_contacts_.clear();
  index_of_gid_.clear();
  x_build_.clear();
  build_follows_box_ = false;
  std::vector<Vec3>().swap(f_damp_);
  std::vector<Vec3>().swap(t_damp_);
  virial_blocks_.clear();
  bond_breaks_in_block_.clear();
  interface_events_in_block_.clear();
  breaks_.clear();
  interface_breaks_.clear();
  max_disp2_ = 0.0;
}

void System::adopt_damping(std::vector<Vec3> f, std::vector<Vec3> t) {
  const std::size_t n = particles.size();
  if (!f.empty() && (f.size() != n || (t.size() != (particles.rotational ? n : 0))))
    throw RunError(fmt::format("adopt_damping: {} forces and {} moments for {} particles", f.size(), t.size(), n));
  f_damp_ = std::move(f);
  t_damp_ = std::move(t);
}

std::size_t System::interface_count() const {
  return std::visit(
      [](const auto& set) -> std::size_t {
        if constexpr (std::is_same_v<std::decay_t<decltype(set)>, std::monostate>) return 0;
        else return set.size();
      },
      interfaces);
}

bool System::needs_rebuild() const {
  const Real skin = neighbor.skin;
  const Real disp = std::sqrt(max_disp2_);
  // How much closer the box's deformation since the build has brought two particles.
  Real box_change = 0.0;
  if (build_follows_box_) {
    // The build positions moved with the box, so disp leaves out the homogeneous deformation,
    // and the separation r of a pair is its build separation r_b scaled by L / L_b on each axis
    // (images included) plus the two ends' disp: |r| >= (1 - shrink) |r_b| - 2 disp. A pair left
    // out of the list was at least reach + skin apart, so it cannot touch while
    // 2 disp + shrink (reach + skin) <= skin. A box ten times larger rebuilds as often.
    Real shrink = 0.0;
    const Vec3 L = box.length();
    for (int a = 0; a < dim; ++a) shrink = std::max(shrink, 1.0 - L[a] / box_length_build_[a]);
    box_change = shrink * (build_reach_ + skin);
  } else {
    // The build positions stayed: disp counts the deformation's displacement too, at most half
    // the box's change on each side, and a pair across a periodic boundary is also brought
    // closer by the change of its image's shift.
    box_change = (box.length() - box_length_build_).cwiseAbs().maxCoeff();
  }
  if (2.0 * disp + box_change > skin) return true;
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Real wd = (walls[w].point - wall_point_build_[w]).norm() + std::abs(walls[w].radius - wall_radius_build_[w]);
    if (disp + wd > skin) return true;
  }
  return false;
}

bool System::pairs_in_lanes() const {
  const auto* pi = std::get_if<PairInteraction<LinearContact>>(&pair_model);
  if (!pi || !vector_pairs || !linear_pairs_vector() || pi->params.table.empty()) return false;
  const auto& t = pi->params.table;
  const LinearContact::Params& q0 = t.front();
  return std::all_of(t.begin(), t.end(), [&](const LinearContact::Params& q) {
    return q.emod == q0.emod && q.krat == q0.krat && q.fric == q0.fric && q.dn == q0.dn && q.ds == q0.ds;
  });
}

template <class Law>
void System::pair_kernel(PairInteraction<Law>& pi, Real dt_inc) {
  const std::size_t n = particles.size();
  const auto& X = particles.x;
  const auto& V = particles.v;
  const auto& W = particles.w;
  const auto& R = particles.radius;
  const auto& IM = particles.inv_mass;
  const auto& T = particles.type;
  Vec3 shifts[27];
  image_shifts(box, shifts);
  auto& st = pi.state;
  const auto& table = pi.params;
  const int d = dim;
  const bool rot = rotation;
  const bool vir = track_stress;
  const bool weigh = has_ghosts_;  // a decomposed part: interactions with ghosts count by share
  const auto& FX = particles.fix;
  bool uses_mass = false;  // the linear law's dashpots (beta_n, beta_s) need the reduced mass
  if constexpr (std::is_same_v<Law, LinearContact>)
    for (const auto& prm : table.table) uses_mass |= prm.dn > 0.0 || prm.ds > 0.0;
  const std::size_t blocks = blocks_of(n, kPairBlock);
  // The linear law with one parameter set goes 8 pairs at a time where the CPU has AVX-512 (the
  // loop's results bit for bit: linear_pairs.hpp).
  bool lanes = false;
  LinearPairArgs la{};
  if constexpr (std::is_same_v<Law, LinearContact>) {
    lanes = pairs_in_lanes();
    if (lanes)
      la = {X.data(), V.data(), rot ? W.data() : nullptr, R.data(), IM.data(), FX.data(), list_.start.data(),
            list_.j.data(), list_.image.data(), shifts, st.history.data(), st.f.data(), st.ti.data(), st.tj.data(),
            st.fn.data(), st.active.data(), table.table.front(), dt_inc, d, vir, weigh, uses_mass};
  }
  ChunkSchedule sched(blocks, kStreamChunk / kPairBlock);
#pragma omp parallel if (n >= kParallelMin)
  for (std::size_t b : sched.items()) {
    VirialSum virial;
    const std::size_t end = std::min(n, (b + 1) * kPairBlock);
    if (lanes) {
      linear_pairs_avx512(la, b * kPairBlock, end, virial);
      if (vir) virial_blocks_[b] = virial.matrix();
      continue;
    }
    for (std::size_t i = b * kPairBlock; i < end; ++i) {
      for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
        const std::uint32_t j = list_.j[p];
        const Vec3 dvec = X[j] + shifts[list_.image[p]] - X[i];
        const Real reach = R[i] + R[j];
        const Real dist2 = dvec.squaredNorm();
        if (dist2 >= reach * reach) {
          if (st.active[p]) {
            st.active[p] = 0;
            st.history[p] = {};
            st.f[p].setZero();
            if constexpr (Law::kMoments) {
              st.ti[p].setZero();
              st.tj[p].setZero();
            }
            st.fn[p] = 0.0;
          }
          continue;
        }
        PairGeom g;
        g.dist = std::sqrt(dist2);
        g.n = g.dist > 0 ? Vec3(dvec / g.dist) : Vec3::UnitX();
        g.reach = reach;
        g.overlap = reach - g.dist;
        const Vec3 ai = (R[i] - 0.5 * g.overlap) * g.n;   // centre of i -> contact point
        const Vec3 aj = -(R[j] - 0.5 * g.overlap) * g.n;  // centre of j -> contact point
        g.v_rel = V[j] - V[i];
        if (rot) g.v_rel += W[j].cross(aj) - W[i].cross(ai);
        g.m_c = 0.0;  // only the dashpots use it: a division saved per contact without them
        if (uses_mass) {
          const Real im = IM[i] + IM[j];
          g.m_c = im > 0 ? 1.0 / im : 0.0;
        }
        const auto& prm = table.at(T[i], T[j]);
        const Stiffness k = Law::stiffness(prm, R[i], R[j], d);
        const PairResult res = Law::evaluate(prm, k, g, dt_inc, st.history[p]);
        st.f[p] = -res.force;
        if constexpr (Law::kMoments) {
          st.ti[p] = ai.cross(-res.force);
          st.tj[p] = aj.cross(res.force);
        }
        st.fn[p] = res.fn;
        st.active[p] = res.sliding ? 2 : 1;
        if (vir) virial.add(dvec, weigh ? virial_share(FX[i], FX[j]) * res.force : res.force);
      }
    }
    if (vir) virial_blocks_[b] = virial.matrix();
  }
}

// Bonds are sorted by their i end (rebuild), so the bonds a particle owns are contiguous. The
// kernel walks fixed blocks of particles; a bond with both ends in the block adds its force to
// both there (in bond order), and a bond to another block keeps its force on j in its slot,
// which gather adds. Each particle's sum is the same for any thread count.
namespace {

// What one block of the bond kernel reads and writes, as plain pointers held in the block's own
// registers: the flags are bytes, and a store through a byte pointer may alias anything, so
// pointers the block had to load from a shared structure would be loaded again after every
// bond's flags store.
struct BondBlockArgs {
  const Vec3* x;
  const Vec3* v;
  Vec3* f;
  const std::uint8_t* fix;
  const std::uint32_t* own;  // the bonds of particle i are own[i] .. own[i + 1]
  const std::uint32_t* j;
  const std::uint8_t* image;
  const std::uint8_t* cls;
  const Real* r0;
  Real* req;  // null while no bond's r_eq has moved from r_0
  std::uint8_t* flags;
  Vec3* cross_f;  // the forces on j of the bonds between blocks, in slot order
  const Vec3* shifts;
  const SpringBond::Params* prm;
  Real eps_pd;
};

// The sums of a block in lanes. A particle's bonds are taken in groups of kLanes (bonds own[i] +
// kLanes g .. own[i] + kLanes g + kLanes - 1), and the bond at position k of its group adds to lane
// k: of the owner's sum over its groups, and of the block's virial over all its particles. Each
// sum of lanes is then taken in one fixed tree (lane_tree). The vector kernel holds one lane per
// vector element, so both kernels add the same numbers in the same order.
constexpr unsigned kLanes = kBondLanes;
inline Real lane_tree(const Real* v) { return ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7])); }

// How far ahead (in bonds) a block prefetches: the partners' positions and velocities, whose
// order is spatial but not sequential (a miss found only at its load stalls the bond), and r_0 and
// the partner indices, two of the five bond arrays the kernel reads in sequence. A fixed count per
// bond: a loop over a later particle's bonds ended at a point the branch predictor cannot know.
// last_bond is the block's last bond (read only if the block has bonds).
constexpr std::uint32_t kPrefetchBonds = 64;
inline void prefetch_bond_ahead(const BondBlockArgs& a, std::uint32_t b, std::uint32_t last_bond) {
  const std::uint32_t jb = a.j[std::min(b + kPrefetchBonds, last_bond)];
  __builtin_prefetch(&a.x[jb]);
  __builtin_prefetch(&a.v[jb]);
}
inline void prefetch_streams_ahead(const BondBlockArgs& a, std::uint32_t b, std::uint32_t last_bond) {
  __builtin_prefetch(a.r0 + std::min(b + kPrefetchBonds, last_bond));
  __builtin_prefetch(a.j + std::min(b + 2 * kPrefetchBonds, last_bond));
}
inline std::uint32_t last_bond_of(const std::uint32_t* own, std::size_t begin, std::size_t end) {
  return own[end] > own[begin] ? own[end] - 1 : own[begin];
}

// One block [begin, end) of particles, whose first bond between blocks has slot `slot`. kVir:
// sum the virial; kWeigh: a decomposed part, whose bonds to ghosts count by share; kReq: the bonds
// hold r_eq. Returns the bonds that broke; adds the block's virial to `virial_out`.
//
// A bond's force fj on its j end goes -fj to the owner's lane sum; +fj to j's block accumulator
// (j in the block) or into the bond's slot (j in another block); a bond to the owner's own
// periodic image (j == i) adds to neither, as its two ends' forces cancel. Bonds to j in the block
// add in bond order; the owner's lane sum is subtracted from its accumulator after its last bond.
template <bool kVir, bool kWeigh, bool kReq>
std::uint32_t bond_block(const BondBlockArgs& a, std::size_t begin, std::size_t end, std::uint32_t slot,
                         CentralVirialSum& virial_out) {
  const Vec3* const X = a.x;
  const Vec3* const V = a.v;
  const std::uint8_t* const FX = a.fix;
  const std::uint32_t* const own = a.own;
  const std::uint32_t* const bj = a.j;
  const std::uint8_t* const img = a.image;
  const std::uint8_t* const cls = a.cls;
  const Real* const r0 = a.r0;
  Real* const req = a.req;
  std::uint8_t* const flags = a.flags;
  Vec3* const fc = a.cross_f;
  const Vec3* const shifts = a.shifts;
  const SpringBond::Params* const prm = a.prm;
  const Real eps_pd = a.eps_pd;
  std::uint32_t broke = 0;
  Vec3 acc[kBondBlockMax];
  for (std::size_t k = 0; k < end - begin; ++k) acc[k].setZero();
  alignas(64) Real vir[6][kLanes] = {};  // xx, yy, zz, xy, xz, yz
  const std::uint32_t last_bond = last_bond_of(own, begin, end);
  for (std::size_t i = begin; i < end; ++i) {
    const Vec3 xi = X[i], vi = V[i];
    alignas(64) Real fo[3][kLanes] = {};  // the owner's sum of its bonds' fj
    for (std::uint32_t b = own[i]; b < own[i + 1]; ++b) {
      const unsigned k = (b - own[i]) % kLanes;
      prefetch_bond_ahead(a, b, last_bond);
      if (k == 0) prefetch_streams_ahead(a, b, last_bond);
      const std::uint32_t j = bj[b];
      const bool inside = j - begin < end - begin;  // unsigned: j in [begin, end)
      Vec3* fj_out = inside ? &acc[j - begin] : &fc[slot++];
      if (flags[b] & kBondBroken) continue;  // its slot was cleared when it broke
      const Vec3 dvec = X[j] + shifts[img[b]] - xi;
      const Real r2 = dvec.squaredNorm();
      // 1 / r as r / r^2: the square root and the division both start from r^2, so neither
      // waits for the other (within 1.5 ulp of 1 / r).
      const Real r = std::sqrt(r2);
      const Real inv_r = r * (1.0 / r2);
      const Vec3 rhat = dvec * inv_r;
      const Real vn = rhat.dot(V[j] - vi);
      SpringBond::State st{r0[b], kReq ? req[b] : r0[b], flags[b]};
      const Real f = SpringBond::evaluate_fast(prm[cls[b]], st, r, inv_r, vn, eps_pd);
      flags[b] = st.flags;
      if constexpr (kReq) req[b] = st.req;
      if (st.flags & kBondBroken) {
        if (!inside) fj_out->setZero();
        ++broke;
        continue;
      }
      const Vec3 fj = f * rhat;
      if (j != i) {
        for (int c = 0; c < 3; ++c) fo[c][k] += fj[c];
        if (inside) *fj_out += fj;
        else *fj_out = fj;
      }
      if constexpr (kVir) {
        const Vec3 fw = kWeigh ? Vec3(virial_share(FX[i], FX[j]) * fj) : fj;
        vir[0][k] += dvec.x() * fw.x();
        vir[1][k] += dvec.y() * fw.y();
        vir[2][k] += dvec.z() * fw.z();
        vir[3][k] += dvec.x() * fw.y();
        vir[4][k] += dvec.x() * fw.z();
        vir[5][k] += dvec.y() * fw.z();
      }
    }
    Vec3& fi = acc[i - begin];
    for (int c = 0; c < 3; ++c) fi[c] -= lane_tree(fo[c]);
  }
  for (std::size_t k = begin; k < end; ++k) a.f[k] = acc[k - begin];
  if constexpr (kVir) {
    virial_out.xx += lane_tree(vir[0]);
    virial_out.yy += lane_tree(vir[1]);
    virial_out.zz += lane_tree(vir[2]);
    virial_out.xy += lane_tree(vir[3]);
    virial_out.xz += lane_tree(vir[4]);
    virial_out.yz += lane_tree(vir[5]);
  }
  return broke;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define GRAINLAB_AVX512_BONDS 1
// The block of bond_block<kVir, kWeigh, kReq> with each particle's bonds evaluated 8 at a time
// (AVX-512), a bond per lane of kLanes: the partners' positions and velocities loaded and
// transposed, the law of evaluate_fast (plastic flow included) applied lane by lane with the same
// operations in the same order (no fused multiply-adds: the build contracts none), the owner's and
// the virial's lane sums held in vectors, the forces on partners in the block added in bond order
// and those on partners in other blocks written to their slots. So the forces, flags, r_eq and
// virial are bit for bit those of the scalar block.
GRAINLAB_AVX512_WARNINGS_OFF
// The sum of 8 lanes in lane_tree's order: ((v0 + v4) + (v2 + v6)) + ((v1 + v5) + (v3 + v7)).
__attribute__((target("avx512f,avx512vl,avx512bw,avx512dq"))) inline double lane_tree(__m512d v) {
  const __m512d t = _mm512_add_pd(v, _mm512_shuffle_f64x2(v, v, _MM_SHUFFLE(1, 0, 3, 2)));  // v_k + v_(k+4)
  const __m256d lo = _mm512_castpd512_pd256(t);
  const __m256d u = _mm256_add_pd(lo, _mm256_permute2f128_pd(lo, lo, 1));  // t_0 + t_2, t_1 + t_3
  const __m128d w = _mm256_castpd256_pd128(u);
  return _mm_cvtsd_f64(_mm_add_sd(w, _mm_unpackhi_pd(w, w)));
}

template <bool kVir, bool kWeigh, bool kReq>
__attribute__((target("avx512f,avx512vl,avx512bw,avx512dq")))
std::uint32_t bond_block_avx512(const BondBlockArgs& a, std::size_t begin, std::size_t end, std::uint32_t slot,
                                CentralVirialSum& virial_out) {
  const Vec3* const X = a.x;
  const Vec3* const V = a.v;
  const std::uint8_t* const FX = a.fix;
  const std::uint32_t* const own = a.own;
  const std::uint32_t* const bj = a.j;
  const std::uint8_t* const img = a.image;
  const std::uint8_t* const cls = a.cls;
  const Real* const r0 = a.r0;
  std::uint8_t* const flags = a.flags;
  double* const fcs = reinterpret_cast<double*>(a.cross_f);
  const double* const xs = reinterpret_cast<const double*>(X);
  const double* const vs = reinterpret_cast<const double*>(V);
  const double* const sh = reinterpret_cast<const double*>(a.shifts);
  const double* const pr = reinterpret_cast<const double*>(a.prm);
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(SpringBond::Params) == 4 * sizeof(double));
  std::uint32_t broke = 0;
  // The block's accumulators, then one spare for each lane with nothing to add (its own, so that
  // spare adds form no chain from lane to lane).
  Vec3 acc[kBondBlockMax + kLanes];
  for (std::size_t k = 0; k < end - begin; ++k) acc[k].setZero();
  for (unsigned k = 0; k < kLanes; ++k) acc[kBondBlockMax + k].setZero();
  const __m256i spare = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(kBondBlockMax)),
                                         _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  alignas(64) double ox[8], oy[8], oz[8];
  const __m512d zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0), half = _mm512_set1_pd(0.5);
  const __m512d pd_limit = _mm512_set1_pd(1.0 + a.eps_pd);
  const __m512i sign = _mm512_set1_epi64(static_cast<long long>(0x8000000000000000ULL));
  const __m256i broken_bit = _mm256_set1_epi32(kBondBroken), stretched_bit = _mm256_set1_epi32(kBondStretched);
  const __m256i plastic_bit = _mm256_set1_epi32(kBondPlastic);
  const __m256i first = _mm256_set1_epi32(static_cast<int>(begin));
  const __m256i span = _mm256_set1_epi32(static_cast<int>(end - begin));
  __m512d wxx = zero, wyy = zero, wzz = zero, wxy = zero, wxz = zero, wyz = zero;  // the virial's lanes
  const std::uint32_t last_bond = last_bond_of(own, begin, end);
  for (std::size_t i = begin; i < end; ++i) {
    const Vec3 xi = X[i], vi = V[i];
    const __m512d xix = _mm512_set1_pd(xi.x()), xiy = _mm512_set1_pd(xi.y()), xiz = _mm512_set1_pd(xi.z());
    const __m512d vix = _mm512_set1_pd(vi.x()), viy = _mm512_set1_pd(vi.y()), viz = _mm512_set1_pd(vi.z());
    const __m256i self_index = _mm256_set1_epi32(static_cast<int>(i));
    __m512d sx = zero, sy = zero, sz = zero;  // the owner's lane sums
    for (std::uint32_t b0 = own[i]; b0 < own[i + 1]; b0 += 8) {
      const unsigned cnt = std::min<std::uint32_t>(8, own[i + 1] - b0);
      const __mmask8 m = static_cast<__mmask8>((1u << cnt) - 1u);
#pragma GCC unroll 8
      for (unsigned k = 0; k < 8; ++k) prefetch_bond_ahead(a, b0 + k, last_bond);
      prefetch_streams_ahead(a, b0, last_bond);
      const __m256i j = _mm256_maskz_loadu_epi32(m, bj + b0);
      const __m256i fl = _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, flags + b0));
      const __mmask8 live = _mm256_mask_testn_epi32_mask(m, fl, broken_bit);  // its slot was cleared when it broke
      const __mmask8 ins = _mm256_mask_cmplt_epu32_mask(m, _mm256_sub_epi32(j, first), span);  // j in the block
      const __mmask8 self = _mm256_mask_cmpeq_epi32_mask(m, j, self_index);
      const __m256i im = _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, img + b0));
      const __m256i im3 = _mm256_add_epi32(_mm256_add_epi32(im, im), im);
      const __m256i c4 = _mm256_slli_epi32(_mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, cls + b0)), 2);
      // The image and the class are mostly the same for all 8 bonds: one load then, not a gather.
      const std::uint8_t img0 = img[b0], cls0 = cls[b0];
      const __m256i im0 = _mm256_set1_epi32(img0), cl0 = _mm256_set1_epi32(cls0 << 2);
      const bool one_image = _mm256_mask_cmpneq_epi32_mask(m, im3, _mm256_add_epi32(_mm256_add_epi32(im0, im0), im0)) == 0;
      const bool one_class = _mm256_mask_cmpneq_epi32_mask(m, c4, cl0) == 0;
      __m512d shx, shy, shz;
      if (one_image) {
        shx = _mm512_set1_pd(a.shifts[img0].x());
        shy = _mm512_set1_pd(a.shifts[img0].y());
        shz = _mm512_set1_pd(a.shifts[img0].z());
      } else {
        shx = _mm512_mask_i32gather_pd(zero, live, im3, sh, 8);
        shy = _mm512_mask_i32gather_pd(zero, live, im3, sh + 1, 8);
        shz = _mm512_mask_i32gather_pd(zero, live, im3, sh + 2, 8);
      }
      // dvec = X[j] + shift - x_i (lanes past the particle's bonds read X[0] and V[0])
      alignas(32) std::uint32_t jj[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(jj), j);
      __m512d xjx, xjy, xjz, vjx, vjy, vjz;
      avx512::load_lanes(xs, jj, xjx, xjy, xjz);
      avx512::load_lanes(vs, jj, vjx, vjy, vjz);
      const __m512d dx = _mm512_sub_pd(_mm512_add_pd(xjx, shx), xix);
      const __m512d dy = _mm512_sub_pd(_mm512_add_pd(xjy, shy), xiy);
      const __m512d dz = _mm512_sub_pd(_mm512_add_pd(xjz, shz), xiz);
      const __m512d r2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
      const __m512d r = _mm512_sqrt_pd(r2);
      const __m512d inv_r = _mm512_mul_pd(r, _mm512_div_pd(one, r2));  // as bond_block's
      const __m512d rx = _mm512_mul_pd(dx, inv_r), ry = _mm512_mul_pd(dy, inv_r), rz = _mm512_mul_pd(dz, inv_r);
      const __m512d dvx = _mm512_sub_pd(vjx, vix), dvy = _mm512_sub_pd(vjy, viy), dvz = _mm512_sub_pd(vjz, viz);
      const __m512d vn = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(rx, dvx), _mm512_mul_pd(ry, dvy)), _mm512_mul_pd(rz, dvz));
      // SpringBond::evaluate_fast (r_eq = r_0 unless kReq).
      const SpringBond::Params& p0 = a.prm[cls0];
      const __m512d kb = one_class ? _mm512_set1_pd(p0.kb) : _mm512_mask_i32gather_pd(one, live, c4, pr, 8);
      const __m512d eps_p = one_class ? _mm512_set1_pd(p0.eps_p) : _mm512_mask_i32gather_pd(one, live, c4, pr + 1, 8);
      const __m512d eps_max = one_class ? _mm512_set1_pd(p0.eps_max) : _mm512_mask_i32gather_pd(one, live, c4, pr + 2, 8);
      const __m512d gamma = one_class ? _mm512_set1_pd(p0.gamma) : _mm512_mask_i32gather_pd(one, live, c4, pr + 3, 8);
      const __m512d len0 = _mm512_maskz_loadu_pd(live, r0 + b0);
      const __mmask8 brk = _mm512_mask_cmp_pd_mask(live, r, _mm512_mul_pd(len0, _mm512_add_pd(one, eps_max)), _CMP_GT_OQ);
      const __mmask8 str = _mm512_mask_cmp_pd_mask(live & ~brk, r, _mm512_mul_pd(len0, pd_limit), _CMP_GE_OQ);
      __m256i nfl = _mm256_mask_or_epi32(fl, brk, fl, broken_bit);
      nfl = _mm256_mask_or_epi32(nfl, str, nfl, stretched_bit);
      __m512d req = len0;
      if constexpr (kReq) {
        // SpringBond::plastic_flow in the lanes of a plastic class (eps_p < eps_max).
        req = _mm512_maskz_loadu_pd(live, a.req + b0);
        const __mmask8 pl = _mm512_mask_cmp_pd_mask(live & ~brk, eps_p, eps_max, _CMP_LT_OQ);
        if (pl) {
          const __m512d eps = _mm512_sub_pd(_mm512_div_pd(r, req), one);
          const __mmask8 up = _mm512_mask_cmp_pd_mask(pl, eps, eps_p, _CMP_GT_OQ);
          const __mmask8 was = _mm256_mask_test_epi32_mask(pl & ~up, fl, plastic_bit);
          const __mmask8 down = _mm512_mask_cmp_pd_mask(
              was, eps, _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(eps_p), sign)), _CMP_LT_OQ);
          req = _mm512_mask_div_pd(req, up, r, _mm512_add_pd(one, eps_p));
          // std::max(r_0, x) is (r_0 < x) ? x : r_0, and max_pd(x, y) is (x > y) ? x : y.
          req = _mm512_mask_max_pd(req, down, _mm512_div_pd(r, _mm512_sub_pd(one, eps_p)), len0);
          nfl = _mm256_mask_or_epi32(nfl, up, nfl, plastic_bit);
        }
        _mm512_mask_storeu_pd(a.req + b0, live, req);
      }
      _mm_mask_storeu_epi8(flags + b0, live, _mm256_cvtepi32_epi8(nfl));
      const __m512d q = _mm512_mul_pd(req, inv_r);
      const __m512d fcm = _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(half, kb), req), _mm512_sub_pd(_mm512_mul_pd(q, q), one));
      const __m512d neg_kb = _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(kb), sign));
      // std::min(r - r_eq, r_eq eps_p) is (b < a) ? b : a, and min_pd(x, y) is (x < y) ? x : y.
      const __m512d ft = _mm512_mul_pd(neg_kb, _mm512_min_pd(_mm512_mul_pd(req, eps_p), _mm512_sub_pd(r, req)));
      const __m512d mc = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(r, req, _CMP_LE_OQ), one);
      const __m512d f = _mm512_sub_pd(_mm512_add_pd(ft, _mm512_mul_pd(mc, _mm512_sub_pd(fcm, ft))), _mm512_mul_pd(gamma, vn));
      // fj of the intact bonds; zero in every other lane (a bond that broke now clears its slot).
      const __mmask8 ok = live & ~brk;
      const __m512d fx = _mm512_maskz_mul_pd(ok, f, rx), fy = _mm512_maskz_mul_pd(ok, f, ry), fz = _mm512_maskz_mul_pd(ok, f, rz);
      const __mmask8 pair = ok & ~self;
      sx = _mm512_mask_add_pd(sx, pair, sx, fx);
      sy = _mm512_mask_add_pd(sy, pair, sy, fy);
      sz = _mm512_mask_add_pd(sz, pair, sz, fz);
      if constexpr (kVir) {
        __m512d wx = fx, wy = fy, wz = fz;
        if constexpr (kWeigh) {  // virial_share: half for each end this part owns
          alignas(32) std::int32_t owned[8];
          for (int k = 0; k < 8; ++k) owned[k] = (FX[jj[k]] & kGhostParticle) ? 0 : 1;
          const __m256i both = _mm256_add_epi32(_mm256_set1_epi32((FX[i] & kGhostParticle) ? 0 : 1),
                                                _mm256_load_si256(reinterpret_cast<const __m256i*>(owned)));
          const __m512d share = _mm512_mul_pd(half, _mm512_cvtepi32_pd(both));
          wx = _mm512_mul_pd(share, fx);
          wy = _mm512_mul_pd(share, fy);
          wz = _mm512_mul_pd(share, fz);
        }
        wxx = _mm512_mask_add_pd(wxx, ok, wxx, _mm512_mul_pd(dx, wx));
        wyy = _mm512_mask_add_pd(wyy, ok, wyy, _mm512_mul_pd(dy, wy));
        wzz = _mm512_mask_add_pd(wzz, ok, wzz, _mm512_mul_pd(dz, wz));
        wxy = _mm512_mask_add_pd(wxy, ok, wxy, _mm512_mul_pd(dx, wy));
        wxz = _mm512_mask_add_pd(wxz, ok, wxz, _mm512_mul_pd(dx, wz));
        wyz = _mm512_mask_add_pd(wyz, ok, wyz, _mm512_mul_pd(dy, wz));
      }
      // Every lane's force goes somewhere: a partner in the block adds it to its accumulator, in
      // bond order (two bonds of a group may share j, through images), and every other lane adds it
      // to a spare accumulator of its own (so that spares form no chain), all 8 without a branch.
      // Loops over the bits of the masks end where counts that vary from group to group say, which
      // the branch predictor cannot know (without them: +13% at 10^5). A partner in another block
      // writes the force to the bond's slot, the slots taken in bond order (a bond that broke, now
      // or before, writes zero, as its slot was cleared when it broke); that test per lane is
      // mostly false (most groups have no such partner), and masked stores in its place measured
      // the same.
      const __mmask8 to_acc = pair & ins;
      const __mmask8 out = m & ~ins;
      _mm512_store_pd(ox, fx);
      _mm512_store_pd(oy, fy);
      _mm512_store_pd(oz, fz);
      alignas(32) std::uint32_t dst[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(dst),
                         _mm256_mask_sub_epi32(spare, to_acc, j, first));
      double* t = fcs + 3 * static_cast<std::size_t>(slot);
#pragma GCC unroll 8
      for (unsigned k = 0; k < 8; ++k) {
        Vec3& s_acc = acc[dst[k]];
        s_acc.x() += ox[k];
        s_acc.y() += oy[k];
        s_acc.z() += oz[k];
        if ((out >> k) & 1u) {
          t[0] = ox[k];
          t[1] = oy[k];
          t[2] = oz[k];
          t += 3;
        }
      }
      slot += static_cast<std::uint32_t>(__builtin_popcount(out));
      broke += static_cast<std::uint32_t>(__builtin_popcount(brk));
    }
    Vec3& fi = acc[i - begin];
    fi.x() -= lane_tree(sx);
    fi.y() -= lane_tree(sy);
    fi.z() -= lane_tree(sz);
  }
  for (std::size_t k = begin; k < end; ++k) a.f[k] = acc[k - begin];
  if constexpr (kVir) {
    virial_out.xx += lane_tree(wxx);
    virial_out.yy += lane_tree(wyy);
    virial_out.zz += lane_tree(wzz);
    virial_out.xy += lane_tree(wxy);
    virial_out.xz += lane_tree(wxz);
    virial_out.yz += lane_tree(wyz);
  }
  return broke;
}

GRAINLAB_AVX512_WARNINGS_ON

#endif

using BondBlockFn = std::uint32_t (*)(const BondBlockArgs&, std::size_t, std::size_t, std::uint32_t,
                                      CentralVirialSum&);

template <bool kVir, bool kWeigh>
BondBlockFn bond_block_for(bool with_req) {
  return with_req ? &bond_block<kVir, kWeigh, true> : &bond_block<kVir, kWeigh, false>;
}

}  // namespace

void System::bond_kernel() {
  const std::size_t n = particles.size();
  Vec3 shifts[27];
  image_shifts(box, shifts);
  const std::size_t pblock = bond_particle_block(n);
  const std::size_t pblocks = blocks_of(n, pblock);
  bond_breaks_in_block_.assign(pblocks, 0);
  // The parameters of each class (the table's diagonal), looked up once.
  SpringBond::Params prm[256];
  const int classes = std::min(256, bond_params.types);
  bool plastic = false;
  for (int c = 0; c < classes; ++c) {
    prm[c] = bond_params.at(c, c);
    plastic |= prm[c].eps_p < prm[c].eps_max;
  }
  // r_eq moves only in a plastic class: stored from the first evaluation that has one, and read
  // as r_0 before (BondStore).
  if (plastic) bonds.hold_req();
  const BondBlockArgs args{particles.x.data(), particles.v.data(), particles.f.data(), particles.fix.data(),
                           bond_own_start_.data(), bonds.j.data(), bonds.image.data(), bonds.cls.data(),
                           bonds.r0.data(), bonds.holds_req() ? bonds.req.data() : nullptr,
                           bonds.flags.data(), cross_f_.data(), shifts, prm, plastic_stretch};
  // Each combination of the virial, the ghosts' weights and r_eq is compiled on its own, so that
  // the common case carries neither the tests nor their registers.
  const bool with_req = args.req != nullptr;
  BondBlockFn block = !track_stress ? bond_block_for<false, false>(with_req)
                      : has_ghosts_ ? bond_block_for<true, true>(with_req)  // bonds to ghosts count by share
                                    : bond_block_for<true, false>(with_req);
#ifdef GRAINLAB_AVX512_BONDS
  if (vector_bonds && cpu_has_avx512())
    block = !track_stress ? (with_req ? &bond_block_avx512<false, false, true> : &bond_block_avx512<false, false, false>)
            : has_ghosts_ ? (with_req ? &bond_block_avx512<true, true, true> : &bond_block_avx512<true, true, false>)
                          : (with_req ? &bond_block_avx512<true, false, true> : &bond_block_avx512<true, false, false>);
#endif
  const std::uint32_t* cstart = cross_start_.data();
  const std::size_t vblock0 = blocks_of(n, kPairBlock);
  const bool vir = track_stress;
  ChunkSchedule sched(pblocks, 1);
#pragma omp parallel if (bonds.size() >= kParallelMin)
  for (std::size_t blk : sched.items()) {
    CentralVirialSum virial;  // bonds are central
    const std::size_t begin = blk * pblock, end = std::min(n, begin + pblock);
    bond_breaks_in_block_[blk] = block(args, begin, end, cstart[blk], virial);
    if (vir) virial_blocks_[vblock0 + blk] = virial.matrix();
  }
  const std::uint32_t* own = bond_own_start_.data();
  // Report new breaks in bond order, and let the pair law act across them from the next step.
  for (std::size_t blk = 0; blk < pblocks; ++blk) {
    if (!bond_breaks_in_block_[blk]) continue;
    const std::size_t end = std::min(n, (blk + 1) * pblock);
    for (std::size_t b = own[blk * pblock]; b < own[end]; ++b) {
      std::uint8_t& fl = bonds.flags[b];
      if ((fl & kBondBroken) && !(fl & kBondRecorded)) {
        fl |= kBondRecorded;
        released_.push_back(linked_entry(bonds, b));
        breaks_.push_back({static_cast<std::uint32_t>(b), step, time});
        ++break_records_;
      }
    }
  }
}

void System::wall_kernel(Real dt_inc) {
  const auto& X = particles.x;
  const auto& V = particles.v;
  const auto& W = particles.w;
  const auto& R = particles.radius;
  const auto& IM = particles.inv_mass;
  const bool rot = rotation;
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Wall& wall = walls[w];
    WallContacts& wc = wall_contacts_[w];
    const LinearContact::Params wlaw = wall_params(wall.material);
    const std::size_t m = wc.idx.size();
    auto contact = [&](std::size_t e) {
      const std::uint32_t i = wc.idx[e];
      Real dist;
      Vec3 nrm, vsurf;
      if (!wall.nearest(X[i], dist, nrm, vsurf) || dist >= R[i]) {
        if (wc.active[e]) {
          wc.active[e] = 0;
          wc.history[e] = {};
          wc.f[e].setZero();
          wc.t[e].setZero();
          wc.fn[e] = 0.0;
        }
        return;
      }
      PairGeom g;
      g.n = nrm;
      g.dist = dist;
      g.reach = R[i];
      g.overlap = R[i] - dist;
      const Vec3 a = -(R[i] - 0.5 * g.overlap) * nrm;
      g.v_rel = V[i] - vsurf;
      if (rot) g.v_rel += W[i].cross(a);
      g.m_c = IM[i] > 0 ? 1.0 / IM[i] : 0.0;
      const Stiffness k = LinearContact::stiffness(wlaw, R[i], 0.0, dim);
      const PairResult res = LinearContact::evaluate(wlaw, k, g, dt_inc, wc.history[e]);
      wc.f[e] = res.force;
      wc.t[e] = a.cross(res.force);
      wc.c[e] = X[i] + a;
      wc.fn[e] = res.fn;
      wc.active[e] = res.sliding ? 2 : 1;
    };
    // A short list is walked without opening a parallel region (one per wall and step would
    // cost more than the contacts of many small walls).
    if (m >= kParallelMin) {
#pragma omp parallel for schedule(static)
      for (std::size_t e = 0; e < m; ++e) contact(e);
    } else {
      for (std::size_t e = 0; e < m; ++e) contact(e);
    }
  }
}

void System::gather(const KickPass* kick) {
  const std::size_t n = particles.size();
  // A copy of its own, whose fields stay in registers: the stores to v may alias anything the
  // loop reaches through a pointer.
  KickPass kick_copy;
  if (kick) kick_copy = *kick;
  const KickPass* const kp = kick ? &kick_copy : nullptr;
  const bool rot = particles.rotational;
  const Vec3 g = integration.gravity;
  const bool has_bonds = bonds.size() > 0;
  std::visit(
      [&](auto& pi) {
        using Law = typename std::decay_t<decltype(pi)>::LawType;
        const auto& st = pi.state;
        // Every array as a local pointer: the stores to f and t may alias anything the loop
        // reaches through `this`, which would be loaded again after each particle.
        const Vec3* const pf = st.f.data();
        const Vec3* const pti = Law::kMoments ? st.ti.data() : nullptr;
        const Vec3* const ptj = Law::kMoments ? st.tj.data() : nullptr;
        const std::uint32_t* const start = list_.start.data();
        const std::uint32_t* const rstart = list_.rstart.data();
        const std::uint32_t* const rpair = list_.rpair.data();
        const std::uint32_t* const cstart = has_bonds ? cross_rstart_.data() : nullptr;
        const std::uint32_t* const cslot = cross_rslot_.data();
        const Vec3* const cf = cross_f_.data();
        const Real* const mass = particles.mass.data();
        Vec3* const F = particles.f.data();
        Vec3* const T = rot ? particles.t.data() : nullptr;
        // Fixed order for every particle: gravity, own pairs, reverse pairs, owned bonds, bonds
        // of which it is the j end.
        ChunkSchedule sched(n, kStreamChunk);
#pragma omp parallel if (n >= kParallelMin)
        for (std::size_t i : sched.items()) {
          Vec3 fi = mass[i] * g;
          Vec3 ti = Vec3::Zero();
          // An inactive pair's force and moments are zero (the kernel clears them), so the sums
          // need no test.
          for (std::uint32_t p = start[i]; p < start[i + 1]; ++p) {
            fi += pf[p];
            if constexpr (Law::kMoments) ti += pti[p];
          }
          {  // the reverse pairs of the particle 16 on: their order is spatial, not sequential (+6%)
            const std::uint32_t k0 = rstart[std::min<std::size_t>(i + 16, n)], k1 = rstart[std::min<std::size_t>(i + 17, n)];
            for (std::uint32_t k = k0; k < k1; ++k) {
              __builtin_prefetch(&pf[rpair[k]]);
              if constexpr (Law::kMoments) __builtin_prefetch(&ptj[rpair[k]]);
            }
          }
          for (std::uint32_t k = rstart[i]; k < rstart[i + 1]; ++k) {
            const std::uint32_t p = rpair[k];
            fi -= pf[p];
            if constexpr (Law::kMoments) ti += ptj[p];
          }
          if (has_bonds) {
            fi += F[i];  // the bonds it owns (bond_kernel)
            for (std::uint32_t k = cstart[i]; k < cstart[i + 1]; ++k) fi += cf[cslot[k]];
          }
          F[i] = fi;
          if (rot) T[i] = ti;
          if (kp) {  // nothing adds to this particle's force after here (compute_forces)
            if (kp->alpha > 0.0) kp->damping(i, fi, ti);
            Vec3 vi, wi;
            kp->kick(i, fi, ti, vi, wi);
          }
        }
      },
      pair_model);
  // Interfaces: each particle sums its own entries in incidence order.
  visit_interfaces(interfaces, [&](const auto& set) {
    const LinkTopology& L = set.links;
    if (L.pstart.size() != n + 1) return;
    ChunkSchedule sched(n, kStreamChunk);
#pragma omp parallel if (n >= kParallelMin)
    for (std::size_t i : sched.items()) {
      Vec3 fi = Vec3::Zero(), ti = Vec3::Zero();
      for (std::uint32_t k = L.pstart[i]; k < L.pstart[i + 1]; ++k) {
        const std::uint32_t e = L.pbond[k];
        const std::uint32_t b = e >> 1;
        if (e & 1u) {
          fi -= set.f[b];
          ti += set.tj[b];
        } else {
          fi += set.f[b];
          ti += set.ti[b];
        }
      }
      particles.f[i] += fi;
      if (rot) particles.t[i] += ti;
    }
  });
  // Walls in order; a particle appears at most once per wall, so there is no race.
  for (std::size_t w = 0; w < walls.size(); ++w) {
    WallContacts& wc = wall_contacts_[w];
    const std::size_t m = wc.idx.size();
    auto add = [&](std::size_t e) {
      if (!wc.active[e]) return;
      particles.f[wc.idx[e]] += wc.f[e];
      if (rot) particles.t[wc.idx[e]] += wc.t[e];
    };
    if (m >= kParallelMin) {
#pragma omp parallel for schedule(static)
      for (std::size_t e = 0; e < m; ++e) add(e);
    } else {
      for (std::size_t e = 0; e < m; ++e) add(e);
    }
    // The load on the wall: its contacts with this system's own particles (a ghost's contact is
    // its owner's to count, parallel/decomposition.hpp).
    Vec3 fw = Vec3::Zero(), mw = Vec3::Zero();
    for (std::size_t e = 0; e < m; ++e) {
      if (!wc.active[e] || (has_ghosts_ && (particles.fix[wc.idx[e]] & kGhostParticle))) continue;
      fw -= wc.f[e];
      mw -= wc.c[e].cross(wc.f[e]);
    }
    walls[w].force = fw;
    walls[w].moment = mw;
  }
}

void System::compute_forces(Real dt_inc, bool kick) {
  const std::size_t n = particles.size();
  if (track_stress)
    virial_blocks_.assign(blocks_of(n, kPairBlock) + bond_virial_blocks() + blocks_of(interface_count(), kBondBlock),
                          Mat3::Zero());
  dt_increment_ = dt_inc;
  std::visit([&](auto& pi) { pair_kernel(pi, dt_inc); }, pair_model);
  if (bonds.size()) {
    if (bond_own_start_.size() != n + 1 || bond_own_start_.back() != bonds.size()) {
      link_images(bonds);  // bonds added since the last neighbour build
      sort_bonds();
    }
    bond_kernel();
  }
  visit_interfaces(interfaces, [&](auto& set) {
    interface_kernel(set);
  });
  wall_kernel(dt_inc);

  // Local damping (PFC): F_d = -alpha |F| sign(v), per degree of freedom. Its arrays are held
  // only while it acts; the half kicks add them when they are there.
  const Real alpha = integration.local_damping;
  const bool rot = particles.rotational;
  if (alpha > 0.0) {
    f_damp_.resize(n);
    t_damp_.resize(rot ? n : 0);
  } else if (!f_damp_.empty()) {
    std::vector<Vec3>().swap(f_damp_);
    std::vector<Vec3>().swap(t_damp_);
  }
  KickPass kp = kick_pass();
  kp.alpha = alpha;
  // The damping and the second half kick need each particle's whole force. Where the pair and
  // bond gather is its last part (no interfaces, no walls), they are done in that pass, while
  // the particle's force is still in registers; else in a pass of their own after the gather.
  bool later = !walls.empty();
  visit_interfaces(interfaces, [&](const auto& set) { later |= set.links.pstart.size() == n + 1; });
  const bool fused = kick && !later;
  gather(fused ? &kp : nullptr);
  if (!fused && (kick || alpha > 0.0)) {
    const Vec3* const F = particles.f.data();
    const Vec3* const T = rot ? particles.t.data() : nullptr;
    ChunkSchedule sched(n, kStreamChunk);
#pragma omp parallel if (n >= kParallelMin)
    for (std::size_t i : sched.items()) {
      const Vec3 ti = rot ? T[i] : Vec3::Zero();
      if (alpha > 0.0) kp.damping(i, F[i], ti);
      Vec3 vi, wi;
      if (kick) kp.kick(i, F[i], ti, vi, wi);
    }
  }
  if (track_stress) {
    virial_.setZero();
    for (const Mat3& m : virial_blocks_) virial_ += m;
  }
  if (!released_.empty()) release_pairs();
}

System::KickPass System::kick_pass() {
  ParticleStore& P = particles;
  KickPass kp;
  kp.h = 0.5 * integration.dt;
  kp.damp = f_damp_.size() == P.size();  // the damping of the last force evaluation
  kp.spin = rotation && P.rotational;
  kp.damp_spin = P.rotational;
  kp.fix = P.fix.data();
  kp.inv_mass = P.inv_mass.data();
  kp.inv_inertia = P.inv_inertia.data();
  kp.v = P.v.data();
  kp.w = P.rotational ? P.w.data() : nullptr;
  kp.fd = f_damp_.data();
  kp.td = t_damp_.data();
  return kp;
}

// The first half kick (the forces and damping of the last evaluation) and the drift, in one pass.
void System::kick_drift() {
  const std::size_t n = particles.size();
  const Real dt = integration.dt;
  const Real dt2 = dt * dt;
  const bool rot = rotation && particles.rotational;
  const Vec3* const V = particles.v.data();
  const Vec3* const XB = x_build_.data();
  const Real* const R = particles.radius.data();
  Vec3* const X = particles.x.data();
  Quat* const Q = rot ? particles.q.data() : nullptr;
  const KickPass kp = kick_pass();
  const Vec3* const F = particles.f.data();
  const Vec3* const T = kp.spin ? particles.t.data() : nullptr;
  Real disp2 = max_disp2_;
  int bad = 0;   // a position or velocity is not finite
  int fast = 0;  // a particle moved more than half its radius: |v| dt > r / 2
  // Groups of 8 particles in AVX-512 lanes where the CPU has it (the same bits: kick_drift.hpp),
  // the rest one by one.
  const std::size_t groups = vector_kicks && kick_drift_vector() ? n / 8 : 0;
  if (groups) {
    KickDriftArgs ka;
    ka.h = kp.h;
    ka.dt = dt;
    ka.damp = kp.damp;
    ka.spin = rot;
    ka.fix = particles.fix.data();
    ka.inv_mass = particles.inv_mass.data();
    ka.inv_inertia = rot ? particles.inv_inertia.data() : nullptr;
    ka.radius = R;
    ka.f = F;
    ka.t = T;
    ka.fd = kp.fd;
    ka.td = kp.td;
    ka.x_build = XB;
    ka.v = particles.v.data();
    ka.w = rot ? particles.w.data() : nullptr;
    ka.x = X;
    ka.q = Q;
    ChunkSchedule sched(groups, kStreamChunk / 8);
#pragma omp parallel reduction(max : disp2) reduction(| : bad, fast) if (n >= kParallelMin)
    for (std::size_t g : sched.items()) {
      DriftChecks c;
      kick_drift8(ka, 8 * g, c);
      disp2 = std::max(disp2, c.disp2);
      bad |= c.bad;
      fast |= c.fast;
    }
  }
#pragma omp parallel for schedule(static) reduction(max : disp2) reduction(| : bad, fast) if (n - 8 * groups >= kParallelMin)
  for (std::size_t i = 8 * groups; i < n; ++i) {
    Vec3 vi, wi = Vec3::Zero();  // wi is set only with spin
    kp.kick(i, F[i], T ? T[i] : Vec3::Zero(), vi, wi);
    X[i] += dt * vi;
    Real w2 = 0.0;
    if (rot) {
      w2 = wi.squaredNorm();
      if (w2 > 0.0) Q[i] = turned(Q[i], wi, w2, dt);
    }
    const Real d2 = (X[i] - XB[i]).squaredNorm();
    const Real mv2 = vi.squaredNorm() * dt2;
    if (!std::isfinite(d2) || !std::isfinite(mv2) || !std::isfinite(w2)) bad = 1;
    fast |= mv2 > 0.25 * R[i] * R[i];
    disp2 = std::max(disp2, d2);
  }
  max_disp2_ = disp2;
  if (bad || fast) {
    Real move = 0.0;  // largest |v| dt / r of this step
    for (std::size_t i = 0; i < n; ++i) move = std::max(move, V[i].norm() * dt / R[i]);
    throw RunError(fmt::format(
        "step {}: the run went unstable ({}); the time step {:.4g} s is probably too large for the "
        "contact stiffness (lower integration.safety or integration.dt, or the moduli), or the particles "
        "were created with large overlaps",
        step, bad ? "a position or velocity is not finite"
                  : fmt::format("a particle moved {:.3g} of its radius in one step", move),
        dt));
  }
}

void System::deform_box(Real control_pressure) {
  if (!box.deforming() && !pressure_control.enabled) return;
  const Real dt = integration.dt;
  Real D = 1.0;
  if (pressure_control.enabled) {
    // Eq. 4 of seed 001: the virial of the last force evaluation with the half-step velocities
    // (their kinetic part is negligible in a quasi-static test).
    const Real base = 1.0 + pressure_control.gain * (control_pressure - pressure_control.target) * dt;
    if (!(base > 0.0))
      throw RunError(fmt::format("step {}: the pressure control asks for a non-positive volume change ({:g}); "
                                 "lower the gain c_g",
                                 step, base));
    D = std::pow(base, 1.0 / dim);
  }
  const Vec3 c = box.center();
  const Vec3 L0 = box.length();
  Vec3 L1 = L0;
  for (int a = 0; a < dim; ++a) L1[a] = L0[a] * (D + dt * box.strain_rate[a]);  // Eq. 5
  box.lo = c - 0.5 * L1;
  box.hi = c + 0.5 * L1;
  const Vec3 s = L1.cwiseQuotient(L0);
  const std::size_t n = particles.size();
  Real disp2 = max_disp2_;
  Vec3* const X = particles.x.data();
  Vec3* const XB = x_build_.data();
  // The build positions are remapped with the particles where they follow the box
  // (needs_rebuild); else the remap counts as displacement.
  const bool follow = build_follows_box_;
  ChunkSchedule sched(n, kStreamChunk);
#pragma omp parallel reduction(max : disp2) if (n >= kParallelMin)
  for (std::size_t i : sched.items()) {
    X[i] = c + (X[i] - c).cwiseProduct(s);
    if (follow) XB[i] = c + (XB[i] - c).cwiseProduct(s);
    disp2 = std::max(disp2, (X[i] - XB[i]).squaredNorm());
  }
  max_disp2_ = disp2;
}

void System::start() {
  if (!(integration.dt > 0.0)) throw RunError("System::start: the time step is not set");
  particles.set_rotational(rotation);
  if (pressure_control.enabled) track_stress = true;
  if (builds_ == 0) rebuild();
  compute_forces(0.0, false);
  breaks_.clear();
  interface_breaks_.clear();
  started_ = true;
}

void System::advance() {
  advance_begin();
  advance_end(needs_rebuild());
}

void System::advance_begin() {
  advance_drift();
  advance_box(pressure_control.enabled ? pressure() : 0.0);
}

void System::advance_drift() {
  if (!started_) start();
  kick_drift();
  ++step;
  time += integration.dt;
}

void System::advance_box(Real control_pressure) {
  deform_box(control_pressure);
  for (Wall& w : walls) w.advance(integration.dt);
}

void System::advance_end(bool rebuild_now) {
  if (rebuild_now) rebuild();
  compute_forces(integration.dt, true);
}

Real System::safe_time_step(Real safety) const {
  const Real dt = critical_time_step();
  if (!(std::isfinite(dt) && dt > 0)) {
    Real rmin = std::numeric_limits<Real>::infinity(), rmax = 0.0;
    for (Real r : particles.radius) rmin = std::min(rmin, r), rmax = std::max(rmax, r);
    throw InputError(Diagnostic{"", 0, 0, "", fmt::format("{}", dt),
                                fmt::format("the critical time step estimate is {} s: the grains (radii {:.3g} to {:.3g} m) and the "
                                            "contact and bond stiffnesses give no usable time step; check the diameters, "
                                            "densities and moduli",
                                            dt, rmin, rmax)});
  }
  return safety * dt;
}

Real System::critical_time_step() const {
  const std::size_t n = particles.size();
  std::vector<Real> kt(n, 0.0), kr(n, 0.0);
  std::visit(
      [&](const auto& pi) {
        using Law = typename std::decay_t<decltype(pi)>::LawType;
        for (std::size_t i = 0; i < list_.particles(); ++i) {
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
            const std::uint32_t j = list_.j[p];
            const auto k = Law::stiffness(pi.params.at(particles.type[i], particles.type[j]), particles.radius[i],
                                          particles.radius[j], dim);
            kt[i] += k.kn;
            kt[j] += k.kn;
            kr[i] += k.ks * particles.radius[i] * particles.radius[i];
            kr[j] += k.ks * particles.radius[j] * particles.radius[j];
          }
        }
        for (std::size_t i = 0; i < n; ++i) {
          // Never less than one contact with an equal partner.
          const auto k0 = Law::stiffness(pi.params.at(particles.type[i], particles.type[i]), particles.radius[i],
                                         particles.radius[i], dim);
          kt[i] = std::max(kt[i], k0.kn);
          kr[i] = std::max(kr[i], k0.ks * particles.radius[i] * particles.radius[i]);
        }
      },
      pair_model);
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    if (bonds.broken(b)) continue;
    const Real kb = bond_params.at(bonds.cls[b], bonds.cls[b]).kb;
    kt[bonds.i[b]] += kb;
    kt[bonds.j[b]] += kb;
  }
  visit_interfaces(interfaces, [&](const auto& set) {
    using Law = typename std::decay_t<decltype(set)>::LawType;
    for (std::size_t k = 0; k < set.size(); ++k) {
      if (set.state[k].flags & kInterfaceDead) continue;
      const std::uint32_t i = set.links.i[k], j = set.links.j[k];
      const Real ri = particles.radius[i], rj = particles.radius[j];
      const InterfaceStiffness st = Law::stiffness(set.params, set.state[k], ri, rj, dim);
      kt[i] += st.kn;
      kt[j] += st.kn;
      kr[i] += st.ks * ri * ri + st.kr;
      kr[j] += st.ks * rj * rj + st.kr;
    }
  });
  for (std::size_t w = 0; w < walls.size() && w < wall_contacts_.size(); ++w) {
    const LinearContact::Params wl = wall_params(walls[w].material);
    for (std::uint32_t i : wall_contacts_[w].idx) {
      const auto k = LinearContact::stiffness(wl, particles.radius[i], 0.0, dim);
      kt[i] += k.kn;
      kr[i] += k.ks * particles.radius[i] * particles.radius[i];
    }
  }
  Real dt = std::numeric_limits<Real>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    if (particles.inv_mass[i] <= 0.0) continue;
    if (kt[i] > 0) dt = std::min(dt, std::sqrt(particles.mass[i] / kt[i]));
    if (rotation && particles.rotational && kr[i] > 0 && particles.inertia[i] > 0 && !(particles.fix[i] & kFixSpin))
      dt = std::min(dt, std::sqrt(particles.inertia[i] / kr[i]));
  }
  return dt;
}

Energies System::energies() const {
  Energies e;
  const std::size_t n = particles.size();
  const Vec3 g = integration.gravity;
  auto own = [&](std::size_t i) { return owns(static_cast<std::uint32_t>(i)); };
  e.kinetic = deterministic_sum(n, 0.0, [&](std::size_t i) { return own(i) ? 0.5 * particles.mass[i] * particles.v[i].squaredNorm() : 0.0; });
  if (particles.rotational)
    e.rotational =
        deterministic_sum(n, 0.0, [&](std::size_t i) { return own(i) ? 0.5 * particles.inertia[i] * particles.w[i].squaredNorm() : 0.0; });
  e.gravitational = deterministic_sum(n, 0.0, [&](std::size_t i) { return own(i) ? -particles.mass[i] * g.dot(particles.x[i]) : 0.0; });
  std::visit(
      [&](const auto& pi) {
        using Law = typename std::decay_t<decltype(pi)>::LawType;
        const auto& st = pi.state;
        e.strain = deterministic_sum(list_.particles(), 0.0, [&](std::size_t i) {
          Real s = 0.0;
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
            const std::uint32_t j = list_.j[p];
            if (!st.active[p] || !records(static_cast<std::uint32_t>(i), j)) continue;
            const auto& prm = pi.params.at(particles.type[i], particles.type[j]);
            const Stiffness k = Law::stiffness(prm, particles.radius[i], particles.radius[j], dim);
            PairGeom geom{};
            geom.dist = (particles.x[j] + pair_shift(p) - particles.x[i]).norm();
            geom.reach = particles.radius[i] + particles.radius[j];
            geom.overlap = geom.reach - geom.dist;
            s += Law::energy(prm, k, geom, st.fn[p], st.history[p]);
          }
          return s;
        });
      },
      pair_model);
  e.strain += deterministic_sum(bonds.size(), 0.0, [&](std::size_t b) {
    const SpringBond::State s = bonds.state(b);
    if ((s.flags & kBondBroken) || !records(bonds.i[b], bonds.j[b])) return 0.0;
    const Real r = (particles.x[bonds.j[b]] + bond_shift(b) - particles.x[bonds.i[b]]).norm();
    return SpringBond::energy(bond_params.at(bonds.cls[b], bonds.cls[b]), s, r);
  });
  visit_interfaces(interfaces, [&](const auto& set) {
    using Law = typename std::decay_t<decltype(set)>::LawType;
    e.strain += deterministic_sum(set.size(), 0.0, [&](std::size_t k) {
      const auto& st = set.state[k];
      const std::uint32_t i = set.links.i[k], j = set.links.j[k];
      if ((st.flags & kInterfaceDead) || !records(i, j)) return 0.0;
      const Real ri = particles.radius[i], rj = particles.radius[j];
      const Real gap = (particles.x[j] + interface_shift(k) - particles.x[i]).norm() - ri - rj;
      return Law::energy(set.params, st, ri, rj, gap, dim);
    });
  });
  for (std::size_t w = 0; w < wall_contacts_.size(); ++w) {
    const LinearContact::Params wl = wall_params(walls[w].material);
    const WallContacts& wc = wall_contacts_[w];
    for (std::size_t c = 0; c < wc.idx.size(); ++c) {
      if (!wc.active[c] || !owns(wc.idx[c])) continue;
      const auto k = LinearContact::stiffness(wl, particles.radius[wc.idx[c]], 0.0, dim);
      e.strain += LinearContact::energy(wl, k, PairGeom{}, wc.fn[c], wc.history[c]);
    }
  }
  return e;
}

ContactStats System::contact_stats() const {
  ContactStats s;
  Real sum_ratio = 0.0, sum_fn = 0.0;
  std::visit(
      [&](const auto& pi) {
        const auto& st = pi.state;
        for (std::size_t i = 0; i < list_.particles(); ++i) {
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
            const std::uint32_t j = list_.j[p];
            if (!st.active[p] || !records(static_cast<std::uint32_t>(i), j)) continue;
            ++s.particle_contacts;
            const Real rsum = particles.radius[i] + particles.radius[j];
            const Real dist = (particles.x[j] + pair_shift(p) - particles.x[i]).norm();
            const Real ratio = (rsum - dist) / std::min(particles.radius[i], particles.radius[j]);
            s.max_overlap_ratio = std::max(s.max_overlap_ratio, ratio);
            sum_ratio += ratio;
            sum_fn += st.fn[p];
            if (st.active[p] == 2) ++s.sliding;
          }
        }
      },
      pair_model);
  for (const WallContacts& wc : wall_contacts_) {
    for (std::size_t c = 0; c < wc.idx.size(); ++c) {
      if (!wc.active[c] || !owns(wc.idx[c])) continue;
      ++s.wall_contacts;
      sum_fn += wc.fn[c];
      if (wc.active[c] == 2) ++s.sliding;
    }
  }
  s.overlap_ratio_sum = sum_ratio;
  s.normal_force_sum = sum_fn;
  if (s.particle_contacts) s.mean_overlap_ratio = sum_ratio / s.particle_contacts;
  const std::size_t all = s.particle_contacts + s.wall_contacts;
  if (all) s.mean_normal_force = sum_fn / all;
  return s;
}

std::vector<std::uint32_t> System::contacts_per_particle() const {
  std::vector<std::uint32_t> c(particles.size(), 0);
  std::visit(
      [&](const auto& pi) {
        for (std::size_t i = 0; i < list_.particles(); ++i)
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p)
            if (pi.state.active[p]) {
              ++c[i];
              ++c[list_.j[p]];
            }
      },
      pair_model);
  for (const WallContacts& wc : wall_contacts_)
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e]) ++c[wc.idx[e]];
  return c;
}

Real System::bond_force(std::size_t b) const {
  const std::uint32_t i = bonds.i[b], j = bonds.j[b];
  const Vec3 d = particles.x[j] + bond_shift(b) - particles.x[i];
  const Real r = d.norm();
  SpringBond::State st = bonds.state(b);
  if ((st.flags & kBondBroken) || !(r > 0.0)) return 0.0;
  const Real vn = d.dot(particles.v[j] - particles.v[i]) / r;
  return SpringBond::evaluate_fast(bond_params.at(bonds.cls[b], bonds.cls[b]), st, r, 1.0 / r, vn, plastic_stretch);
}

Real EquilibriumSums::ratio() const {
  const Real mean_unbal = mean_unbalanced(), mean_c = mean_contact();
  if (mean_c == 0.0) return mean_unbal > 0 ? std::numeric_limits<Real>::infinity() : 0.0;
  return mean_unbal / mean_c;
}

EquilibriumSums System::equilibrium_sums() const {
  EquilibriumSums q;
  const std::size_t n = particles.size();
  std::size_t free = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t fx = particles.fix[i];
    if (particles.inv_mass[i] <= 0.0 || (fx & kFixVelocity) == kFixVelocity || !owns(static_cast<std::uint32_t>(i))) continue;
    if (fx & kFixVelocity) {  // only the free components are unbalanced
      Vec3 f = particles.f[i];
      for (int a = 0; a < 3; ++a)
        if (fx & (1u << a)) f[a] = 0.0;
      q.unbalanced += f.norm();
    } else {
      q.unbalanced += particles.f[i].norm();
    }
    ++free;
  }
  q.free = static_cast<Real>(free);
  std::size_t contacts = 0;
  std::visit(
      [&](const auto& pi) {
        for (std::uint32_t i = 0; i < list_.particles(); ++i)
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p) {
            if (!pi.state.active[p] || !records(i, list_.j[p])) continue;
            q.contact += pi.state.f[p].norm();
            ++contacts;
          }
      },
      pair_model);
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    if (bonds.broken(b) || !records(bonds.i[b], bonds.j[b])) continue;
    q.contact += std::abs(bond_force(b));
    ++contacts;
  }
  visit_interfaces(interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k) {
      if ((set.state[k].flags & kInterfaceDead) || !records(set.links.i[k], set.links.j[k])) continue;
      q.contact += set.f[k].norm();
      ++contacts;
    }
  });
  for (const WallContacts& wc : wall_contacts_)
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e] && owns(wc.idx[e])) {
        q.contact += wc.f[e].norm();
        ++contacts;
      }
  q.contacts = static_cast<Real>(contacts);
  return q;
}

std::vector<PairRecord> System::active_pairs() const {
  std::vector<PairRecord> out;
  std::visit(
      [&](const auto& pi) {
        const auto& st = pi.state;
        for (std::uint32_t i = 0; i < list_.particles(); ++i)
          for (std::uint32_t p = list_.start[i]; p < list_.start[i + 1]; ++p)
            if (st.active[p]) out.push_back({i, list_.j[p], p, Vec3(-st.f[p]), st.fn[p], st.active[p] == 2});
      },
      pair_model);
  return out;
}

Vec3 System::linear_momentum() const {
  return deterministic_sum(particles.size(), Vec3(Vec3::Zero()),
                           [&](std::size_t i) -> Vec3 { return particles.mass[i] * particles.v[i]; });
}

Vec3 System::angular_momentum() const {
  return deterministic_sum(particles.size(), Vec3(Vec3::Zero()), [&](std::size_t i) -> Vec3 {
    return particles.mass[i] * particles.x[i].cross(particles.v[i]) + particles.moment_of_inertia(i) * particles.spin(i);
  });
}

Mat3 System::kinetic_sum() const {
  // m v (x) v is symmetric: six sums, each element's terms m (v_a v_b) added in the order of the
  // full matrix's (a Mat3 per particle is summed through memory, nine terms at a time).
  struct Sym {
    Real xx = 0, yy = 0, zz = 0, xy = 0, xz = 0, yz = 0;
    Sym& operator+=(const Sym& o) {
      xx += o.xx;
      yy += o.yy;
      zz += o.zz;
      xy += o.xy;
      xz += o.xz;
      yz += o.yz;
      return *this;
    }
  };
  const Sym s = deterministic_sum(particles.size(), Sym{}, [&](std::size_t i) -> Sym {
    if (particles.fix[i] & kGhostParticle) return Sym{};
    const Real m = particles.mass[i];
    const Vec3& v = particles.v[i];
    return {m * (v.x() * v.x()), m * (v.y() * v.y()), m * (v.z() * v.z()),
            m * (v.x() * v.y()), m * (v.x() * v.z()), m * (v.y() * v.z())};
  });
  Mat3 k;
  k << s.xx, s.xy, s.xz, s.xy, s.yy, s.yz, s.xz, s.yz, s.zz;
  return k;
}

Mat3 System::stress_of(const Mat3& sum) const {
  Mat3 s = -sum / box.volume();
  if (dim == 2) {
    s.row(2).setZero();
    s.col(2).setZero();
  }
  return s;
}

}  // namespace grainlab

namespace grainlab {

namespace {
template <class T>
std::size_t bytes_of(const std::vector<T>& v) {
  return v.capacity() * sizeof(T);
}
std::size_t bytes_of(const LinkEnds& L) { return bytes_of(L.i) + bytes_of(L.j) + bytes_of(L.image); }
std::size_t bytes_of(const LinkTopology& L) {
  return bytes_of(static_cast<const LinkEnds&>(L)) + bytes_of(L.gi) + bytes_of(L.gj) + bytes_of(L.pstart) +
         bytes_of(L.pbond);
}
}  // namespace

std::size_t System::memory_bytes() const {
  const ParticleStore& P = particles;
  std::size_t b = bytes_of(P.x) + bytes_of(P.v) + bytes_of(P.w) + bytes_of(P.f) + bytes_of(P.t) + bytes_of(f_damp_) +
                  bytes_of(t_damp_) + bytes_of(P.radius) + bytes_of(P.inv_mass) + bytes_of(P.inv_inertia) +
                  bytes_of(P.fix) + bytes_of(P.type) + bytes_of(P.q) + bytes_of(P.mass) + bytes_of(P.inertia) +
                  bytes_of(P.gid) + bytes_of(P.x0) + bytes_of(P.body);
  b += bytes_of(static_cast<const LinkEnds&>(bonds)) + bytes_of(bonds.cls) + bytes_of(bonds.r0) + bytes_of(bonds.req) +
       bytes_of(bonds.flags);
  visit_interfaces(interfaces, [&](const auto& set) {
    b += bytes_of(set.links) + bytes_of(set.state) + bytes_of(set.f) + bytes_of(set.ti) + bytes_of(set.tj) + bytes_of(set.fn);
    if constexpr (std::is_same_v<std::decay_t<decltype(set)>, InterfaceSet<FlatJoint>>)
      for (const FlatJoint::State& st : set.state) b += bytes_of(st.el);  // each interface's own array of elements
  });
  std::visit(
      [&](const auto& pi) {
        const auto& st = pi.state;
        b += bytes_of(st.history) + bytes_of(st.f) + bytes_of(st.ti) + bytes_of(st.tj) + bytes_of(st.fn) + bytes_of(st.active);
      },
      pair_model);
  b += bytes_of(list_.start) + bytes_of(list_.j) + bytes_of(list_.image) + bytes_of(list_.rstart) + bytes_of(list_.rpair);
  b += bytes_of(grid_.cell_start) + bytes_of(grid_.items) + bytes_of(grid_.cell_of);
  b += bytes_of(released_) + bytes_of(bond_own_start_) + bytes_of(cross_start_) + bytes_of(cross_rstart_) +
       bytes_of(cross_rslot_) + bytes_of(cross_f_) +
       bytes_of(index_of_gid_) + bytes_of(x_build_) + bytes_of(virial_blocks_);
  for (const WallContacts& wc : wall_contacts_)
    b += bytes_of(wc.idx) + bytes_of(wc.history) + bytes_of(wc.f) + bytes_of(wc.t) + bytes_of(wc.c) + bytes_of(wc.fn) +
         bytes_of(wc.active);
  return b;
}

}  // namespace grainlab
