#pragma once
// `grainlab analyze voids PATH`: the void analysis (analysis/voids.hpp) of a saved state, a
// specimen file (`*.specimen.json`) or a run folder holding one, with a resolution check, PDFs of
// void size, aspect ratio and orientation, and the per-void table (docs/analysis/voids.md).
#include <nlohmann/json.hpp>
#include <string>

#include "analysis/voids.hpp"

namespace grainlab {

struct VoidRunOptions {
  VoidOptions voids;
  Real cell_fraction = 0.1;  // when voids.cell is 0: the cell as this fraction of the smallest radius
  int bins = 20;             // histogram bins of the PDFs
  std::string out_dir;       // default: <folder of the state>/voids
};

// Runs the analysis, writes voids.json and voids.csv into the output folder and returns the
// summary. InputError for a missing or unreadable state or a bad option.
nlohmann::json run_void_analysis(const std::string& path, const VoidRunOptions& opt);

}  // namespace grainlab
