// A command's output folder (--out), checked before any work.
#pragma once

#include <string>

namespace vhmmt::comm {

/// --out must be a folder or not exist yet. Called before any work, so that a run does not fail
/// at its first write. @throws vhmmt::ConfigError (exit 2) when `dir` names a file.
void checkOutFolder(const std::string& dir);

}  // namespace vhmmt::comm
