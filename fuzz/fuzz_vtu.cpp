// libFuzzer target: the VTU and PVD readers the report draws its pictures with. Any input must
// either give a grid (or series) whose cells refer to existing points, or throw InputError.
// The first byte chooses the reader (even: VTU, odd: PVD). See docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.hpp"
#include "io/vtu_read.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    if (data[0] % 2 == 0) {
      const grainlab::VtuGrid g = grainlab::parse_vtu(text, "fuzz.vtu");
      for (std::int64_t c : g.connectivity)
        if (c < 0 || static_cast<std::size_t>(c) >= g.num_points()) std::abort();
    } else {
      (void)grainlab::parse_pvd(text, "fuzz.pvd");
    }
  } catch (const grainlab::InputError&) {
  }
  return 0;
}
