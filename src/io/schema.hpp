#pragma once
// The scenario schema: one table that validates scenario files, supplies their defaults and
// generates docs/scenario-reference.md. Nothing else in grainlab knows a key's range or default.
//
// Paths are dotted; an array of tables is written with "[]" (e.g. "walls[].type"), and a
// message about its k-th element says "walls[k]" (1-based, in file order).
#include <limits>
#include <string>
#include <vector>

namespace grainlab {

enum class KeyKind {
  Int,         // integer
  Float,       // number (an integer is accepted)
  Bool,
  String,
  Choice,      // one of `choices`
  Vector,      // `dimension` numbers (2 in 2D, 3 in 3D)
  Vector3,     // three numbers whatever the dimension
  IntVector,   // `dimension` integers
  BoolVector,  // `dimension` booleans
  FloatList,   // one or more numbers (a list whose length the key's meaning fixes)
  IntList,     // one or more integers
  Table,
  TableArray,
};

struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;
  bool contains(double v) const;
  bool bounded() const;
  std::string text() const;  // "[0, 0.7]", "(0, inf)"
};

struct KeyDef {
  std::string path;
  KeyKind kind = KeyKind::Float;
  std::string default_toml;  // TOML literal of the default; "" when none
  bool required = false;     // must be given (when its table is present)
  Range range;               // numbers and vector components
  std::vector<std::string> choices;
  std::string units;
  std::string symbol;   // the seed's symbol and name, where the seed defines the parameter
  std::string meaning;

  std::string parent() const;  // "walls[]" for "walls[].type", "" for "run"
  std::string leaf() const;    // "type"
  std::string kind_text() const;
  std::string allowed_text() const;  // range or choices, as a user reads it
};

const std::vector<KeyDef>& scenario_schema();
const KeyDef* find_key(const std::string& path);
// The required keys of a table ("" for the top level, "walls[]" for each wall), in schema order.
const std::vector<const KeyDef*>& required_keys(const std::string& parent);

// Markdown reference of every key, generated from the schema (docs/scenario-reference.md).
std::string scenario_reference_markdown();

// Edit distance, for "did you mean" suggestions.
std::size_t edit_distance(const std::string& a, const std::string& b);

}  // namespace grainlab
