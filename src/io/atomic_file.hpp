#pragma once
// Files that are complete or absent under their final name.
//
// write_file_atomic writes to a temporary file in the same folder, flushes it to disk (fsync),
// then renames it over the final name: a reader (or a run interrupted at any moment) sees the old
// file or the new one, never half of one. StreamingFile does the same for a file written
// piece by piece during a run (history.csv): it grows under "<name>.part" and takes its final name
// when the run finishes; publish() can also be called to expose a consistent copy so far.
#include <cstdio>
#include <string>

namespace grainlab {

void write_file_atomic(const std::string& path, const std::string& content);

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
