// Child processes that die with their parent: the study's cases and plot scripts, the regression
// check's cases. One place for fork, output redirection and exec.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace vhmmt::comm {

/// fork() whose child gets SIGTERM when this process dies (prctl PR_SET_PDEATHSIG; a child whose
/// parent died before that exits at once); flushes the C and C++ streams first, so nothing
/// buffered is written twice. Returns 0 in the child. @throws std::runtime_error if fork fails.
pid_t forkDying();

/// In a child: stdout and stderr to `path` (created or truncated); unchanged if it cannot be
/// opened.
void redirectOutput(const std::string& path);

/// In a child: SIGINT and SIGTERM back to their default actions and no signal blocked (an
/// exec'd program inherits ignored signals and the mask).
void defaultSignals();

/// In a child: exec argv[0] with argv; on failure prints why and _exit(127).
[[noreturn]] void execOrDie(const std::vector<std::string>& argv);

/// A waitpid status as an exit code: the code, or 128 + the signal that killed it.
int exitCode(int wait_status);

}  // namespace vhmmt::comm
