#include "parallel/rank_decomposition.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <tuple>
#include <type_traits>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "physics/state_archive.hpp"

namespace grainlab {

namespace {

std::string system_bytes(const System& s) {
  ByteWriter w;
  s.save_state(w);
  return w.take();
}

System system_from(const std::string& bytes, const char* what) {
  ByteReader r(bytes.data(), bytes.size(), what);
  System s;
  s.load_state(r);
  return s;
}

}  // namespace

RankDecomposition::RankDecomposition(Communicator& comm, const System* whole, Real margin, bool log_breaks)
    : comm_(comm), margin_(margin), log_breaks_(log_breaks) {
  if (comm_.rank() == 0) {
    if (!whole) throw RunError("RankDecomposition: rank 0 needs the system to decompose");
    planner_ = std::make_unique<Decomposition>(*whole, comm_.size(), margin, false);  // each rank builds its own
  }
  // The whole system's virial until the parts have evaluated their own (rank 0's, to every rank).
  const Mat3 v = whole ? whole->virial() : Mat3::Zero();
  const std::vector<double> all = comm_.allgather(std::vector<double>(v.data(), v.data() + 9));
  virial_sum_ = Eigen::Map<const Mat3>(all.data());
  send_parts();
  // The walls' loads until the parts have evaluated their own: the whole system's, rank 0's.
  sum_walls_over_ranks(whole ? *whole : sys_, true);
}

void RankDecomposition::send_parts() {
  const int R = comm_.size();
  std::vector<std::string> out;
  if (planner_) {
    // recv[r][q]: the ghosts of part r that part q owns, in their order in part r; what q sends
    // to r is the same list.
    std::vector<std::vector<std::vector<Gid>>> recv(static_cast<std::size_t>(R), std::vector<std::vector<Gid>>(static_cast<std::size_t>(R)));
    for (int r = 0; r < R; ++r)
      for (Gid g : planner_->ghosts(r)) recv[static_cast<std::size_t>(r)][static_cast<std::size_t>(planner_->owner(g))].push_back(g);
    out.resize(static_cast<std::size_t>(R));
    for (int r = 0; r < R; ++r) {
      ByteWriter w;
      {
        // Not built yet: its rank builds it. The contact histories it holds to restore at that
        // build are not part of a system's state (every build consumes them), so they follow it.
        System s = planner_->release_part(r);  // freed as soon as it is written
        s.save_state(w);
        w(s.saved_contacts, s.saved_wall_contacts);
      }
      std::vector<std::vector<Gid>> send(static_cast<std::size_t>(R));
      for (int q = 0; q < R; ++q) send[static_cast<std::size_t>(q)] = recv[static_cast<std::size_t>(q)][static_cast<std::size_t>(r)];
      w(recv[static_cast<std::size_t>(r)], send);
      out[static_cast<std::size_t>(r)] = w.take();
    }
  }
  const std::string mine = comm_.scatter(std::move(out));
  ByteReader rd(mine.data(), mine.size(), "decomposition part");
  sys_.load_state(rd);
  rd(sys_.saved_contacts, sys_.saved_wall_contacts);
  recv_.clear();
  send_.clear();
  rd(recv_, send_);
  if (recv_.size() != static_cast<std::size_t>(R) || send_.size() != static_cast<std::size_t>(R))
    throw RunError("decomposition: a part arrived with ghost lists for another rank count");
  start_part();
}

void RankDecomposition::start_part() {
  const int R = comm_.size();
  build_part(sys_);
  ++distributions_;
  const ParticleStore& P = sys_.particles;
  owned_ = 0;
  x_dist_.clear();
  for (std::size_t k = 0; k < P.size(); ++k)
    if (!(P.fix[k] & kGhostParticle)) {
      ++owned_;
      x_dist_.emplace_back(P.gid[k], P.x[k]);
    }
  send_buf_.assign(static_cast<std::size_t>(R), {});
  recv_buf_.assign(static_cast<std::size_t>(R), {});
  const std::size_t stride = motion_doubles();
  for (int q = 0; q < R; ++q) {
    send_buf_[static_cast<std::size_t>(q)].resize(stride * send_[static_cast<std::size_t>(q)].size());
    recv_buf_[static_cast<std::size_t>(q)].resize(stride * recv_[static_cast<std::size_t>(q)].size());
  }
}

std::size_t RankDecomposition::motion_doubles() const { return sys_.particles.rotational ? 13 : 6; }

namespace {
// Per wall: force, moment, normal force sum, contact count (exact in a double up to 2^53).
constexpr std::size_t kPerWall = 8;
}  // namespace

void RankDecomposition::append_wall_doubles(const System& from, std::vector<double>& mine) {
  const std::vector<WallContactSum> sums = grainlab::wall_contact_sums(from);
  for (std::size_t k = 0; k < from.walls.size(); ++k) {
    const Wall& w = from.walls[k];
    for (const Vec3* v : {&w.force, &w.moment}) mine.insert(mine.end(), v->data(), v->data() + 3);
    mine.push_back(sums[k].normal_force);
    mine.push_back(static_cast<double>(sums[k].contacts));
  }
}

void RankDecomposition::take_wall_sums(const std::vector<double>& all, std::size_t per_rank, std::size_t offset,
                                       std::size_t ranks) {
  const std::size_t n = sys_.walls.size();
  std::vector<std::vector<std::pair<Vec3, Vec3>>> partial(ranks);
  wall_sums_.assign(n, {});
  for (std::size_t r = 0; r < ranks; ++r)
    for (std::size_t k = 0, at = r * per_rank + offset; k < n; ++k, at += kPerWall) {
      partial[r].emplace_back(Vec3(all[at], all[at + 1], all[at + 2]), Vec3(all[at + 3], all[at + 4], all[at + 5]));
      wall_sums_[k].normal_force += all[at + 6];
      wall_sums_[k].contacts += static_cast<std::int64_t>(all[at + 7]);
    }
  wall_loads_ = sum_wall_loads(partial);
}

void RankDecomposition::sum_walls_over_ranks(const System& from, bool rank0_only) {
  std::vector<double> mine;
  append_wall_doubles(from, mine);
  if (rank0_only && comm_.rank() != 0) std::fill(mine.begin(), mine.end(), 0.0);
  const std::vector<double> all = comm_.allgather(mine);
  take_wall_sums(all, mine.size(), 0, rank0_only ? 1 : static_cast<std::size_t>(comm_.size()));
}

Real RankDecomposition::allgather_max(Real mine) {
  const std::vector<double> all = comm_.allgather({mine});
  return *std::max_element(all.begin(), all.end());
}

Mat3 RankDecomposition::sum_over_ranks(const Mat3& mine) {
  const std::vector<double> all = comm_.allgather(std::vector<double>(mine.data(), mine.data() + 9));
  std::vector<Mat3> partial(static_cast<std::size_t>(comm_.size()));
  for (std::size_t r = 0; r < partial.size(); ++r) partial[r] = Eigen::Map<const Mat3>(all.data() + 9 * r);
  return sum_in_part_order(partial);
}

Mat3 RankDecomposition::stress_sum_all() { return sum_over_ranks(sys_.kinetic_sum()) + virial_sum_; }

Mat3 RankDecomposition::stress() { return sys_.stress_of(stress_sum_all()); }

void RankDecomposition::advance() {
  if (redistribute_pending_) redistribute();
  redistribute_pending_ = false;
  // The same phases, on the same bits, as Decomposition::advance for this part.
  sys_.advance_drift();
  const Real control = sys_.pressure_control.enabled ? sys_.pressure_of(stress_sum_all()) : 0.0;
  sys_.advance_box(control);
  // Ghosts take their owners' positions and velocities, and spins and orientations when the
  // particles rotate (after the drift, before the forces).
  const std::vector<std::uint32_t>& index = sys_.index_of_gid();
  ParticleStore& P = sys_.particles;
  const bool rot = motion_doubles() > 6;
  for (std::size_t q = 0; q < send_.size(); ++q) {
    double* o = send_buf_[q].data();
    for (Gid g : send_[q]) {
      const std::uint32_t k = index[g];
      for (int a = 0; a < 3; ++a) *o++ = P.x[k][a];
      for (int a = 0; a < 3; ++a) *o++ = P.v[k][a];
      if (!rot) continue;
      for (int a = 0; a < 3; ++a) *o++ = P.w[k][a];
      for (int a = 0; a < 4; ++a) *o++ = P.q[k].coeffs()[a];
    }
  }
  comm_.exchange(send_buf_, recv_buf_);
  for (std::size_t q = 0; q < recv_.size(); ++q) {
    const double* in = recv_buf_[q].data();
    for (Gid g : recv_[q]) {
      const std::uint32_t k = index[g];
      for (int a = 0; a < 3; ++a) P.x[k][a] = *in++;
      for (int a = 0; a < 3; ++a) P.v[k][a] = *in++;
      if (!rot) continue;
      for (int a = 0; a < 3; ++a) P.w[k][a] = *in++;
      for (int a = 0; a < 4; ++a) P.q[k].coeffs()[a] = *in++;
    }
  }
  // Every rank builds its lists at the same steps, so all wrap and choose images alike.
  const bool rebuild = allgather_max(sys_.needs_rebuild() ? 1.0 : 0.0) > 0.0;
  sys_.advance_end(rebuild);
  const std::vector<std::uint32_t>& idx = sys_.index_of_gid();  // renumbered by a build
  last_breaks_.clear();
  for (const BreakEvent& e : sys_.breaks()) {
    if (!sys_.records(sys_.bonds.i[e.bond], sys_.bonds.j[e.bond])) continue;  // the lower-id end's owner's
    if (log_breaks_) breaks_.emplace_back(e.step, sys_.bond_gi(e.bond), sys_.bond_gj(e.bond));
    last_breaks_.push_back(e);
  }
  last_interface_breaks_.clear();
  visit_interfaces(sys_.interfaces, [&](const auto& set) {
    for (const InterfaceBreak& e : sys_.interface_breaks()) {
      const Gid gi = set.links.gi[e.entry];
      if (sys_.particles.fix[idx[gi]] & kGhostParticle) continue;
      if (log_breaks_) interface_breaks_.push_back({e.step, gi, set.links.gj[e.entry], e.element, e.mode});
      last_interface_breaks_.push_back(e);
    }
  });
  sys_.clear_breaks();
  // One message from every rank for what this force evaluation gives the whole system: the
  // virial, the walls' loads and contact sums (before a distribution replaces the parts), and the
  // largest displacement since the distribution. Each is combined in rank order, as it would be
  // gathered alone.
  std::vector<double> mine;
  if (sys_.track_stress) mine.assign(sys_.virial().data(), sys_.virial().data() + 9);
  const std::size_t at_walls = mine.size();
  append_wall_doubles(sys_, mine);
  const std::size_t at_moved = mine.size();
  const int R = comm_.size();
  if (R > 1) {
    Real d = 0.0;
    for (const auto& [g, x0] : x_dist_) d = std::max(d, displacement_since(sys_, P.x[idx[g]], x0));
    mine.push_back(d);
  }
  if (mine.empty()) return;
  const std::size_t per_rank = mine.size();
  const std::vector<double> all = comm_.allgather(mine);
  if (sys_.track_stress) {
    std::vector<Mat3> partial(static_cast<std::size_t>(R));
    for (std::size_t r = 0; r < partial.size(); ++r) partial[r] = Eigen::Map<const Mat3>(all.data() + per_rank * r);
    virial_sum_ = sum_in_part_order(partial);
  }
  if (!sys_.walls.empty()) take_wall_sums(all, per_rank, at_walls, static_cast<std::size_t>(R));
  if (R > 1) {
    Real d = 0.0;
    for (int r = 0; r < R; ++r) d = std::max(d, all[per_rank * static_cast<std::size_t>(r) + at_moved]);
    // Done at the start of the next step, so that last_breaks() stays valid until then.
    redistribute_pending_ = d > margin_;
  }
}

void RankDecomposition::redistribute() {
  if (comm_.size() > 1) {
    migrate();
    return;
  }
  // One rank: the whole system, as it is (Decomposition keeps one part as the whole).
  std::vector<std::string> all = comm_.gather(system_bytes(sys_));
  sys_ = System{};
  planner_->redistribute(assemble(std::move(all), false), false);
  send_parts();
}

namespace {

// A bond as it moves between ranks: its ends by gid (gi the i end's, the end that evaluates it),
// its class and state.
struct BondRecord {
  Gid gi = 0, gj = 0;
  Real r0 = 0, req = 0;
  std::uint8_t cls = 0, flags = 0;
  std::uint8_t pad[6] = {};  // no uninitialised bytes on the wire
};

BondRecord bond_record(const System& s, std::size_t b) {
  BondRecord r;
  r.gi = s.particles.gid[s.bonds.i[b]];
  r.gj = s.particles.gid[s.bonds.j[b]];
  r.r0 = s.bonds.r0[b];
  r.req = s.bonds.req_of(b);
  r.cls = s.bonds.cls[b];
  r.flags = s.bonds.flags[b];
  return r;
}

// Appends a bond record to `to` with local ends ia (of gi), ib (of gj), as Decomposition copies
// a bond: its i end kept.
void add_bond(const BondRecord& r, std::uint32_t ia, std::uint32_t ib, BondStore& to) {
  to.add_oriented(ia, ib, r.cls, r.r0);
  to.set_state(to.size() - 1, {r.r0, r.req, r.flags});
}

// What one rank sends another at a distribution (and, to rank 0, what it puts aside).
struct Parcel {
  ParticleStore particles;  // this rank's own particles that the other holds next
  std::vector<Vec3> f_damp, t_damp;
  bool damped = false;
  std::vector<BondRecord> bonds;  // intact, the lower-id end this rank's own, an end the other's own next
  InterfaceModel interfaces;      // live, the same way
  std::vector<System::SavedContact> contacts;          // both ends held by the other next
  std::vector<System::SavedWallContact> wall_contacts;  // the particle held by the other next
  std::vector<BondRecord> broken;                       // to rank 0: broken since the last distribution
  std::vector<std::pair<Vec3, Vec3>> broken_x0;
  InterfaceModel dead;

  // Both interface stores hold the law every rank has (the reader's are made empty_like it).
  template <class Ar>
  void fields(Ar& ar) {
    ar(particles, f_damp, t_damp, damped, bonds, contacts, wall_contacts, broken, broken_x0);
    for (InterfaceModel* m : {&interfaces, &dead}) visit_interfaces(*m, [&](auto& set) { ar(set); });
  }
};

}  // namespace

void RankDecomposition::migrate() {
  const int R = comm_.size(), me = comm_.rank();
  const ParticleStore& P = sys_.particles;
  const std::size_t n = P.size();
  const int dim = sys_.dim;
  const auto ghost = [&](std::size_t k) { return (P.fix[k] & kGhostParticle) != 0; };

  // The halo (Decomposition::halo_of) from every rank's reach: each intact bond and live
  // interface is held by a rank that owns one of its ends, from the owners' bits, so the maxima
  // are the whole system's.
  Reach reach = reach_of(sys_);
  const std::vector<double> extents = comm_.allgather({reach.range, reach.r_max});
  for (int r = 0; r < R; ++r) {
    reach.range = std::max(reach.range, extents[2 * static_cast<std::size_t>(r)]);
    reach.r_max = std::max(reach.r_max, extents[2 * static_cast<std::size_t>(r) + 1]);
  }
  const Real halo = halo_from(reach, sys_.neighbor.skin, margin_);

  // Rank 0 cuts the sub-domains from every particle's position, in gid order (the order of the
  // whole system that Decomposition cuts), and sends them with the parts' shell.
  std::string plan;
  {
    std::vector<Gid> gid;
    std::vector<Vec3> x;
    for (std::size_t k = 0; k < n; ++k)
      if (!ghost(k)) {
        gid.push_back(P.gid[k]);
        x.push_back(P.x[k]);
      }
    ByteWriter w;
    w(gid, x);
    std::vector<std::string> all = comm_.gather(w.take());
    if (planner_) {
      std::vector<std::pair<Gid, Vec3>> at;
      for (std::string& bytes : all) {
        ByteReader rd(bytes.data(), bytes.size(), "decomposition positions");
        rd(gid, x);
        std::string().swap(bytes);
        for (std::size_t k = 0; k < gid.size(); ++k) at.emplace_back(gid[k], x[k]);
      }
      std::sort(at.begin(), at.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      gid.resize(at.size());
      x.resize(at.size());
      for (std::size_t k = 0; k < at.size(); ++k) std::tie(gid[k], x[k]) = at[k];
      std::vector<std::pair<Gid, Vec3>>().swap(at);
      planner_->replan(sys_, gid, x, halo);
      const Cut c = planner_->cut();
      // (Every rank reads it from these bytes, as a part sent whole was read.)
      const std::string shell = system_bytes(part_shell(sys_, virial_sum_, wall_loads_));
      ByteWriter pw;
      pw(c.boxes, shell);
      plan = pw.take();
    }
  }
  plan = comm_.broadcast(std::move(plan));
  Cut cut;
  cut.halo = halo;
  System s;
  {
    std::string shell;
    ByteReader rd(plan.data(), plan.size(), "decomposition plan");
    rd(cut.boxes, shell);
    if (cut.boxes.size() != static_cast<std::size_t>(R)) throw RunError("decomposition: a plan for another rank count");
    s = system_from(shell, "decomposition shell");
  }

  // Where each particle this rank holds goes: its owner next, and the parts that hold it (CSR).
  std::vector<Vec3> f(n);
  std::vector<int> owner(n);
  std::vector<std::uint32_t> held_start(n + 1, 0);
  std::vector<int> held_by;
  for (std::size_t k = 0; k < n; ++k) {
    f[k] = fractional_position(sys_, P.x[k]);
    owner[k] = cut.owner(f[k], dim);
    for (int r = 0; r < R; ++r)
      if (cut.holds(r, owner[k], f[k], sys_.box, dim)) held_by.push_back(r);
    held_start[k + 1] = static_cast<std::uint32_t>(held_by.size());
  }
  const auto holders = [&](std::size_t k) {
    return std::pair(held_by.begin() + held_start[k], held_by.begin() + held_start[k + 1]);
  };
  const auto held_by_part = [&](std::size_t k, int r) {
    const auto [a, b] = holders(k);
    return std::find(a, b, r) != b;
  };
  const std::vector<std::uint32_t>& ix = sys_.index_of_gid();

  std::vector<Parcel> out(static_cast<std::size_t>(R));
  out[static_cast<std::size_t>(me)].bonds.reserve(sys_.bonds.size());  // most stay
  const bool damped = !sys_.damping_force().empty();
  for (Parcel& p : out) {
    p.interfaces = empty_like(sys_.interfaces);
    p.dead = empty_like(sys_.interfaces);
    p.damped = damped;
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (ghost(k)) continue;
    const auto [a, b] = holders(k);
    for (auto it = a; it != b; ++it) {
      Parcel& p = out[static_cast<std::size_t>(*it)];
      if (p.particles.size() == 0) p.particles.set_rotational(P.rotational);
      p.particles.append_from(P, k);
      if (!damped) continue;
      p.f_damp.push_back(sys_.damping_force()[k]);
      if (!sys_.damping_moment().empty()) p.t_damp.push_back(sys_.damping_moment()[k]);
    }
  }
  // Each bond by the rank of its lower-id end: to its ends' owners next, or aside.
  for (std::size_t b = 0; b < sys_.bonds.size(); ++b) {
    const std::uint32_t i = sys_.bonds.i[b], j = sys_.bonds.j[b];
    if (ghost(P.gid[i] < P.gid[j] ? i : j)) continue;
    const BondRecord rec = bond_record(sys_, b);
    if (sys_.bonds.broken(b)) {
      out[0].broken.push_back(rec);
      const System::BondEnds e = sys_.bond_ends(b);
      out[0].broken_x0.emplace_back(P.x0[e.lo], P.x0[e.hi]);
      continue;
    }
    out[static_cast<std::size_t>(owner[i])].bonds.push_back(rec);
    if (owner[j] != owner[i]) out[static_cast<std::size_t>(owner[j])].bonds.push_back(rec);
  }
  visit_interfaces(sys_.interfaces, [&](const auto& set) {
    using Set = std::decay_t<decltype(set)>;
    for (std::size_t k = 0; k < set.size(); ++k) {
      const std::uint32_t i = ix[set.links.gi[k]], j = ix[set.links.gj[k]];
      if (ghost(i)) continue;
      if (set.state[k].flags & kInterfaceDead) {
        copy_interface(set, k, 0, 0, std::get<Set>(out[0].dead));
        continue;
      }
      copy_interface(set, k, 0, 0, std::get<Set>(out[static_cast<std::size_t>(owner[i])].interfaces));
      if (owner[j] != owner[i]) copy_interface(set, k, 0, 0, std::get<Set>(out[static_cast<std::size_t>(owner[j])].interfaces));
    }
  });
  // Each contact's history from the owner of its lower-id end, to the parts that hold both ends
  // next; each wall contact's from its particle's owner, to the parts that hold the particle.
  for (const System::SavedContact& c : sys_.linear_contacts()) {
    const std::uint32_t ka = ix[c.a], kb = ix[c.b];
    if (ghost(ix[std::min(c.a, c.b)])) continue;
    const auto [a, b] = holders(ka);
    for (auto it = a; it != b; ++it)
      if (held_by_part(kb, *it)) out[static_cast<std::size_t>(*it)].contacts.push_back(c);
  }
  for (const System::SavedWallContact& c : sys_.wall_contact_history()) {
    const std::uint32_t k = ix[c.gid];
    if (ghost(k)) continue;
    const auto [a, b] = holders(k);
    for (auto it = a; it != b; ++it) out[static_cast<std::size_t>(*it)].wall_contacts.push_back(c);
  }
  // What stays on this rank (most of its part) is kept as it is; the rest goes as bytes.
  Parcel kept = std::move(out[static_cast<std::size_t>(me)]);
  std::vector<std::string> bytes(static_cast<std::size_t>(R));
  for (int r = 0; r < R; ++r) {
    if (r == me) continue;
    ByteWriter counter{ByteWriter::CountOnly{}}, w;  // counted first, so the bytes are reserved once
    out[static_cast<std::size_t>(r)].fields(counter);
    w.reserve(counter.size());
    out[static_cast<std::size_t>(r)].fields(w);
    bytes[static_cast<std::size_t>(r)] = w.take();
    out[static_cast<std::size_t>(r)] = Parcel{};
  }
  const InterfaceModel law = empty_like(sys_.interfaces);
  sys_ = System{};  // all it holds is on its way
  f = {};
  owner = {};
  held_by = {};
  bytes = comm_.alltoall(std::move(bytes));

  // The new part, in the order Decomposition::distribute makes it from the gathered whole:
  // particles by gid, then each sender's bonds, interfaces and contact histories in rank order
  // (the whole holds them in the order of the parts that own their lower-id ends).
  std::vector<Parcel> in(static_cast<std::size_t>(R));
  for (int r = 0; r < R; ++r) {
    Parcel& p = in[static_cast<std::size_t>(r)];
    if (r == me) {
      p = std::move(kept);
      continue;
    }
    p.interfaces = law;
    p.dead = law;
    std::string& b = bytes[static_cast<std::size_t>(r)];
    ByteReader rd(b.data(), b.size(), "decomposition parcel");
    p.fields(rd);
    std::string().swap(b);
  }
  std::vector<std::pair<Gid, std::pair<std::uint32_t, std::uint32_t>>> order;  // gid, (sender, index)
  Gid max_gid = 0;
  for (std::uint32_t r = 0; r < in.size(); ++r)
    for (std::uint32_t k = 0; k < in[r].particles.size(); ++k) {
      order.push_back({in[r].particles.gid[k], {r, k}});
      max_gid = std::max(max_gid, in[r].particles.gid[k]);
    }
  std::sort(order.begin(), order.end());
  std::vector<std::uint32_t> local(order.empty() ? 0 : static_cast<std::size_t>(max_gid) + 1, 0xffffffffu);
  const bool damp = std::any_of(in.begin(), in.end(), [](const Parcel& p) { return p.damped; });
  std::vector<Vec3> fd, td;
  recv_.assign(static_cast<std::size_t>(R), {});
  send_.assign(static_cast<std::size_t>(R), {});
  for (const auto& [g, from] : order) {
    const Parcel& p = in[from.first];
    local[g] = static_cast<std::uint32_t>(s.particles.size());
    if (s.particles.size() == 0) s.particles.set_rotational(p.particles.rotational);
    s.particles.append_from(p.particles, from.second);
    const Vec3 fk = fractional_position(s, s.particles.x.back());
    const int o = cut.owner(fk, dim);
    if (o != me) {
      s.particles.fix.back() |= kGhostParticle;
      recv_[static_cast<std::size_t>(o)].push_back(g);
    } else {
      // The ranks that hold it as a ghost, which it now sends its motion to each step.
      for (int r = 0; r < R; ++r)
        if (r != me && cut.holds(r, me, fk, s.box, dim)) send_[static_cast<std::size_t>(r)].push_back(g);
    }
    if (!damp) continue;
    fd.push_back(p.f_damp[from.second]);
    if (!p.t_damp.empty()) td.push_back(p.t_damp[from.second]);
  }
  const auto end_of = [&](Gid g) {
    const std::uint32_t k = g < local.size() ? local[g] : 0xffffffffu;
    if (k == 0xffffffffu) throw RunError(fmt::format("decomposition: a link of particle {} reaches beyond the halo {:.4g}", g, cut.halo));
    return k;
  };
  for (const Parcel& p : in)
    for (const BondRecord& r : p.bonds) add_bond(r, end_of(r.gi), end_of(r.gj), s.bonds);
  visit_interfaces(s.interfaces, [&](auto& dst) {
    using Set = std::decay_t<decltype(dst)>;
    for (const Parcel& p : in) {
      const Set& src = std::get<Set>(p.interfaces);
      for (std::size_t k = 0; k < src.size(); ++k) copy_interface(src, k, end_of(src.links.gi[k]), end_of(src.links.gj[k]), dst);
    }
  });
  for (const Parcel& p : in) {
    s.saved_contacts.insert(s.saved_contacts.end(), p.contacts.begin(), p.contacts.end());
    s.saved_wall_contacts.insert(s.saved_wall_contacts.end(), p.wall_contacts.begin(), p.wall_contacts.end());
  }
  s.reset_break_accounting();
  if (damp) s.adopt_damping(std::move(fd), std::move(td));
  if (planner_) {
    // The bonds broken and interfaces dead since the last distribution, in rank order.
    BondStore broken;
    std::vector<std::pair<Vec3, Vec3>> x0;
    InterfaceModel dead = law;
    for (const Parcel& p : in) {
      for (const BondRecord& r : p.broken) add_bond(r, r.gi, r.gj, broken);
      x0.insert(x0.end(), p.broken_x0.begin(), p.broken_x0.end());
      visit_interfaces(dead, [&](auto& dst) {
        using Set = std::decay_t<decltype(dst)>;
        const Set& src = std::get<Set>(p.dead);
        for (std::size_t k = 0; k < src.size(); ++k) copy_interface(src, k, 0, 0, dst);
      });
    }
    planner_->put_aside(broken, x0, dead);
  }
  in.clear();
  sys_ = std::move(s);
  start_part();
}

System RankDecomposition::assemble(std::vector<std::string> parts, bool steppable) {
  for (std::size_t r = 0; r < parts.size(); ++r) {
    planner_->restore_part(static_cast<int>(r), system_from(parts[r], "decomposition part"));
    std::string().swap(parts[r]);
  }
  System whole = planner_->gather(steppable);
  for (std::size_t r = 0; r < parts.size(); ++r) planner_->restore_part(static_cast<int>(r), System{});
  whole.adopt_virial(virial_sum_);  // the whole's, not part 0's
  for (std::size_t k = 0; k < whole.walls.size(); ++k) {
    whole.walls[k].force = wall_loads_[k].first;
    whole.walls[k].moment = wall_loads_[k].second;
  }
  return whole;
}

System RankDecomposition::gather() {
  std::vector<std::string> all = comm_.gather(system_bytes(sys_));
  return planner_ ? assemble(std::move(all)) : System{};
}

Real decomposition_margin(const System& s) {
  Real d = 0.0;
  for (Real r : s.particles.radius) d += 2.0 * r;
  return 0.25 * d / static_cast<Real>(std::max<std::size_t>(1, s.particles.size()));
}

std::vector<std::int64_t> RankDecomposition::gather_int64s(const std::vector<std::int64_t>& mine) {
  ByteWriter w;
  w(mine);
  std::vector<std::int64_t> out;
  for (const std::string& bytes : comm_.gather(w.take())) {
    ByteReader r(bytes.data(), bytes.size(), "decomposition breaks");
    std::vector<std::int64_t> v;
    r(v);
    out.insert(out.end(), v.begin(), v.end());
  }
  return out;
}

std::vector<std::tuple<std::int64_t, Gid, Gid>> RankDecomposition::gather_breaks() {
  std::vector<std::int64_t> flat;
  for (const auto& [step, a, b] : breaks_)
    for (std::int64_t v : {step, static_cast<std::int64_t>(a), static_cast<std::int64_t>(b)}) flat.push_back(v);
  breaks_.clear();
  const std::vector<std::int64_t> v = gather_int64s(flat);
  std::vector<std::tuple<std::int64_t, Gid, Gid>> out;
  for (std::size_t k = 0; k + 2 < v.size(); k += 3) out.emplace_back(v[k], static_cast<Gid>(v[k + 1]), static_cast<Gid>(v[k + 2]));
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<InterfaceBreakRecord> RankDecomposition::gather_interface_breaks() {
  std::vector<std::int64_t> flat;
  for (const InterfaceBreakRecord& b : interface_breaks_)
    for (std::int64_t v : {b.step, static_cast<std::int64_t>(b.gi), static_cast<std::int64_t>(b.gj), static_cast<std::int64_t>(b.element),
                           static_cast<std::int64_t>(b.mode)})
      flat.push_back(v);
  interface_breaks_.clear();
  const std::vector<std::int64_t> v = gather_int64s(flat);
  std::vector<InterfaceBreakRecord> out;
  for (std::size_t k = 0; k + 4 < v.size(); k += 5)
    out.push_back({v[k], static_cast<Gid>(v[k + 1]), static_cast<Gid>(v[k + 2]), static_cast<int>(v[k + 3]), static_cast<int>(v[k + 4])});
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace grainlab
