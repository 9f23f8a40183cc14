#pragma once
// `grainlab calibrate`: the micro-parameters of a material found for its measured properties
// (docs/calibration.md).
//
// An evaluation makes the material at the parameters (one genesis per realization, that is per
// packing seed), runs every lab test of the calibration on each realization's specimen, and
// averages each target's property over the realizations (mean and SD). The search starts where
// physics says (E scales with the moduli, strengths with the bond strengths, nu follows the
// stiffness ratio: a few rescaling passes, as PFC's calibration notes proceed), then hands the
// best point to a derivative-free optimizer of NLopt (BOBYQA, COBYLA, Nelder-Mead or Sbplx) in
// normalized, log-scaled coordinates. Every evaluation is recorded atomically as it lands; a
// resumed calibration replays the deterministic search from those records and goes on where it
// stopped. The same file and seeds give the same answer.
#include <nlohmann/json.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "lab/calibration_spec.hpp"

namespace grainlab {

// What one evaluation measured: each property, one value per realization.
struct Measured {
  bool ok = true;
  std::string failure;  // why not ok (a run failed or was refused)
  std::map<std::string, std::vector<double>> values;
  double wall_s = 0.0;
};

// Evaluates the material at `params` (in the order of the spec's parameters) as evaluation
// number `index` (1-based).
using Evaluator = std::function<Measured(const std::vector<double>& params, int index)>;

struct EvaluationRecord {
  int index = 0;
  std::string stage;           // "start", "scaling", "search"
  std::vector<double> params;
  Measured measured;
  std::vector<double> mean, sd;  // per target (NaN when not measured)
  double objective = 0.0;        // sum of weight (relative error / tolerance)^2
  bool met = false;              // every target's mean within its tolerance
};

struct CalibrationOutcome {
  std::vector<EvaluationRecord> evaluations;
  std::size_t best = 0;         // index into evaluations: the lowest objective
  bool met = false;
  std::string stop_reason;
  std::string algorithm;        // the NLopt method of the search stage ("" if it did not run)
};

// The objective and the met flag of measured means (relative errors over tolerances).
double calibration_objective(const CalibrationSpec& spec, const std::vector<double>& mean, bool* met = nullptr);
// Per-target means and sample SDs of a measurement (NaN where a target's property is missing).
void target_statistics(const CalibrationSpec& spec, const Measured& m, std::vector<double>& mean, std::vector<double>& sd);

// One lab-test run of an evaluation and its summary.json.
struct TestRunSummary {
  std::size_t test = 0;         // index into spec.tests
  std::size_t realization = 0;  // 0-based
  double pressure = 0.0;        // a confined test's confining pressure
  nlohmann::json summary;
};
// Each realization's properties from its runs' summaries (docs/calibration.md, "Properties"):
// one value per realization, NaN where its runs did not give it. A confined test at several
// pressures gives its resilient modulus from its first pressure, every run its envelope point.
void gather_properties(const CalibrationSpec& spec, std::size_t realizations, const std::vector<TestRunSummary>& runs,
                       Measured& m);

// The search: physics-led rescaling passes, then NLopt, until every target is met, the
// evaluations are spent, or the optimizer converges. `on_record` is called after each new
// evaluation (the outputs of a calibration are written there).
CalibrationOutcome search_calibration(const CalibrationSpec& spec, const Evaluator& evaluate,
                                      const std::function<void(const EvaluationRecord&)>& on_record = {});

// Sensitivities d ln(property) / d ln(parameter) (linear-scaled parameters: per unit of the
// parameter times its best value), by least squares over the successful evaluations; NaN where
// the evaluations do not determine them (too few, or a parameter that never moved).
std::vector<std::vector<double>> calibration_sensitivities(const CalibrationSpec& spec, const CalibrationOutcome& out);

struct CalibrationOptions {
  std::string out_dir;      // default runs/<name>
  bool resume = false;      // continue the calibration in out_dir
  int jobs = 1;             // runs at once, each its own grainlab process
  int threads = 0;          // OpenMP threads per run (0: cores / jobs)
  std::string executable;   // this grainlab, for the runs
  // Under MPI: this process's rank of `ranks` runs the runs k with k mod ranks = rank of each
  // evaluation, `barrier` waits for every rank, and every rank reads every result (the search is
  // the same on each); rank 0 writes the calibration's outputs.
  int rank = 0, ranks = 1;
  std::function<void()> barrier;
};

// Runs the calibration of a file: its outputs in out_dir (calibration.csv, calibrated_material.toml,
// calibration_summary.json, calibration_report.html, evaluations/). Returns the summary.
nlohmann::json run_calibration(const std::string& path, const CalibrationOptions& opt);

// The scenario text of the material (or, without one, of the first test) at `params`.
std::string calibrated_scenario_text(const CalibrationSpec& spec, const std::vector<double>& params, long long seed,
                                     const std::string& header);

}  // namespace grainlab
