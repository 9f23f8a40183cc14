#pragma once
// A bonded rock block made without a genesis run, for benchmarks and tests: a jittered cubic
// lattice of polydisperse spheres (d in [0.9, 1] x 2 mm), every pair within 0.1 d of touching
// bonded by the material's interface (granite's parameters for the parallel bond and the flat
// joint, examples/rock/granite_*; a contact bond and a soft bond of the same stiffness and
// strength scale), between two platens that close at a strain rate of 0.1/s (unconfined: the
// sides are free). The time step is 0.8 of the critical estimate. With reverse_ids the grains'
// global ids run backwards (the same block with every link's i and j ends exchanged). A loose
// block has its grains 1.1 d apart (no grain touches another: nothing moves until the platens
// push) and bonds across gaps up to 0.3 d.
#include "genesis/material_spec.hpp"
#include "physics/system.hpp"

namespace grainlab {

System make_rock_block(long particles, MaterialType type, bool reverse_ids = false, bool loose = false);

}  // namespace grainlab
