#include "regress/runner.hpp"

#include "comm/process.hpp"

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

pid_t spawn(const Command& c) {
  if (c.argv.empty()) throw std::runtime_error("runCommands: empty command");
  const pid_t pid = comm::forkDying();  // a killed check takes its cases with it
  if (pid == 0) {
    comm::defaultSignals();
    comm::redirectOutput(c.log);
    comm::execOrDie(c.argv);
  }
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
    if (!stop) done(it->index, comm::exitCode(st), std::chrono::duration<double>(Clock::now() - it->start).count());
    it = running.erase(it);
    any = true;
  }
  return any;
}

}  // namespace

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
