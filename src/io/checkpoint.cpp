#include "io/checkpoint.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"

namespace grainlab {

namespace {

constexpr char kMagic[16] = {'G', 'R', 'A', 'I', 'N', 'L', 'A', 'B', '-', 'C', 'K', 'P', 'T', 0, 0, 0};
constexpr char kEndMark[8] = {'C', 'K', 'P', 'T', '-', 'E', 'N', 'D'};

[[noreturn]] void refuse(const std::string& path, const std::string& why) {
  Diagnostic d;
  d.file = path;
  d.message = "not a usable checkpoint: " + why;
  throw InputError(d);
}

}  // namespace

std::uint64_t checksum64(const char* data, std::size_t n) {
  // FNV-1a over 64-bit words (then the tail bytes): one multiply per 8 bytes.
  constexpr std::uint64_t kPrime = 0x100000001b3ull;
  std::uint64_t h = 0xcbf29ce484222325ull;
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8) {
    std::uint64_t w;
    std::memcpy(&w, data + k, 8);
    h = (h ^ w) * kPrime;
  }
  for (; k < n; ++k) h = (h ^ static_cast<unsigned char>(data[k])) * kPrime;
  return h;
}

std::string encode_checkpoint(const Checkpoint& c) {
  ByteWriter w;
  w.raw(kMagic, sizeof kMagic);
  const std::uint32_t format = kCheckpointFormat;
  const CheckpointHeader& h = c.header;
  w(format, h.version, h.revision, h.scenario, h.driver, h.fingerprint, h.step, h.time, h.threads);
  w(c.system, c.outputs, c.driver);
  std::string bytes = w.take();
  const std::uint64_t sum = checksum64(bytes.data(), bytes.size());
  bytes.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  bytes.append(kEndMark, sizeof kEndMark);
  return bytes;
}

Checkpoint decode_checkpoint(const std::string& bytes, const std::string& path) {
  constexpr std::size_t kTrailer = 16;
  if (bytes.size() < sizeof kMagic + 4 + kTrailer || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    refuse(path, "it does not start with grainlab's checkpoint mark (not a checkpoint, or empty)");
  std::uint32_t format = 0;
  std::memcpy(&format, bytes.data() + sizeof kMagic, 4);
  if (format != kCheckpointFormat)
    refuse(path, fmt::format("format version {}, and this grainlab reads version {} only", format, kCheckpointFormat));
  if (std::memcmp(bytes.data() + bytes.size() - 8, kEndMark, 8) != 0)
    refuse(path, fmt::format("it ends without the end mark ({} bytes): truncated or still being written", bytes.size()));
  const std::size_t body = bytes.size() - kTrailer;
  std::uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + body, 8);
  if (checksum64(bytes.data(), body) != stored)
    refuse(path, fmt::format("its checksum does not match its {} bytes: the file is damaged", bytes.size()));
  Checkpoint c;
  try {
    ByteReader r(bytes.data() + sizeof kMagic + 4, body - sizeof kMagic - 4, path);
    CheckpointHeader& h = c.header;
    r(h.version, h.revision, h.scenario, h.driver, h.fingerprint, h.step, h.time, h.threads);
    r(c.system, c.outputs, c.driver);
    if (r.remaining() != 0) r.fail(fmt::format("{} bytes after the last section", r.remaining()));
  } catch (const ArchiveError& e) {
    refuse(path, e.what());
  }
  return c;
}

void write_checkpoint(const std::string& path, const Checkpoint& c) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  write_file_atomic(path, encode_checkpoint(c));
}

Checkpoint read_checkpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) refuse(path, std::filesystem::exists(path) ? "it cannot be read (permissions?)" : "no such file");
  std::stringstream ss;
  ss << in.rdbuf();
  return decode_checkpoint(ss.str(), path);
}

std::string checkpoint_path(const std::string& run_dir, std::int64_t step) {
  return fmt::format("{}/checkpoints/ckpt_{:012d}.grainlab", run_dir, step);
}

std::vector<std::string> list_checkpoints(const std::string& run_dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(run_dir + "/checkpoints", ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.rfind("ckpt_", 0) == 0 && name.size() > 9 &&
        name.compare(name.size() - 9, 9, ".grainlab") == 0)
      files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());  // zero-padded steps: name order is step order
  return files;
}

}  // namespace grainlab
