#pragma once
// The diametral-compression (Brazilian) test of seed 000 (Table 11, Figures 15-16;
// docs/lab/diametral.md): a disk (2D) or a disk-shaped cylinder (3D, axis z) between two platens
// of width w and depth d, an initial gap g_0, closing along y at 0.5 eps_dot g_0 each, in a single
// stage that ends when the axial force falls to alpha of its peak (or in given stages). The
// Brazilian tensile strength is sigma_t = 2 F_max / (pi D t) (2D: t = 1).
#include <nlohmann/json.hpp>

#include "io/scenario.hpp"
#include "lab/runner.hpp"

namespace grainlab {

nlohmann::json run_diametral(const Scenario& sc, const RunOptions& opt, System* final_state);

// sigma_t = 2 F / (pi D t).
inline Real brazilian_tensile_strength(Real force, Real diameter, Real thickness) {
  return 2.0 * force / (kPi * diameter * thickness);
}

}  // namespace grainlab
