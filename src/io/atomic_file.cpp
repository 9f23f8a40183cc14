#include "io/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/error.hpp"

namespace grainlab {

static void fail(const std::string& what, const std::string& path) {
  throw RunError(fmt::format("cannot {} '{}': {}", what, path, std::strerror(errno)));
}

void write_file_atomic(const std::string& path, const std::string& content) {
  const std::string tmp = fmt::format("{}.tmp-{}", path, static_cast<long>(::getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("create", tmp);
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t w = ::write(fd, content.data() + done, content.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      ::unlink(tmp.c_str());
      fail("write", tmp);
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) {
    ::close(fd);
    ::unlink(tmp.c_str());
    fail("flush", tmp);
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    fail("rename into", path);
  }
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
