#pragma once
// The soft-grain compaction of seed 002 ([soft_grains] and [compaction]): a periodic SVE of
// deformable grains (genesis/soft_assembly.hpp, physics/grain_assembly.hpp) compacted in
// uniaxial strain by increments of the cell height, each relaxed to static equilibrium, with the
// void population analysed at every state. Writes history.csv (one row per analysed state),
// void_pdfs.csv, snapshots/grains_<k>.vtu and summary.json (the void peak, psi_th, the Eq. 13 and
// Eq. 14 fits, the Eq. 3 check, the Eq. 4 fit, the grid convergence). docs/lab/compaction.md.
#include <nlohmann/json.hpp>

#include "io/scenario.hpp"
#include "io/vtu_read.hpp"
#include "lab/runner.hpp"
#include "physics/grain_assembly.hpp"

namespace grainlab {

// The SVE of the scenario as deformable grains, and what was measured making it (summary keys
// of docs/lab/compaction.md: "sve").
GrainAssembly make_soft_assembly(const SoftGrainsSpec& spec, std::uint64_t seed, nlohmann::json* info);

nlohmann::json run_soft_grain_compaction(const Scenario& sc, const RunOptions& opt);

// `grainlab analyze compaction DIR [--set compaction.KEY=VALUE]`: the void analysis and the fits
// of a finished run repeated from its saved states (snapshots/grains_<k>.vtu and the mechanical
// columns of history.csv) with other analysis settings (void_resolution, connectivity,
// screen_a_min, birth_death_a_min, permeability_classes, pdf_bins, fit_sigma_min; any other key
// is refused): rewrites history.csv, void_pdfs.csv, summary.json (with `reanalysed`: the keys
// changed) and report.html. The simulation is not repeated.
nlohmann::json reanalyse_compaction(const std::string& dir, const std::vector<Override>& overrides);

// The boundary loops of a soft-grain snapshot (triangles, counter-clockwise, with the cell
// array `grain`): per grain the edges used by one triangle only, chained head to tail.
// InputError naming the file when it is not such a snapshot.
std::vector<std::vector<Vec3>> grain_polygons(const VtuGrid& grid, const std::string& file);
// Shifts each polygon by whole cells so that its first point lies in [0, Lx) x [0, Ly).
void wrap_polygons(std::vector<std::vector<Vec3>>& polys, Real Lx, Real Ly);

// The kinematic identity Eq. (3), N~ = A~ - a~, from the states' (psi, N_v, A_v, a_v): the rates
// d()/dpsi / () by differences between successive states at their midpoints. Per interval the
// residual N~ - (A~ - a~); max_relative = the largest |residual| over the largest of the three
// rates' magnitudes there. With a_v = A_v / N_v the differences satisfy
// N~ - (A~ - a~) = N~ A~ a~ dpsi^2 / 4 exactly (tanh's addition theorem on the logarithms): the
// residual is this second-order discretisation term, which vanishes as the steps shrink.
struct Eq3Check {
  std::vector<Real> psi, dpsi, rate_N, rate_A, rate_a, residual;
  Real max_relative = 0.0;
  int a_v_increasing = 0;  // intervals where a_v grows (there Eq. 3's |.| form differs from the signed one)
};
Eq3Check check_eq3(const std::vector<Real>& psi, const std::vector<Real>& n_v, const std::vector<Real>& a_total,
                   const std::vector<Real>& a_mean);

// The birth-death model Eq. (4) with K = A_v / a_min: N~ = r (1 - N_v / K) - m, r and m constant
// before and after the void peak, each pair by linear least squares over the intervals there.
struct Eq4Fit {
  Real r_pre = 0, m_pre = 0, r_post = 0, m_post = 0, r2_pre = 0, r2_post = 0;
  bool pre = false, post = false;
};
Eq4Fit fit_eq4(const Eq3Check& rates, const std::vector<Real>& psi, const std::vector<Real>& n_v, const std::vector<Real>& a_total,
               Real a_min, Real psi_th);

// A sweep's soft-grain compaction cases grouped by every parameter but the realisation
// (soft_grains.realisation, scenario.seed): per group the mean and standard deviation over the
// realisations of psi_th, the peak ratio and the Eq. (13) and (14) parameters (Tables 3, B1,
// B2), and psi, |sigma_bar| and N_v / N_v^0 averaged at common Delta_bar by PCHIP (Appendix A),
// written to compaction_group<k>.csv in the sweep folder. `cases`: the sweep summary's.
nlohmann::json aggregate_compaction_cases(const nlohmann::json& cases, const std::string& sweep_dir);

}  // namespace grainlab
