// libFuzzer target: the checkpoint reader. The whole-file checks (mark, version, end mark,
// checksum) refuse almost every mutation, so the input is also read as an already-verified
// system section: System::load_state must either restore a state or throw ArchiveError, and a
// restored state must take its next steps (or stop with RunError, a run's own failure). See
// docs/fuzzing.md.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "physics/system.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  std::string system = bytes;
  try {
    system = grainlab::decode_checkpoint(bytes, "fuzz.grainlab").system;
  } catch (const grainlab::InputError&) {
  }
  try {
    grainlab::ByteReader r(system.data(), system.size(), "fuzz");
    grainlab::System s;
    s.load_state(r);
    if (s.particles.size() <= 100000)
      for (int k = 0; k < 2; ++k) s.advance();
  } catch (const grainlab::ArchiveError&) {
  } catch (const grainlab::RunError&) {
  }
  return 0;
}
