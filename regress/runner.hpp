// The case processes of `vhmmt check`: each case a child process (fork + exec, no shell in
// between), `jobs` at a time. The same protocol as the study scheduler (study/runner.cpp): a
// child gets SIGTERM when its parent dies (PR_SET_PDEATHSIG), and a stop request (SIGINT/SIGTERM
// through tools/stop_signal.hpp) starts nothing more, sends SIGTERM to the running children,
// reaps them and records none of them.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

namespace vhmmt::regress {

struct Command {
  std::vector<std::string> argv;  ///< argv[0]: the program's path (exec'd directly)
  std::string log;                ///< the process's stdout and stderr (truncated first)
};

/// Runs `cmds` in order, at most `jobs` at once, and calls done(index, exit code, wall seconds)
/// as each one ends. Once `stop` is true: no further command starts, the running ones get
/// SIGTERM and are waited for, done() is not called for them (nor for one that ended after the
/// stop was seen), and the call returns false. Returns true when every command ran.
/// @throws std::runtime_error if fork fails.
bool runCommands(const std::vector<Command>& cmds, int jobs, const std::atomic<bool>& stop,
                 const std::function<void(size_t index, int exit_code, double wall_s)>& done);

}  // namespace vhmmt::regress
