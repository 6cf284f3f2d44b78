// The case processes of `vhmmt check`: exit codes, logs, and a stop request that ends them.
#include "regress/runner.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace vhmmt::regress {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

class Runner : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vhmmt_runner_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string log(int i) const { return (dir_ / ("log" + std::to_string(i))).string(); }
  fs::path dir_;
};

TEST_F(Runner, ReportsExitCodesAndCapturesOutput) {
  const std::vector<Command> cmds{{{"/bin/echo", "hello"}, log(0)},
                                  {{"/bin/sh", "-c", "exit 3"}, log(1)},
                                  {{"/bin/sh", "-c", "kill -9 $$"}, log(2)},
                                  {{"/no/such/program"}, log(3)}};
  std::vector<int> rc(cmds.size(), -1);
  const std::atomic<bool> stop{false};
  EXPECT_TRUE(runCommands(cmds, 2, stop, [&](size_t i, int code, double) { rc[i] = code; }));
  EXPECT_EQ(rc, (std::vector<int>{0, 3, 128 + 9, 127}));
  std::stringstream ss;
  ss << std::ifstream(log(0)).rdbuf();
  EXPECT_EQ(ss.str(), "hello\n");
}

TEST_F(Runner, StopEndsRunningChildrenStartsNoMoreAndRecordsNothing) {
  std::vector<Command> cmds;
  for (int i = 0; i < 4; ++i) cmds.push_back({{"/bin/sleep", "30"}, log(i)});
  std::atomic<bool> stop{false};
  std::thread t([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    stop = true;
  });
  int reported = 0;
  const auto t0 = Clock::now();
  EXPECT_FALSE(runCommands(cmds, 2, stop, [&](size_t, int, double) { ++reported; }));
  t.join();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 5.0);
  EXPECT_EQ(reported, 0);
  EXPECT_TRUE(fs::exists(log(0)) && fs::exists(log(1)));
  EXPECT_FALSE(fs::exists(log(2)) || fs::exists(log(3)));  // never started
}

}  // namespace
}  // namespace vhmmt::regress
