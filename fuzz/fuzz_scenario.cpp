// libFuzzer target: the scenario reader (TOML parse, overrides, schema validation, conversion).
// Any input must either give a Scenario or throw InputError; anything else (a crash, another
// exception, a sanitizer report, a hang) is a bug. See docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.hpp"
#include "io/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)grainlab::parse_scenario(text, "fuzz.toml");
  } catch (const grainlab::InputError&) {
  }
  return 0;
}
