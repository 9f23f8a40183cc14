#include "parallel/rank_decomposition.hpp"

#include <algorithm>

#include "core/archive.hpp"
#include "core/error.hpp"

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
    if (sys_.particles.fix[sys_.bonds.i[e.bond]] & kGhostParticle) continue;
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
  std::vector<std::string> all = comm_.gather(system_bytes(sys_));
  sys_ = System{};
  if (planner_) planner_->redistribute(assemble(std::move(all), false), false);
  send_parts();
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
