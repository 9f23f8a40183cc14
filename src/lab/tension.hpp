#pragma once
// The direct-tension test of seed 000 (Table 12, Figures 17-18; docs/lab/tension.md): the grains
// whose centres lie within t_g of either end of the specimen's height are grip grains, moved
// apart at 0.5 eps_dot h_0 each (axial velocity and spin fixed, free to move across, so that the
// grips do not hold the specimen's ends from contracting); the axial stress and strain are
// measurement-based (the grains of the measurement region between the grips); a single stage
// ends when that stress falls to alpha of its peak. Tension positive throughout.
#include <nlohmann/json.hpp>

#include "io/scenario.hpp"
#include "lab/runner.hpp"

namespace grainlab {

nlohmann::json run_tension(const Scenario& sc, const RunOptions& opt, System* final_state);

}  // namespace grainlab
