// SIGINT/SIGTERM end the real-time commands cleanly: the handler only sets a flag that their
// loops poll, so they print their statistics and close their files on the way out.
#pragma once

#include <atomic>
#include <csignal>

namespace vhmmt::tools {

inline std::atomic<bool>& stopRequested() {
  static std::atomic<bool> flag{false};
  return flag;
}

inline void installStopHandlers() {
  struct sigaction sa {};
  sa.sa_handler = [](int) { stopRequested().store(true); };
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace vhmmt::tools
