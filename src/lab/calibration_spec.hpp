#pragma once
// A calibration file (docs/calibration.md): the material to calibrate, its free
// micro-parameters, the targets, the lab tests that measure them and how the search runs.
#include <map>
#include <string>
#include <vector>

namespace grainlab {

// What a free parameter does to the material, for the physics-led start of the search (E
// scales with the moduli, nu rises with the stiffness ratio, strengths scale with the bond
// strengths): from the key's name unless the file says.
enum class ParameterRole { Modulus, StiffnessRatio, TensileStrength, ShearStrength, Other };
const char* role_name(ParameterRole r);

struct CalibrationParameter {
  std::string key;        // a key of the material scenario (or of every test, without a material)
  double lo = 0, hi = 0;  // bounds
  bool log = true;        // searched in log(value) (the default for lo > 0), else linearly
  double start = 0;       // the search's first value
  // Keys set along with it, each keeping its ratio to the parameter that its base value has
  // (material.lnm_emod with material.cbm_emod, a strength's _sd with its _m).
  std::vector<std::string> with;
  std::vector<double> with_ratio;  // with[k] = with_ratio[k] x value
  ParameterRole role = ParameterRole::Other;
};

// A measured property a target can name (one table: the property's name, unit, the tests that
// measure it and what it is).
struct PropertyDef {
  const char* name;
  const char* unit;
  const char* measured_by;  // "unconfined compression", "confined compression tests", ...
  const char* meaning;
};
const std::vector<PropertyDef>& calibration_properties();
const PropertyDef* find_property(const std::string& name);

struct CalibrationTarget {
  std::string property;
  double value = 0;
  double tolerance = 0.1;  // relative: met when |mean - value| <= tolerance |value|
  double weight = 1.0;
};

enum class TestKind { Unconfined, Confined, UniaxialStrain, Diametral, Tension, SpringNetwork };

struct CalibrationTest {
  std::string name;       // its runs' folder names
  std::string scenario;   // path of the lab-test scenario
  TestKind kind = TestKind::Unconfined;
  std::vector<std::string> set;    // key=value overrides of the test (as --set)
  std::vector<double> pressures;   // a compression test: run at each confining pressure (Pa)
  bool stages = false;             // a compression test with load-unload stages (resilient modulus)
};

struct CalibrationSpec {
  std::string file;         // the calibration file
  std::string name;         // the output folder's default: runs/<name>
  std::string description;
  std::string material;     // path of the material-genesis scenario ("" : tests are self-contained)
  std::vector<std::string> material_set;  // key=value overrides of the material (resolution, ...)
  int realizations = 3;     // packing seeds averaged by each evaluation
  long long seed = 10000;   // the first realization's seed (pk_seed, or scenario.seed)
  int max_evaluations = 30;
  std::string algorithm = "auto";  // NLopt local derivative-free method
  int scaling_passes = 3;   // physics-led passes before the optimizer
  std::vector<CalibrationParameter> parameters;
  std::vector<CalibrationTarget> targets;
  std::vector<CalibrationTest> tests;
  std::string text;         // the file's text (copied into the output folder)
  std::uint64_t fingerprint = 0;  // of the file as run, [calibration].max_evaluations left out
};

// Reads and validates a calibration file and the scenarios it names: every problem is an
// InputError with the file, line, key and what is allowed.
CalibrationSpec load_calibration(const std::string& path);
CalibrationSpec parse_calibration(const std::string& text, const std::string& path);
// Whether a TOML file is a calibration file (has a [calibration] table).
bool is_calibration_file(const std::string& path);

}  // namespace grainlab
