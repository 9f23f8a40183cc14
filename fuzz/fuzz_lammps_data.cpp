// libFuzzer target: the LAMMPS data-file reader. Any input must either give the data or throw
// InputError. See docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "core/error.hpp"
#include "io/lammps_data.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    (void)grainlab::parse_lammps_data(in, "fuzz.data");
  } catch (const grainlab::InputError&) {
  }
  return 0;
}
