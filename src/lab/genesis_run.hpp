#pragma once
// Runs a material-genesis scenario ([material], [vessel], [packing]): makes the specimen,
// writes its microstructural properties (summary.json, printed), the packing history, a snapshot
// and the specimen file that later runs load (docs/genesis/material_genesis.md).
#include <nlohmann/json.hpp>

#include "io/scenario.hpp"
#include "lab/runner.hpp"

namespace grainlab {

nlohmann::json run_material_genesis(const Scenario& sc, const RunOptions& opt, System* final_state);

}  // namespace grainlab
