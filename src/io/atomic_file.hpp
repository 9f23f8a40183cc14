#pragma once
// Files that are complete or absent under their final name.
//
// write_file_atomic writes to a temporary file in the same folder, flushes it to disk (fsync),
// then renames it over the final name: a reader (or a run interrupted at any moment) sees the old
// file or the new one, never half of one. StreamingFile does the same for a file written
// piece by piece during a run (history.csv): it grows under "<name>.part" and takes its final name
// when the run finishes; publish() can also be called to expose a consistent copy so far.
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace grainlab {

void write_file_atomic(const std::string& path, const std::string& content);
// The same for content in pieces, written in order (no concatenated copy of large content).
void write_file_atomic(const std::string& path, const std::vector<std::string_view>& pieces);
// The whole file (RunError when it cannot be read).
std::string read_file(const std::string& path);

// A file mapped into memory, read-only (RunError when it cannot be opened): a large file is read
// without a copy (pages come from the page cache as they are touched).
class MappedFile {
 public:
  explicit MappedFile(const std::string& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  std::string_view bytes() const { return {data_, size_}; }

 private:
  const char* data_ = nullptr;
  std::size_t size_ = 0;
};

// A file written in pieces that appears under its final name only when commit() has flushed it
// to disk; destroyed uncommitted (an error on the way), it leaves nothing behind.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  void write(const char* data, std::size_t n);
  void commit();
  std::uint64_t written() const { return written_; }

 private:
  std::string path_, tmp_;
  int fd_ = -1;
  std::uint64_t written_ = 0;
};

class StreamingFile {
 public:
  StreamingFile() = default;
  explicit StreamingFile(std::string path);
  ~StreamingFile();
  StreamingFile(const StreamingFile&) = delete;
  StreamingFile& operator=(const StreamingFile&) = delete;

  void open(std::string path);
  // Continues a file of an interrupted run: its "<name>.part" (or, for a run that had finished,
  // its final file, taken back under the partial name) cut to `length` bytes, the length that
  // sync() returned when the checkpoint being resumed was written. RunError if that file is
  // missing or shorter: it is not the output of the run the checkpoint belongs to.
  void reopen(std::string path, std::uint64_t length);
  void write(const std::string& text);
  // Flushes to disk; returns the bytes written so far.
  std::uint64_t sync();
  // Flushes and renames the partial file to its final name. Further writes are refused.
  void finish();
  bool is_open() const { return file_ != nullptr; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
};

}  // namespace grainlab
