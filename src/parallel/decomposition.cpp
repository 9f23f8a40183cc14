#include "parallel/decomposition.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numeric>
#include <type_traits>

#include "core/error.hpp"

namespace grainlab {

namespace {

// Appends particle k of `from` to `to`, every per-particle array.
void copy_particle(const ParticleStore& from, std::size_t k, ParticleStore& to) {
  if (to.size() == 0) to.set_rotational(from.rotational);
  to.append_from(from, k);
}

// Appends bond b of `from` (its state) with ends ia, ib: ia the new index of its i end, the end
// that evaluates it, and ib of its j end.
void copy_bond(const BondStore& from, std::size_t b, std::uint32_t ia, std::uint32_t ib, BondStore& to) {
  to.add_oriented(ia, ib, from.cls[b], from.r0[b]);
  to.set_state(to.size() - 1, from.state(b));
}

// Distance (m) from a fractional coordinate to the interval [a, b) of an axis of length L,
// periodic or not.
Real interval_distance(Real f, Real a, Real b, Real L, bool periodic) {
  if (f >= a && f < b) return 0.0;
  if (!periodic) return (f < a ? a - f : f - b) * L;
  Real up = a - f, down = f - b;  // to the start going up, from the end going up
  up -= std::floor(up);
  down -= std::floor(down);
  return std::min(up, down) * L;
}

Real box_distance(const Vec3& f, const FracBox& b, const Box& box, int dim) {
  const Vec3 L = box.length();
  Real d2 = 0.0;
  for (int a = 0; a < dim; ++a) {
    const Real d = interval_distance(f[a], b.lo[a], b.hi[a], L[a], box.periodic[a]);
    d2 += d * d;
  }
  return std::sqrt(d2);
}

// The system without its particles, links, contact histories and lists: the settings, walls,
// box, laws and counters that a part (or the gathered whole) starts from.
System hollow_copy(const System& from) {
  System s = from;
  s.forget_lists();
  s.particles = ParticleStore{};
  s.bonds = BondStore{};
  s.interfaces = empty_like(from.interfaces);
  s.saved_contacts.clear();
  s.saved_wall_contacts.clear();
  return s;
}

// A ghost takes its owner's motion: position and velocity, and spin and orientation when the
// particles rotate.
void copy_motion(const ParticleStore& from, std::size_t m, ParticleStore& to, std::size_t k) {
  to.x[k] = from.x[m];
  to.v[k] = from.v[m];
  if (to.rotational && from.rotational) {
    to.w[k] = from.w[m];
    to.q[k] = from.q[m];
  }
}

bool inside(const Vec3& f, const FracBox& b, int dim) {
  for (int a = 0; a < dim; ++a)
    if (f[a] < b.lo[a] || f[a] >= b.hi[a]) return false;
  return true;
}

void bisect(std::vector<Vec3>& pts, std::size_t begin, std::size_t end, FracBox box, int parts, const Vec3& L, int dim,
            std::vector<FracBox>& out) {
  if (parts == 1) {
    out.push_back(box);
    return;
  }
  int axis = 0;
  for (int a = 1; a < dim; ++a)
    if ((box.hi[a] - box.lo[a]) * L[a] > (box.hi[axis] - box.lo[axis]) * L[axis]) axis = a;
  const int left = parts / 2;
  const std::size_t n = end - begin;
  const std::size_t k = begin + n * static_cast<std::size_t>(left) / static_cast<std::size_t>(parts);
  Real cut = 0.5 * (box.lo[axis] + box.hi[axis]);
  if (n > 0) {
    std::nth_element(pts.begin() + static_cast<std::ptrdiff_t>(begin), pts.begin() + static_cast<std::ptrdiff_t>(k),
                     pts.begin() + static_cast<std::ptrdiff_t>(end), [&](const Vec3& p, const Vec3& q) { return p[axis] < q[axis]; });
    if (k < end) {
      // Between the k-th point and the largest below it, so the k-th starts the right box.
      Real below = box.lo[axis];
      for (std::size_t m = begin; m < k; ++m) below = std::max(below, pts[m][axis]);
      cut = k > begin ? 0.5 * (below + pts[k][axis]) : pts[k][axis];
    }
  }
  cut = std::clamp(cut, box.lo[axis], box.hi[axis]);
  FracBox lo = box, hi = box;
  lo.hi[axis] = cut;
  hi.lo[axis] = cut;
  bisect(pts, begin, k, lo, left, L, dim, out);
  bisect(pts, k, end, hi, parts - left, L, dim, out);
}

}  // namespace

Vec3 fractional_position(const System& s, const Vec3& x) {
  const Vec3 L = s.box.length();
  Vec3 f = Vec3::Zero();
  for (int a = 0; a < s.dim; ++a) {
    Real u = (x[a] - s.box.lo[a]) / L[a];
    if (s.box.periodic[a]) {
      u -= std::floor(u);
      f[a] = u >= 1.0 ? 0.0 : u;
    } else {
      f[a] = std::clamp(u, 0.0, std::nextafter(1.0, 0.0));
    }
  }
  return f;
}

int Cut::owner(const Vec3& f, int dim) const {
  for (std::size_t r = 0; r < boxes.size(); ++r)
    if (inside(f, boxes[r], dim)) return static_cast<int>(r);
  return static_cast<int>(boxes.size()) - 1;  // round-off at a cut
}

bool Cut::holds(int r, int owner_part, const Vec3& f, const Box& box, int dim) const {
  return owner_part == r || box_distance(f, boxes[static_cast<std::size_t>(r)], box, dim) < halo;
}

System part_shell(const System& part, const Mat3& virial, const std::vector<std::pair<Vec3, Vec3>>& wall_loads) {
  // What gather() and distribute() make of part 0: the whole's shell, then the part's.
  System w = hollow_copy(part);
  w.reset_break_accounting();
  w.adopt_virial(virial);
  for (std::size_t k = 0; k < w.walls.size() && k < wall_loads.size(); ++k) {
    w.walls[k].force = wall_loads[k].first;
    w.walls[k].moment = wall_loads[k].second;
  }
  return hollow_copy(w);
}

Cut Decomposition::cut() const {
  Cut c;
  c.halo = halo_;
  for (const Part& p : parts_) c.boxes.push_back(p.box);
  return c;
}

std::vector<FracBox> rcb_partition(const std::vector<Vec3>& frac_positions, int parts, const Vec3& L, int dim) {
  std::vector<Vec3> pts = frac_positions;
  std::vector<FracBox> out;
  FracBox all;
  for (int a = dim; a < 3; ++a) all.hi[a] = 1.0;
  bisect(pts, 0, pts.size(), all, parts, L, dim, out);
  return out;
}

Decomposition::Decomposition(const System& whole, int parts, Real margin, bool build_parts) : margin_(margin) {
  if (parts < 1) throw InputError(Diagnostic{"", 0, 0, "parts", std::to_string(parts), "at least 1"});
  parts_.resize(static_cast<std::size_t>(parts));
  virial_sum_ = whole.virial();
  distribute(whole, build_parts);
}

void build_part(System& s) {
  const std::vector<Gid> gid = s.particles.gid;  // in the order before the build's sort
  std::vector<Vec3> fd = s.damping_force(), td = s.damping_moment();
  s.build_neighbors();
  if (fd.empty()) return;
  const std::vector<std::uint32_t>& at = s.index_of_gid();
  std::vector<Vec3> f(fd.size()), t(td.size());
  for (std::size_t k = 0; k < gid.size(); ++k) {
    f[at[gid[k]]] = fd[k];
    if (!td.empty()) t[at[gid[k]]] = td[k];
  }
  s.adopt_damping(std::move(f), std::move(t));
}

Reach reach_of(const System& s) {
  Reach out;
  for (Real r : s.particles.radius) out.r_max = std::max(out.r_max, r);
  const auto& X = s.particles.x;
  for (std::size_t b = 0; b < s.bonds.size(); ++b)
    if (!s.bonds.broken(b)) out.range = std::max(out.range, displacement_since(s, X[s.bonds.j[b]], X[s.bonds.i[b]]));
  visit_interfaces(s.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k)
      if (!(set.state[k].flags & kInterfaceDead))
        out.range = std::max(out.range, displacement_since(s, X[set.links.j[k]], X[set.links.i[k]]));
  });
  return out;
}

Real Decomposition::halo_of(const System& whole) const { return halo_from(reach_of(whole), whole.neighbor.skin, margin_); }

std::vector<Vec3> Decomposition::place(const System& shape, const std::vector<Gid>& gid, const std::vector<Vec3>& x) {
  const std::size_t n = gid.size();
  const Vec3 L = shape.box.length();
  const int dim = shape.dim;
  // New sub-domains, balanced for the particles where they are now.
  std::vector<Vec3> f(n);
  for (std::size_t k = 0; k < n; ++k) f[k] = fractional_position(shape, x[k]);
  const std::vector<FracBox> boxes = rcb_partition(f, parts(), L, dim);
  for (std::size_t r = 0; r < parts_.size(); ++r) {
    parts_[r].box = boxes[r];
    parts_[r].sys.dim = dim;
  }
  const Cut c = cut();
  Gid max_gid = 0;
  for (Gid g : gid) max_gid = std::max(max_gid, g);
  const std::vector<int> before = std::move(owner_);
  const std::vector<Vec3> x_before = std::move(x_dist_);
  const Box box_before = box_dist_;
  box_dist_ = shape.box;
  owner_.assign(static_cast<std::size_t>(max_gid) + 1, -1);
  x_dist_.assign(static_cast<std::size_t>(max_gid) + 1, Vec3::Zero());
  for (std::size_t k = 0; k < n; ++k) {
    const Gid g = gid[k];
    owner_[g] = c.owner(f[k], dim);
    x_dist_[g] = x[k];
    if (g < before.size() && before[g] >= 0 && before[g] != owner_[g]) {
      ++migrations_;
      // Across a periodic boundary since the last distribution: its fractional coordinate,
      // followed continuously (by the minimum image) from where it was then, left [0, 1).
      bool crossed = false;
      for (int a = 0; a < dim; ++a) {
        if (!shape.box.periodic[a]) continue;
        const Real u0 = (x_before[g][a] - box_before.lo[a]) / box_before.length()[a];
        Real du = (x[k][a] - shape.box.lo[a]) / L[a] - u0;
        du -= std::round(du);
        crossed = crossed || u0 + du < 0.0 || u0 + du >= 1.0;
      }
      if (crossed) ++periodic_migrations_;
    }
  }
  return f;
}

void Decomposition::replan(const System& shape, const std::vector<Gid>& gid, const std::vector<Vec3>& x, Real halo) {
  ++distributions_;
  halo_ = halo;
  place(shape, gid, x);
  // The parts are the transport's: their owned counts are known here, their ghosts are not.
  for (Part& p : parts_) {
    p.owned = 0;
    p.ghosts.clear();
  }
  for (Gid g : gid) ++parts_[static_cast<std::size_t>(owner_[g])].owned;
}

void Decomposition::put_aside(const BondStore& broken, const std::vector<std::pair<Vec3, Vec3>>& broken_x0, const InterfaceModel& dead) {
  BondStore bonds;
  for (const BondStore* from : std::initializer_list<const BondStore*>{&broken, &broken_})
    for (std::size_t b = 0; b < from->size(); ++b) copy_bond(*from, b, from->i[b], from->j[b], bonds);
  broken_ = std::move(bonds);
  broken_x0_.insert(broken_x0_.begin(), broken_x0.begin(), broken_x0.end());
  InterfaceModel all = empty_like(dead_);
  visit_interfaces(all, [&](auto& dst) {
    using Set = std::decay_t<decltype(dst)>;
    for (const InterfaceModel* from : std::initializer_list<const InterfaceModel*>{&dead, &dead_}) {
      const Set& src = std::get<Set>(*from);
      for (std::size_t k = 0; k < src.size(); ++k) copy_interface(src, k, 0, 0, dst);
    }
  });
  dead_ = std::move(all);
}

void Decomposition::distribute(const System& whole, bool build_parts) {
  ++distributions_;
  // The parts' copies of the walls hold the whole system's loads until they step.
  wall_loads_.clear();
  for (const Wall& w : whole.walls) wall_loads_.emplace_back(w.force, w.moment);
  halo_ = halo_of(whole);
  const ParticleStore& P = whole.particles;
  const std::size_t n = P.size();
  const int dim = whole.dim;
  const std::vector<Vec3> f = place(whole, P.gid, P.x);
  if (parts() == 1) {  // the whole system, as it is: one part steps exactly as one process
    Part& p = parts_[0];
    p.sys = whole;
    p.owned = n;
    p.ghosts.clear();
    return;
  }
  // Broken bonds and dead interfaces act no more: they are kept here, not in the parts (their
  // ends may be far apart).
  broken_ = BondStore{};
  broken_x0_.clear();
  for (std::size_t b = 0; b < whole.bonds.size(); ++b)
    if (whole.bonds.broken(b)) {
      copy_bond(whole.bonds, b, P.gid[whole.bonds.i[b]], P.gid[whole.bonds.j[b]], broken_);
      const System::BondEnds e = whole.bond_ends(b);
      broken_x0_.emplace_back(P.x0[e.lo], P.x0[e.hi]);
    }
  dead_ = empty_like(whole.interfaces);
  visit_interfaces(dead_, [&](auto& dst) {
    const auto& src = std::get<std::decay_t<decltype(dst)>>(whole.interfaces);
    for (std::size_t k = 0; k < src.size(); ++k)
      if (src.state[k].flags & kInterfaceDead) copy_interface(src, k, 0, 0, dst);
  });
  // The contact histories and the damping travel with the particles, by gid.
  std::vector<std::uint32_t> index(owner_.size(), 0xffffffffu);
  for (std::size_t k = 0; k < n; ++k) index[P.gid[k]] = static_cast<std::uint32_t>(k);
  // (Those of its lists, and those it holds to restore at its next build: a gathered whole
  // that was not built holds them all there.)
  std::vector<System::SavedContact> contacts = whole.linear_contacts();
  contacts.insert(contacts.end(), whole.saved_contacts.begin(), whole.saved_contacts.end());
  std::vector<System::SavedWallContact> wall_contacts = whole.wall_contact_history();
  wall_contacts.insert(wall_contacts.end(), whole.saved_wall_contacts.begin(), whole.saved_wall_contacts.end());
  const std::vector<Vec3>& f_damp = whole.damping_force();
  const std::vector<Vec3>& t_damp = whole.damping_moment();
  const System shell = hollow_copy(whole);  // one copy of the whole, not one per part
  for (int r = 0; r < parts(); ++r) {
    Part& part = parts_[static_cast<std::size_t>(r)];
    System s = shell;
    part.owned = 0;
    part.ghosts.clear();
    std::vector<std::uint32_t> local(n, 0xffffffffu);
    for (std::size_t k = 0; k < n; ++k) {
      const bool mine = owner_[P.gid[k]] == r;
      if (!mine && box_distance(f[k], part.box, whole.box, dim) >= halo_) continue;
      local[k] = static_cast<std::uint32_t>(s.particles.size());
      copy_particle(P, k, s.particles);
      part.owned += mine ? 1 : 0;
      if (!mine) {
        part.ghosts.push_back(P.gid[k]);
        s.particles.fix.back() |= kGhostParticle;
      }
    }
    for (std::size_t b = 0; b < whole.bonds.size(); ++b) {
      const std::uint32_t i = whole.bonds.i[b], j = whole.bonds.j[b];
      if (whole.bonds.broken(b)) continue;
      if (owner_[P.gid[i]] != r && owner_[P.gid[j]] != r) continue;
      if (local[i] == 0xffffffffu || local[j] == 0xffffffffu)
        throw RunError(fmt::format("decomposition: bond {}-{} reaches beyond the halo {:.4g}", P.gid[i], P.gid[j], halo_));
      copy_bond(whole.bonds, b, local[i], local[j], s.bonds);
    }
    // Live interfaces the same way as intact bonds.
    visit_interfaces(s.interfaces, [&](auto& dst) {
      const auto& src = std::get<std::decay_t<decltype(dst)>>(whole.interfaces);
      for (std::size_t k = 0; k < src.size(); ++k) {
        if (src.state[k].flags & kInterfaceDead) continue;
        const std::uint32_t i = src.links.i[k], j = src.links.j[k];
        if (owner_[P.gid[i]] != r && owner_[P.gid[j]] != r) continue;
        if (local[i] == 0xffffffffu || local[j] == 0xffffffffu)
          throw RunError(fmt::format("decomposition: interface {}-{} reaches beyond the halo {:.4g}", src.links.gi[k], src.links.gj[k],
                                     halo_));
        copy_interface(src, k, local[i], local[j], dst);
      }
    });
    for (const System::SavedContact& c : contacts)
      if (local[index[c.a]] != 0xffffffffu && local[index[c.b]] != 0xffffffffu) s.saved_contacts.push_back(c);
    for (const System::SavedWallContact& c : wall_contacts)
      if (local[index[c.gid]] != 0xffffffffu) s.saved_wall_contacts.push_back(c);
    s.reset_break_accounting();
    if (f_damp.size() == n) {
      std::vector<Vec3> fd(s.particles.size()), td(t_damp.size() == n ? s.particles.size() : 0);
      for (std::size_t k = 0; k < s.particles.size(); ++k) {
        const std::uint32_t m = index[s.particles.gid[k]];
        fd[k] = f_damp[m];
        if (!td.empty()) td[k] = t_damp[m];
      }
      s.adopt_damping(std::move(fd), std::move(td));
    }
    if (build_parts) {
      build_part(s);
      // Displacements count from the positions the part holds after its build (which wraps
      // them into the box), as a part on a rank of its own sees them. (A part built on its rank
      // counts there; the positions here serve the migration counts, which follow the minimum
      // image.)
      for (std::size_t k = 0; k < s.particles.size(); ++k)
        if (!(s.particles.fix[k] & kGhostParticle)) x_dist_[s.particles.gid[k]] = s.particles.x[k];
    }
    part.sys = std::move(s);
  }
}

std::size_t Decomposition::owned(int r) const {
  const Part& p = parts_[static_cast<std::size_t>(r)];
  return p.owned;
}

Real Decomposition::max_displacement() const {
  Real d = 0.0;
  for (const Part& p : parts_) {
    const System& s = p.sys;
    for (std::size_t k = 0; k < s.particles.size(); ++k)
      if (!(s.particles.fix[k] & kGhostParticle)) d = std::max(d, displacement_since(s, s.particles.x[k], x_dist_[s.particles.gid[k]]));
  }
  return d;
}

Mat3 sum_in_part_order(const std::vector<Mat3>& partial) {
  Mat3 sum = Mat3::Zero();
  for (const Mat3& m : partial) sum += m;
  return sum;
}

Real displacement_since(const System& s, const Vec3& x, const Vec3& x_dist) {
  const Vec3 L = s.box.length();
  Vec3 d = x - x_dist;
  for (int a = 0; a < s.dim; ++a)
    if (s.box.periodic[a]) d[a] -= L[a] * std::round(d[a] / L[a]);
  return d.norm();
}

void Decomposition::advance() {
  for (Part& p : parts_) p.sys.advance_drift();
  // Pressure control drives every part's box with the whole system's pressure: the parts' sums
  // added in part order (a cut interaction counts half in each of its two parts).
  const Real control = parts_[0].sys.pressure_control.enabled ? parts_[0].sys.pressure_of(stress_sum()) : 0.0;
  for (Part& p : parts_) p.sys.advance_box(control);
  // Ghosts take their owners' positions and velocities (after the drift, before the forces).
  for (Part& p : parts_) {
    System& s = p.sys;
    for (Gid g : p.ghosts) {
      const System& o = parts_[static_cast<std::size_t>(owner_[g])].sys;
      copy_motion(o.particles, o.index_of_gid()[g], s.particles, s.index_of_gid()[g]);
    }
  }
  // Every part builds its lists at the same steps, so all wrap and choose images alike.
  bool rebuild = false;
  for (const Part& p : parts_) rebuild = rebuild || p.sys.needs_rebuild();
  for (Part& p : parts_) p.sys.advance_end(rebuild);
  for (std::size_t r = 0; r < parts_.size(); ++r) {
    System& s = parts_[r].sys;
    for (const BreakEvent& e : s.breaks())
      if (owner_[s.bond_gi(e.bond)] == static_cast<int>(r)) breaks_.emplace_back(e.step, s.bond_gi(e.bond), s.bond_gj(e.bond));
    visit_interfaces(s.interfaces, [&](const auto& set) {
      for (const InterfaceBreak& e : s.interface_breaks()) {
        const Gid gi = set.links.gi[e.entry];
        if (owner_[gi] == static_cast<int>(r)) interface_breaks_.push_back({e.step, gi, set.links.gj[e.entry], e.element, e.mode});
      }
    });
    s.clear_breaks();
  }
  // The virial and the wall loads of this force evaluation, before a distribution replaces the
  // parts (whose copies of the walls then hold the whole system's loads).
  std::vector<Mat3> partial;
  std::vector<std::vector<std::pair<Vec3, Vec3>>> loads;
  for (const Part& p : parts_) {
    partial.push_back(p.sys.virial());
    loads.emplace_back();
    for (const Wall& w : p.sys.walls) loads.back().emplace_back(w.force, w.moment);
  }
  virial_sum_ = sum_in_part_order(partial);
  wall_loads_ = sum_wall_loads(loads);
  if (parts() > 1 && max_displacement() > margin_) distribute(gather(false));
}

Mat3 Decomposition::stress_sum() const {
  std::vector<Mat3> partial;
  for (const Part& p : parts_) partial.push_back(p.sys.kinetic_sum());
  return sum_in_part_order(partial) + virial_sum_;
}

System Decomposition::gather(bool steppable) const {
  const System& first = parts_[0].sys;
  if (parts() == 1) return first;
  System w = hollow_copy(first);
  // Owned particles in gid order, then each bond from the owner of its lower-id end.
  std::vector<std::pair<Gid, std::pair<int, std::uint32_t>>> owned;
  for (std::size_t r = 0; r < parts_.size(); ++r) {
    const System& s = parts_[r].sys;
    for (std::size_t k = 0; k < s.particles.size(); ++k)
      if (owner_[s.particles.gid[k]] == static_cast<int>(r)) owned.push_back({s.particles.gid[k], {static_cast<int>(r), static_cast<std::uint32_t>(k)}});
  }
  std::sort(owned.begin(), owned.end());
  std::vector<std::uint32_t> index(owner_.size(), 0xffffffffu);
  for (const auto& [g, where] : owned) {
    index[g] = static_cast<std::uint32_t>(w.particles.size());
    copy_particle(parts_[static_cast<std::size_t>(where.first)].sys.particles, where.second, w.particles);
  }
  for (std::size_t r = 0; r < parts_.size(); ++r) {
    const System& s = parts_[r].sys;
    for (std::size_t b = 0; b < s.bonds.size(); ++b) {
      const Gid gi = s.bond_gi(b);  // from the owner of its lower-id end, its i end kept
      if (owner_[gi] == static_cast<int>(r))
        copy_bond(s.bonds, b, index[s.particles.gid[s.bonds.i[b]]], index[s.particles.gid[s.bonds.j[b]]], w.bonds);
    }
  }
  for (std::size_t b = 0; b < broken_.size(); ++b) {
    copy_bond(broken_, b, index[broken_.i[b]], index[broken_.j[b]], w.bonds);
  }
  // Each live interface from the owner of its lower-id end, then the dead ones.
  visit_interfaces(w.interfaces, [&](auto& dst) {
    using Set = std::decay_t<decltype(dst)>;
    for (std::size_t r = 0; r < parts_.size(); ++r) {
      const Set& src = std::get<Set>(parts_[r].sys.interfaces);
      for (std::size_t k = 0; k < src.size(); ++k)
        if (owner_[src.links.gi[k]] == static_cast<int>(r))
          copy_interface(src, k, index[src.links.gi[k]], index[src.links.gj[k]], dst);
    }
    const Set& dead = std::get<Set>(dead_);
    for (std::size_t k = 0; k < dead.size(); ++k) copy_interface(dead, k, index[dead.links.gi[k]], index[dead.links.gj[k]], dst);
  });
  // Each contact's history from the owner of its lower-id end, each wall contact's from the
  // particle's owner.
  for (std::size_t r = 0; r < parts_.size(); ++r) {
    const System& s = parts_[r].sys;
    for (const System::SavedContact& c : s.linear_contacts())
      if (owner_[std::min(c.a, c.b)] == static_cast<int>(r)) w.saved_contacts.push_back(c);
    for (const System::SavedWallContact& c : s.wall_contact_history())
      if (owner_[c.gid] == static_cast<int>(r)) w.saved_wall_contacts.push_back(c);
  }
  w.reset_break_accounting();
  // Its own lists and bond index (the template's were part 0's): a system that can be
  // checkpointed, written or stepped as it is.
  if (steppable) w.build_neighbors();
  w.adopt_virial(virial_sum_);  // the parts' sum, not part 0's
  // The local damping of the last force evaluation, from the owners.
  if (!first.damping_force().empty()) {
    const std::size_t n = w.particles.size();
    std::vector<Vec3> fd(n), td(first.damping_moment().empty() ? 0 : n);
    for (std::size_t k = 0; k < n; ++k) {
      const System& o = parts_[static_cast<std::size_t>(owner_[w.particles.gid[k]])].sys;
      const std::uint32_t m = o.index_of_gid()[w.particles.gid[k]];
      fd[k] = o.damping_force()[m];
      if (!td.empty()) td[k] = o.damping_moment()[m];
    }
    w.adopt_damping(std::move(fd), std::move(td));
  }
  // The walls' loads: every part's contacts with its own particles.
  for (std::size_t k = 0; k < w.walls.size(); ++k) {
    w.walls[k].force = wall_loads_[k].first;
    w.walls[k].moment = wall_loads_[k].second;
  }
  return w;
}

std::vector<std::pair<Vec3, Vec3>> sum_wall_loads(const std::vector<std::vector<std::pair<Vec3, Vec3>>>& partial) {
  std::vector<std::pair<Vec3, Vec3>> out(partial.empty() ? 0 : partial[0].size(), {Vec3::Zero(), Vec3::Zero()});
  for (const auto& p : partial)
    for (std::size_t k = 0; k < out.size(); ++k) {
      out[k].first += p[k].first;
      out[k].second += p[k].second;
    }
  return out;
}

std::vector<WallContactSum> wall_contact_sums(const System& s) {
  std::vector<WallContactSum> out(s.walls.size());
  const std::vector<WallContacts>& wcs = s.wall_contacts();
  for (std::size_t w = 0; w < out.size() && w < wcs.size(); ++w) {
    const WallContacts& wc = wcs[w];
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e] && !(s.particles.fix[wc.idx[e]] & kGhostParticle)) {
        out[w].normal_force += wc.fn[e];
        ++out[w].contacts;
      }
  }
  return out;
}

std::vector<std::tuple<std::int64_t, Gid, Gid>> Decomposition::take_breaks() {
  std::sort(breaks_.begin(), breaks_.end());
  std::vector<std::tuple<std::int64_t, Gid, Gid>> out;
  out.swap(breaks_);
  return out;
}

std::vector<InterfaceBreakRecord> Decomposition::take_interface_breaks() {
  std::sort(interface_breaks_.begin(), interface_breaks_.end());
  std::vector<InterfaceBreakRecord> out;
  out.swap(interface_breaks_);
  return out;
}

}  // namespace grainlab
