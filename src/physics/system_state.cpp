// The complete state of a System, for checkpoints (docs/checkpoints.md).
//
// Everything a step reads is stored, derived arrays included (the Verlet list with its pair
// order, the bond index, the positions of the last neighbour build, the virial of the last force
// evaluation): a restored system takes the same next step as the one saved, bit for bit, because
// nothing is rebuilt at a different moment or summed in a different order. Only scratch is left
// out (the cell grid, per-block partial sums), which every step rebuilds before reading.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/archive.hpp"
#include "physics/state_archive.hpp"
#include "physics/system.hpp"

namespace grainlab {

namespace {

// A std::variant as its alternative's index and that alternative's fields.
template <class Ar, class... T>
void archive_variant(Ar& ar, std::variant<T...>& v, const char* what) {
  std::uint32_t index = static_cast<std::uint32_t>(v.index());
  ar(index);
  if constexpr (Ar::kLoading) {
    if (index >= sizeof...(T)) ar.fail(fmt::format("{} of kind {}, which this grainlab does not know", what, index));
    [&]<std::size_t... K>(std::index_sequence<K...>) {
      ((index == K ? (void)v.template emplace<K>() : (void)0), ...);
    }(std::index_sequence_for<T...>{});
  }
  std::visit([&](auto& alt) { ar(alt); }, v);
}

}  // namespace

template <class Ar>
void System::archive_fields(Ar& ar) {
  ar(dim, particles, box, walls);
  archive_variant(ar, pair_model, "a pair law");
  ar(bonds);
  archive_variant(ar, interfaces, "an interface law");
  ar(bond_params, plastic_stretch, rotation, track_stress, pressure_control, integration, neighbor, step, time,
     saved_contacts);
  ar(list_, bond_own_start_, cross_start_, cross_rstart_, cross_rslot_, cross_f_, wall_contacts_, index_of_gid_, x_build_,
     box_length_build_, wall_point_build_, wall_radius_build_, f_damp_, t_damp_, virial_, breaks_, interface_breaks_, dt_increment_,
     max_disp2_, builds_, break_records_, recorded_base_, started_, build_follows_box_, build_reach_);
  if constexpr (Ar::kLoading) {
    // What the next step reads from the stores must fit them: a consistent file always does, so a
    // mismatch means a damaged one that passed its checksum by chance, or a bug.
    const std::size_t n = particles.size();
    auto need = [&](bool ok, const char* what) {
      if (!ok) ar.fail(fmt::format("inconsistent state: {}", what));
    };
    const std::size_t nr = particles.rotational ? n : 0;  // point particles hold no rotational arrays
    for (const auto* a : {&particles.v, &particles.f, &particles.x0}) need(a->size() == n, "particle arrays of different lengths");
    for (const auto* a : {&particles.w, &particles.t}) need(a->size() == nr, "rotational arrays of another length");
    need(particles.inv_inertia.size() == nr && particles.inertia.size() == nr && particles.q.size() == nr,
         "rotational arrays of another length");
    need(particles.radius.size() == n && particles.gid.size() == n && particles.inv_mass.size() == n &&
             particles.mass.size() == n && particles.type.size() == n && particles.fix.size() == n &&
             particles.body.size() == n,
         "particle arrays of different lengths");
    need((f_damp_.empty() && t_damp_.empty()) || (f_damp_.size() == n && t_damp_.size() == nr),
         "damping arrays of another length");
    need(list_.start.empty() || list_.start.size() == n + 1, "a neighbour list of another particle count");
    // The build positions follow the box only without walls (needs_rebuild's wall test counts
    // the remap as displacement).
    need(!build_follows_box_ || (walls.empty() && x_build_.size() == n), "build positions following the box beside walls");
    need(std::isfinite(build_reach_) && build_reach_ >= 0.0, "a contact reach that is not a finite length");
    need(bonds.r0.size() == bonds.size() && bonds.flags.size() == bonds.size() &&
             (bonds.req.empty() || bonds.req.size() == bonds.size()) && bonds.i.size() == bonds.size() &&
             bonds.j.size() == bonds.size() && bonds.image.size() == bonds.size() &&
             bonds.cls.size() == bonds.size(),
         "bond arrays of different lengths");
    for (std::size_t b = 0; b < bonds.size(); ++b)
      need(bonds.i[b] < n && bonds.j[b] < n, "a bond naming a particle that does not exist");
    for (std::uint32_t j : list_.j) need(j < n, "a pair naming a particle that does not exist");
    need(bond_own_start_.empty() || (bond_own_start_.size() == n + 1 && bond_own_start_.back() == bonds.size()),
         "a bond index of another size");
    need(cross_rstart_.empty() || (cross_rstart_.size() == n + 1 && cross_rstart_.back() == cross_rslot_.size()),
         "a slot index of another size");
    for (std::uint32_t k : cross_rslot_) need(k < cross_f_.size(), "a slot that does not exist");
    for (std::uint32_t k : cross_start_) need(k <= cross_f_.size(), "a slot that does not exist");
    for (const BreakEvent& e : breaks_) need(e.bond < bonds.size(), "a break of a bond that does not exist");
    // Global ids: the index from id to particle is the inverse of the particles' ids (so the ids
    // are unique), and every interface names two different particles by id and by index.
    const bool indexed = !index_of_gid_.empty();  // empty until the first neighbour build
    if (indexed) {
      need(index_of_gid_.size() <= (std::size_t{1} << 32), "a global-id index beyond the id range");
      for (std::size_t i = 0; i < n; ++i)
        need(particles.gid[i] < index_of_gid_.size() && index_of_gid_[particles.gid[i]] == i,
             "particle ids that the id index does not map back to them (duplicated or changed ids)");
      for (std::uint32_t k : index_of_gid_) need(k == 0xffffffffu || k < n, "an id index naming a particle that does not exist");
    }
    visit_interfaces(interfaces, [&](const auto& set) {
      const auto& L = set.links;
      const std::size_t m = set.state.size();
      need(L.i.size() == m && L.j.size() == m && L.image.size() == m && L.gi.size() == m && L.gj.size() == m &&
               set.f.size() == m && set.ti.size() == m && set.tj.size() == m && set.fn.size() == m,
           "interface arrays of different lengths");
      for (std::size_t k = 0; k < m; ++k) {
        need(L.gi[k] < L.gj[k], "an interface whose ids are not ordered (or join a grain to itself)");
        if (indexed)
          need(L.gj[k] < index_of_gid_.size() && index_of_gid_[L.gi[k]] != 0xffffffffu && index_of_gid_[L.gj[k]] != 0xffffffffu,
               "an interface naming a grain that does not exist");
        need(L.i[k] < n && L.j[k] < n, "an interface naming a particle index that does not exist");
      }
      need(L.pstart.empty() || (L.pstart.size() == n + 1 && L.pstart.back() == L.pbond.size()), "an interface incidence of another size");
      for (std::uint32_t e : L.pbond) need((e >> 1) < m, "an interface incidence naming an interface that does not exist");
      if constexpr (std::is_same_v<typename std::decay_t<decltype(set)>::LawType, FlatJoint>)
        for (const auto& st : set.state) need(st.el.size() == FlatJoint::elements(set.params), "a flat joint of another element count");
    });
    for (const InterfaceBreak& e : interface_breaks_) need(e.entry < interface_count(), "a break of an interface that does not exist");
    need(wall_contacts_.empty() || wall_contacts_.size() == walls.size(), "wall-contact lists of another wall count");
    for (const WallContacts& wc : wall_contacts_) {
      const std::size_t m = wc.idx.size();
      need(wc.history.size() == m && wc.f.size() == m && wc.t.size() == m && wc.c.size() == m && wc.fn.size() == m &&
               wc.active.size() == m,
           "wall-contact arrays of different lengths");
      for (std::uint32_t i : wc.idx) need(i < n, "a wall contact naming a particle that does not exist");
    }
    std::visit(
        [&](const auto& pi) {
          const auto& st = pi.state;
          const std::size_t np = list_.j.size();
          need(st.f.size() == np && st.fn.size() == np && st.active.size() == np && st.history.size() == np,
               "pair arrays of another pair count");
          need(pi.params.types >= 1 && pi.params.table.size() == static_cast<std::size_t>(pi.params.types) * pi.params.types,
               "a parameter table of another size");
          for (std::uint8_t t : particles.type) need(t < pi.params.types, "a particle type beyond the pair law's table");
        },
        pair_model);
    has_ghosts_ = std::any_of(particles.fix.begin(), particles.fix.end(), [](std::uint8_t f) { return (f & kGhostParticle) != 0; });
    // An index laid out for other kernel blocks is made again at the next force evaluation (the
    // slots hold only the last evaluation's forces, which it writes again).
    if (!bond_index_fits()) {
      bond_own_start_.clear();
      cross_start_.clear();
      cross_rstart_.clear();
      cross_rslot_.clear();
      cross_f_.clear();
    }
  }
}

void System::save_state(ByteWriter& w) const {
  // Counted first, so the bytes are reserved once (a state of 10^6 particles is over 1 GB).
  ByteWriter counter{ByteWriter::CountOnly{}};
  const_cast<System*>(this)->archive_fields(counter);
  w.reserve(w.size() + counter.size());
  const_cast<System*>(this)->archive_fields(w);
}

void System::load_state(ByteReader& r) {
  System loaded;
  loaded.archive_fields(r);
  *this = std::move(loaded);
}

}  // namespace grainlab
