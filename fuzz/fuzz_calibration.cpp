// libFuzzer target: the calibration-file reader (the TOML limits and parse, the file's keys, and
// the material and lab-test scenarios it names, read and validated as `run` reads them). Any
// input must either give a calibration or throw InputError. See docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.hpp"
#include "lab/calibration_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)grainlab::parse_calibration(text, "fuzz.calibration.toml");
  } catch (const grainlab::InputError&) {
  }
  return 0;
}
