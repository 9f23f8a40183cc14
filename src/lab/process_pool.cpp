#include "lab/process_pool.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <map>

#include "core/error.hpp"
#include "lab/checkpointing.hpp"

extern char** environ;

namespace grainlab {

namespace {

volatile std::sig_atomic_t g_pool_signal = 0;
void on_pool_signal(int sig) { g_pool_signal = sig; }

}  // namespace

std::vector<ProcessResult> run_processes(const std::string& executable, const std::vector<ProcessJob>& list, int jobs,
                                         const std::string& what) {
  if (executable.empty())
    throw InputError(Diagnostic{"", 0, 0, "--jobs", std::to_string(jobs), "needs the grainlab executable to run in"});
  std::vector<ProcessResult> results(list.size());
  if (list.empty()) return results;
  struct sigaction sa{}, old_int{}, old_term{};
  sa.sa_handler = on_pool_signal;  // no SA_RESTART: waitpid returns at a signal
  sigemptyset(&sa.sa_mask);
  g_pool_signal = 0;
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  // The jobs' environment: this one, and this process's id for the parent-death signal.
  std::vector<std::string> env_text;
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, "GRAINLAB_SWEEP_PARENT=", 22) != 0) env_text.emplace_back(*e);
  env_text.push_back(fmt::format("GRAINLAB_SWEEP_PARENT={}", static_cast<int>(::getpid())));
  std::vector<char*> envp;
  for (std::string& e : env_text) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::map<pid_t, std::size_t> running;
  std::size_t next = 0;
  bool interrupted = false;
  auto launch = [&](std::size_t k) {
    std::vector<std::string> args = list[k].args;
    args.insert(args.begin(), executable);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, list[k].log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, executable.c_str(), &fa, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw RunError(fmt::format("could not start {}: {}", executable, std::strerror(rc)));
    std::fprintf(stderr, "[grainlab %s] %s (%zu of %zu): process %d, log %s\n", what.c_str(), list[k].name.c_str(), k + 1,
                 list.size(), static_cast<int>(pid), list[k].log.c_str());
    running[pid] = k;
  };
  // A signal, whenever it came (during waitpid or between two calls): no further job starts,
  // and SIGTERM goes on to the running ones (a terminal's SIGINT has reached them already).
  auto notice_signal = [&]() {
    if (!g_pool_signal || interrupted) return;
    interrupted = true;
    if (g_pool_signal != SIGINT)
      for (const auto& [p, k] : running) ::kill(p, g_pool_signal);
  };
  while (!running.empty() || (next < list.size() && !interrupted)) {
    notice_signal();
    while (!interrupted && next < list.size() && static_cast<int>(running.size()) < jobs) launch(next++);
    if (running.empty()) break;
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno != EINTR) break;
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    results[it->second].status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    running.erase(it);
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  if (interrupted)
    throw Interrupted(fmt::format("{} stopped by signal {}: no further run started, and the running ones stopped with "
                                  "checkpoints",
                                  what, static_cast<int>(g_pool_signal)),
                      static_cast<int>(g_pool_signal), "");
  return results;
}

}  // namespace grainlab
