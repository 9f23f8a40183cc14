#pragma once
// How the stores of a System go into an archive (core/archive.hpp): one archive() per type,
// shared by the checkpoints (System::save_state) and by what a decomposition sends between ranks
// (parallel/rank_decomposition.cpp: particles and interfaces, by the same rules as a checkpoint).
#include "core/archive.hpp"
#include "physics/system.hpp"

namespace grainlab {

template <class Ar>
void archive(Ar& ar, ParticleStore& p) {
  ar(p.rotational, p.x, p.v, p.w, p.f, p.t, p.radius, p.inv_mass, p.inv_inertia, p.fix, p.type, p.q, p.mass, p.inertia,
     p.gid, p.x0, p.body);
}

template <class Ar>
void archive(Ar& ar, Box& b) {
  ar(b.lo, b.hi, b.periodic[0], b.periodic[1], b.periodic[2], b.strain_rate, b.dim);
  if constexpr (Ar::kLoading)
    if (b.dim != 2 && b.dim != 3) ar.fail("a box of dimension other than 2 or 3");
}

// Field by field: as raw bytes, the 4 bytes of padding after sort_every would carry whatever the
// memory held, and two checkpoints of one state would differ.
template <class Ar>
void archive(Ar& ar, NeighborSettings& n) {
  ar(n.skin, n.sort_every);
}

template <class Ar>
void archive(Ar& ar, PressureControl& p) {
  ar(p.enabled, p.target, p.gain);
}

template <class Ar>
void archive(Ar& ar, LinkTopology& l) {
  ar(l.gi, l.gj, l.i, l.j, l.image, l.pstart, l.pbond);
}

template <class Ar>
void archive(Ar& ar, BondStore& b) {
  ar(b.i, b.j, b.image, b.cls, b.r0, b.req, b.flags);
}

template <class Ar>
void archive(Ar& ar, Wall& w) {
  ar(w.name, w.gid, w.type, w.point, w.normal, w.p1, w.p2, w.axis, w.radius, w.height, w.tangent, w.half_width,
     w.half_depth, w.velocity, w.radial_velocity, w.material, w.force, w.moment);
  if constexpr (Ar::kLoading)
    if (static_cast<unsigned>(w.type) > static_cast<unsigned>(WallType::Sphere)) ar.fail("a wall of unknown type");
}

template <class Ar>
void archive(Ar& ar, WallContacts& c) {
  ar(c.idx, c.history, c.f, c.t, c.c, c.fn, c.active);
}

template <class Ar>
void archive(Ar& ar, PairList& l) {
  ar(l.start, l.j, l.image, l.rstart, l.rpair);
}

template <class Ar, class P>
void archive(Ar& ar, ParamTable<P>& t) {
  ar(t.types, t.table);
}

template <class Ar>
void archive(Ar& ar, FlatJoint::Params& p) {
  ar(p.emod, p.krat, p.fric, p.tan_fa, p.nr, p.nal, p.dim, p.shape);
}

template <class Ar>
void archive(Ar& ar, FlatJoint::State& s) {
  ar(s.rbar, s.t1, s.ten, s.coh, s.type, s.flags, s.el);
}

template <class Ar, class Law>
void archive(Ar& ar, InterfaceSet<Law>& s) {
  ar(s.params, s.links, s.state, s.f, s.ti, s.tj, s.fn);
}

template <class Ar, class Law>
void archive(Ar& ar, PairInteraction<Law>& pi) {
  PairArrays<Law>& a = pi.state;
  ar(pi.params, a.history, a.f, a.ti, a.tj, a.fn, a.active);
}

}  // namespace grainlab
