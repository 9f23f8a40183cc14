#pragma once
// The compression test of seed 000 (Table 10; docs/lab/compression.md): a specimen made by
// material genesis, between two platens, confined (radial walls servo-controlled to P_c),
// unconfined (no radial walls) or in uniaxial strain (radial walls fixed); a seating phase, then
// a loading phase at the axial strain rate eps_dot (each platen at 0.5 eps_dot h_0), in a single
// stage that ends when the deviator stress falls to alpha of its peak, or in given stages of
// axial strain (load-unload cycles: the resilient modulus).
#include <nlohmann/json.hpp>

#include "io/scenario.hpp"
#include "lab/runner.hpp"

namespace grainlab {

nlohmann::json run_compression(const Scenario& sc, const RunOptions& opt, System* final_state);

// Least-squares displacement gradient of the grains `members` (indices) between their reference
// positions x_ref and the current positions: u = x - x_ref = G (x_ref - mean) + c. Returns G
// (rows and columns beyond dim are zero).
Mat3 fit_displacement_gradient(const std::vector<Vec3>& x_ref, const std::vector<Vec3>& x_now, int dim);

}  // namespace grainlab
