// Every input a fuzz target found a fault with (fuzz/regressions/<target>/) is read again here:
// the reader must refuse it with InputError (or ArchiveError for a checkpoint's system section)
// or read it, never crash or throw anything else (docs/fuzzing.md). Also the readers' fixes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "io/lammps_data.hpp"
#include "io/scenario.hpp"
#include "physics/system.hpp"

namespace fs = std::filesystem;
using namespace grainlab;

namespace {

std::vector<std::pair<std::string, std::string>> inputs(const std::string& target) {
  std::vector<std::pair<std::string, std::string>> out;
  const fs::path dir = fs::path(GRAINLAB_SOURCE_DIR) / "fuzz" / "regressions" / target;
  for (const auto& e : fs::directory_iterator(dir)) {
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    out.emplace_back(e.path().filename().string(), ss.str());
  }
  return out;
}

}  // namespace

TEST(FuzzRegressions, LammpsDataInputsAreReadOrRefusedWithInputError) {
  const auto all = inputs("lammps_data");
  EXPECT_GE(all.size(), 1u);
  for (const auto& [name, text] : all) {
    std::istringstream in(text);
    try {
      (void)parse_lammps_data(in, name);
    } catch (const InputError&) {
    }
  }
}

TEST(FuzzRegressions, ScenarioInputsAreReadOrRefusedWithInputError) {
  for (const auto& [name, text] : inputs("scenario")) {
    try {
      (void)parse_scenario(text, name);
    } catch (const InputError&) {
    }
  }
}

TEST(FuzzRegressions, CheckpointInputsAreReadOrRefused) {
  for (const auto& [name, bytes] : inputs("checkpoint")) {
    std::string system = bytes;
    try {
      system = decode_checkpoint(bytes, name).system;
    } catch (const InputError&) {
    }
    ByteReader r(system.data(), system.size(), name);
    System s;
    try {
      s.load_state(r);
    } catch (const ArchiveError&) {
    }
  }
}

TEST(LammpsData, ABpmSphereAtomLineHasEightFieldsAndImageFlagsMakeEleven) {
  const std::string head = "bpm\n\n2 atoms\n1 atom types\n0 bonds\n0 2 xlo xhi\n0 2 ylo yhi\n0 2 zlo zhi\n\nAtoms # bpm/sphere\n\n";
  std::istringstream in(head + "1 1 1 0.1 1.0 0.5 0.5 0.5\n2 1 1 0.1 1.0 0.5 0.5 0.5 1 0 -1\n");
  const LammpsData d = parse_lammps_data(in, "bpm.data");
  ASSERT_EQ(d.atoms.size(), 2u);
  EXPECT_EQ(d.atoms[0].diameter, 0.1);
  EXPECT_EQ(d.atoms[1].x, Vec3(2.5, 0.5, -1.5));  // unwrapped by the image flags, L = 2
  std::istringstream shortline(head + "1 1 1 0.1 1.0 0.5 0.5\n2 1 1 0.1 1.0 0.5 0.5 0.5\n");
  EXPECT_THROW(parse_lammps_data(shortline, "bpm.data"), InputError);
  std::istringstream nan(head + "1 1 1 0.1 1.0 nan 0.5 0.5\n2 1 1 0.1 1.0 0.5 0.5 0.5\n");
  EXPECT_THROW(parse_lammps_data(nan, "bpm.data"), InputError);
}
