// LCM event logs: written by the recorder on the simulated clock, read back, accepted by lcm-logplayer.
#include "comm/lcm_log.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "comm/link.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

using namespace vhmmt;
using namespace vhmmt::comm;

namespace {
std::string tmpPath(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("vhmmt_comm_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return (d / name).string();
}
}  // namespace

TEST(LcmLog, RecordReadBackAndFilter) {
  const std::string path = tmpPath("run.lcm");
  SimClock clock;
  LinkParams p;
  p.delay_us = 5000;
  LockstepLink link(LinkConfig::symmetric(p), 1, clock);
  {
    LogRecorder rec(path, "GOAL_POSE|US_FRAME|ROBOT_STATE", &clock);
    rec.attach(link.expert());
    rec.attach(link.follower(), "F/");
    for (int i = 0; i < 50; ++i) {
      clock.set(i * 1000);
      vhmmt_msgs::goal_pose_t g{};
      g.utime = clock.now();
      g.seq = i;
      g.orientation[0] = 1;
      link.expert().publish("GOAL_POSE", g);
      link.expert().publishRaw("NOT_LOGGED", "x", 1);
      if (i % 10 == 0) {
        vhmmt_msgs::us_frame_t f{};
        f.utime = clock.now();
        f.seq = i;
        f.width = 16;
        f.height = 8;
        f.num_pixels = 128;
        f.pixels.assign(128, static_cast<uint8_t>(i));
        link.follower().publish("US_FRAME", f);
      }
      link.pump();
    }
    EXPECT_FALSE(std::filesystem::exists(path));  // only the .part file while recording
    rec.close();
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  auto all = LogReader::readAll(path);
  // expert side: 50 goals sent + 5 US frames delivered (delay 5 ms: those after t=45 ms not yet);
  // follower side: 45 goals delivered + 5 frames sent
  size_t goals = 0, fgoals = 0, frames = 0;
  utime_t last = -1;
  for (auto& r : all) {
    EXPECT_GE(r.utime, last);  // sim-clock stamps, in order
    last = r.utime;
    if (r.channel == "GOAL_POSE") {
      vhmmt_msgs::goal_pose_t g;
      ASSERT_TRUE(r.decode(g));
      EXPECT_EQ(r.utime, g.utime);  // logged at send time on the expert side
      ++goals;
    }
    if (r.channel == "F/GOAL_POSE") {
      vhmmt_msgs::goal_pose_t g;
      ASSERT_TRUE(r.decode(g));
      EXPECT_EQ(r.utime, g.utime + 5000);  // at delivery on the follower side
      ++fgoals;
    }
    if (r.channel == "US_FRAME") {
      vhmmt_msgs::us_frame_t f;
      ASSERT_TRUE(r.decode(f));
      EXPECT_EQ(f.pixels.size(), 128u);
      ++frames;
    }
    EXPECT_NE(r.channel, "NOT_LOGGED");
  }
  EXPECT_EQ(goals, 50u);
  EXPECT_EQ(fgoals, 45u);
  EXPECT_EQ(frames, 5u);
  EXPECT_EQ(LogReader::readAll(path, "F/.*").size(), 45u + 5u);

  // lcm-logplayer (liblcm-bin) accepts the file
  const std::string cmd = "lcm-logplayer --lcm-url=memq:// --speed=1000 '" + path + "' > /dev/null 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  std::filesystem::remove_all(std::filesystem::path(path).parent_path());
}

TEST(LcmLog, WriterAndReaderBasics) {
  const std::string path = tmpPath("w.lcm");
  {
    LogWriter w(path);
    for (int i = 0; i < 10; ++i) w.write(1000 * i, "CH" + std::to_string(i % 2), &i, sizeof i);
    EXPECT_EQ(w.events(), 10u);
  }  // destructor closes and renames
  LogReader r(path);
  LogRecord rec;
  int n = 0;
  while (r.next(rec)) {
    EXPECT_EQ(rec.utime, 1000 * n);
    EXPECT_EQ(rec.eventnum, n);
    int v;
    ASSERT_EQ(rec.data.size(), sizeof v);
    std::memcpy(&v, rec.data.data(), sizeof v);
    EXPECT_EQ(v, n);
    ++n;
  }
  EXPECT_EQ(n, 10);
  EXPECT_THROW(LogReader("/nonexistent/x.lcm"), std::runtime_error);
  std::filesystem::remove_all(std::filesystem::path(path).parent_path());
}

TEST(LcmLog, ReaderReportsATruncatedLastEvent) {
  // an interrupted writer leaves a partial last event (run.lcm.part): before the fix nothing
  // told the user; now the reader (and `vhmmt lcmlog info`) reports the trailing bytes
  const std::string path = tmpPath("t.lcm");
  {
    LogWriter w(path);
    const std::vector<uint8_t> payload(100, 7);
    for (int i = 0; i < 5; ++i) w.write(1000 * i, "CH", payload.data(), payload.size());
  }
  const auto full = std::filesystem::file_size(path);
  {
    LogReader r(path);
    LogRecord rec;
    while (r.next(rec)) {
    }
    EXPECT_FALSE(r.truncated());
    EXPECT_EQ(r.goodBytes(), full);
    EXPECT_EQ(r.events(), 5u);
  }
  std::filesystem::resize_file(path, full - 30);  // cut into the last event's payload
  LogReader r(path);
  LogRecord rec;
  int n = 0;
  while (r.next(rec)) ++n;
  EXPECT_EQ(n, 4);
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.fileBytes(), full - 30);
  EXPECT_EQ(r.fileBytes() - r.goodBytes(), (full / 5) - 30);
  std::filesystem::remove_all(std::filesystem::path(path).parent_path());
}

// One damaged byte must not lose the rest of a run: LCM's reader stops at the first bad header,
// ours skips to the next valid one and counts what it skipped
TEST(LcmLog, ReaderSkipsCorruptRegions) {
  const std::string path = tmpPath("c.lcm");
  std::vector<uint64_t> starts;  // byte offset of each event
  {
    LogWriter w(path);
    const std::vector<uint8_t> payload(64, 5);
    for (int i = 0; i < 10; ++i) {
      w.flush();
      starts.push_back(std::filesystem::exists(path + ".part") ? std::filesystem::file_size(path + ".part") : 0);
      w.write(1000 * i, "CH" + std::to_string(i), payload.data(), payload.size());
    }
  }
  auto poke = [&](uint64_t at, uint8_t v) {
    std::FILE* f = std::fopen(path.c_str(), "r+b");
    ASSERT_NE(f, nullptr);
    std::fseek(f, long(at), SEEK_SET);
    std::fputc(v, f);
    std::fclose(f);
  };
  poke(starts[3], 0x00);           // event 3: its sync word
  poke(starts[4] + 26, 0x01);      // event 4: its data length + 256 (it would swallow 5-6)
  poke(starts[6] + 20, 0x7f);      // event 6: a channel name of ~2 GB
  poke(starts[8] + 28 + 1, 0x01);  // event 8: a control character in its channel name
  LogReader r(path);
  LogRecord rec;
  std::vector<int64_t> seen;
  while (r.next(rec)) {
    seen.push_back(rec.eventnum);
    EXPECT_EQ(rec.channel, "CH" + std::to_string(rec.eventnum));
    EXPECT_EQ(rec.utime, 1000 * rec.eventnum);
    EXPECT_EQ(rec.data.size(), 64u);
  }
  EXPECT_EQ(seen, (std::vector<int64_t>{0, 1, 2, 5, 7, 9}));
  EXPECT_EQ(r.corruptRegions(), 3u);                         // events 3-4, 6, 8
  EXPECT_EQ(r.corruptBytes(), 4 * (starts[1] - starts[0]));  // every event has the same size
  EXPECT_FALSE(r.truncated());
  std::filesystem::remove_all(std::filesystem::path(path).parent_path());
}
