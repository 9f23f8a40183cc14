// libFuzzer target: the specimen-file reader (JSON parse, check_specimen_json, the system built),
// then the first steps of what it read: the neighbour build that resolves every interface's ends
// by global id, the time step and three steps. Any input must either be refused with InputError
// or give a system that steps (RunError is a run's own failure: a specimen that blows apart).
// See docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.hpp"
#include "io/specimen.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    grainlab::System sys = grainlab::specimen_from_json(grainlab::parse_specimen_text(text, "fuzz.specimen.json"), "fuzz.specimen.json");
    sys.neighbor.skin = 0.4 * sys.particles.radius[0];
    sys.build_neighbors();
    sys.integration.dt = sys.safe_time_step(0.2);
    sys.start();
    for (int k = 0; k < 3; ++k) sys.advance();
  } catch (const grainlab::InputError&) {
  } catch (const grainlab::RunError&) {
  }
  return 0;
}
