#include "io/run_folder.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>

#include "core/error.hpp"

namespace grainlab {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void refuse(const std::string& dir, const std::string& msg) {
  throw InputError(Diagnostic{"", 0, 0, "--out", dir, msg});
}

// The process id of a temporary file's name "<name>.tmp-<pid>", or 0.
long temporary_pid(const std::string& name) {
  const auto at = name.rfind(".tmp-");
  if (at == std::string::npos || at + 5 >= name.size()) return 0;
  long pid = 0;
  for (std::size_t k = at + 5; k < name.size(); ++k) {
    if (name[k] < '0' || name[k] > '9') return 0;
    pid = pid * 10 + (name[k] - '0');
    if (pid > (1L << 31)) return 0;
  }
  return pid;
}

bool process_alive(long pid) { return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM; }

}  // namespace

RunFolder::RunFolder(std::string dir) : dir_(std::move(dir)) {
  std::error_code ec;
  if (dir_.empty()) refuse(dir_, "an output folder name is required");
  if (fs::exists(dir_, ec) && !fs::is_directory(dir_, ec)) refuse(dir_, "exists and is not a folder");
  if (!fs::exists(dir_, ec)) {
    fs::create_directories(dir_, ec);
    if (ec) refuse(dir_, fmt::format("the output folder cannot be made: {}", ec.message()));
    created_ = true;
  }
  const std::string lock = dir_ + "/" + kLockName;
  bool had_lock = false;
  for (int attempt = 0; fd_ < 0; ++attempt) {
    had_lock = fs::exists(lock, ec);
    fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) refuse(dir_, fmt::format("the output folder cannot be written: {}", std::strerror(errno)));
    // A run killed a moment ago (a killed sweep's cases) holds its lock until its exit has closed
    // its files: wait up to 3 s for that before calling the folder busy.
    bool locked = ::flock(fd_, LOCK_EX | LOCK_NB) == 0;
    for (int tries = 0; !locked && tries < 60; ++tries) {
      ::usleep(50000);
      locked = ::flock(fd_, LOCK_EX | LOCK_NB) == 0;
    }
    if (!locked) {
      char buf[32] = {0};
      const ssize_t n = ::pread(fd_, buf, sizeof(buf) - 1, 0);
      ::close(fd_);
      fd_ = -1;
      const std::string pid = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string("?");
      refuse(dir_, fmt::format("is being written by another grainlab run (process {}); give another --out, or wait for it "
                               "to finish",
                               pid.substr(0, pid.find('\n'))));
    }
    // The lock is the file's only while that file is still the one under the name: a run that
    // finished in between removed it (and this process locked the removed file).
    struct stat held {}, named {};
    if (::fstat(fd_, &held) == 0 && ::stat(lock.c_str(), &named) == 0 && held.st_ino == named.st_ino &&
        held.st_dev == named.st_dev)
      break;
    ::close(fd_);
    fd_ = -1;
    if (attempt == 10) refuse(dir_, "its lock file keeps changing under this run");
  }
  stale_ = had_lock;
  const std::string me = fmt::format("{}\n", static_cast<long>(::getpid()));
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, me.data(), me.size(), 0) != static_cast<ssize_t>(me.size()))
    refuse(dir_, fmt::format("the output folder cannot be written: {}", std::strerror(errno)));
  // What was there before this run, and the temporaries of dead processes.
  for (auto it = fs::recursive_directory_iterator(dir_, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (const long pid = temporary_pid(name); pid > 0 && pid != static_cast<long>(::getpid()) && !process_alive(pid) &&
                                              it->is_regular_file(ec)) {
      std::error_code rc;
      if (fs::remove(it->path(), rc)) ++removed_tmp_;
      continue;
    }
    before_.push_back(fs::relative(it->path(), dir_, ec).string());
  }
  std::sort(before_.begin(), before_.end());
}

RunFolder::~RunFolder() {
  if (fd_ < 0) return;
  std::error_code ec;
  fs::remove(dir_ + "/" + kLockName, ec);
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
}

void RunFolder::discard_new() {
  std::error_code ec;
  if (created_) {
    // Everything in it is this run's; the lock file goes with the folder.
    ::close(fd_);
    fd_ = -1;
    fs::remove_all(dir_, ec);
    return;
  }
  std::vector<fs::path> fresh;
  for (auto it = fs::recursive_directory_iterator(dir_, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const std::string rel = fs::relative(it->path(), dir_, ec).string();
    if (rel == kLockName || std::binary_search(before_.begin(), before_.end(), rel)) continue;
    fresh.push_back(it->path());
    if (it->is_directory(ec)) it.disable_recursion_pending();  // removed whole
  }
  for (const fs::path& p : fresh) fs::remove_all(p, ec);
}

}  // namespace grainlab
