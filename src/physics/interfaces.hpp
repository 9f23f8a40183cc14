#pragma once
// The store of bonded interfaces of a bonded rock material: one law for the whole material
// (contact bond, parallel bond or soft bond), its parameters, and per interface its link, state
// and the force and moments of the current step. See physics/interface_law.hpp.
#include <cstdint>
#include <type_traits>
#include <variant>
#include <vector>

#include "core/types.hpp"
#include "model/links.hpp"
#include "physics/contact_bond.hpp"
#include "physics/flat_joint.hpp"
#include "physics/parallel_bond.hpp"
#include "physics/soft_bond.hpp"

namespace grainlab {

// Internal flags of the store (the laws never touch them): the break / the removal was reported.
inline constexpr std::uint8_t kInterfaceBreakRecorded = 1u << 6;
inline constexpr std::uint8_t kInterfaceDeadRecorded = 1u << 7;

template <class Law>
struct InterfaceSet {
  using LawType = Law;
  typename Law::Params params;
  LinkTopology links;
  std::vector<typename Law::State> state;
  std::vector<Vec3> f;   // force on i (N); j receives -f
  std::vector<Vec3> ti;  // moment on i (N m), the force's moment about i's centre included
  std::vector<Vec3> tj;  // moment on j (N m)
  std::vector<Real> fn;  // normal force, compression positive (N)

  std::size_t size() const { return state.size(); }
  // Adds an interface between particles a and b (local indices ia, ib). The state's vectors must
  // be zero (they are oriented i -> j, and the ends may be swapped to order the gids).
  std::size_t add(Gid a, Gid b, std::uint32_t ia, std::uint32_t ib, const typename Law::State& s) {
    const std::size_t k = links.add_link(a, b, ia, ib);
    state.push_back(s);
    f.push_back(Vec3::Zero());
    ti.push_back(Vec3::Zero());
    tj.push_back(Vec3::Zero());
    fn.push_back(0.0);
    return k;
  }
};

using InterfaceModel = std::variant<std::monostate, InterfaceSet<ContactBond>, InterfaceSet<ParallelBond>, InterfaceSet<SoftBond>,
                                    InterfaceSet<FlatJoint>>;

// Calls f(set) with the system's interface set, if it has one (nothing for std::monostate).
template <class Model, class F>
void visit_interfaces(Model& model, F&& f) {
  std::visit(
      [&](auto& set) {
        if constexpr (!std::is_same_v<std::decay_t<decltype(set)>, std::monostate>) f(set);
      },
      model);
}

// A bond of an interface that broke, in the order of breaking (entry order within a step).
struct InterfaceBreak {
  std::uint32_t entry;  // index in the interface store
  std::int64_t step;
  Real time;            // (s)
  std::uint8_t mode;    // kInterfaceBrokeTension or kInterfaceBrokeShear
  std::int16_t element = -1;  // flat joint: the element that broke
};

}  // namespace grainlab
