#pragma once
// Tests that run grainlab as a process (sweeps, runs under mpirun): starting one, waiting for it,
// reading what it wrote, and comparing CSV outputs to a tolerance.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace grainlab::test {

namespace fs = std::filesystem;

inline std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

// Starts argv[0] with the rest as arguments in a process group of its own, output to `log`.
inline pid_t spawn_group(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (std::string& x : a) argv.push_back(x.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawnattr_t at;
  posix_spawnattr_init(&at);
  posix_spawnattr_setflags(&at, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&at, 0);
  pid_t pid = -1;
  if (posix_spawnp(&pid, argv[0], &fa, &at, argv.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&at);
  return pid;
}

// Its exit status; a run still going after `timeout_s` (a hang) is killed with its process
// group and fails the test.
inline int wait_exit(pid_t pid, int timeout_s = 300) {
  int status = 0;
  for (int tenths = 0; ::waitpid(pid, &status, WNOHANG) != pid; ++tenths) {
    if (tenths >= 10 * timeout_s) {
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      ADD_FAILURE() << "process " << pid << " still running after " << timeout_s << " s: killed";
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// The fields of a CSV file, row by row.
inline std::vector<std::vector<std::string>> csv_fields(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(read(p));
  for (std::string line; std::getline(in, line);) {
    rows.emplace_back();
    std::istringstream ls(line);
    for (std::string f; std::getline(ls, f, ',');) rows.back().push_back(f);
  }
  return rows;
}

// The same rows and columns, numbers equal to `rel` (relative to the column's largest value)
// and every other field identical, except in the columns named in `skip`; returns the largest
// relative difference.
inline double csv_difference(const fs::path& a, const fs::path& b, double rel, const std::vector<std::string>& skip = {}) {
  const auto A = csv_fields(a), B = csv_fields(b);
  EXPECT_EQ(A.size(), B.size()) << a << " " << b;
  if (A.size() != B.size() || A.empty()) return 1.0;
  std::vector<double> scale(A[0].size(), 0.0);
  for (std::size_t r = 1; r < A.size(); ++r)
    for (std::size_t c = 0; c < A[r].size() && c < scale.size(); ++c) {
      char* end = nullptr;
      const double v = std::strtod(A[r][c].c_str(), &end);
      if (end && *end == '\0' && std::isfinite(v)) scale[c] = std::max(scale[c], std::abs(v));
    }
  double worst = 0.0;
  for (std::size_t r = 0; r < A.size(); ++r) {
    EXPECT_EQ(A[r].size(), B[r].size()) << a << " row " << r;
    for (std::size_t c = 0; c < A[r].size() && c < B[r].size(); ++c) {
      if (r > 0 && c < A[0].size() && std::find(skip.begin(), skip.end(), A[0][c]) != skip.end()) continue;
      char *ea = nullptr, *eb = nullptr;
      const double va = std::strtod(A[r][c].c_str(), &ea), vb = std::strtod(B[r][c].c_str(), &eb);
      if (r == 0 || !ea || *ea != '\0' || !eb || *eb != '\0') {
        EXPECT_EQ(A[r][c], B[r][c]) << a << " row " << r << " column " << c;
        continue;
      }
      const double d = va == vb ? 0.0 : std::abs(va - vb) / std::max(scale[c], 1e-300);  // (inf equals inf)
      worst = std::max(worst, d);
      EXPECT_LE(d, rel) << a << " row " << r << " column " << A[0][c] << ": " << A[r][c] << " vs " << B[r][c];
    }
  }
  return worst;
}

// mpirun as root on this machine's loopback and shared memory (the tests run as root in CI).
inline void allow_mpirun_here() {
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  ::setenv("OMPI_MCA_btl", "self,vader", 1);
}

#ifdef GRAINLAB_MPIRUN
// `scenario` run as one process into dir/one and under mpirun on each of `ranks` into dir/np<R>:
// each must finish, say so, and write history.csv and breaks.csv equal to the one-process run's,
// every number within `rel` of its column's scale (the one-process run must break more than
// `min_breaks` links); check(R, one-process summary, summary, history and breaks differences)
// checks the rest.
template <class Check>
void expect_ranks_match_one_process(const fs::path& dir, const std::string& scenario, const std::vector<const char*>& ranks,
                                    double rel, std::size_t min_breaks, Check&& check) {
  const fs::path one = dir / "one";
  const std::string log1 = (dir / "one.log").string();
  pid_t pid = spawn_group({GRAINLAB_BINARY, "run", scenario, "--out", one.string(), "--threads", "1"}, log1);
  ASSERT_EQ(wait_exit(pid), 0) << read(log1);
  const nlohmann::json s1 = nlohmann::json::parse(read(one / "summary.json"));
  ASSERT_GT(csv_fields(one / "breaks.csv").size(), min_breaks) << "too few breaks to compare";
  for (const char* np : ranks) {
    const fs::path out = dir / fmt::format("np{}", np);
    const std::string log = (dir / fmt::format("np{}.log", np)).string();
    pid = spawn_group({GRAINLAB_MPIRUN, "-np", np, "--oversubscribe", GRAINLAB_BINARY, "run", scenario, "--out", out.string(),
                       "--threads", "1"},
                      log);
    ASSERT_EQ(wait_exit(pid), 0) << read(log);
    EXPECT_NE(read(log).find(fmt::format("finished on {} ranks", np)), std::string::npos) << read(log);
    const double dh = csv_difference(one / "history.csv", out / "history.csv", rel);
    const double db = csv_difference(one / "breaks.csv", out / "breaks.csv", rel);
    const nlohmann::json s = nlohmann::json::parse(read(out / "summary.json"));
    EXPECT_EQ(s["ranks"].get<int>(), std::atoi(np));
    EXPECT_EQ(s["steps"], s1["steps"]);
    const auto count = [](const fs::path& d) { return std::distance(fs::directory_iterator(d), fs::directory_iterator{}); };
    if (fs::exists(one / "snapshots")) {
      EXPECT_EQ(count(out / "snapshots"), count(one / "snapshots"));
    }
    check(np, s1, s, dh, db);
  }
}

// A run of `scenario` on 2 ranks writing checkpoints, cut back to its checkpoint at `first` (the
// later ones, at `later`, removed) and continued with --resume on each of `ranks` ("1": one
// process): on 2 ranks history.csv and breaks.csv must be byte for byte the uninterrupted run's
// (the ranks cut their parts from the checkpoint's whole system, as the run did after writing
// it); on other rank counts equal to 1e-9 of each column.
inline void expect_resumed_runs_match(const fs::path& dir, const std::string& scenario, std::int64_t first,
                                      const std::vector<std::int64_t>& later, const std::vector<const char*>& ranks) {
  auto ckpt = [](std::int64_t step) { return fs::path("checkpoints") / fmt::format("ckpt_{:012d}.grainlab", step); };
  const fs::path ref = dir / "ref";
  std::string log = (dir / "ref.log").string();
  pid_t pid = spawn_group({GRAINLAB_MPIRUN, "-np", "2", "--oversubscribe", GRAINLAB_BINARY, "run", scenario, "--out", ref.string(),
                           "--threads", "1"},
                          log);
  ASSERT_EQ(wait_exit(pid), 0) << read(log);
  ASSERT_TRUE(fs::exists(ref / ckpt(first))) << read(log);
  for (std::int64_t s : later) ASSERT_TRUE(fs::exists(ref / ckpt(s))) << read(log);
  ASSERT_GT(csv_fields(ref / "breaks.csv").size(), 4u);
  for (const char* np : ranks) {
    const fs::path cut = dir / fmt::format("cut{}", np);
    fs::copy(ref, cut, fs::copy_options::recursive);
    for (std::int64_t s : later) fs::remove(cut / ckpt(s));
    log = (dir / fmt::format("cut{}.log", np)).string();
    if (std::string(np) == "1")
      pid = spawn_group({GRAINLAB_BINARY, "run", scenario, "--resume", cut.string(), "--threads", "1"}, log);
    else
      pid = spawn_group({GRAINLAB_MPIRUN, "-np", np, "--oversubscribe", GRAINLAB_BINARY, "run", scenario, "--resume", cut.string(),
                         "--threads", "1"},
                        log);
    ASSERT_EQ(wait_exit(pid), 0) << read(log);
    const nlohmann::json s = nlohmann::json::parse(read(cut / "summary.json"));
    EXPECT_EQ(s["resumed_from_step"].get<std::int64_t>(), first) << np;
    if (std::string(np) == "2") {
      EXPECT_EQ(read(ref / "history.csv"), read(cut / "history.csv"));
      EXPECT_EQ(read(ref / "breaks.csv"), read(cut / "breaks.csv"));
    }
    const double dh = csv_difference(ref / "history.csv", cut / "history.csv", 1e-9);
    const double db = csv_difference(ref / "breaks.csv", cut / "breaks.csv", 1e-9);
    std::printf("resumed on %s rank(s) from step %lld: history.csv largest difference %.3g of its column, breaks.csv %.3g\n", np,
                static_cast<long long>(first), dh, db);
  }
}
#endif

}  // namespace grainlab::test
