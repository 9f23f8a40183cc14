#pragma once
// Checkpoint files (docs/checkpoints.md): the complete state of a run at one step, in a
// versioned little-endian binary format with a header and a checksum.
//
//   offset  bytes  field
//   0       16     magic "GRAINLAB-CKPT\0\0\0"
//   16      4      format version (kCheckpointFormat)
//   20      ...    header: grainlab version, git revision, scenario name, driver (strings as
//                  u64 length + bytes), scenario fingerprint (u64), step (i64), time (f64),
//                  threads of the writer (i32)
//   ...     ...    sections, each u64 length + bytes: system, outputs, driver
//   end-16  8      checksum (Checksum64) of every byte before it
//   end-8   8      end mark "CKPT-END"
//
// A file is written to a temporary name, flushed to disk and renamed (complete or absent). A
// reader checks the magic, the format version, the size, the end mark and the checksum before it
// reads a section, so a truncated, bit-flipped or foreign file is refused whole, never loaded
// half-way.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace grainlab {

class System;

inline constexpr std::uint32_t kCheckpointFormat = 9;  // 2: cracks carry the grains they separate; 3: break accounting;
                                                      // 4: point particles without rotational arrays;
                                                      // 5: bond forces kept only between kernel blocks;
                                                      // 6: bond state as r_0, r_eq (plastic classes only), flags;
                                                      // 7: flat-joint elements in the interface's frame;
                                                      // 8: the build positions follow the box's deformation;
                                                      // 9: a compression test's unloading radial strain; the neighbour
                                                      //    settings without their padding

struct CheckpointHeader {
  std::string version;   // grainlab version that wrote it
  std::string revision;  // its git revision
  std::string scenario;  // scenario name
  std::string driver;    // "compression", "spring_network", ...
  std::uint64_t fingerprint = 0;  // of the scenario (checkpoint settings excluded)
  std::int64_t step = 0;
  double time = 0.0;
  std::int32_t threads = 0;
};

struct Checkpoint {
  CheckpointHeader header;
  std::string system;   // System::save_state (empty when read from a file: see system_bytes())
  std::string outputs;  // RunOutputs' state: stream lengths, snapshot series
  std::string driver;   // the lab test's own loop state
  // A checkpoint read from a file keeps the file mapped and its system section in place.
  std::shared_ptr<const void> storage;
  std::string_view system_view;
  std::string_view system_bytes() const { return storage ? system_view : std::string_view(system); }
};

std::string encode_checkpoint(const Checkpoint& c);
// Throws InputError naming `path` for a file that is not a complete, intact checkpoint of this
// format version.
Checkpoint decode_checkpoint(std::string bytes, const std::string& path);

// Atomic write; RunError when the file system refuses.
void write_checkpoint(const std::string& path, const Checkpoint& c);
// The same with the system section streamed from `sys` as it is written: no copy of a large
// state in memory.
void write_checkpoint(const std::string& path, const CheckpointHeader& header, const System& sys,
                      const std::string& outputs, const std::string& driver);
// InputError for a missing, unreadable or damaged file.
Checkpoint read_checkpoint(const std::string& path);

// The checkpoint files of a run folder (DIR/checkpoints/ckpt_<step>.grainlab), oldest first.
std::vector<std::string> list_checkpoints(const std::string& run_dir);
std::string checkpoint_path(const std::string& run_dir, std::int64_t step);

// The checksum of the format: FNV-1a over 8-byte little-endian words in four interleaved chains
// (word k of each 32-byte block into chain k, started at the FNV offset basis), the bytes after
// the last whole block into chain 0 one at a time, then chains 1-3 folded into chain 0 the same
// way. Fed in pieces of any size, it gives the value of the concatenation.
class Checksum64 {
 public:
  void update(const char* data, std::size_t n);
  std::uint64_t value() const;

 private:
  std::uint64_t h_[4] = {0xcbf29ce484222325ull, 0xcbf29ce484222325ull, 0xcbf29ce484222325ull, 0xcbf29ce484222325ull};
  char block_[32] = {};
  std::size_t fill_ = 0;
};
std::uint64_t checksum64(const char* data, std::size_t n);

}  // namespace grainlab
