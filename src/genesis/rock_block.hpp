#pragma once
// A bonded rock block made without a genesis run, for benchmarks and tests: a jittered cubic
// lattice of polydisperse spheres (d in [0.9, 1] x 2 mm), every pair within 0.1 d of touching
// bonded by the material's interface (granite's parameters for the parallel bond and the flat
// joint, examples/rock/granite_*; a contact bond and a soft bond of the same stiffness and
// strength scale), between two platens that close at a strain rate of 0.1/s (unconfined: the
// sides are free). The time step is 0.8 of the critical estimate.
#include "genesis/material_spec.hpp"
#include "physics/system.hpp"

namespace grainlab {

System make_rock_block(long particles, MaterialType type);

}  // namespace grainlab
