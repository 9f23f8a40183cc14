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

EquilibriumSums LabStepper::equilibrium_sums() {
  if (!dec_) return sys_.equilibrium_sums();
  const EquilibriumSums q = dec_->part().equilibrium_sums();  // this rank's share
  const std::vector<double> t = sum({q.unbalanced, q.free, q.contact, q.contacts});
  return EquilibriumSums{t[0], t[1], t[2], t[3]};
}

Real LabStepper::equilibrium_ratio() { return equilibrium_sums().ratio(); }

Real LabStepper::mean_contact_force() { return equilibrium_sums().mean_contact(); }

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

RegionMeasure LabStepper::measure(const Region& r) {
  const System& s = now();
  RegionMeasure m = measure_region(r, s, s.contacts_per_particle());
  if (!dec_) return m;
  const std::vector<double> t = sum({m.solid_volume, static_cast<double>(m.grains), static_cast<double>(m.links)});
  m.solid_volume = t[0];
  m.grains = static_cast<std::size_t>(t[1]);
  m.links = static_cast<std::size_t>(t[2]);
  m.coordination_number = m.grains ? t[2] / t[1] : 0.0;
  m.porosity = 1.0 - m.solid_volume / r.volume();
  return m;
}

Energies LabStepper::energies() {
  const Energies e = now().energies();
  if (!dec_) return e;
  const std::vector<double> t = sum({e.kinetic, e.rotational, e.strain, e.gravitational});
  return Energies{t[0], t[1], t[2], t[3]};
}

ContactStats LabStepper::contact_stats() {
  ContactStats c = now().contact_stats();
  if (!dec_) return c;
  const std::vector<double> t = sum({static_cast<double>(c.particle_contacts), static_cast<double>(c.wall_contacts),
                                     static_cast<double>(c.sliding), c.overlap_ratio_sum, c.normal_force_sum});
  c.particle_contacts = static_cast<std::size_t>(t[0]);
  c.wall_contacts = static_cast<std::size_t>(t[1]);
  c.sliding = static_cast<std::size_t>(t[2]);
  c.overlap_ratio_sum = t[3];
  c.normal_force_sum = t[4];
  for (double v : comm_->allgather({c.max_overlap_ratio})) c.max_overlap_ratio = std::max(c.max_overlap_ratio, v);
  c.mean_overlap_ratio = c.particle_contacts ? c.overlap_ratio_sum / static_cast<Real>(c.particle_contacts) : 0.0;
  const std::size_t all = c.particle_contacts + c.wall_contacts;
  c.mean_normal_force = all ? c.normal_force_sum / static_cast<Real>(all) : 0.0;
  return c;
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

void LabStepper::snapshot(RunOutputs& out, bool on) {
  if (!on) return;
  const System& w = whole();
  if (writer()) out.snapshot(w);
  release_whole();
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
