#include "io/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/error.hpp"

namespace grainlab {

static void fail(const std::string& what, const std::string& path) {
  throw RunError(fmt::format("cannot {} '{}': {}", what, path, std::strerror(errno)));
}

void write_file_atomic(const std::string& path, const std::string& content) {
  write_file_atomic(path, std::vector<std::string_view>{content});
}

void write_file_atomic(const std::string& path, const std::vector<std::string_view>& pieces) {
  AtomicFile f(path);
  for (const std::string_view piece : pieces) f.write(piece.data(), piece.size());
  f.commit();
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  tmp_ = fmt::format("{}.tmp-{}", path_, static_cast<long>(::getpid()));
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail("create", tmp_);
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) {
    ::close(fd_);
    ::unlink(tmp_.c_str());
  }
}

void AtomicFile::write(const char* data, std::size_t n) {
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd_, data + done, std::min<std::size_t>(n - done, std::size_t{1} << 22));
    if (w < 0) {
      if (errno == EINTR) continue;
      fail("write", tmp_);
    }
    done += static_cast<std::size_t>(w);
  }
  written_ += n;
}

void AtomicFile::commit() {
  if (::fsync(fd_) != 0) fail("flush", tmp_);
  ::close(fd_);
  fd_ = -1;
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp_.c_str());
    errno = err;
    fail("rename into", path_);
  }
}

std::string read_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("open", path);
  std::string bytes;
  struct stat st {};
  // One byte more than the size, so the end is seen without growing (and copying) the buffer.
  if (::fstat(fd, &st) == 0 && st.st_size > 0) bytes.resize(static_cast<std::size_t>(st.st_size) + 1);
  std::size_t done = 0;
  while (true) {
    if (done == bytes.size()) bytes.resize(bytes.size() + 65536);  // a file that grew, or no size
    const ssize_t r = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (r < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      errno = err;
      fail("read", path);
    }
    if (r == 0) break;
    done += static_cast<std::size_t>(r);
  }
  ::close(fd);
  bytes.resize(done);
  return bytes;
}

MappedFile::MappedFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("open", path);
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    errno = err;
    fail("read", path);
  }
  size_ = static_cast<std::size_t>(st.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (p == MAP_FAILED) {
      const int err = errno;
      ::close(fd);
      errno = err;
      fail("map", path);
    }
    data_ = static_cast<const char*>(p);
  }
  ::close(fd);
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(const_cast<char*>(data_), size_);
}

StreamingFile::StreamingFile(std::string path) { open(std::move(path)); }

StreamingFile::~StreamingFile() {
  if (file_) std::fclose(file_);  // left as .part: the run did not finish
}

void StreamingFile::open(std::string path) {
  path_ = std::move(path);
  const std::string part = path_ + ".part";
  file_ = std::fopen(part.c_str(), "wb");
  if (!file_) fail("create", part);
}

void StreamingFile::reopen(std::string path, std::uint64_t length) {
  path_ = std::move(path);
  const std::string part = path_ + ".part";
  std::error_code ec;
  if (!std::filesystem::exists(part, ec) && std::filesystem::exists(path_, ec)) std::filesystem::rename(path_, part, ec);
  const auto size = std::filesystem::file_size(part, ec);
  if (ec)
    throw RunError(fmt::format("cannot continue '{}': it is missing ({}); resume in the output folder of the run "
                               "that wrote the checkpoint",
                               part, ec.message()));
  if (size < length)
    throw RunError(fmt::format("cannot continue '{}': it holds {} bytes and the checkpoint records {}; resume in the "
                               "output folder of the run that wrote the checkpoint",
                               part, size, length));
  std::filesystem::resize_file(part, length, ec);
  if (ec) throw RunError(fmt::format("cannot cut '{}' to {} bytes: {}", part, length, ec.message()));
  file_ = std::fopen(part.c_str(), "ab");
  if (!file_ || std::fseek(file_, 0, SEEK_END) != 0) fail("open", part);
}

std::uint64_t StreamingFile::sync() {
  if (!file_) return 0;
  if (std::fflush(file_) != 0) fail("write", path_ + ".part");
  ::fsync(::fileno(file_));
  const long at = std::ftell(file_);
  if (at < 0) fail("tell", path_ + ".part");
  return static_cast<std::uint64_t>(at);
}

void StreamingFile::write(const std::string& text) {
  if (!file_) return;
  if (std::fwrite(text.data(), 1, text.size(), file_) != text.size()) fail("write", path_ + ".part");
}

void StreamingFile::finish() {
  if (!file_) return;
  std::fflush(file_);
  ::fsync(::fileno(file_));
  std::fclose(file_);
  file_ = nullptr;
  const std::string part = path_ + ".part";
  if (std::rename(part.c_str(), path_.c_str()) != 0) fail("rename into", path_);
}

}  // namespace grainlab
