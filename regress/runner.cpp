#include "regress/runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>

namespace vhmmt::regress {
namespace {

using Clock = std::chrono::steady_clock;

struct Child {
  pid_t pid;
  size_t index;
  Clock::time_point start;
};

/// In the forked child: dies with the parent, default signal handling, log as stdout/stderr, exec.
[[noreturn]] void execChild(const Command& c, pid_t parent) {
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);       // a killed check takes its cases with it
  if (::getppid() != parent) ::_exit(127);  // the parent died before the prctl
  ::signal(SIGINT, SIG_DFL);                // not inherited as ignored (exec keeps SIG_IGN)
  ::signal(SIGTERM, SIG_DFL);
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  const int fd = ::open(c.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd >= 0) {
    ::dup2(fd, 1);
    ::dup2(fd, 2);
  }
  std::vector<char*> argv;
  for (const auto& a : c.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  ::execv(argv[0], argv.data());
  std::fprintf(stderr, "exec %s: %s\n", argv[0], std::strerror(errno));
  ::_exit(127);
}

pid_t spawn(const Command& c) {
  if (c.argv.empty()) throw std::runtime_error("runCommands: empty command");
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) execChild(c, parent);
  return pid;
}

void stopAll(std::vector<Child>& running) {
  for (const auto& k : running) ::kill(k.pid, SIGTERM);
  for (const auto& k : running) {
    int st = 0;
    while (::waitpid(k.pid, &st, 0) < 0 && errno == EINTR) {
    }
  }
  running.clear();
}

/// Reaps the children that ended and reports them (unless a stop came meanwhile: a child killed
/// by the same Ctrl-C is no result). Returns whether any ended.
bool reap(std::vector<Child>& running, const std::atomic<bool>& stop,
          const std::function<void(size_t, int, double)>& done) {
  bool any = false;
  for (auto it = running.begin(); it != running.end();) {
    int st = 0;
    if (::waitpid(it->pid, &st, WNOHANG) != it->pid) {
      ++it;
      continue;
    }
    if (!stop) done(it->index, exitCode(st), std::chrono::duration<double>(Clock::now() - it->start).count());
    it = running.erase(it);
    any = true;
  }
  return any;
}

}  // namespace

int exitCode(int st) { return WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? 128 + WTERMSIG(st) : 128; }

bool runCommands(const std::vector<Command>& cmds, int jobs, const std::atomic<bool>& stop,
                 const std::function<void(size_t, int, double)>& done) {
  std::vector<Child> running;
  size_t next = 0;
  while ((next < cmds.size() || !running.empty()) && !stop) {
    const bool ended = reap(running, stop, done);
    for (; !stop && running.size() < static_cast<size_t>(jobs) && next < cmds.size(); ++next)
      running.push_back({spawn(cmds[next]), next, Clock::now()});
    if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!stop) return true;
  stopAll(running);
  return false;
}

}  // namespace vhmmt::regress
