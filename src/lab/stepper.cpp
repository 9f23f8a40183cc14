#include "lab/stepper.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace grainlab {

void Stepper::decompose() {
  if (!comm_) return;
  margin_ = comm_->allgather({comm_->rank() == 0 ? decomposition_margin(sys_) : 0.0})[0];
  recut();
}

void Stepper::recut() {
  dec_.reset();
  dec_ = std::make_unique<RankDecomposition>(*comm_, comm_->rank() == 0 ? &sys_ : nullptr, margin_);
  sys_ = System{};  // rank 0 gathers the whole again when it needs it
}

bool Stepper::any(bool mine) {
  if (!comm_) return mine;
  for (double v : comm_->allgather({mine ? 1.0 : 0.0}))
    if (v != 0.0) return true;
  return false;
}

std::vector<double> Stepper::sum(const std::vector<double>& mine) {
  if (!comm_) return mine;
  const std::vector<double> all = comm_->allgather(mine);
  std::vector<double> out(mine.size(), 0.0);
  for (std::size_t r = 0, at = 0; r < static_cast<std::size_t>(comm_->size()); ++r)
    for (std::size_t k = 0; k < mine.size(); ++k) out[k] += all[at++];
  return out;
}

int Stepper::stop_signal() {
  int signal = 0;
  for (double v : comm_->allgather({static_cast<double>(RunCheckpoints::pending_stop())})) signal = std::max(signal, static_cast<int>(v));
  return signal;
}

void Stepper::throw_interrupted(int signal) const {
  throw Interrupted(fmt::format("stopped by a signal at step {}; rank 0 wrote the checkpoint", now().step), signal, "");
}

// ------------------------------------------------------------------------------- LabStepper

std::vector<WallContactSum> LabStepper::wall_sums() const { return dec_ ? dec_->wall_contact_sums() : wall_contact_sums(sys_); }

void LabStepper::set_wall_velocity(std::size_t k, const Vec3& v) {
  if (dec_) dec_->set_wall_velocity(k, v, dec_->part().walls[k].radial_velocity);
  else sys_.walls[k].velocity = v;
}

void LabStepper::set_wall_radial_velocity(std::size_t k, Real radial) {
  if (dec_) dec_->set_wall_velocity(k, dec_->part().walls[k].velocity, radial);
  else sys_.walls[k].radial_velocity = radial;
}

void LabStepper::stop_walls() {
  for (std::size_t k = 0; k < now().walls.size(); ++k) {
    set_wall_velocity(k, Vec3::Zero());
    set_wall_radial_velocity(k, 0.0);
  }
}

std::vector<double> LabStepper::equilibrium_sums() {
  // System::mean_unbalanced_force and mean_contact_force over this rank's own particles and the
  // interactions whose lower-id end it owns (each counted once over the ranks).
  const System& s = dec_->part();
  const ParticleStore& P = s.particles;
  auto ghost = [&](std::uint32_t i) { return (P.fix[i] & kGhostParticle) != 0; };
  Real unbal = 0.0, contact = 0.0, free = 0.0, contacts = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    const std::uint8_t fx = P.fix[i];
    if (ghost(static_cast<std::uint32_t>(i)) || P.inv_mass[i] <= 0.0 || (fx & kFixVelocity) == kFixVelocity) continue;
    Vec3 f = P.f[i];
    for (int a = 0; a < 3; ++a)
      if (fx & (1u << a)) f[a] = 0.0;
    unbal += f.norm();
    free += 1.0;
  }
  for (const PairRecord& c : s.active_pairs())
    if (!ghost(P.gid[c.i] < P.gid[c.j] ? c.i : c.j)) {
      contact += c.force.norm();
      contacts += 1.0;
    }
  for (std::size_t b = 0; b < s.bonds.size(); ++b)
    if (!(s.bonds.state[b].flags & kBondBroken) && !ghost(s.bonds.i[b])) {
      contact += std::abs(s.bond_force(b));
      contacts += 1.0;
    }
  visit_interfaces(s.interfaces, [&](const auto& set) {
    for (std::size_t k = 0; k < set.size(); ++k)
      if (!(set.state[k].flags & kInterfaceDead) && !ghost(P.gid[set.links.i[k]] < P.gid[set.links.j[k]] ? set.links.i[k] : set.links.j[k])) {
        contact += set.f[k].norm();
        contacts += 1.0;
      }
  });
  for (const WallContacts& wc : s.wall_contacts())
    for (std::size_t e = 0; e < wc.idx.size(); ++e)
      if (wc.active[e] && !ghost(wc.idx[e])) {
        contact += wc.f[e].norm();
        contacts += 1.0;
      }
  return sum({unbal, free, contact, contacts});
}

Real LabStepper::equilibrium_ratio() {
  if (!dec_) return sys_.equilibrium_ratio();
  const std::vector<double> t = equilibrium_sums();
  const Real mean_unbal = t[1] > 0 ? t[0] / t[1] : 0.0, mean_contact = t[3] > 0 ? t[2] / t[3] : 0.0;
  if (mean_contact == 0.0) return mean_unbal > 0 ? std::numeric_limits<Real>::infinity() : 0.0;
  return mean_unbal / mean_contact;
}

Real LabStepper::mean_contact_force() {
  if (!dec_) return sys_.mean_contact_force();
  const std::vector<double> t = equilibrium_sums();
  return t[3] > 0 ? t[2] / t[3] : 0.0;
}

void LabStepper::set_group_velocity(const GrainGroup& g, int axis, Real v) {
  if (dec_) {
    dec_->set_velocity_component(g.gid, axis, v);
    return;
  }
  g.each(sys_, [&](std::size_t, std::size_t i) { sys_.particles.v[i][axis] = v; });
}

template <class F>
std::vector<Real> LabStepper::group_sums(const std::vector<const GrainGroup*>& groups, F&& value, bool mean) {
  std::vector<double> mine;
  const System& s = now();
  if (!dec_) {
    // In the group's order, as one process always summed.
    for (const GrainGroup* g : groups) {
      Real t = 0.0;
      g->each(s, [&](std::size_t, std::size_t i) { t += value(s, i); });
      mine.push_back(t);
    }
  } else {
    for (const GrainGroup* g : groups) {
      const std::vector<char> own = g->own_flags(s);
      Real t = 0.0;
      for (std::size_t i = 0; i < own.size(); ++i)
        if (own[i]) t += value(s, i);
      mine.push_back(t);
    }
    mine = sum(mine);
  }
  if (mean)
    for (std::size_t k = 0; k < groups.size(); ++k) mine[k] /= static_cast<Real>(std::max<std::size_t>(1, groups[k]->size()));
  return mine;
}

std::vector<Real> LabStepper::mean_coordinates(const std::vector<const GrainGroup*>& groups, int axis) {
  return group_sums(groups, [axis](const System& s, std::size_t i) { return s.particles.x[i][axis]; }, true);
}

std::vector<Real> LabStepper::force_sums(const std::vector<const GrainGroup*>& groups, int axis) {
  return group_sums(groups, [axis](const System& s, std::size_t i) { return s.particles.f[i][axis]; }, false);
}

std::vector<Vec3> LabStepper::positions(const GrainGroup& g) {
  if (!dec_) return g.positions(sys_);
  const System& s = dec_->part();
  const auto& ix = s.index_of_gid();
  std::vector<std::int64_t> at;
  std::vector<Vec3> x;
  for (std::size_t k = 0; k < g.gid.size(); ++k) {
    const Gid gid = g.gid[k];
    if (gid < ix.size() && ix[gid] != 0xffffffffu && !(s.particles.fix[ix[gid]] & kGhostParticle)) {
      at.push_back(static_cast<std::int64_t>(k));
      x.push_back(s.particles.x[ix[gid]]);
    }
  }
  ByteWriter w;
  w(at, x);
  std::vector<Vec3> out;
  const std::vector<std::string> all = comm_->gather(w.take());
  if (all.empty()) return out;
  out.assign(g.gid.size(), Vec3::Zero());
  std::size_t found = 0;
  for (const std::string& bytes : all) {
    ByteReader r(bytes.data(), bytes.size(), "group positions");
    at.clear();
    x.clear();
    r(at, x);
    for (std::size_t k = 0; k < at.size(); ++k) out[static_cast<std::size_t>(at[k])] = x[k];
    found += at.size();
  }
  if (found != g.gid.size())
    throw RunError(fmt::format("decomposition: {} of a group's {} grains have an owner", found, g.gid.size()));
  return out;
}

Mat3 LabStepper::group_stress(const GrainGroup& g, Real porosity) {
  if (!dec_) return grain_group_stress(sys_, g.flags(sys_), porosity);
  const GroupStressSum part = grain_group_stress_sum(dec_->part(), g.own_flags(dec_->part()));
  std::vector<double> mine(part.sum.data(), part.sum.data() + 9);
  mine.push_back(part.volume);
  const std::vector<double> t = sum(mine);
  const Mat3 total = Eigen::Map<const Mat3>(t.data());
  return t[9] > 0 ? Mat3((1.0 - porosity) / t[9] * total) : Mat3(Mat3::Zero());
}

Real LabStepper::region_porosity(const Region& r) {
  if (!dec_) return measure_region(r, sys_, sys_.contacts_per_particle()).porosity;
  const ParticleStore& P = dec_->part().particles;
  Real solid = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i)
    if (!(P.fix[i] & kGhostParticle)) solid += r.grain_volume_inside(P.x[i], P.radius[i]);
  return 1.0 - sum({solid})[0] / r.volume();
}

Real LabStepper::gauge_strain(const GaugePair& g) {
  const std::vector<Vec3> xm = positions(g.minus), xp = positions(g.plus);
  return writer() ? g.strain(xm, xp) : 0.0;
}

void LabStepper::take_cracks(CrackLog& log, Real strain) {
  if (!dec_) {
    log.collect(sys_, strain);
    return;
  }
  log.take(dec_->part(), dec_->last_interface_breaks(), strain);
}

void LabStepper::snapshot(RunOutputs& out, CrackLog& log, bool on) {
  if (!on) return;
  flush_cracks(log);
  const System& w = whole();
  if (writer()) out.snapshot(w, log.shapes());
  release_whole();
}

void LabStepper::flush_cracks(CrackLog& log) {
  if (!dec_) return;
  std::vector<std::int64_t> keys;
  std::vector<CrackShape> shapes;
  std::vector<std::string> rows;
  for (CrackLog::Pending& p : log.pending()) {
    keys.insert(keys.end(), {p.step, static_cast<std::int64_t>(p.gi), static_cast<std::int64_t>(p.gj), p.element, p.tensile ? 1 : 0});
    shapes.push_back(p.shape);
    rows.push_back(std::move(p.row));
  }
  log.pending().clear();
  ByteWriter w;
  w(keys, shapes, rows);
  for (const std::string& bytes : comm_->gather(w.take())) {
    ByteReader r(bytes.data(), bytes.size(), "crack log");
    keys.clear();
    shapes.clear();
    rows.clear();
    r(keys, shapes, rows);
    for (std::size_t k = 0; k < rows.size(); ++k) {
      CrackLog::Pending p;
      p.step = keys[5 * k];
      p.gi = static_cast<Gid>(keys[5 * k + 1]);
      p.gj = static_cast<Gid>(keys[5 * k + 2]);
      p.element = static_cast<int>(keys[5 * k + 3]);
      p.tensile = keys[5 * k + 4] != 0;
      p.shape = shapes[k];
      p.row = std::move(rows[k]);
      log.pending().push_back(std::move(p));
    }
  }
  log.record();  // rank 0: every rank's; the others record nothing
  // Every rank's decisions may read the counts (a bonded disk fails only once it has cracked).
  const std::vector<double> counts = comm_->allgather({static_cast<double>(log.tensile()), static_cast<double>(log.shear())});
  log.set_counts(static_cast<std::size_t>(counts[0]), static_cast<std::size_t>(counts[1]));
}

}  // namespace grainlab
