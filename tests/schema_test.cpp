// Table-driven validation: every key of the schema, given a value of the wrong type or out of its
// range, is rejected with a diagnostic naming that key (and the value). Plus unknown keys, missing
// required keys, and the reference documentation generated from the same table.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "core/error.hpp"
#include "helpers.hpp"
#include "io/scenario.hpp"
#include "io/schema.hpp"

using namespace grainlab;

namespace {

// A scenario that uses every section and every kind of array element.
const char* kBase = R"(
[scenario]
name = "base"
description = "every section"
dimension = 3
units = "SI"
seed = 10000
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.1, 0.1, 0.1]
periodic = [false, false, false]
strain_rate = [0.0, 0.0, 0.0]
[particles]
density = 2650.0
density_code = "grain"
[particles.cloud]
count = 10
diameter_lo = 1.0e-3
diameter_up = 2.0e-3
distribution = "uniform"
diameter_mult = 1.0
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.1, 0.1, 0.1]
velocity_sd = 0.0
attempts = 100
[particles.lattice]
kind = "cubic"
counts = [2, 2, 2]
spacing = 2.0e-3
radius = 1.0e-3
origin = [0.05, 0.05, 0.05]
jitter = 0.0
velocity_sd = 0.0
[[particles.list]]
position = [0.02, 0.02, 0.02]
radius = 1.0e-3
velocity = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 0.0]
fix_velocity = false
fix_spin = false
[contact]
model = "linear"
emod = 1.0e8
krat = 1.5
fric = 0.5
dn = 0.0
ds = 0.0
[[walls]]
name = "floor"
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
velocity = [0.0, 0.0, 0.0]
emod = 1.0e8
krat = 1.0
fric = 0.0
dn = 0.0
ds = 0.0
[[walls]]
type = "cylinder"
point = [0.05, 0.05, 0.0]
axis = [0.0, 0.0, 1.0]
radius = 0.05
height = 0.1
radial_velocity = 0.0
emod = 1.0e8
[integration]
dt = 0.0
safety = 0.1
local_damping = 0.0
gravity = [0.0, 0.0, -9.81]
[neighbor]
skin = 0.1
sort_every = 20
[run]
steps = 10
end_time = 0.0
ratio_limit = 0.0
check_every = 10
[output]
history_every = 10
snapshot_every = 0
snapshots = true
report = true
progress = "off"
[[measure]]
name = "box"
shape = "box"
lo = [0.01, 0.01, 0.01]
hi = [0.09, 0.09, 0.09]
[[measure]]
shape = "sphere"
center = [0.05, 0.05, 0.05]
radius = 0.02
)";

std::string display(const std::string& path) {
  std::string s = path;
  for (std::size_t p; (p = s.find("[]")) != std::string::npos;) s.replace(p, 2, "[1]");
  // The second [[walls]] and [[measure]] hold the cylinder and sphere keys.
  for (const char* k : {"walls[1].axis", "walls[1].radius", "walls[1].height", "walls[1].radial_velocity"})
    if (s == k) s.replace(0, 8, "walls[2]");
  for (const char* k : {"measure[1].center", "measure[1].radius"})
    if (s == k) s.replace(0, 10, "measure[2]");
  return s;
}

std::string number(double v, bool integer) { return integer ? fmt::format("{}", static_cast<long long>(v)) : fmt::format("{:.17g}", v); }

std::vector<std::string> bad_values(const KeyDef& d) {
  std::vector<std::string> bad;
  const bool integer = d.kind == KeyKind::Int || d.kind == KeyKind::IntVector;
  switch (d.kind) {
    case KeyKind::Int:
    case KeyKind::Float: bad.push_back("\"text\""); break;
    case KeyKind::Bool: bad.push_back("3"); break;
    case KeyKind::String: bad.push_back("3"); break;
    case KeyKind::Choice:
      bad.push_back("3");
      bad.push_back("\"no-such-choice\"");
      break;
    case KeyKind::Vector:
    case KeyKind::Vector3:
    case KeyKind::IntVector:
    case KeyKind::BoolVector:
      bad.push_back("\"text\"");
      bad.push_back(d.kind == KeyKind::BoolVector ? "[true]" : "[1]");
      bad.push_back("[\"a\", \"b\", \"c\"]");
      break;
    default: break;
  }
  if (d.kind == KeyKind::Int) bad.push_back("1.5");
  // A float beyond int64's range: converting it to an integer would be undefined (a fuzz finding).
  if (d.kind == KeyKind::Int) bad.push_back("-1e300");
  if (d.kind == KeyKind::IntVector) bad.push_back("[1e300, 2, 2]");
  const bool numeric = d.kind == KeyKind::Int || d.kind == KeyKind::Float || d.kind == KeyKind::Vector ||
                       d.kind == KeyKind::Vector3 || d.kind == KeyKind::IntVector;
  if (numeric && d.range.bounded()) {
    std::vector<double> outside;
    if (std::isfinite(d.range.lo)) outside.push_back(d.range.lo_open ? d.range.lo : d.range.lo - std::max(1.0, std::abs(d.range.lo)));
    if (std::isfinite(d.range.hi)) outside.push_back(d.range.hi_open ? d.range.hi : d.range.hi + std::max(1.0, std::abs(d.range.hi)));
    for (double v : outside) {
      const std::string t = number(v, integer);
      if (d.kind == KeyKind::Int || d.kind == KeyKind::Float) bad.push_back(t);
      else bad.push_back("[" + t + ", " + t + ", " + t + "]");
    }
  }
  if (d.kind == KeyKind::Float) bad.push_back("nan");
  return bad;
}

}  // namespace

TEST(Schema, BaseScenarioIsValid) {
  const auto diags = validate_scenario_text(kBase, "base.toml");
  for (const auto& d : diags) ADD_FAILURE() << d.format();
}

TEST(Schema, EveryKeyRejectsBadValuesNamingTheKey) {
  int checked = 0, keys = 0;
  for (const KeyDef& d : scenario_schema()) {
    if (d.kind == KeyKind::Table || d.kind == KeyKind::TableArray) continue;
    ++keys;
    const std::string key = display(d.path);
    for (const std::string& bad : bad_values(d)) {
      const auto diags = validate_scenario_text(kBase, "base.toml", {{key, bad}});
      bool named = false;
      for (const auto& g : diags) named |= g.key == key && !g.message.empty();
      EXPECT_TRUE(named) << "key " << key << " accepted bad value " << bad;
      if (!diags.empty()) {
        EXPECT_EQ(diags.front().file, "--set") << key;  // the override is where the value came from
        EXPECT_FALSE(diags.front().format().empty());
      }
      ++checked;
    }
  }
  std::printf("%d keys, %d bad values rejected\n", keys, checked);
  EXPECT_GT(keys, 70);
}

TEST(Schema, MessagesNameFileLineKeyValueAndWhatIsAllowed) {
  std::string text = kBase;
  text.replace(text.find("emod = 1.0e8\nkrat = 1.5"), 12, "emod = -5.0");
  const auto diags = validate_scenario_text(text, "rock.toml");
  ASSERT_EQ(diags.size(), 1u);
  const Diagnostic& d = diags[0];
  EXPECT_EQ(d.file, "rock.toml");
  EXPECT_GT(d.line, 40);
  EXPECT_EQ(d.key, "contact.emod");
  EXPECT_EQ(d.value, "-5.0");
  EXPECT_NE(d.message.find("(0, inf)"), std::string::npos) << d.message;
}

TEST(Schema, UnknownKeysGetSuggestions) {
  std::string text = kBase;
  text.replace(text.find("fric = 0.5"), 10, "frict = 0.5");
  text.replace(text.find("[integration]"), 13, "[integration]\nsafty = 0.2");
  const auto diags = validate_scenario_text(text, "typo.toml");
  ASSERT_EQ(diags.size(), 2u);
  EXPECT_EQ(diags[0].key, "contact.frict");
  EXPECT_NE(diags[0].message.find("did you mean 'fric'"), std::string::npos) << diags[0].message;
  EXPECT_EQ(diags[1].key, "integration.safty");
  EXPECT_NE(diags[1].message.find("did you mean 'safety'"), std::string::npos) << diags[1].message;
  const auto choice = validate_scenario_text(kBase, "t.toml", {{"walls[1].type", "\"plain\""}});
  ASSERT_FALSE(choice.empty());
  EXPECT_NE(choice[0].message.find("did you mean \"plane\""), std::string::npos) << choice[0].message;
}

TEST(Schema, MissingRequiredKeysAreReportedAllAtOnce) {
  std::string text = kBase;
  text.erase(text.find("emod = 1.0e8\nkrat"), 13);                       // contact.emod
  text.erase(text.find("radius = 0.05\n"), 14);                          // cylinder radius
  text.erase(text.find("steps = 10\n"), 11);                             // run.steps
  const auto diags = validate_scenario_text(text, "missing.toml");
  std::vector<std::string> keys;
  for (const auto& d : diags) keys.push_back(d.key);
  EXPECT_NE(std::find(keys.begin(), keys.end(), "contact.emod"), keys.end());
  EXPECT_NE(std::find(keys.begin(), keys.end(), "walls[2].radius"), keys.end());
  EXPECT_NE(std::find(keys.begin(), keys.end(), "run.steps"), keys.end());
}

TEST(Schema, CrossFieldRules) {
  auto first_key = [](const std::vector<Override>& ov) {
    const auto d = validate_scenario_text(kBase, "x.toml", ov);
    return d.empty() ? std::string() : d.front().key;
  };
  EXPECT_EQ(first_key({{"domain.hi", "[0.1, -0.1, 0.1]"}}), "domain.hi");
  EXPECT_EQ(first_key({{"particles.cloud.diameter_up", "0.5e-3"}}), "particles.cloud.diameter_up");
  EXPECT_EQ(first_key({{"walls[1].normal", "[0.0, 0.0, 0.0]"}}), "walls[1].normal");
  EXPECT_EQ(first_key({{"walls[1].type", "\"segment\""}}), "walls[1].type");  // 2D only
  EXPECT_EQ(first_key({{"particles.lattice.kind", "\"square\""}}), "particles.lattice.kind");
  EXPECT_EQ(first_key({{"measure[1].hi", "[0.0, 0.0, 0.0]"}}), "measure[1].hi");
}

TEST(Schema, OverridesChangeValues) {
  const Scenario s = parse_scenario(kBase, "base.toml", {{"contact.emod", "2e9"}, {"walls[2].radius", "0.04"}, {"scenario.name", "renamed"}});
  EXPECT_EQ(s.contact.emod, 2e9);
  EXPECT_EQ(s.walls[1].radius, 0.04);
  EXPECT_EQ(s.name, "renamed");
  EXPECT_THROW(parse_scenario(kBase, "base.toml", {{"walls[3].radius", "0.04"}}), InputError);
}

TEST(Schema, ReferenceDocumentMatchesTheSchema) {
  std::ifstream in(test::source_dir() + "/docs/scenario-reference.md");
  ASSERT_TRUE(in) << "docs/scenario-reference.md is missing; generate it with build/grainlab docs scenario-reference";
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_TRUE(ss.str() == scenario_reference_markdown())
      << "docs/scenario-reference.md is out of date: build/grainlab docs scenario-reference > docs/scenario-reference.md";
  for (const KeyDef& d : scenario_schema()) {
    const bool table = d.kind == KeyKind::Table || d.kind == KeyKind::TableArray;
    const std::string shown = table ? (d.kind == KeyKind::Table ? "`[" + d.path + "]`" : "`[[" + d.path + "]]`") : "`" + d.leaf() + "`";
    EXPECT_NE(ss.str().find(shown), std::string::npos) << d.path;
  }
}
