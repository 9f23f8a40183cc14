#include "io/checkpoint.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/archive.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "physics/system.hpp"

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

void Checksum64::update(const char* data, std::size_t n) {
  constexpr std::uint64_t kPrime = 0x100000001b3ull;
  if (fill_ > 0) {  // complete the partial block first
    const std::size_t take = std::min(n, sizeof block_ - fill_);
    std::memcpy(block_ + fill_, data, take);
    fill_ += take;
    data += take;
    n -= take;
    if (fill_ < sizeof block_) return;
    for (int k = 0; k < 4; ++k) {
      std::uint64_t w;
      std::memcpy(&w, block_ + 8 * k, 8);
      h_[k] = (h_[k] ^ w) * kPrime;
    }
    fill_ = 0;
  }
  std::size_t at = 0;
  for (; at + 32 <= n; at += 32)
    for (int k = 0; k < 4; ++k) {  // four independent chains: one multiply latency per 32 bytes
      std::uint64_t w;
      std::memcpy(&w, data + at + 8 * k, 8);
      h_[k] = (h_[k] ^ w) * kPrime;
    }
  std::memcpy(block_, data + at, n - at);
  fill_ = n - at;
}

std::uint64_t Checksum64::value() const {
  constexpr std::uint64_t kPrime = 0x100000001b3ull;
  std::uint64_t h0 = h_[0];
  for (std::size_t k = 0; k < fill_; ++k) h0 = (h0 ^ static_cast<unsigned char>(block_[k])) * kPrime;
  std::uint64_t h = h0;
  for (int k = 1; k < 4; ++k) h = (h ^ h_[k]) * kPrime;
  return h;
}

std::uint64_t checksum64(const char* data, std::size_t n) {
  Checksum64 c;
  c.update(data, n);
  return c.value();
}

namespace {

// The file as pieces in order: header, then each section's length and bytes, then the trailer.
// `head`, `lengths` and `trailer` hold the small pieces the views point into.
std::vector<std::string_view> file_pieces(const Checkpoint& c, std::string& head, std::array<std::uint64_t, 3>& lengths,
                                          std::string& trailer) {
  ByteWriter w;
  w.raw(kMagic, sizeof kMagic);
  const std::uint32_t format = kCheckpointFormat;
  const CheckpointHeader& h = c.header;
  w(format, h.version, h.revision, h.scenario, h.driver, h.fingerprint, h.step, h.time, h.threads);
  head = w.take();
  lengths = {c.system.size(), c.outputs.size(), c.driver.size()};
  const std::string* sections[3] = {&c.system, &c.outputs, &c.driver};
  std::vector<std::string_view> pieces{head};
  for (int k = 0; k < 3; ++k) {
    pieces.emplace_back(reinterpret_cast<const char*>(&lengths[k]), sizeof lengths[k]);
    pieces.emplace_back(*sections[k]);
  }
  Checksum64 sum;
  for (const std::string_view p : pieces) sum.update(p.data(), p.size());
  const std::uint64_t value = sum.value();
  trailer.assign(reinterpret_cast<const char*>(&value), sizeof value);
  trailer.append(kEndMark, sizeof kEndMark);
  pieces.emplace_back(trailer);
  return pieces;
}

}  // namespace

std::string encode_checkpoint(const Checkpoint& c) {
  std::string head, trailer;
  std::array<std::uint64_t, 3> lengths{};
  std::string bytes;
  for (const std::string_view p : file_pieces(c, head, lengths, trailer)) bytes.append(p);
  return bytes;
}

namespace {

// Checks the whole file, then reads its header and small sections; returns the system section's
// place in `bytes`.
std::string_view decode_in_place(std::string_view bytes, const std::string& path, Checkpoint& c) {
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
  std::string_view system;
  try {
    ByteReader r(bytes.data() + sizeof kMagic + 4, body - sizeof kMagic - 4, path);
    CheckpointHeader& h = c.header;
    r(h.version, h.revision, h.scenario, h.driver, h.fingerprint, h.step, h.time, h.threads);
    // The system section (nearly all of a large file) stays in place.
    std::uint64_t system_bytes = 0;
    r.raw(&system_bytes, sizeof system_bytes);
    if (system_bytes > r.remaining()) r.fail("the system section is longer than the file");
    const std::size_t system_at = body - r.remaining();
    r.skip(static_cast<std::size_t>(system_bytes));
    r(c.outputs, c.driver);
    if (r.remaining() != 0) r.fail(fmt::format("{} bytes after the last section", r.remaining()));
    system = bytes.substr(system_at, static_cast<std::size_t>(system_bytes));
  } catch (const ArchiveError& e) {
    refuse(path, e.what());
  }
  return system;
}

}  // namespace

Checkpoint decode_checkpoint(std::string bytes, const std::string& path) {
  Checkpoint c;
  c.system = std::string(decode_in_place(bytes, path, c));
  return c;
}


void write_checkpoint(const std::string& path, const CheckpointHeader& header, const System& sys, const std::string& outputs,
                      const std::string& driver) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  ByteWriter counter{ByteWriter::CountOnly{}};
  sys.save_state(counter);
  Checkpoint small;  // the header and the small sections, with an empty system section
  small.header = header;
  small.outputs = outputs;
  small.driver = driver;
  std::string head, trailer;
  std::array<std::uint64_t, 3> lengths{};
  std::vector<std::string_view> pieces = file_pieces(small, head, lengths, trailer);
  // pieces: head, len(system), system (empty), len(outputs), outputs, len(driver), driver, trailer
  lengths[0] = counter.size();
  AtomicFile f(path);
  Checksum64 sum;
  auto put = [&](const char* data, std::size_t n) {
    sum.update(data, n);
    f.write(data, n);
  };
  put(pieces[0].data(), pieces[0].size());
  put(pieces[1].data(), pieces[1].size());
  ByteWriter w(put, std::size_t{8} << 20);
  sys.save_state(w);
  w.flush();
  if (w.size() != lengths[0]) throw RunError(fmt::format("checkpoint '{}': the state changed size while written", path));
  for (std::size_t k = 3; k + 1 < pieces.size(); ++k) put(pieces[k].data(), pieces[k].size());
  const std::uint64_t value = sum.value();
  f.write(reinterpret_cast<const char*>(&value), sizeof value);
  f.write(kEndMark, sizeof kEndMark);
  f.commit();
}

void write_checkpoint(const std::string& path, const Checkpoint& c) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  std::string head, trailer;
  std::array<std::uint64_t, 3> lengths{};
  write_file_atomic(path, file_pieces(c, head, lengths, trailer));
}

Checkpoint read_checkpoint(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) refuse(path, std::filesystem::exists(path, ec) ? "not a file" : "no such file");
  std::shared_ptr<MappedFile> file;
  try {
    file = std::make_shared<MappedFile>(path);
  } catch (const RunError& e) {
    refuse(path, e.what());
  }
  Checkpoint c;
  c.system_view = decode_in_place(file->bytes(), path, c);
  c.storage = std::move(file);
  return c;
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
