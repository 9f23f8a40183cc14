#pragma once
// The spring-network laboratory of seed 001 (docs/lab/triaxial.md): make the specimen
// (genesis/spring_network.hpp), then load its periodic box in triaxial compression or extension at
// constant mean pressure (Eq. 4-5), hydrostatically, or by the small-strain protocol that gives
// the elastic moduli; analyse stress invariants, yield and peak, broken and plastic bond
// fractions, and cracks.
#include <nlohmann/json.hpp>

#include "genesis/spring_network.hpp"
#include "io/scenario.hpp"
#include "lab/runner.hpp"

namespace grainlab {

// InputError (naming spring_network.particles, with the estimate) when the machine's memory
// cannot hold the genesis: its peak is 2.0 kB per particle (measured at 10^6 particles,
// docs/performance.md). Checked before anything is allocated.
void check_spring_network_memory(const Scenario& sc);

// The specimen of a [spring_network] scenario with its time step set (InputError if the given
// dt exceeds the critical estimate).
Prepared prepare_spring_network(const Scenario& sc, SpringNetworkInfo* info);

nlohmann::json run_spring_network(const Scenario& sc, const RunOptions& opt, System* final_state);

// Strain rates of the three axes for a shear strain rate eps_dot (the square root of the second
// invariant of the deviatoric strain rate): TXC z = -2 eps/sqrt(3), x = y = eps/sqrt(3); TXE the
// negatives.
Vec3 triaxial_rates(const std::string& mode, Real eps_dot);

}  // namespace grainlab
